//! The validation boundary of a scenario: the checks of the fields that need no model (type
//! and length are serde's, in [`format`](super::format)), of the run's size against its
//! [`Budget`] once the robot's size is known, and of the start of the built closed loop, so
//! that nothing runs on an input that cannot run to its end.
//!
//! Every rule names its field (`real.rate`), the value and the rule. The library keeps its own
//! typed errors for callers that bypass this module; here they are met before anything runs.

use super::build::{ScenarioPlant, Setup};
use super::error::{ScenarioError, invalid};
use super::format::{Integrator, RobotSpec, Scenario, check_name};
use crate::input::{Budget, MAX_ANALYSIS_GRID};
use covariant_control::{ControlError, Controller, check_start};
use covariant_mechanics::model::JointAllocator;
use nalgebra::{DefaultAllocator, OVector};

/// `value` must be finite and positive.
fn positive(field: &str, value: f64) -> Result<(), ScenarioError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be positive and finite, got {value:?}"),
        ))
    }
}

/// `value` must be finite and not negative.
fn non_negative(field: &str, value: f64) -> Result<(), ScenarioError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be finite and not negative, got {value:?}"),
        ))
    }
}

/// Every entry finite (and, with `rule`, passing it).
fn entries(
    field: &str,
    x: &[f64],
    rule: fn(&str, f64) -> Result<(), ScenarioError>,
) -> Result<(), ScenarioError> {
    for (i, &v) in x.iter().enumerate() {
        rule(&format!("{field}[{i}]"), v)?;
    }
    Ok(())
}

fn finite(field: &str, value: f64) -> Result<(), ScenarioError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, format!("must be finite, got {value:?}")))
    }
}

/// Checks the fields of a scenario that need no model: the name, the simulation's times and
/// tolerances, the robot's vectors, the analysis's sizes, and the real loop's rate, delay,
/// noise, limits, losses and model factors, with the cross-field rules (a delay or noise needs
/// a rate; a delay is no longer than the horizon).
///
/// # Errors
/// [`ScenarioError::Invalid`] or [`ScenarioError::Name`] naming the field.
pub fn check_fields(s: &Scenario) -> Result<(), ScenarioError> {
    check_name(&s.name)?;
    let sim = &s.simulation;
    positive("simulation.horizon", sim.horizon)?;
    positive("simulation.sample_dt", sim.sample_dt)?;
    positive("simulation.rtol", sim.rtol)?;
    if let Some(atol) = sim.atol {
        positive("simulation.atol", atol)?;
    }
    if sim.integrator != Integrator::Dopri5 {
        positive("simulation.step", sim.step)?;
    }
    non_negative("simulation.start_tol", sim.start_tol)?;
    positive("simulation.settle_tol", sim.settle_tol)?;
    match &s.robot {
        RobotSpec::Planar {
            masses,
            lengths,
            gravity,
        } => {
            entries("robot.masses", masses, positive)?;
            entries("robot.lengths", lengths, positive)?;
            entries("robot.gravity", gravity, finite)?;
        }
        RobotSpec::Urdf {
            tool_offset,
            gravity,
            ..
        } => {
            entries("robot.tool_offset", tool_offset, finite)?;
            entries("robot.gravity", gravity, finite)?;
        }
    }
    let a = &s.analysis;
    if a.equilibria && !(1..=MAX_ANALYSIS_GRID).contains(&a.grid) {
        return Err(invalid(
            "analysis.grid",
            format!("must be 1 to {MAX_ANALYSIS_GRID}, got {}", a.grid),
        ));
    }
    non_negative("analysis.budget_seconds", a.budget_seconds)?;
    let Some(r) = &s.real else {
        return Ok(());
    };
    if let Some(rate) = r.rate {
        positive("real.rate", rate)?;
    }
    non_negative("real.noise_q", r.noise_q)?;
    non_negative("real.noise_v", r.noise_v)?;
    match r.rate {
        None if r.delay > 0 => {
            return Err(invalid(
                "real.delay",
                format!("a delay of {} samples needs real.rate", r.delay),
            ));
        }
        None if r.noise_q > 0.0 || r.noise_v > 0.0 => {
            return Err(invalid(
                "real.noise_q",
                "sensor noise needs a sampled controller: set real.rate",
            ));
        }
        Some(rate) if r.delay as f64 / rate > sim.horizon => {
            return Err(invalid(
                "real.delay",
                format!(
                    "{} samples at {rate:?} Hz is {:?} s, longer than the horizon {:?} s",
                    r.delay,
                    r.delay as f64 / rate,
                    sim.horizon
                ),
            ));
        }
        _ => {}
    }
    if let Some(e) = &r.effort {
        entries("real.effort", e, non_negative)?;
    }
    if let Some(d) = &r.damping {
        entries("real.damping", d, non_negative)?;
    }
    if let Some(f) = &r.friction {
        entries("real.friction", f, non_negative)?;
    }
    positive("real.model_mass", r.model_mass)?;
    positive("real.model_inertia", r.model_inertia)?;
    positive("real.model_length", r.model_length)?;
    positive("real.model_tool", r.model_tool)?;
    if r.max_speed.is_nan() || r.max_speed <= 0.0 {
        return Err(invalid(
            "real.max_speed",
            format!("must be positive, got {:?}", r.max_speed),
        ));
    }
    if r.max_steps == 0 {
        return Err(invalid("real.max_steps", "must be at least 1"));
    }
    Ok(())
}

/// Estimated bytes of one stored sample of a run of `dof` joints with the tool in `R^d`: the
/// library's sample (time, `q`, `v`, tool, energies) and the report's copies of it (angles,
/// velocities, tool, link polylines, CSV text).
fn sample_bytes(dof: usize, d: usize) -> f64 {
    8.0 * (6.0 * dof as f64 + 3.0 * d as f64 + 12.0) + 40.0
}

/// Checks the size of a run of a scenario whose robot has `dof` joints (tool in `R^d`) against
/// its budget: the stored samples `horizon / sample_dt + 1`, a fixed-step integrator's steps
/// `horizon / step` and a real loop's control periods `horizon · rate`, and that a real loop's
/// effort limits have one entry per joint.
///
/// # Errors
/// [`ScenarioError::Budget`] with an estimate of what the run would store or take;
/// [`ScenarioError::Invalid`] for effort limits of the wrong length.
pub fn check_size(s: &Scenario, dof: usize, d: usize, budget: Budget) -> Result<(), ScenarioError> {
    let sim = &s.simulation;
    let stored = (sim.horizon / sim.sample_dt).floor() + 1.0;
    budget.check_samples(
        "trajectory samples (horizon / sample_dt + 1)",
        stored,
        sample_bytes(dof, d),
    )?;
    if sim.integrator != Integrator::Dopri5 {
        budget.check_steps("integrator steps (horizon / step)", sim.horizon / sim.step)?;
    }
    if let Some(r) = &s.real {
        if let Some(rate) = r.rate {
            budget.check_steps("control periods (horizon · real.rate)", sim.horizon * rate)?;
        }
        if let Some(e) = &r.effort
            && e.len() != dof
        {
            return Err(invalid(
                "real.effort",
                format!("expected {dof} numbers (one per joint), got {}", e.len()),
            ));
        }
    }
    Ok(())
}

/// The start check of one controller: the library's [`check_start`] (a state that fits the
/// plant; on the constraint, with a tangent velocity) and the law defined there (a vanishing
/// constraint gradient, dependent constraints, a singular mass matrix).
fn start<M, C, const D: usize>(
    system: &M,
    controller: &C,
    q0: &OVector<f64, M::Dim>,
    v0: &OVector<f64, M::Dim>,
    options: &covariant_control::SimOptions,
) -> Result<(), ControlError>
where
    M: ScenarioPlant,
    C: Controller<M, D>,
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    check_start(system, controller, q0, v0, options)?;
    controller.acceleration(system, q0, v0)?;
    Ok(())
}

/// Checks that the built closed loop can start: the start of the controller the run will
/// integrate ([`check_start`], then its acceleration at the start), for the ideal loop. (The
/// real loop checks the same of its model when it starts, and its fields are checked by
/// [`check_fields`].)
///
/// # Errors
/// [`ScenarioError::Invalid`] naming `initial.q` (a start off the constraint, or a law
/// undefined there) or `initial.v` (a velocity not tangent to it).
pub(crate) fn check_setup<M: ScenarioPlant, const D: usize>(
    setup: &Setup<M, D>,
) -> Result<(), ScenarioError>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    if setup.real.is_some() || setup.unilateral.is_some() {
        return Ok(());
    }
    let (system, q0, v0, o) = (&setup.system, &setup.q0, &setup.v0, &setup.options);
    let result = if let Some(c) = &setup.constrained {
        start(system, c, q0, v0, o)
    } else if let Some(c) = &setup.constrained2 {
        start(system, c, q0, v0, o)
    } else if let Some(p) = &setup.pose {
        start(system, p, q0, v0, o)
    } else {
        start(system, &setup.reg, q0, v0, o)
    };
    result.map_err(|e| {
        let field = if e.to_string().contains("tangent") {
            "initial.v"
        } else {
            "initial.q"
        };
        invalid(field, format!("the run cannot start: {e}"))
    })
}

/// Checks a scenario as [`run_with`](super::run_with) does before it runs anything (its
/// fields, its size against `budget`, the robot (a URDF file is read and imported), the
/// controller and the surfaces), and then its start (on its constraint, a law defined there), which `run_with`
/// reports in [`RunReport::error`](super::RunReport) rather than as an error, since an invalid
/// start is one of the paper's findings. Nothing is integrated.
///
/// # Errors
/// The [`ScenarioError`] that the run would have returned before starting, or the start's.
///
/// # Example
/// ```
/// use covariant_app::input::Budget;
/// use covariant_app::scenario::{PAPER_SCENARIOS, Scenario, validate::check};
/// let s = Scenario::from_toml(PAPER_SCENARIOS[0].1).unwrap();
/// assert!(check(&s, Budget::DEFAULT).is_ok());
/// let mut long = s.clone();
/// long.simulation.horizon = 1e300;
/// let e = check(&long, Budget::DEFAULT).unwrap_err();
/// assert!(e.to_string().contains("the limit is 1e6"), "{e}");
/// ```
pub fn check(s: &Scenario, budget: Budget) -> Result<(), ScenarioError> {
    struct Check;
    impl super::build::WithSetup for Check {
        type Output = ();
        fn call<M: ScenarioPlant, const D: usize>(
            self,
            _s: &Scenario,
            setup: Setup<M, D>,
        ) -> Result<(), ScenarioError>
        where
            DefaultAllocator: JointAllocator<M::Dim, D>,
            OVector<f64, M::Dim>: Send + Sync,
        {
            check_setup(&setup)
        }
    }
    super::build::with_setup(s, budget, Check)
}

/// The key paths (or prefixes of them) whose values an error of [`check`] may depend on: a
/// sweep that sweeps none of them would fail the same way in every sample.
pub fn depends_on(e: &ScenarioError) -> Vec<String> {
    const START: [&str; 6] = [
        "initial",
        "robot",
        "surface",
        "controller",
        "target",
        "simulation.start_tol",
    ];
    match e {
        ScenarioError::Budget(_) => [
            "simulation.horizon",
            "simulation.sample_dt",
            "simulation.step",
            "simulation.integrator",
            "real.rate",
        ]
        .map(String::from)
        .to_vec(),
        ScenarioError::Invalid { field, .. } | ScenarioError::Rejected { field, .. } => {
            match field.as_str() {
                "real.delay" => ["real.delay", "real.rate", "simulation.horizon"]
                    .map(String::from)
                    .to_vec(),
                f if f.starts_with("initial") || f.starts_with("target") || f == "surface" => {
                    START.map(String::from).to_vec()
                }
                f if f.starts_with("controller") => {
                    let mut v = vec![f.to_string(), "target".to_string()];
                    v.extend(START.map(String::from));
                    v
                }
                f => vec![f.to_string()],
            }
        }
        ScenarioError::Name { .. } => vec!["name".into()],
        ScenarioError::Io { .. } | ScenarioError::Parse { .. } | ScenarioError::Run(_) => {
            Vec::new()
        }
    }
}
