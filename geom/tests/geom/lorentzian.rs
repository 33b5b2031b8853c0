//! Metrics of any signature: the pivoted factorization, Schwarzschild (both charts), de Sitter,
//! Minkowski, against closed forms.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_geom::connection::{ConstantSpeed, Geodesic, geodesic_with_character};
use covariant_geom::integrate::{Method, integrate};
use covariant_geom::metric::{CausalCharacter, Pullback, Signature, check_metric_factor};
use covariant_geom::scalar::{FactorError, SymFactor};
use covariant_geom::spaces::{
    DeSitter, EddingtonFinkelstein, Minkowski, Schwarzschild, SchwarzschildToEddingtonFinkelstein,
};
use covariant_geom::{Christoffel, Curvature, GeomError, LeviCivita, Metric, Real, metric_fn};
use nalgebra::{Matrix4, SMatrix, SVector, Vector4};
use proptest::prelude::*;
use std::f64::consts::PI;

/// A random symmetric 4 × 4 matrix `Qᵀ Λ Q` with `negative` negative eigenvalues of magnitude
/// in [0.1, 3], `Q` from a product of plane rotations.
fn symmetric_with_inertia(
    angles: &[f64],
    mags: &[f64],
    negative: usize,
) -> (SMatrix<f64, 4, 4>, usize) {
    let mut q = Matrix4::<f64>::identity();
    let mut a = 0;
    for i in 0..4 {
        for j in (i + 1)..4 {
            let (s, c) = angles[a].sin_cos();
            a += 1;
            let mut r = Matrix4::<f64>::identity();
            r[(i, i)] = c;
            r[(j, j)] = c;
            r[(i, j)] = -s;
            r[(j, i)] = s;
            q = r * q;
        }
    }
    let lam = Vector4::from_fn(|i, _| if i < negative { -mags[i] } else { mags[i] });
    let m = q.transpose() * Matrix4::from_diagonal(&lam) * q;
    ((m + m.transpose()) * 0.5, negative)
}

proptest! {
    #[test]
    fn sym_factor_solves_inverts_and_counts_inertia(
        angles in proptest::collection::vec(-PI..PI, 6),
        mags in proptest::collection::vec(0.1f64..3.0, 4),
        negative in 0usize..=4,
        b in proptest::collection::vec(-1.0f64..1.0, 4),
    ) {
        let (a, neg) = symmetric_with_inertia(&angles, &mags, negative);
        let f = SymFactor::new(&a).unwrap();
        prop_assert_eq!(f.negative(), neg);
        let b = Vector4::from_column_slice(&b);
        let x = f.solve(&b);
        // backward error of a stable factorization: O(ε) relative to |A||x|
        prop_assert!((a * x - b).norm() <= 1e-13 * (a.norm() * x.norm() + b.norm()));
        prop_assert!((f.inverse() * a - Matrix4::identity()).amax() <= 1e-12 * a.norm() * f.inverse().norm());
    }
}

#[test]
fn sym_factor_needs_its_two_by_two_pivots_and_rejects_singular_matrices() {
    // zero diagonal: any unpivoted L D Lᵀ divides by zero at the first pivot
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0, //
        1.0, 0.0, 0.0, 0.0, //
        0.0, 0.0, 0.0, 2.0, //
        0.0, 0.0, 2.0, 0.0,
    );
    let f = SymFactor::new(&a).unwrap();
    assert_eq!(f.negative(), 2);
    assert_relative_eq!(f.inverse() * a, Matrix4::identity(), epsilon = 1e-15);
    let singular = Matrix4::new(
        1.0, 2.0, 0.0, 0.0, //
        2.0, 4.0, 0.0, 0.0, //
        0.0, 0.0, -1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    );
    assert!(matches!(
        SymFactor::new(&singular),
        Err(FactorError::Degenerate { .. })
    ));
    let mut nan = Matrix4::identity();
    nan[(2, 2)] = f64::NAN;
    assert_eq!(SymFactor::new(&nan), Err(FactorError::NonFinite));
}

#[test]
fn the_declared_signature_is_checked() {
    let q = Vector4::new(0.0, 1.0, 0.0, 0.0);
    // Minkowski's matrix declared Riemannian: Cholesky fails at the time pivot
    let undeclared = metric_fn!(<T, 4> [] |q| {
        let _ = q;
        Matrix4::from_diagonal(&Vector4::new(-T::one(), T::one(), T::one(), T::one()))
    });
    assert!(matches!(
        LeviCivita::at(&undeclared, &q),
        Err(GeomError::NotPositiveDefinite { pivot: Some(0), .. })
    ));
    // declared Lorentzian, found two negative directions
    let e = check_metric_factor(
        &Matrix4::from_diagonal(&Vector4::new(-1.0, -1.0, 1.0, 1.0)),
        &q,
        Signature::LORENTZIAN,
    )
    .unwrap_err();
    assert!(matches!(
        e,
        GeomError::WrongSignature {
            expected_negative: 1,
            found_negative: 2,
            ..
        }
    ));
    assert!(e.to_string().contains("2 negative eigenvalue"));
    // Schwarzschild at the horizon is singular in its own chart (g_tt = 0): no connection
    let horizon = Vector4::new(0.0, 2.0, 1.0, 0.0);
    assert!(LeviCivita::at(&Schwarzschild::new(1.0), &horizon).is_err());
    // but the Eddington-Finkelstein chart is regular there, with the 2 × 2 pivot
    let lc = LeviCivita::at(&EddingtonFinkelstein::new(1.0), &horizon).unwrap();
    assert_eq!(lc.factor().negative(), 1);
}

/// The nonzero Christoffel symbols of Schwarzschild in its own chart (Misner-Thorne-Wheeler
/// eq. 31.4 with `f = 1 − 2M/r`).
fn schwarzschild_christoffel_closed_form(m: f64, r: f64, th: f64) -> [SMatrix<f64, 4, 4>; 4] {
    let f = 1.0 - 2.0 * m / r;
    let (s, c) = th.sin_cos();
    let mut g = [SMatrix::<f64, 4, 4>::zeros(); 4];
    let mut set = |k: usize, i: usize, j: usize, x: f64| {
        g[k][(i, j)] = x;
        g[k][(j, i)] = x;
    };
    set(0, 0, 1, m / (r * r * f));
    set(1, 0, 0, m * f / (r * r));
    set(1, 1, 1, -m / (r * r * f));
    set(1, 2, 2, -r * f);
    set(1, 3, 3, -r * f * s * s);
    set(2, 1, 2, 1.0 / r);
    set(2, 3, 3, -s * c);
    set(3, 1, 3, 1.0 / r);
    set(3, 2, 3, c / s);
    g
}

#[test]
fn schwarzschild_christoffel_symbols_match_the_closed_form() {
    for (m, r, th) in [(1.0, 3.0, 1.0), (1.0, 40.0, PI / 2.0), (2.5, 7.3, 0.4)] {
        let q = Vector4::new(0.7, r, th, -1.1);
        let gamma = LeviCivita::at(&Schwarzschild::new(m), &q)
            .unwrap()
            .christoffel();
        let expect = schwarzschild_christoffel_closed_form(m, r, th);
        for (got, want) in gamma.second.iter().zip(expect.iter()) {
            assert_relative_eq!(got, want, epsilon = 1e-14, max_relative = 1e-13);
        }
        // the approx impl on Christoffel<N>: equal to itself, and not to a perturbed copy
        let mut other = gamma.clone();
        assert_relative_eq!(gamma, other, epsilon = 1e-15);
        other.second[1][(2, 2)] += 1e-6;
        assert!(!approx::relative_eq!(gamma, other, epsilon = 1e-9));
        assert!(approx::abs_diff_eq!(gamma, other, epsilon = 1e-5));
        assert!(!approx::ulps_eq!(gamma, Christoffel::zeros()));
    }
}

#[test]
fn schwarzschild_is_ricci_flat_with_kretschmann_48_m2_over_r6_in_both_charts() {
    let m = 1.3;
    for r in [1.0f64, 2.0 * m, 3.0, 5.5, 20.0] {
        let q = Vector4::new(0.2, r, 1.1, 0.4);
        let expect = 48.0 * m * m / r.powi(6);
        let mut charts: Vec<Curvature<4>> =
            vec![Curvature::at(&EddingtonFinkelstein::new(m), &q).unwrap()];
        if r > 2.0 * m {
            charts.push(Curvature::at(&Schwarzschild::new(m), &q).unwrap());
        }
        for k in &charts {
            assert_relative_eq!(k.kretschmann(), expect, max_relative = 1e-11);
            let ric = k.ricci();
            assert_abs_diff_eq!(
                ric,
                SMatrix::<f64, 4, 4>::zeros(),
                epsilon = 1e-11 * expect.sqrt().max(1.0)
            );
        }
    }
    // the curvature value type compares with approx: the same point twice is equal
    let q = Vector4::new(0.2, 5.0, 1.1, 0.4);
    let k1 = Curvature::at(&Schwarzschild::new(m), &q).unwrap();
    let k2 = Curvature::at(&Schwarzschild::new(m), &q).unwrap();
    assert_relative_eq!(k1, k2);
    let k3 = Curvature::at(&Schwarzschild::new(m * (1.0 + 1e-8)), &q).unwrap();
    assert!(!approx::relative_eq!(k1, k3, max_relative = 1e-12));
    assert!(approx::relative_eq!(k1, k3, max_relative = 1e-6));
}

#[test]
fn the_chart_change_pulls_eddington_finkelstein_back_to_schwarzschild() {
    let m = 0.8;
    let pulled = Pullback::new(
        SchwarzschildToEddingtonFinkelstein { mass: m },
        EddingtonFinkelstein::new(m),
    );
    fn signature<G: Metric<4>>(_: &G) -> Signature {
        G::SIGNATURE
    }
    assert_eq!(signature(&pulled), Signature::LORENTZIAN);
    let q = Vector4::new(1.0, 4.2, 0.9, 2.0);
    let a = LeviCivita::at(&pulled, &q).unwrap().christoffel();
    let b = LeviCivita::at(&Schwarzschild::new(m), &q)
        .unwrap()
        .christoffel();
    assert_relative_eq!(a, b, epsilon = 1e-13, max_relative = 1e-12);
}

#[test]
fn circular_photon_orbit_sits_at_r_3m() {
    let m = 1.0;
    let bh = Schwarzschild::new(m);
    let null_at = |r: f64| {
        let f = 1.0 - 2.0 * m / r;
        // equatorial, r' = 0, -f t'² + r² φ'² = 0 with t' = 1
        Vector4::new(1.0, 0.0, 0.0, f.sqrt() / r)
    };
    for (r, sign) in [(3.0 * m, 0.0), (3.3 * m, 1.0), (2.8 * m, -1.0)] {
        let q = Vector4::new(0.0, r, PI / 2.0, 0.0);
        let a = -bh.gamma_vv(&q, &null_at(r)).unwrap();
        if sign == 0.0 {
            assert_abs_diff_eq!(a[1], 0.0, epsilon = 1e-16);
        } else {
            // outside 3M the ray escapes outward, inside it falls: r'' has that sign
            assert!(a[1] * sign > 1e-3, "r = {r}: r'' = {}", a[1]);
        }
    }
    // one full turn on the (unstable) photon sphere: φ advances 2π in t = 2π · 3√3 M
    let q0 = Vector4::new(0.0, 3.0 * m, PI / 2.0, 0.0);
    let v0 = null_at(3.0 * m);
    let period = 2.0 * PI * 27f64.sqrt() * m;
    let (kind, traj) =
        geodesic_with_character(&bh, &q0, &v0, period, &Method::dopri5(1e-12), None, 1e-12)
            .unwrap();
    assert_eq!(kind, CausalCharacter::Null);
    let (_, q1, v1) = traj.last();
    assert_abs_diff_eq!(q1[1], 3.0 * m, epsilon = 1e-8);
    assert_relative_eq!(q1[3], 2.0 * PI, max_relative = 1e-9);
    assert_abs_diff_eq!(bh.inner(&q1, &v1, &v1), 0.0, epsilon = 1e-14);
}

#[test]
fn circular_timelike_orbit_has_the_closed_form_period() {
    let m = 1.0;
    let bh = Schwarzschild::new(m);
    let big_r = 10.0 * m;
    let gamma = 1.0 / (1.0 - 3.0 * m / big_r).sqrt();
    // dφ/dt = √(M/R³) exactly (Kepler's third law in Schwarzschild time)
    let omega = (m / big_r.powi(3)).sqrt();
    let v0 = Vector4::new(gamma, 0.0, 0.0, omega * gamma);
    let q0 = Vector4::new(0.0, big_r, PI / 2.0, 0.0);
    assert_relative_eq!(bh.inner(&q0, &v0, &v0), -1.0, max_relative = 1e-14);
    assert_eq!(
        bh.causal_character(&q0, &v0, 1e-12),
        CausalCharacter::Timelike
    );
    assert_relative_eq!(bh.norm(&q0, &v0), 1.0, max_relative = 1e-14);
    let proper_period = 2.0 * PI / (omega * gamma);
    let (_, traj) = geodesic_with_character(
        &bh,
        &q0,
        &v0,
        proper_period,
        &Method::dopri5(1e-12),
        None,
        1e-12,
    )
    .unwrap();
    let (_, q1, v1) = traj.last();
    assert_relative_eq!(q1[3], 2.0 * PI, max_relative = 1e-9);
    assert_relative_eq!(q1[0], 2.0 * PI / omega, max_relative = 1e-9);
    assert_relative_eq!(q1[1], big_r, max_relative = 1e-9);
    assert_relative_eq!(bh.inner(&q1, &v1, &v1), -1.0, max_relative = 1e-13);
    let (e0, l0) = bh.energy_angular_momentum(&q0, &v0);
    let (e1, l1) = bh.energy_angular_momentum(&q1, &v1);
    assert_relative_eq!(e1, e0, max_relative = 1e-10);
    assert_relative_eq!(l1, l0, max_relative = 1e-10);
}

#[test]
fn a_radial_light_ray_crosses_the_horizon_in_eddington_finkelstein_coordinates() {
    // ingoing radial null rays are v = const with r an affine parameter: r(λ) = r₀ − λ
    let ef = EddingtonFinkelstein::new(1.0);
    let q0 = Vector4::new(0.0, 3.0, PI / 2.0, 0.0);
    let v0 = Vector4::new(0.0, -1.0, 0.0, 0.0);
    let (kind, traj) = geodesic_with_character(
        &ef,
        &q0,
        &v0,
        2.5,
        &Method::dopri5(1e-12),
        Some(0.25),
        1e-12,
    )
    .unwrap();
    assert_eq!(kind, CausalCharacter::Null);
    for (t, q) in traj.t.iter().zip(traj.q.iter()) {
        assert_abs_diff_eq!(q[1], 3.0 - t, epsilon = 1e-12);
        assert_abs_diff_eq!(q[0], 0.0, epsilon = 1e-12);
    }
    assert!(traj.last().1[1] < 1.0); // well inside r = 2M
}

#[test]
fn de_sitter_has_constant_curvature_h2() {
    let h = 0.7;
    let ds = DeSitter::<4>::new(h);
    let q = Vector4::new(0.4, -1.0, 0.5, 2.0);
    let k = Curvature::at(&ds, &q).unwrap();
    let g = ds.at(&q).unwrap();
    for i in 0..4 {
        for j in 0..4 {
            for kk in 0..4 {
                for l in 0..4 {
                    let expect = h * h * (g[(i, kk)] * g[(j, l)] - g[(i, l)] * g[(j, kk)]);
                    assert_abs_diff_eq!(k.lowered(i, j, kk, l), expect, epsilon = 1e-12);
                }
            }
        }
    }
    let t = Vector4::new(1.0, 0.2, 0.0, 0.0); // timelike
    let x = Vector4::new(0.0, 1.0, 0.3, 0.0);
    let y = Vector4::new(0.1, 0.0, 1.0, -0.5);
    for (u, w) in [(t, x), (x, y), (t, y)] {
        assert_relative_eq!(k.sectional(&u, &w).unwrap(), h * h, max_relative = 1e-11);
    }
    // a null plane is degenerate: no sectional curvature
    let a = (-h * q[0]).exp();
    let null = Vector4::new(1.0, a, 0.0, 0.0);
    let z = Vector4::new(0.0, 0.0, 0.0, 1.0);
    assert_abs_diff_eq!(ds.inner(&q, &null, &null), 0.0, epsilon = 1e-15);
    assert!(k.sectional(&null, &z).is_err());
    assert_relative_eq!(k.scalar(), 12.0 * h * h, max_relative = 1e-12);
}

#[test]
fn minkowski_is_flat_and_its_geodesics_are_straight() {
    let q = Vector4::new(1.0, 2.0, -3.0, 0.5);
    let gamma = LeviCivita::at(&Minkowski::<4>, &q).unwrap().christoffel();
    assert_abs_diff_eq!(gamma, Christoffel::zeros(), epsilon = 0.0);
    let k = Curvature::at(&Minkowski::<4>, &q).unwrap();
    assert_abs_diff_eq!(k.kretschmann(), 0.0, epsilon = 0.0);
    let v = Vector4::new(2.0, 0.5, 0.1, 0.0);
    assert_eq!(
        Minkowski::<4>.causal_character(&q, &v, 1e-12),
        CausalCharacter::Timelike
    );
    // |v| = sqrt(|g(v, v)|) = sqrt(4 − 0.26)
    assert_relative_eq!(
        Minkowski::<4>.norm(&q, &v),
        (4.0f64 - 0.26).sqrt(),
        max_relative = 1e-15
    );
    let traj = integrate(
        &Geodesic(&Minkowski::<4>),
        &Method::dopri5(1e-10),
        0.0,
        &q,
        &v,
        3.0,
        None,
        Some(&ConstantSpeed {
            metric: &Minkowski::<4>,
            value: -3.74,
        }),
    )
    .unwrap();
    assert_relative_eq!(traj.last().1, q + v * 3.0, max_relative = 1e-12);
}

/// `Real` bound in scope for `metric_fn!`.
#[allow(dead_code)]
fn _uses<T: Real>(_: SVector<T, 1>) {}

#[test]
fn the_conformance_suite_runs_on_lorentzian_metrics() {
    use covariant_geom::testing::check_metric;
    let q = Vector4::new(0.3, 5.0, 1.1, 0.4);
    for report in [
        check_metric(&Schwarzschild::new(1.0), &q, 1e-5).unwrap(),
        check_metric(&EddingtonFinkelstein::new(1.0), &q, 1e-5).unwrap(),
        check_metric(&DeSitter::<4>::new(0.7), &q, 1e-5).unwrap(),
        check_metric(&Minkowski::<4>, &q, 1e-5).unwrap(),
    ] {
        assert!(report.passed(1e-10), "{report:?}");
    }
}
