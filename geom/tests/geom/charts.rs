//! Charts: angle wrapping and coordinate differences, domain checks and metric errors, chart
//! changes (round trips, Jacobians and Hessians against finite differences, pulled-back metrics
//! and vectors), induced metrics of embeddings, and the `metric_fn!` macro.

use covariant_geom::chart::{second_jet, wrap_angle};
use covariant_geom::metric::Pullback;
use covariant_geom::spaces::{
    Circle, EmbeddedTorus, Euclidean, FlatTorus, Polar, PolarToCartesian, SphereSpherical,
    SphereStereographic, SphericalToStereographic,
};
use covariant_geom::{
    Chart, Curvature, GeomError, LeviCivita, Metric, Real, SmoothMap, Transition, metric_fn,
};
use nalgebra::{Matrix2, SMatrix, SVector, Vector1, Vector2, Vector3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// Central finite-difference Jacobian of a smooth map.
fn fd_jacobian<F: SmoothMap<N, M>, const N: usize, const M: usize>(
    f: &F,
    q: &SVector<f64, N>,
    h: f64,
) -> SMatrix<f64, M, N> {
    let mut j = SMatrix::<f64, M, N>::zeros();
    for c in 0..N {
        let mut e = SVector::<f64, N>::zeros();
        e[c] = h;
        j.set_column(c, &((f.value(&(q + e)) - f.value(&(q - e))) / (2.0 * h)));
    }
    j
}

/// Whether `x − y` is an integer multiple of 2π (to rounding).
fn same_angle(x: f64, y: f64) -> bool {
    let k = (x - y) / (2.0 * PI);
    (k - k.round()).abs() <= 1e-12 * (1.0 + x.abs())
}

/// A "metric" whose matrix is not symmetric.
struct Skewed;
impl Metric<2> for Skewed {
    fn matrix<T: Real>(&self, _q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        Matrix2::new(T::one(), T::from(0.5), T::zero(), T::one())
    }
}

/// A symmetric but indefinite "metric".
struct Indefinite;
impl Metric<2> for Indefinite {
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        Matrix2::new(T::one(), q[0], q[0], T::one())
    }
}

#[test]
fn wrap_angle_known_values() {
    assert_eq!(wrap_angle(0.0), 0.0);
    assert_eq!(wrap_angle(PI), PI);
    assert_eq!(wrap_angle(-PI), PI);
    assert_eq!(wrap_angle(3.0 * PI), PI);
    assert!((wrap_angle(3.0 * FRAC_PI_2) + FRAC_PI_2).abs() < 1e-15);
    assert!((wrap_angle(-3.0 * FRAC_PI_2) - FRAC_PI_2).abs() < 1e-15);
    assert!((wrap_angle(7.0) - (7.0 - 2.0 * PI)).abs() < 1e-15);
    assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-15);
    assert!((wrap_angle(1.0) - 1.0).abs() < 1e-15);
}

#[test]
fn circle_and_torus_wrap_and_difference() {
    // Circle: the short way round from −3 to 3 is −(2π − 6).
    let d = Circle.difference(&Vector1::new(3.0), &Vector1::new(-3.0));
    assert!((d[0] - (6.0 - 2.0 * PI)).abs() < 1e-15, "{d}");
    let d = Circle.difference(&Vector1::new(-3.0), &Vector1::new(3.0));
    assert!((d[0] - (2.0 * PI - 6.0)).abs() < 1e-15, "{d}");
    assert!((Circle.wrap(&Vector1::new(10.0))[0] - (10.0 - 4.0 * PI)).abs() < 1e-14);
    assert!(Circle.contains(&Vector1::new(1e6)));
    assert!(!Circle.contains(&Vector1::new(f64::NAN)));
    assert!(!Circle.contains(&Vector1::new(f64::INFINITY)));
    assert!(matches!(
        Circle.check_point(&Vector1::new(f64::NAN)),
        Err(GeomError::OutsideDomain {
            chart: "circle",
            coordinate: 0,
            ..
        })
    ));
    // Torus: every coordinate wraps independently.
    let q = Vector3::new(4.0, -4.0, PI);
    let w = FlatTorus::<3>.wrap(&q);
    let expect = Vector3::new(4.0 - 2.0 * PI, -4.0 + 2.0 * PI, PI);
    assert!((w - expect).norm() < 1e-15, "{w}");
    let d = FlatTorus::<3>.difference(&Vector3::new(3.1, 0.0, 1.0), &Vector3::new(-3.1, 0.5, -1.0));
    let expect = Vector3::new(6.2 - 2.0 * PI, -0.5, 2.0);
    assert!((d - expect).norm() < 1e-14, "{d}");
    // A mixed chart: polar wraps θ and leaves r alone.
    let w = Polar.wrap(&Vector2::new(7.0, 7.0));
    assert_eq!(w[0], 7.0);
    assert!((w[1] - (7.0 - 2.0 * PI)).abs() < 1e-15);
    let d = Polar.difference(&Vector2::new(1.0, 3.0), &Vector2::new(2.0, -3.0));
    assert_eq!(d[0], -1.0);
    assert!((d[1] - (6.0 - 2.0 * PI)).abs() < 1e-15);
}

#[test]
fn sphere_domain_errors_name_the_coordinate() {
    let s = SphereSpherical::new(1.5);
    assert!(s.check_point(&Vector2::new(1.0, 0.3)).is_ok());
    assert!(
        s.check_point(&Vector2::new(1.0, 10.0)).is_ok(),
        "longitude is an angle"
    );
    for th in [0.0, 4.0, -0.1, PI] {
        match s.check_point(&Vector2::new(th, 0.3)) {
            Err(GeomError::OutsideDomain {
                chart,
                coordinate,
                q,
            }) => {
                assert_eq!(chart, "sphere (spherical)");
                assert_eq!(coordinate, 0);
                assert_eq!(q, vec![th, 0.3]);
            }
            other => panic!("θ = {th}: expected OutsideDomain, got {other:?}"),
        }
    }
    match s.check_point(&Vector2::new(1.0, f64::NAN)) {
        Err(GeomError::OutsideDomain { coordinate: 1, .. }) => {}
        other => panic!("expected OutsideDomain on coordinate 1, got {other:?}"),
    }
    // The first bad coordinate is reported.
    assert!(matches!(
        s.check_point(&Vector2::new(4.0, f64::NAN)),
        Err(GeomError::OutsideDomain { coordinate: 0, .. })
    ));
    let e = s.check_point(&Vector2::new(4.0, 0.0)).unwrap_err();
    assert!(e.to_string().contains("coordinate 0"), "{e}");
}

#[test]
fn invalid_metrics_give_typed_errors() {
    // At the pole the sphere metric is diag(r², 0): pivot 1 of its Cholesky factor vanishes.
    let pole = Vector2::new(0.0, 0.4);
    assert_eq!(
        SphereSpherical::new(2.0).at(&pole),
        Err(GeomError::NotPositiveDefinite {
            q: vec![0.0, 0.4],
            pivot: Some(1)
        })
    );
    assert!(matches!(
        LeviCivita::at(&SphereSpherical::unit(), &pole),
        Err(GeomError::NotPositiveDefinite { pivot: Some(1), .. })
    ));
    assert!(matches!(
        Curvature::at(&SphereSpherical::unit(), &pole),
        Err(GeomError::NotPositiveDefinite { pivot: Some(1), .. })
    ));
    // Not symmetric: pivot None.
    let q = Vector2::new(0.1, 0.2);
    assert_eq!(
        Skewed.at(&q),
        Err(GeomError::NotPositiveDefinite {
            q: vec![0.1, 0.2],
            pivot: None
        })
    );
    assert!(matches!(
        LeviCivita::at(&Skewed, &q),
        Err(GeomError::NotPositiveDefinite { pivot: None, .. })
    ));
    assert!(matches!(
        Curvature::at(&Skewed, &q),
        Err(GeomError::NotPositiveDefinite { pivot: None, .. })
    ));
    assert!(
        Skewed
            .at(&q)
            .unwrap_err()
            .to_string()
            .contains("not symmetric")
    );
    // Symmetric, indefinite for |x| > 1: pivot 1 (1 − x² < 0).
    assert!(Indefinite.at(&Vector2::new(0.5, 0.0)).is_ok());
    assert_eq!(
        Indefinite.at(&Vector2::new(1.5, 0.0)),
        Err(GeomError::NotPositiveDefinite {
            q: vec![1.5, 0.0],
            pivot: Some(1)
        })
    );
    // Non-finite.
    assert!(matches!(
        Polar.at(&Vector2::new(f64::NAN, 0.0)),
        Err(GeomError::NonFinite { .. })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// wrap_angle lands in (−π, π], changes x by a multiple of 2π, and is idempotent;
    /// difference is the wrapped difference and b + difference(a, b) ≡ a.
    #[test]
    fn wrap_and_difference_properties(
        x in -50.0f64..50.0,
        a in proptest::collection::vec(-20.0f64..20.0, 3),
        b in proptest::collection::vec(-20.0f64..20.0, 3),
    ) {
        let y = wrap_angle(x);
        prop_assert!(y > -PI && y <= PI, "wrap({x}) = {y}");
        prop_assert!(same_angle(x, y));
        prop_assert!((wrap_angle(y) - y).abs() <= 4.0 * f64::EPSILON);
        let (a, b) = (Vector3::from_vec(a), Vector3::from_vec(b));
        let t = FlatTorus::<3>;
        let w = t.wrap(&a);
        let d = t.difference(&a, &b);
        for i in 0..3 {
            prop_assert!(w[i] > -PI && w[i] <= PI);
            prop_assert!(same_angle(w[i], a[i]));
            prop_assert!(d[i] > -PI && d[i] <= PI);
            prop_assert!(same_angle(b[i] + d[i], a[i]));
        }
        let dc = Circle.difference(&Vector1::new(a[0]), &Vector1::new(b[0]));
        prop_assert_eq!(dc[0], d[0]);
    }

    /// PolarToCartesian: inverse ∘ value = id (θ ∈ (−π, π)), value ∘ inverse = id, AD Jacobian
    /// = closed form = central differences, Euclidean metric pulls back to the polar metric,
    /// pull_vector inverts push_forward.
    #[test]
    fn polar_to_cartesian_transition(
        r in 0.1f64..5.0,
        th in -3.1f64..3.1,
        p in proptest::collection::vec(-5.0f64..5.0, 2),
        v in proptest::collection::vec(-2.0f64..2.0, 2),
    ) {
        let q = Vector2::new(r, th);
        let phi = PolarToCartesian;
        let x = phi.value(&q);
        prop_assert!((x - Vector2::new(r * th.cos(), r * th.sin())).norm() <= 1e-14 * r);
        prop_assert!((phi.inverse(&x) - q).norm() <= 1e-13 * (1.0 + r), "round trip {}", phi.inverse(&x));
        let p = Vector2::from_vec(p);
        prop_assume!(p.norm() > 1e-3);
        prop_assert!((phi.value(&phi.inverse(&p)) - p).norm() <= 1e-13 * (1.0 + p.norm()));
        let (_, jac) = phi.jacobian(&q);
        let closed = Matrix2::new(th.cos(), -r * th.sin(), th.sin(), r * th.cos());
        prop_assert!((jac - closed).amax() <= 1e-14 * (1.0 + r));
        prop_assert!((jac - fd_jacobian(&phi, &q, 1e-6)).amax() <= 1e-8 * (1.0 + r));
        let g_cart = Euclidean::<2>.at(&x).unwrap();
        let pulled = phi.pull_back(&q, &g_cart);
        prop_assert!((pulled - Polar.at(&q).unwrap()).amax() <= 1e-13 * (1.0 + r * r));
        let v = Vector2::from_vec(v);
        let (y, w) = phi.push_forward(&q, &v);
        prop_assert!((y - x).norm() <= 1e-15 * (1.0 + r));
        prop_assert!((w - jac * v).norm() <= 1e-13 * (1.0 + r) * (1.0 + v.norm()));
        let back = phi.pull_vector(&x, &w);
        prop_assert!((back - v).norm() <= 1e-12 * (1.0 + v.norm()) * (1.0 + 1.0 / r), "{back} vs {v}");
    }

    /// SphericalToStereographic: the same checks, plus the stereographic metric pulls back to the
    /// spherical one and the transition agrees with the two embeddings (same point of the sphere).
    #[test]
    fn spherical_to_stereographic_transition(
        radius in 0.5f64..2.0,
        th in 0.05f64..3.09,
        ph in -3.1f64..3.1,
        v in proptest::collection::vec(-2.0f64..2.0, 2),
    ) {
        let q = Vector2::new(th, ph);
        let phi = SphericalToStereographic { radius };
        let x = phi.value(&q);
        let rho = radius / (0.5 * th).tan();
        prop_assert!((x - Vector2::new(rho * ph.cos(), rho * ph.sin())).norm() <= 1e-13 * (1.0 + rho));
        prop_assert!((phi.inverse(&x) - q).norm() <= 1e-12, "round trip {}", phi.inverse(&x));
        prop_assert!((phi.value(&phi.inverse(&x)) - x).norm() <= 1e-12 * (1.0 + rho));
        // Both charts describe the same point of the embedded sphere.
        let e1 = SphereSpherical::new(radius).value(&q);
        let e2 = SphereStereographic::new(radius).value(&x);
        prop_assert!((e1 - e2).norm() <= 1e-12 * radius, "{e1} vs {e2}");
        let (_, jac) = phi.jacobian(&q);
        let fd = fd_jacobian(&phi, &q, 1e-6);
        prop_assert!((jac - fd).amax() <= 1e-7 * (1.0 + jac.amax()), "AD {jac} vs FD {fd}");
        let g_b = SphereStereographic::new(radius).at(&x).unwrap();
        let pulled = phi.pull_back(&q, &g_b);
        let g_a = SphereSpherical::new(radius).at(&q).unwrap();
        prop_assert!((pulled - g_a).amax() <= 1e-11 * radius * radius, "{pulled} vs {g_a}");
        let as_metric = Pullback::new(phi, SphereStereographic::new(radius)).at(&q).unwrap();
        prop_assert!((as_metric - g_a).amax() <= 1e-11 * radius * radius);
        let v = Vector2::from_vec(v);
        let (_, w) = phi.push_forward(&q, &v);
        let back = phi.pull_vector(&x, &w);
        prop_assert!((back - v).norm() <= 1e-10 * (1.0 + v.norm()), "{back} vs {v}");
    }

    /// second_jet: value and Jacobian equal `jacobian`, and each component Hessian equals central
    /// differences of the AD Jacobian.
    #[test]
    fn second_jet_matches_finite_differences(
        radius in 0.5f64..2.0,
        th in 0.3f64..2.8,
        ph in -3.1f64..3.1,
    ) {
        let q = Vector2::new(th, ph);
        let phi = SphericalToStereographic { radius };
        let (val, jac, hess) = second_jet(&phi, &q);
        let (val1, jac1) = phi.jacobian(&q);
        prop_assert!((val - val1).amax() <= 1e-14 * (1.0 + val.amax()));
        prop_assert!((jac - jac1).amax() <= 1e-13 * (1.0 + jac.amax()));
        let h = 1e-5;
        for j in 0..2 {
            let mut e = Vector2::zeros();
            e[j] = h;
            let dj = (phi.jacobian(&(q + e)).1 - phi.jacobian(&(q - e)).1) / (2.0 * h);
            for c in 0..2 {
                for i in 0..2 {
                    // ∂ⱼ (∂ᵢ φᶜ)
                    prop_assert!((hess[c][(i, j)] - dj[(c, i)]).abs() <= 1e-6 * (1.0 + hess[c].amax()),
                        "∂_{i}∂_{j}φ^{c}: {} vs FD {}", hess[c][(i, j)], dj[(c, i)]);
                }
            }
            prop_assert!((hess[0] - hess[0].transpose()).amax() <= 1e-12 * (1.0 + hess[0].amax()));
        }
        let (_, _, hp) = second_jet(&PolarToCartesian, &Vector2::new(radius, ph));
        // x = r cos θ: ∂r∂θ x = −sin θ, ∂θ∂θ x = −r cos θ; y = r sin θ: ∂r∂θ y = cos θ, ∂θ∂θ y = −r sin θ.
        let ex = Matrix2::new(0.0, -ph.sin(), -ph.sin(), -radius * ph.cos());
        let ey = Matrix2::new(0.0, ph.cos(), ph.cos(), -radius * ph.sin());
        prop_assert!((hp[0] - ex).amax() <= 1e-14 && (hp[1] - ey).amax() <= 1e-14);
    }

    /// Induced metrics of the embeddings, three ways: closed form, AD pullback and the
    /// finite-difference Jacobian Jᵀ J (and the crates' own closed-form metrics).
    #[test]
    fn induced_metrics_of_embeddings(
        radius in 0.3f64..3.0,
        th in 0.1f64..3.04,
        ph in -PI..PI,
        big_r in 1.5f64..4.0,
        r in 0.2f64..1.4,
        u in -PI..PI,
        x in -4.0f64..4.0,
        y in -4.0f64..4.0,
    ) {
        let h = 1e-6;
        // sphere, spherical chart: r² diag(1, sin²θ)
        let sphere = SphereSpherical::new(radius);
        let q = Vector2::new(th, ph);
        let closed = Matrix2::new(radius * radius, 0.0, 0.0, (radius * th.sin()).powi(2));
        let ad = Pullback::induced(sphere).at(&q).unwrap();
        let jf = fd_jacobian(&sphere, &q, h);
        let fd = jf.transpose() * jf;
        let tol = 1e-12 * (1.0 + radius * radius);
        prop_assert!((ad - closed).amax() <= tol, "AD {ad} vs {closed}");
        prop_assert!((fd - closed).amax() <= 1e-8 * (1.0 + radius * radius), "FD {fd} vs {closed}");
        prop_assert!((sphere.at(&q).unwrap() - closed).amax() <= tol);
        // embedded torus: diag((R + r cos v)², r²)
        let torus = EmbeddedTorus::new(big_r, r);
        let q = Vector2::new(u, ph);
        let w = big_r + r * ph.cos();
        let closed = Matrix2::new(w * w, 0.0, 0.0, r * r);
        let ad = Pullback::induced(torus).at(&q).unwrap();
        let jf = fd_jacobian(&torus, &q, h);
        let fd = jf.transpose() * jf;
        let tol = 1e-12 * (1.0 + w * w);
        prop_assert!((ad - closed).amax() <= tol, "AD {ad} vs {closed}");
        prop_assert!((fd - closed).amax() <= 1e-8 * (1.0 + w * w), "FD {fd} vs {closed}");
        prop_assert!((torus.at(&q).unwrap() - closed).amax() <= tol);
        // sphere, stereographic chart: 4r⁴ / (r² + x² + y²)² I
        let stereo = SphereStereographic::new(radius);
        let p = Vector2::new(x * radius, y * radius);
        let c = 4.0 * radius.powi(4) / (radius * radius + p.norm_squared()).powi(2);
        let closed = Matrix2::new(c, 0.0, 0.0, c);
        let ad = Pullback::induced(stereo).at(&p).unwrap();
        let jf = fd_jacobian(&stereo, &p, h * radius);
        let fd = jf.transpose() * jf;
        prop_assert!((ad - closed).amax() <= 1e-12 * (1.0 + c), "AD {ad} vs {closed}");
        prop_assert!((fd - closed).amax() <= 1e-8 * (1.0 + c), "FD {fd} vs {closed}");
        prop_assert!((stereo.at(&p).unwrap() - closed).amax() <= 1e-12 * (1.0 + c));
        // and the stereographic embedding lands on the sphere of radius r
        prop_assert!((stereo.value(&p).norm() - radius).abs() <= 1e-12 * radius);
    }

    /// metric_fn!: the embedded torus metric written inline equals EmbeddedTorus's, including
    /// its derivatives (Christoffel symbols and curvature, which evaluate it on dual numbers).
    #[test]
    fn metric_fn_builds_the_torus_metric(
        big_r in 1.5f64..4.0,
        r in 0.2f64..1.4,
        u in -PI..PI,
        v in -PI..PI,
    ) {
        let inline = metric_fn!(<T, 2> [big_r: f64, r: f64] |q| {
            let w = T::from(big_r) + T::from(r) * q[1].cos();
            Matrix2::new(w * w, T::zero(), T::zero(), T::from(r * r))
        });
        let torus = EmbeddedTorus::new(big_r, r);
        let q = Vector2::new(u, v);
        prop_assert!((inline.at(&q).unwrap() - torus.at(&q).unwrap()).amax() <= 1e-14 * (big_r + r).powi(2));
        let (a, b) = (
            LeviCivita::at(&inline, &q).unwrap().christoffel(),
            LeviCivita::at(&torus, &q).unwrap().christoffel(),
        );
        for k in 0..2 {
            prop_assert!((a.second[k] - b.second[k]).amax() <= 1e-13 * (1.0 + b.second[k].amax()));
        }
        let expect = v.cos() / (r * (big_r + r * v.cos()));
        let k = Curvature::at(&inline, &q).unwrap().gaussian();
        prop_assert!((k - expect).abs() <= 1e-10 * (1.0 + expect.abs()));
    }
}
