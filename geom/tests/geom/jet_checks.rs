//! The checks of a metric's first jet `(G, ∂G)` (issue 11): folded into the factorization on
//! the fast path, each bad input still gets its own typed error naming the point. Every case is
//! run through the 2 × 2 shortcut of the factorization (`N = 2`) and the general recursion
//! (`N = 3`), and through the entry points a user calls: `LeviCivita::from_partials`,
//! `check_jet`, `LeviCivita::at` and `Metric::gamma_vv` (by AD of the user's metric).

use covariant_geom::metric::{Signature, check_jet, check_spd_factor};
use covariant_geom::scalar::SpdFactor;
use covariant_geom::{GeomError, LeviCivita, Metric, Real, metric_fn};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// What the checks must report.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Want {
    Ok,
    NonFiniteMetric,
    NonFiniteDerivative,
    /// `NotPositiveDefinite` with this pivot (`None`: asymmetric).
    NotPd(Option<usize>),
}

fn classify<T>(r: &Result<T, GeomError>, q: &[f64]) -> Want {
    match r {
        Ok(_) => Want::Ok,
        Err(GeomError::NonFinite { what, q: at }) => {
            assert_eq!(at.as_slice(), q, "the error names the point");
            match *what {
                "metric matrix" => Want::NonFiniteMetric,
                "metric derivative" => Want::NonFiniteDerivative,
                other => panic!("unexpected NonFinite {other}"),
            }
        }
        Err(GeomError::NotPositiveDefinite { q: at, pivot }) => {
            assert_eq!(at.as_slice(), q, "the error names the point");
            Want::NotPd(*pivot)
        }
        Err(e) => panic!("unexpected error {e:?}"),
    }
}

/// A valid SPD metric (dense: every entry of the lower triangle reaches a pivot) and a valid
/// symmetric derivative.
fn base<const N: usize>() -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
    let g = SMatrix::<f64, N, N>::from_fn(|i, j| if i == j { 2.0 + i as f64 } else { 0.5 });
    let dg =
        std::array::from_fn(|l| SMatrix::<f64, N, N>::from_fn(|i, j| 0.1 * (1 + l + i + j) as f64));
    (g, dg)
}

/// Runs `(G, ∂G)` through every entry point that takes a jet and checks the verdict.
fn expect<const N: usize>(
    case: &str,
    g: SMatrix<f64, N, N>,
    dg: [SMatrix<f64, N, N>; N],
    want: Want,
) {
    let q = SVector::<f64, N>::from_fn(|i, _| 0.25 * (i + 1) as f64);
    let lc = LeviCivita::from_partials(&q, g, dg);
    assert_eq!(
        classify(&lc, q.as_slice()),
        want,
        "N = {N}, {case}: from_partials"
    );
    let checked = check_jet(&q, &g, &dg, Signature::RIEMANNIAN);
    assert_eq!(
        classify(&checked, q.as_slice()),
        want,
        "N = {N}, {case}: check_jet"
    );
    // the matrix alone: derivative errors do not concern it
    let alone = if want == Want::NonFiniteDerivative {
        Want::Ok
    } else {
        want
    };
    let f = check_spd_factor(&g, &q);
    assert_eq!(
        classify(&f, q.as_slice()),
        alone,
        "N = {N}, {case}: check_spd_factor"
    );
    if let Ok(lc) = lc {
        // a valid jet: the factor solves with G, to round-off of its scale
        let b = SVector::<f64, N>::from_fn(|i, _| 1.0 + i as f64);
        let x = lc.sharp(&b);
        let r = g * x - b;
        assert!(
            r.amax() <= 1e-12 * (g.amax() * x.amax()).max(b.amax()),
            "N = {N}, {case}: residual {r}"
        );
    }
}

fn all_cases<const N: usize>() {
    let (g, dg) = base::<N>();
    let n = N - 1;
    expect("valid", g, dg, Want::Ok);
    for (i, j, x) in [
        (0, 0, f64::NAN),
        (n, 0, f64::NAN),          // lower triangle: reaches a pivot
        (0, n, f64::NAN),          // upper triangle: fails the symmetry comparison
        (n, n, f64::INFINITY),     // last pivot
        (0, 0, f64::NEG_INFINITY), // first pivot
        (n, 0, f64::INFINITY),     // lower off-diagonal
        (0, n, f64::NEG_INFINITY), // upper off-diagonal
    ] {
        let mut bad = g;
        bad[(i, j)] = x;
        expect(
            &format!("G[({i}, {j})] = {x}"),
            bad,
            dg,
            Want::NonFiniteMetric,
        );
        // the metric's error comes before the derivative's
        let mut bad_dg = dg;
        bad_dg[0][(0, 0)] = f64::NAN;
        expect(
            &format!("G[({i}, {j})] = {x} and NaN in dG"),
            bad,
            bad_dg,
            Want::NonFiniteMetric,
        );
    }
    for (l, i, j, x) in [
        (0, 0, 0, f64::NAN),
        (n, n, 0, f64::NAN),
        (n, 0, n, f64::INFINITY),
        (0, n, n, f64::NEG_INFINITY),
    ] {
        let mut bad = dg;
        bad[l][(i, j)] = x;
        expect(
            &format!("dG[{l}][({i}, {j})] = {x}"),
            g,
            bad,
            Want::NonFiniteDerivative,
        );
    }
    // +∞ and −∞ in dG: their sum is NaN, still caught
    let mut bad = dg;
    bad[0][(0, 0)] = f64::INFINITY;
    bad[n][(n, n)] = f64::NEG_INFINITY;
    expect("dG holds +inf and -inf", g, bad, Want::NonFiniteDerivative);
    // asymmetric (finite)
    let mut skew = g;
    skew[(0, n)] += 0.1;
    expect("asymmetric G", skew, dg, Want::NotPd(None));
    // singular, exactly in floating point: rows 0 and n equal (pivot n is exactly 0)
    let singular = SMatrix::<f64, N, N>::from_fn(|i, j| {
        if (i == 0 || i == n) && (j == 0 || j == n) {
            2.0
        } else if i == j {
            3.0
        } else {
            0.0
        }
    });
    expect("singular G", singular, dg, Want::NotPd(Some(n)));
    // indefinite (symmetric): a negative last pivot, then a negative first pivot
    let mut indefinite = g;
    indefinite[(n, n)] = -1.0;
    expect(
        "indefinite G (last pivot)",
        indefinite,
        dg,
        Want::NotPd(Some(n)),
    );
    let mut negative = g;
    negative[(0, 0)] = -2.0;
    expect(
        "indefinite G (first pivot)",
        negative,
        dg,
        Want::NotPd(Some(0)),
    );
    let mut zero = g;
    zero[(0, 0)] = 0.0;
    expect("zero first pivot", zero, dg, Want::NotPd(Some(0)));
    // Finite input whose finiteness sums overflow is valid: the exact path clears it.
    let mut huge_dg = dg;
    for m in huge_dg.iter_mut() {
        m.fill(1e308);
    }
    expect("finite dG whose sum overflows", g, huge_dg, Want::Ok);
    let huge = SMatrix::<f64, N, N>::from_diagonal_element(1e200);
    expect("diag(1e200): det A overflows", huge, dg, Want::Ok);
    let tiny = SMatrix::<f64, N, N>::from_diagonal_element(1e-200);
    expect("diag(1e-200): det A underflows", tiny, dg, Want::Ok);
    let big = SMatrix::<f64, N, N>::from_diagonal_element(1.5e308);
    expect(
        "diag(1.5e308): the pivots' sum overflows",
        big,
        dg,
        Want::Ok,
    );
}

#[test]
fn riemannian_jet_errors_are_typed_on_both_factorization_paths() {
    all_cases::<2>();
    all_cases::<3>();
}

#[test]
fn spd_factor_agrees_with_the_recursion_at_two_by_two() {
    // The 2 × 2 shortcut (pivots a₀₀ and det A / a₀₀) against the closed form of L D Lᵀ.
    let a = Matrix2::new(4.0, 2.0, 2.0, 5.0);
    let f = SpdFactor::new(&a).unwrap();
    let l = f.cholesky();
    // L D^{1/2} = [[2, 0], [1, 2]]
    assert!((l - Matrix2::new(2.0, 0.0, 1.0, 2.0)).amax() < 1e-15, "{l}");
    assert_eq!(SpdFactor::new(&Matrix2::new(0.0, 0.0, 0.0, 1.0)), Err(0));
    assert_eq!(SpdFactor::new(&Matrix2::new(1.0, 1.0, 1.0, 1.0)), Err(1));
    assert_eq!(
        SpdFactor::new(&Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)),
        Err(0)
    );
    assert_eq!(
        SpdFactor::new(&Matrix2::new(1.0, f64::NAN, f64::NAN, 1.0)),
        Err(1)
    );
    assert_eq!(
        SpdFactor::new(&Matrix2::new(1.0, 0.0, 0.0, f64::INFINITY)),
        Err(1)
    );
    assert_eq!(
        SpdFactor::new(&Matrix2::new(f64::INFINITY, 0.0, 0.0, 1.0)),
        Err(0)
    );
    let (f, evidence) = SpdFactor::new_positive(&a).unwrap();
    assert_eq!(f, SpdFactor::new(&a).unwrap());
    assert_eq!(evidence, 4.0 + 16.0); // a₀₀ + det A
}

/// `diag(1 + √q₀, 1)`: finite at `q₀ = 0`, where its derivative `1 / (2√q₀)` is infinite.
struct SqrtCorner;
impl Metric<2> for SqrtCorner {
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        Matrix2::new(T::one() + q[0].sqrt(), T::zero(), T::zero(), T::one())
    }
}

#[test]
fn the_user_metric_path_reports_each_error() {
    // Through LeviCivita::at and Metric::gamma_vv: the jet by AD of the user's metric.
    let v = Vector2::new(0.3, -0.2);
    let corner = Vector2::new(0.0, 0.5);
    assert_eq!(
        classify(&LeviCivita::at(&SqrtCorner, &corner), corner.as_slice()),
        Want::NonFiniteDerivative
    );
    assert_eq!(
        classify(&SqrtCorner.gamma_vv(&corner, &v), corner.as_slice()),
        Want::NonFiniteDerivative
    );
    // q₀ < 0: √q₀ is NaN in the matrix itself
    let outside = Vector2::new(-1.0, 0.5);
    assert_eq!(
        classify(&LeviCivita::at(&SqrtCorner, &outside), outside.as_slice()),
        Want::NonFiniteMetric
    );
    assert_eq!(
        classify(&SqrtCorner.gamma_vv(&outside, &v), outside.as_slice()),
        Want::NonFiniteMetric
    );
    // q₀ > 0: valid; Γ(v, v) against the closed form of the first kind,
    // Γ₀₀₀ = ½ ∂₀g₀₀ = 1 / (4√q₀), all others zero: Γ⁰(v, v) = v₀² / (4√q₀ (1 + √q₀))
    let inside = Vector2::new(0.49, 0.5);
    let gvv = SqrtCorner.gamma_vv(&inside, &v).unwrap();
    let s = 0.49f64.sqrt();
    let want = v[0] * v[0] / (4.0 * s * (1.0 + s));
    assert!((gvv[0] - want).abs() < 1e-15 && gvv[1] == 0.0, "{gvv}");
    let lc = LeviCivita::at(&SqrtCorner, &inside).unwrap();
    assert!((lc.gamma_vv(&v) - gvv).amax() < 1e-16);
    // asymmetric, singular and indefinite user metrics
    let q = Vector2::new(0.3, 0.7);
    let skew = metric_fn!(<T, 2> [] |q| Matrix2::new(T::one(), q[0], T::zero(), T::one()));
    assert_eq!(
        classify(&LeviCivita::at(&skew, &q), q.as_slice()),
        Want::NotPd(None)
    );
    let singular = metric_fn!(<T, 2> [] |q| Matrix2::new(q[1], q[1], q[1], q[1]));
    assert_eq!(
        classify(&LeviCivita::at(&singular, &q), q.as_slice()),
        Want::NotPd(Some(1))
    );
    assert_eq!(
        classify(&singular.gamma_vv(&q, &v), q.as_slice()),
        Want::NotPd(Some(1))
    );
    let indefinite = metric_fn!(<T, 2> [] |q| Matrix2::new(q[0], T::one(), T::one(), q[0]));
    assert_eq!(
        classify(&LeviCivita::at(&indefinite, &q), q.as_slice()),
        Want::NotPd(Some(1))
    );
    // a NaN velocity is named as such
    assert!(matches!(
        SqrtCorner.gamma_vv(&inside, &Vector2::new(f64::NAN, 0.0)),
        Err(GeomError::NonFinite {
            what: "velocity",
            ..
        })
    ));
}

#[test]
fn other_signatures_keep_their_typed_errors() {
    // Lorentzian diag(−1, 1): the pivoted path, with the derivative check after the factor.
    let q = Vector2::new(0.1, 0.2);
    let g = Matrix2::new(-1.0, 0.0, 0.0, 1.0);
    let dg = [Matrix2::zeros(), Matrix2::new(0.0, 0.3, 0.3, 0.0)];
    let lor = Signature::LORENTZIAN;
    assert!(LeviCivita::from_partials_signed(&q, g, dg, lor).is_ok());
    let mut bad_dg = dg;
    bad_dg[1][(0, 1)] = f64::NAN;
    assert_eq!(
        classify(
            &LeviCivita::from_partials_signed(&q, g, bad_dg, lor),
            q.as_slice()
        ),
        Want::NonFiniteDerivative
    );
    let bad_g = Matrix2::new(-1.0, f64::INFINITY, f64::INFINITY, 1.0);
    assert_eq!(
        classify(
            &LeviCivita::from_partials_signed(&q, bad_g, dg, lor),
            q.as_slice()
        ),
        Want::NonFiniteMetric
    );
    let skew = Matrix2::new(-1.0, 0.5, 0.0, 1.0);
    assert_eq!(
        classify(
            &LeviCivita::from_partials_signed(&q, skew, dg, lor),
            q.as_slice()
        ),
        Want::NotPd(None)
    );
    let degenerate = Matrix2::new(-1.0, 0.0, 0.0, 0.0);
    assert!(matches!(
        LeviCivita::from_partials_signed(&q, degenerate, dg, lor),
        Err(GeomError::Degenerate { .. })
    ));
    assert!(matches!(
        LeviCivita::from_partials_signed(&q, Matrix2::identity(), dg, lor),
        Err(GeomError::WrongSignature {
            expected_negative: 1,
            found_negative: 0,
            ..
        })
    ));
    // declared Riemannian, found Lorentzian: not positive definite at pivot 0
    assert_eq!(
        classify(&LeviCivita::from_partials(&q, g, dg), q.as_slice()),
        Want::NotPd(Some(0))
    );
}

/// The two first-jet strategies of `metric_partials` (one pass of vector duals up to
/// `VECTOR_JET_MAX_N`, `N` directional passes above) agree with each other and with the closed
/// form of Schwarzschild's `∂_r g`: `∂_r g_tt = −2M/r²`, `∂_r g_rr = −2M/(r − 2M)²`,
/// `∂_r g_θθ = 2r`, `∂_r g_φφ = 2r sin²θ`, `∂_θ g_φφ = r² sin 2θ`, every other partial 0.
/// Its constant entries (no dependence on `q`) must come out with zero partials on both paths.
#[test]
fn both_first_jet_strategies_agree_with_the_closed_form() {
    use covariant_geom::metric::{metric_partials_directional, metric_partials_vector};
    use covariant_geom::spaces::Schwarzschild;
    use nalgebra::Vector4;
    let m = 1.0;
    let s = Schwarzschild::new(m);
    for q in [
        Vector4::new(0.0, 6.0, 1.0, 0.0),
        Vector4::new(2.5, 3.1, 0.4, 1.7),
    ] {
        let (r, th) = (q[1], q[2]);
        let mut want = [SMatrix::<f64, 4, 4>::zeros(); 4];
        want[1][(0, 0)] = -2.0 * m / (r * r);
        want[1][(1, 1)] = -2.0 * m / ((r - 2.0 * m) * (r - 2.0 * m));
        want[1][(2, 2)] = 2.0 * r;
        want[1][(3, 3)] = 2.0 * r * th.sin().powi(2);
        want[2][(3, 3)] = r * r * (2.0 * th).sin();
        let (g_v, dg_v) = metric_partials_vector(&s, &q);
        let (g_d, dg_d) = metric_partials_directional(&s, &q);
        assert_eq!(g_v, s.matrix(&q));
        assert_eq!(g_d, s.matrix(&q));
        for l in 0..4 {
            for (got, name) in [(&dg_v[l], "vector"), (&dg_d[l], "directional")] {
                let err = (got - want[l]).amax();
                assert!(err <= 1e-13 * (1.0 + want[l].amax()), "{name} ∂{l}: {err}");
            }
        }
    }
}
