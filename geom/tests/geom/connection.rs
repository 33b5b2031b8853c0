//! The Levi-Civita connection: Christoffel symbols, covariant derivatives, geodesics, the
//! exponential map and parallel transport, against identities, the transformation law of a
//! connection, finite differences and closed forms.

use super::strategies::{RandomMetric, point, random_metric};
use covariant_geom::chart::{second_jet, wrap_angle};
use covariant_geom::connection::{covariant_derivative, exp, geodesic, parallel_transport};
use covariant_geom::integrate::{Method, Trajectory};
use covariant_geom::spaces::{
    EmbeddedTorus, Euclidean, Polar, PolarToCartesian, SphereSpherical, SphereStereographic,
    SphericalToStereographic,
};
use covariant_geom::{Christoffel, LeviCivita, Metric, Real, SmoothMap};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// Central finite differences of the metric matrix: `[∂₀G, …, ∂_{N-1}G]`.
fn fd_partials<G: Metric<N>, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    h: f64,
) -> [SMatrix<f64, N, N>; N] {
    std::array::from_fn(|l| {
        let mut e = SVector::<f64, N>::zeros();
        e[l] = h;
        (metric.matrix(&(q + e)) - metric.matrix(&(q - e))) / (2.0 * h)
    })
}

fn max_abs<const N: usize>(m: &[SMatrix<f64, N, N>; N]) -> f64 {
    m.iter().map(|a| a.amax()).fold(0.0, f64::max)
}

/// The connection transformation law for a chart change `φ: A → B` with Jacobian `jac` and
/// component Hessians `hess[c] = ∂ᵢ∂ⱼφᶜ`:
/// `Γ_Aᵏᵢⱼ = (J⁻¹)ᵏ_c [ Γ_Bᶜₐᵦ Jᵃᵢ Jᵇⱼ + ∂ᵢ∂ⱼφᶜ ]`.
fn transformed_christoffel(
    gamma_b: &Christoffel<2>,
    jac: &Matrix2<f64>,
    hess: &[Matrix2<f64>; 2],
) -> [Matrix2<f64>; 2] {
    let jinv = jac
        .try_inverse()
        .expect("chart change must be a local diffeomorphism");
    std::array::from_fn(|k| {
        Matrix2::from_fn(|i, j| {
            (0..2)
                .map(|c| {
                    let mut inner = hess[c][(i, j)];
                    for a in 0..2 {
                        for b in 0..2 {
                            inner += gamma_b.second[c][(a, b)] * jac[(a, i)] * jac[(b, j)];
                        }
                    }
                    jinv[(k, c)] * inner
                })
                .sum()
        })
    })
}

/// Initial data on the sphere of radius `radius` whose great circle stays away from both poles:
/// g-speed `speed`, heading `alpha` from the southward meridian direction `e_θ`. By Clairaut,
/// `sin θ_min = sin θ₀ |sin α|`, so with `θ₀ ∈ [1, 2.1]`, `|sin α| ≥ 0.71` we get
/// `θ ∈ [0.63, π − 0.63]` along the whole circle.
fn sphere_initial(
    radius: f64,
    th0: f64,
    ph0: f64,
    alpha: f64,
    speed: f64,
) -> (Vector2<f64>, Vector2<f64>) {
    let q0 = Vector2::new(th0, ph0);
    let v0 = Vector2::new(
        speed * alpha.cos() / radius,
        speed * alpha.sin() / (radius * th0.sin()),
    );
    (q0, v0)
}

/// Dormand-Prince at `rtol` with steps capped at `h_max`, so that the Hermite interpolation of a
/// recorded trajectory (cubic in velocity) is accurate to far below the test tolerances.
fn dense_dopri5(rtol: f64, h_max: f64) -> Method {
    match Method::dopri5(rtol) {
        Method::Dopri5(mut opts) => {
            opts.h_max = h_max;
            Method::Dopri5(opts)
        }
        m => m,
    }
}

/// A Cartesian vector field `X = (x² − y, sin(xy) + 1)` on R².
struct FieldX;
impl SmoothMap<2, 2> for FieldX {
    fn eval<T: Real>(&self, p: &SVector<T, 2>) -> SVector<T, 2> {
        Vector2::new(p[0] * p[0] - p[1], (p[0] * p[1]).sin() + T::one())
    }
}

/// A Cartesian vector field `Y = (cos x + y, x y² − 2)` on R².
struct FieldY;
impl SmoothMap<2, 2> for FieldY {
    fn eval<T: Real>(&self, p: &SVector<T, 2>) -> SVector<T, 2> {
        Vector2::new(p[0].cos() + p[1], p[0] * p[1] * p[1] - T::from(2.0))
    }
}

/// A Cartesian vector field expressed in polar coordinates: `J(q)⁻¹ F(Φ(q))` with
/// `J⁻¹ = [[cos θ, sin θ], [−sin θ / r, cos θ / r]]` written out by hand.
struct InPolar<F>(F);
impl<F: SmoothMap<2, 2>> SmoothMap<2, 2> for InPolar<F> {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 2> {
        let (s, c) = q[1].sin_cos();
        let f = self.0.eval(&Vector2::new(q[0] * c, q[0] * s));
        Vector2::new(f[0] * c + f[1] * s, (f[1] * c - f[0] * s) / q[0])
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Γᵏᵢⱼ = Γᵏⱼᵢ, ∂ₖgᵢⱼ = Γᵢₖⱼ + Γⱼₖᵢ with ∂G from central differences (and the AD partials
    /// checked against them), and the two kinds related by Γₖᵢⱼ = gₖₗ Γˡᵢⱼ.
    #[test]
    fn christoffel_torsion_free_and_metric_compatible(
        m in random_metric::<3>(),
        q in point::<3>(2.0),
    ) {
        let lc = LeviCivita::at(&m, &q).unwrap();
        let ch = lc.christoffel();
        let scale = 1.0 + max_abs(&ch.first).max(max_abs(&ch.second));
        for k in 0..3 {
            for i in 0..3 {
                for j in 0..3 {
                    prop_assert!((ch.second[k][(i, j)] - ch.second[k][(j, i)]).abs() <= 1e-13 * scale);
                    prop_assert!((ch.first[k][(i, j)] - ch.first[k][(j, i)]).abs() <= 1e-13 * scale);
                }
            }
        }
        // Central differences, h = 1e-5: truncation ~ h²/6 |∂³G| and rounding ~ ε|G|/h, both
        // below 1e-8 for these metrics (|G| ≲ 20, |∂³G| ≲ 10²).
        let fd = fd_partials(&m, &q, 1e-5);
        let g = m.matrix(&q);
        let gscale = 1.0 + g.amax();
        for (k, (ad, fdk)) in lc.partials().iter().zip(&fd).enumerate() {
            prop_assert!((ad - fdk).amax() <= 1e-7 * gscale, "∂_{k}G: AD {} vs FD {}", ad, fdk);
            for i in 0..3 {
                for j in 0..3 {
                    let compat = ch.first[i][(k, j)] + ch.first[j][(k, i)];
                    prop_assert!((compat - fdk[(i, j)]).abs() <= 1e-7 * gscale,
                        "k={k} i={i} j={j}: Γ_ikj + Γ_jki = {compat}, FD ∂g = {}", fdk[(i, j)]);
                }
            }
        }
        for k in 0..3 {
            let mut lowered = SMatrix::<f64, 3, 3>::zeros();
            for l in 0..3 {
                lowered += ch.second[l] * g[(k, l)];
            }
            prop_assert!((lowered - ch.first[k]).amax() <= 1e-12 * scale * gscale);
        }
    }

    /// The tensor-free contractions equal the contraction of the full tensor, itself checked
    /// against an explicit triple sum in the documented index order.
    #[test]
    fn gamma_contractions_match_the_tensor(
        m in random_metric::<3>(),
        q in point::<3>(2.0),
        v in point::<3>(2.0),
        w in point::<3>(2.0),
    ) {
        let lc = LeviCivita::at(&m, &q).unwrap();
        let ch = lc.christoffel();
        let explicit = |a: &SVector<f64, 3>, b: &SVector<f64, 3>| {
            SVector::<f64, 3>::from_fn(|k, _| {
                let mut s = 0.0;
                for i in 0..3 {
                    for j in 0..3 {
                        s += ch.second[k][(i, j)] * a[i] * b[j];
                    }
                }
                s
            })
        };
        let tol = 1e-12 * (1.0 + max_abs(&ch.second)) * (1.0 + v.norm()) * (1.0 + w.norm());
        let full = ch.contract(&v, &w);
        prop_assert!((full - explicit(&v, &w)).amax() <= tol);
        prop_assert!((lc.gamma(&v, &w) - full).amax() <= tol, "{} vs {}", lc.gamma(&v, &w), full);
        prop_assert!((lc.gamma(&w, &v) - full).amax() <= tol);
        prop_assert!((lc.gamma_vv(&v) - ch.contract(&v, &v)).amax() <= tol);
        let first = SVector::<f64, 3>::from_fn(|k, _| (ch.first[k] * w).dot(&v));
        prop_assert!((lc.gamma_first(&v, &w) - first).amax() <= tol);
    }

    /// Polar coordinates on flat R²: Cartesian Γ = 0, so Γ_polar = J⁻¹ ∂²x/∂q∂q (Hessian by
    /// second-order AD of the transition); also the closed forms Γʳ_θθ = −r, Γᶿ_rθ = 1/r.
    #[test]
    fn polar_christoffel_obeys_the_transformation_law(r in 0.1f64..5.0, th in -PI..PI) {
        let q = Vector2::new(r, th);
        let (p, jac, hess) = second_jet(&PolarToCartesian, &q);
        let cart = LeviCivita::at(&Euclidean::<2>, &p).unwrap().christoffel();
        let expect = transformed_christoffel(&cart, &jac, &hess);
        let polar = LeviCivita::at(&Polar, &q).unwrap().christoffel();
        let tol = 1e-12 * (1.0 + r + 1.0 / r);
        for (got, want) in polar.second.iter().zip(&expect) {
            prop_assert!((got - want).amax() <= tol, "{} vs {}", got, want);
        }
        let closed = [
            Matrix2::new(0.0, 0.0, 0.0, -r),
            Matrix2::new(0.0, 1.0 / r, 1.0 / r, 0.0),
        ];
        for (got, want) in polar.second.iter().zip(&closed) {
            prop_assert!((got - want).amax() <= tol);
        }
    }

    /// Spherical vs stereographic coordinates on the sphere of radius r: both Christoffel
    /// symbols are computed from their own metrics and related by the full transformation law.
    #[test]
    fn sphere_christoffel_obeys_the_transformation_law(
        radius in 0.5f64..2.0,
        th in 0.3f64..3.0,
        ph in -PI..PI,
    ) {
        let q = Vector2::new(th, ph);
        let phi = SphericalToStereographic { radius };
        let (p, jac, hess) = second_jet(&phi, &q);
        let stereo = LeviCivita::at(&SphereStereographic::new(radius), &p).unwrap().christoffel();
        let expect = transformed_christoffel(&stereo, &jac, &hess);
        let spherical = LeviCivita::at(&SphereSpherical::new(radius), &q).unwrap().christoffel();
        let tol = 1e-10 * (1.0 + max_abs(&spherical.second));
        for (got, want) in spherical.second.iter().zip(&expect) {
            prop_assert!((got - want).amax() <= tol, "{} vs {}", got, want);
        }
    }

    /// ∇_X Y on the Euclidean plane: computed in polar coordinates (with the polar Γ) it equals
    /// the Cartesian directional derivative DY·X pulled back by J⁻¹.
    #[test]
    fn covariant_derivative_in_polar_is_the_cartesian_one(r in 0.2f64..3.0, th in -PI..PI) {
        let q = Vector2::new(r, th);
        let (p, jac) = PolarToCartesian.jacobian(&q);
        let (_, dy) = FieldY.jacobian(&p);
        let cartesian = dy * FieldX.value(&p);
        let flat = covariant_derivative(&Euclidean::<2>, &FieldX, &FieldY, &p).unwrap();
        prop_assert!((flat - cartesian).amax() <= 1e-12 * (1.0 + cartesian.amax()));
        let expect = jac.try_inverse().unwrap() * cartesian;
        let polar = covariant_derivative(&Polar, &InPolar(FieldX), &InPolar(FieldY), &q).unwrap();
        prop_assert!((polar - expect).amax() <= 1e-10 * (1.0 + expect.amax()),
            "polar {} vs pulled-back Cartesian {}", polar, expect);
    }

    /// Parallel transport along an arbitrary smooth curve preserves g(W₁, W₂) for a random
    /// metric (RK4, 2000 steps on [0, 2]: the RK4 error is ~1e-12).
    #[test]
    fn parallel_transport_preserves_inner_products(
        m in random_metric::<3>(),
        q0 in point::<3>(1.0),
        a in point::<3>(1.0),
        b in point::<3>(0.5),
        w1 in point::<3>(1.0),
        w2 in point::<3>(1.0),
    ) {
        let curve = |t: f64| (q0 + a * t + b * (2.0 * t).sin(), a + b * (2.0 * (2.0 * t).cos()));
        let t1 = 2.0;
        let u1 = parallel_transport(&m, curve, 0.0, t1, &w1, 2000).unwrap();
        let u2 = parallel_transport(&m, curve, 0.0, t1, &w2, 2000).unwrap();
        let (q1, _) = curve(t1);
        let scale = m.norm(&q0, &w1).max(1e-3) * m.norm(&q0, &w2).max(1e-3) + m.inner(&q0, &w1, &w1);
        prop_assert!((m.inner(&q1, &u1, &u2) - m.inner(&q0, &w1, &w2)).abs() <= 1e-9 * (1.0 + scale));
        prop_assert!((m.inner(&q1, &u1, &u1) - m.inner(&q0, &w1, &w1)).abs() <= 1e-9 * (1.0 + scale));
        prop_assert!((m.inner(&q1, &u2, &u2) - m.inner(&q0, &w2, &w2)).abs() <= 1e-9 * (1.0 + scale));
    }
}

fn check_geodesic_transport(
    m: &RandomMetric<3>,
    q0: &SVector<f64, 3>,
    v0: &SVector<f64, 3>,
    w: &SVector<f64, 3>,
) -> Result<(), TestCaseError> {
    let t1 = 1.5;
    let traj: Trajectory<nalgebra::SVector<f64, 3>> =
        geodesic(m, q0, v0, t1, &dense_dopri5(1e-12, 0.01), None).unwrap();
    let curve = |t: f64| traj.at(t);
    let (q1, v1) = traj.at(t1);
    let steps = 2000;
    let u = parallel_transport(m, curve, 0.0, t1, w, steps).unwrap();
    let s = parallel_transport(m, curve, 0.0, t1, v0, steps).unwrap();
    let speed = m.norm(q0, v0);
    let wn = m.norm(q0, w);
    // The velocity of a geodesic is parallel along it.
    prop_assert!(
        m.norm(&q1, &(s - v1)) <= 1e-7 * speed,
        "transported c'(0) = {s}, c'(t1) = {v1}"
    );
    // Angles with the velocity and lengths are preserved.
    prop_assert!((m.inner(&q1, &u, &v1) - m.inner(q0, w, v0)).abs() <= 1e-7 * speed * wn);
    prop_assert!((m.norm(&q1, &u) - wn).abs() <= 1e-7 * wn);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Along a geodesic of a random metric (recorded densely, then read back through
    /// `Trajectory::at`), transport carries c'(0) to c'(t) and preserves inner products.
    #[test]
    fn parallel_transport_along_a_geodesic(
        m in random_metric::<3>(),
        q0 in point::<3>(1.0),
        v0 in point::<3>(1.0),
        w in point::<3>(1.0),
    ) {
        prop_assume!(v0.norm() > 0.2 && w.norm() > 0.2);
        check_geodesic_transport(&m, &q0, &v0, &w)?;
    }

    /// Geodesics of a random metric keep |c'|_g constant (Dormand-Prince at rtol 1e-11).
    #[test]
    fn geodesic_speed_is_constant_random_metric(
        m in random_metric::<3>(),
        q0 in point::<3>(1.0),
        v0 in point::<3>(1.0),
    ) {
        prop_assume!(v0.norm() > 0.1);
        let traj = geodesic(&m, &q0, &v0, 3.0, &Method::dopri5(1e-11), None).unwrap();
        prop_assert_eq!(traj.last().0, 3.0);
        let s0 = m.norm(&q0, &v0);
        for (q, v) in traj.q.iter().zip(&traj.v) {
            prop_assert!((m.norm(q, v) - s0).abs() <= 1e-8 * s0, "|c'| = {} vs {s0}", m.norm(q, v));
        }
    }

    /// Geodesics of the embedded torus keep |c'|_g constant and (surface of revolution) the
    /// Clairaut integral g(c', ∂ᵤ) = (R + r cos v)² u' constant.
    #[test]
    fn geodesic_speed_is_constant_torus(
        big_r in 1.5f64..3.0,
        r in 0.3f64..1.0,
        q0 in point::<2>(PI),
        v0 in point::<2>(1.0),
    ) {
        prop_assume!(v0.norm() > 0.1);
        let torus = EmbeddedTorus::new(big_r, r);
        let traj = geodesic(&torus, &q0, &v0, 10.0, &Method::dopri5(1e-11), None).unwrap();
        let s0 = torus.norm(&q0, &v0);
        let clairaut = |q: &Vector2<f64>, v: &Vector2<f64>| (big_r + r * q[1].cos()).powi(2) * v[0];
        let l0 = clairaut(&q0, &v0);
        for (q, v) in traj.q.iter().zip(&traj.v) {
            prop_assert!((torus.norm(q, v) - s0).abs() <= 1e-8 * s0);
            prop_assert!((clairaut(q, v) - l0).abs() <= 1e-8 * s0 * (big_r + r));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// The same geodesic integrated in spherical and in stereographic coordinates, mapped
    /// through the chart change, is the same curve (positions and velocities) over a full
    /// great circle.
    #[test]
    fn geodesic_is_chart_independent(
        radius in 0.5f64..2.0,
        th0 in 1.0f64..2.1,
        ph0 in -PI..PI,
        alpha in 0.8f64..2.3,
        south in any::<bool>(),
        speed in 0.5f64..1.5,
    ) {
        let alpha = if south { -alpha } else { alpha };
        let (q0, v0) = sphere_initial(radius, th0, ph0, alpha, speed);
        let phi = SphericalToStereographic { radius };
        let (p0, w0) = phi.push_forward(&q0, &v0);
        let t1 = 2.0 * PI * radius / speed;
        let method = Method::dopri5(1e-11);
        let dt = Some(t1 / 40.0);
        let a = geodesic(&SphereSpherical::new(radius), &q0, &v0, t1, &method, dt).unwrap();
        let b = geodesic(&SphereStereographic::new(radius), &p0, &w0, t1, &method, dt).unwrap();
        prop_assert_eq!(a.len(), b.len());
        prop_assert_eq!(a.len(), 41);
        for i in 0..a.len() {
            prop_assert!((a.t[i] - b.t[i]).abs() <= 1e-12 * t1);
            let (pa, wa) = phi.push_forward(&a.q[i], &a.v[i]);
            prop_assert!((pa - b.q[i]).norm() <= 1e-7 * radius,
                "t = {}: spherical ↦ {pa}, stereographic {}", a.t[i], b.q[i]);
            prop_assert!((wa - b.v[i]).norm() <= 1e-7 * speed * 5.0,
                "t = {}: velocity {wa} vs {}", a.t[i], b.v[i]);
        }
    }

    /// Sphere geodesics are great circles: embedded in R³ they stay in the plane through the
    /// origin spanned by x(0) and x'(0), and follow x(t) = x₀ cos ωt + x'₀ sin(ωt)/ω,
    /// ω = |x'₀| / r.
    #[test]
    fn sphere_geodesics_are_great_circles(
        radius in 0.5f64..2.0,
        th0 in 1.0f64..2.1,
        ph0 in -PI..PI,
        alpha in 0.8f64..2.3,
        south in any::<bool>(),
        speed in 0.5f64..1.5,
    ) {
        let alpha = if south { -alpha } else { alpha };
        let sphere = SphereSpherical::new(radius);
        let (q0, v0) = sphere_initial(radius, th0, ph0, alpha, speed);
        let (x0, dx0): (Vector3<f64>, Vector3<f64>) = sphere.push_forward(&q0, &v0);
        prop_assert!((dx0.norm() - speed).abs() <= 1e-12);
        let normal = x0.cross(&dx0).normalize();
        let omega = dx0.norm() / radius;
        let t1 = 1.5 * PI * radius / speed;
        let traj = geodesic(&sphere, &q0, &v0, t1, &Method::dopri5(1e-11), Some(t1 / 30.0)).unwrap();
        for (t, q) in traj.t.iter().zip(&traj.q) {
            let x = sphere.value(q);
            prop_assert!(normal.dot(&x).abs() <= 1e-8 * radius, "t = {t}: off the plane by {}", normal.dot(&x));
            let closed = x0 * (omega * t).cos() + dx0 * ((omega * t).sin() / omega);
            prop_assert!((x - closed).norm() <= 1e-8 * radius, "t = {t}: {x} vs {closed}");
        }
    }

    /// Holonomy: transporting e_θ once around the circle of colatitude a (θ = a, φ = t,
    /// t ∈ [0, 2π]) rotates it, in the orthonormal frame (e_θ, e_φ / sin a), by 2π(1 − cos a)
    /// (mod 2π). RK4 with 2000 steps: the error is ~1e-12.
    #[test]
    fn holonomy_of_a_latitude_circle(a in 0.2f64..2.9, radius in 0.5f64..2.0) {
        let sphere = SphereSpherical::new(radius);
        let curve = |t: f64| (Vector2::new(a, t), Vector2::new(0.0, 1.0));
        let w = parallel_transport(&sphere, curve, 0.0, 2.0 * PI, &Vector2::new(1.0, 0.0), 2000).unwrap();
        let (x, y) = (w[0], w[1] * a.sin());
        prop_assert!((x.hypot(y) - 1.0).abs() <= 1e-9);
        let expect = 2.0 * PI * (1.0 - a.cos());
        prop_assert!(wrap_angle(y.atan2(x) - expect).abs() <= 1e-9,
            "rotation {} vs 2π(1 − cos a) = {expect}", y.atan2(x));
    }
}

/// exp on the sphere: along a meridian from the equator θ moves by the parameter, along the
/// equator φ does, and in a general direction the endpoint is the great-circle point.
#[test]
fn sphere_exp_reaches_the_known_points() {
    for &radius in &[1.0, 0.7, 2.5] {
        let sphere = SphereSpherical::new(radius);
        for &ph0 in &[0.0, 1.0, -2.5] {
            let q = Vector2::new(FRAC_PI_2, ph0);
            for &s in &[-1.4, -0.5, 0.3, 1.2] {
                let p = exp(&sphere, &q, &Vector2::new(s, 0.0), 1e-11).unwrap();
                assert!(
                    (p - Vector2::new(FRAC_PI_2 + s, ph0)).norm() < 1e-8,
                    "meridian: {p}"
                );
                let p = exp(&sphere, &q, &Vector2::new(0.0, 2.0 * s), 1e-11).unwrap();
                assert!(
                    (p - Vector2::new(FRAC_PI_2, ph0 + 2.0 * s)).norm() < 1e-8,
                    "equator: {p}"
                );
            }
            // A general direction: the endpoint is x₀ cos ω + x'₀ sin(ω) / ω, ω = |v|_g / r.
            for &(alpha, speed) in &[(0.9, 1.0), (2.2, 2.0), (-1.3, 0.6)] {
                let (q0, v0) = sphere_initial(radius, 1.3, ph0, alpha, speed * radius);
                let p = exp(&sphere, &q0, &v0, 1e-11).unwrap();
                let (x0, dx0) = sphere.push_forward(&q0, &v0);
                let angle = dx0.norm() / radius;
                let closed = x0 * angle.cos() + dx0 * (angle.sin() / angle);
                assert!(
                    (sphere.value(&p) - closed).norm() < 1e-8 * radius,
                    "{} vs {closed}",
                    sphere.value(&p)
                );
            }
        }
    }
}

/// A random symmetric positive-definite 6 × 6 matrix `B Bᵀ + I / 10`.
fn spd6(entries: &[f64]) -> SMatrix<f64, 6, 6> {
    let b = SMatrix::<f64, 6, 6>::from_column_slice(entries);
    b * b.transpose() + SMatrix::<f64, 6, 6>::identity() * 0.1
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn spd_factor_solves_inverts_and_factors(
        entries in proptest::collection::vec(-1.0f64..1.0, 36),
        rhs in proptest::collection::vec(-1.0f64..1.0, 6),
    ) {
        use covariant_geom::scalar::SpdFactor;
        let a = spd6(&entries);
        let f = SpdFactor::new(&a).unwrap();
        let b = SVector::<f64, 6>::from_vec(rhs);
        let reference = a.try_inverse().unwrap();
        let cond = reference.norm() * a.norm();
        prop_assert!((f.solve(&b) - reference * b).norm() <= 1e-14 * cond * (1.0 + b.norm()));
        prop_assert!((f.inverse() - reference).norm() <= 1e-14 * cond * reference.norm());
        let l = f.cholesky();
        prop_assert!((l * l.transpose() - a).norm() <= 1e-14 * a.norm());
        prop_assert!((l - a.cholesky().unwrap().l()).norm() <= 1e-12 * cond);
    }

    #[test]
    fn second_kind_is_the_inverse_metric_times_the_first(metric in random_metric::<4>(), q in point::<4>(2.0)) {
        // The raised index against nalgebra's inverse, on a random (dense) metric.
        let lc = LeviCivita::at(&metric, &q).unwrap();
        raised_by_inverse(&lc)?;
        let mut out = Christoffel::zeros();
        lc.christoffel_into(&mut out);
        prop_assert_eq!(out, lc.christoffel());
    }
}

/// The second kind against `G⁻¹` times the first kind, entry by entry.
fn raised_by_inverse<const N: usize>(lc: &LeviCivita<N>) -> Result<(), TestCaseError> {
    let gamma = lc.christoffel();
    let ginv = lc.metric().try_inverse().unwrap();
    for k in 0..N {
        let mut expect = SMatrix::<f64, N, N>::zeros();
        for l in 0..N {
            expect += gamma.first[l] * ginv[(k, l)];
        }
        prop_assert!((gamma.second[k] - expect).amax() <= 1e-12 * (1.0 + expect.amax()));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn second_kind_is_raised_correctly_by_the_blocked_kernel(
        m7 in random_metric::<7>(), q7 in point::<7>(1.0),
        m8 in random_metric::<8>(), q8 in point::<8>(1.0),
    ) {
        // 7: partial blocks of rows and entries; 8: whole blocks (the vectorized path at N ≥ 6).
        raised_by_inverse(&LeviCivita::at(&m7, &q7).unwrap())?;
        raised_by_inverse(&LeviCivita::at(&m8, &q8).unwrap())?;
    }
}

#[test]
fn spd_factor_names_the_failing_pivot() {
    use covariant_geom::scalar::SpdFactor;
    let a = SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
    assert_eq!(SpdFactor::new(&a), Err(1));
    let mut b = SMatrix::<f64, 3, 3>::identity();
    b[(2, 2)] = f64::NAN;
    assert_eq!(SpdFactor::new(&b), Err(2));
    // Through the connection: a typed error naming q.
    let q = Vector2::new(0.0, 0.0);
    let g = Matrix2::new(1.0, 0.0, 0.0, -1.0);
    let err = LeviCivita::from_partials(&q, g, [Matrix2::zeros(); 2]).unwrap_err();
    assert!(err.to_string().contains("positive definite"), "{err}");
    let nan = Matrix2::new(f64::NAN, 0.0, 0.0, 0.0);
    let err =
        LeviCivita::from_partials(&q, Matrix2::identity(), [nan, Matrix2::zeros()]).unwrap_err();
    assert!(err.to_string().contains("metric derivative"), "{err}");
}
