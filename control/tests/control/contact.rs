//! The contact force (Theorem 3.3), constrained regulation (Theorem 3.4), the Lyapunov variant
//! and closed-loop simulation on the paper's arm.

use approx::assert_abs_diff_eq;
use covariant_control::contact::{Stabilization, contact, contact_within};
use covariant_control::{
    ConstrainedRegulator, ControlError, Ellipsoid, Posture, SimOptions, Sphere, Surface, Tool,
    ToolConstraint, ToolRegulator, simulate,
};
use covariant_geom::calculus::{GradientField, hessian};
use covariant_geom::{GeomError, LeviCivita, Real, ScalarField, SmoothMap};
use covariant_mechanics::Lagrangian;
use covariant_mechanics::sample_models::{paper_arm, planar_rods};
use nalgebra::{SVector, Vector2, Vector3};
use proptest::prelude::*;

fn arm() -> Lagrangian<2> {
    Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap()
}

fn tool() -> Tool<2, 2> {
    Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap()
}

fn paper_ellipse() -> Ellipsoid<2> {
    Ellipsoid::new(Vector2::zeros(), Vector2::new(0.3, 0.6)).unwrap()
}

/// Ψ as a scalar field, for geom's covariant Hessian.
struct Psi<'a, S>(ToolConstraint<'a, 2, 2, S>);
impl<S: Surface<2>> ScalarField<2> for Psi<'_, S> {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> T {
        self.0.eval(q)[0]
    }
}

/// The elbow-down and elbow-up relative angles that put the paper's arm's tool at `x`.
fn ik(x: Vector2<f64>, elbow: f64) -> Vector2<f64> {
    let c2 = (x.norm_squared() - 0.5) / 0.5;
    let q2 = elbow * c2.clamp(-1.0, 1.0).acos();
    let q1 = x[1].atan2(x[0]) - (0.5 * q2.sin()).atan2(0.5 + 0.5 * q2.cos());
    Vector2::new(q1, q2)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// g(D_v grad Ψ, v) = Hess Ψ(v, v) (the covariant Hessian from geom), and D_v grad Ψ equals
    /// the AD derivative of the gradient field plus Γ(v, grad Ψ).
    #[test]
    fn contact_force_matches_the_covariant_hessian(q1 in -3.0f64..3.0, q2 in 0.3f64..2.8, v1 in -2.0f64..2.0, v2 in -2.0f64..2.0) {
        let (sys, tool, s) = (arm(), tool(), paper_ellipse());
        let psi = ToolConstraint::new(tool.on(sys.metric()), &s);
        let (q, v) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
        // an identity of the formula, on N or off it
        let c = contact_within(sys.metric(), &psi, &q, &v, &Stabilization::default(), f64::INFINITY).unwrap();
        let h = hessian(sys.metric(), &Psi(psi), &q).unwrap();
        let hvv = (h * v).dot(&v);
        prop_assert!((c.lambda * c.gradient_norm2 + hvv).abs() < 1e-9 * (1.0 + hvv.abs()));
        let field = GradientField { metric: sys.metric(), f: &Psi(psi) };
        let (_, dgrad) = field.push_forward(&q, &v);
        let lc = LeviCivita::at(sys.metric(), &q).unwrap();
        let expect = dgrad + lc.gamma(&v, &c.gradient);
        prop_assert!((c.covariant_derivative.unwrap() - expect).norm() < 1e-9 * (1.0 + expect.norm()));
    }

    /// Theorem 3.3: at a state on N with tangent velocity, the closed loop has Ψ'' = 0, and
    /// any other normal component (λ + δ) gives Ψ'' = δ |grad Ψ|² ≠ 0: the force is unique.
    #[test]
    fn contact_force_is_the_unique_normal_component(theta in -3.1f64..3.1, speed in -2.0f64..2.0, delta in 0.1f64..5.0) {
        let (sys, s) = (arm(), paper_ellipse());
        let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
        let ctrl = ConstrainedRegulator::new(reg, s);
        let x = Vector2::new(0.3 * theta.cos(), 0.6 * theta.sin());
        let q = ik(x, 1.0);
        prop_assume!(q[1].sin().abs() > 0.1);
        let psi = ctrl.constraint(sys.metric());
        let (_, dpsi) = psi.jacobian(&q);
        // a tangent velocity: the kernel of dΨ
        let v = Vector2::new(-dpsi[(0, 1)], dpsi[(0, 0)]).normalize() * speed;
        let (_, _, hess) = covariant_geom::chart::second_jet(&psi, &q);
        let psi_ddot = |a: &Vector2<f64>| (hess[0] * v).dot(&v) + (dpsi * a)[0];
        let tau = ctrl.torque(&sys, &q, &v).unwrap();
        let a = sys.forward_dynamics(&q, &v, &tau).unwrap();
        prop_assert!(psi_ddot(&a).abs() < 1e-8 * (1.0 + speed * speed));
        let (_, c) = ctrl.acceleration(&sys, &q, &v).unwrap();
        let c = covariant_control::Contact::from(c);
        let a_other = sys.forward_dynamics(&q, &v, &(tau + sys.flat(&q, &(c.gradient * delta)))).unwrap();
        prop_assert!((psi_ddot(&a_other) - delta * c.gradient_norm2).abs() < 1e-8 * (1.0 + delta * c.gradient_norm2));
    }
}

/// The closest consistent version of the paper's constrained example: the ellipse
/// (x/0.3)² + (y/0.6)² = 1, the target moved onto it at (0, 0.6) (the printed (0, 0.3) is not on
/// it), and a start on the ellipse at (0.3, 0) with the elbow bent (the printed θ = 0 puts the
/// tool at (1, 0), off the ellipse), k₁ = 40, k = 30. The tool stays on S (drift below 1e-7 with
/// no stabilization) and converges, with E non-increasing.
#[test]
fn constrained_regulation_on_the_ellipse() {
    let sys = arm();
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, paper_ellipse());
    let q0 = ik(Vector2::new(0.3, 0.0), 1.0);
    let opts = SimOptions {
        method: covariant_geom::integrate::Method::dopri5(1e-11),
        ..SimOptions::default()
    };
    let sim = simulate(&sys, &ctrl, &q0, &Vector2::zeros(), 20.0, &opts).unwrap();
    let drift = sim.max_constraint_drift().unwrap();
    assert!(drift < 1e-7, "drift {drift:e}");
    assert!(sim.energy_monotone());
    assert!(
        sim.final_error() < 1e-3,
        "final error {}",
        sim.final_error()
    );
}

/// With projection onto N after every step the drift is at the Newton tolerance.
#[test]
fn projection_removes_the_drift() {
    let sys = arm();
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, paper_ellipse());
    let q0 = ik(Vector2::new(0.3, 0.0), 1.0);
    let opts = SimOptions {
        project: true,
        method: covariant_geom::integrate::Method::dopri5(1e-6),
        ..SimOptions::default()
    };
    let sim = simulate(&sys, &ctrl, &q0, &Vector2::zeros(), 5.0, &opts).unwrap();
    assert!(sim.max_constraint_drift().unwrap() < 1e-11);
}

/// Baumgarte stabilization pulls a perturbed constraint back: a Ψ offset decays.
#[test]
fn baumgarte_stabilization_attracts_the_constraint() {
    let sys = arm();
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
    let s = Sphere::new(Vector2::zeros(), 0.6).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, s)
        .with_stabilization(5.0, 5.0)
        .unwrap();
    // start slightly off the circle (allowed by a loose start tolerance)
    let q0 = ik(Vector2::new(0.605, 0.0), 1.0);
    let opts = SimOptions {
        start_tol: 1e-2,
        ..SimOptions::default()
    };
    let sim = simulate(&sys, &ctrl, &q0, &Vector2::zeros(), 5.0, &opts).unwrap();
    assert!(sim.samples[0].psi.abs() > 1e-3);
    assert!(
        sim.last().psi.abs() < 1e-6,
        "psi at the end {}",
        sim.last().psi
    );
}

/// The paper's constrained setup as printed is rejected with the reason: the start is off the
/// ellipse for l = 0.5; with l₁ + l₂ = 0.3 it is on it but grad Ψ vanishes there.
#[test]
fn paper_constrained_setup_as_printed_is_invalid() {
    let sys = arm();
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.3), 40.0, 30.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, paper_ellipse());
    // x_d is not on S
    assert!((ctrl.surface.phi(&Vector2::new(0.0f64, 0.3)) + 0.75).abs() < 1e-15);
    let err = simulate(
        &sys,
        &ctrl,
        &Vector2::zeros(),
        &Vector2::zeros(),
        1.0,
        &SimOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("off the constraint"), "{err}");
    let short = planar_rods(&[1.0, 1.0], &[0.15, 0.15]).unwrap();
    let sys = Lagrangian::<2>::new(short.clone(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let reg = ToolRegulator::new(
        Tool::end_of_planar_arm(&short).unwrap(),
        Vector2::new(0.0, 0.3),
        40.0,
        30.0,
    )
    .unwrap();
    let ctrl = ConstrainedRegulator::new(reg, paper_ellipse());
    assert!(ctrl.psi(sys.metric(), &Vector2::zeros())[0].abs() < 1e-12);
    let err = simulate(
        &sys,
        &ctrl,
        &Vector2::zeros(),
        &Vector2::zeros(),
        1.0,
        &SimOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, ControlError::Geom(GeomError::RankDeficient { .. })),
        "{err}"
    );
}

/// A non-tangent initial velocity under a constraint, and a non-finite state, are errors.
#[test]
fn invalid_starts_are_errors() {
    let sys = arm();
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg.clone(), paper_ellipse());
    let q0 = ik(Vector2::new(0.3, 0.0), 1.0);
    let err = simulate(
        &sys,
        &ctrl,
        &q0,
        &Vector2::new(0.0, 1.0),
        1.0,
        &SimOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("not tangent"), "{err}");
    let err = simulate(
        &sys,
        &reg,
        &Vector2::new(f64::NAN, 0.0),
        &Vector2::zeros(),
        1.0,
        &SimOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("non-finite"), "{err}");
}

/// The Lyapunov variant of the abstract: V₂ = V + k₂ (1 − cos(θ₂ − θ₁ − δ_d)) with δ_d from
/// either elbow branch of x_d reaches that branch from Simulation 1's start, with k₂ = 50.
#[test]
fn lyapunov_variant_selects_the_elbow_branch() {
    let sys = arm();
    let target = Vector2::new(0.0, 0.6);
    for elbow in [1.0, -1.0] {
        let branch = ik(target, elbow);
        let posture = Posture::new(Vector2::new(0.0, 50.0), Vector2::new(0.0, branch[1])).unwrap();
        let reg = ToolRegulator::new(tool(), target, 200.0, 30.0)
            .unwrap()
            .with_posture(posture);
        let sim = simulate(
            &sys,
            &reg,
            &Vector2::zeros(),
            &Vector2::zeros(),
            10.0,
            &SimOptions::default(),
        )
        .unwrap();
        let q = sim.last().q;
        assert!(
            sim.final_error() < 1e-6,
            "elbow {elbow}: error {}",
            sim.final_error()
        );
        assert!(
            covariant_geom::chart::wrap_angle(q[1] - branch[1]).abs() < 1e-6,
            "elbow {elbow}: q2 = {}",
            q[1]
        );
        assert!(sim.energy_monotone());
    }
}

/// The variant's stability is only local: with a weak posture gain (k₂ = 5 against k₁ = 200)
/// the elbow-down run from θ = 0 is captured by a spurious minimum of V₂ near the elbow-up
/// branch, where dV₂ = 0 but x ≠ x_d.
#[test]
fn lyapunov_variant_with_a_weak_posture_gain_stops_at_a_spurious_minimum() {
    let sys = arm();
    let target = Vector2::new(0.0, 0.6);
    let branch = ik(target, -1.0);
    let posture = Posture::new(Vector2::new(0.0, 5.0), Vector2::new(0.0, branch[1])).unwrap();
    let reg = ToolRegulator::new(tool(), target, 200.0, 30.0)
        .unwrap()
        .with_posture(posture);
    let sim = simulate(
        &sys,
        &reg,
        &Vector2::zeros(),
        &Vector2::zeros(),
        20.0,
        &SimOptions::default(),
    )
    .unwrap();
    let end = sim.last();
    assert!(sim.final_error() > 1e-2, "error {}", sim.final_error());
    assert!(
        end.q[1] > 0.0,
        "stays on the elbow-up side: q2 = {}",
        end.q[1]
    );
    assert!(
        reg.potential_differential(sys.metric(), &end.q)
            .unwrap()
            .norm()
            < 1e-6
    );
    assert!(end.v.norm() < 1e-6);
}

/// Simulation summary and CSV export.
#[test]
fn simulation_summary_and_csv() {
    let sys = arm();
    let reg = ToolRegulator::new(tool(), Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
    let sim = simulate(
        &sys,
        &reg,
        &Vector2::zeros(),
        &Vector2::zeros(),
        10.0,
        &SimOptions::default(),
    )
    .unwrap();
    assert_eq!(sim.samples.len(), 1001);
    assert!(sim.max_constraint_drift().is_none());
    let ts = sim.settling_time(1e-3).unwrap();
    assert!(ts > 0.0 && ts < 10.0);
    // after the settling time every sample is within tolerance, just before it one is not
    let i = sim.samples.iter().position(|s| s.t == ts).unwrap();
    assert!(
        sim.samples[i..]
            .iter()
            .all(|s| (s.tool - sim.target).norm() < 1e-3)
    );
    assert!((sim.samples[i - 1].tool - sim.target).norm() >= 1e-3);
    let mut csv = Vec::new();
    sim.write_csv(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,q1,q2,v1,v2,x1,x2,V,E,psi,u");
    assert_eq!(lines.len(), 1002);
    assert_eq!(lines[1].split(',').count(), 11);
}

/// The Lyapunov variant with k₂ = 50 still has a spurious *minimum* of V₂ (found by the
/// equilibrium analysis): a start next to it, at rest, returns to it instead of reaching x_d.
#[test]
fn lyapunov_variant_has_a_stable_spurious_equilibrium() {
    use covariant_control::equilibria::analyze_regulator;
    use covariant_control::{EquilibriumOptions, equilibria::Kind};
    let sys = arm();
    let target = Vector2::new(0.0, 0.6);
    let branch = ik(target, 1.0);
    let posture = Posture::new(Vector2::new(0.0, 50.0), Vector2::new(0.0, branch[1])).unwrap();
    let reg = ToolRegulator::new(tool(), target, 200.0, 30.0)
        .unwrap()
        .with_posture(posture);
    let analysis = analyze_regulator(&reg, sys.metric(), &EquilibriumOptions::default()).unwrap();
    let spurious_min = analysis
        .equilibria
        .iter()
        .find(|e| e.spurious && e.kind == Kind::Minimum)
        .expect("a spurious minimum");
    let q0 = spurious_min.q + Vector2::new(0.02, -0.02);
    let sim = simulate(
        &sys,
        &reg,
        &q0,
        &Vector2::zeros(),
        20.0,
        &SimOptions::default(),
    )
    .unwrap();
    let end = sim.last().q;
    let d = Vector2::new(
        covariant_geom::chart::wrap_angle(end[0] - spurious_min.q[0]),
        covariant_geom::chart::wrap_angle(end[1] - spurious_min.q[1]),
    );
    assert!(
        d.norm() < 1e-6,
        "ended at {end:?}, equilibrium {:?}",
        spurious_min.q
    );
    assert!(sim.final_error() > 0.4);
}

/// The contact force of Theorem 3.3 is defined on N with tangent velocity: there the strict
/// call answers (and equals the formula evaluated without a bound); a state off N, or a velocity
/// that leaves N, is a typed error naming Ψ and dΨ(v), unless the caller passes a tolerance.
#[test]
fn contact_force_off_the_constraint_is_a_typed_error() {
    let (sys, frame, s) = (arm(), tool(), paper_ellipse());
    let psi = ToolConstraint::new(frame.on(sys.metric()), &s);
    let q = ik(Vector2::new(0.3 * 0.4f64.cos(), 0.6 * 0.4f64.sin()), 1.0);
    let (_, dpsi) = psi.jacobian(&q);
    let tangent = Vector2::new(-dpsi[(0, 1)], dpsi[(0, 0)]).normalize();
    let none = Stabilization::default();
    let on = contact(sys.metric(), &psi, &q, &tangent, &none).unwrap();
    let anywhere = contact_within(sys.metric(), &psi, &q, &tangent, &none, f64::INFINITY).unwrap();
    assert_eq!(on, anywhere);
    let off_q = q + Vector2::new(1e-3, 0.0);
    let err = contact(sys.metric(), &psi, &off_q, &tangent, &none).unwrap_err();
    let ControlError::OffConstraint {
        psi: value, tol, ..
    } = err
    else {
        panic!("{err}");
    };
    assert!((value - psi.value(&off_q)[0]).abs() < 1e-15 && value.abs() > tol);
    let normal = Vector2::new(dpsi[(0, 0)], dpsi[(0, 1)]);
    let err = contact(sys.metric(), &psi, &q, &normal, &none).unwrap_err();
    let ControlError::OffConstraint { psi_dot, .. } = err else {
        panic!("{err}");
    };
    assert_abs_diff_eq!(psi_dot, normal.norm_squared(), epsilon = 1e-12);
    assert!(contact_within(sys.metric(), &psi, &off_q, &tangent, &none, 1e-2).is_ok());
    // the constrained regulator's right-hand side accepts its drift tolerance, and no more
    let reg = ToolRegulator::new(frame, Vector2::new(0.0, 0.6), 40.0, 30.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, s)
        .with_drift_tolerance(1e-6)
        .unwrap();
    assert!(ctrl.acceleration(&sys, &q, &tangent).is_ok());
    assert!(matches!(
        ctrl.acceleration(&sys, &off_q, &tangent),
        Err(ControlError::OffConstraint { .. })
    ));
    assert!(ctrl.with_drift_tolerance(0.0).is_err());
}
