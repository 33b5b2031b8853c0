//! The tool as a frame: the orientation potentials on S² and SO(3) against closed forms and
//! automatic differentiation, their critical sets, and the pose regulator's closed loop on the
//! 6-joint fixture chain and a 7-joint chain.

use covariant_control::pose::{Orientation, PoseRegulator};
use covariant_control::{
    ControlError, DynPoseRegulator, DynTool, DynToolRegulator, IntrinsicRegulator, SimOptions,
    TaskPotential, Tool, ToolRegulator, simulate,
};
use covariant_geom::spaces::SO3;
use covariant_geom::{Real, ScalarField};
use covariant_mechanics::sample_models::random_spatial;
use covariant_mechanics::urdf::chain_from_urdf_str;
use covariant_mechanics::{Chain, DynamicLagrangian, Lagrangian};
use nalgebra::{DVector, Matrix3, Rotation3, SVector, Unit, Vector3};
use proptest::prelude::*;

fn gravity() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -9.81)
}

fn spatial6() -> Chain {
    chain_from_urdf_str(include_str!(
        "../../../mechanics/tests/data/pinocchio/spatial6.urdf"
    ))
    .unwrap()
}

/// `V_R(R_d E₀ exp(hat ξ))` as a field of `ξ ∈ R³`, for Hessians by automatic differentiation.
struct OnSo3<'a> {
    orientation: &'a Orientation,
    base: Matrix3<f64>,
}

impl ScalarField<3> for OnSo3<'_> {
    fn eval<T: Real>(&self, xi: &SVector<T, 3>) -> T {
        let r = self.base.map(T::from) * SO3::exp_matrix(xi);
        self.orientation.value(&r)
    }
}

/// `V_R(exp(hat ξ) R)`: the world-frame (left) perturbation, whose derivative at 0 is the
/// covector in the world angular velocity.
struct Left<'a>(&'a Orientation, Matrix3<f64>);

impl ScalarField<3> for Left<'_> {
    fn eval<T: Real>(&self, xi: &SVector<T, 3>) -> T {
        self.0.value(&(SO3::exp_matrix(xi) * self.1.map(T::from)))
    }
}

fn rotation(axis: [f64; 3], angle: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::from(axis)), angle).matrix()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// The trace form's covector in ω against the derivative of `V_R(exp(t hat w) R)` at 0
    /// (automatic differentiation through Rodrigues' formula), and its closed form
    /// `vee(R K R_dᵀ − R_d K Rᵀ)`; the pointing form's against `k (d × a)`.
    #[test]
    fn orientation_covectors_are_the_derivatives(
        a in proptest::collection::vec(-3.0f64..3.0, 3),
        b in proptest::collection::vec(-3.0f64..3.0, 3),
        w in proptest::collection::vec(-1.0f64..1.0, 3),
        k in proptest::collection::vec(0.5f64..3.0, 3),
    ) {
        let r = SO3::exp_matrix(&Vector3::from_vec(a));
        let r_d = SO3::exp_matrix(&Vector3::from_vec(b));
        let w = Vector3::from_vec(w);
        let gains = Vector3::from_vec(k);
        let o = Orientation::rotation_weighted(r_d, gains).unwrap();
        // d/dt V(exp(t hat w) R) at t = 0: the world-frame (left) perturbation
        let (_, dv) = Left(&o, r).differential(&SVector::zeros());
        let c = o.covector(&r);
        prop_assert!((dv - c).norm() <= 1e-13 * (1.0 + c.norm()), "{dv} vs {c}");
        let kk = Matrix3::from_diagonal(&gains);
        let s = r * kk * r_d.transpose() - r_d * kk * r.transpose();
        let closed = Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]);
        prop_assert!((closed - c).norm() <= 1e-13 * (1.0 + c.norm()));
        prop_assert!((dv.dot(&w) - c.dot(&w)).abs() <= 1e-13 * (1.0 + c.norm()));
        // the pointing form: V = k (1 − d · R e), covector k d × R e
        let e = Vector3::new(0.0, 0.6, 0.8);
        let d = r_d.column(0).into_owned();
        let p = Orientation::pointing(e, d, gains[0]).unwrap();
        let (_, dp) = Left(&p, r).differential(&SVector::zeros());
        let closed = d.cross(&(r * e)) * gains[0];
        prop_assert!((dp - closed).norm() <= 1e-13 * (1.0 + closed.norm()));
        prop_assert!((dp - p.covector(&r)).norm() <= 1e-13 * (1.0 + closed.norm()));
    }

    /// The trace form equals `tr(K (I − R_dᵀ R))` and its error the rotation angle of `R_dᵀ R`.
    #[test]
    fn trace_form_and_geodesic_error(
        b in proptest::collection::vec(-3.0f64..3.0, 3),
        axis in proptest::collection::vec(-1.0f64..1.0, 3),
        angle in 0.0f64..3.1,
    ) {
        prop_assume!(Vector3::from_vec(axis.clone()).norm() > 0.1);
        let r_d = SO3::exp_matrix(&Vector3::from_vec(b));
        let e = rotation([axis[0], axis[1], axis[2]], angle);
        let r = r_d * e;
        let o = Orientation::rotation(r_d, 1.5).unwrap();
        prop_assert!((o.value(&r) - 1.5 * (3.0 - e.trace())).abs() < 1e-13);
        prop_assert!((o.error(&r) - angle).abs() < 1e-12, "{} vs {angle}", o.error(&r));
        // V = 2 k (1 − cos θ) for the plain trace form
        prop_assert!((o.value(&r) - 3.0 * (1.0 - angle.cos())).abs() < 1e-13);
    }
}

/// The critical set of the weighted trace form on SO(3), with `k₁ > k₂ > k₃`: the covector
/// vanishes at `E = I` and the three rotations by π about the axes of `R_d`; the Hessian (by
/// automatic differentiation in the chart `R_d E₀ exp(hat ξ)`) is the closed form
/// `tr(K E₀) I − K E₀`, with Morse indices 0, 1, 2, 3; a rotation by π about another axis is
/// not critical.
#[test]
fn critical_set_of_the_weighted_trace_form() {
    let r_d = rotation([0.3, -0.5, 0.8], 1.1);
    let gains = Vector3::new(3.0, 2.0, 1.0);
    let o = Orientation::rotation_weighted(r_d, gains).unwrap();
    let cases = [
        (Matrix3::identity(), 0, 0.0),
        (
            Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
            1,
            2.0 * (2.0 + 1.0),
        ),
        (
            Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0)),
            2,
            2.0 * (3.0 + 1.0),
        ),
        (
            Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0)),
            3,
            2.0 * (3.0 + 2.0),
        ),
    ];
    for (e0, index, value) in cases {
        let r = r_d * e0;
        assert!(o.covector(&r).norm() < 1e-14, "not critical at {e0}");
        assert!((o.value(&r) - value).abs() < 1e-13);
        let (_, df, h) = OnSo3 {
            orientation: &o,
            base: r,
        }
        .hessian(&SVector::zeros());
        assert!(df.norm() < 1e-14);
        let closed = o.critical_hessian(&e0).unwrap();
        assert!((h - closed).abs().max() < 1e-13, "{h} vs {closed}");
        let negative = closed
            .symmetric_eigenvalues()
            .iter()
            .filter(|&&l| l < -1e-12)
            .count();
        assert_eq!(negative, index, "Morse index at {e0}");
        assert!(closed.symmetric_eigenvalues().iter().all(|l| l.abs() > 0.5));
    }
    // a half-turn about a diagonal axis is not critical with distinct weights
    let r = r_d * rotation([1.0, 1.0, 0.0], std::f64::consts::PI);
    assert!(o.covector(&r).norm() > 0.1);
}

/// With equal weights (the plain trace form `k (3 − tr(R_dᵀ R))`) every rotation by π is
/// critical: a degenerate maximum `V = 4k` with Hessian `−2k n nᵀ` (index 1, nullity 2).
#[test]
fn plain_trace_form_has_a_critical_projective_plane() {
    let r_d = rotation([-0.2, 0.9, 0.1], 2.3);
    let k = 1.7;
    let o = Orientation::rotation(r_d, k).unwrap();
    for axis in [[1.0, 2.0, -0.5], [0.0, 0.0, 1.0], [-0.3, 0.4, 0.2]] {
        let n = Vector3::from(axis).normalize();
        let e0 = rotation(axis, std::f64::consts::PI);
        let r = r_d * e0;
        assert!(o.covector(&r).norm() < 1e-13);
        assert!((o.value(&r) - 4.0 * k).abs() < 1e-13);
        let (_, _, h) = OnSo3 {
            orientation: &o,
            base: r,
        }
        .hessian(&SVector::zeros());
        let closed = -(n * n.transpose()) * (2.0 * k);
        assert!((h - closed).abs().max() < 1e-12, "{h} vs {closed}");
        assert!((o.critical_hessian(&e0).unwrap() - closed).abs().max() < 1e-12);
    }
    // on S²: the pointing form's critical points are a = d (V = 0) and a = −d (V = 2k)
    let p = Orientation::pointing(Vector3::z(), Vector3::x(), k).unwrap();
    let to_x = rotation([0.0, 1.0, 0.0], std::f64::consts::FRAC_PI_2);
    assert!(p.covector(&to_x).norm() < 1e-15 && p.value(&to_x).abs() < 1e-15);
    let to_minus_x = rotation([0.0, 1.0, 0.0], -std::f64::consts::FRAC_PI_2);
    assert!(p.covector(&to_minus_x).norm() < 1e-15);
    assert!((p.value(&to_minus_x) - 2.0 * k).abs() < 1e-15);
    assert!((p.error(&to_minus_x) - std::f64::consts::PI).abs() < 1e-15);
}

/// Bad targets are typed errors that name the key.
#[test]
fn orientation_targets_are_validated() {
    let e = Orientation::pointing(Vector3::new(0.0, 0.0, 1.1), Vector3::x(), 1.0).unwrap_err();
    assert!(
        matches!(e, ControlError::InvalidParameter { name: "axis", .. }),
        "{e}"
    );
    let e = Orientation::pointing(Vector3::z(), Vector3::new(f64::NAN, 0.0, 1.0), 1.0).unwrap_err();
    assert!(
        matches!(e, ControlError::InvalidParameter { name: "target", .. }),
        "{e}"
    );
    let e = Orientation::pointing(Vector3::z(), Vector3::x(), 0.0).unwrap_err();
    assert!(
        matches!(e, ControlError::InvalidParameter { name: "k_r", .. }),
        "{e}"
    );
    let reflection = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
    let e = Orientation::rotation(reflection, 1.0).unwrap_err();
    assert!(
        matches!(
            e,
            ControlError::InvalidParameter {
                name: "rotation",
                ..
            }
        ),
        "{e}"
    );
    let sheared = Matrix3::new(1.0, 1e-6, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    assert!(Orientation::rotation(sheared, 1.0).is_err());
    let e = Orientation::rotation_weighted(Matrix3::identity(), Vector3::new(1.0, -1.0, 1.0));
    assert!(matches!(
        e,
        Err(ControlError::InvalidParameter { name: "k_r", .. })
    ));
}

/// A target configuration of the 6-joint fixture chain with a well-conditioned task Jacobian,
/// and a start 0.3 to 0.4 rad away in every joint.
const Q1_6: [f64; 6] = [-0.49, 0.42, -0.50, -1.18, 0.69, 0.04];
const Q0_6: [f64; 6] = [-0.09, 0.12, -0.20, -0.78, 0.29, 0.34];

/// A pose regulator at the frame of `q1` on `arm`.
fn pose_regulator<const N: usize>(
    arm: &Lagrangian<N>,
    q1: &SVector<f64, N>,
    k1: f64,
    k_r: f64,
    k: f64,
) -> PoseRegulator<N> {
    let tool = Tool::<N, 3>::new(arm.chain(), N - 1, Vector3::new(0.0, 0.0, 0.05)).unwrap();
    let f = tool.frame(arm, q1).unwrap();
    let point = ToolRegulator::new(tool, f.position, k1, k).unwrap();
    PoseRegulator::new(point, Orientation::rotation(f.rotation, k_r).unwrap())
}

/// The pose potential's differential (Jacobians and the covector) against automatic
/// differentiation of `V(q)` through the forward kinematics.
#[test]
fn pose_differential_is_the_derivative_of_the_potential() {
    let arm = Lagrangian::<6>::new(spatial6(), gravity()).unwrap();
    let q1 = SVector::<f64, 6>::from_column_slice(&[0.6, 0.1, -0.2, 0.5, 0.3, -0.4]);
    let reg = pose_regulator(&arm, &q1, 50.0, 3.0, 2.0);
    let pointing = PoseRegulator::new(
        reg.point.clone(),
        Orientation::pointing(Vector3::z(), Vector3::new(0.0, 0.6, -0.8), 4.0).unwrap(),
    );
    for q in [
        SVector::<f64, 6>::from_column_slice(&[0.1, -0.4, 0.5, 0.2, -0.3, 0.1]),
        SVector::<f64, 6>::from_column_slice(&[2.1, 1.4, -2.5, 0.7, 3.0, -1.1]),
    ] {
        for r in [&reg, &pointing] {
            let dv = r.task_differential(&arm, &q).unwrap();
            let (v, ad) = r.potential_on(arm.metric()).differential(&q);
            assert!((v - r.task_potential(&arm, &q).unwrap()).abs() < 1e-12);
            assert!((dv - ad).norm() < 1e-12 * (1.0 + ad.norm()), "{dv} vs {ad}");
        }
    }
}

/// The full pose on the 6-joint fixture chain and on a 7-joint chain: the closed loop's energy
/// decays as `dE/dt = −k |v|²_g` (checked between samples by Simpson's rule) and the tool
/// reaches the pose: position error below 1e-5 m, orientation error below 1e-5 rad.
#[test]
fn full_pose_on_six_and_seven_joints() {
    fn run<const N: usize>(chain: Chain, q0: &[f64], q1: &[f64]) {
        let arm = Lagrangian::<N>::new(chain, gravity()).unwrap();
        let (q0, q1) = (
            SVector::<f64, N>::from_column_slice(q0),
            SVector::from_column_slice(q1),
        );
        let reg = pose_regulator(&arm, &q1, 200.0, 5.0, 8.0);
        let opts = SimOptions {
            sample_dt: 1e-3,
            ..SimOptions::default()
        };
        let sim = simulate(&arm, &reg, &q0, &SVector::zeros(), 8.0, &opts).unwrap();
        assert!(sim.energy_monotone());
        // E(t) − E(0) = −k ∫ |v|²_g dt
        let diss: Vec<f64> = sim
            .samples
            .iter()
            .map(|s| reg.point.k * 2.0 * arm.kinetic_energy(&s.q, &s.v))
            .collect();
        let mut integral = 0.0;
        for i in (0..diss.len() - 2).step_by(2) {
            integral += opts.sample_dt / 3.0 * (diss[i] + 4.0 * diss[i + 1] + diss[i + 2]);
            let change = sim.samples[i + 2].energy - sim.samples[0].energy;
            assert!(
                (change + integral).abs() < 1e-6 * (1.0 + sim.samples[0].energy),
                "N = {N}, t = {}: dE = {change}, -k int |v|^2 = {}",
                sim.samples[i + 2].t,
                -integral
            );
        }
        let q = sim.last().q;
        let pos = reg.point.tool_error(&arm, &q).unwrap();
        let rot = reg.orientation_error(&arm, &q).unwrap();
        assert!(
            pos < 1e-5 && rot < 1e-5,
            "N = {N}: position {pos} m, orientation {rot} rad"
        );
        assert!(reg.orientation_error(&arm, &q0).unwrap() > 0.3);
    }
    // targets where the task Jacobian is well conditioned (smallest eigenvalue of G⁻¹ Hess V
    // about 20 s⁻², the 7-joint chain's self-motion aside), starts 0.3 to 0.4 rad away per joint
    run::<6>(spatial6(), &Q0_6, &Q1_6);
    run::<7>(
        random_spatial(7, 11),
        &[1.48, -0.52, 1.31, 0.76, 1.27, -1.38, 0.52],
        &[1.18, -0.22, 1.01, 1.06, 0.97, -1.08, 0.22],
    );
}

/// A pointing target (tip and axis, `M → R³ × S²`) on the 6-joint chain: the axis error goes to 0.
#[test]
fn pointing_on_the_fixture_chain() {
    let arm = Lagrangian::<6>::new(spatial6(), gravity()).unwrap();
    let q1 = SVector::<f64, 6>::from_column_slice(&Q1_6);
    let tool = Tool::<6, 3>::new(arm.chain(), 5, Vector3::new(0.0, 0.0, 0.05)).unwrap();
    let f = tool.frame(&arm, &q1).unwrap();
    let axis = Vector3::new(0.0, 0.0, 1.0);
    let point = ToolRegulator::new(tool, f.position, 200.0, 8.0).unwrap();
    let reg = PoseRegulator::new(
        point,
        Orientation::pointing(axis, f.rotation * axis, 5.0).unwrap(),
    );
    let q0 = SVector::<f64, 6>::from_column_slice(&Q0_6);
    let sim = simulate(
        &arm,
        &reg,
        &q0,
        &SVector::zeros(),
        8.0,
        &SimOptions::default(),
    )
    .unwrap();
    assert!(sim.energy_monotone());
    let q = sim.last().q;
    assert!(reg.orientation_error(&arm, &q0).unwrap() > 0.1);
    assert!(reg.orientation_error(&arm, &q).unwrap() < 1e-5);
    assert!(reg.point.tool_error(&arm, &q).unwrap() < 1e-5);
}

/// The run-time-sized regulator gives the fixed-size one's torque, acceleration and potential;
/// a configuration of the wrong length is an error.
#[test]
fn runtime_pose_regulator_matches_the_fixed_size_one() {
    let arm = Lagrangian::<6>::new(spatial6(), gravity()).unwrap();
    let dyn_arm = DynamicLagrangian::new(spatial6(), gravity()).unwrap();
    let q1 = SVector::<f64, 6>::from_column_slice(&[0.6, 0.1, -0.2, 0.5, 0.3, -0.4]);
    let reg = pose_regulator(&arm, &q1, 50.0, 3.0, 2.0);
    let tool = DynTool::<3>::new(dyn_arm.chain(), 5, Vector3::new(0.0, 0.0, 0.05)).unwrap();
    let point = DynToolRegulator::new(tool, reg.point.target, 50.0, 2.0).unwrap();
    let dyn_reg = DynPoseRegulator::new(point, reg.orientation);
    let (q, v) = (
        SVector::<f64, 6>::from_column_slice(&[0.1, -0.4, 0.5, 0.2, -0.3, 0.1]),
        SVector::<f64, 6>::from_column_slice(&[0.3, 0.1, -0.2, 0.4, -0.1, 0.2]),
    );
    let (dq, dv) = (
        DVector::from_column_slice(q.as_slice()),
        DVector::from_column_slice(v.as_slice()),
    );
    let t = reg.torque(&arm, &q, &v).unwrap();
    let td = dyn_reg.torque(&dyn_arm, &dq, &dv).unwrap();
    assert!((t - SVector::<f64, 6>::from_column_slice(td.as_slice())).norm() < 1e-10);
    let a = reg.closed_loop_acceleration(&arm, &q, &v).unwrap();
    let ad = dyn_reg
        .closed_loop_acceleration(&dyn_arm, &dq, &dv)
        .unwrap();
    assert!(
        (a - SVector::<f64, 6>::from_column_slice(ad.as_slice())).norm() < 1e-9 * (1.0 + a.norm())
    );
    // the closed-loop acceleration is the plant under the torque
    let fd = arm.forward_dynamics(&q, &v, &t).unwrap();
    assert!((a - fd).norm() < 1e-9 * (1.0 + a.norm()));
    assert!(
        (reg.task_potential(&arm, &q).unwrap() - dyn_reg.task_potential(&dyn_arm, &dq).unwrap())
            .abs()
            < 1e-12
    );
    assert!(
        dyn_reg
            .task_differential(&dyn_arm, &DVector::zeros(5))
            .is_err()
    );
    assert!(
        dyn_reg
            .orientation_error(&dyn_arm, &DVector::zeros(7))
            .is_err()
    );
}

/// The closed-form second jet of the pose potential (for the analysis of any size) against
/// automatic differentiation of `V(q)` through the forward kinematics (hyper-dual numbers), for
/// a full rotation and a pointing target, on the fixture chain and a 7-joint chain; the
/// run-time-sized model gives the same jet.
#[test]
fn pose_second_jet_is_the_hessian() {
    fn check<const N: usize>(chain: Chain, q: &[f64]) {
        let arm = Lagrangian::<N>::new(chain.clone(), gravity()).unwrap();
        let dyn_arm = DynamicLagrangian::new(chain, gravity()).unwrap();
        let q = SVector::<f64, N>::from_column_slice(q);
        let q1 = q.map(|x| 0.7 * x.sin() + 0.2);
        let reg = pose_regulator(&arm, &q1, 50.0, 3.0, 2.0);
        let pointing = PoseRegulator::new(
            reg.point.clone(),
            Orientation::pointing(Vector3::x(), Vector3::new(0.0, 0.6, -0.8), 4.0).unwrap(),
        );
        let weighted = PoseRegulator::new(
            reg.point.clone(),
            Orientation::rotation_weighted(
                reg.orientation.target_rotation().unwrap(),
                Vector3::new(3.0, 2.0, 1.0),
            )
            .unwrap(),
        );
        for r in [&reg, &pointing, &weighted] {
            let (v, dv, h) = r.potential_second_jet(&arm, &q).unwrap();
            let (va, dva, ha) = r.potential_on(arm.metric()).hessian(&q);
            assert!((v - va).abs() < 1e-12);
            assert!((dv - dva).norm() < 1e-11 * (1.0 + dva.norm()));
            assert!((h - ha).norm() < 1e-10 * (1.0 + ha.norm()), "{h} vs {ha}");
            let dyn_reg = DynPoseRegulator::new(
                DynToolRegulator::new(
                    DynTool::<3>::new(dyn_arm.chain(), N - 1, r.tool().offset()).unwrap(),
                    r.point.target,
                    r.point.k1,
                    r.point.k,
                )
                .unwrap(),
                r.orientation,
            );
            let (_, _, hd) = dyn_reg
                .potential_second_jet(&dyn_arm, &DVector::from_column_slice(q.as_slice()))
                .unwrap();
            assert!(
                (hd - nalgebra::DMatrix::from_column_slice(N, N, h.as_slice())).norm()
                    < 1e-12 * (1.0 + h.norm())
            );
        }
    }
    check::<6>(spatial6(), &[0.1, -0.4, 0.5, 0.2, -0.3, 0.1]);
    check::<7>(
        random_spatial(7, 11),
        &[2.1, 1.4, -2.5, 0.7, 3.0, -1.1, 0.4],
    );
}

/// Pointing alone, with no position target (`V = k_r (1 − d · R e)`,
/// [`PoseRegulator::orientation_only`]), on the 6-joint fixture chain: the closed loop's energy
/// never increases, `V` is the pointing term alone along the run (checked against the tool
/// frame), and the axis error (the angle between `R(q) e` and `d`, from the frame) goes to 0.
/// The equilibrium analysis finds LaSalle's set: every critical point has the axis aligned with
/// `d` (Morse–Bott index 0, not spurious) or anti-aligned (index 2, spurious, axis error π),
/// unless `J_ω` is rank-deficient there; with six joints and a two-dimensional task both sets
/// are 4-dimensional manifolds (nullity 4).
#[test]
fn pointing_alone_converges_to_an_aligned_axis() {
    use covariant_control::equilibria::{Budget, EquilibriumOptions, Kind, analyze_pose};
    use covariant_control::singular::Starts;
    let arm = Lagrangian::<6>::new(spatial6(), gravity()).unwrap();
    let tool = Tool::<6, 3>::new(arm.chain(), 5, Vector3::new(0.0, 0.0, 0.05)).unwrap();
    let (e, d) = (Vector3::z(), Vector3::new(0.0, 0.6, -0.8));
    let reg = PoseRegulator::orientation_only(tool, Orientation::pointing(e, d, 5.0).unwrap(), 4.0)
        .unwrap();
    assert!(!reg.regulates_position());
    let axis_error = |q: &SVector<f64, 6>| {
        let a = tool.frame(&arm, q).unwrap().rotation * e;
        a.cross(&d).norm().atan2(a.dot(&d))
    };
    let q0 = SVector::<f64, 6>::from_column_slice(&Q0_6);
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
    for s in &sim.samples {
        let a = tool.frame(&arm, &s.q).unwrap().rotation * e;
        assert!((s.potential - 5.0 * (1.0 - d.dot(&a))).abs() < 1e-12);
    }
    assert!(axis_error(&q0) > 0.3, "{}", axis_error(&q0));
    let q = sim.last().q;
    assert!(axis_error(&q) < 1e-5, "final axis error {}", axis_error(&q));
    assert!((reg.orientation_error(&arm, &q).unwrap() - axis_error(&q)).abs() < 1e-12);

    let options = EquilibriumOptions {
        starts: Starts::Kronecker { count: 32 },
        budget: Budget {
            evaluations: Some(200_000),
            time: None,
        },
        ..Default::default()
    };
    let a = analyze_pose(&reg, &arm, &options).unwrap();
    assert!(a.hypotheses.preimage.is_empty());
    let (mut aligned, mut anti) = (0, 0);
    for eq in &a.equilibria {
        let f = tool.frame(&arm, &eq.q).unwrap();
        let ax = f.rotation * e;
        assert_eq!(eq.tool_error, 0.0);
        assert!((eq.orientation_error.unwrap() - axis_error(&eq.q)).abs() < 1e-9);
        if ax.cross(&d).norm() > 1e-6 {
            let sv = f.angular_jacobian.singular_values();
            assert!(
                sv.min() < 1e-6 * sv.max(),
                "not aligned, not singular: {}",
                eq.q
            );
            continue;
        }
        assert_eq!((eq.kind, eq.nullity), (Kind::Degenerate, 4), "{a}");
        if ax.dot(&d) > 0.0 {
            aligned += 1;
            assert!(!eq.spurious && eq.morse_index == 0, "{a}");
        } else {
            anti += 1;
            assert!(eq.spurious && eq.morse_index == 2, "{a}");
        }
    }
    assert!(aligned > 0 && anti > 0, "{a}");
}
