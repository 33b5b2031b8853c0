//! Charts with domains and atlases: a computation that leaves its chart is a typed error; on an
//! atlas it continues in another chart. Checked against closed-form great circles and holonomy,
//! and the transition maps against the embeddings of S² in R³.

use approx::assert_relative_eq;
use covariant_geom::atlas::{
    AtlasGeodesic, exp_on_atlas, integrate_on_atlas, parallel_transport_on_atlas,
};
use covariant_geom::connection::{exp, parallel_transport};
use covariant_geom::integrate::{IntegrateError, IntegrateOptions, Method};
use covariant_geom::spaces::{SphereSpherical, TwoChartAtlas};
use covariant_geom::{Atlas, GeomError, Metric, Real, SmoothMap};
use nalgebra::{SVector, Vector2, Vector3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

type V2 = Vector2<f64>;

/// The closed-form embeddings of the charts of the built-in atlases into R³ (radius `r`).
#[derive(Clone, Copy)]
enum Embedding {
    /// `r (sin θ cos φ, sin θ sin φ, cos θ)`.
    SphericalZ(f64),
    /// `r (cos θ, sin θ cos φ, sin θ sin φ)`.
    SphericalX(f64),
    /// Inverse stereographic projection from the north pole `(0, 0, r)`.
    North(f64),
    /// Inverse stereographic projection from the south pole `(0, 0, −r)`.
    South(f64),
}

impl SmoothMap<2, 3> for Embedding {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 3> {
        match *self {
            Embedding::SphericalZ(r) => {
                let (st, ct) = q[0].sin_cos();
                let (sp, cp) = q[1].sin_cos();
                Vector3::new(st * cp, st * sp, ct) * T::from(r)
            }
            Embedding::SphericalX(r) => {
                let (st, ct) = q[0].sin_cos();
                let (sp, cp) = q[1].sin_cos();
                Vector3::new(ct, st * cp, st * sp) * T::from(r)
            }
            Embedding::North(r) | Embedding::South(r) => {
                let s = q[0] * q[0] + q[1] * q[1];
                let d = (s + r * r).recip();
                let z = (s - r * r) * r * d;
                let sign = if matches!(self, Embedding::North(_)) {
                    1.0
                } else {
                    -1.0
                };
                Vector3::new(q[0] * (2.0 * r * r) * d, q[1] * (2.0 * r * r) * d, z * sign)
            }
        }
    }
}

fn embeddings(spherical: bool, r: f64) -> [Embedding; 2] {
    if spherical {
        [Embedding::SphericalZ(r), Embedding::SphericalX(r)]
    } else {
        [Embedding::North(r), Embedding::South(r)]
    }
}

/// The example: from the equator heading north with speed 3, `exp` in spherical
/// coordinates leaves the chart at the pole (t = π/6); it is an error at that time, not
/// θ = −1.43.
#[test]
fn exp_that_leaves_the_spherical_chart_is_an_outside_domain_error() {
    let s2 = SphereSpherical::unit();
    let q = V2::new(FRAC_PI_2, 0.0);
    let v = V2::new(-3.0, 0.0);
    match exp(&s2, &q, &v, 1e-10) {
        Err(IntegrateError::OutsideDomain {
            t,
            source: GeomError::OutsideDomain { coordinate, .. },
        }) => {
            assert_eq!(coordinate, 0);
            assert_relative_eq!(t, PI / 6.0, epsilon = 1e-6);
        }
        other => panic!("expected OutsideDomain, got {other:?}"),
    }
    // inside the chart it is still the closed form θ = π/2 − 3t
    let p = exp(&s2, &q, &(v * 0.4), 1e-10).unwrap();
    assert_relative_eq!(p, V2::new(FRAC_PI_2 - 1.2, 0.0), epsilon = 1e-8);
    // parallel transport along a curve through the pole is an error too
    let curve = |t: f64| (V2::new(1.0 - t, 0.0), V2::new(-1.0, 0.0));
    assert!(matches!(
        parallel_transport(&s2, curve, 0.0, 2.0, &V2::new(0.0, 1.0), 100),
        Err(GeomError::OutsideDomain { .. })
    ));
}

/// On the spherical atlas, the same `exp` goes over the pole to `(3 − π/2, π)`.
#[test]
fn exp_on_the_atlas_goes_over_the_pole() {
    let s2 = TwoChartAtlas::sphere_spherical(1.0);
    let (chart, p, v) =
        exp_on_atlas(&s2, 0, &V2::new(FRAC_PI_2, 0.0), &V2::new(-3.0, 0.0), 1e-11).unwrap();
    assert_eq!(chart, 0);
    assert_relative_eq!(p[0], 3.0 - FRAC_PI_2, epsilon = 1e-8);
    assert_relative_eq!(p[1].abs(), PI, epsilon = 1e-8);
    // the final velocity, in the end's chart: past the pole the meridian heads south, θ′ = +3
    assert_relative_eq!(v, V2::new(3.0, 0.0), epsilon = 1e-8);
}

/// A great circle through both poles, followed for ten turns on each built-in atlas, stays on
/// the closed form `(cos t, 0, sin t)` (embedded) at every sample, switching charts near each
/// pole, and comes back to its start.
#[test]
fn great_circle_through_both_poles_for_ten_turns() {
    for spherical in [true, false] {
        let run = great_circle_ten_turns(spherical, 0.0, Method::dopri5(1e-12));
        assert!(run.worst < 1e-8, "spherical = {spherical}: {run:?}");
        assert!(run.end < 1e-8, "spherical = {spherical}: {run:?}");
    }
}

/// The symplectic methods cross chart switches. Ten turns of a great circle that passes 20°
/// from both poles (so it leaves every chart's good region), on both atlases, at the steps:
/// - three-stage Gauss-Legendre converges at its order 6 across the switches: from h = 0.1 to
///   h = 0.05 the largest distance to the closed form falls by at least 2^5.5 (measured 58 and
///   86), to below 1e-7 at h = 0.05 (measured 1.3e-8 and 5.2e-10);
/// - the conformal variant (here undamped: the triple jump of Gauss-Legendre) at h = 0.05 stays
///   within 1e-6 (measured 3.4e-7 and 1.4e-8);
/// - the speed error |g(v, v) − 1| of Gauss-Legendre at h = 0.05 stays below 1e-8 (measured
///   8.5e-10 and 3.4e-11 in the last turn). It is not bounded in the number of switches: the
///   modified Hamiltonian that the method conserves depends on the chart, and the last turn's
///   error is about ten times the first's (at most 15 times here), a linear growth in the
///   number of switches, not the secular drift of an explicit method in one chart.
#[test]
fn great_circle_ten_turns_by_gauss_legendre_across_chart_switches() {
    let beta = 20f64.to_radians();
    for spherical in [true, false] {
        let coarse = great_circle_ten_turns(spherical, beta, Method::gauss_legendre(0.1));
        let fine = great_circle_ten_turns(spherical, beta, Method::gauss_legendre(0.05));
        let order = (coarse.worst / fine.worst).log2();
        assert!(order >= 5.5, "spherical = {spherical}: order {order}");
        assert!(fine.worst < 1e-7 && fine.end < 1e-7, "{fine:?}");
        assert!(fine.speed.1 < 1e-8, "{fine:?}");
        assert!(fine.speed.1 <= 15.0 * fine.speed.0, "{fine:?}");
        let per_turn = if spherical { 4 } else { 2 };
        assert!(fine.switches >= 10 * per_turn, "{fine:?}");
        let conformal =
            great_circle_ten_turns(spherical, beta, Method::conformal_gauss_legendre(0.05));
        assert!(conformal.worst < 1e-6, "{conformal:?}");
    }
}

/// What [`great_circle_ten_turns`] measured.
#[derive(Debug)]
struct CircleRun {
    /// Largest distance (position and velocity, embedded in R³) to the closed form.
    worst: f64,
    /// Distance to the start after the ten turns.
    end: f64,
    /// Largest speed error `|g(v, v) − 1|` in the first and in the last turn.
    speed: (f64, f64),
    /// Chart switches.
    switches: usize,
}

/// Follows for ten turns, by `method` on the spherical or stereographic atlas of S², the great
/// circle `cos t e₁ + sin t e₂` with `e₁ = (1, 0, 0)`, `e₂ = (0, sin β, cos β)` (it passes `β`
/// from both poles), and measures it against the closed form at every sample (on a grid for
/// Dormand-Prince, at the steps for the fixed-step methods). Every sample must lie in its
/// chart's domain, and there must be one switch near each chart's bad points per turn (the
/// four poles of the two spherical charts, the two centres of projection of the stereographic
/// ones).
fn great_circle_ten_turns(spherical: bool, beta: f64, method: Method) -> CircleRun {
    let r = 1.0;
    let emb = embeddings(spherical, r);
    let (sb, cb) = beta.sin_cos();
    let (atlas, q0, v0): (Box<dyn Atlas<2>>, V2, V2) = if spherical {
        // ∂θ = (0, 0, −1) and ∂φ = (0, 1, 0) at (π/2, 0)
        let a = TwoChartAtlas::sphere_spherical(r);
        (Box::new(a), V2::new(FRAC_PI_2, 0.0), V2::new(-cb, sb))
    } else {
        // (1, 0, 0) is (1, 0) in the north chart, where ∂x = (0, 0, 1) and ∂y = (0, 1, 0)
        let a = TwoChartAtlas::sphere_stereographic(r);
        (Box::new(a), V2::new(1.0, 0.0), V2::new(cb, sb))
    };
    let (e1, e2) = (Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, sb, cb));
    let (p0, dp0) = emb[0].push_forward(&q0, &v0);
    assert_relative_eq!(p0, e1, epsilon = 1e-15);
    assert_relative_eq!(dp0, e2, epsilon = 1e-15);
    let t1 = 10.0 * TAU;
    let sample_dt = matches!(method, Method::Dopri5(_)).then_some(0.05);
    let opts = IntegrateOptions::new(method, t1).sampling(sample_dt);
    let traj = integrate_on_atlas(&AtlasGeodesic(atlas.as_ref()), 0, &q0, &v0, &opts).unwrap();
    let mut run = CircleRun {
        worst: 0.0,
        end: 0.0,
        speed: (0.0, 0.0),
        switches: 0,
    };
    for i in 0..traj.len() {
        let t = traj.t[i];
        let c = traj.chart[i];
        let (p, dp) = emb[c].push_forward(&traj.q[i], &traj.v[i]);
        let exact = e1 * t.cos() + e2 * t.sin();
        let dexact = e2 * t.cos() - e1 * t.sin();
        run.worst = run.worst.max((p - exact).norm()).max((dp - dexact).norm());
        assert!(atlas.check_domain(c, &traj.q[i]).is_ok());
        if i > 0 && c != traj.chart[i - 1] {
            run.switches += 1;
        }
        let lc = atlas.connection(c, &traj.q[i]).unwrap();
        let speed_error = (traj.v[i].dot(&lc.flat(&traj.v[i])) - 1.0).abs();
        if t <= TAU {
            run.speed.0 = run.speed.0.max(speed_error);
        } else if t >= t1 - TAU {
            run.speed.1 = run.speed.1.max(speed_error);
        }
    }
    let per_turn = if spherical { 4 } else { 2 };
    assert!(
        run.switches >= 10 * per_turn,
        "{method:?}, spherical = {spherical}: {} chart switches",
        run.switches
    );
    let end = traj.sample(traj.len() - 1);
    assert_relative_eq!(end.t, t1);
    let (p, dp) = emb[end.chart].push_forward(&end.q, &end.v);
    run.end = (p - p0).norm().max((dp - dp0).norm());
    run
}

/// Parallel transport around the latitude `θ' = θ₀` about the x axis rotates a vector by the
/// enclosed solid angle `Ω = 2π (1 − cos θ₀)`. Transported in the x-axis chart alone and on
/// the atlas starting in the z-axis chart (which it leaves where the circle comes near the
/// z axis's poles), the holonomy is the same closed form.
#[test]
fn holonomy_around_a_latitude_is_unchanged_across_a_chart_switch() {
    let theta0: f64 = 1.2;
    let omega = TAU * (1.0 - theta0.cos());
    let s2 = TwoChartAtlas::sphere_spherical(1.0);
    let metric = SphereSpherical::unit();
    let curve1 = |t: f64| (V2::new(theta0, t), V2::new(0.0, 1.0));
    let q_start = V2::new(theta0, 0.0);
    let w0 = V2::new(1.0, 0.0);
    let angle = |w1: &V2| {
        let g = |a: &V2, b: &V2| metric.inner(&q_start, a, b);
        let c = g(&w0, w1) / (g(&w0, &w0) * g(w1, w1)).sqrt();
        (c, g(w1, w1).sqrt())
    };
    // one chart
    let w1 = parallel_transport(&metric, curve1, 0.0, TAU, &w0, 2000).unwrap();
    let (c1, n1) = angle(&w1);
    assert_relative_eq!(c1, omega.cos(), epsilon = 1e-9);
    assert_relative_eq!(n1, 1.0, epsilon = 1e-9);
    // the atlas, starting in chart 0
    let (_, w0_in_0) = s2.transition(1, 0, &q_start, &w0).unwrap();
    let (q0_in_0, _) = s2.transition(1, 0, &q_start, &V2::zeros()).unwrap();
    assert!(s2.quality(0, &q0_in_0) >= s2.threshold());
    let (chart, w2) = parallel_transport_on_atlas(
        &s2,
        |t| (1, V2::new(theta0, t), V2::new(0.0, 1.0)),
        0.0,
        TAU,
        0,
        &w0_in_0,
        2000,
    )
    .unwrap();
    assert_eq!(
        chart, 1,
        "the transport must have switched to the x-axis chart"
    );
    let (c2, n2) = angle(&w2);
    assert_relative_eq!(c2, omega.cos(), epsilon = 1e-9);
    assert_relative_eq!(n2, 1.0, epsilon = 1e-9);
    assert_relative_eq!(w2, w1, epsilon = 1e-9);
}

/// An atlas with a chart index out of range, a point outside the chart, or RATTLE (whose
/// constraint is written in one chart) is a typed error.
#[test]
fn bad_atlas_arguments_are_typed_errors() {
    let s2 = TwoChartAtlas::sphere_spherical(1.0);
    let q = V2::new(1.0, 0.0);
    assert!(matches!(
        s2.transition(0, 2, &q, &q),
        Err(GeomError::InvalidArgument { name: "chart", .. })
    ));
    let opts = IntegrateOptions::new(Method::dopri5(1e-8), 1.0);
    assert!(matches!(
        integrate_on_atlas(&AtlasGeodesic(&s2), 5, &q, &q, &opts),
        Err(IntegrateError::InvalidArgument(_))
    ));
    // a point outside chart 0's domain
    assert!(matches!(
        integrate_on_atlas(&AtlasGeodesic(&s2), 0, &V2::new(-0.1, 0.0), &q, &opts),
        Err(IntegrateError::OutsideDomain { .. })
    ));
    // RATTLE cannot follow a switch
    let rattle = IntegrateOptions::new(Method::rattle(0.01), 1.0);
    match integrate_on_atlas(&AtlasGeodesic(&s2), 0, &q, &q, &rattle) {
        Err(IntegrateError::InvalidArgument(why)) => {
            assert!(why.contains("RATTLE cannot cross a chart switch"), "{why}")
        }
        other => panic!("expected InvalidArgument, got {other:?}"),
    }
}

/// Checks one transition on an overlap: the round trip returns the point and the vector, the
/// embedded point and velocity agree in both charts, and so does the metric norm.
fn check_overlap(atlas: &dyn Atlas<2>, emb: [Embedding; 2], q: &V2, v: &V2) {
    let (p, w) = atlas.transition(0, 1, q, v).unwrap();
    let (q_back, v_back) = atlas.transition(1, 0, &p, &w).unwrap();
    let dq = V2::new(
        q_back[0] - q[0],
        covariant_geom::chart::wrap_angle(q_back[1] - q[1]),
    );
    let tol = 1e-9 * (1.0 + q.norm() + v.norm());
    assert!(dq.norm() < tol, "round trip {q} -> {p} -> {q_back}");
    assert!(
        (v_back - v).norm() < tol * (1.0 + w.norm()),
        "vector {v} -> {v_back}"
    );
    let (x0, dx0) = emb[0].push_forward(q, v);
    let (x1, dx1) = emb[1].push_forward(&p, &w);
    assert!((x0 - x1).norm() < tol, "embedded points {x0} vs {x1}");
    assert!(
        (dx0 - dx1).norm() < tol * (1.0 + w.norm()),
        "embedded velocities {dx0} vs {dx1}"
    );
}

proptest! {
    /// The spherical charts about the z and x axes, on their overlap.
    #[test]
    fn spherical_transitions_are_consistent_on_overlaps(
        theta in 0.05f64..(PI - 0.05),
        phi in -PI..PI,
        v in prop::array::uniform2(-2.0f64..2.0),
        r in 0.5f64..3.0,
    ) {
        let q = V2::new(theta, phi);
        // the overlap: away from the x axis, chart 1's poles
        prop_assume!((theta.sin() * phi.cos()).abs() < 0.999);
        let atlas = TwoChartAtlas::sphere_spherical(r);
        let v = V2::from(v);
        check_overlap(&atlas, embeddings(true, r), &q, &v);
        let (p, w) = atlas.transition(0, 1, &q, &v).unwrap();
        let g0 = atlas.metric.inner(&q, &v, &v);
        let g1 = atlas.metric.inner(&p, &w, &w);
        prop_assert!((g0 - g1).abs() < 1e-9 * (1.0 + g0));
    }

    /// The stereographic charts from the north and the south pole, on their overlap.
    #[test]
    fn stereographic_transitions_are_consistent_on_overlaps(
        p in prop::array::uniform2(-5.0f64..5.0),
        v in prop::array::uniform2(-2.0f64..2.0),
        r in 0.5f64..3.0,
    ) {
        let q = V2::from(p);
        prop_assume!(q.norm() > 0.05);
        let atlas = TwoChartAtlas::sphere_stereographic(r);
        let v = V2::from(v);
        check_overlap(&atlas, embeddings(false, r), &q, &v);
        let (p, w) = atlas.transition(0, 1, &q, &v).unwrap();
        let g0 = atlas.metric.inner(&q, &v, &v);
        let g1 = atlas.metric.inner(&p, &w, &w);
        prop_assert!((g0 - g1).abs() < 1e-9 * (1.0 + g0));
    }
}
