//! Geometry benchmarks against the Python peers (geomstats 2.8.0, EinsteinPy 0.5.0) measured by
//! `../shared/bench/python-geometry/run.sh` on the same inputs:
//! - Christoffel symbols of Schwarzschild (M = 1) at (t, r, θ, φ) = (0, 40, π/2, 0);
//! - Christoffel symbols, exp (rtol 1e-10) and log (default options, and rtol = tol = 1e-10)
//!   of the torus of revolution
//!   G = diag((2 + cos v)², 1) as a user metric, at b = (0.3, 0.2), v = (0.6, 0.9);
//! - the closed-form log on S², single point;
//! - the log of the hyperbolic half-plane `G = I / y²` written as a user metric (no closed
//!   form: the globalized shooting solver), on a moderate pair (0.3, 1.0) → (−0.5, 1.8), where
//!   Newton from the first guess converges, and on issue 23's pair (0, 0.2) → (1.5, 2.5),
//!   where it needs the continuation; and the closed form (`PoincareHalfPlane::log`) on the
//!   moderate pair;
//! - EinsteinPy's Schwarzschild timelike orbit: r₀ = 40, p_r = 0, L = 3.83405, proper time
//!   5000 × 0.5 = 2500 (r between about 4.5 and 40, about 7 turns), by DOP853 at rtol 1e-12
//!   with the projection onto g(u, u) = −1.
//!
//! Accuracy figures (log error, orbit energy drift) are printed once, outside the timing.

use covariant_geom::connection::{ConstantSpeed, Geodesic, exp};
use covariant_geom::integrate::{IntegrateOptions, Method, integrate_with};
use covariant_geom::log::{LogOptions, log};
use covariant_geom::spaces::{PoincareHalfPlane, S2, Schwarzschild};
use covariant_geom::{LeviCivita, Metric, metric_fn};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix2, Vector2, Vector3, Vector4};
use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;
use std::time::Duration;

fn christoffel(c: &mut Criterion) {
    let bh = Schwarzschild::new(1.0);
    let q = Vector4::new(0.0, 40.0, FRAC_PI_2, 0.0);
    c.bench_function("christoffel/schwarzschild", |b| {
        b.iter(|| LeviCivita::at(&bh, black_box(&q)).unwrap().christoffel())
    });
    let torus = metric_fn!(<T, 2> [] |q| {
        let w = q[1].cos() + 2.0;
        Matrix2::new(w * w, T::zero(), T::zero(), T::one())
    });
    let b1 = Vector2::new(0.3, 0.2);
    c.bench_function("christoffel/torus_user_metric", |b| {
        b.iter(|| {
            LeviCivita::at(&torus, black_box(&b1))
                .unwrap()
                .christoffel()
        })
    });
}

fn exp_log(c: &mut Criterion) {
    let torus = metric_fn!(<T, 2> [] |q| {
        let w = q[1].cos() + 2.0;
        Matrix2::new(w * w, T::zero(), T::zero(), T::one())
    });
    let (b1, v1) = (Vector2::new(0.3, 0.2), Vector2::new(0.6, 0.9));
    let reference = exp(&torus, &b1, &v1, 1e-14).unwrap();
    let at_1e10 = exp(&torus, &b1, &v1, 1e-10).unwrap();
    eprintln!(
        "torus exp rtol 1e-10: max |exp - exp_ref(rtol 1e-14)| = {:.1e}",
        (at_1e10 - reference).amax()
    );
    c.bench_function("exp/torus_rtol_1e-10", |b| {
        b.iter(|| exp(&torus, black_box(&b1), black_box(&v1), 1e-10).unwrap())
    });
    let opts = LogOptions::default();
    let w = log(&torus, &b1, &reference, &opts).unwrap();
    eprintln!(
        "torus log: max |log(exp_ref(v)) - v| = {:.1e}",
        (w - v1).amax()
    );
    c.bench_function("log/torus_shooting", |b| {
        b.iter(|| log(&torus, black_box(&b1), black_box(&reference), &opts).unwrap())
    });
    // at the accuracy the target asks for (error ≤ 1e-10): geodesics at rtol 1e-10
    let target = LogOptions {
        rtol: 1e-10,
        tol: 1e-10,
        ..LogOptions::default()
    };
    let w = log(&torus, &b1, &reference, &target).unwrap();
    eprintln!(
        "torus log, rtol = tol = 1e-10: max |log(exp_ref(v)) - v| = {:.1e}",
        (w - v1).amax()
    );
    c.bench_function("log/torus_shooting_rtol_1e-10", |b| {
        b.iter(|| log(&torus, black_box(&b1), black_box(&reference), &target).unwrap())
    });
    // the hyperbolic half-plane as a user would write it: no closed form, so `log` shoots
    let half_plane = metric_fn!(<T, 2> [] |q| {
        let w = (q[1] * q[1]).recip();
        Matrix2::new(w, T::zero(), T::zero(), w)
    });
    for (name, hq, hp) in [
        (
            "log/half_plane_shooting_moderate",
            Vector2::new(0.3, 1.0),
            Vector2::new(-0.5, 1.8),
        ),
        (
            "log/half_plane_shooting_issue23",
            Vector2::new(0.0, 0.2),
            Vector2::new(1.5, 2.5),
        ),
    ] {
        let w = log(&half_plane, &hq, &hp, &opts).unwrap();
        eprintln!(
            "{name}: max |log - closed form| = {:.1e}, |d - arccosh| = {:.1e}",
            (w - PoincareHalfPlane.log(&hq, &hp)).amax(),
            (half_plane.norm(&hq, &w) - PoincareHalfPlane.distance(&hq, &hp)).abs()
        );
        c.bench_function(name, |b| {
            b.iter(|| log(&half_plane, black_box(&hq), black_box(&hp), &opts).unwrap())
        });
    }
    let (hq, hp) = (Vector2::new(0.3, 1.0), Vector2::new(-0.5, 1.8));
    c.bench_function("log/half_plane_closed_form", |b| {
        b.iter(|| PoincareHalfPlane.log(black_box(&hq), black_box(&hp)))
    });
    let p = Vector3::new(0.48, -0.6, 0.64);
    let q = Vector3::new(-0.36, 0.8, 0.48);
    c.bench_function("log/s2_closed_form", |b| {
        b.iter(|| S2::log(black_box(&p), black_box(&q)).unwrap())
    });
}

/// EinsteinPy's case: returns (steps, max relative energy drift, max relative L drift,
/// max |g(u, u) + 1|, r range, turns).
fn orbit(bh: &Schwarzschild, rtol: f64) -> (usize, f64, f64, f64, (f64, f64), f64) {
    let (r0, l) = (40.0, 3.83405);
    let q0 = Vector4::new(0.0, r0, FRAC_PI_2, 0.0);
    let f = 1.0 - 2.0 / r0;
    let ut = ((1.0 + l * l / (r0 * r0)) / f).sqrt();
    let v0 = Vector4::new(ut, 0.0, 0.0, l / (r0 * r0));
    let (e0, l0) = bh.energy_angular_momentum(&q0, &v0);
    let projection = ConstantSpeed {
        metric: bh,
        value: -1.0,
    };
    let (mut de, mut dl, mut dn) = (0.0f64, 0.0f64, 0.0f64);
    let (mut rmin, mut rmax) = (r0, r0);
    let mut phi = 0.0;
    let stats = integrate_with(
        &Geodesic(bh),
        &q0,
        &v0,
        &IntegrateOptions::new(Method::dop853(rtol), 2500.0).projected_by(&projection),
        &mut |s| {
            let (e, ll) = bh.energy_angular_momentum(s.q1, s.v1);
            de = de.max((e / e0 - 1.0).abs());
            dl = dl.max((ll / l0 - 1.0).abs());
            dn = dn.max((bh.inner(s.q1, s.v1, s.v1) + 1.0).abs());
            rmin = rmin.min(s.q1[1]);
            rmax = rmax.max(s.q1[1]);
            phi = s.q1[3];
        },
    )
    .unwrap();
    (
        stats.accepted,
        de,
        dl,
        dn,
        (rmin, rmax),
        phi / (2.0 * std::f64::consts::PI),
    )
}

fn schwarzschild_orbit(c: &mut Criterion) {
    let bh = Schwarzschild::new(1.0);
    for rtol in [1e-12, 1e-13] {
        let (steps, de, dl, dn, (rmin, rmax), turns) = orbit(&bh, rtol);
        eprintln!(
            "orbit rtol {rtol:.0e}: {steps} steps, max|dE/E| = {de:.1e}, max|dL/L| = {dl:.1e}, \
             max|g(u,u)+1| = {dn:.1e}, r in [{rmin:.2}, {rmax:.2}], {turns:.2} turns"
        );
    }
    let mut group = c.benchmark_group("orbit");
    group.sample_size(20);
    group.bench_function("schwarzschild_timelike_rtol_1e-12", |b| {
        b.iter(|| orbit(black_box(&bh), 1e-12))
    });
    group.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
}

criterion_group! {
    name = benches;
    config = config();
    targets = christoffel, exp_log, schwarzschild_orbit
}
criterion_main!(benches);
