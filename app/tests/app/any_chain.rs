//! `covariant simulate` on chains of any size: the sizes the app has no fixed-size path for run
//! through the run-time-sized plant, with the same library code. Truths: the closed loop's
//! energy decays (Theorem 3.2's Lyapunov function), the tool reaches its target, and the
//! constrained tool stays on its surface; the run-time result equals a direct library run.

use crate::fixture_io::{data_dir, json, vec1};
use covariant_control::{DynTool, DynToolRegulator, SimOptions, simulate};
use covariant_mechanics::DynamicLagrangian;
use covariant_mechanics::urdf::UrdfModel;
use nalgebra::{DVector, Vector3};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A generated serial chain of `n` joints, every third one prismatic (the others revolute),
/// with cycling axes and joint limits.
pub fn mixed_chain_urdf(n: usize) -> String {
    let axes = ["0 0 1", "0 1 0", "1 0 0"];
    let mut s =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"mixed\">\n<link name=\"link0\"/>\n");
    for i in 1..=n {
        let kind = if i % 3 == 2 { "prismatic" } else { "revolute" };
        s += &format!(
            "<joint name=\"j{i}\" type=\"{kind}\"><parent link=\"link{}\"/><child link=\"link{i}\"/>\
             <origin xyz=\"0 0.02 0.05\" rpy=\"0.1 0 0.2\"/><axis xyz=\"{}\"/>\
             <limit lower=\"-3\" upper=\"3\" effort=\"1\" velocity=\"1\"/></joint>\n\
             <link name=\"link{i}\"><inertial><origin xyz=\"0 0 0.02\"/><mass value=\"{}\"/>\
             <inertia ixx=\"0.002\" iyy=\"0.0025\" izz=\"0.0015\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>\n",
            i - 1,
            axes[i % 3],
            0.3 + 0.01 * i as f64
        );
    }
    s + "</robot>\n"
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("covariant-any-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `covariant simulate` on a scenario text and returns its summary row.
fn simulate_file(dir: &Path, scenario: &str) -> Value {
    simulate_printed(dir, scenario).0
}

/// Runs `covariant simulate` on a scenario text and returns its summary row and what it
/// printed.
fn simulate_printed(dir: &Path, scenario: &str) -> (Value, String) {
    let file = dir.join("scenario.toml");
    std::fs::write(&file, scenario).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_covariant"))
        .args([
            "simulate",
            file.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ])
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
            .unwrap();
    (
        summary[0].clone(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

fn list(x: &[f64]) -> String {
    format!(
        "[{}]",
        x.iter()
            .map(|v| format!("{v:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

#[test]
fn a_twelve_link_planar_arm_runs_a_regulator_and_a_constrained_regulator() {
    let n = 12;
    let dir = scratch("planar12");
    // a bent start (relative angles) and the horizontal line through its tool point
    let q0: Vec<f64> = (0..n).map(|i| if i == 0 { 0.6 } else { -0.08 }).collect();
    let chain = covariant_mechanics::sample_models::planar_rods(&[0.5; 12], &[0.1; 12]).unwrap();
    let plant = DynamicLagrangian::new(chain.clone(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let tool = DynTool::<2>::end_of_planar_arm(&chain).unwrap();
    let x0 = tool
        .position(&plant, &DVector::from_vec(q0.clone()))
        .unwrap();
    let common = |controller: &str, target: &[f64], extra: &str| {
        format!(
            "name = \"planar12\"\n[robot]\nkind = \"planar\"\nmasses = {m}\nlengths = {l}\n\
             [controller]\nkind = \"{controller}\"\nk1 = 100.0\nk = 10.0\n[target]\nx = {t}\n\
             {extra}[initial]\nq = {q}\nangles = \"relative\"\n[simulation]\nhorizon = 10.0\n",
            m = list(&[0.5; 12]),
            l = list(&[0.1; 12]),
            t = list(target),
            q = list(&q0),
        )
    };
    let free = simulate_file(&dir, &common("regulator", &[0.6, 0.5], ""));
    assert!(free["error"].is_null(), "{free}");
    assert!(free["final_error"].as_f64().unwrap() < 1e-3, "{free}");
    assert_eq!(free["energy_monotone"], Value::Bool(true));
    assert_eq!(free["final_q"].as_array().unwrap().len(), n);
    // the equilibrium analysis runs at this size too (the same library code as a fixed size),
    // within its budget: its minima at the target are samples of the 10-dimensional
    // self-motion manifold
    let equilibria = free["equilibria"].as_array().unwrap();
    assert!(
        equilibria
            .iter()
            .any(|e| e["spurious"] == Value::Bool(false)),
        "{free}"
    );
    assert!(
        free["components"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c["dimension"] == 10 && c["spurious"] == Value::Bool(false)),
        "{free}"
    );
    let notes = free["notes"].as_array().unwrap();
    assert!(
        !notes
            .iter()
            .any(|n| n.as_str().unwrap().contains("skipped")),
        "{free}"
    );
    let line = format!(
        "[surface]\nkind = \"line\"\nnormal = [0.0, 1.0]\noffset = {:?}\n",
        x0[1]
    );
    let on_line = simulate_file(&dir, &common("constrained", &[x0[0] - 0.2, x0[1]], &line));
    assert!(on_line["error"].is_null(), "{on_line}");
    assert!(
        on_line["max_constraint_drift"].as_f64().unwrap() < 1e-6,
        "{on_line}"
    );
    assert!(on_line["final_error"].as_f64().unwrap() < 1e-3, "{on_line}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_32_joint_chain_with_prismatic_joints_runs_both_regulators() {
    let n = 32;
    let dir = scratch("mixed32");
    let urdf_text = mixed_chain_urdf(n);
    let urdf = dir.join("mixed32.urdf");
    std::fs::write(&urdf, &urdf_text).unwrap();
    // the tool's start and a target nearby, from the library
    let model = UrdfModel::from_urdf_str(&urdf_text).unwrap();
    let tool = DynTool::<3>::at_frame(&model, &format!("link{n}"), Vector3::zeros()).unwrap();
    let plant = DynamicLagrangian::new(model.chain.clone(), Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let q0 = DVector::<f64>::from_fn(n, |i, _| 0.1 * ((i % 4) as f64 - 1.5));
    let x0 = tool.position(&plant, &q0).unwrap();
    let target = x0 + Vector3::new(0.05, 0.04, 0.0);
    let scenario = |controller: &str, extra: &str| {
        format!(
            "name = \"mixed32\"\n[robot]\nkind = \"urdf\"\nurdf = {u:?}\ntool_link = \"link{n}\"\n\
             [controller]\nkind = \"{controller}\"\nk1 = 100.0\nk = 10.0\n[target]\nx = {t}\n\
             {extra}[initial]\nq = {q}\n[simulation]\nhorizon = 4.0\n\
             [analysis]\ngrid = 4\nbudget_seconds = 600.0\nbudget_evaluations = 30000\n",
            u = urdf.to_str().unwrap(),
            t = list(target.as_slice()),
            q = list(q0.as_slice()),
        )
    };
    let (free, printed) = simulate_printed(&dir, &scenario("regulator", ""));
    assert!(free["error"].is_null(), "{free}");
    assert_eq!(free["energy_monotone"], Value::Bool(true));
    // `covariant simulate` prints the analysis (what it searched and the equilibria found)
    // where it used to print that the analysis failed on a prismatic joint
    assert!(!printed.contains("analysis failed"), "{printed}");
    assert!(
        printed.contains("mixed32: equilibrium analysis of this 32-joint chain"),
        "{printed}"
    );
    assert!(
        printed.contains("mixed32: ") && printed.contains(" equilibria ("),
        "{printed}"
    );
    // the same run through the library directly: the command line is the library
    let reg = DynToolRegulator::new(tool, target, 100.0, 10.0).unwrap();
    let sim = simulate(
        &plant,
        &reg,
        &q0,
        &DVector::zeros(n),
        4.0,
        &SimOptions::default(),
    )
    .unwrap();
    // (the scenario's tolerances are set field by field, atol = rtol · 1e-2, so the adaptive
    // steps agree to round-off, not bit for bit)
    let final_q: Vec<f64> = free["final_q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (a, b) in final_q.iter().zip(sim.last().q.iter()) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
    assert!((free["final_error"].as_f64().unwrap() - sim.final_error()).abs() < 1e-9);
    assert!(sim.final_error() < 0.05 * (target - x0).norm());
    // held on the horizontal plane through the start
    let plane = format!(
        "[surface]\nkind = \"plane\"\nnormal = [0.0, 0.0, 1.0]\noffset = {:?}\n",
        x0[2]
    );
    let held = simulate_file(&dir, &scenario("constrained", &plane));
    assert!(held["error"].is_null(), "{held}");
    assert!(
        held["max_constraint_drift"].as_f64().unwrap() < 1e-6,
        "{held}"
    );
    assert!(
        held["final_error"].as_f64().unwrap() < 0.05 * (target - x0).norm(),
        "{held}"
    );
    // the equilibrium analysis ran on T^21 × [−3, 3]^11 (the URDF's limits of the 11 slides)
    // for both runs, within the scenario's budget, and says what it searched
    for (run, what) in [
        (&free, "critical points of V"),
        (&held, "critical points of V on N"),
    ] {
        let notes: Vec<&str> = run["notes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap())
            .collect();
        assert!(
            !notes.iter().any(|n| n.contains("failed")),
            "{what}: {notes:?}"
        );
        assert!(
            notes.iter().any(|n| n.contains("32-joint chain")
                && n.contains("T^21 × [-3, 3]^11 (limits)")
                && n.contains("of 16 starts tried")),
            "{what}: {notes:?}"
        );
        let equilibria = run["equilibria"].as_array().unwrap();
        assert!(!equilibria.is_empty(), "{what}: {run}");
        for e in equilibria {
            // each one's tool position is the tool's at its configuration, and it is spurious
            // exactly when the tool is off the target
            let q: Vec<f64> = e["q"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let x = tool
                .position(&plant, &DVector::from_vec(q.clone()))
                .unwrap();
            let reported: Vec<f64> = e["tool"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            assert!(
                (x - Vector3::from_column_slice(&reported)).norm() < 1e-9,
                "{e}"
            );
            assert_eq!(
                e["spurious"],
                Value::Bool((x - target).norm() > 1e-6),
                "{e}"
            );
            // the slides (every third joint from the second) are the only coordinates that can
            // be outside the searched range, and it says which
            for i in e["outside_range"].as_array().unwrap() {
                let i = i.as_u64().unwrap() as usize;
                assert!(i % 3 == 1 && q[i].abs() > 3.0, "{e}");
            }
        }
    }
    // the regulator's target is reached: one of its equilibria is at x_d
    assert!(
        free["equilibria"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e["spurious"] == Value::Bool(false)),
        "{free}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `covariant simulate` on every Pinocchio fixture chain (2 to 200 joints, one with a prismatic
/// joint), a regulator and a constrained regulator each, through the run-time path above seven
/// joints. Truths: Theorem 3.2's energy decays along the run, the tool closes most of its
/// distance to the target, and the constrained tool stays on its plane (Theorem 3.4).
#[test]
fn simulate_runs_both_regulators_on_every_fixture_chain() {
    for name in [
        "planar2",
        "spatial4p",
        "spatial6",
        "spatial20",
        "spatial50",
        "spatial100",
        "spatial200",
    ] {
        // the fixture's tool point: a frame and an offset in it
        let params = json(&format!("{name}.params.json"));
        let tip = params["tip"]["parent"].as_str().unwrap().to_string();
        let xyz = vec1(&params["tip"]["xyz"]);
        let urdf = data_dir().join(format!("{name}.urdf"));
        let model = UrdfModel::from_urdf_file(&urdf).unwrap();
        let n = model.chain.dof();
        let tool = DynTool::<3>::at_frame(&model, &tip, Vector3::from_column_slice(&xyz)).unwrap();
        let plant =
            DynamicLagrangian::new(model.chain.clone(), Vector3::new(0.0, 0.0, -9.81)).unwrap();
        // bent at every joint, away from the stretched-out singular set
        let q0 = DVector::<f64>::from_fn(n, |i, _| 0.3 + 0.4 * (i % 3) as f64);
        let x0 = tool.position(&plant, &q0).unwrap();
        // along x: in the plane of the planar arm, and on the constraint plane below
        let offset = Vector3::new(0.03, 0.0, 0.0);
        let target = x0 + offset;
        let dir = scratch(name);
        let scenario = |controller: &str, extra: &str| {
            format!(
                "name = \"{name}\"\n[robot]\nkind = \"urdf\"\nurdf = {u:?}\ntool_link = \"{tip}\"\n\
                 tool_offset = {o}\n\
                 [controller]\nkind = \"{controller}\"\nk1 = 100.0\nk = 10.0\n[target]\nx = {t}\n\
                 {extra}[initial]\nq = {q}\n[simulation]\nhorizon = 2.0\n\
                 [analysis]\nbudget_evaluations = 2000\n",
                u = urdf.to_str().unwrap(),
                t = list(target.as_slice()),
                q = list(q0.as_slice()),
                o = list(&xyz),
            )
        };
        let free = simulate_file(&dir, &scenario("regulator", ""));
        assert!(free["error"].is_null(), "{name}: {free}");
        assert_eq!(free["energy_monotone"], Value::Bool(true), "{name}: {free}");
        assert!(
            free["final_error"].as_f64().unwrap() < 0.5 * offset.norm(),
            "{name}: {free}"
        );
        // the vertical plane `y = y₀` through the start (for the planar arm, in the x-y plane,
        // a horizontal line)
        let plane = format!(
            "[surface]\nkind = \"plane\"\nnormal = [0.0, 1.0, 0.0]\noffset = {:?}\n",
            x0[1]
        );
        let held = simulate_file(&dir, &scenario("constrained", &plane));
        assert!(held["error"].is_null(), "{name}: {held}");
        assert!(
            held["max_constraint_drift"].as_f64().unwrap() < 1e-6,
            "{name}: {held}"
        );
        assert!(
            held["final_error"].as_f64().unwrap() < 0.5 * offset.norm(),
            "{name}: {held}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
