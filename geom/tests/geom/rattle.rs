//! RATTLE: the constraint and the hidden velocity constraint to round-off at every step with no
//! projection, the energy bounded, second order against closed forms.

use covariant_geom::hamiltonian::Mechanical;
use covariant_geom::integrate::{
    IntegrateError, IntegrateOptions, Method, integrate, integrate_with,
};
use covariant_geom::metric::Flat;
use covariant_geom::submanifold::LevelSet;
use covariant_geom::{Real, ScalarField, SmoothMap};
use nalgebra::{SVector, Vector1, Vector2, Vector3};

/// Gravity `U = g y` in the plane (g = 9.81).
struct Gravity;
impl ScalarField<2> for Gravity {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T {
        q[1] * 9.81
    }
}

/// No potential.
struct Free;
impl ScalarField<3> for Free {
    fn eval<T: Real>(&self, _q: &SVector<T, 3>) -> T {
        T::zero()
    }
}

/// The unit circle `x² + y² − 1`.
struct Circle;
impl SmoothMap<2, 1> for Circle {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 1> {
        Vector1::new(q[0] * q[0] + q[1] * q[1] - 1.0)
    }
}

/// The unit sphere `|q|² − 1` and, with `PLANE`, also the plane `z = 0` (a great circle).
struct SphereAnd<const C: usize>;
impl<const C: usize> SmoothMap<3, C> for SphereAnd<C> {
    fn eval<T: Real>(&self, q: &SVector<T, 3>) -> SVector<T, C> {
        SVector::from_fn(|a, _| match a {
            0 => q[0] * q[0] + q[1] * q[1] + q[2] * q[2] - 1.0,
            _ => q[2],
        })
    }
}

/// The pendulum as a particle on the unit circle under gravity, by RATTLE with h = 0.01 over
/// t = 100: at every step |Φ| and |DΦ v| are at round-off (no projection is used), the energy
/// error is bounded (the last tenth no worse than the first), and the angle agrees with the
/// pendulum equation θ'' = −g sin θ integrated by Dormand-Prince at t = 2, at second order.
#[test]
fn rattle_pendulum_keeps_the_circle_and_its_tangent_to_round_off() {
    let sys = Mechanical::new(&Flat, &Gravity);
    let n = LevelSet::new(&Flat, &Circle);
    let theta0: f64 = 1.0;
    let q0 = Vector2::new(theta0.sin(), -theta0.cos());
    let v0 = Vector2::zeros();
    let energy = |q: &Vector2<f64>, v: &Vector2<f64>| 0.5 * v.norm_squared() + 9.81 * q[1];
    let e0 = energy(&q0, &v0);
    let (mut worst_phi, mut worst_dphi) = (0.0f64, 0.0f64);
    let (mut early, mut late) = (0.0f64, 0.0f64);
    let t1 = 100.0;
    let opts = IntegrateOptions::new(Method::rattle(0.01), t1).constrained_by(&n);
    integrate_with(&sys, &q0, &v0, &opts, &mut |s| {
        worst_phi = worst_phi.max((s.q1.norm_squared() - 1.0).abs());
        worst_dphi = worst_dphi.max((2.0 * s.q1.dot(s.v1)).abs());
        let de = (energy(s.q1, s.v1) - e0).abs();
        if s.t1 <= 10.0 {
            early = early.max(de);
        } else if s.t1 >= 90.0 {
            late = late.max(de);
        }
    })
    .unwrap();
    assert!(worst_phi < 1e-14, "|Φ| up to {worst_phi:e}");
    assert!(worst_dphi < 1e-12, "|DΦ v| up to {worst_dphi:e}");
    assert!(
        early < 1e-2 && late <= 1.5 * early,
        "energy error {early:e}, then {late:e}"
    );
    // against the pendulum equation in the angle
    let angle = |t: f64| {
        let pend =
            covariant_geom::integrate::FnSystem(|_t: f64, th: &Vector1<f64>, _w: &Vector1<f64>| {
                Vector1::new(-9.81 * th[0].sin())
            });
        let o = IntegrateOptions::new(Method::dopri5(1e-12), t);
        integrate(&pend, &Vector1::new(theta0), &Vector1::zeros(), &o)
            .unwrap()
            .last()
            .1[0]
    };
    let th = angle(2.0);
    let exact = Vector2::new(th.sin(), -th.cos());
    let err = |h: f64| {
        let o = IntegrateOptions::new(Method::rattle(h), 2.0).constrained_by(&n);
        (integrate(&sys, &q0, &v0, &o).unwrap().last().1 - exact).norm()
    };
    let (e1, e2) = (err(0.01), err(0.005));
    let order = (e1 / e2).log2();
    assert!((order - 2.0).abs() < 0.1, "order {order} ({e1:e}, {e2:e})");
}

/// A free particle on the unit sphere in R³ (one constraint) and on the great circle
/// `|q| = 1, z = 0` (two constraints) follows `(cos t, sin t, 0)` at second order, with both
/// constraints and their velocity constraints at round-off.
#[test]
fn rattle_with_one_and_two_constraints_follows_a_great_circle() {
    let sys = Mechanical::new(&Flat, &Free);
    let q0 = Vector3::new(1.0, 0.0, 0.0);
    let v0 = Vector3::new(0.0, 1.0, 0.0);
    let t1: f64 = 3.0;
    let exact = Vector3::new(t1.cos(), t1.sin(), 0.0);
    let sphere = SphereAnd::<1>;
    let circle = SphereAnd::<2>;
    let on_sphere = LevelSet::new(&Flat, &sphere);
    let on_circle = LevelSet::new(&Flat, &circle);
    for two in [false, true] {
        let err = |h: f64| {
            let mut worst = 0.0f64;
            let base = IntegrateOptions::new(Method::rattle(h), t1);
            let opts = if two {
                base.constrained_by(&on_circle)
            } else {
                base.constrained_by(&on_sphere)
            };
            let traj = integrate(&sys, &q0, &v0, &opts).unwrap();
            for (q, v) in traj.q.iter().zip(&traj.v) {
                worst = worst
                    .max((q.norm_squared() - 1.0).abs())
                    .max(q.dot(v).abs())
                    .max(if two { q[2].abs().max(v[2].abs()) } else { 0.0 });
            }
            assert!(worst < 1e-14, "two = {two}: constraint residual {worst:e}");
            (traj.last().1 - exact).norm()
        };
        let (e1, e2) = (err(0.02), err(0.01));
        let order = (e1 / e2).log2();
        assert!(
            (order - 2.0).abs() < 0.1,
            "two = {two}: order {order} ({e1:e}, {e2:e})"
        );
    }
}

/// RATTLE without a constraint, with a projection, or without a Hamiltonian form is a typed
/// error.
#[test]
fn rattle_reports_bad_use() {
    let sys = Mechanical::new(&Flat, &Gravity);
    let n = LevelSet::new(&Flat, &Circle);
    let (q0, v0) = (Vector2::new(1.0, 0.0), Vector2::zeros());
    let bad = [
        IntegrateOptions::new(Method::rattle(0.01), 1.0),
        IntegrateOptions::new(Method::rattle(0.01), 1.0)
            .constrained_by(&n)
            .projected_by(&n),
        IntegrateOptions::new(Method::rattle(-1.0), 1.0).constrained_by(&n),
    ];
    for opts in bad {
        assert!(
            matches!(
                integrate(&sys, &q0, &v0, &opts),
                Err(IntegrateError::InvalidArgument(_))
            ),
            "{opts:?}"
        );
    }
    let plain =
        covariant_geom::integrate::FnSystem(|_t: f64, q: &Vector2<f64>, _v: &Vector2<f64>| -q);
    let opts = IntegrateOptions::new(Method::rattle(0.01), 1.0).constrained_by(&n);
    assert!(matches!(
        integrate(&plain, &q0, &v0, &opts),
        Err(IntegrateError::InvalidArgument(_))
    ));
}
