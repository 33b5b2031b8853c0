//! The globalized logarithm (issue 23): seeded random pairs against closed forms, every failure
//! counted; the two cases the first user met; the typed errors where the mathematics fails.

use covariant_geom::atlas::exp_on_atlas;
use covariant_geom::chart::{Chart, wrap_angle};
use covariant_geom::connection::exp;
use covariant_geom::log::{LogOptions, distance, log, log_from, shooting_log};
use covariant_geom::spaces::{
    EmbeddedTorus, Euclidean, FlatTorus, PoincareHalfPlane, SphereSpherical, SphereStereographic,
    TwoChartAtlas,
};
use covariant_geom::{Atlas, GeomError, Metric, Real};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// A seeded generator of uniform deviates (SplitMix64), so that every run sees the same pairs.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// A point uniform on the unit sphere (by rejection from the cube).
    fn on_sphere(&mut self) -> Vector3<f64> {
        loop {
            let x = Vector3::new(
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
            );
            let n = x.norm();
            if n > 0.1 && n <= 1.0 {
                return x / n;
            }
        }
    }
}

/// The hyperbolic plane as a user would write it, `G = I / y²`: no closed form, no domain, so
/// `log` shoots.
struct UserHalfPlane;

impl Metric<2> for UserHalfPlane {
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let w = (q[1] * q[1]).recip();
        Matrix2::new(w, T::zero(), T::zero(), w)
    }
}

/// `arccosh(1 + |q − p|² / (2 y_q y_p))`, written out here independently of the library.
fn hyperbolic_distance(q: &Vector2<f64>, p: &Vector2<f64>) -> f64 {
    (1.0 + (q - p).norm_squared() / (2.0 * q[1] * p[1])).acosh()
}

/// Shoots `count` seeded pairs of `[−3, 3] × [0.05, 5]` on `metric`; returns the failures
/// (pair, what went wrong).
fn half_plane_failures<G: Metric<2>>(metric: &G, count: usize, seed: u64) -> Vec<String> {
    let mut rng = Rng(seed);
    let opts = LogOptions::default();
    let mut failures = Vec::new();
    for _ in 0..count {
        let q = Vector2::new(rng.uniform(-3.0, 3.0), rng.uniform(0.05, 5.0));
        let p = Vector2::new(rng.uniform(-3.0, 3.0), rng.uniform(0.05, 5.0));
        let exact = hyperbolic_distance(&q, &p);
        match shooting_log(metric, &q, &p, &opts) {
            Ok(v) => {
                let d = metric.norm(&q, &v);
                if (d - exact).abs() > 1e-10 * exact.max(1.0) {
                    failures.push(format!("{q:?} → {p:?}: {d} vs arccosh {exact}"));
                }
            }
            Err(e) => failures.push(format!("{q:?} → {p:?}: {e}")),
        }
    }
    failures
}

#[test]
fn half_plane_user_metric_1000_seeded_pairs_all_converge_to_arccosh() {
    let failures = half_plane_failures(&UserHalfPlane, 1000, 23);
    assert!(
        failures.is_empty(),
        "{} of 1000 failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn half_plane_built_in_1000_seeded_pairs_by_shooting_and_by_the_closed_form() {
    // the generic solver called by name on the built-in space (which has a domain check)
    let failures = half_plane_failures(&PoincareHalfPlane, 1000, 2023);
    assert!(
        failures.is_empty(),
        "{} of 1000 failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // and `log` / `distance` take the closed form on the same pairs
    let mut rng = Rng(2023);
    let opts = LogOptions::default();
    for _ in 0..1000 {
        let q = Vector2::new(rng.uniform(-3.0, 3.0), rng.uniform(0.05, 5.0));
        let p = Vector2::new(rng.uniform(-3.0, 3.0), rng.uniform(0.05, 5.0));
        let exact = hyperbolic_distance(&q, &p);
        let d = distance(&PoincareHalfPlane, &q, &p, &opts).unwrap();
        assert!((d - exact).abs() <= 1e-12 * exact.max(1.0), "{q:?} → {p:?}");
        assert_eq!(
            log(&PoincareHalfPlane, &q, &p, &opts).unwrap(),
            PoincareHalfPlane.log(&q, &p)
        );
    }
}

#[test]
fn the_first_users_half_plane_pair_converges() {
    // issue 23: NotConverged { iterations: 1, residual: 2.5 } before; arccosh(8.54) = 2.8345
    let (q, p) = (Vector2::new(0.0, 0.2), Vector2::new(1.5, 2.5));
    let exact = hyperbolic_distance(&q, &p);
    assert!((exact - 2.8345).abs() < 1e-4);
    for v in [
        shooting_log(&PoincareHalfPlane, &q, &p, &LogOptions::default()).unwrap(),
        shooting_log(&UserHalfPlane, &q, &p, &LogOptions::default()).unwrap(),
    ] {
        assert!((PoincareHalfPlane.norm(&q, &v) - exact).abs() < 1e-11);
        assert!((v - PoincareHalfPlane.log(&q, &p)).amax() < 1e-10);
    }
    let d = distance(&UserHalfPlane, &q, &p, &LogOptions::default()).unwrap();
    assert!((d - exact).abs() < 1e-11);
}

#[test]
fn the_first_users_sphere_pair_converges() {
    // issue 23: NotConverged after 30 iterations before; 2.024 apart on a great circle that
    // stays away from the poles
    let s = SphereSpherical::unit();
    let (q, p) = (Vector2::new(0.5190, -1.9241), Vector2::new(1.6026, -4.4681));
    let exact = s.distance(&q, &p);
    assert!((exact - 2.024).abs() < 1e-3);
    let v = shooting_log(&s, &q, &p, &LogOptions::default()).unwrap();
    assert!((s.norm(&q, &v) - exact).abs() < 1e-10);
    assert!((v - s.log(&q, &p).unwrap()).amax() < 1e-9);
    assert!((exp(&s, &q, &v, 1e-13).unwrap() - p).amax() < 1e-10);
}

/// Unit vector of the point `(θ, φ)` of the unit sphere.
fn embed(q: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(q[0].sin() * q[1].cos(), q[0].sin() * q[1].sin(), q[0].cos())
}

/// The spherical coordinates `(θ, φ)` of a unit vector.
fn chart_of(x: &Vector3<f64>) -> Vector2<f64> {
    Vector2::new(x[2].clamp(-1.0, 1.0).acos(), x[1].atan2(x[0]))
}

/// The smallest distance to the poles ±z of the great-circle arc from `a` to `b` (sampled).
fn arc_clearance(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let angle = a.cross(b).norm().atan2(a.dot(b));
    let w = (b - a * a.dot(b)).normalize();
    (0..=400)
        .map(|k| {
            let t = angle * k as f64 / 400.0;
            let x = a * t.cos() + w * t.sin();
            x[2].abs().acos().min(PI - x[2].abs().acos())
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn sphere_chart_seeded_pairs_inside_the_chart_all_converge() {
    let s = SphereSpherical::unit();
    let opts = LogOptions::default();
    let mut rng = Rng(5);
    let (mut tried, mut failures) = (0, Vec::new());
    while tried < 100 {
        let (a, b) = (rng.on_sphere(), rng.on_sphere());
        let exact = a.cross(&b).norm().atan2(a.dot(&b));
        // pairs at distance ≤ π − 0.05 whose minimizing arc stays inside the chart (off the
        // poles, which it misses with probability one: a clearance of 1e-3 rad)
        if exact > PI - 0.05 || arc_clearance(&a, &b) < 1e-3 {
            continue;
        }
        tried += 1;
        let (q, pc) = (chart_of(&a), chart_of(&b));
        // the representative of p the short arc reaches: its longitude changes by less than π
        let p = Vector2::new(pc[0], q[1] + wrap_angle(pc[1] - q[1]));
        match shooting_log(&s, &q, &p, &opts) {
            Ok(v) => {
                let d = s.norm(&q, &v);
                let end = exp(&s, &q, &v, 1e-13).map(|x| (embed(&x) - b).amax());
                if (d - exact).abs() > 1e-10 || !matches!(end, Ok(e) if e < 1e-9) {
                    failures.push(format!("{q:?} → {p:?}: length {d} vs {exact}, end {end:?}"));
                }
            }
            Err(e) => failures.push(format!("{q:?} → {p:?}: {e}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {tried} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn sphere_atlas_seeded_pairs_all_converge() {
    // every pair at distance ≤ π − 0.05, through the poles of either chart or not
    let atlas = TwoChartAtlas::sphere_spherical(1.0);
    let opts = LogOptions::default();
    let mut rng = Rng(11);
    let (mut tried, mut failures) = (0, Vec::new());
    while tried < 100 {
        let (a, b) = (rng.on_sphere(), rng.on_sphere());
        let exact = a.cross(&b).norm().atan2(a.dot(&b));
        if exact > PI - 0.05 {
            continue;
        }
        tried += 1;
        let (q, p) = (chart_of(&a), chart_of(&b));
        // both in chart 0 (off its poles, which the points miss with probability one)
        match atlas.shooting_log(0, &q, 0, &p, &opts) {
            Ok((c, qc, v)) => {
                let d = atlas.metric.norm(&qc, &v);
                let end = exp_on_atlas(&atlas, c, &qc, &v, 1e-13).map(|(ce, x, _)| {
                    let x0 = if ce == 0 {
                        x
                    } else {
                        atlas.transition(ce, 0, &x, &Vector2::zeros()).unwrap().0
                    };
                    (embed(&x0) - b).amax()
                });
                if (d - exact).abs() > 1e-10 || !matches!(end, Ok(e) if e < 1e-9) {
                    failures.push(format!("{q:?} → {p:?}: length {d} vs {exact}, end {end:?}"));
                }
            }
            Err(e) => failures.push(format!("{q:?} → {p:?}: {e}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {tried} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The graph `z = sin x cos y` with its induced metric `I + ∇f ∇fᵀ`: no closed form.
struct Bumps;

impl Metric<2> for Bumps {
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let (fx, fy) = (q[0].cos() * q[1].cos(), -(q[0].sin() * q[1].sin()));
        Matrix2::new(fx * fx + T::one(), fx * fy, fx * fy, fy * fy + T::one())
    }
}

/// `exp(log_q(p)) = p` to 1e-10 for seeded pairs, every failure counted.
fn round_trips<G: Metric<2>>(metric: &G, pairs: &[(Vector2<f64>, Vector2<f64>)]) -> Vec<String> {
    let opts = LogOptions::default();
    let mut failures = Vec::new();
    for (q, p) in pairs {
        match log(metric, q, p, &opts) {
            Ok(v) => match exp(metric, q, &v, 1e-14) {
                Ok(x) if (x - p).amax() <= 1e-10 => {}
                end => failures.push(format!("{q:?} → {p:?}: exp(log) = {end:?}")),
            },
            Err(e) => failures.push(format!("{q:?} → {p:?}: {e}")),
        }
    }
    failures
}

#[test]
fn exp_of_log_is_the_target_on_metrics_without_a_closed_form() {
    let mut rng = Rng(77);
    // the torus of revolution: targets reached by geodesics of length up to 2 from random
    // starts (their representative, in the unwrapped angles)
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let pairs: Vec<_> = (0..100)
        .map(|_| {
            let q = Vector2::new(rng.uniform(-PI, PI), rng.uniform(-PI, PI));
            let dir = Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            let v = dir * (rng.uniform(0.05, 2.0) / torus.norm(&q, &dir));
            (q, exp(&torus, &q, &v, 1e-14).unwrap())
        })
        .collect();
    let failures = round_trips(&torus, &pairs);
    assert!(
        failures.is_empty(),
        "{} of 100:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // a user metric, the graph of sin x cos y: arbitrary pairs of a box
    let pairs: Vec<_> = (0..100)
        .map(|_| {
            let mut point = || Vector2::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
            (point(), point())
        })
        .collect();
    let failures = round_trips(&Bumps, &pairs);
    assert!(
        failures.is_empty(),
        "{} of 100:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn closed_forms_answer_behind_log_and_distance() {
    let opts = LogOptions::default();
    // flat spaces: the difference (the short way round on the torus, whatever representative)
    let (q, p) = (Vector2::new(3.0, 0.5), Vector2::new(-3.0 + 4.0 * PI, 1.0));
    assert_eq!(
        log(&FlatTorus::<2>, &q, &p, &opts).unwrap(),
        FlatTorus::<2>.difference(&p, &q)
    );
    assert_eq!(log(&Euclidean::<2>, &q, &p, &opts).unwrap(), p - q);
    // the sphere: the minimizing geodesic to the point, even given a far representative
    let s = SphereSpherical::unit();
    let (q, p) = (Vector2::new(1.0, 0.2), Vector2::new(1.9, -0.4 + 2.0 * PI));
    let v = log(&s, &q, &p, &opts).unwrap();
    assert_eq!(v, s.log(&q, &p).unwrap());
    assert!((distance(&s, &q, &p, &opts).unwrap() - s.distance(&q, &p)).abs() < 1e-15);
    // their errors: antipodal points, points off the chart
    assert!(
        log(
            &s,
            &Vector2::new(FRAC_PI_2, 0.0),
            &Vector2::new(FRAC_PI_2, PI),
            &opts
        )
        .is_err()
    );
    assert!(matches!(
        log(
            &PoincareHalfPlane,
            &Vector2::new(0.0, 1.0),
            &Vector2::new(0.0, -1.0),
            &opts
        ),
        Err(GeomError::OutsideDomain { coordinate: 1, .. })
    ));
}

#[test]
fn at_and_near_the_antipode_shooting_finds_a_geodesic() {
    // the unit sphere in stereographic coordinates, from (1, 0) on the equator to its antipode
    // (−1, 0), where d(exp) is singular: by symmetry the meridian of length π still solves the
    // equation (the residual has no component along the singular direction), and it is found
    let s = SphereStereographic::new(1.0);
    let q = Vector2::new(1.0, 0.0);
    let v = shooting_log(&s, &q, &Vector2::new(-1.0, 0.0), &LogOptions::default()).unwrap();
    assert!((s.norm(&q, &v) - PI).abs() < 1e-9, "v = {v:?}");
    // a guess at which the differential is singular is no reason to give up either: from
    // v = (0, π) towards a point near the antipode the minimizing geodesic is found
    let s = SphereSpherical::unit();
    let (q, p) = (
        Vector2::new(FRAC_PI_2, 0.0),
        Vector2::new(FRAC_PI_2 + 0.2, PI - 0.1),
    );
    let v = log_from(&s, &q, &p, &Vector2::new(0.0, PI), &LogOptions::default()).unwrap();
    assert!((v - s.log(&q, &p).unwrap()).amax() < 1e-9);
}

#[test]
fn across_a_pole_the_atlas_answers_and_a_small_budget_says_what_to_try() {
    let opts = LogOptions::default();
    // (θ, φ) = (0.3, 0) to (0.3, π): every geodesic between them runs along the meridian
    // great circle, through a pole, out of the spherical chart about z; on the atlas it is
    // found in the chart about the x axis
    let atlas = TwoChartAtlas::sphere_spherical(1.0);
    let (q, p) = (Vector2::new(0.3, 0.0), Vector2::new(0.3, PI));
    let (c, qc, v) = atlas.shooting_log(0, &q, 0, &p, &opts).unwrap();
    assert_eq!(c, 1);
    assert!((atlas.metric.norm(&qc, &v) - 0.6).abs() < 1e-10);
    // a budget too small: the iterations reported are the ones spent, and the message says
    // what to do
    let tight = LogOptions {
        max_iterations: 3,
        ..LogOptions::default()
    };
    match shooting_log(
        &UserHalfPlane,
        &Vector2::new(0.0, 0.2),
        &Vector2::new(1.5, 2.5),
        &tight,
    ) {
        Err(e @ GeomError::NotConverged { iterations: 3, .. }) => {
            let text = e.to_string();
            assert!(text.contains("max_iterations"), "{text}");
            assert!(text.contains("after 3 iterations"), "{text}");
        }
        other => panic!("expected NotConverged after 3 iterations, got {other:?}"),
    }
}
