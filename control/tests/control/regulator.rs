//! Tool regulation (Theorem 3.2) on the paper's arm and on a redundant three-link arm.

use covariant_control::{Tool, ToolRegulator};
use covariant_geom::SmoothMap;
use covariant_geom::integrate::{IntegrateOptions, Method, integrate};
use covariant_mechanics::sample_models::{paper_arm, planar_rods};
use covariant_mechanics::{AbsoluteFromRelative, Lagrangian};
use nalgebra::{SVector, Vector2, Vector3};
use proptest::prelude::*;

fn gravity() -> Vector3<f64> {
    Vector3::new(0.0, -9.81, 0.0)
}

fn paper_regulator(target: Vector2<f64>, k1: f64, k: f64) -> (Lagrangian<2>, ToolRegulator<2, 2>) {
    let arm = Lagrangian::<2>::new(paper_arm(), gravity()).unwrap();
    let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap();
    (arm, ToolRegulator::new(tool, target, k1, k).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The analytic tool Jacobian equals the AD Jacobian, and the manipulability is the closed
    /// form l₁ l₂ |sin(θ₂ − θ₁)| in absolute angles (the paper's |det Dx|).
    #[test]
    fn tool_jacobian_and_manipulability(q1 in -3.1f64..3.1, q2 in -3.1f64..3.1) {
        let arm = covariant_mechanics::KineticMetric::<2>::new(paper_arm()).unwrap();
        let frame = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
        let tool = frame.on(&arm);
        let q = Vector2::new(q1, q2);
        let (x, j) = tool.value_and_jacobian(&q);
        let (x_ad, j_ad) = tool.jacobian(&q);
        prop_assert!((x - x_ad).norm() < 1e-14 && (j - j_ad).amax() < 1e-14);
        let theta = AbsoluteFromRelative::<2>.value(&q);
        let closed = Vector2::new(0.5 * theta[0].cos() + 0.5 * theta[1].cos(), 0.5 * theta[0].sin() + 0.5 * theta[1].sin());
        prop_assert!((x - closed).norm() < 1e-14);
        prop_assert!((tool.manipulability(&q) - 0.25 * (theta[1] - theta[0]).sin().abs()).abs() < 1e-14);
    }
}

/// Simulation 1 of the paper (x_d = (0, 0.6), k₁ = 200, k = 30, from rest at θ = 0): the tool
/// converges to x_d, E is non-increasing, and E(t) − E(0) = −k ∫₀ᵗ |v|²_g (Simpson's rule).
#[test]
fn simulation_1_converges_with_the_energy_identity() {
    let (arm, reg) = paper_regulator(Vector2::new(0.0, 0.6), 200.0, 30.0);
    let closed = arm.with_torque(|_, q, v| reg.torque(&arm, q, v).unwrap());
    // fine enough for Simpson's rule through the fast initial transient
    let dt = 1e-4;
    let traj = integrate(
        &closed,
        &Vector2::zeros(),
        &Vector2::zeros(),
        &IntegrateOptions::new(Method::dopri5(1e-11), 4.0).sampled_every(dt),
    )
    .unwrap();
    let energy: Vec<f64> = traj
        .q
        .iter()
        .zip(&traj.v)
        .map(|(q, v)| reg.energy(&arm, q, v).unwrap())
        .collect();
    for w in energy.windows(2) {
        assert!(
            w[1] <= w[0] + 1e-10,
            "energy rose from {} to {}",
            w[0],
            w[1]
        );
    }
    let dissipation: Vec<f64> = traj
        .q
        .iter()
        .zip(&traj.v)
        .map(|(q, v)| reg.k * 2.0 * arm.kinetic_energy(q, v))
        .collect();
    let mut integral = 0.0;
    for i in (0..dissipation.len() - 2).step_by(2) {
        integral += dt / 3.0 * (dissipation[i] + 4.0 * dissipation[i + 1] + dissipation[i + 2]);
        let e_change = energy[i + 2] - energy[0];
        assert!(
            (e_change + integral).abs() < 1e-7,
            "at t = {}: dE = {e_change}, -k int |v|^2 = {}",
            traj.t[i + 2],
            -integral
        );
    }
    let (_, q, v) = traj.last();
    assert!((reg.tool.on(arm.metric()).value(&q) - reg.target).norm() < 1e-4);
    assert!(v.norm() < 1e-3);
}

/// Simulation 2 of the paper as printed (x_d = (−0.6, 0), from rest at θ = 0) starts on an
/// equilibrium: at the stretched configuration dx has rank 1 and x − x_d = (1.6, 0) is orthogonal
/// to its image, so dV = 0 and the closed loop never moves — a spurious equilibrium, allowed
/// because Theorem 3.2's hypothesis (no singular points) fails for every arm on the torus.
#[test]
fn simulation_2_as_printed_starts_on_a_spurious_equilibrium() {
    let (arm, reg) = paper_regulator(Vector2::new(-0.6, 0.0), 200.0, 30.0);
    let q0 = Vector2::zeros();
    assert!(reg.tool.on(arm.metric()).is_singular(&q0, 1e-12));
    assert!(
        reg.potential_differential(arm.metric(), &q0)
            .unwrap()
            .norm()
            < 1e-12
    );
    let a0 = arm
        .forward_dynamics(
            &q0,
            &Vector2::zeros(),
            &reg.torque(&arm, &q0, &Vector2::zeros()).unwrap(),
        )
        .unwrap();
    assert!(a0.norm() < 1e-12);
    assert!((reg.tool.on(arm.metric()).value(&q0) - reg.target).norm() > 1.5);
    // A tiny perturbation leaves it (it is unstable) and reaches the target.
    let closed = arm.with_torque(|_, q, v| reg.torque(&arm, q, v).unwrap());
    let traj = integrate(
        &closed,
        &Vector2::new(1e-3, 0.0),
        &Vector2::zeros(),
        &IntegrateOptions::new(Method::dopri5(1e-10), 10.0),
    )
    .unwrap();
    let (_, q, _) = traj.last();
    assert!((reg.tool.on(arm.metric()).value(&q) - reg.target).norm() < 1e-3);
}

/// A redundant planar three-link arm reaches a target (the tool has 2 coordinates, the arm 3
/// joints), with the energy non-increasing.
#[test]
fn redundant_three_link_arm_reaches_a_target() {
    let chain = planar_rods(&[1.0, 0.8, 0.6], &[0.5, 0.4, 0.3]).unwrap();
    let arm = Lagrangian::<3>::new(chain.clone(), gravity()).unwrap();
    let tool = Tool::<3, 2>::end_of_planar_arm(&chain).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(-0.3, 0.7), 100.0, 20.0).unwrap();
    let closed = arm.with_torque(|_, q, v| reg.torque(&arm, q, v).unwrap());
    let q0 = SVector::<f64, 3>::new(0.2, 0.3, -0.4);
    let traj = integrate(
        &closed,
        &q0,
        &SVector::zeros(),
        &IntegrateOptions::new(Method::dopri5(1e-10), 10.0).sampled_every(0.01),
    )
    .unwrap();
    let energy: Vec<f64> = traj
        .q
        .iter()
        .zip(&traj.v)
        .map(|(q, v)| reg.energy(&arm, q, v).unwrap())
        .collect();
    assert!(energy.windows(2).all(|w| w[1] <= w[0] + 1e-9));
    let (_, q, _) = traj.last();
    assert!((reg.tool.on(arm.metric()).value(&q) - reg.target).norm() < 1e-3);
}

/// The acceleration form u = grad U − k v − grad V and the torque form τ = G u agree.
#[test]
fn acceleration_and_torque_forms_agree() {
    let (arm, reg) = paper_regulator(Vector2::new(0.2, 0.5), 50.0, 3.0);
    let (q, v) = (Vector2::new(0.4, -1.1), Vector2::new(0.7, 0.2));
    let u = reg.acceleration(&arm, &q, &v).unwrap();
    assert!((arm.flat(&q, &u) - reg.torque(&arm, &q, &v).unwrap()).norm() < 1e-12);
}

/// A spatial chain from the fixtures (spatial6, six revolute joints with general axes) reaches
/// a 3-D target: a point x(q₁) the tool is known to reach, from rest at another q₀.
#[test]
fn spatial_chain_from_urdf_reaches_a_3d_target() {
    use covariant_control::{SimOptions, simulate};
    use covariant_mechanics::urdf::chain_from_urdf_str;
    let chain = chain_from_urdf_str(include_str!(
        "../../../mechanics/tests/data/pinocchio/spatial6.urdf"
    ))
    .unwrap();
    let arm = Lagrangian::<6>::new(chain.clone(), Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let tool = Tool::<6, 3>::new(&chain, 5, Vector3::new(0.0, 0.0, 0.05)).unwrap();
    let q0 = SVector::<f64, 6>::from_column_slice(&[0.1, -0.4, 0.5, 0.2, -0.3, 0.1]);
    let q1 = SVector::<f64, 6>::from_column_slice(&[0.6, 0.1, -0.2, 0.5, 0.3, -0.4]);
    let target = tool.on(arm.metric()).value(&q1);
    let reg = ToolRegulator::new(tool, target, 200.0, 10.0).unwrap();
    let sim = simulate(
        &arm,
        &reg,
        &q0,
        &SVector::zeros(),
        10.0,
        &SimOptions::default(),
    )
    .unwrap();
    assert!(sim.energy_monotone());
    assert!(
        sim.final_error() < 1e-4,
        "final error {}",
        sim.final_error()
    );
    assert!(sim.final_error() < 1e-3 * (reg.tool.on(arm.metric()).value(&q0) - target).norm());
}

/// A tool is a frame of the model: a link index past the chain, a chain of the wrong size, or an
/// unknown link name are typed errors that say what was wrong.
#[test]
fn tool_frames_are_checked_against_the_chain() {
    use covariant_control::ControlError;
    use covariant_mechanics::MechanicsError;
    let chain = paper_arm();
    let e = Tool::<2, 2>::new(&chain, 3, Vector3::zeros()).unwrap_err();
    assert_eq!(
        e,
        ControlError::Mechanics(MechanicsError::LinkIndexOutOfRange { index: 3, links: 2 })
    );
    assert_eq!(
        e.to_string(),
        "link index 3 is out of range: the chain has 2 links (indices 0 to 1)"
    );
    assert!(matches!(
        Tool::<3, 2>::new(&chain, 0, Vector3::zeros()),
        Err(ControlError::Mechanics(MechanicsError::Dimension {
            expected: 3,
            found: 2,
            ..
        }))
    ));
    let name = chain.links()[1].name.clone();
    let at = Tool::<2, 2>::at_link(&chain, &name, Vector3::new(0.5, 0.0, 0.0)).unwrap();
    assert_eq!(at, Tool::<2, 2>::end_of_planar_arm(&chain).unwrap());
    assert!(matches!(
        Tool::<2, 2>::at_link(&chain, "nowhere", Vector3::zeros()),
        Err(ControlError::Mechanics(MechanicsError::UnknownLink { .. }))
    ));
}
