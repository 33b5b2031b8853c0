//! Orientation targets in scenario files: `pose-spatial6.toml` through `covariant simulate`
//! against the library's own frame of the chain, a pointing variant, and the typed errors of
//! bad orientation keys.

use covariant_app::scenario::{Scenario, ScenarioError, run};
use covariant_control::Tool;
use covariant_mechanics::Lagrangian;
use covariant_mechanics::urdf::chain_from_urdf_str;
use nalgebra::{Rotation3, SVector, Unit, Vector3};
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn pose_file() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/scenarios")
        .join("pose-spatial6.toml")
}

/// The configuration whose frame the shipped scenario targets (its comment says so).
const Q1: [f64; 6] = [-0.49, 0.42, -0.50, -1.18, 0.69, 0.04];

/// `covariant simulate` runs the shipped full-pose scenario; its target is the library's frame
/// of spatial6 at `Q1` (forward kinematics, not the file's numbers), and the run reaches it:
/// `final_error` < 1e-6 m and `final_orientation_error` < 1e-6 rad, with the energy monotone.
#[test]
fn pose_spatial6_reaches_the_frame_of_q1() {
    let s = Scenario::from_file(&pose_file()).unwrap();
    let chain = chain_from_urdf_str(include_str!(
        "../../../../mechanics/tests/data/pinocchio/spatial6.urdf"
    ))
    .unwrap();
    let arm = Lagrangian::<6>::new(chain, Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let tool = Tool::<6, 3>::new(arm.chain(), 5, Vector3::new(0.0, 0.0, 0.05)).unwrap();
    let f = tool.frame(&arm, &SVector::from_column_slice(&Q1)).unwrap();
    let x_d = Vector3::from_column_slice(&s.target.x);
    assert!((x_d - f.position).norm() < 1e-12);
    let Some(covariant_app::scenario::RotationSpec::AxisAngle([a, b, c, angle])) =
        s.target.rotation
    else {
        panic!("the shipped scenario gives an axis and an angle");
    };
    let r_d = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(a, b, c)), angle);
    assert!((r_d.matrix() - f.rotation).abs().max() < 1e-12);

    let dir = std::env::temp_dir().join(format!("covariant-pose-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_covariant"))
        .args([
            "simulate",
            pose_file().to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let row = &summary[0];
    assert_eq!(row["error"], Value::Null);
    assert_eq!(row["energy_monotone"], Value::Bool(true));
    let pos = row["final_error"].as_f64().unwrap();
    let rot = row["final_orientation_error"].as_f64().unwrap();
    assert!(
        pos < 1e-6 && rot < 1e-6,
        "position {pos} m, orientation {rot} rad"
    );
    // the start was well away from the pose: R(q0) is 0.3 rad or more from R_d
    let q0 = SVector::<f64, 6>::from_column_slice(&s.initial.q);
    let r0 = tool.rotation(&arm, &q0).unwrap();
    let start = Rotation3::from_matrix_unchecked(r_d.matrix().transpose() * r0).angle();
    assert!(start > 0.3, "start {start} rad from R_d");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The pointing form of the same scenario (`target.axis` with the default `tool_axis` z): the
/// tool's z axis ends along the target direction; the summary names the error in rad.
#[test]
fn a_pointing_target_in_a_scenario_file() {
    let text = std::fs::read_to_string(pose_file()).unwrap();
    let s = Scenario::from_file(&pose_file()).unwrap();
    let Some(covariant_app::scenario::RotationSpec::AxisAngle([a, b, c, angle])) =
        s.target.rotation
    else {
        panic!("axis and angle");
    };
    let r_d = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(a, b, c)), angle);
    let d = r_d * Vector3::z();
    let line = text.lines().find(|l| l.starts_with("rotation")).unwrap();
    let pointing = text.replace(
        line,
        &format!("axis = [{:?}, {:?}, {:?}]", d[0], d[1], d[2]),
    );
    let mut s = Scenario::from_toml(&pointing).unwrap();
    // the URDF path is relative to the shipped file's folder
    if let covariant_app::scenario::RobotSpec::Urdf { urdf, .. } = &mut s.robot {
        *urdf = pose_file().parent().unwrap().join(&*urdf);
    }
    let report = run(&s).unwrap();
    assert!(report.error.is_none(), "{:?}", report.error);
    let rot = report.final_orientation_error.unwrap();
    assert!(rot < 1e-6, "pointing error {rot} rad");
    assert!(report.final_error.unwrap() < 1e-6);
    assert_eq!(report.energy_monotone, Some(true));
}

fn field_of(e: ScenarioError) -> String {
    match e {
        ScenarioError::Invalid { field, .. } | ScenarioError::Rejected { field, .. } => field,
        other => panic!("not a field error: {other}"),
    }
}

/// Bad orientation keys are typed errors naming the key.
#[test]
fn bad_orientation_keys_name_the_key() {
    let text = std::fs::read_to_string(pose_file()).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("rotation"))
        .unwrap()
        .to_string();
    let build = |t: &str| {
        let mut s = Scenario::from_toml(t)?;
        if let covariant_app::scenario::RobotSpec::Urdf { urdf, .. } = &mut s.robot {
            *urdf = pose_file().parent().unwrap().join(&*urdf);
        }
        run(&s).map(|_| ())
    };
    let cases = [
        (
            text.replace(&line, "rotation = { axis_angle = [1.0, 1.0, 0.0, 0.5] }"),
            "target.rotation.axis_angle",
        ),
        (
            text.replace(&line, "rotation = { quaternion = [1.0, 0.1, 0.0, 0.0] }"),
            "target.rotation.quaternion",
        ),
        (text.replace(&line, "axis = [0.0, 0.0, 2.0]"), "target.axis"),
        (
            text.replace(&line, "axis = [0.0, 0.0, 1.0]\ntool_axis = [0.5, 0.0, 0.0]"),
            "target.tool_axis",
        ),
        (
            text.replace(&line, &format!("{line}\naxis = [0.0, 0.0, 1.0]")),
            "target.rotation",
        ),
        (text.replace("k_r = 5.0\n", ""), "controller.k_r"),
        (text.replace("k_r = 5.0", "k_r = -1.0"), "controller.k_r"),
        (text.replace(&line, ""), "controller.k_r"),
    ];
    for (t, field) in cases {
        let e = build(&t).unwrap_err();
        let msg = e.to_string();
        assert_eq!(field_of(e), field, "{msg}");
    }
    // a unit quaternion is accepted and means the same rotation
    let s = Scenario::from_file(&pose_file()).unwrap();
    let Some(covariant_app::scenario::RotationSpec::AxisAngle([a, b, c, angle])) =
        s.target.rotation
    else {
        panic!("axis and angle");
    };
    let q = nalgebra::UnitQuaternion::from_axis_angle(
        &Unit::new_normalize(Vector3::new(a, b, c)),
        angle,
    );
    let quat = text.replace(
        &line,
        &format!(
            "rotation = {{ quaternion = [{:?}, {:?}, {:?}, {:?}] }}",
            q.w, q.i, q.j, q.k
        ),
    );
    assert!(build(&quat.replace("horizon = 8.0", "horizon = 0.01")).is_ok());
}

/// The equilibrium analysis of the pose scenario finds the critical set the trace form predicts:
/// besides the target pose (a minimum, `V = 0`), the rotations by π about every axis with the
/// tool point at `x_d` form 2-dimensional critical manifolds at `V = 4 k_r` of index 1 (the plain
/// trace form's degenerate maxima `−2 k_r n nᵀ` on SO(3), a projective plane, on each
/// inverse-kinematics branch), which the report marks spurious although the tool point is at
/// `x_d`.
#[test]
fn pose_analysis_finds_the_half_turn_manifold() {
    let mut s = Scenario::from_file(&pose_file()).unwrap();
    s.analysis.equilibria = true;
    s.analysis.grid = 12;
    s.simulation.horizon = 0.01;
    let report = run(&s).unwrap();
    let k_r = s.controller.k_r.unwrap();
    let minima: Vec<_> = report
        .equilibria
        .iter()
        .filter(|e| e.morse_index == 0 && !e.spurious)
        .collect();
    // the target pose (on some inverse-kinematics branch; other minima are spurious local ones)
    assert!(!minima.is_empty(), "{:?}", report.findings());
    let half_turns: Vec<_> = report
        .components
        .iter()
        .filter(|c| (c.value - 4.0 * k_r).abs() < 1e-6)
        .collect();
    // one manifold per inverse-kinematics branch of the half-turned poses that the search reached
    assert!(!half_turns.is_empty(), "{:?}", report.findings());
    for c in half_turns {
        assert_eq!((c.dimension, c.morse_index, c.spurious), (2, 1, true));
        // its members have the tool point at x_d and the orientation half a turn off
        for &m in &c.members {
            let e = &report.equilibria[m];
            let d: f64 = e
                .tool
                .iter()
                .zip(&s.target.x)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(d < 1e-6, "tool {:?}", e.tool);
        }
    }
    assert!(
        report
            .notes
            .iter()
            .any(|n| n.contains("orientation off target"))
    );
}

/// The shipped pointing scenario has no position target (`target.axis` alone, no `target.x`,
/// no `k1`): `V = k_r (1 − d · R e)`. The run ends with the tool's z axis along `d` (checked on
/// the library's frame of the final configuration), reports no position error, and writes the
/// orientation-error figure but no tool-error one. Its equilibria are LaSalle's set of the
/// pointing term: each has the axis aligned with `d` (not spurious) or anti-aligned (spurious),
/// unless `J_ω` loses rank there.
#[test]
fn pointing_alone_in_a_scenario_file() {
    let path = pose_file().parent().unwrap().join("pointing-spatial6.toml");
    let s = Scenario::from_file(&path).unwrap();
    assert!(s.target.x.is_empty() && s.controller.k1.is_none());
    let report = run(&s).unwrap();
    assert!(report.error.is_none(), "{:?}", report.error);
    assert_eq!(report.final_error, None);
    assert_eq!(report.settling_time, None);
    assert_eq!(report.energy_monotone, Some(true));
    let chain = chain_from_urdf_str(include_str!(
        "../../../../mechanics/tests/data/pinocchio/spatial6.urdf"
    ))
    .unwrap();
    let arm = Lagrangian::<6>::new(chain, Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let tool = Tool::<6, 3>::new(arm.chain(), 5, Vector3::new(0.0, 0.0, 0.05)).unwrap();
    let d = Vector3::new(0.0, 0.6, -0.8);
    let axis_error = |q: &[f64]| {
        let f = tool.frame(&arm, &SVector::from_column_slice(q)).unwrap();
        let a = f.rotation * Vector3::z();
        (a.cross(&d).norm().atan2(a.dot(&d)), f.angular_jacobian)
    };
    let (end, _) = axis_error(&report.final_q);
    assert!(end < 1e-5, "final axis error {end} rad");
    let reported = report.final_orientation_error.unwrap();
    assert!((reported - end).abs() < 1e-9, "{reported} vs {end}");
    assert!(axis_error(&s.initial.q).0 > 0.3);
    assert!(!report.equilibria.is_empty(), "{:?}", report.notes);
    for e in &report.equilibria {
        let (err, jw) = axis_error(&e.q);
        if err < 1e-6 {
            assert!(!e.spurious);
        } else if err > std::f64::consts::PI - 1e-6 {
            assert!(e.spurious);
        } else {
            let sv = jw.singular_values();
            assert!(sv.min() < 1e-6 * sv.max(), "axis error {err} at {:?}", e.q);
        }
    }
    assert!(report.notes.iter().any(|n| n.contains("pointing alone")));
    let dir = std::env::temp_dir().join(format!("covariant-pointing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let written = covariant_app::report::write_figures(&report, &dir).unwrap();
    let has = |suffix: &str| {
        written
            .iter()
            .any(|p| p.to_string_lossy().ends_with(suffix))
    };
    assert!(
        has("orientation-error") && !has("tool-error"),
        "{written:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    // k1 without a position target is a typed error naming the key
    let text = std::fs::read_to_string(&path).unwrap();
    let with_k1 = text.replace("k = 4.0", "k1 = 100.0\nk = 4.0");
    let e = Scenario::from_toml(&with_k1)
        .and_then(|mut s| {
            if let covariant_app::scenario::RobotSpec::Urdf { urdf, .. } = &mut s.robot {
                *urdf = path.parent().unwrap().join(&*urdf);
            }
            run(&s).map(|_| ())
        })
        .unwrap_err();
    assert_eq!(field_of(e), "controller.k1");
}

/// The full-pose run writes the orientation error against time (the README's figure).
#[test]
fn pose_spatial6_writes_the_orientation_error_figure() {
    let s = Scenario::from_file(&pose_file()).unwrap();
    let report = run(&s).unwrap();
    assert_eq!(
        report.trajectory.orientation_error.len(),
        report.trajectory.t.len()
    );
    assert!(report.trajectory.orientation_error[0] > 0.3);
    assert!(*report.trajectory.orientation_error.last().unwrap() < 1e-6);
    let dir = std::env::temp_dir().join(format!("covariant-pose-fig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let written = covariant_app::report::write_figures(&report, &dir).unwrap();
    let fig = written
        .iter()
        .find(|p| p.to_string_lossy().ends_with("orientation-error"))
        .expect("the orientation-error figure");
    assert!(fig.with_extension("png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
