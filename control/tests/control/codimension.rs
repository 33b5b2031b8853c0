//! Several constraints (codimension c): the Gram system of Theorem 3.3 against an independent
//! Lagrange-multiplier computation, `Ψ'' = 0` along the closed loop, the drift projection
//! against geom's `LevelSet`, rank deficiency and the degenerate codimension.

use covariant_control::contact::{Stabilization, constraint_force_within};
use covariant_control::{
    ConstrainedRegulator, ControlError, DynConstrainedRegulator, DynTool, DynToolRegulator, Plane,
    SimOptions, Tool, ToolConstraint, ToolRegulator, circle_in_space, line_in_space, simulate,
};
use covariant_geom::integrate::Projection;
use covariant_geom::{GeomError, LevelSet, SmoothMap};
use covariant_mechanics::urdf::chain_from_urdf_str;
use covariant_mechanics::{Chain, DynamicLagrangian, Lagrangian, sample_models::planar_rods};
use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2, Vector3};
use proptest::prelude::*;

type Q6 = SVector<f64, 6>;

fn spatial6() -> Chain {
    chain_from_urdf_str(include_str!(
        "../../../mechanics/tests/data/pinocchio/spatial6.urdf"
    ))
    .unwrap()
}

fn arm6() -> Lagrangian<6> {
    Lagrangian::<6>::new(spatial6(), Vector3::new(0.0, 0.0, -9.81)).unwrap()
}

fn tool6() -> Tool<6, 3> {
    Tool::<6, 3>::new(&spatial6(), 5, Vector3::new(0.0, 0.0, 0.05)).unwrap()
}

fn q_start() -> Q6 {
    Q6::from_column_slice(&[0.1, -0.4, 0.5, 0.2, -0.3, 0.1])
}

/// The Lagrange multipliers and accelerations of the KKT system
/// `[M Jᵀ; J 0] [a; −λ] = [τ − b; −J̇ v]`, solved densely: `M` from the plant, the bias `b`
/// from forward dynamics at zero torque, `J` and `J̇ v = (vᵀ ∇²Ψₐ v)ₐ` from second-order
/// dual numbers through `Ψ` as a smooth map (not the tool-jet path the controller uses).
fn kkt<F: SmoothMap<6, C>, const C: usize>(
    arm: &Lagrangian<6>,
    psi: &F,
    q: &Q6,
    v: &Q6,
    tau: &Q6,
) -> (Q6, SVector<f64, C>) {
    let m = arm.mass_matrix(q);
    let bias = -(m * arm.forward_dynamics(q, v, &Q6::zeros()).unwrap());
    let (_, jac, hess) = covariant_geom::chart::second_jet(psi, q);
    let n = 6 + C;
    let mut k = DMatrix::<f64>::zeros(n, n);
    let mut rhs = DVector::<f64>::zeros(n);
    for i in 0..6 {
        for j in 0..6 {
            k[(i, j)] = m[(i, j)];
        }
        rhs[i] = tau[i] - bias[i];
    }
    for a in 0..C {
        for j in 0..6 {
            k[(6 + a, j)] = jac[(a, j)];
            k[(j, 6 + a)] = jac[(a, j)];
        }
        rhs[6 + a] = -(hess[a] * v).dot(v);
    }
    let x = k.lu().solve(&rhs).unwrap();
    (
        Q6::from_fn(|i, _| x[i]),
        SVector::<f64, C>::from_fn(|a, _| -x[6 + a]),
    )
}

/// `∂V/∂q` by central differences of the regulator's potential.
fn potential_differential(reg: &ToolRegulator<6, 3>, arm: &Lagrangian<6>, q: &Q6) -> Q6 {
    let h = 1e-6;
    Q6::from_fn(|i, _| {
        let mut e = Q6::zeros();
        e[i] = h;
        (reg.potential(arm, &(q + e)).unwrap() - reg.potential(arm, &(q - e)).unwrap()) / (2.0 * h)
    })
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    let scale = 1.0 + b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * scale)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// The tool on a line in space (two planes through x(q), a random direction): the Gram
    /// system's λ is the KKT multiplier with `τ = dU` (no tangential drive), and the regulator's
    /// closed-loop acceleration is the KKT acceleration with the unprojected PD torque
    /// `τ = dU − G (k v) − dV` (the projections of Theorem 3.4 only remove normal parts, which
    /// the multipliers absorb).
    #[test]
    fn line_multipliers_are_the_kkt_multipliers(
        q in prop::array::uniform6(-1.2f64..1.2), v in prop::array::uniform6(-1.5f64..1.5),
        d in prop::array::uniform3(-1.0f64..1.0),
    ) {
        let d = Vector3::from(d);
        prop_assume!(d.norm() > 0.2);
        let (arm, tool) = (arm6(), tool6());
        let (q, v) = (Q6::from(q), Q6::from(v));
        let x = tool.on(arm.metric()).value(&q);
        let line = line_in_space(x, d).unwrap();
        let psi = ToolConstraint::new(tool.on(arm.metric()), &line);
        // well-conditioned normal space only
        let (_, jac) = psi.jacobian(&q);
        let s = (jac * jac.transpose()).symmetric_eigenvalues();
        prop_assume!(s.min() > 1e-3);
        let none = Stabilization::default();
        let f = constraint_force_within(arm.metric(), &psi, &q, &v, &none, f64::INFINITY).unwrap();
        let (a_kkt, lambda) = kkt(&arm, &psi, &q, &v, &arm.gravity_torque(&q));
        prop_assert!(close(f.lambda.as_slice(), lambda.as_slice(), 1e-8), "{:?} vs {:?}", f.lambda, lambda);
        prop_assert!(close((f.normal_force - arm.metric_gamma_vv(&q, &v)).as_slice(), a_kkt.as_slice(), 1e-8));
        // the regulator, through the tool-jet and one-factorization path
        let target = x + d.normalize() * 0.05;
        let reg = ToolRegulator::new(tool, target, 40.0, 3.0).unwrap();
        let ctrl = ConstrainedRegulator::new(reg.clone(), line);
        let a = ctrl.closed_loop_acceleration(&arm, &q, &v).unwrap();
        let m = arm.mass_matrix(&q);
        let tau = arm.gravity_torque(&q) - m * (v * reg.k) - potential_differential(&reg, &arm, &q);
        let (a_kkt, _) = kkt(&arm, &psi, &q, &v, &tau);
        prop_assert!(close(a.as_slice(), a_kkt.as_slice(), 1e-6), "{a:?} vs {a_kkt:?}");
        let (_, force) = ctrl.acceleration(&arm, &q, &v).unwrap();
        prop_assert!(close(force.lambda.as_slice(), f.lambda.as_slice(), 1e-9));
    }

    /// A circle in space (sphere ∩ plane, mixed surface types), through the same checks.
    #[test]
    fn circle_multipliers_are_the_kkt_multipliers(
        q in prop::array::uniform6(-1.2f64..1.2), v in prop::array::uniform6(-1.5f64..1.5),
        n in prop::array::uniform3(-1.0f64..1.0),
    ) {
        let n = Vector3::from(n);
        prop_assume!(n.norm() > 0.2);
        let (arm, tool) = (arm6(), tool6());
        let (q, v) = (Q6::from(q), Q6::from(v));
        let x = tool.on(arm.metric()).value(&q);
        // a circle of radius 0.15 through x, in the plane through x with normal n
        let n = n.normalize();
        let radial = (Vector3::x() - n * n.x).try_normalize(1e-3).unwrap_or_else(|| (Vector3::y() - n * n.y).normalize());
        let circle = circle_in_space(x - radial * 0.15, n, 0.15).unwrap();
        let psi = ToolConstraint::new(tool.on(arm.metric()), &circle);
        prop_assert!(psi.value(&q).norm() < 1e-12);
        let (_, jac) = psi.jacobian(&q);
        let s = (jac * jac.transpose()).symmetric_eigenvalues();
        prop_assume!(s.min() > 1e-3);
        let none = Stabilization::default();
        let f = constraint_force_within(arm.metric(), &psi, &q, &v, &none, f64::INFINITY).unwrap();
        let (_, lambda) = kkt(&arm, &psi, &q, &v, &arm.gravity_torque(&q));
        prop_assert!(close(f.lambda.as_slice(), lambda.as_slice(), 1e-8), "{:?} vs {:?}", f.lambda, lambda);
        let reg = ToolRegulator::new(tool, x, 40.0, 3.0).unwrap();
        let ctrl = ConstrainedRegulator::new(reg, circle);
        let (_, force) = ctrl.acceleration(&arm, &q, &v).unwrap();
        prop_assert!(close(force.lambda.as_slice(), f.lambda.as_slice(), 1e-9));
    }
}

/// `Γ(v, v)` of the kinetic metric, for the tests.
trait GammaVv {
    fn metric_gamma_vv(&self, q: &Q6, v: &Q6) -> Q6;
}

impl GammaVv for Lagrangian<6> {
    fn metric_gamma_vv(&self, q: &Q6, v: &Q6) -> Q6 {
        covariant_mechanics::Model::gamma_vv(self, q, v).unwrap()
    }
}

/// The line through the tool's start `x(q₀)` and a point `x(q₁)` the tool reaches (q₁ near
/// q₀, so the segment between them is reachable): the closed loop (no stabilization) keeps `Ψ`
/// and `Ψ'` at the integrator's error, `Ψ'' = 0` holding pointwise, the energy
/// `E = ½|v|² + V` never increases (Theorem 3.4's LaSalle function), and the tool converges to
/// the target on the line.
#[test]
fn spatial6_holds_its_tool_on_a_line_and_reaches_the_target() {
    let (arm, tool) = (arm6(), tool6());
    let q0 = q_start();
    let x0 = tool.on(arm.metric()).value(&q0);
    let q1 = q0 + Q6::from_column_slice(&[0.2, 0.15, -0.1, 0.1, 0.2, -0.1]);
    let target = tool.on(arm.metric()).value(&q1);
    let direction = target - x0;
    let line = line_in_space(x0, direction).unwrap();
    let reg = ToolRegulator::new(tool, target, 100.0, 10.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, line);
    let sim = simulate(&arm, &ctrl, &q0, &Q6::zeros(), 10.0, &SimOptions::default()).unwrap();
    let drift = sim.max_constraint_drift().unwrap();
    assert!(drift < 1e-8, "max |Psi| = {drift:e}");
    assert!(sim.energy_monotone());
    assert!(
        sim.final_error() < 1e-4,
        "final error {:e}",
        sim.final_error()
    );
    // the distance of every sampled tool point to the line, a closed form
    let d = direction.normalize();
    for s in &sim.samples {
        let r = s.tool - x0;
        assert!((r - d * r.dot(&d)).norm() < 1e-8);
    }
    // Ψ'' = 0 at a mid-trajectory state: the closed-loop acceleration satisfies J a + J̇ v = 0
    let mid = &sim.samples[sim.samples.len() / 3];
    let psi = ToolConstraint::new(ctrl.regulator.tool.on(arm.metric()), &ctrl.surface);
    let a = ctrl.closed_loop_acceleration(&arm, &mid.q, &mid.v).unwrap();
    let (_, jac, hess) = covariant_geom::chart::second_jet(&psi, &mid.q);
    for (c, h) in hess.iter().enumerate() {
        let psi_ddot = (jac * a)[c] + (h * mid.v).dot(&mid.v);
        assert!(psi_ddot.abs() < 1e-9, "Psi_{c}'' = {psi_ddot:e}");
    }
}

/// The tool on a circle in space (radius 10 cm through the start), regulated to the point a
/// quarter turn away: it stays on the circle (distance to the centre and to the plane) and
/// arrives.
#[test]
fn spatial6_holds_its_tool_on_a_circle_and_reaches_the_target() {
    let (arm, tool) = (arm6(), tool6());
    let q0 = q_start();
    let x0 = tool.on(arm.metric()).value(&q0);
    let (n, r) = (Vector3::new(0.2, 0.3, 1.0).normalize(), 0.1);
    let radial = (Vector3::x() - n * n.x).normalize();
    let center = x0 - radial * r;
    let circle = circle_in_space(center, n, r).unwrap();
    let target = center + n.cross(&radial) * r;
    let reg = ToolRegulator::new(tool, target, 100.0, 10.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, circle)
        .with_stabilization(5.0, 5.0)
        .unwrap();
    let sim = simulate(&arm, &ctrl, &q0, &Q6::zeros(), 10.0, &SimOptions::default()).unwrap();
    for s in &sim.samples {
        assert!(((s.tool - center).norm() - r).abs() < 1e-8);
        assert!((s.tool - center).dot(&n).abs() < 1e-8);
    }
    assert!(sim.energy_monotone());
    assert!(
        sim.final_error() < 1e-4,
        "final error {:e}",
        sim.final_error()
    );
}

/// The drift projection onto a line (two constraints) agrees with geom's `LevelSet` projection
/// (an independent implementation of the same minimum-g-norm Newton map on the kinetic
/// metric), and leaves `|Ψ| ≤ 1e-12` and a tangent velocity.
#[test]
fn line_projection_matches_the_level_set_projection() {
    let (arm, tool) = (arm6(), tool6());
    let q0 = q_start();
    let x0 = tool.on(arm.metric()).value(&q0);
    let line = line_in_space(x0, Vector3::new(0.3, 1.0, -0.2)).unwrap();
    let reg = ToolRegulator::new(tool, x0, 10.0, 1.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, line);
    let off = q0 + Q6::from_column_slice(&[0.02, -0.01, 0.015, 0.0, 0.01, -0.02]);
    let v0 = Q6::from_column_slice(&[0.3, -0.2, 0.1, 0.5, -0.4, 0.2]);
    let (mut q, mut v) = (off, v0);
    ctrl.projection(&arm).project(&mut q, &mut v).unwrap();
    let psi = ToolConstraint::new(ctrl.regulator.tool.on(arm.metric()), &ctrl.surface);
    assert!(psi.value(&q).norm() <= 1e-12);
    let (_, jac) = psi.jacobian(&q);
    assert!((jac * v).norm() < 1e-12);
    let level = LevelSet::new(arm.metric(), &psi);
    let (mut q_ref, mut v_ref) = (off, v0);
    level.project(&mut q_ref, &mut v_ref).unwrap();
    assert!((q - q_ref).norm() < 1e-10, "{q:?} vs {q_ref:?}");
    assert!((v - v_ref).norm() < 1e-10);
}

/// The same plane twice: the second constraint depends on the first, and every path names it
/// (constraint index 1); three planes whose normals are dependent name the third.
#[test]
fn dependent_constraints_are_named() {
    let (arm, tool) = (arm6(), tool6());
    let q = q_start();
    let x = tool.on(arm.metric()).value(&q);
    let plane = Plane::new(Vector3::new(0.0, 0.0, 1.0), x.z).unwrap();
    let twice = [plane, plane];
    let reg = ToolRegulator::new(tool, x, 10.0, 1.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg.clone(), twice);
    let err = ctrl.acceleration(&arm, &q, &Q6::zeros()).unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::Geom(GeomError::RankDeficient { constraint: 1, .. })
        ),
        "{err:?}"
    );
    let (mut qp, mut vp) = (q, Q6::zeros());
    assert!(matches!(
        ctrl.projection(&arm).project(&mut qp, &mut vp),
        Err(GeomError::RankDeficient { constraint: 1, .. })
    ));
    // x = a, y = b, x + y = a + b: the third lies in the span of the first two
    let three = [
        Plane::new(Vector3::x(), x.x).unwrap(),
        Plane::new(Vector3::y(), x.y).unwrap(),
        Plane::new(Vector3::new(1.0, 1.0, 0.0), x.x + x.y).unwrap(),
    ];
    let psi = ToolConstraint::new(reg.tool.on(arm.metric()), &three);
    let err = constraint_force_within(
        arm.metric(),
        &psi,
        &q,
        &Q6::zeros(),
        &Stabilization::default(),
        1e-9,
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            ControlError::Geom(GeomError::RankDeficient { constraint: 2, .. })
        ),
        "{err:?}"
    );
}

/// The planar 3-link arm on two lines that cross at a point: the tool can only sit at that
/// point, `N` is the one-dimensional self-motion curve. The constraint force is still defined
/// (and is the KKT multiplier), but the regulator of Theorem 3.4 has nothing to regulate: a
/// typed `DegenerateConstraint`, from the control law and from `simulate`.
#[test]
fn planar_three_link_on_two_crossing_lines_is_degenerate() {
    let chain = planar_rods(&[1.0; 3], &[0.4, 0.35, 0.3]).unwrap();
    let arm = Lagrangian::<3>::new(chain.clone(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let tool = Tool::<3, 2>::end_of_planar_arm(&chain).unwrap();
    let q = SVector::<f64, 3>::new(0.3, 0.6, -0.4);
    let x = tool.on(arm.metric()).value(&q);
    let lines = [
        Plane::new(Vector2::new(1.0, 0.0), x.x).unwrap(),
        Plane::new(Vector2::new(1.0, 1.0), x.x + x.y).unwrap(),
    ];
    // the self-motion velocity: the kernel of J
    let psi = ToolConstraint::new(tool.on(arm.metric()), &lines);
    let (_, jac): (_, SMatrix<f64, 2, 3>) = psi.jacobian(&q);
    let kernel = jac
        .row(0)
        .transpose()
        .cross(&jac.row(1).transpose())
        .normalize();
    let force = constraint_force_within(
        arm.metric(),
        &psi,
        &q,
        &kernel,
        &Stabilization::default(),
        1e-9,
    )
    .unwrap();
    assert!(force.lambda.iter().all(|l| l.is_finite()));
    let reg = ToolRegulator::new(tool, x, 10.0, 1.0).unwrap();
    let ctrl = ConstrainedRegulator::new(reg, lines);
    let expected = ControlError::DegenerateConstraint {
        constraints: 2,
        workspace: 2,
    };
    assert_eq!(ctrl.acceleration(&arm, &q, &kernel).unwrap_err(), expected);
    assert_eq!(
        simulate(&arm, &ctrl, &q, &kernel, 1.0, &SimOptions::default()).unwrap_err(),
        expected
    );
    assert!(expected.to_string().contains("isolated points"));
}

/// The run-time-sized regulator on a line computes the same acceleration and multipliers as the
/// fixed-size one.
#[test]
fn line_regulator_is_the_same_at_run_time_size() {
    let (arm, tool) = (arm6(), tool6());
    let q = q_start();
    let v = Q6::from_column_slice(&[0.3, -0.2, 0.1, 0.5, -0.4, 0.2]);
    let x = tool.on(arm.metric()).value(&q);
    let line = line_in_space(x, Vector3::new(0.0, 1.0, 1.0)).unwrap();
    let ctrl = ConstrainedRegulator::new(ToolRegulator::new(tool, x, 50.0, 5.0).unwrap(), line);
    let dynamic = DynamicLagrangian::new(spatial6(), Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let dyn_tool = DynTool::<3>::new(dynamic.chain(), 5, Vector3::new(0.0, 0.0, 0.05)).unwrap();
    let dyn_ctrl: DynConstrainedRegulator<3, _, 2> =
        DynConstrainedRegulator::new(DynToolRegulator::new(dyn_tool, x, 50.0, 5.0).unwrap(), line);
    let (qd, vd) = (
        DVector::from_column_slice(q.as_slice()),
        DVector::from_column_slice(v.as_slice()),
    );
    let (a, f) = ctrl.acceleration(&arm, &q, &v).unwrap();
    let (b, g) = dyn_ctrl.acceleration(&dynamic, &qd, &vd).unwrap();
    assert!(close(b.as_slice(), a.as_slice(), 1e-10));
    assert!(close(g.lambda.as_slice(), f.lambda.as_slice(), 1e-10));
}
