//! Scenario files and `summary.json` against the control layer's own results.

mod contact;
mod format;
mod integrators;
mod pose;
mod real;
mod summary;

use covariant_app::input::Budget;
use covariant_app::scenario::{PAPER_SCENARIOS, Scenario, ScenarioError, basins, run};
use covariant_control::{SimOptions, Tool, ToolRegulator, simulate};
use covariant_mechanics::Lagrangian;
use covariant_mechanics::sample_models::paper_arm;
use nalgebra::{Vector2, Vector3};

fn paper(name: &str) -> Scenario {
    let (_, text) = PAPER_SCENARIOS
        .iter()
        .find(|(f, _)| f.starts_with(name))
        .expect("shipped scenario");
    Scenario::from_toml(text).unwrap()
}

/// The shipped files on disk are the ones `reproduce` embeds.
#[test]
fn shipped_scenarios_are_the_embedded_ones() {
    for (file, text) in PAPER_SCENARIOS {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(file);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text, "{file}");
        assert_eq!(
            Scenario::from_file(&path).unwrap(),
            Scenario::from_toml(text).unwrap()
        );
    }
}

/// Simulation 1's summary row equals a direct run of the control layer with the same setup.
#[test]
fn summary_of_simulation_1_matches_the_control_layer() {
    let report = run(&paper("simulation-1")).unwrap();
    let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let reg = ToolRegulator::new(
        Tool::end_of_planar_arm(&paper_arm()).unwrap(),
        Vector2::new(0.0, 0.6),
        200.0,
        30.0,
    )
    .unwrap();
    let sim = simulate(
        &arm,
        &reg,
        &Vector2::zeros(),
        &Vector2::zeros(),
        10.0,
        &SimOptions::default(),
    )
    .unwrap();
    let json = report.summary_json();
    assert_eq!(json["name"], "simulation-1");
    assert_eq!(json["x_d"], serde_json::json!([0.0, 0.6]));
    assert_eq!(json["final_error"].as_f64().unwrap(), sim.final_error());
    assert_eq!(json["settling_time"].as_f64(), sim.settling_time(1e-3));
    assert!(json["max_constraint_drift"].is_null());
    assert_eq!(
        json["energy_monotone"].as_bool(),
        Some(sim.energy_monotone())
    );
    // final_q is reported in the paper's absolute angles, wrapped
    let q = sim.last().q;
    let theta = [q[0], q[0] + q[1]].map(covariant_geom::chart::wrap_angle);
    let final_q: Vec<f64> = json["final_q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(final_q, theta);
    let tool: Vec<f64> = json["final_tool"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(tool, sim.last().tool.as_slice());
    assert!(json["error"].is_null());
}

/// Simulation 2 as printed never leaves its start (a spurious equilibrium): the tool stays at
/// (1, 0), 1.6 m from the target, and never settles.
#[test]
fn summary_of_simulation_2_reports_no_motion() {
    let report = run(&paper("simulation-2")).unwrap();
    assert!((report.final_error.unwrap() - 1.6).abs() < 1e-9);
    assert!(report.settling_time.is_none());
    assert!(report.final_q.iter().all(|x| x.abs() < 1e-9));
}

/// The constrained example as printed is a row with its error message; the consistent one runs.
#[test]
fn constrained_rows() {
    let printed = run(&paper("constrained-as-printed")).unwrap();
    let msg = printed.error.as_deref().unwrap();
    assert!(msg.contains("off the constraint surface"), "{msg}");
    assert!(
        printed
            .notes
            .iter()
            .any(|n| n.contains("not on the surface"))
    );
    assert!(printed.summary_json()["final_error"].is_null());
    let consistent = run(&paper("constrained-consistent")).unwrap();
    assert!(consistent.error.is_none());
    assert!(consistent.max_constraint_drift.unwrap() < 1e-7);
    assert!(consistent.final_error.unwrap() < 1e-3);
}

/// Both elbow branches of the Lyapunov variant end on their branch.
#[test]
fn lyapunov_rows_reach_their_branches() {
    for (name, sign) in [("lyapunov-elbow-up", 1.0), ("lyapunov-elbow-down", -1.0)] {
        let r = run(&paper(name)).unwrap();
        assert!(r.final_error.unwrap() < 1e-6, "{name}");
        let relative = covariant_geom::chart::wrap_angle(r.final_q[1] - r.final_q[0]);
        assert!(
            relative * sign > 0.0,
            "{name}: theta2 - theta1 = {relative}"
        );
    }
}

/// Malformed or inconsistent files get an error naming the field.
#[test]
fn errors_name_the_field() {
    let good = PAPER_SCENARIOS[0].1;
    let cases: [(&str, &str, &str); 6] = [
        ("k1 = 200.0", "k1 = -1.0", "controller.k1"),
        ("x = [0.0, 0.6]", "x = [0.0, 0.6, 1.0]", "target.x"),
        ("kind = \"regulator\"", "kind = \"pid\"", "kind"),
        ("horizon = 10.0", "horizon = 10.0\nbogus = 1", "bogus"),
        (
            "integrator = \"dopri5\"",
            "integrator = \"euler\"",
            "simulation.integrator",
        ),
        ("lengths = [0.5, 0.5]", "lengths = [0.5]", "robot.lengths"),
    ];
    for (from, to, field) in cases {
        let text = good.replace(from, to);
        assert_ne!(text, good);
        let err = Scenario::from_toml(&text)
            .and_then(|s| run(&s))
            .unwrap_err();
        assert!(err.to_string().contains(field), "{to}: {err}");
        if field.contains('.') && !matches!(err, ScenarioError::Parse { .. }) {
            assert!(
                matches!(
                    err,
                    ScenarioError::Invalid { .. } | ScenarioError::Rejected { .. }
                ),
                "{err:?}"
            );
        }
    }
}

/// A small basin map of Simulation 1's target. The closed loop is symmetric under the mirror
/// x ↦ −x of the workspace (x_d is on the y-axis, gravity is compensated), which acts on the
/// torus as θ ↦ π − θ and swaps the elbow branches; the grid is mapped onto itself, so the map
/// must be mirror-symmetric with the branches exchanged.
#[test]
fn small_basin_map_is_mirror_symmetric() {
    use covariant_app::scenario::Outcome;
    let n = 8;
    let map = basins(&paper("simulation-1"), n, Some(1e-7), Budget::DEFAULT).unwrap();
    assert_eq!(map.counts.iter().sum::<usize>(), n * n);
    assert!(map.counts[0] > 0 && map.counts[1] > 0);
    let swap = |o: Outcome| match o {
        Outcome::ElbowUp => Outcome::ElbowDown,
        Outcome::ElbowDown => Outcome::ElbowUp,
        other => other,
    };
    // θ = −π + 2π (k + ½) / n  ↦  π − θ ≡ −π + 2π (m + ½) / n  with  m = (n/2 − 1 − k) mod n
    let mirror = |k: usize| (n / 2 + n - 1 - k) % n;
    for i in 0..n {
        for j in 0..n {
            assert_eq!(
                map.outcomes[i][j],
                swap(map.outcomes[mirror(i)][mirror(j)]),
                "cell ({i}, {j})"
            );
        }
    }
    let json = map.json("simulation-1");
    assert_eq!(json["grid"], n);
    assert_eq!(
        json["rows_theta2_columns_theta1"].as_array().unwrap().len(),
        n
    );
}

/// The basin map's fast path (the closed loop built once, only final states kept) agrees cell
/// by cell with full runs of the scenario from the same starts through the report path.
#[test]
fn basin_cells_agree_with_full_runs() {
    use covariant_app::scenario::{AngleKind, InitialSpec, Outcome};
    let n = 4;
    let s = paper("simulation-1");
    let map = basins(&s, n, Some(1e-7), Budget::DEFAULT).unwrap();
    for i in 0..n {
        for j in 0..n {
            let mut cell = s.clone();
            cell.analysis.equilibria = false;
            cell.simulation.sample_dt = cell.simulation.horizon;
            cell.simulation.rtol = 1e-7;
            cell.simulation.atol = None;
            cell.initial = InitialSpec {
                q: map.start(i, j).to_vec(),
                v: None,
                angles: Some(AngleKind::Absolute),
            };
            let r = run(&cell).unwrap();
            let q = r.trajectory.q.last().unwrap();
            let v = r.trajectory.v.last().unwrap();
            let want = Outcome::classify(
                [q[0], q[1]],
                [v[0], v[1]],
                r.final_error.unwrap(),
                s.simulation.settle_tol,
            );
            assert_eq!(map.outcomes[i][j], want, "cell ({i}, {j})");
        }
    }
}

/// A URDF scenario's tool at a link merged by a fixed joint (`tip` of spatial6) starts where
/// Pinocchio puts that frame: the scenario and the command line share one tool-frame lookup.
#[test]
fn urdf_scenario_tool_at_a_merged_frame_matches_pinocchio() {
    use crate::fixture_io::{data_dir, json, rel_err, vec1};
    let data = json("spatial6.json");
    let params = json("spatial6.params.json");
    let state = &data["states"][1];
    let q = vec1(&state["q"]);
    let xyz = vec1(&params["tip"]["xyz"]);
    let text = format!(
        "name = \"spatial6-tip\"\n[robot]\nkind = \"urdf\"\nurdf = {:?}\ntool_link = \"link6\"\n\
         tool_offset = {xyz:?}\n[controller]\nkind = \"regulator\"\nk1 = 10.0\nk = 5.0\n\
         [target]\nx = [0.3, 0.2, 0.5]\n[initial]\nq = {q:?}\nv = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n\
         [simulation]\nhorizon = 0.01\n[analysis]\nequilibria = false\n",
        data_dir().join("spatial6.urdf")
    );
    let report = run(&Scenario::from_toml(&text).unwrap()).unwrap();
    let tip = &report.trajectory.tool[0];
    assert!(rel_err(tip, &vec1(&state["tip_pos"])) < 1e-9, "{tip:?}");
    // the same point named by the merged `tip` link, zero offset
    let merged = text
        .replace("tool_link = \"link6\"", "tool_link = \"tip\"")
        .replace(&format!("tool_offset = {xyz:?}\n"), "");
    let report = run(&Scenario::from_toml(&merged).unwrap()).unwrap();
    assert!(rel_err(&report.trajectory.tool[0], &vec1(&state["tip_pos"])) < 1e-9);
    // an unknown link is an error naming the field and listing the URDF's links
    let bad = merged.replace("tool_link = \"tip\"", "tool_link = \"gripper\"");
    let err = run(&Scenario::from_toml(&bad).unwrap()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("robot.tool_link") && msg.contains("link6"),
        "{msg}"
    );
}
/// The redundant three-link arm on a circle: the printed findings are a summary (at most a few
/// example points per line), while `summary.json` keeps every equilibrium and every point.
#[test]
fn findings_of_the_redundant_arm_are_a_summary() {
    use covariant_app::scenario::summary::EXAMPLES;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/scenarios")
        .join("three-link-circle.toml");
    let mut s = Scenario::from_file(&path).unwrap();
    s.simulation.horizon = 1.0;
    let report = run(&s).unwrap();
    assert!(report.error.is_none());
    // numeric tuples "(-0.9, …" or "(1.2, …" in a line
    let tuples = |line: &str| {
        line.as_bytes()
            .windows(2)
            .filter(|w| w[0] == b'(' && (w[1] == b'-' || w[1].is_ascii_digit()))
            .count()
    };
    let findings = report.findings();
    assert!(!findings.is_empty());
    for line in &findings {
        assert!(
            tuples(line) <= 2 * EXAMPLES,
            "{} tuples: {line}",
            tuples(line)
        );
    }
    let json = report.summary_json();
    let listed = json["equilibria"].as_array().unwrap().len();
    assert_eq!(listed, report.equilibria.len());
    assert!(listed > EXAMPLES, "{listed}");
    let counted: u64 = json["equilibrium_counts"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(counted as usize, listed);
    let points: usize = json["hypotheses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h["points"].as_array().unwrap().len())
        .sum();
    assert!(points > EXAMPLES, "{points}");
}

/// A target outside the workspace is reported as such, with its distance, before the run (a
/// note and `target_distance`) and after it (the final error against that distance). For the
/// paper's arm (reach l₁ + l₂ = 1) and x_d = (2, 0) the distance is exactly 1, and the regulated
/// arm stretches towards the target, ending (almost) at the closest point (1, 0).
#[test]
fn an_unreachable_target_is_reported_with_its_distance() {
    let mut s = paper("simulation-1");
    s.target.x = vec![2.0, 0.0];
    s.analysis.equilibria = false;
    let r = run(&s).unwrap();
    let d = r
        .target_distance
        .expect("reported as outside the workspace");
    assert!((d - 1.0).abs() < 1e-9, "distance {d}");
    let e = r.final_error.unwrap();
    assert!(e >= d - 1e-12 && e < d + 1e-3, "final error {e}");
    assert!(
        r.notes.iter().any(|n| n.contains("outside the workspace")),
        "{:?}",
        r.notes
    );
    assert!(
        r.notes.iter().any(|n| n.contains("unreachable target")),
        "{:?}",
        r.notes
    );
    assert_eq!(r.summary_json()["target_distance"], serde_json::json!(d));
    // a reachable target has none
    let r = run(&Scenario {
        analysis: s.analysis.clone(),
        ..paper("simulation-1")
    })
    .unwrap();
    assert!(r.target_distance.is_none());
}
