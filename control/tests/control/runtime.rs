//! Control of chains whose size is known only at run time: the same regulators, contact force
//! and closed loop as for a size fixed at compile time, on `DynamicLagrangian` and `DVector`.
//!
//! Truths: the fixed-size path (a different factorization and recursion: CRBA and a fixed-size
//! `L Lᵀ` against the articulated-body algorithm and a dense solve), the defining property of the
//! contact force (`Ψ'' = 0` on `N`), the closed loop's energy as a Lyapunov function, and the
//! plant's own forward dynamics under the controller's torque.

use covariant_control::{
    ConstrainedRegulator, ControlError, Controller, DynConstrainedRegulator, DynPosture, DynTool,
    DynToolRegulator, Plane, Posture, SimOptions, Sphere, Tool, ToolRegulator, constraint_jet,
    simulate,
};
use covariant_mechanics::sample_models::{planar_rods, random_spatial};
use covariant_mechanics::{
    Chain, DynamicLagrangian, Joint, JointKind, Lagrangian, RigidBody, spatial::rpy,
};
use nalgebra::{DVector, Matrix3, SVector, Vector2, Vector3};

const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

fn dvec<const N: usize>(x: &SVector<f64, N>) -> DVector<f64> {
    DVector::from_column_slice(x.as_slice())
}

fn assert_close(a: &[f64], b: &[f64], tol: f64) {
    let scale = 1.0 + b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "component {i}: {x} vs {y} ({a:?} vs {b:?})"
        );
    }
    assert_eq!(a.len(), b.len());
}

/// A reproducible chain of `n` joints, every third one prismatic, with general axes.
pub(crate) fn mixed_chain(n: usize) -> Chain {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut u = move |lo: f64, hi: f64| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((state >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut chain = Chain::new("base_link");
    for k in 0..n {
        let kind = if k % 3 == 1 {
            JointKind::Prismatic
        } else {
            JointKind::Revolute
        };
        let rot = rpy(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0));
        let t = Vector3::new(u(-0.05, 0.05), u(-0.05, 0.05), u(0.05, 0.1));
        let axis = Vector3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0) + 1.5);
        let joint = Joint::new(&format!("j{k}"), kind, rot, t, axis).unwrap();
        let (a, b) = (u(0.002, 0.02), u(0.002, 0.02));
        let c = u((a - b).abs() + 1e-4, a + b);
        let body = RigidBody::new(
            &format!("l{k}"),
            u(0.2, 1.0),
            Vector3::new(u(-0.05, 0.05), u(-0.05, 0.05), u(0.0, 0.05)),
            Matrix3::from_diagonal(&Vector3::new(a, b, c)),
        )
        .unwrap();
        chain.push(&format!("l{k}"), joint, body);
    }
    chain
}

#[test]
fn the_run_time_regulator_is_the_fixed_size_one() {
    let chain = random_spatial(7, 11);
    let fixed = Lagrangian::<7>::new(chain.clone(), GRAVITY).unwrap();
    let dynamic = DynamicLagrangian::new(chain.clone(), GRAVITY).unwrap();
    let offset = Vector3::new(0.05, 0.0, 0.1);
    let target = Vector3::new(0.2, -0.1, 0.6);
    let posture = Posture::<7>::new(SVector::repeat(0.5), SVector::repeat(0.1)).unwrap();
    let reg = ToolRegulator::new(
        Tool::<7, 3>::new(&chain, 6, offset).unwrap(),
        target,
        50.0,
        8.0,
    )
    .unwrap()
    .with_posture(posture);
    let dyn_posture = DynPosture::new(DVector::repeat(7, 0.5), DVector::repeat(7, 0.1)).unwrap();
    let dyn_reg = DynToolRegulator::new(
        DynTool::<3>::new(&chain, 6, offset).unwrap(),
        target,
        50.0,
        8.0,
    )
    .unwrap()
    .with_posture(dyn_posture);
    for k in 0..5 {
        let q = SVector::<f64, 7>::from_fn(|i, _| 0.3 * ((i + 2 * k) as f64).sin());
        let v = SVector::<f64, 7>::from_fn(|i, _| 0.5 * ((i * k + 1) as f64).cos());
        let (dq, dv) = (dvec(&q), dvec(&v));
        let a = reg.closed_loop_acceleration(&fixed, &q, &v).unwrap();
        let b = dyn_reg
            .closed_loop_acceleration(&dynamic, &dq, &dv)
            .unwrap();
        assert_close(b.as_slice(), a.as_slice(), 1e-10);
        // the fast path against the definition: the torque through the plant's forward dynamics
        let tau = dyn_reg.torque(&dynamic, &dq, &dv).unwrap();
        let c = dynamic
            .forward_dynamics(dq.as_slice(), dv.as_slice(), tau.as_slice())
            .unwrap();
        assert_close(c.as_slice(), b.as_slice(), 1e-10);
        assert_close(
            dyn_reg.torque(&dynamic, &dq, &dv).unwrap().as_slice(),
            reg.torque(&fixed, &q, &v).unwrap().as_slice(),
            1e-11,
        );
        assert!(
            (dyn_reg.energy(&dynamic, &dq, &dv).unwrap() - reg.energy(&fixed, &q, &v).unwrap())
                .abs()
                < 1e-11
        );
    }
}

#[test]
fn the_run_time_contact_force_keeps_the_tool_on_the_surface() {
    // A 5-link planar arm on the line y = 0.4: on N with a tangent velocity, the contact force
    // (no stabilization) makes Ψ'' = dΨ(q'') + vᵀ ∇²Ψ v vanish; it equals the fixed-size one.
    let chain = planar_rods(&[1.0; 5], &[0.3; 5]).unwrap();
    let dynamic = DynamicLagrangian::new(chain.clone(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let fixed = Lagrangian::<5>::new(chain.clone(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let line = Plane::new(Vector2::new(0.0, 1.0), 0.4).unwrap();
    let target = Vector2::new(0.7, 0.4);
    let dyn_ctrl = DynConstrainedRegulator::new(
        DynToolRegulator::new(
            DynTool::<2>::end_of_planar_arm(&chain).unwrap(),
            target,
            20.0,
            5.0,
        )
        .unwrap(),
        line,
    );
    let ctrl = ConstrainedRegulator::new(
        ToolRegulator::new(
            Tool::<5, 2>::end_of_planar_arm(&chain).unwrap(),
            target,
            20.0,
            5.0,
        )
        .unwrap(),
        line,
    );
    // q on N: bend the last joint until the tool's height is 0.4 (bisection on the last angle)
    let mut q = DVector::from_vec(vec![0.9, -0.3, -0.4, -0.2, 0.0]);
    let height = |q: &DVector<f64>| dyn_ctrl.regulator.tool.position(&dynamic, q).unwrap()[1] - 0.4;
    let (mut lo, mut hi) = (-1.5, 1.5);
    assert!(
        height(&{
            let mut p = q.clone();
            p[4] = lo;
            p
        }) * height(&{
            let mut p = q.clone();
            p[4] = hi;
            p
        }) < 0.0
    );
    for _ in 0..200 {
        q[4] = 0.5 * (lo + hi);
        let mut p = q.clone();
        p[4] = lo;
        if height(&q) * height(&p) > 0.0 {
            lo = q[4];
        } else {
            hi = q[4];
        }
    }
    assert!(height(&q).abs() < 1e-13);
    // a tangent velocity: v minus its normal part in the Euclidean metric of joint space
    let tool = dyn_ctrl
        .regulator
        .tool
        .jet(&dynamic, &q, &DVector::zeros(5))
        .unwrap();
    let jet = constraint_jet(&line, &tool, &DVector::zeros(5));
    let w = DVector::from_vec(vec![0.4, -0.2, 0.7, 0.1, -0.5]);
    let v = &w - &jet.differential * (jet.differential.dot(&w) / jet.differential.norm_squared());
    assert!(jet.differential.dot(&v).abs() < 1e-14);
    let a = dyn_ctrl.closed_loop_acceleration(&dynamic, &q, &v).unwrap();
    let jet_v = constraint_jet(
        &line,
        &dyn_ctrl.regulator.tool.jet(&dynamic, &q, &v).unwrap(),
        &v,
    );
    let psi_ddot = jet_v.differential.dot(&a) + jet_v.hessian_v.dot(&v);
    assert!(psi_ddot.abs() < 1e-10, "Psi'' = {psi_ddot:e}");
    // the same force as the fixed-size regulator's
    let (qs, vs) = (
        SVector::<f64, 5>::from_column_slice(q.as_slice()),
        SVector::<f64, 5>::from_column_slice(v.as_slice()),
    );
    let b = ctrl.closed_loop_acceleration(&fixed, &qs, &vs).unwrap();
    assert_close(a.as_slice(), b.as_slice(), 1e-10);
    let (_, c) = dyn_ctrl.acceleration(&dynamic, &q, &v).unwrap();
    let (_, d) = ctrl.acceleration(&fixed, &qs, &vs).unwrap();
    assert!((c.lambda[0] - d.lambda[0]).abs() < 1e-10 * (1.0 + d.lambda[0].abs()));
    // and the plant under the controller's torque accelerates the same way
    let tau = Controller::torque(&dyn_ctrl, &dynamic, &q, &v).unwrap();
    let e = dynamic
        .forward_dynamics(q.as_slice(), v.as_slice(), tau.as_slice())
        .unwrap();
    assert_close(e.as_slice(), a.as_slice(), 1e-9);
}

#[test]
fn a_run_time_simulation_matches_the_fixed_size_one() {
    let chain = random_spatial(7, 5);
    let fixed = Lagrangian::<7>::new(chain.clone(), GRAVITY).unwrap();
    let dynamic = DynamicLagrangian::new(chain.clone(), GRAVITY).unwrap();
    let offset = Vector3::new(0.0, 0.0, 0.1);
    let q0 = SVector::<f64, 7>::from_fn(|i, _| 0.2 * (i as f64 + 1.0).sin());
    let x0 = Tool::<7, 3>::new(&chain, 6, offset)
        .unwrap()
        .position(&fixed, &q0)
        .unwrap();
    let target = x0 + Vector3::new(0.05, -0.05, 0.03);
    let reg = ToolRegulator::new(
        Tool::<7, 3>::new(&chain, 6, offset).unwrap(),
        target,
        100.0,
        20.0,
    )
    .unwrap();
    let dyn_reg = DynToolRegulator::new(
        DynTool::<3>::new(&chain, 6, offset).unwrap(),
        target,
        100.0,
        20.0,
    )
    .unwrap();
    let opts = SimOptions::default();
    let a = simulate(&fixed, &reg, &q0, &SVector::zeros(), 2.0, &opts).unwrap();
    let b = simulate(
        &dynamic,
        &dyn_reg,
        &dvec(&q0),
        &DVector::zeros(7),
        2.0,
        &opts,
    )
    .unwrap();
    assert_eq!(a.samples.len(), b.samples.len());
    // different recursions round differently; the adaptive steps follow, so compare at the
    // integrator's tolerance
    for (sa, sb) in a.samples.iter().zip(&b.samples) {
        assert_close(sb.q.as_slice(), sa.q.as_slice(), 1e-7);
        assert!((sa.energy - sb.energy).abs() < 1e-7 * (1.0 + sa.energy.abs()));
    }
    assert!(b.energy_monotone());
}

#[test]
fn a_twelve_link_planar_arm_is_regulated_at_run_time() {
    let n = 12;
    let chain = planar_rods(&vec![0.5; n], &vec![0.1; n]).unwrap();
    let arm = DynamicLagrangian::new(chain.clone(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let tool = DynTool::<2>::end_of_planar_arm(&chain).unwrap();
    let target = Vector2::new(0.5, 0.6);
    let reg = DynToolRegulator::new(tool, target, 200.0, 10.0).unwrap();
    let q0 = DVector::from_fn(n, |i, _| if i == 0 { 0.4 } else { 0.15 });
    let sim = simulate(
        &arm,
        &reg,
        &q0,
        &DVector::zeros(n),
        15.0,
        &SimOptions::default(),
    )
    .unwrap();
    // LaSalle: E = ½|v|² + V decays, and here reaches the target (a regular value)
    assert!(sim.energy_monotone());
    assert!(
        sim.final_error() < 1e-3,
        "final error {}",
        sim.final_error()
    );
    assert_eq!(sim.last().q.len(), n);
}

#[test]
fn a_long_chain_with_prismatic_joints_is_regulated_at_run_time() {
    let n = 32;
    let chain = mixed_chain(n);
    let arm = DynamicLagrangian::new(chain.clone(), GRAVITY).unwrap();
    let tool = DynTool::<3>::new(&chain, n - 1, Vector3::zeros()).unwrap();
    let q0 = DVector::from_fn(n, |i, _| 0.05 * ((i % 5) as f64 - 2.0));
    let x0 = tool.position(&arm, &q0).unwrap();
    let target = x0 + Vector3::new(0.1, 0.05, -0.05);
    let reg = DynToolRegulator::new(tool, target, 100.0, 10.0).unwrap();
    let start = reg.tool_error(&arm, &q0).unwrap();
    let sim = simulate(
        &arm,
        &reg,
        &q0,
        &DVector::zeros(n),
        5.0,
        &SimOptions::default(),
    )
    .unwrap();
    assert!(sim.energy_monotone());
    assert!(
        sim.final_error() < 1e-2 * start,
        "{} from {start}",
        sim.final_error()
    );
}

#[test]
fn a_run_time_constrained_simulation_stays_on_the_surface() {
    // The 6-link planar arm holding its tool on a circle of radius 0.9 about the base.
    let n = 6;
    let chain = planar_rods(&vec![1.0; n], &vec![0.2; n]).unwrap();
    let arm = DynamicLagrangian::new(chain.clone(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let circle = Sphere::new(Vector2::zeros(), 0.9).unwrap();
    let tool = DynTool::<2>::end_of_planar_arm(&chain).unwrap();
    let target = Vector2::new(0.0, 0.9);
    let ctrl = DynConstrainedRegulator::new(
        DynToolRegulator::new(tool, target, 50.0, 8.0).unwrap(),
        circle,
    )
    .with_stabilization(5.0, 5.0)
    .unwrap();
    // a start on the circle: scale a bent posture's first angle until |x| = 0.9 (bisection on
    // the common bend)
    let radius = |b: f64| {
        let q = DVector::from_fn(n, |i, _| if i == 0 { 0.2 } else { b });
        tool.position(&arm, &q).unwrap().norm() - 0.9
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    assert!(radius(lo) > 0.0 && radius(hi) < 0.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if radius(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let q0 = DVector::from_fn(n, |i, _| if i == 0 { 0.2 } else { lo });
    let opts = SimOptions {
        project: true,
        ..SimOptions::default()
    };
    let sim = simulate(&arm, &ctrl, &q0, &DVector::zeros(n), 8.0, &opts).unwrap();
    assert!(sim.max_constraint_drift().unwrap() < 1e-9);
    assert!(
        sim.final_error() < 1e-3,
        "final error {}",
        sim.final_error()
    );
    assert!(sim.energy_monotone());
}

#[test]
fn run_time_inputs_of_the_wrong_size_are_errors() {
    let chain = planar_rods(&[1.0; 4], &[0.3; 4]).unwrap();
    let arm = DynamicLagrangian::new(chain.clone(), Vector3::zeros()).unwrap();
    let reg = DynToolRegulator::new(
        DynTool::<2>::end_of_planar_arm(&chain).unwrap(),
        Vector2::new(0.5, 0.5),
        1.0,
        1.0,
    )
    .unwrap();
    let short = DVector::zeros(3);
    let ok = DVector::zeros(4);
    assert!(matches!(
        simulate(&arm, &reg, &short, &ok, 1.0, &SimOptions::default()),
        Err(ControlError::InvalidParameter {
            name: "initial state",
            ..
        })
    ));
    assert!(reg.torque(&arm, &ok, &short).is_err());
    assert!(reg.closed_loop_acceleration(&arm, &short, &ok).is_err());
    // a tool on link 3 of this chain is not on a two-link model
    let small =
        DynamicLagrangian::new(planar_rods(&[1.0; 2], &[0.3; 2]).unwrap(), Vector3::zeros())
            .unwrap();
    assert!(reg.tool_error(&small, &DVector::zeros(2)).is_err());
    // a posture of the wrong length
    let bad = reg
        .clone()
        .with_posture(DynPosture::new(DVector::zeros(2), DVector::zeros(2)).unwrap());
    assert!(bad.potential(&arm, &ok).is_err());
    assert!(DynPosture::new(DVector::zeros(2), DVector::zeros(3)).is_err());
}

/// The preimage search on a 100-joint chain: Levenberg–Marquardt's `100 × 100` damped normal
/// equations go through `dense::spd_solve`, which takes faer at this size (with the default
/// feature). Truth: the forward kinematics of every point found is the target.
#[test]
fn a_hundred_joint_preimage_search_finds_points_on_the_target() {
    use covariant_control::{Budget, PreimageOptions, Starts, singular::preimage_on};
    let n = 100;
    let chain = random_spatial(n, 7);
    let arm = DynamicLagrangian::new(chain.clone(), GRAVITY).unwrap();
    let tool = DynTool::<3>::new(&chain, n - 1, Vector3::zeros()).unwrap();
    let q0 = DVector::from_fn(n, |i, _| 0.3 * ((i % 7) as f64 - 3.0));
    let target = tool.position(&arm, &q0).unwrap();
    let options = PreimageOptions {
        starts: Starts::Kronecker { count: 4 },
        budget: Budget {
            evaluations: Some(4_000),
            time: None,
        },
        ..PreimageOptions::default()
    };
    let p = preimage_on(&tool, &arm, &target, &options).unwrap();
    assert!(!p.points.is_empty(), "{}", p.search);
    for q in &p.points {
        let x = tool.position(&arm, q).unwrap();
        assert!((x - target).norm() <= 1e-10, "{}", (x - target).norm());
    }
}
