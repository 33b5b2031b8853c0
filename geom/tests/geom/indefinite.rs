//! Calculus and factorizations with metrics of any signature (issue 14): gradients, the
//! gradient field and `Metric::factor` on Minkowski and Schwarzschild, against closed forms.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_geom::calculus::{self, GradientField};
use covariant_geom::spaces::{Minkowski, Schwarzschild, SphereSpherical};
use covariant_geom::{GeomError, LeviCivita, Metric, Real, ScalarField, SmoothMap};
use nalgebra::{Matrix4, SVector, Vector2, Vector4};
use std::f64::consts::FRAC_PI_2;

/// `f = t² x + z sin y` on Minkowski space.
struct Polynomial;
impl ScalarField<4> for Polynomial {
    fn eval<T: Real>(&self, q: &SVector<T, 4>) -> T {
        q[0] * q[0] * q[1] + q[3] * q[2].sin()
    }
}

#[test]
fn minkowski_gradient_is_eta_times_the_differential() {
    let eta = Matrix4::from_diagonal(&Vector4::new(-1.0, 1.0, 1.0, 1.0));
    let q: Vector4<f64> = Vector4::new(0.7, -1.3, 0.4, 2.1);
    let (t, x, y, z) = (q[0], q[1], q[2], q[3]);
    // ∂f and the coordinate Hessian by hand
    let df = Vector4::new(2.0 * t * x, t * t, z * y.cos(), y.sin());
    let d2f = Matrix4::new(
        2.0 * x,
        2.0 * t,
        0.0,
        0.0,
        2.0 * t,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        -z * y.sin(),
        y.cos(),
        0.0,
        0.0,
        y.cos(),
        0.0,
    );
    let expected = eta * df; // ηⁱʲ ∂ⱼ f (η⁻¹ = η)
    let grad = calculus::gradient(&Minkowski::<4>, &Polynomial, &q).unwrap();
    assert_relative_eq!(grad, expected, max_relative = 1e-15);
    // the gradient field: its value, and its AD Jacobian η D²f (flat, Cartesian: no Γ)
    let field = GradientField {
        metric: &Minkowski::<4>,
        f: &Polynomial,
    };
    assert_relative_eq!(field.value(&q), expected, max_relative = 1e-15);
    let (value, jacobian) = field.jacobian(&q);
    assert_relative_eq!(value, expected, max_relative = 1e-15);
    assert_relative_eq!(jacobian, eta * d2f, epsilon = 1e-14);
    // the covariant Hessian of a flat Cartesian chart is the coordinate Hessian
    assert_relative_eq!(
        calculus::hessian(&Minkowski::<4>, &Polynomial, &q).unwrap(),
        d2f,
        epsilon = 1e-14
    );
}

/// `f = t + r² cos θ` on Schwarzschild spacetime.
struct TimePlusHeight;
impl ScalarField<4> for TimePlusHeight {
    fn eval<T: Real>(&self, q: &SVector<T, 4>) -> T {
        q[0] + q[1] * q[1] * q[2].cos()
    }
}

#[test]
fn schwarzschild_gradient_field_against_the_closed_form() {
    let m = 1.0;
    let bh = Schwarzschild::new(m);
    let q: Vector4<f64> = Vector4::new(0.3, 5.0, 1.1, 0.4);
    let (r, th) = (q[1], q[2]);
    // g⁻¹ = diag(−r/(r − 2M), (r − 2M)/r, 1/r², 1/(r² sin²θ)), df = (1, 2r cos θ, −r² sin θ, 0)
    let expected = Vector4::new(
        -r / (r - 2.0 * m),
        2.0 * (r - 2.0 * m) * th.cos(),
        -th.sin(),
        0.0,
    );
    let grad = calculus::gradient(&bh, &TimePlusHeight, &q).unwrap();
    assert_relative_eq!(grad, expected, max_relative = 1e-14);
    let field = GradientField {
        metric: &bh,
        f: &TimePlusHeight,
    };
    let (value, jacobian) = field.jacobian(&q);
    assert_relative_eq!(value, expected, max_relative = 1e-14);
    let mut d = Matrix4::zeros();
    d[(0, 1)] = 2.0 * m / (r - 2.0 * m).powi(2);
    d[(1, 1)] = 2.0 * th.cos();
    d[(1, 2)] = -2.0 * (r - 2.0 * m) * th.sin();
    d[(2, 2)] = -th.cos();
    assert_relative_eq!(jacobian, d, epsilon = 1e-13);
    // second derivatives through the nested duals: the push-forward of a direction
    let w = Vector4::new(0.2, -0.5, 0.3, 1.0);
    let (_, dw) = field.push_forward(&q, &w);
    assert_relative_eq!(dw, d * w, epsilon = 1e-13);
}

#[test]
fn gradients_at_a_degenerate_point_are_typed_errors_or_nan() {
    // r = 2M: g_tt = 0 and g_rr infinite
    let bh = Schwarzschild::new(1.0);
    let q = Vector4::new(0.0, 2.0, FRAC_PI_2, 0.0);
    assert!(calculus::gradient(&bh, &TimePlusHeight, &q).is_err());
    let field = GradientField {
        metric: &bh,
        f: &TimePlusHeight,
    };
    assert!(field.value(&q).iter().all(|x| x.is_nan()));
}

#[test]
fn metric_factor_and_cholesky_for_any_signature() {
    let bh = Schwarzschild::new(1.0);
    let q = Vector4::new(0.0, 6.0, 1.0, 0.5);
    let (g, f) = bh.factor(&q).unwrap();
    assert_eq!(g, bh.at(&q).unwrap());
    assert_eq!(f.negative(), 1);
    assert!(f.cholesky().is_none());
    let b = Vector4::new(1.0, -2.0, 0.5, 3.0);
    assert_relative_eq!(g * f.solve(&b), b, max_relative = 1e-14);
    // the connection's Cholesky factor is a typed answer: none for a Lorentzian metric
    assert!(LeviCivita::at(&bh, &q).unwrap().cholesky().is_none());
    let s = SphereSpherical::unit();
    let p = Vector2::new(0.8, 0.1);
    let l = LeviCivita::at(&s, &p).unwrap().cholesky().unwrap();
    assert_abs_diff_eq!(l * l.transpose(), s.at(&p).unwrap(), epsilon = 1e-15);
    let (_, fs) = s.factor(&p).unwrap();
    assert_abs_diff_eq!(fs.cholesky().unwrap(), l, epsilon = 1e-15);
    // a Riemannian metric found indefinite, and a Lorentzian one at the horizon, are errors
    assert!(matches!(
        s.factor(&Vector2::new(0.0, 0.0)),
        Err(GeomError::NotPositiveDefinite { .. })
    ));
    assert!(bh.factor(&Vector4::new(0.0, 2.0, 1.0, 0.0)).is_err());
}
