//! Gradients, covariant Hessians and the musical isomorphisms, against closed forms, finite
//! differences and second derivatives along geodesics.

use super::strategies::{RandomMetric, point, random_metric};
use covariant_geom::calculus::{self, GradientField};
use covariant_geom::connection::exp;
use covariant_geom::spaces::{PoincareHalfPlane, Polar, SphereSpherical};
use covariant_geom::{GeomError, Metric, Real, ScalarField, SmoothMap};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use proptest::prelude::*;
use std::f64::consts::PI;

/// Number of trigonometric terms of a random field.
const K: usize = 3;

/// A random smooth scalar field
/// `f(q) = Σₖ αₖ sin(βₖ·q + γₖ) + ½ qᵀ Q q + bᵀ q` (`Q` symmetric).
#[derive(Clone, Debug)]
struct RandomField<const N: usize> {
    amp: [f64; K],
    freq: [SVector<f64, N>; K],
    phase: [f64; K],
    quad: SMatrix<f64, N, N>,
    lin: SVector<f64, N>,
}

impl<const N: usize> ScalarField<N> for RandomField<N> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        let mut f = T::zero();
        for k in 0..K {
            let mut arg = T::from(self.phase[k]);
            for (qi, bi) in q.iter().zip(self.freq[k].iter()) {
                arg += *qi * *bi;
            }
            f += arg.sin() * self.amp[k];
        }
        for i in 0..N {
            f += q[i] * self.lin[i];
            for j in 0..N {
                f += q[i] * q[j] * (0.5 * self.quad[(i, j)]);
            }
        }
        f
    }
}

fn random_field<const N: usize>() -> impl Strategy<Value = RandomField<N>> {
    use proptest::collection::vec;
    (
        vec(-1.0f64..1.0, K),
        vec(-1.5f64..1.5, K * N),
        vec(-PI..PI, K),
        vec(-1.0f64..1.0, N * N),
        vec(-1.0f64..1.0, N),
    )
        .prop_map(|(amp, freq, phase, quad, lin)| {
            let m = SMatrix::<f64, N, N>::from_iterator(quad);
            RandomField {
                amp: std::array::from_fn(|k| amp[k]),
                freq: std::array::from_fn(|k| SVector::from_fn(|i, _| freq[k * N + i])),
                phase: std::array::from_fn(|k| phase[k]),
                quad: (m + m.transpose()) * 0.5,
                lin: SVector::from_iterator(lin),
            }
        })
}

/// A field with a critical point at `p`, `y = q − p`:
/// `f = ½ yᵀ Q y + Σₖ αₖ cos(βₖ·y) + (c·y)³`, whose coordinate Hessian at `p` is
/// `Q − Σₖ αₖ βₖ βₖᵀ` in closed form.
#[derive(Clone, Debug)]
struct CriticalField<const N: usize> {
    p: SVector<f64, N>,
    quad: SMatrix<f64, N, N>,
    amp: [f64; K],
    freq: [SVector<f64, N>; K],
    cubic: SVector<f64, N>,
}

impl<const N: usize> CriticalField<N> {
    fn hessian_at_p(&self) -> SMatrix<f64, N, N> {
        let mut h = self.quad;
        for k in 0..K {
            h -= self.freq[k] * self.freq[k].transpose() * self.amp[k];
        }
        h
    }
}

impl<const N: usize> ScalarField<N> for CriticalField<N> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        let y = SVector::<T, N>::from_fn(|i, _| q[i] - self.p[i]);
        let mut f = T::zero();
        for i in 0..N {
            for j in 0..N {
                f += y[i] * y[j] * (0.5 * self.quad[(i, j)]);
            }
        }
        for k in 0..K {
            let mut arg = T::zero();
            for (yi, bi) in y.iter().zip(self.freq[k].iter()) {
                arg += *yi * *bi;
            }
            f += arg.cos() * self.amp[k];
        }
        let mut cy = T::zero();
        for (yi, ci) in y.iter().zip(self.cubic.iter()) {
            cy += *yi * *ci;
        }
        f + cy * cy * cy
    }
}

fn critical_field<const N: usize>() -> impl Strategy<Value = CriticalField<N>> {
    use proptest::collection::vec;
    (
        point::<N>(1.5),
        vec(-1.0f64..1.0, N * N),
        vec(-1.0f64..1.0, K),
        vec(-1.5f64..1.5, K * N),
        point::<N>(1.0),
    )
        .prop_map(|(p, quad, amp, freq, cubic)| {
            let m = SMatrix::<f64, N, N>::from_iterator(quad);
            CriticalField {
                p,
                quad: (m + m.transpose()) * 0.5,
                amp: std::array::from_fn(|k| amp[k]),
                freq: std::array::from_fn(|k| SVector::from_fn(|i, _| freq[k * N + i])),
                cubic,
            }
        })
}

/// `f = a x² + b xy + c y² + d x + e y` written in polar coordinates `(r, θ)`.
#[derive(Clone, Copy, Debug)]
struct PolarQuadratic {
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    e: f64,
}

impl ScalarField<2> for PolarQuadratic {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T {
        let (s, co) = q[1].sin_cos();
        let x = q[0] * co;
        let y = q[0] * s;
        x * x * self.a + x * y * self.b + y * y * self.c + x * self.d + y * self.e
    }
}

impl PolarQuadratic {
    /// The Euclidean Hessian in Cartesian coordinates.
    fn cartesian_hessian(&self) -> Matrix2<f64> {
        Matrix2::new(2.0 * self.a, self.b, self.b, 2.0 * self.c)
    }
}

/// `∂(x, y)/∂(r, θ)`.
fn polar_jacobian(r: f64, theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(c, -r * s, s, r * c)
}

/// Scale of a vector or matrix for relative tolerances.
fn scale(x: f64) -> f64 {
    1.0 + x.abs()
}

/// `f(exp_q(t x))`, the field along the geodesic with initial velocity `x`.
fn along_geodesic<const N: usize>(
    g: &RandomMetric<N>,
    f: &RandomField<N>,
    q: &SVector<f64, N>,
    x: &SVector<f64, N>,
    t: f64,
) -> f64 {
    f.value(&exp(g, q, &(x * t), 1e-13).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// `df(X) = g(grad f, X)`, with `df(X)` also by a central difference of `f` along `X`.
    #[test]
    fn differential_is_metric_dual_of_gradient(
        g in random_metric::<3>(),
        f in random_field::<3>(),
        q in point::<3>(1.5),
        x in point::<3>(1.0),
    ) {
        let grad = calculus::gradient(&g, &f, &q).unwrap();
        let lhs = g.inner(&q, &grad, &x);
        let (_, df) = f.differential(&q);
        let ad = df.dot(&x);
        let h = 1e-5;
        let fd = (f.value(&(q + x * h)) - f.value(&(q - x * h))) / (2.0 * h);
        let s = 1.0 + df.norm() * x.norm();
        prop_assert!((lhs - ad).abs() <= 1e-11 * s, "g(grad f, X) = {lhs}, df(X) = {ad}");
        prop_assert!((lhs - fd).abs() <= 1e-8 * s, "g(grad f, X) = {lhs}, finite difference {fd}");
        // G grad f = df, with G evaluated directly.
        prop_assert!((g.matrix(&q) * grad - df).norm() <= 1e-11 * (1.0 + df.norm()));
    }

    /// `Hess f(X, X) = (f ∘ γ)''(0)` for the geodesic `γ` with `γ'(0) = X`: the second difference
    /// of `f` along geodesics from the exponential map, Richardson-extrapolated. Also symmetric.
    #[test]
    fn hessian_is_second_derivative_along_geodesics(
        g in random_metric::<3>(),
        f in random_field::<3>(),
        q in point::<3>(1.0),
        x in point::<3>(1.0),
    ) {
        let hess = calculus::hessian(&g, &f, &q).unwrap();
        prop_assert!((hess - hess.transpose()).amax() <= 1e-13 * scale(hess.amax()));
        let f0 = f.value(&q);
        let second = |h: f64| {
            (along_geodesic(&g, &f, &q, &x, h) - 2.0 * f0 + along_geodesic(&g, &f, &q, &x, -h)) / (h * h)
        };
        // two levels of Richardson extrapolation remove the h² and h⁴ terms
        let h = 0.02;
        let (d1, d2, d4) = (second(h), second(h / 2.0), second(h / 4.0));
        let (r1, r2) = ((4.0 * d2 - d1) / 3.0, (4.0 * d4 - d2) / 3.0);
        let richardson = (16.0 * r2 - r1) / 15.0;
        let expected = (hess * x).dot(&x);
        prop_assert!(
            (expected - richardson).abs() <= 1e-7 * (1.0 + hess.norm() * x.norm_squared()),
            "Hess f(X, X) = {expected}, along the geodesic {richardson}"
        );
    }

    /// At a critical point the covariant Hessian is the coordinate Hessian, whatever the metric,
    /// and both equal the closed form `Q − Σ αₖ βₖ βₖᵀ`.
    #[test]
    fn hessian_at_critical_point_is_coordinate_hessian(
        g in random_metric::<3>(),
        f in critical_field::<3>(),
    ) {
        let expected = f.hessian_at_p();
        let (_, df, d2f) = f.hessian(&f.p);
        prop_assert!(df.norm() <= 1e-14);
        prop_assert!((d2f - expected).amax() <= 1e-12 * scale(expected.amax()));
        let cov = calculus::hessian(&g, &f, &f.p).unwrap();
        prop_assert!((cov - expected).amax() <= 1e-12 * scale(expected.amax()), "{cov} vs {expected}");
        prop_assert!(calculus::gradient(&g, &f, &f.p).unwrap().norm() <= 1e-13);
    }

    /// On the Euclidean plane in polar coordinates the covariant Hessian is the Cartesian
    /// Hessian pulled back, `Jᵀ H_cart J`; the linear terms (zero Euclidean Hessian, nonzero
    /// polar coordinate Hessian) exercise the Christoffel term.
    #[test]
    fn polar_hessian_is_pulled_back_cartesian_hessian(
        a in -2.0f64..2.0, b in -2.0f64..2.0, c in -2.0f64..2.0, d in -2.0f64..2.0, e in -2.0f64..2.0,
        r in 0.2f64..3.0,
        theta in -PI..PI,
    ) {
        let f = PolarQuadratic { a, b, c, d, e };
        let j = polar_jacobian(r, theta);
        let expected = j.transpose() * f.cartesian_hessian() * j;
        let cov = calculus::hessian(&Polar, &f, &Vector2::new(r, theta)).unwrap();
        prop_assert!((cov - expected).amax() <= 1e-12 * scale(expected.amax()), "{cov} vs {expected}");
    }

    /// `ScalarField::differential` and `ScalarField::hessian` against central differences of
    /// the values and of the differential.
    #[test]
    fn coordinate_derivatives_match_finite_differences(
        f in random_field::<3>(),
        q in point::<3>(1.5),
    ) {
        let (v, df, d2f) = f.hessian(&q);
        let (v1, df1) = f.differential(&q);
        prop_assert_eq!(v, f.value(&q));
        prop_assert!((v1 - v).abs() <= 1e-14 * scale(v));
        prop_assert!((df1 - df).norm() <= 1e-13 * (1.0 + df.norm()));
        let e = |i: usize, h: f64| SVector::<f64, 3>::from_fn(|k, _| if k == i { h } else { 0.0 });
        let h1 = 1e-5;
        for i in 0..3 {
            let fd = (f.value(&(q + e(i, h1))) - f.value(&(q - e(i, h1)))) / (2.0 * h1);
            prop_assert!((fd - df[i]).abs() <= 1e-8 * (1.0 + df.norm()), "∂{i} f: {} vs {fd}", df[i]);
            let dfd = (f.differential(&(q + e(i, h1))).1 - f.differential(&(q - e(i, h1))).1) / (2.0 * h1);
            for j in 0..3 {
                prop_assert!((dfd[j] - d2f[(j, i)]).abs() <= 1e-7 * scale(d2f.amax()));
            }
        }
        // second differences of the values alone
        let h2 = 1e-4;
        for i in 0..3 {
            for j in 0..3 {
                let fd = (f.value(&(q + e(i, h2) + e(j, h2))) - f.value(&(q + e(i, h2) - e(j, h2)))
                    - f.value(&(q - e(i, h2) + e(j, h2)))
                    + f.value(&(q - e(i, h2) - e(j, h2))))
                    / (4.0 * h2 * h2);
                prop_assert!(
                    (fd - d2f[(i, j)]).abs() <= 1e-5 * (scale(d2f.amax()) + v.abs()),
                    "∂{i}∂{j} f: {} vs {fd}", d2f[(i, j)]
                );
            }
        }
    }

    /// `♭` and `♯` are inverse to each other, and `G ω♯ = ω` with `G` evaluated directly.
    #[test]
    fn sharp_and_flat_are_inverse(
        g in random_metric::<3>(),
        q in point::<3>(2.0),
        omega in point::<3>(2.0),
        v in point::<3>(2.0),
    ) {
        let gm = g.matrix(&q);
        let s = calculus::sharp(&g, &q, &omega).unwrap();
        prop_assert!((gm * s - omega).norm() <= 1e-12 * (1.0 + omega.norm()) * scale(gm.norm()));
        let back = calculus::flat(&g, &q, &s).unwrap();
        prop_assert!((back - omega).norm() <= 1e-12 * (1.0 + omega.norm()) * scale(gm.norm()));
        let fl = calculus::flat(&g, &q, &v).unwrap();
        prop_assert!((fl - gm * v).norm() <= 1e-14 * (1.0 + fl.norm()));
        let round = calculus::sharp(&g, &q, &fl).unwrap();
        let inv = gm.try_inverse().unwrap();
        prop_assert!((round - v).norm() <= 1e-11 * (1.0 + v.norm()) * scale(inv.norm() * gm.norm()));
    }

    /// On the Poincaré half-plane `G = I / y²`, so `grad f = y² df`; for
    /// `f = a x² y + b sin(c x) + d y³` in closed form.
    #[test]
    fn half_plane_gradient_closed_form(
        a in -2.0f64..2.0, b in -2.0f64..2.0, c in -2.0f64..2.0, d in -2.0f64..2.0,
        x in -3.0f64..3.0,
        y in 0.1f64..3.0,
    ) {
        #[derive(Clone, Copy)]
        struct F { a: f64, b: f64, c: f64, d: f64 }
        impl ScalarField<2> for F {
            fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T {
                q[0] * q[0] * q[1] * self.a + (q[0] * self.c).sin() * self.b + q[1] * q[1] * q[1] * self.d
            }
        }
        let grad = calculus::gradient(&PoincareHalfPlane, &F { a, b, c, d }, &Vector2::new(x, y)).unwrap();
        let df = Vector2::new(2.0 * a * x * y + b * c * (c * x).cos(), a * x * x + 3.0 * d * y * y);
        let expected = df * (y * y);
        prop_assert!((grad - expected).norm() <= 1e-13 * (1.0 + expected.norm()), "{grad} vs {expected}");
    }

    /// `GradientField` evaluates to `calculus::gradient`, and its AD Jacobian (nested duals)
    /// matches central differences of `calculus::gradient`.
    #[test]
    fn gradient_field_value_and_jacobian(
        g in random_metric::<3>(),
        f in random_field::<3>(),
        q in point::<3>(1.5),
        v in point::<3>(1.0),
    ) {
        let field = GradientField { metric: &g, f: &f };
        let grad = calculus::gradient(&g, &f, &q).unwrap();
        let value = field.value(&q);
        prop_assert!((value - grad).norm() <= 1e-12 * (1.0 + grad.norm()), "{value} vs {grad}");
        let (y, jac) = field.jacobian(&q);
        prop_assert!((y - grad).norm() <= 1e-12 * (1.0 + grad.norm()));
        let h = 1e-5;
        for i in 0..3 {
            let e = SVector::<f64, 3>::from_fn(|k, _| if k == i { h } else { 0.0 });
            let fd = (calculus::gradient(&g, &f, &(q + e)).unwrap()
                - calculus::gradient(&g, &f, &(q - e)).unwrap())
                / (2.0 * h);
            let col = jac.column(i).into_owned();
            prop_assert!((col - fd).norm() <= 1e-7 * scale(jac.norm()), "column {i}: {col} vs {fd}");
        }
        let (y2, dv) = field.push_forward(&q, &v);
        prop_assert!((y2 - grad).norm() <= 1e-12 * (1.0 + grad.norm()));
        prop_assert!((dv - jac * v).norm() <= 1e-12 * scale(jac.norm()) * (1.0 + v.norm()));
    }
}

/// The brief's instance: `f = x² + 3xy` in polar coordinates at a few points, against
/// `Jᵀ [[2, 3], [3, 0]] J`.
#[test]
fn polar_hessian_of_x2_plus_3xy() {
    let f = PolarQuadratic {
        a: 1.0,
        b: 3.0,
        c: 0.0,
        d: 0.0,
        e: 0.0,
    };
    let h_cart = Matrix2::new(2.0, 3.0, 3.0, 0.0);
    for &(r, theta) in &[(1.0, 0.0), (2.0, 0.7), (0.5, -2.5), (3.0, PI), (1.3, 1.9)] {
        let j = polar_jacobian(r, theta);
        let expected = j.transpose() * h_cart * j;
        let cov = calculus::hessian(&Polar, &f, &Vector2::new(r, theta)).unwrap();
        assert!(
            (cov - expected).amax() <= 1e-12 * scale(expected.amax()),
            "at ({r}, {theta}): {cov} vs {expected}"
        );
        // and the coordinate Hessian alone is not the pulled-back one (the Γ term matters)
        let (_, _, d2f) = f.hessian(&Vector2::new(r, theta));
        let (_, df) = f.differential(&Vector2::new(r, theta));
        if df.norm() > 1e-3 {
            assert!(
                (d2f - expected).amax() > 1e-6,
                "at ({r}, {theta}) the Christoffel term vanished"
            );
        }
    }
}

/// Where the metric degenerates (the pole of the spherical chart), the musical maps and the
/// gradient report a typed error.
#[test]
fn sharp_at_degenerate_metric_is_an_error() {
    #[derive(Clone, Copy)]
    struct Height;
    impl ScalarField<2> for Height {
        fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T {
            q[0]
        }
    }
    let pole = Vector2::new(0.0, 0.3);
    let s = SphereSpherical::unit();
    assert!(matches!(
        calculus::sharp(&s, &pole, &Vector2::new(1.0, 1.0)),
        Err(GeomError::NotPositiveDefinite { .. })
    ));
    assert!(matches!(
        calculus::gradient(&s, &Height, &pole),
        Err(GeomError::NotPositiveDefinite { .. })
    ));
    assert!(matches!(
        calculus::hessian(&s, &Height, &pole),
        Err(GeomError::NotPositiveDefinite { .. })
    ));
    // the unchecked gradient field turns the failed factorization into NaN
    let field = GradientField {
        metric: &s,
        f: &Height,
    };
    assert!(field.value(&pole).iter().all(|x| x.is_nan()));
}
