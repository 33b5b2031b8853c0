//! The `[real]` table: parsed with its defaults, the empty table equal to the ideal loop, the
//! keys reaching the library (saturation, damping, the rate), the energy balance closing
//! through the report, and bad values named.

use super::paper;
use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_app::scenario::{
    RealSpec, RunOptions, RunOutcome, Scenario, ScenarioError, run, run_with,
};
use covariant_app::sweep::{Shard, Sweep};

fn short(mut s: Scenario, real: Option<RealSpec>) -> Scenario {
    s.analysis.equilibria = false;
    s.simulation.horizon = 2.0;
    s.simulation.sample_dt = 0.05;
    s.real = real;
    s
}

#[test]
fn the_real_table_parses_with_its_defaults() {
    let text = r#"
name = "r"
[robot]
kind = "planar"
masses = [1.0, 1.0]
lengths = [0.5, 0.5]
[controller]
kind = "regulator"
k1 = 200.0
k = 30.0
[target]
x = [0.0, 0.6]
[initial]
q = [0.0, 0.0]
[real]
rate = 100.0
effort = [5.0, 5.0]
model_mass = 1.2
"#;
    let s = Scenario::from_toml(text).unwrap();
    let r = s.real.unwrap();
    assert_eq!(r.rate, Some(100.0));
    assert_eq!(r.effort, Some(vec![5.0, 5.0]));
    assert_eq!(r.model_mass, 1.2);
    assert_eq!(
        RealSpec {
            rate: None,
            effort: None,
            model_mass: 1.0,
            ..r
        },
        RealSpec::default()
    );
    let bad = text.replace("model_mass = 1.2", "mass_error = 1.2");
    assert!(matches!(
        Scenario::from_toml(&bad),
        Err(ScenarioError::Parse { .. })
    ));
    assert!(paper("simulation-1").real.is_none());
}

#[test]
fn an_empty_real_table_is_the_ideal_loop() {
    let ideal = run(&short(paper("simulation-1"), None)).unwrap();
    let real = run(&short(paper("simulation-1"), Some(RealSpec::default()))).unwrap();
    assert!(ideal.real.is_none() && ideal.summary_json()["real"].is_null());
    let r = real.real.as_ref().unwrap();
    assert_eq!(r.saturated_fraction, 0.0);
    assert_eq!(r.control_samples, 0);
    assert_relative_eq!(
        real.final_error.unwrap(),
        ideal.final_error.unwrap(),
        max_relative = 1e-6
    );
    assert_eq!(real.trajectory.t, ideal.trajectory.t);
    let json = real.summary_json();
    assert_eq!(json["real"]["saturated_fraction"], serde_json::json!(0.0));
    assert!(
        json["real"]["limit_crossings"]
            .as_array()
            .unwrap()
            .is_empty()
    );
}

#[test]
fn real_keys_reach_the_library_and_the_energy_balance_closes() {
    // a free swing with damping: every actuator limited to zero, so the energy drop is the work
    // dissipated and the actuators do none
    let free = RealSpec {
        effort: Some(vec![0.0, 0.0]),
        damping: Some(vec![0.1, 0.05]),
        rate: Some(100.0),
        ..RealSpec::default()
    };
    let mut s = short(paper("simulation-1"), Some(free));
    s.initial.q = vec![1.0, 0.5];
    let r = run(&s).unwrap();
    assert!(r.error.is_none(), "{:?}", r.error);
    let real = r.real.as_ref().unwrap();
    assert_eq!(real.actuator_work, 0.0);
    assert!(real.dissipated_energy > 0.05);
    assert_abs_diff_eq!(
        real.energy_residual,
        0.0,
        epsilon = 1e-7 * real.dissipated_energy
    );
    assert_relative_eq!(real.saturated_fraction, 1.0, max_relative = 1e-12);
    assert_eq!(real.control_samples, 200);
    assert!(r.findings().iter().any(|f| f.contains("real loop")));
    // the paper's Simulation 1 at 200 Hz with 15 and 8 N m actuators (gravity needs up to 9.8
    // and 2.5) still converges, saturating on the way
    let limited = RealSpec {
        rate: Some(200.0),
        effort: Some(vec![15.0, 8.0]),
        ..RealSpec::default()
    };
    let mut s = short(paper("simulation-1"), Some(limited));
    s.simulation.horizon = 6.0;
    let r = run(&s).unwrap();
    let real = r.real.as_ref().unwrap();
    assert!(
        real.saturated_fraction > 0.0 && real.saturated_fraction < 0.5,
        "{real:?}"
    );
    assert!(r.final_error.unwrap() < 1e-3);
    assert_abs_diff_eq!(
        real.energy_residual,
        0.0,
        epsilon = 1e-7 * real.actuator_work.abs()
    );
}

#[test]
fn bad_real_values_are_named() {
    let s = short(
        paper("simulation-1"),
        Some(RealSpec {
            damping: Some(vec![0.1]),
            ..RealSpec::default()
        }),
    );
    match run(&s) {
        Err(ScenarioError::Invalid { field, .. }) => assert_eq!(field, "real.damping"),
        other => panic!("expected an invalid field, got {other:?}"),
    }
    let s = short(
        paper("simulation-1"),
        Some(RealSpec {
            friction: Some(vec![0.1, -0.2]),
            ..RealSpec::default()
        }),
    );
    assert!(
        matches!(run(&s), Err(ScenarioError::Invalid { field, .. }) if field == "real.friction[1]")
    );
    let s = short(
        paper("simulation-1"),
        Some(RealSpec {
            model_mass: 0.0,
            ..RealSpec::default()
        }),
    );
    assert!(
        matches!(run(&s), Err(ScenarioError::Invalid { field, .. }) if field == "real.model_mass")
    );
    for (spec, field) in [
        (
            RealSpec {
                max_speed: 0.0,
                ..RealSpec::default()
            },
            "real.max_speed",
        ),
        (
            RealSpec {
                max_speed: f64::NAN,
                ..RealSpec::default()
            },
            "real.max_speed",
        ),
        (
            RealSpec {
                max_steps: 0,
                ..RealSpec::default()
            },
            "real.max_steps",
        ),
    ] {
        match run(&short(paper("simulation-1"), Some(spec))) {
            Err(ScenarioError::Invalid { field: f, .. }) => assert_eq!(f, field),
            other => panic!("expected {field} invalid, got {other:?}"),
        }
    }
    // a bad rate is refused before the run (it was the run's error, found halfway), naming it
    let s = short(
        paper("simulation-1"),
        Some(RealSpec {
            rate: Some(-5.0),
            ..RealSpec::default()
        }),
    );
    match run(&s) {
        Err(ScenarioError::Invalid { field, .. }) => assert_eq!(field, "real.rate"),
        other => panic!("expected real.rate invalid, got {other:?}"),
    }
}

/// A sweep's summary run of a real loop reports what the full run does (final error,
/// settling time, the real loop's books), and its `saturated_fraction` column is the real
/// loop's: `None` for the ideal loop and for unlimited actuators.
#[test]
fn the_summary_run_and_the_sweep_row_carry_the_saturated_fraction() {
    let limited = RealSpec {
        rate: Some(200.0),
        effort: Some(vec![15.0, 8.0]),
        model_mass: 1.1,
        ..RealSpec::default()
    };
    let mut s = short(paper("simulation-1"), Some(limited));
    s.simulation.horizon = 6.0;
    let full = run(&s).unwrap();
    let summary = run_with(&s, RunOptions::SUMMARY).unwrap();
    assert_eq!(summary.final_error, full.final_error);
    assert_eq!(summary.settling_time, full.settling_time);
    assert_eq!(summary.real, full.real);
    assert!(full.energy_monotone.is_some());
    assert_eq!(summary.energy_monotone, None);
    let f = summary.saturated_fraction().unwrap();
    assert_eq!(f, full.real.as_ref().unwrap().saturated_fraction);
    assert!(f > 0.0 && f < 0.5);
    // the model's 10 % extra mass over-compensates gravity: at rest off the target
    let tol = s.simulation.settle_tol;
    assert_eq!(summary.outcome(tol), full.outcome(tol));
    assert_eq!(summary.outcome(tol), RunOutcome::Spurious);
    // unlimited actuators and the ideal loop: no column value
    let unlimited = short(paper("simulation-1"), Some(RealSpec::default()));
    assert_eq!(
        run_with(&unlimited, RunOptions::SUMMARY)
            .unwrap()
            .saturated_fraction(),
        None
    );
    // through a sweep: the rows of efforts 15 (saturating) and 1000 (joint 1 never reaches
    // it; joint 2 still saturates at 8 N m)
    let (_, paper_text) = covariant_app::scenario::PAPER_SCENARIOS[0];
    let text = format!(
        "{paper_text}\n[real]\nrate = 200.0\neffort = [15.0, 8.0]\n[sweep]\n\"real.effort[0]\" = [15.0, 1000.0]\n\"simulation.horizon\" = [6.0]\n"
    );
    let sweep = Sweep::from_toml(&text, None).unwrap();
    let rows = sweep.run_shard(Shard::ALL, false);
    assert_eq!(rows.len(), 2);
    for row in &rows {
        let full = run(&sweep.scenario(row.index).unwrap()).unwrap();
        let want = full.real.unwrap().saturated_fraction;
        assert_eq!(row.saturated_fraction, Some(want));
        assert!(want > 0.0);
    }
    assert!(rows[0].saturated_fraction > rows[1].saturated_fraction);
}

/// `[real]` on a chain sized at run time (a planar arm of 5 links) is a typed error naming
/// `real`: the real loop is written for sizes fixed at compile time.
#[test]
fn a_real_loop_on_a_chain_sized_at_run_time_is_a_typed_error() {
    let mut s = short(paper("simulation-1"), Some(RealSpec::default()));
    s.robot = covariant_app::scenario::RobotSpec::Planar {
        masses: vec![0.2; 5],
        lengths: vec![0.2; 5],
        gravity: [0.0, -9.81, 0.0],
    };
    s.initial.q = vec![0.1; 5];
    s.initial.v = Some(vec![0.0; 5]);
    match run(&s) {
        Err(ScenarioError::Invalid { field, reason }) => {
            assert_eq!(field, "real");
            assert!(reason.contains("5 joints"), "{reason}");
        }
        other => panic!("expected an invalid real table, got {other:?}"),
    }
}

/// Simulation 1 sampled at 5 Hz is unstable: the held damping torque `−k M v_k` alone maps the
/// velocity to `(1 − k T) v_k` over a period `T`, and `k T = 6 > 2`. The run stops as diverged
/// when a joint's speed reaches `real.max_speed` (default 10³ rad/s), within a second of
/// simulated time, and says so in the report, `summary.json` and the sweep row; a step budget
/// (`real.max_steps`) stops a run too.
#[test]
fn an_unstable_sampled_loop_stops_as_diverged_within_a_small_budget() {
    let mut s = short(
        paper("simulation-1"),
        Some(RealSpec {
            rate: Some(5.0),
            ..RealSpec::default()
        }),
    );
    s.simulation.horizon = 10.0;
    let r = run(&s).unwrap();
    assert_eq!(r.outcome(s.simulation.settle_tol), RunOutcome::Diverged);
    let why = r.diverged().expect("diverged").to_string();
    assert!(why.contains("reached the bound 1e3"), "{why}");
    let stopped = *r.trajectory.t.last().unwrap();
    assert!(stopped < 1.5, "stopped at {stopped}");
    assert_eq!(r.summary_json()["real"]["diverged"], serde_json::json!(why));
    // through a sweep: the row is diverged, with the reason in its error column; the 50 Hz
    // sample converges
    let (_, paper_text) = covariant_app::scenario::PAPER_SCENARIOS[0];
    let text = format!(
        "{}\n[real]\nrate = 5.0\n[sweep]\n\"real.rate\" = [5.0, 50.0]\n",
        paper_text.replace("rtol = 1e-10", "rtol = 1e-8")
    );
    let sweep = Sweep::from_toml(&text, None).unwrap();
    let rows = sweep.run_shard(Shard::ALL, false);
    assert_eq!(rows[0].outcome, RunOutcome::Diverged);
    assert!(
        rows[0]
            .error
            .as_deref()
            .unwrap_or("")
            .contains("speed of joint"),
        "{:?}",
        rows[0].error
    );
    assert_eq!(rows[1].outcome, RunOutcome::Converged);
    assert_eq!(rows[1].error, None);
    // the step budget: a 1 kHz loop takes at least one step per period
    let mut s = short(
        paper("simulation-1"),
        Some(RealSpec {
            rate: Some(1000.0),
            max_steps: 200,
            ..RealSpec::default()
        }),
    );
    s.simulation.horizon = 10.0;
    let r = run_with(&s, RunOptions::SUMMARY).unwrap();
    assert_eq!(r.outcome(s.simulation.settle_tol), RunOutcome::Diverged);
    let why = r.diverged().unwrap();
    assert!(why.contains("budget of 200 steps"), "{why}");
}
