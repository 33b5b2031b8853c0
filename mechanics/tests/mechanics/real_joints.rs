//! What a real joint adds: limits and losses read from URDF against the file's numbers, typed
//! errors naming the joint for malformed values, the loss forces in the forward dynamics against
//! the closed form of a sliding mass, and the scaled model against dimensional analysis.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_mechanics::sample_models::{cart, planar_rods, random_spatial};
use covariant_mechanics::urdf::UrdfModel;
use covariant_mechanics::{
    Bound, Chain, ChainScale, JointLimits, JointLosses, Lagrangian, MechanicsError,
};
use nalgebra::{Vector1, Vector3};

const INERTIAL: &str = r#"<inertial><origin xyz="0.2 0 0"/><mass value="1.5"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>"#;

/// A three-joint arm: a revolute joint with `limit1` and `dynamics1`, a continuous joint with
/// limits (position ignored) and a prismatic joint without `<limit>` or `<dynamics>`.
fn arm(limit1: &str, dynamics1: &str) -> String {
    format!(
        r#"<robot name="real">
  <link name="base"/>
  <link name="l1">{INERTIAL}</link><link name="l2">{INERTIAL}</link><link name="l3">{INERTIAL}</link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/>{limit1}{dynamics1}</joint>
  <joint name="elbow" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="12.5" velocity="6"/><dynamics damping="0.05"/></joint>
  <joint name="slide" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.4 0 0"/><axis xyz="1 0 0"/></joint>
</robot>"#
    )
}

fn parse(limit1: &str, dynamics1: &str) -> Result<Chain, MechanicsError> {
    Ok(UrdfModel::from_urdf_str(&arm(limit1, dynamics1))?.chain)
}

#[test]
fn urdf_limits_and_dynamics_are_the_files_numbers() {
    let chain = parse(
        r#"<limit lower="-2.5" upper="1.25" effort="40" velocity="3.5"/>"#,
        r#"<dynamics damping="0.7" friction="0.3"/>"#,
    )
    .unwrap();
    let j = |k: usize| &chain.links()[k].joint;
    assert_eq!(j(0).limits.position(), Some((-2.5, 1.25)));
    assert_eq!(j(0).limits.effort(), Some(40.0));
    assert_eq!(j(0).limits.velocity(), Some(3.5));
    assert_eq!(j(0).losses.damping(), 0.7);
    assert_eq!(j(0).losses.friction(), 0.3);
    assert_eq!(j(0).losses.smoothing(), JointLosses::SMOOTHING);
    // continuous: effort and velocity kept, the position range is not a limit
    assert_eq!(j(1).limits.position(), None);
    assert_eq!(j(1).limits.effort(), Some(12.5));
    assert_eq!(j(1).limits.velocity(), Some(6.0));
    assert_eq!((j(1).losses.damping(), j(1).losses.friction()), (0.05, 0.0));
    // no <limit>, no <dynamics>: nothing
    assert_eq!(j(2).limits, JointLimits::NONE);
    assert!(j(2).losses.is_none());
    assert!(chain.has_losses());
    // a zero effort and velocity, as exporters write them, mean "unspecified"
    let zero = parse(
        r#"<limit lower="0" upper="0" effort="0" velocity="0"/>"#,
        "",
    )
    .unwrap();
    assert_eq!(zero.links()[0].joint.limits, JointLimits::NONE);
    // crossing reports the bound
    let l = &j(0).limits;
    assert_eq!(l.crossed(-3.0), Some(Bound::Lower));
    assert_eq!(l.crossed(1.3), Some(Bound::Upper));
    assert_eq!(l.crossed(1.25), None);
    assert_eq!(l.saturate(-55.0), -40.0);
    assert_eq!(l.saturate(12.0), 12.0);
}

fn invalid(limit1: &str, dynamics1: &str) -> (String, &'static str, f64) {
    match parse(limit1, dynamics1) {
        Err(MechanicsError::InvalidLimit {
            joint, what, value, ..
        }) => (joint, what, value),
        other => panic!("expected an invalid limit, got {other:?}"),
    }
}

#[test]
fn malformed_urdf_limits_give_the_typed_error_naming_the_joint() {
    let ok_limit = r#"<limit lower="-1" upper="1" effort="5" velocity="2"/>"#;
    let (joint, what, value) = invalid(
        r#"<limit lower="-1" upper="1" effort="-5" velocity="2"/>"#,
        "",
    );
    assert_eq!((joint.as_str(), what, value), ("shoulder", "effort", -5.0));
    let (joint, what, value) = invalid(
        r#"<limit lower="2" upper="1" effort="5" velocity="2"/>"#,
        "",
    );
    assert_eq!((joint.as_str(), what, value), ("shoulder", "lower", 2.0));
    let (_, what, value) = invalid(
        r#"<limit lower="-1" upper="1" effort="5" velocity="-2"/>"#,
        "",
    );
    assert_eq!((what, value), ("velocity", -2.0));
    let (_, what, value) = invalid(ok_limit, r#"<dynamics damping="-0.1"/>"#);
    assert_eq!((what, value), ("damping", -0.1));
    let (_, what, value) = invalid(ok_limit, r#"<dynamics friction="-3"/>"#);
    assert_eq!((what, value), ("friction", -3.0));
    let (_, what, value) = invalid(ok_limit, r#"<dynamics damping="nan"/>"#);
    assert!(what == "damping" && value.is_nan());
    let (_, what, _) = invalid(
        r#"<limit lower="nan" upper="1" effort="5" velocity="2"/>"#,
        "",
    );
    assert_eq!(what, "lower");
    // the message says which joint and what was wrong
    let msg = parse(
        r#"<limit lower="-1" upper="1" effort="-5" velocity="2"/>"#,
        "",
    )
    .unwrap_err()
    .to_string();
    assert!(msg.contains("shoulder") && msg.contains("effort") && msg.contains("-5"));
}

#[test]
fn hand_set_limits_are_validated_and_stored() {
    let mut chain = planar_rods(&[1.0, 1.0], &[0.5, 0.5]).unwrap();
    assert!(JointLimits::new("j", None, Some(f64::INFINITY), None).is_err());
    assert!(JointLimits::new("j", Some((0.0, f64::NAN)), None, None).is_err());
    assert!(JointLosses::new("j", 0.1, f64::INFINITY).is_err());
    assert!(JointLosses::NONE.with_smoothing("j", 0.0).is_err());
    let limits = JointLimits::new("joint2", Some((-1.0, 1.0)), Some(2.0), Some(3.0)).unwrap();
    chain.set_limits(1, limits).unwrap();
    assert_eq!(chain.links()[1].joint.limits, limits);
    assert!(matches!(
        chain.set_limits(2, limits),
        Err(MechanicsError::LinkIndexOutOfRange { index: 2, links: 2 })
    ));
    assert!(!chain.has_losses());
    chain
        .set_losses(0, JointLosses::new("joint1", 0.2, 0.0).unwrap())
        .unwrap();
    assert!(chain.has_losses());
}

/// A mass `m` on a prismatic joint, no gravity: `m a = τ − b v − f tanh(v / ε)`.
#[test]
fn losses_enter_the_forward_dynamics_as_the_closed_form_of_a_sliding_mass() {
    let (m, b, f, eps) = (2.5, 0.8, 0.3, 0.01);
    let mut chain = cart(m).unwrap();
    let losses = JointLosses::new("slide", b, f)
        .unwrap()
        .with_smoothing("slide", eps)
        .unwrap();
    chain.set_losses(0, losses).unwrap();
    let sys = Lagrangian::<1>::new(chain, Vector3::zeros()).unwrap();
    let lossy = sys.clone().with_losses(true);
    let (q, tau) = (Vector1::new(0.3), Vector1::new(1.7));
    for v in [-2.0, -0.004, 0.0, 0.02, 1.5] {
        let v = Vector1::new(v);
        let want = (tau[0] - b * v[0] - f * (v[0] / eps).tanh()) / m;
        assert_relative_eq!(
            lossy.forward_dynamics(&q, &v, &tau).unwrap()[0],
            want,
            max_relative = 1e-14,
            epsilon = 1e-15
        );
        // off by default
        assert_relative_eq!(
            sys.forward_dynamics(&q, &v, &tau).unwrap()[0],
            tau[0] / m,
            max_relative = 1e-14
        );
        // the acceleration form agrees, and inverse dynamics undoes forward dynamics
        let u = Vector1::new(tau[0] / m);
        assert_relative_eq!(
            lossy.acceleration(&q, &v, &u).unwrap()[0],
            want,
            max_relative = 1e-14,
            epsilon = 1e-15
        );
        let a = Vector1::new(want);
        assert_relative_eq!(
            lossy.inverse_dynamics(&q, &v, &a)[0],
            tau[0],
            max_relative = 1e-13
        );
        // the dissipated power is b v² + f v tanh(v / ε) ≥ 0
        let (t, p) = lossy.loss_torque(&v);
        assert_abs_diff_eq!(t[0], -b * v[0] - f * (v[0] / eps).tanh(), epsilon = 1e-15);
        assert_abs_diff_eq!(p, -t[0] * v[0], epsilon = 1e-15);
        assert!(p >= 0.0);
    }
}

/// `M(q)` is linear in the masses and inertias and has units of mass · length² (revolute
/// joints): scaling masses by `a`, lengths by `l` and inertias by `a l²` scales it by `a l²`.
#[test]
fn scaled_model_obeys_dimensional_analysis() {
    let chain = random_spatial(5, 7);
    let q = [0.3, -0.7, 1.1, 0.2, -1.4];
    let m0 = chain.mass_matrix_dyn(&q).unwrap();
    for (a, l) in [(1.2, 1.0), (0.8, 1.1), (1.0, 0.9)] {
        let scale = ChainScale {
            mass: a,
            inertia: a * l * l,
            length: l,
        };
        let m = chain.scaled(&scale).unwrap().mass_matrix_dyn(&q).unwrap();
        assert_relative_eq!(m, &m0 * (a * l * l), max_relative = 1e-12);
    }
    assert_eq!(chain.scaled(&ChainScale::EXACT).unwrap(), chain);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        for which in 0..3 {
            let mut s = ChainScale::EXACT;
            match which {
                0 => s.mass = bad,
                1 => s.inertia = bad,
                _ => s.length = bad,
            }
            match chain.scaled(&s) {
                Err(MechanicsError::InvalidScale { what, factor }) => {
                    assert_eq!(what, ["mass", "inertia", "length"][which]);
                    assert!(factor.is_nan() || factor == bad);
                }
                other => panic!("expected InvalidScale, got {other:?}"),
            }
        }
    }
}
