//! Stopping rules of the implicit and iterative methods that do not depend on the size of the
//! coordinates (issue 23): a cyclic offset of the torus angle leaves Gauss-Legendre's and the
//! implicit midpoint's energy error unchanged, the error stays bounded over t = 1e5, and an event
//! is located as finely late in an integration as early.

use covariant_geom::Metric;
use covariant_geom::connection::Geodesic;
use covariant_geom::integrate::{
    FnSystem, IntegrateOptions, Method, integrate_until, integrate_with,
};
use covariant_geom::spaces::EmbeddedTorus;
use nalgebra::{Vector1, Vector2};

type V2 = Vector2<f64>;

/// The largest relative energy error of the torus geodesic (R = 2, r = 1) from
/// `(u, v) = (u0, 0.3)` with velocity `(0.3, 0.8)` over `[0, t1]`, and the samples
/// `(t, relative error)` every `every` steps.
fn torus_energy(u0: f64, method: Method, t1: f64, every: usize) -> (f64, Vec<(f64, f64)>) {
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let (q0, v0) = (V2::new(u0, 0.3), V2::new(0.3, 0.8));
    let energy = |q: &V2, v: &V2| 0.5 * torus.inner(q, v, v);
    let e0 = energy(&q0, &v0);
    let (mut worst, mut samples, mut k) = (0.0f64, Vec::new(), 0usize);
    integrate_with(
        &Geodesic(&torus),
        &q0,
        &v0,
        &IntegrateOptions::new(method, t1),
        &mut |s| {
            let de = (energy(s.q1, s.v1) - e0) / e0;
            worst = worst.max(de.abs());
            k += 1;
            if k % every == 0 {
                samples.push((s.t1, de));
            }
        },
    )
    .unwrap();
    (worst, samples)
}

#[test]
fn a_cyclic_offset_leaves_the_energy_error_of_the_implicit_methods_unchanged() {
    // u is cyclic (the metric depends on v only): starting at u = 0, 3000 or 1e6 is the same
    // motion, and the stage iteration must stop at the same accuracy for each
    for (method, t1) in [
        (Method::gauss_legendre(0.05), 1000.0),
        (
            Method::GaussLegendre {
                step: 0.05,
                stages: 1,
            },
            200.0,
        ),
    ] {
        let errors: Vec<f64> = [0.0, 3000.0, 1e6]
            .iter()
            .map(|&u0| torus_energy(u0, method, t1, usize::MAX).0)
            .collect();
        let (lo, hi) = errors.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| {
            (lo.min(e), hi.max(e))
        });
        assert!(
            hi <= 2.0 * lo,
            "{method:?}: energy errors at offsets 0, 3000, 1e6: {errors:?}"
        );
    }
}

#[test]
fn gauss_legendre_energy_error_has_no_drift_over_t_1e5() {
    // offset 3000 in the cyclic angle, step 0.5: the least-squares slope of the energy error
    // against time, times the span, is well below the size of the bounded error itself (a
    // drift would make it the larger)
    let (worst, samples) = torus_energy(3000.0, Method::gauss_legendre(0.5), 1e5, 200);
    let n = samples.len() as f64;
    let (mt, me) = samples
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, e)| (a + t / n, b + e / n));
    let (sxy, sxx) = samples.iter().fold((0.0, 0.0), |(a, b), (t, e)| {
        (a + (t - mt) * (e - me), b + (t - mt) * (t - mt))
    });
    let slope = sxy / sxx;
    assert!(worst < 1e-6, "energy error {worst:e}");
    assert!(
        slope.abs() * 1e5 <= 0.1 * worst,
        "fitted drift {:e} over t = 1e5 against a bounded error of {worst:e}",
        slope * 1e5
    );
}

#[test]
fn an_event_late_in_time_is_located_as_finely_as_an_early_one() {
    // free fall from 1 m started at t = 0 and at t = 1e6: the ground at t0 + √(2/g) in both
    let g = 9.81;
    let sys = FnSystem(move |_t: f64, _q: &Vector1<f64>, _v: &Vector1<f64>| Vector1::new(-g));
    for t0 in [0.0, 1e6] {
        let opts = IntegrateOptions::new(Method::dopri5(1e-12), t0 + 5.0).starting_at(t0);
        let (_, hit) = integrate_until(
            &sys,
            &Vector1::new(1.0),
            &Vector1::new(0.0),
            &opts,
            &mut |_t, q, _v| Ok(q[0]),
            &mut |_| {},
        )
        .unwrap();
        let hit = hit.unwrap();
        // the round-off of t at 1e6 is 1.2e-10
        assert!(
            (hit.t - t0 - (2.0 / g).sqrt()).abs() < 1e-9,
            "t0 = {t0}: {}",
            hit.t - t0
        );
    }
}
