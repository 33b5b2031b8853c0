//! Closed-form exp, log, distance and differentials on S² (unit vectors) and SO(3), against
//! identities, nalgebra's independent Rodrigues formula and automatic differentiation.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_geom::spaces::{S2, SO3};
use nalgebra::{Matrix3, Rotation3, Vector3};
use num_dual::Dual64;
use proptest::prelude::*;
use std::f64::consts::PI;

fn unit(v: Vector3<f64>) -> Vector3<f64> {
    v / v.norm()
}

fn vec3() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

proptest! {
    #[test]
    fn s2_exp_and_log_are_inverse(a in vec3(), b in vec3()) {
        prop_assume!(a.norm() > 0.1 && b.norm() > 0.1);
        let (p, q) = (unit(a), unit(b));
        prop_assume!(p.dot(&q) > -0.999);
        let v = S2::log(&p, &q).unwrap();
        prop_assert!(v.dot(&p).abs() < 1e-14); // tangent
        prop_assert!((S2::exp(&p, &v) - q).norm() < 1e-13);
        prop_assert!((v.norm() - S2::distance(&p, &q)).abs() < 1e-13);
        prop_assert!((S2::distance(&p, &q) - p.dot(&q).clamp(-1.0, 1.0).acos()).abs() < 1e-7);
        // log ∘ exp = id for |v| < π
        let w = S2::project_tangent(&p, &b) * 2.0;
        prop_assume!(w.norm() < PI - 1e-3);
        prop_assert!((S2::log(&p, &S2::exp(&p, &w)).unwrap() - w).norm() < 1e-12);
    }

    #[test]
    fn s2_exp_differential_matches_ad(a in vec3(), b in vec3(), c in vec3()) {
        prop_assume!(a.norm() > 0.1);
        let p = unit(a);
        let v = S2::project_tangent(&p, &b) * 1.5;
        let dv = S2::project_tangent(&p, &c);
        let pd = p.map(Dual64::from);
        let vd = Vector3::from_fn(|i, _| Dual64::new(v[i], dv[i]));
        let ad = S2::exp_generic(&pd, &vd).map(|x| x.eps);
        prop_assert!((S2::exp_differential(&p, &v) * dv - ad).norm() < 1e-13);
    }

    #[test]
    fn so3_exp_matches_nalgebra_and_log_inverts_it(w in vec3(), s in 0.0f64..3.0) {
        prop_assume!(w.norm() > 1e-3);
        let w = unit(w) * s; // angles up to 3 < π
        let r = SO3::exp(&w);
        prop_assert!((r.matrix() - Rotation3::new(w).matrix()).norm() < 1e-14);
        prop_assert!((SO3::log(&r) - w).norm() < 1e-12);
        prop_assert!((SO3::distance(&Rotation3::identity(), &r) - s).abs() < 1e-12);
    }

    #[test]
    fn so3_right_jacobian_matches_ad_and_its_inverse(w in vec3(), d in vec3(), s in 0.0f64..3.0) {
        prop_assume!(w.norm() > 1e-3);
        let w = unit(w) * s;
        // d/dε exp(ω + ε δ) = exp(ω) hat(J_r(ω) δ)
        let wd = Vector3::from_fn(|i, _| Dual64::new(w[i], d[i]));
        let ad = SO3::exp_matrix(&wd).map(|x| x.eps);
        let closed = SO3::exp(&w).matrix() * SO3::hat(&(SO3::right_jacobian(&w) * d));
        prop_assert!((ad - closed).norm() < 1e-13);
        // and from the left: exp(J_l δ) exp(ω), with J_l = R J_r
        let left = SO3::hat(&(SO3::left_jacobian(&w) * d)) * SO3::exp(&w).matrix();
        prop_assert!((ad - left).norm() < 1e-13);
        prop_assert!((SO3::left_jacobian(&w) - SO3::exp(&w).matrix() * SO3::right_jacobian(&w)).norm() < 1e-13);
        prop_assert!((SO3::right_jacobian_inverse(&w) * SO3::right_jacobian(&w) - Matrix3::identity()).norm() < 1e-12);
        prop_assert!((SO3::left_jacobian_inverse(&w) * SO3::left_jacobian(&w) - Matrix3::identity()).norm() < 1e-12);
    }

    #[test]
    fn so3_distance_is_bi_invariant(a in vec3(), b in vec3(), c in vec3()) {
        let (r, s, t) = (SO3::exp(&(a * 2.0)), SO3::exp(&(b * 2.0)), SO3::exp(&(c * 2.0)));
        let d = SO3::distance(&r, &s);
        prop_assert!((SO3::distance(&(t * r), &(t * s)) - d).abs() < 1e-12);
        prop_assert!((SO3::distance(&(r * t), &(s * t)) - d).abs() < 1e-12);
        prop_assert!((SO3::distance(&s, &r) - d).abs() < 1e-12);
        prop_assert!((SO3::exp_at(&r, &SO3::log_at(&r, &s)).matrix() - s.matrix()).norm() < 1e-12);
    }
}

#[test]
fn so3_log_near_zero_and_at_a_half_turn() {
    for w in [
        Vector3::new(1e-9, -2e-9, 3e-10),
        Vector3::zeros(),
        Vector3::new(3e-5, 1e-5, -2e-5),
    ] {
        assert_abs_diff_eq!(
            SO3::log(&SO3::exp(&w)),
            w,
            epsilon = 1e-20 + 1e-12 * w.norm()
        );
    }
    for axis in [
        Vector3::x(),
        unit(Vector3::new(1.0, -2.0, 0.5)),
        unit(Vector3::new(-0.3, 0.1, -1.0)),
    ] {
        for th in [PI - 1e-3, PI - 1e-6, PI - 1e-9] {
            let w = axis * th;
            assert_abs_diff_eq!(SO3::log(&SO3::exp(&w)), w, epsilon = 1e-8);
        }
        // exactly π: ±axis are both logarithms; exp ∘ log = id either way
        let r = SO3::exp(&(axis * PI));
        let l = SO3::log(&r);
        assert_relative_eq!(l.norm(), PI, max_relative = 1e-12);
        assert_abs_diff_eq!(l.cross(&axis).norm(), 0.0, epsilon = 1e-7);
        assert_abs_diff_eq!(SO3::exp(&l).matrix(), r.matrix(), epsilon = 1e-12);
    }
}

#[test]
fn so3_log_differential_is_the_inverse_right_jacobian() {
    let w = Vector3::new(0.4, -1.1, 0.8);
    let d = Vector3::new(0.3, 0.2, -0.5);
    let eps = 1e-6;
    let r = SO3::exp(&w);
    let fd = (SO3::log(&(r * SO3::exp(&(d * eps)))) - SO3::log(&(r * SO3::exp(&(-d * eps)))))
        / (2.0 * eps);
    assert_abs_diff_eq!(fd, SO3::right_jacobian_inverse(&w) * d, epsilon = 1e-8);
}

#[test]
fn s2_log_of_antipodes_and_of_coincident_points() {
    let p = unit(Vector3::new(0.2, -0.5, 0.8));
    assert!(S2::log(&p, &-p).is_err());
    assert_abs_diff_eq!(S2::log(&p, &p).unwrap(), Vector3::zeros(), epsilon = 1e-15);
    // nearly antipodal but not quite: still a logarithm, of length close to π
    let q = unit(-p + Vector3::new(1e-6, 0.0, 0.0));
    let v = S2::log(&p, &q).unwrap();
    assert_relative_eq!(v.norm(), S2::distance(&p, &q), max_relative = 1e-12);
    assert_abs_diff_eq!(S2::exp(&p, &v), q, epsilon = 1e-12);
    let _ = Rotation3::<f64>::identity();
}
