//! Criterion benchmarks of geom's integrators: the symplectic Gauss-Legendre method against
//! Dormand-Prince at equal accuracy on a long torus geodesic, and the per-step cost of each
//! method.
//!
//! Run with `cargo bench -p covariant-geom --bench integrators`. The torus is the one of the
//! tests (`geom/tests/geom/symplectic.rs`): R = 2, r = 1, q0 = (0, 0.3), v0 = (0.3, 0.8),
//! t = 10⁴. Gauss-Legendre (3 stages, step 0.35: 28 572 steps) reaches a relative energy error
//! of 7.9e-9; Dormand-Prince needs rtol 1e-11 (329 037 steps) for 4.4e-9, and does not reach it
//! at rtol 3e-11. Figures go to BENCHMARKS.md with this command.

use covariant_geom::connection::Geodesic;
use covariant_geom::integrate::{IntegrateOptions, Method, integrate_with};
use covariant_geom::spaces::EmbeddedTorus;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use std::hint::black_box;

/// Integrates the torus geodesic to `t1` and returns the final state and the step count.
fn torus_run(method: Method, t1: f64) -> (Vector2<f64>, Vector2<f64>, usize) {
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let (q0, v0) = (Vector2::new(0.0, 0.3), Vector2::new(0.3, 0.8));
    let mut end = (q0, v0);
    let stats = integrate_with(
        &Geodesic(&torus),
        &q0,
        &v0,
        &IntegrateOptions::new(method, t1),
        &mut |s| end = (*s.q1, *s.v1),
    )
    .expect("torus geodesic");
    (end.0, end.1, stats.accepted)
}

fn torus_equal_accuracy(c: &mut Criterion) {
    let mut group = c.benchmark_group("torus_1e4");
    group.sample_size(10);
    for (name, method) in [
        ("gauss_legendre_h0.35", Method::gauss_legendre(0.35)),
        ("dopri5_rtol1e-11", Method::dopri5(1e-11)),
        ("dopri5_rtol1e-10", Method::dopri5(1e-10)),
    ] {
        group.bench_function(name, |b| b.iter(|| torus_run(black_box(method), 1e4)));
    }
    group.finish();
}

fn torus_per_step(c: &mut Criterion) {
    // t = 100: the same methods over 1 % of the horizon, for the cost per step
    let mut group = c.benchmark_group("torus_1e2");
    for (name, method) in [
        ("gauss_legendre_h0.35", Method::gauss_legendre(0.35)),
        (
            "gauss_legendre2_h0.1",
            Method::GaussLegendre {
                step: 0.1,
                stages: 2,
            },
        ),
        ("dopri5_rtol1e-11", Method::dopri5(1e-11)),
        ("rk4_h0.01", Method::rk4(0.01)),
    ] {
        group.bench_function(name, |b| b.iter(|| torus_run(black_box(method), 100.0)));
    }
    group.finish();
}

criterion_group!(benches, torus_equal_accuracy, torus_per_step);
criterion_main!(benches);
