//! The integrators: convergence orders against exact solutions, tolerance proportionality,
//! sampling and interpolation, conservation of energy along geodesics, error reporting and
//! per-step projection onto a level set.

use super::strategies::{point, random_metric};
use covariant_geom::connection::geodesic;
use covariant_geom::integrate::{
    Adaptive, FnSystem, IntegrateError, IntegrateOptions, Method, SecondOrderSystem, Trajectory,
    integrate, integrate_with,
};
use covariant_geom::metric::Flat;
use covariant_geom::submanifold::LevelSet;
use covariant_geom::{Metric, Real, SmoothMap};
use nalgebra::{SVector, Vector1, Vector2};
use proptest::prelude::*;
use std::fmt;

type V1 = Vector1<f64>;
type V2 = Vector2<f64>;

/// The harmonic oscillator `q'' = −q`; from `(1, 0)` the solution is `q = cos t`.
fn oscillator() -> FnSystem<impl Fn(f64, &V1, &V1) -> V1> {
    FnSystem(|_t: f64, q: &V1, _v: &V1| -q)
}

/// The Kepler problem `q'' = −q / |q|³`; from `((1, 0), (0, 1))` the orbit is the unit circle
/// `q = (cos t, sin t)`.
fn kepler() -> FnSystem<impl Fn(f64, &V2, &V2) -> V2> {
    FnSystem(|_t: f64, q: &V2, _v: &V2| -q / q.norm().powi(3))
}

/// Final state of an integration, through the allocation-free observer interface. Also checks
/// that consecutive steps are contiguous and that the last one ends exactly at `t1`.
fn final_state<S: SecondOrderSystem<SVector<f64, N>>, const N: usize>(
    system: &S,
    method: &Method,
    t0: f64,
    q0: &SVector<f64, N>,
    v0: &SVector<f64, N>,
    t1: f64,
) -> (SVector<f64, N>, SVector<f64, N>, usize)
where
    S::Error: fmt::Debug,
{
    let mut end = (*q0, *v0);
    let mut t_prev = t0;
    let mut steps = 0;
    integrate_with(
        system,
        q0,
        v0,
        &IntegrateOptions::new(*method, t1).starting_at(t0),
        &mut |s| {
            assert_eq!(s.t0, t_prev, "steps are not contiguous");
            assert!(s.t1 > s.t0);
            t_prev = s.t1;
            end = (*s.q1, *s.v1);
            steps += 1;
        },
    )
    .unwrap();
    assert_eq!(t_prev, t1, "the last step must end at t1");
    (end.0, end.1, steps)
}

/// Observed orders `log₂(e(h) / e(h/2))` for a sequence of halved steps.
fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// Settings that make an adaptive method take fixed steps: every step accepted (huge
/// tolerances) with `h0 = h_max = h`.
fn fixed_steps(h: f64) -> Adaptive {
    Adaptive {
        rtol: 1e10,
        atol: 1e10,
        h0: Some(h),
        h_max: h,
        h_min: 1e-6 * h,
        max_steps: 1_000_000,
    }
}

/// A scalar second-order system with no errors.
type Scalar1 = dyn SecondOrderSystem<SVector<f64, 1>, Error = std::convert::Infallible>;

/// Integrates `sys` from `(q0, v0)` over `[0, t1]` in `n` fixed steps of the method
/// `fixed(t1 / n)` (a fixed-step setting of an adaptive one): every step must be accepted and
/// the last must land on `t1`. Returns the final state.
fn run_fixed(
    sys: &Scalar1,
    fixed: fn(f64) -> Method,
    t1: f64,
    n: usize,
    q0: f64,
    v0: f64,
) -> (V1, V1) {
    let traj = integrate(
        sys,
        &V1::new(q0),
        &V1::new(v0),
        &IntegrateOptions::new(fixed(t1 / n as f64), t1),
    )
    .unwrap();
    assert_eq!(traj.stats.rejected, 0);
    assert!(
        traj.stats.accepted == n || traj.stats.accepted == n + 1,
        "{:?} for {n} steps",
        traj.stats
    );
    let (t, q, v) = traj.last();
    assert_eq!(t, t1);
    (q, v)
}

/// Fixed-step Dormand-Prince 5(4).
fn dopri5_fixed(h: f64) -> Method {
    Method::Dopri5(fixed_steps(h))
}

/// Observed orders `log(e₁ / e₂) / log(n₂ / n₁)` between consecutive step counts `n`.
fn slopes(n: &[usize], errors: &[f64]) -> Vec<f64> {
    n.windows(2)
        .zip(errors.windows(2))
        .map(|(n, e)| (e[0] / e[1]).ln() / (n[1] as f64 / n[0] as f64).ln())
        .collect()
}

/// Fixed-step DOP853.
fn dop853_fixed(h: f64) -> Method {
    Method::Dop853(fixed_steps(h))
}

#[test]
fn rk4_converges_at_order_four() {
    let t1 = 5.0;
    let mut errors = Vec::new();
    for n in [40, 80, 160, 320] {
        let h = t1 / n as f64;
        let (q, v, steps) = final_state(
            &oscillator(),
            &Method::Rk4 { step: h },
            0.0,
            &V1::new(1.0),
            &V1::new(0.0),
            t1,
        );
        assert_eq!(steps, n);
        errors.push(((q[0] - t1.cos()).powi(2) + (v[0] + t1.sin()).powi(2)).sqrt());
    }
    for p in orders(&errors) {
        assert!(
            (3.8..=4.2).contains(&p),
            "RK4 orders {:?} from errors {errors:?}",
            orders(&errors)
        );
    }
}

/// `q'' = q⁻³` (the Ermakov-Pinney equation) from `q(0) = 1, v(0) = 0` has the solution
/// `q = sqrt(1 + t²)`.
fn pinney() -> FnSystem<impl Fn(f64, &V1, &V1) -> V1> {
    FnSystem(|_t: f64, q: &V1, _v: &V1| V1::new(q[0].powi(-3)))
}

fn pinney_error(t: f64, q: &V1, v: &V1) -> f64 {
    let exact = (1.0 + t * t).sqrt();
    ((q[0] - exact).powi(2) + (v[0] - t / exact).powi(2)).sqrt()
}

/// Dormand-Prince forced to fixed steps: global order 5 on the harmonic oscillator and on the
/// nonlinear Pinney equation, local (one-step) order 6 on the latter.
///
/// (Dormand-Prince's principal error coefficients are small, so on some nonlinear problems, e.g.
/// the circular Kepler orbit, the observed order is far from 5 until the error nears roundoff;
/// the step ranges below are in the asymptotic regime.)
#[test]
fn dopri5_converges_at_order_five_with_fixed_steps() {
    let t1 = 5.0;
    let run =
        |sys: &Scalar1, n: usize, q0: f64, v0: f64| run_fixed(sys, dopri5_fixed, t1, n, q0, v0);
    let osc: Vec<f64> = [20, 40, 80, 160]
        .iter()
        .map(|&n| {
            let (q, v) = run(&oscillator(), n, 1.0, 0.0);
            ((q[0] - t1.cos()).powi(2) + (v[0] + t1.sin()).powi(2)).sqrt()
        })
        .collect();
    let nonlinear: Vec<f64> = [60, 120, 240, 480]
        .iter()
        .map(|&n| {
            let (q, v) = run(&pinney(), n, 1.0, 0.0);
            pinney_error(t1, &q, &v)
        })
        .collect();
    for errors in [&osc, &nonlinear] {
        for p in orders(errors) {
            assert!(
                (4.6..=5.4).contains(&p),
                "Dopri5 orders {:?} from errors {errors:?}",
                orders(errors)
            );
        }
    }
    // one step from the exact initial state: local error O(h⁶)
    let local: Vec<f64> = [0.2, 0.1, 0.05, 0.025]
        .iter()
        .map(|&h| {
            let traj = integrate(
                &pinney(),
                &V1::new(1.0),
                &V1::new(0.0),
                &IntegrateOptions::new(dopri5_fixed(h), h),
            )
            .unwrap();
            assert_eq!(traj.stats.accepted, 1);
            let (t, q, v) = traj.last();
            pinney_error(t, &q, &v)
        })
        .collect();
    for p in orders(&local) {
        assert!(
            (5.7..=6.3).contains(&p),
            "local orders {:?} from errors {local:?}",
            orders(&local)
        );
    }
}

/// The global error of adaptive Dormand-Prince follows the tolerance: it is within a modest
/// multiple of `rtol`, and going from `rtol = 1e-6` to `1e-10` improves it by at least 10³.
#[test]
fn dopri5_error_follows_tolerance() {
    let t1 = 10.0;
    let err = |rtol: f64| {
        let (q, v, _) = final_state(
            &kepler(),
            &Method::dopri5(rtol),
            0.0,
            &V2::new(1.0, 0.0),
            &V2::new(0.0, 1.0),
            t1,
        );
        ((q - V2::new(t1.cos(), t1.sin())).norm_squared()
            + (v - V2::new(-t1.sin(), t1.cos())).norm_squared())
        .sqrt()
    };
    let errors: Vec<f64> = [1e-6, 1e-8, 1e-10].iter().map(|&r| err(r)).collect();
    for (e, rtol) in errors.iter().zip([1e-6, 1e-8, 1e-10]) {
        assert!(*e <= 100.0 * rtol, "error {e:e} at rtol {rtol:e}");
    }
    assert!(errors[0] >= 1e3 * errors[2], "errors {errors:?}");
    assert!(
        errors[0] > errors[1] && errors[1] > errors[2],
        "errors {errors:?}"
    );
    // the oscillator too
    let (q, v, _) = final_state(
        &oscillator(),
        &Method::dopri5(1e-10),
        0.0,
        &V1::new(1.0),
        &V1::new(0.0),
        t1,
    );
    assert!((q[0] - t1.cos()).abs() <= 1e-8 && (v[0] + t1.sin()).abs() <= 1e-8);
}

/// The great circle on the unit sphere in spherical coordinates from `q0` with velocity `v0`:
/// the embedded position `x(t) = cos(s t) x₀ + sin(s t) u₀ / s` and velocity, with
/// `u₀ = dx(q0) v0` and `s = |u₀|`.
fn great_circle(q0: &V2, v0: &V2, t: f64) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    let (x0, u0) = embed_sphere(q0, v0);
    let s = u0.norm();
    let (sn, cs) = (s * t).sin_cos();
    (x0 * cs + u0 * (sn / s), -x0 * (s * sn) + u0 * cs)
}

/// The embedding `(sin θ cos φ, sin θ sin φ, cos θ)` of the unit sphere and its differential
/// applied to `v`.
fn embed_sphere(q: &V2, v: &V2) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    let (st, ct) = q[0].sin_cos();
    let (sp, cp) = q[1].sin_cos();
    (
        nalgebra::Vector3::new(st * cp, st * sp, ct),
        nalgebra::Vector3::new(ct * cp, ct * sp, -st) * v[0]
            + nalgebra::Vector3::new(-st * sp, st * cp, 0.0) * v[1],
    )
}

/// DOP853 forced to fixed steps converges at order 8: globally on the harmonic oscillator and
/// on a great circle of the sphere (the geodesic equation of `diag(1, sin²θ)`, against the
/// closed-form circle in the embedding), and locally (one step) at order 9 on the nonlinear
/// Pinney equation. (Pinney's global error at t = 5 is not monotone in the step at these sizes,
/// its solution's singularities at t = ±i being close; and below about 1e-12 round-off takes
/// over, which bounds the step counts used.)
#[test]
fn dop853_converges_at_order_eight_with_fixed_steps() {
    let run = |sys: &Scalar1, t1: f64, n: usize, q0: f64, v0: f64| {
        run_fixed(sys, dop853_fixed, t1, n, q0, v0)
    };
    let t1 = 5.0;
    let (n_osc, n_circle) = ([5, 10, 20], [12, 18, 27]);
    let osc: Vec<f64> = n_osc
        .iter()
        .map(|&n| {
            let (q, v) = run(&oscillator(), t1, n, 1.0, 0.0);
            ((q[0] - t1.cos()).powi(2) + (v[0] + t1.sin()).powi(2)).sqrt()
        })
        .collect();
    let sphere = covariant_geom::spaces::SphereSpherical::unit();
    let (q0, v0) = (V2::new(1.0, 0.3), V2::new(0.4, 0.7));
    let circle: Vec<f64> = n_circle
        .iter()
        .map(|&n| {
            let traj = geodesic(&sphere, &q0, &v0, t1, &dop853_fixed(t1 / n as f64), None).unwrap();
            let (t, q, v) = traj.last();
            assert_eq!(t, t1);
            let (x, u) = embed_sphere(&q, &v);
            let (xe, ue) = great_circle(&q0, &v0, t1);
            ((x - xe).norm_squared() + (u - ue).norm_squared()).sqrt()
        })
        .collect();
    for (ns, errors) in [(n_osc, &osc), (n_circle, &circle)] {
        for p in slopes(&ns, errors) {
            assert!(
                (7.4..=8.6).contains(&p),
                "DOP853 orders {:?} from errors {errors:?} at {ns:?} steps",
                slopes(&ns, errors)
            );
        }
    }
    // one step from the exact state at t = 1 (not t = 0, where the solution is even and the
    // h⁹ term of the local error vanishes): local error O(h⁹)
    let (ts, hs) = (1.0, [0.4, 0.3, 0.2]);
    let local: Vec<f64> = hs
        .iter()
        .map(|&h| {
            let q0 = (1.0f64 + ts * ts).sqrt();
            let traj = integrate(
                &pinney(),
                &V1::new(q0),
                &V1::new(ts / q0),
                &IntegrateOptions::new(dop853_fixed(h), ts + h).starting_at(ts),
            )
            .unwrap();
            assert_eq!(traj.stats.accepted, 1);
            let (t, q, v) = traj.last();
            pinney_error(t, &q, &v)
        })
        .collect();
    let local_orders: Vec<f64> = local
        .windows(2)
        .zip(hs.windows(2))
        .map(|(e, h)| (e[0] / e[1]).ln() / (h[0] / h[1]).ln())
        .collect();
    for p in &local_orders {
        assert!(
            (8.5..=9.5).contains(p),
            "local orders {local_orders:?} from errors {local:?}"
        );
    }
}

/// The eccentric Kepler orbit `q'' = −q / |q|³` (semi-major axis 1, eccentricity `e`) from its
/// periapsis `((1 − e, 0), (0, √((1 + e)/(1 − e))))`: the exact state at time `t` from Kepler's
/// equation `E − e sin E = t`, solved by Newton's method to round-off.
fn kepler_exact(e: f64, t: f64) -> (V2, V2) {
    let mut ea = t;
    for _ in 0..50 {
        ea -= (ea - e * ea.sin() - t) / (1.0 - e * ea.cos());
    }
    let b = (1.0 - e * e).sqrt();
    let rate = 1.0 / (1.0 - e * ea.cos());
    (
        V2::new(ea.cos() - e, b * ea.sin()),
        V2::new(-ea.sin() * rate, b * ea.cos() * rate),
    )
}

/// DOP853's dense output is its own continuous extension of order 7 (Hairer's `contd8`): on
/// one step of length `h` from the exact state, the interpolant's error inside the step falls
/// as `h⁸` in position and velocity alike (the local error of a seventh-order interpolant),
/// on the nonlinear Pinney equation and on the eccentric Kepler orbit, both against their
/// closed forms (the quintic Hermite interpolant of the same step ends, which the other methods
/// use, is of order 5 in position); a wrong coefficient of the extension would show as a lower
/// order. The three extra evaluations are made once per
/// interpolated step, and only then.
#[test]
fn dop853_dense_output_is_of_order_seven() {
    // steps in ratios of about √2, all well above round-off
    let hs: [f64; 4] = [0.4, 0.28, 0.2, 0.14];
    let local_orders = |errors: &[f64]| -> Vec<f64> {
        errors
            .windows(2)
            .zip(hs.windows(2))
            .map(|(e, h)| (e[0] / e[1]).ln() / (h[0] / h[1]).ln())
            .collect()
    };
    // Pinney from the exact state at t = 1 (where the solution is not even)
    let ts = 1.0;
    let mut pinney_errors = Vec::new();
    for &h in &hs {
        let q0 = (1.0f64 + ts * ts).sqrt();
        let mut worst = 0.0f64;
        let stats = integrate_with(
            &pinney(),
            &V1::new(q0),
            &V1::new(ts / q0),
            &IntegrateOptions::new(dop853_fixed(h), ts + h).starting_at(ts),
            &mut |step| {
                for s in [0.2, 0.5, 0.8] {
                    let t = step.t0 + s * (step.t1 - step.t0);
                    let (q, v) = step.interpolate(t);
                    worst = worst.max(pinney_error(t, &q, &v));
                }
            },
        )
        .unwrap();
        assert_eq!(stats.accepted, 1);
        // the initial acceleration, 11 new stages and the FSAL one at the end, and 3 for the
        // dense output, once for the 3 calls
        assert_eq!(stats.evaluations, 1 + 12 + 3, "{stats:?}");
        pinney_errors.push(worst);
    }
    let orders = local_orders(&pinney_errors);
    assert!(
        orders.iter().all(|p| (7.3..=8.7).contains(p)),
        "Pinney: dense output orders {orders:?} from errors {pinney_errors:?}"
    );
    // the eccentric Kepler orbit, one step from the state at t = 2 (between periapsis and
    // apoapsis, at r ≈ 1.1)
    let (e, ts) = (0.2, 2.0);
    let (q0, v0) = kepler_exact(e, ts);
    let (mut position, mut velocity) = (Vec::new(), Vec::new());
    for &h in &hs {
        let (mut wq, mut wv) = (0.0f64, 0.0f64);
        integrate_with(
            &kepler(),
            &q0,
            &v0,
            &IntegrateOptions::new(dop853_fixed(h), ts + h).starting_at(ts),
            &mut |step| {
                for s in [0.25, 0.5, 0.75] {
                    let t = step.t0 + s * (step.t1 - step.t0);
                    let (q, v) = step.interpolate(t);
                    let (qe, ve) = kepler_exact(e, t);
                    wq = wq.max((q - qe).amax());
                    wv = wv.max((v - ve).amax());
                }
            },
        )
        .unwrap();
        position.push(wq);
        velocity.push(wv);
    }
    for (what, errors) in [("position", &position), ("velocity", &velocity)] {
        let orders = local_orders(errors);
        assert!(
            orders.iter().all(|p| (7.3..=8.7).contains(p)),
            "Kepler {what}: dense output orders {orders:?} from errors {errors:?}"
        );
    }
    // a step nobody interpolates costs no extra evaluation
    let stats = integrate_with(
        &pinney(),
        &V1::new(2f64.sqrt()),
        &V1::new(0.5f64.sqrt()),
        &IntegrateOptions::new(dop853_fixed(0.1), 1.3).starting_at(1.0),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(
        (stats.accepted, stats.evaluations),
        (3, 1 + 3 * 12),
        "{stats:?}"
    );
}

/// Adaptive DOP853 follows its tolerance on the circular Kepler orbit (within a modest multiple
/// of `rtol` from 1e-6 to 1e-12), and at tight tolerances it needs fewer evaluations of the
/// right-hand side than Dormand-Prince 5(4) for the same or a smaller error: at `rtol = 1e-10`
/// and `1e-12` on Kepler, and for the great circle of the sphere.
#[test]
fn dop853_error_follows_tolerance_with_fewer_evaluations() {
    let t1 = 10.0;
    let kepler_error = |method: Method| {
        let traj = integrate(
            &kepler(),
            &V2::new(1.0, 0.0),
            &V2::new(0.0, 1.0),
            &IntegrateOptions::new(method, t1),
        )
        .unwrap();
        let (_, q, v) = traj.last();
        let e = ((q - V2::new(t1.cos(), t1.sin())).norm_squared()
            + (v - V2::new(-t1.sin(), t1.cos())).norm_squared())
        .sqrt();
        (e, traj.stats.evaluations)
    };
    let mut previous = f64::INFINITY;
    for rtol in [1e-6, 1e-8, 1e-10, 1e-12] {
        let (e, evaluations) = kepler_error(Method::dop853(rtol));
        assert!(e <= 100.0 * rtol, "error {e:e} at rtol {rtol:e}");
        assert!(
            e < previous,
            "error {e:e} at rtol {rtol:e} after {previous:e}"
        );
        previous = e;
        if rtol <= 1e-10 {
            let (e5, evaluations5) = kepler_error(Method::dopri5(rtol));
            assert!(
                evaluations < evaluations5 && e <= 2.0 * e5,
                "rtol {rtol:e}: DOP853 {evaluations} evaluations (error {e:.1e}), Dopri5 \
                 {evaluations5} (error {e5:.1e})"
            );
        }
    }
    let sphere = covariant_geom::spaces::SphereSpherical::unit();
    let (q0, v0) = (V2::new(1.0, 0.3), V2::new(0.4, 0.7));
    let circle = |method: Method| {
        let traj = geodesic(&sphere, &q0, &v0, t1, &method, None).unwrap();
        let (_, q, v) = traj.last();
        let (x, u) = embed_sphere(&q, &v);
        let (xe, ue) = great_circle(&q0, &v0, t1);
        (
            ((x - xe).norm_squared() + (u - ue).norm_squared()).sqrt(),
            traj.stats.evaluations,
        )
    };
    let (e8, n8) = circle(Method::dop853(1e-10));
    let (e5, n5) = circle(Method::dopri5(1e-10));
    assert!(e8 <= 1e-8 && e5 <= 1e-8, "errors {e8:e}, {e5:e}");
    assert!(n8 < n5, "DOP853 {n8} evaluations, Dopri5 {n5}");
}

/// Interpolation error bounds on a step of length `h` for a solution whose derivatives are
/// bounded by 1 (`cos`, `sin`): the quintic Hermite bound `h⁶/6! · max s³(1−s)³` for the
/// position, and for the velocity the cubic Hermite bound `h⁴/4! · max s²(1−s)²`, which any
/// velocity interpolant at least as accurate as the cubic one (e.g. the derivative of the
/// quintic) meets.
fn hermite_bounds(h: f64) -> (f64, f64) {
    (h.powi(6) / 720.0 / 64.0, h.powi(4) / 24.0 / 16.0)
}

/// The largest error in position or velocity at the recorded samples of a solution of the
/// oscillator, `q = cos t`.
fn max_error_at_steps(traj: &Trajectory<SVector<f64, 1>>) -> f64 {
    traj.t
        .iter()
        .zip(traj.q.iter().zip(&traj.v))
        .map(|(t, (q, v))| (q[0] - t.cos()).abs().max((v[0] + t.sin()).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn sampled_output_is_on_the_grid_and_accurate() {
    let (t0, t1, dt): (f64, f64, f64) = (0.5, 3.0, 0.3);
    let rtol = 1e-10;
    let q0 = V1::new(t0.cos());
    let v0 = V1::new(-t0.sin());
    let traj = integrate(
        &oscillator(),
        &q0,
        &v0,
        &IntegrateOptions::new(Method::dopri5(rtol), t1)
            .starting_at(t0)
            .sampled_every(dt),
    )
    .unwrap();
    // t0, t0 + dt, …, t0 + 8 dt = 2.9, then t1
    assert_eq!(traj.len(), 10, "{:?}", traj.t);
    for (k, &t) in traj.t[..9].iter().enumerate() {
        assert!(
            (t - (t0 + dt * k as f64)).abs() <= 1e-12,
            "sample {k} at {t}"
        );
    }
    assert_eq!(traj.t[0], t0);
    assert_eq!(*traj.t.last().unwrap(), t1);
    assert_eq!((traj.q.len(), traj.v.len(), traj.a.len()), (10, 10, 10));
    // the largest step taken, for the interpolation error bound
    let steps = integrate(
        &oscillator(),
        &q0,
        &v0,
        &IntegrateOptions::new(Method::dopri5(rtol), t1).starting_at(t0),
    )
    .unwrap();
    let h_max = steps.t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    let global = max_error_at_steps(&steps);
    assert!(global <= 1e3 * rtol, "global error {global:e}");
    // Interpolation of exact data is within the bounds; the data errors (at most `global` in
    // q, v and a = −q, and smooth in t) add at most about 2 `global`.
    let (bq, bv) = hermite_bounds(h_max);
    for ((t, q), v) in traj.t.iter().zip(&traj.q).zip(&traj.v) {
        assert!(
            (q[0] - t.cos()).abs() <= 2.0 * global + bq + 1e-12,
            "q({t}) = {} vs {}",
            q[0],
            t.cos()
        );
        assert!(
            (v[0] + t.sin()).abs() <= 2.0 * global + bv + 1e-12,
            "v({t}) = {} vs {}",
            v[0],
            -t.sin()
        );
    }

    // a grid that divides the horizon: no duplicate final sample
    let traj = integrate(
        &oscillator(),
        &V1::new(1.0),
        &V1::new(0.0),
        &IntegrateOptions::new(Method::dopri5(1e-8), 0.7).sampled_every(0.1),
    )
    .unwrap();
    assert_eq!(traj.len(), 8, "{:?}", traj.t);
    assert_eq!(*traj.t.last().unwrap(), 0.7);
    assert!(
        traj.t.windows(2).all(|w| w[1] - w[0] > 0.099),
        "{:?}",
        traj.t
    );

    // RK4 with a step that does not divide the sample interval
    let traj = integrate(
        &oscillator(),
        &V1::new(1.0),
        &V1::new(0.0),
        &IntegrateOptions::new(Method::Rk4 { step: 0.07 }, 1.0).sampled_every(0.25),
    )
    .unwrap();
    assert_eq!(traj.t, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
    for (t, q) in traj.t.iter().zip(&traj.q) {
        assert!((q[0] - t.cos()).abs() <= 1e-6, "q({t}) = {}", q[0]);
    }
}

/// `Trajectory::at` interpolates between steps within the Hermite bounds, reproduces the samples
/// and clamps outside the range.
#[test]
fn trajectory_at_interpolates() {
    let rtol = 1e-11;
    let t1 = 4.0;
    let traj: Trajectory<SVector<f64, 1>> = integrate(
        &oscillator(),
        &V1::new(1.0),
        &V1::new(0.0),
        &IntegrateOptions::new(Method::dopri5(rtol), t1),
    )
    .unwrap();
    assert!(traj.len() > 5);
    let h_max = traj.t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    let global = max_error_at_steps(&traj);
    let (bq, bv) = hermite_bounds(h_max);
    for i in 0..traj.len() {
        let (q, v) = traj.at(traj.t[i]);
        assert_eq!((q, v), (traj.q[i], traj.v[i]));
    }
    for w in traj.t.windows(2) {
        for s in [0.25, 0.5, 0.8] {
            let t = w[0] + s * (w[1] - w[0]);
            let (q, v) = traj.at(t);
            assert!(
                (q[0] - t.cos()).abs() <= 2.0 * global + bq + 1e-12,
                "q({t})"
            );
            assert!(
                (v[0] + t.sin()).abs() <= 2.0 * global + bv + 1e-12,
                "v({t})"
            );
        }
    }
    // the interpolant is not merely linear: a linear one is off by ~h²/8 in the middle
    assert!(h_max * h_max / 8.0 > 100.0 * (bq + global));
    assert_eq!(traj.at(-1.0), (traj.q[0], traj.v[0]));
    let (_, q_end, v_end) = traj.last();
    assert_eq!(traj.at(t1 + 1.0), (q_end, v_end));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Along a geodesic of a random metric the energy `½ |v|²_g` is conserved.
    #[test]
    fn geodesic_conserves_energy(
        g in random_metric::<3>(),
        q in point::<3>(1.0),
        v in point::<3>(1.0),
    ) {
        prop_assume!(v.norm() > 0.1);
        let energy = |q: &SVector<f64, 3>, v: &SVector<f64, 3>| 0.5 * g.inner(q, v, v);
        let e0 = energy(&q, &v);
        let rtol = 1e-10;
        let traj = geodesic(&g, &q, &v, 3.0, &Method::dopri5(rtol), None).unwrap();
        prop_assert!(traj.len() > 3);
        for (t, (q, v)) in traj.t.iter().zip(traj.q.iter().zip(&traj.v)) {
            let e = energy(q, v);
            prop_assert!((e - e0).abs() <= 1e3 * rtol * e0, "energy {e} at t = {t}, initially {e0}");
        }
        // RK4 conserves it to its own accuracy
        let traj = geodesic(&g, &q, &v, 3.0, &Method::Rk4 { step: 0.01 }, None).unwrap();
        let (_, q1, v1) = traj.last();
        prop_assert!((energy(&q1, &v1) - e0).abs() <= 1e-6 * e0);
    }
}

#[test]
fn nan_after_t1_is_reported_near_t1() {
    let sys = FnSystem(|t: f64, q: &V1, _v: &V1| if t > 1.0 { V1::new(f64::NAN) } else { -q });
    match integrate(
        &sys,
        &V1::new(1.0),
        &V1::new(0.0),
        &IntegrateOptions::new(Method::dopri5(1e-8), 3.0),
    ) {
        Err(IntegrateError::NonFinite { t }) | Err(IntegrateError::StepSizeCollapsed { t, .. }) => {
            assert!((1.0 - 1e-6..=1.0).contains(&t), "stopped at {t}");
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
    match integrate(
        &sys,
        &V1::new(1.0),
        &V1::new(0.0),
        &IntegrateOptions::new(Method::Rk4 { step: 0.1 }, 3.0),
    ) {
        Err(IntegrateError::NonFinite { t }) => {
            assert!((0.9..=1.0 + 1e-12).contains(&t), "stopped at {t}")
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
}

/// `q'' = q²` from `q(0) = 1, v(0) = 1` has energy `½v² − q³/3 = 1/6` and blows up at
/// `T = ∫₁^∞ dq / sqrt((2q³ + 1)/3) = 2√3 ∫₀¹ du / sqrt(2 + u⁶)` (with `q = u⁻²`).
#[test]
fn finite_time_blowup_stops_before_the_blowup_time() {
    let n = 2000;
    let f = |u: f64| 1.0 / (2.0 + u.powi(6)).sqrt();
    let h = 1.0 / n as f64;
    let simpson: f64 = (0..=n)
        .map(|i| {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * f(i as f64 * h)
        })
        .sum::<f64>()
        * h
        / 3.0;
    let blowup = 2.0 * 3f64.sqrt() * simpson;
    assert!((2.0..3.0).contains(&blowup));
    let sys = FnSystem(|_t: f64, q: &V1, _v: &V1| V1::new(q[0] * q[0]));
    let method = Method::Dopri5(Adaptive {
        max_steps: 100_000,
        ..match Method::dopri5(1e-10) {
            Method::Dopri5(a) => a,
            _ => unreachable!(),
        }
    });
    let mut last_t = 0.0;
    let result = integrate_with(
        &sys,
        &V1::new(1.0),
        &V1::new(1.0),
        &IntegrateOptions::new(method, 5.0),
        &mut |s| {
            // the energy is conserved while the solution is resolved
            if s.q1[0] < 1e3 {
                let e = 0.5 * s.v1[0] * s.v1[0] - s.q1[0].powi(3) / 3.0;
                assert!(
                    (e - 1.0 / 6.0).abs() <= 1e-6 * s.q1[0].powi(3),
                    "energy {e} at t = {}",
                    s.t1
                );
            }
            last_t = s.t1;
        },
    );
    let t = match result {
        Err(IntegrateError::NonFinite { t })
        | Err(IntegrateError::StepSizeCollapsed { t, .. })
        | Err(IntegrateError::TooManySteps { t, .. }) => t,
        other => panic!("expected a blow-up error, got {other:?}"),
    };
    assert!(
        t < blowup,
        "stopped at {t}, after the blow-up time {blowup}"
    );
    assert!(
        t > blowup - 1e-3,
        "stopped at {t}, long before the blow-up time {blowup}"
    );
    assert!(last_t <= t);
}

#[test]
fn invalid_arguments_are_rejected() {
    let q = V1::new(1.0);
    let v = V1::new(0.0);
    let sys = oscillator();
    let invalid = |r: Result<
        Trajectory<SVector<f64, 1>>,
        IntegrateError<std::convert::Infallible>,
    >| { matches!(r, Err(IntegrateError::InvalidArgument(_))) };
    let m = Method::dopri5(1e-8);
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(m, 1.0).starting_at(1.0)
        )),
        "t1 = t0"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(m, 0.5).starting_at(1.0)
        )),
        "t1 < t0"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(m, f64::INFINITY)
        )),
        "infinite t1"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(m, 1.0).starting_at(f64::NAN)
        )),
        "NaN t0"
    );
    assert!(
        invalid(integrate(
            &sys,
            &V1::new(f64::NAN),
            &v,
            &IntegrateOptions::new(m, 1.0)
        )),
        "NaN q0"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &V1::new(f64::INFINITY),
            &IntegrateOptions::new(m, 1.0)
        )),
        "infinite v0"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(Method::Rk4 { step: 0.0 }, 1.0)
        )),
        "RK4 step 0"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(Method::Rk4 { step: -0.1 }, 1.0)
        )),
        "RK4 step < 0"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(Method::Rk4 { step: f64::NAN }, 1.0)
        )),
        "RK4 NaN"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(m, 1.0).sampled_every(0.0)
        )),
        "sample_dt 0"
    );
    assert!(
        invalid(integrate(
            &sys,
            &q,
            &v,
            &IntegrateOptions::new(m, 1.0).sampled_every(-1.0)
        )),
        "sample_dt < 0"
    );
    let Method::Dopri5(base) = m else {
        unreachable!()
    };
    for bad in [
        Adaptive { rtol: 0.0, ..base },
        Adaptive {
            rtol: -1e-6,
            ..base
        },
        Adaptive { atol: -1.0, ..base },
        Adaptive { h_min: 0.0, ..base },
        Adaptive {
            h_min: 1.0,
            h_max: 0.5,
            ..base
        },
    ] {
        for method in [Method::Dopri5(bad), Method::Dop853(bad)] {
            assert!(
                invalid(integrate(&sys, &q, &v, &IntegrateOptions::new(method, 1.0))),
                "{method:?}"
            );
        }
    }
    // a valid call with the same system succeeds
    assert!(integrate(&sys, &q, &v, &IntegrateOptions::new(m, 1.0)).is_ok());
}

/// The error of a failing right-hand side, carrying the time at which it failed.
#[derive(Debug, Clone, PartialEq)]
struct Broken {
    at: f64,
}

impl fmt::Display for Broken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "broken at {}", self.at)
    }
}

impl std::error::Error for Broken {}

/// `q'' = −q` until `t = 1.5`, then an error.
struct Fragile;

impl SecondOrderSystem<SVector<f64, 1>> for Fragile {
    type Error = Broken;
    fn acceleration(&self, t: f64, q: &V1, _v: &V1) -> Result<V1, Broken> {
        if t > 1.5 {
            Err(Broken { at: t })
        } else {
            Ok(-q)
        }
    }
}

#[test]
fn system_errors_propagate_with_their_time() {
    for method in [Method::dopri5(1e-8), Method::Rk4 { step: 0.1 }] {
        let mut last_t = 0.0;
        let result = integrate_with(
            &Fragile,
            &V1::new(1.0),
            &V1::new(0.0),
            &IntegrateOptions::new(method, 3.0),
            &mut |s| {
                last_t = s.t1;
            },
        );
        match result {
            Err(IntegrateError::System { t, source }) => {
                assert_eq!(source, Broken { at: t }, "{method:?}");
                assert!(
                    t > 1.5 && t > last_t,
                    "{method:?}: failed at {t}, last step ended at {last_t}"
                );
                assert!(
                    last_t <= 1.5 && last_t > 1.0,
                    "{method:?}: last step ended at {last_t}"
                );
                if let Method::Rk4 { step } = method {
                    assert!(t <= last_t + step + 1e-12);
                }
            }
            other => panic!("{method:?}: expected a System error, got {other:?}"),
        }
    }
    // through `integrate` too, and its Display names the time
    let err = integrate(
        &Fragile,
        &V1::new(1.0),
        &V1::new(0.0),
        &IntegrateOptions::new(Method::Rk4 { step: 0.1 }, 3.0),
    )
    .unwrap_err();
    assert!(matches!(err, IntegrateError::System { .. }));
    assert!(std::error::Error::source(&err).is_some());
}

/// `x² + y² − 1`.
struct UnitCircle;

impl SmoothMap<2, 1> for UnitCircle {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 1> {
        Vector1::new(q[0] * q[0] + q[1] * q[1] - T::one())
    }
}

/// Free motion `q'' = 0` projected onto the unit circle after every RK4 step. RK4 is exact for
/// free motion, so each step moves `h s` along the tangent, the projection brings the point back
/// radially (angle advances by `atan(h s)`) and the velocity loses its radial part
/// (`s ↦ s / sqrt(1 + h² s²)`): the closed-form recursion the trajectory must follow.
#[test]
fn projection_keeps_free_motion_on_the_circle() {
    let n = LevelSet::new(&Flat, &UnitCircle);
    let free = FnSystem(|_t: f64, _q: &V2, _v: &V2| V2::zeros());
    let h = 0.01;
    let traj = integrate(
        &free,
        &V2::new(1.0, 0.0),
        &V2::new(0.0, 1.0),
        &IntegrateOptions::new(Method::Rk4 { step: h }, 5.0).projected_by(&n),
    )
    .unwrap();
    assert_eq!(traj.len(), 501);
    let (mut theta, mut s) = (0.0f64, 1.0f64);
    for (k, (q, v)) in traj.q.iter().zip(&traj.v).enumerate() {
        assert!(
            (q.norm() - 1.0).abs() <= 1e-12,
            "|q| = {} at step {k}",
            q.norm()
        );
        assert!(
            q.dot(v).abs() <= 1e-12,
            "radial velocity {} at step {k}",
            q.dot(v)
        );
        let (sn, cs) = theta.sin_cos();
        assert!(
            (q - V2::new(cs, sn)).norm() <= 1e-10,
            "step {k}: q = {q}, expected angle {theta}"
        );
        assert!(
            (v - V2::new(-sn, cs) * s).norm() <= 1e-10,
            "step {k}: v = {v}, expected speed {s}"
        );
        theta += (h * s).atan();
        s /= (1.0 + h * h * s * s).sqrt();
    }
}

/// Uniform circular motion `q'' = −|v|² q / |q|²` (the constrained free particle) with Dopri5
/// and the projection: `|q| = 1` at every step and the phase follows `(cos t, sin t)`.
#[test]
fn projection_with_dopri5_tracks_circular_motion() {
    let n = LevelSet::new(&Flat, &UnitCircle);
    let sys = FnSystem(|_t: f64, q: &V2, v: &V2| -q * (v.norm_squared() / q.norm_squared()));
    let traj = integrate(
        &sys,
        &V2::new(1.0, 0.0),
        &V2::new(0.0, 1.0),
        &IntegrateOptions::new(Method::dopri5(1e-10), 6.0).projected_by(&n),
    )
    .unwrap();
    assert!(traj.len() > 10);
    for (t, (q, v)) in traj.t.iter().zip(traj.q.iter().zip(&traj.v)) {
        assert!(
            (q.norm() - 1.0).abs() <= 1e-12,
            "|q| = {} at t = {t}",
            q.norm()
        );
        assert!(q.dot(v).abs() <= 1e-12);
        assert!(
            (q - V2::new(t.cos(), t.sin())).norm() <= 1e-7,
            "q({t}) = {q}"
        );
    }
    // the projection is also applied to the initial state
    let traj = integrate(
        &sys,
        &V2::new(2.0, 0.0),
        &V2::new(0.5, 1.0),
        &IntegrateOptions::new(Method::dopri5(1e-10), 1.0).projected_by(&n),
    )
    .unwrap();
    assert!((traj.q[0] - V2::new(1.0, 0.0)).norm() <= 1e-12);
    assert!((traj.v[0] - V2::new(0.0, 1.0)).norm() <= 1e-12);
    // and a projection that fails is reported with its time
    let bad = LevelSet::new(&Flat, &UnitCircle);
    let r = integrate(
        &sys,
        &V2::zeros(),
        &V2::new(0.0, 1.0),
        &IntegrateOptions::new(Method::dopri5(1e-10), 1.0).projected_by(&bad),
    );
    assert!(
        matches!(r, Err(IntegrateError::Projection { t, .. }) if t == 0.0),
        "{r:?}"
    );
}

/// Metric energy of a sampled geodesic on a fixed metric, checked at the interpolated samples
/// too (the grid output of `geodesic`).
#[test]
fn geodesic_sampling_on_the_grid() {
    let g = Flat;
    let q = Vector2::new(0.0, 0.0);
    let v = Vector2::new(1.0, 2.0);
    let traj = geodesic(&g, &q, &v, 1.0, &Method::dopri5(1e-10), Some(0.125)).unwrap();
    assert_eq!(traj.len(), 9);
    for (t, qi) in traj.t.iter().zip(&traj.q) {
        assert!((qi - v * *t).norm() <= 1e-12, "straight line at {t}: {qi}");
        assert!((Metric::<2>::norm(&g, qi, &v) - v.norm()).abs() <= 1e-12);
    }
}
