//! The single-pass closed-loop paths against the general ones: the tool's jet and the
//! constraint's Hessian against second-order AD through the kinematics, the contact force from
//! the jet against the AD contact force, and each controller's closed-loop acceleration against
//! its torque through the plant's forward dynamics.

use covariant_control::contact::{Stabilization, contact_from_jet, contact_with};
use covariant_control::{
    ConstrainedRegulator, Controller, Ellipsoid, Plane, Posture, Sphere, Surface, Tool,
    ToolConstraint, ToolRegulator,
};
use covariant_geom::chart::second_jet;
use covariant_geom::{LeviCivita, Real, ScalarField};
use covariant_mechanics::sample_models::{paper_arm, random_spatial};
use covariant_mechanics::{KineticMetric, Lagrangian};
use nalgebra::{Matrix2, SVector, Vector2, Vector3};
use proptest::prelude::*;

fn arm() -> Lagrangian<2> {
    Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap()
}

fn tool() -> Tool<2, 2> {
    Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap()
}

/// A joint spring `Σ cᵢ qᵢ²`, an extra potential of the plant (the controllers compensate it).
#[derive(Clone, Copy)]
struct Spring;
impl<const N: usize> ScalarField<N> for Spring {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        let mut s = T::zero();
        for i in 0..N {
            s += q[i] * q[i] * (0.5 + i as f64);
        }
        s
    }
}

fn close(a: &[f64], b: &[f64], tol: f64) -> Result<(), TestCaseError> {
    let scale = 1.0 + b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (x, y) in a.iter().zip(b) {
        prop_assert!((x - y).abs() <= tol * scale, "{a:?} vs {b:?}");
    }
    Ok(())
}

/// `Φ` of a surface as a smooth map, for the second-order AD reference.
struct Phi<'a, S>(&'a S);
impl<S: Surface<2>> covariant_geom::SmoothMap<2, 1> for Phi<'_, S> {
    fn eval<T: Real>(&self, x: &SVector<T, 2>) -> SVector<T, 1> {
        nalgebra::Vector1::new(self.0.phi(x))
    }
}

/// A surface with only `phi`, so its `jet` is the default (second-order AD).
struct AdOnly<S>(S);
impl<S: Surface<2>> Surface<2> for AdOnly<S> {
    fn phi<T: Real>(&self, x: &SVector<T, 2>) -> T {
        self.0.phi(x)
    }
}

fn jet_agrees_with_ad<S: Surface<2>>(s: &S, x: &Vector2<f64>) -> Result<(), TestCaseError> {
    let (v, g, h) = s.jet(x);
    let (value, jac, hess) = second_jet(&Phi(s), x);
    prop_assert!((v - value[0]).abs() <= 1e-13 * (1.0 + v.abs()));
    close(g.as_slice(), jac.transpose().as_slice(), 1e-13)?;
    close(h.as_slice(), hess[0].as_slice(), 1e-13)?;
    Ok(())
}

proptest! {
    #[test]
    fn built_in_surface_jets_equal_second_order_ad(
        x in proptest::collection::vec(-2.0f64..2.0, 2),
        c in proptest::collection::vec(-1.0f64..1.0, 2),
        a in proptest::collection::vec(0.1f64..2.0, 2),
    ) {
        let (x, c, a) = (Vector2::from_vec(x), Vector2::from_vec(c), Vector2::from_vec(a));
        jet_agrees_with_ad(&Ellipsoid::new(c, a).unwrap(), &x)?;
        jet_agrees_with_ad(&Sphere::new(c, a[0]).unwrap(), &x)?;
        jet_agrees_with_ad(&Plane::new(a, c[0]).unwrap(), &x)?;
        jet_agrees_with_ad(&AdOnly(Ellipsoid::new(c, a).unwrap()), &x)?;
    }
}

/// A controller's single-pass closed-loop acceleration against its torque through the plant's
/// forward dynamics.
fn fast_equals_slow<C: Controller<Lagrangian<2, P>, 2>, P: ScalarField<2>>(
    ctrl: &C,
    sys: &Lagrangian<2, P>,
    q: &Vector2<f64>,
    v: &Vector2<f64>,
    tol: f64,
) -> Result<(), TestCaseError> {
    let fast = Controller::acceleration(ctrl, sys, q, v).unwrap();
    let tau = Controller::torque(ctrl, sys, q, v).unwrap();
    close(
        fast.as_slice(),
        sys.forward_dynamics(q, v, &tau).unwrap().as_slice(),
        tol,
    )
}

#[test]
fn surface_jets_are_the_closed_forms() {
    let x = Vector2::new(0.2, -0.4);
    let e = Ellipsoid::new(Vector2::new(0.1, 0.0), Vector2::new(0.3, 0.6)).unwrap();
    let (v, g, h) = e.jet(&x);
    assert!((v - ((0.1f64 / 0.3).powi(2) + (0.4f64 / 0.6).powi(2) - 1.0)).abs() < 1e-15);
    assert!((g - Vector2::new(2.0 * 0.1 / 0.09, 2.0 * -0.4 / 0.36)).norm() < 1e-13);
    assert!((h - Matrix2::new(2.0 / 0.09, 0.0, 0.0, 2.0 / 0.36)).norm() < 1e-12);
    let s = Sphere::new(Vector2::new(0.0, 1.0), 2.0).unwrap();
    let (v, g, h) = s.jet(&x);
    assert!((v - (0.04 + 1.96 - 4.0)).abs() < 1e-14);
    assert!((g - Vector2::new(0.4, -2.8)).norm() < 1e-14);
    assert!((h - Matrix2::identity() * 2.0).norm() < 1e-14);
    let p = Plane::new(Vector2::new(3.0, 4.0), 1.0).unwrap();
    let (v, g, h) = p.jet(&x);
    assert!((v - (0.6 - 1.6 - 1.0)).abs() < 1e-15);
    assert!((g - Vector2::new(3.0, 4.0)).norm() < 1e-15 && h.norm() == 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn constraint_jet_equals_second_order_ad_on_a_spatial_chain(
        seed in 0u64..1000,
        q in proptest::collection::vec(-3.0f64..3.0, 4),
        v in proptest::collection::vec(-2.0f64..2.0, 4),
    ) {
        let model = KineticMetric::<4>::new(random_spatial(4, seed)).unwrap();
        let frame = Tool::<4, 3>::new(model.chain(), 3, Vector3::new(0.1, 0.2, -0.1)).unwrap();
        let tool = frame.on(&model);
        let surface = Ellipsoid::new(Vector3::new(0.1, 0.0, -0.2), Vector3::new(0.5, 0.7, 0.3)).unwrap();
        let psi = ToolConstraint::new(tool, &surface);
        let (q, v) = (SVector::<f64, 4>::from_vec(q), SVector::<f64, 4>::from_vec(v));
        let jet = psi.jet_from(&tool.jet(&q, &v), &v);
        let (value, jac, hess) = second_jet(&psi, &q);
        prop_assert!((jet.value - value[0]).abs() <= 1e-13 * (1.0 + value[0].abs()));
        close(jet.differential.as_slice(), jac.transpose().as_slice(), 1e-12)?;
        close(jet.hessian_v.as_slice(), (hess[0] * v).as_slice(), 1e-12)?;
    }

    #[test]
    fn contact_from_the_jet_equals_the_ad_contact(
        q1 in -3.0f64..3.0, q2 in 0.2f64..2.9, v1 in -2.0f64..2.0, v2 in -2.0f64..2.0,
    ) {
        let (q, v) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
        let (sys, frame) = (arm(), tool());
        let tool = frame.on(sys.metric());
        let ellipse = Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).unwrap();
        let psi = ToolConstraint::new(tool, &ellipse);
        let lc = LeviCivita::at(sys.metric(), &q).unwrap();
        let stab = Stabilization { alpha: 2.0, beta: 3.0 };
        // the formulas agree everywhere, on N or not: no drift bound
        let any = f64::INFINITY;
        let a = contact_from_jet(&lc, &psi.jet_from(&tool.jet(&q, &v), &v), &v, &stab, any).unwrap();
        let b = contact_with(&lc, &psi, &v, &stab, any).unwrap();
        prop_assert!((a.lambda - b.lambda).abs() <= 1e-11 * (1.0 + b.lambda.abs()));
        close(a.normal_force.as_slice(), b.normal_force.as_slice(), 1e-11)?;
        close(
            a.covariant_derivative.unwrap().as_slice(),
            b.covariant_derivative.unwrap().as_slice(),
            1e-11,
        )?;
    }

    #[test]
    fn regulator_acceleration_equals_torque_through_forward_dynamics(
        q1 in -3.0f64..3.0, q2 in -3.0f64..3.0, v1 in -2.0f64..2.0, v2 in -2.0f64..2.0,
    ) {
        let (q, v) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
        let posture = Posture::new(Vector2::new(0.0, 5.0), Vector2::new(0.0, 1.0)).unwrap();
        let reg = ToolRegulator::new(tool(), Vector2::new(0.1, 0.6), 40.0, 3.0).unwrap().with_posture(posture);
        fast_equals_slow(&reg, &arm(), &q, &v, 1e-11)?;
        fast_equals_slow(&reg, &arm().with_potential(Spring), &q, &v, 1e-11)?;
    }

    #[test]
    fn constrained_acceleration_equals_torque_through_forward_dynamics(
        q1 in -3.0f64..3.0, q2 in 0.2f64..2.9, v1 in -2.0f64..2.0, v2 in -2.0f64..2.0,
    ) {
        let (q, v) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
        let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
        let ellipse = Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).unwrap();
        // random states are off N: the identity holds for the formula anywhere
        let ctrl = ConstrainedRegulator::new(reg, ellipse)
            .with_stabilization(1.0, 2.0)
            .unwrap()
            .with_drift_tolerance(f64::INFINITY)
            .unwrap();
        let sys = arm().with_potential(Spring);
        fast_equals_slow(&ctrl, &sys, &q, &v, 1e-10)?;
    }
}

#[test]
fn fast_paths_reject_non_finite_states() {
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
    let ellipse = Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).unwrap();
    let ctrl = ConstrainedRegulator::new(reg.clone(), ellipse);
    let sys = arm();
    let bad = Vector2::new(f64::NAN, 0.0);
    let ok = Vector2::new(0.3, 1.0);
    assert!(Controller::acceleration(&reg, &sys, &bad, &ok).is_err());
    assert!(Controller::acceleration(&reg, &sys, &ok, &bad).is_err());
    assert!(Controller::acceleration(&ctrl, &sys, &bad, &ok).is_err());
    assert!(Controller::acceleration(&ctrl, &sys, &ok, &bad).is_err());
}
