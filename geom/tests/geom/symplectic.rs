//! The structure-preserving integrators: Gauss-Legendre's order and its bounded energy error on
//! a long torus geodesic against Dormand-Prince, and the conformally symplectic method against
//! the closed-form damped oscillator.

use approx::assert_relative_eq;
use covariant_geom::connection::Geodesic;
use covariant_geom::hamiltonian::{HamiltonianSystem, Mechanical};
use covariant_geom::integrate::{
    FnSystem, IntegrateError, IntegrateOptions, Method, integrate, integrate_with,
};
use covariant_geom::metric::Flat;
use covariant_geom::spaces::EmbeddedTorus;
use covariant_geom::{Metric, Real, ScalarField};
use nalgebra::{SVector, Vector1, Vector2};

type V1 = Vector1<f64>;
type V2 = Vector2<f64>;

/// `U = ½ q²`.
struct Spring;
impl ScalarField<1> for Spring {
    fn eval<T: Real>(&self, q: &SVector<T, 1>) -> T {
        q[0] * q[0] * 0.5
    }
}

/// Final `(q, v)` of `sys` from `(1, 0)` to `t1` by `method`.
fn end_state<S: covariant_geom::integrate::SecondOrderSystem<nalgebra::SVector<f64, 1>>>(
    sys: &S,
    method: Method,
    t1: f64,
) -> (f64, f64)
where
    S::Error: std::fmt::Debug,
{
    let mut end = (0.0, 0.0);
    integrate_with(
        sys,
        &V1::new(1.0),
        &V1::new(0.0),
        &IntegrateOptions::new(method, t1),
        &mut |s| end = (s.q1[0], s.v1[0]),
    )
    .unwrap();
    end
}

/// `s`-stage Gauss-Legendre converges at order `2s` on the harmonic oscillator (log-log slope
/// of the error against the closed form `cos t`).
#[test]
fn gauss_legendre_converges_at_order_twice_its_stages() {
    let sys = Mechanical::new(&Flat, &Spring);
    let t1 = 4.0;
    for (stages, h0) in [(1, 0.1), (2, 0.2), (3, 0.4)] {
        let err = |h: f64| {
            let (q, v) = end_state(&sys, Method::GaussLegendre { step: h, stages }, t1);
            ((q - t1.cos()).powi(2) + (v + t1.sin()).powi(2)).sqrt()
        };
        let (e1, e2) = (err(h0), err(h0 / 2.0));
        let order = (e1 / e2).log2();
        assert!(
            (order - 2.0 * stages as f64).abs() < 0.2,
            "{stages} stages: observed order {order} ({e1:e}, {e2:e})"
        );
    }
}

/// The torus of revolution (R = 2, r = 1) and a geodesic that winds round both ways.
fn torus_geodesic() -> (EmbeddedTorus, V2, V2) {
    (
        EmbeddedTorus::new(2.0, 1.0),
        V2::new(0.0, 0.3),
        V2::new(0.3, 0.8),
    )
}

/// Over t = 10⁴ on the torus, sixth-order Gauss-Legendre with step 0.5 keeps the energy and
/// Clairaut's invariant `p_u = (R + r cos v)² u'` to 1e-8 relative, with no drift (the error
/// of the last thousand time units is no larger than of the first), in at least ten times fewer
/// steps than Dormand-Prince needs (measured here at rtol 1e-10) for a larger final error.
#[test]
fn gauss_legendre_keeps_the_torus_energy_bounded_with_ten_times_fewer_steps() {
    let (torus, q0, v0) = torus_geodesic();
    let sys = Geodesic(&torus);
    let t1 = 1e4;
    let energy = |q: &V2, v: &V2| 0.5 * torus.inner(q, v, v);
    let clairaut = |q: &V2, v: &V2| torus.at(q).unwrap()[(0, 0)] * v[0];
    let (e0, c0) = (energy(&q0, &v0), clairaut(&q0, &v0));
    let run = |method: Method| {
        let mut early = 0.0f64;
        let mut late = 0.0f64;
        let mut last = (0.0, 0.0);
        let stats = integrate_with(
            &sys,
            &q0,
            &v0,
            &IntegrateOptions::new(method, t1),
            &mut |s| {
                let de = ((energy(s.q1, s.v1) - e0) / e0).abs();
                let dc = ((clairaut(s.q1, s.v1) - c0) / c0).abs();
                if s.t1 <= 1e3 {
                    early = early.max(de);
                } else if s.t1 >= 9e3 {
                    late = late.max(de);
                }
                last = (de, dc);
            },
        )
        .unwrap();
        (stats.accepted, early, late, last)
    };
    let (gl_steps, gl_early, gl_late, (gl_e, gl_c)) = run(Method::gauss_legendre(0.35));
    assert_eq!(gl_steps, 28_572);
    assert!(
        gl_e <= 1e-8 && gl_late <= 1e-8,
        "GL energy error {gl_e:e} (late max {gl_late:e})"
    );
    assert!(gl_c <= 1e-8, "GL Clairaut error {gl_c:e}");
    assert!(
        gl_late <= 2.0 * gl_early.max(1e-14),
        "drift: {gl_early:e} then {gl_late:e}"
    );
    // Dormand-Prince at the loosest of these tolerances that reaches the same final error
    let dp = [1e-10, 3e-11, 1e-11, 3e-12]
        .into_iter()
        .map(|rtol| (rtol, run(Method::dopri5(rtol))))
        .find(|(_, (_, _, _, (e, _)))| *e <= gl_e);
    let Some((rtol, (dp_steps, _, _, (dp_e, _)))) = dp else {
        panic!("Dormand-Prince did not reach {gl_e:e} at rtol 3e-12");
    };
    assert!(
        dp_steps >= 10 * gl_steps,
        "Dormand-Prince at rtol {rtol:e}: {dp_steps} steps, error {dp_e:e}; \
         Gauss-Legendre: {gl_steps} steps, error {gl_e:e}"
    );
}

/// The damped oscillator `q'' = −q − k q'` from `(1, 0)`: the conformally symplectic method
/// reproduces the closed-form energy `E(t)` (so the decay `dE/dt = −k v²`) at order 4 with
/// large steps, and at order 2 with the one-stage (midpoint) inner step.
#[test]
fn conformal_method_reproduces_the_damped_energy_decay_at_its_order() {
    let k = 0.5;
    let sys = Mechanical::new(&Flat, &Spring).damped(k);
    let t1 = 6.0;
    let wd = (1.0 - 0.25 * k * k).sqrt();
    let exact = |t: f64| {
        let (b, decay) = (0.5 * k / wd, (-0.5 * k * t).exp());
        let q = decay * ((wd * t).cos() + b * (wd * t).sin());
        let v = decay * (-(1.0 + b * b) * wd * (wd * t).sin());
        0.5 * (q * q + v * v)
    };
    for (stages, order, h0) in [(3, 4.0, 0.6), (1, 2.0, 0.6)] {
        let err = |h: f64| {
            let (q, v) = end_state(&sys, Method::ConformalGaussLegendre { step: h, stages }, t1);
            (0.5 * (q * q + v * v) - exact(t1)).abs()
        };
        let (e1, e2, e3) = (err(h0), err(h0 / 2.0), err(h0 / 4.0));
        let slope = (e2 / e3).log2();
        assert!(
            (slope - order).abs() < 0.3,
            "{stages} stages: slope {slope} ({e1:e}, {e2:e}, {e3:e})"
        );
    }
    // the system's own energy function agrees with the closed form at the start
    let p0 = sys.momentum(&V1::new(1.0), &V1::new(0.0)).unwrap();
    assert_relative_eq!(sys.energy(&V1::new(1.0), &p0).unwrap(), exact(0.0));
}

/// A symplectic method on a system without a Hamiltonian form, a bad step or stage count, and
/// a step too large for the fixed-point iteration are typed errors.
#[test]
fn symplectic_methods_report_bad_use() {
    let plain = FnSystem(|_t: f64, q: &V1, _v: &V1| -q);
    let opts = IntegrateOptions::new(Method::gauss_legendre(0.1), 1.0);
    assert!(matches!(
        integrate(&plain, &V1::new(1.0), &V1::new(0.0), &opts),
        Err(IntegrateError::InvalidArgument(_))
    ));
    let sys = Mechanical::new(&Flat, &Spring);
    for m in [
        Method::GaussLegendre {
            step: 0.0,
            stages: 3,
        },
        Method::GaussLegendre {
            step: 0.1,
            stages: 4,
        },
        Method::ConformalGaussLegendre {
            step: f64::NAN,
            stages: 2,
        },
    ] {
        let r = integrate(
            &sys,
            &V1::new(1.0),
            &V1::new(0.0),
            &IntegrateOptions::new(m, 1.0),
        );
        assert!(
            matches!(r, Err(IntegrateError::InvalidArgument(_))),
            "{m:?}"
        );
    }
    let r = integrate(
        &sys,
        &V1::new(1.0),
        &V1::new(0.0),
        &IntegrateOptions::new(Method::gauss_legendre(5.0), 10.0),
    );
    assert!(
        matches!(r, Err(IntegrateError::NotConverged { .. })),
        "{r:?}"
    );
}

/// `U = sin v` on the torus.
struct TubePotential;
impl ScalarField<2> for TubePotential {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T {
        q[1].sin()
    }
}

/// A damped mechanical system on the torus given only by its acceleration, in the momenta of
/// the metric (`p' = (D_v G) v + G a`), follows the same Gauss-Legendre
/// trajectory as its Hamiltonian form `p' = ½ vᵀ ∂G v − ∇U − k p`: two formulas for `p'`.
#[test]
fn in_momenta_agrees_with_the_mechanical_hamiltonian_form() {
    use covariant_geom::hamiltonian::InMomenta;
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let mech = Mechanical::new(&torus, &TubePotential).damped(0.3);
    let adapted = InMomenta::new(&mech, &torus);
    let (q0, v0) = (V2::new(0.1, 0.3), V2::new(0.3, -0.8));
    let opts = IntegrateOptions::new(
        Method::GaussLegendre {
            step: 0.05,
            stages: 2,
        },
        5.0,
    );
    let a = integrate(&mech, &q0, &v0, &opts).unwrap();
    let b = integrate(&adapted, &q0, &v0, &opts).unwrap();
    assert_eq!(a.len(), b.len());
    for i in 0..a.len() {
        assert_relative_eq!(a.sample(i), b.sample(i), epsilon = 1e-11);
    }
}
