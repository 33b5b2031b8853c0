//! The structure-preserving integrators in scenario files: every name parses, Simulation 1 by
//! the conformally symplectic method and the constrained example by RATTLE agree with
//! Dormand-Prince, and a method that cannot run a scenario is an error naming the field.

use super::paper;
use covariant_app::scenario::{Integrator, Scenario, ScenarioError, run};

/// The scenario with `[simulation]` lines replaced, no equilibrium analysis.
fn with_simulation(name: &str, from: &str, to: &str) -> Scenario {
    let (_, text) = covariant_app::scenario::PAPER_SCENARIOS
        .iter()
        .find(|(f, _)| f.starts_with(name))
        .unwrap();
    let text = text.replace(from, to);
    let mut s = Scenario::from_toml(&text).unwrap_or_else(|e| panic!("{e}"));
    s.analysis.equilibria = false;
    s
}

/// Every integrator's name parses to it and prints as it, and the unknown-name error lists
/// them all.
#[test]
fn every_integrator_name_parses() {
    for (integrator, name) in Integrator::ALL {
        let s = with_simulation(
            "simulation-1",
            "integrator = \"dopri5\"",
            &format!("integrator = \"{name}\""),
        );
        assert_eq!(s.simulation.integrator, integrator);
        assert_eq!(integrator.name(), name);
        assert_eq!(integrator.to_string(), name);
    }
    let text = covariant_app::scenario::PAPER_SCENARIOS[0]
        .1
        .replace("integrator = \"dopri5\"", "integrator = \"leapfrog\"");
    let msg = Scenario::from_toml(&text).unwrap_err().to_string();
    for (_, name) in Integrator::ALL {
        assert!(msg.contains(&format!("\"{name}\"")), "{msg}");
    }
}

/// Simulation 1 by `conformal_gauss_legendre` (step 2.5 ms) and by `gauss_legendre` (5 ms, 2
/// stages): the same final tool position as the shipped Dormand-Prince run (to 1e-9 m, both at
/// the target), E non-increasing, and every sample within the method's accuracy of the
/// Dormand-Prince trajectory.
#[test]
fn simulation_1_by_the_symplectic_methods_matches_dormand_prince() {
    let mut reference = paper("simulation-1");
    reference.analysis.equilibria = false;
    let dp = run(&reference).unwrap();
    for (to, tol) in [
        (
            "integrator = \"conformal_gauss_legendre\"\nstep = 0.0025",
            2e-4,
        ),
        (
            "integrator = \"gauss_legendre\"\nstep = 0.005\nstages = 2",
            1e-3,
        ),
    ] {
        let s = with_simulation("simulation-1", "integrator = \"dopri5\"", to);
        let r = run(&s).unwrap();
        assert!(r.error.is_none(), "{to}: {:?}", r.error);
        assert_eq!(r.energy_monotone, Some(true), "{to}");
        for (a, b) in r.final_tool.iter().zip(&dp.final_tool) {
            assert!((a - b).abs() < 1e-9, "{to}: final tool {a} vs {b}");
        }
        let worst = r
            .trajectory
            .q
            .iter()
            .zip(&dp.trajectory.q)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max);
        assert!(worst < tol, "{to}: largest angle difference {worst:e}");
    }
}

/// The consistent constrained example by `rattle`: |Ψ| at round-off over the whole run (the
/// shipped Dormand-Prince run drifts to about 1e-8), and the same final state.
#[test]
fn constrained_example_by_rattle_keeps_the_constraint() {
    let mut reference = paper("constrained-consistent");
    reference.analysis.equilibria = false;
    let dp = run(&reference).unwrap();
    let s = with_simulation(
        "constrained-consistent",
        "rtol = 1e-11",
        "integrator = \"rattle\"\nstep = 0.005\nsample_dt = 0.005",
    );
    let r = run(&s).unwrap();
    assert!(r.error.is_none(), "{:?}", r.error);
    let drift = r.max_constraint_drift.unwrap();
    assert!(drift < 1e-14, "max |Psi| {drift:e}");
    assert!(dp.max_constraint_drift.unwrap() > 100.0 * drift);
    assert_eq!(r.energy_monotone, Some(true));
    for (a, b) in r.final_tool.iter().zip(&dp.final_tool) {
        assert!((a - b).abs() < 1e-6, "final tool {a} vs {b}");
    }
}

/// `rattle` on a scenario without a constraint, `rattle` with `project = true`, and a number of
/// Gauss-Legendre stages outside 1..=3 are errors naming the field.
#[test]
fn an_integrator_that_cannot_run_the_scenario_names_the_field() {
    let cases = [
        (
            "simulation-1",
            "integrator = \"dopri5\"",
            "integrator = \"rattle\"",
            "simulation.integrator",
        ),
        (
            "constrained-consistent",
            "rtol = 1e-11",
            "integrator = \"rattle\"\nproject = true",
            "simulation.project",
        ),
        (
            "simulation-1",
            "integrator = \"dopri5\"",
            "integrator = \"gauss_legendre\"\nstages = 4",
            "simulation.stages",
        ),
        (
            "simulation-1",
            "integrator = \"dopri5\"",
            "integrator = \"conformal_gauss_legendre\"\nstep = 0.0",
            "simulation.step",
        ),
    ];
    for (name, from, to, field) in cases {
        let err = run(&with_simulation(name, from, to)).unwrap_err();
        assert!(
            matches!(&err, ScenarioError::Invalid { field: f, .. } if f == field),
            "{to}: {err:?}"
        );
        assert!(err.to_string().contains(field), "{err}");
    }
}
