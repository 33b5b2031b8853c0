//! Running a scenario: the closed loop integrated once, the equilibrium analysis, and the
//! [`RunReport`] with the sampled trajectory.

use super::build::{AnySurface, ScenarioPlant, Setup, WithSetup, is_planar, reported, with_setup};
use super::error::ScenarioError;
use super::format::{ControllerKind, Scenario};
use super::summary::{ComponentRow, EquilibriumRow, Finding, RunReport, Trajectory, parameters};
use crate::input::Budget;
use covariant_control::{Record, SimulationOf, Surface};
use covariant_geom::chart::wrap_angle;
use covariant_mechanics::model::JointAllocator;
use nalgebra::{DefaultAllocator, OVector, SVector};

/// Runs a scenario. Invalid setups (a start off the surface, a vanishing constraint gradient at
/// the start, …) are reported in [`RunReport::error`], not as an `Err`.
///
/// # Errors
/// A scenario that cannot be built or cannot start (bad field values or name, an unreadable
/// URDF, a start off its constraint), or one beyond its budget
/// ([`RunOptions::budget`]): everything that can be known before the run is checked before it.
///
/// # Example
/// ```
/// use covariant_app::scenario::{PAPER_SCENARIOS, Scenario, run};
/// let mut s = Scenario::from_toml(PAPER_SCENARIOS[0].1).unwrap();
/// s.analysis.equilibria = false;
/// s.simulation.horizon = 0.5;
/// let report = run(&s).unwrap();
/// assert!(report.error.is_none());
/// assert_eq!(report.trajectory.t.len(), 51);
/// ```
pub fn run(s: &Scenario) -> Result<RunReport, ScenarioError> {
    run_with(s, RunOptions::FULL)
}

/// What a run computes besides the closed loop itself (its final state, error, settling time
/// and energy check, which every run reports).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunOptions {
    /// Fill [`RunReport::trajectory`]: the sampled trajectory, the link polylines, the CSV text
    /// and the constraint curve, which the figures and the per-run CSV file are drawn from.
    pub trajectory: bool,
    /// Check the target against the workspace (a preimage search) and the surface, and run the
    /// equilibrium analysis when the scenario's `[analysis]` asks for it.
    pub analysis: bool,
    /// The limits on the run's size, checked before it starts.
    pub budget: Budget,
}

impl RunOptions {
    /// Everything: what `covariant simulate` and `covariant reproduce` report.
    pub const FULL: RunOptions = RunOptions {
        trajectory: true,
        analysis: true,
        budget: Budget::DEFAULT,
    };
    /// The final state, error and settling time only: what one sample of a sweep needs.
    pub const SUMMARY: RunOptions = RunOptions {
        trajectory: false,
        analysis: false,
        budget: Budget::DEFAULT,
    };
}

/// Runs a scenario, computing what `options` asks for ([`run`] is `run_with(s,
/// RunOptions::FULL)`); the skipped parts of the [`RunReport`] are left empty.
///
/// # Errors
/// As [`run`].
///
/// # Example
/// ```
/// use covariant_app::scenario::{PAPER_SCENARIOS, RunOptions, RunOutcome, Scenario, run_with};
/// let mut s = Scenario::from_toml(PAPER_SCENARIOS[0].1).unwrap();
/// s.simulation.horizon = 3.0;
/// let report = run_with(&s, RunOptions::SUMMARY).unwrap();
/// assert!(report.trajectory.t.is_empty() && report.equilibria.is_empty());
/// assert_eq!(report.outcome(s.simulation.settle_tol), RunOutcome::Converged);
/// ```
pub fn run_with(s: &Scenario, options: RunOptions) -> Result<RunReport, ScenarioError> {
    with_setup(s, options.budget, RunJob { options })
}

/// Speed (the Euclidean norm of the reported velocity) below which a final state is at rest.
pub const REST_SPEED: f64 = 1e-3;

/// How a closed-loop run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunOutcome {
    /// At rest within the settling tolerance of the target.
    Converged,
    /// At rest away from the target: a spurious equilibrium.
    Spurious,
    /// Finite but still moving at the horizon (an oscillation, a slow approach, a drift).
    Unsettled,
    /// The state or the tool error is not finite at the horizon, or a real loop left its
    /// bounds (`[real]`'s `max_speed`, `max_steps`) and was stopped: the loop blew up.
    Diverged,
    /// The run could not be built or integrated (the error says why).
    Failed,
}

impl RunOutcome {
    /// All outcomes, in the order counts are reported.
    pub const ALL: [RunOutcome; 5] = [
        RunOutcome::Converged,
        RunOutcome::Spurious,
        RunOutcome::Unsettled,
        RunOutcome::Diverged,
        RunOutcome::Failed,
    ];

    /// The name in `sweep.json` and `sweep.csv`.
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::RunOutcome;
    /// assert_eq!(RunOutcome::Spurious.name(), "spurious");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            RunOutcome::Converged => "converged",
            RunOutcome::Spurious => "spurious",
            RunOutcome::Unsettled => "unsettled",
            RunOutcome::Diverged => "diverged",
            RunOutcome::Failed => "failed",
        }
    }

    /// Classifies a final state by its speed `|v|` and tool error `|x − x_d|`: not finite
    /// (diverged), moving (`|v| >=` [`REST_SPEED`]: unsettled), at rest within `settle_tol` of
    /// the target (converged), or at rest elsewhere (spurious). Never returns `Failed`.
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::RunOutcome;
    /// assert_eq!(RunOutcome::classify(0.0, 1e-6, 1e-3), RunOutcome::Converged);
    /// assert_eq!(RunOutcome::classify(0.0, 1.6, 1e-3), RunOutcome::Spurious);
    /// assert_eq!(RunOutcome::classify(0.1, 1e-6, 1e-3), RunOutcome::Unsettled);
    /// assert_eq!(RunOutcome::classify(f64::NAN, 1e-6, 1e-3), RunOutcome::Diverged);
    /// assert_eq!(RunOutcome::classify(0.0, f64::INFINITY, 1e-3), RunOutcome::Diverged);
    /// ```
    pub fn classify(speed: f64, error: f64, settle_tol: f64) -> RunOutcome {
        if !(speed.is_finite() && error.is_finite()) {
            RunOutcome::Diverged
        } else if speed >= REST_SPEED {
            RunOutcome::Unsettled
        } else if error < settle_tol {
            RunOutcome::Converged
        } else {
            RunOutcome::Spurious
        }
    }
}

impl RunReport {
    /// How the run ended: `Diverged` when a real loop was stopped at its bounds
    /// ([`RealReport::diverged`](super::RealReport)), `Failed` when the run has an error, else
    /// [`RunOutcome::classify`] of its final speed and error.
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::{PAPER_SCENARIOS, RunOptions, RunOutcome, Scenario, run_with};
    /// let mut s = Scenario::from_toml(PAPER_SCENARIOS[0].1).unwrap();
    /// s.simulation.horizon = 0.2; // still moving
    /// let report = run_with(&s, RunOptions::SUMMARY).unwrap();
    /// assert_eq!(report.outcome(s.simulation.settle_tol), RunOutcome::Unsettled);
    /// ```
    pub fn outcome(&self, settle_tol: f64) -> RunOutcome {
        if self.diverged().is_some() {
            return RunOutcome::Diverged;
        }
        match (&self.error, self.final_error) {
            (None, Some(error)) => {
                let speed = self.final_v.iter().map(|v| v * v).sum::<f64>().sqrt();
                RunOutcome::classify(speed, error, settle_tol)
            }
            _ => RunOutcome::Failed,
        }
    }

    /// Why and when a real loop was stopped as diverged (its speed or step bound, `[real]`'s
    /// `max_speed` and `max_steps`), if it was.
    pub fn diverged(&self) -> Option<&str> {
        self.real.as_ref().and_then(|r| r.diverged.as_deref())
    }

    /// The fraction of the horizon during which at least one actuator was at its limit, for a
    /// real loop (`[real]`) that has actuator limits (`real.effort`, or a URDF's
    /// `<limit effort>`); `None` for the ideal loop or unlimited actuators. A sweep's
    /// `saturated_fraction` column reads it.
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::{PAPER_SCENARIOS, RunOptions, Scenario, run_with};
    /// let ideal = Scenario::from_toml(PAPER_SCENARIOS[0].1).unwrap();
    /// let mut s = ideal.clone();
    /// s.simulation.horizon = 0.1;
    /// assert_eq!(run_with(&s, RunOptions::SUMMARY).unwrap().saturated_fraction(), None);
    /// // 5 N m actuators: the regulator's first torques exceed them
    /// let text = format!("{}\n[real]\neffort = [5.0, 5.0]\n", PAPER_SCENARIOS[0].1);
    /// let mut s = Scenario::from_toml(&text).unwrap();
    /// s.simulation.horizon = 0.1;
    /// let f = run_with(&s, RunOptions::SUMMARY).unwrap().saturated_fraction().unwrap();
    /// assert!(f > 0.5 && f <= 1.0);
    /// ```
    pub fn saturated_fraction(&self) -> Option<f64> {
        self.real
            .as_ref()
            .filter(|r| r.limited)
            .map(|r| r.saturated_fraction)
    }
}

struct RunJob {
    options: RunOptions,
}

impl WithSetup for RunJob {
    type Output = RunReport;

    fn call<M: ScenarioPlant, const D: usize>(
        self,
        s: &Scenario,
        setup: Setup<M, D>,
    ) -> Result<RunReport, ScenarioError>
    where
        DefaultAllocator: JointAllocator<M::Dim, D>,
        OVector<f64, M::Dim>: Send + Sync,
    {
        let mut report = RunReport {
            name: s.name.clone(),
            x_d: s.target.x.clone(),
            parameters: parameters(s),
            error: None,
            notes: Vec::new(),
            hypotheses: Vec::new(),
            final_q: Vec::new(),
            final_v: Vec::new(),
            final_tool: Vec::new(),
            final_error: None,
            final_orientation_error: None,
            target_distance: None,
            settling_time: None,
            max_constraint_drift: None,
            energy_monotone: None,
            equilibria: Vec::new(),
            components: Vec::new(),
            contact: None,
            trajectory: Trajectory::default(),
            real: None,
        };
        let options = self.options;
        let mut surface_curve = Vec::new();
        if let Some(surface) = setup.unilateral.as_ref()
            && D == 2
            && options.trajectory
        {
            surface_curve = sample_curve(surface);
        }
        if let Some(surface) = setup.surface.as_ref().filter(|_| options.analysis) {
            if D == 2 && options.trajectory {
                surface_curve = sample_curve(surface);
            }
            let phi_target = surface.phi(&setup.reg.target);
            if phi_target.is_nan() || phi_target.abs() > 1e-9 {
                report.notes.push(format!(
                    "the target {:?} is not on the surface (Phi(x_d) = {phi_target:.3e}), so \
                     Theorem 3.4 does not apply",
                    s.target.x
                ));
            }
        }
        // a pointing task without a position target has no x_d to reach
        let positioned = setup.pose.as_ref().is_none_or(|p| p.regulates_position());
        if options.analysis
            && positioned
            && let Some(distance) = super::build::unreachable(&setup)
        {
            report.target_distance = Some(distance);
            report.notes.push(format!(
                "the target {:?} is outside the workspace: the closest reachable point is \
                 {distance:.3e} m away, so the tool cannot reach it",
                s.target.x
            ));
        }
        // a summary needs the tool positions (final error, settling time) and Ψ, not the
        // energy and control size of every sample
        let mut setup = setup;
        setup.options.record = if options.trajectory {
            Record::Full
        } else {
            Record::Tool
        };
        let result = setup.run_from(&setup.q0, &setup.v0);
        if s.analysis.equilibria && options.analysis {
            analyze_equilibria(s, &setup, &mut report);
        }
        let sim = match result {
            Ok((sim, real, contact)) => {
                report.real = real;
                report.contact = contact;
                sim
            }
            Err(e) => {
                report.error = Some(e.to_string());
                return Ok(report);
            }
        };
        let last = sim.last();
        report.final_q = reported(s, &last.q)
            .into_iter()
            .map(|x| wrap_if(s, x))
            .collect();
        report.final_v = reported(s, &last.v);
        report.final_tool = last.tool.iter().copied().collect();
        report.final_error = positioned.then(|| sim.final_error());
        if let Some(pose) = &setup.pose {
            report.final_orientation_error = pose.orientation_error(&setup.system, &last.q).ok();
        }
        if !positioned {
            report.notes.push(
                "no position target: the potential is the pointing term alone (plus the \
                 posture term, if any) and the tool point is free; final_error and the settling \
                 time are about x_d and so are not reported"
                    .to_string(),
            );
        }
        if let Some(d) = report.target_distance {
            report.notes.push(format!(
                "the tool ended {:.3e} m from the unreachable target, {:.3e} m beyond the \
                 workspace's closest point ({d:.3e} m away)",
                sim.final_error(),
                sim.final_error() - d
            ));
        }
        report.settling_time = if positioned { sim.settling() } else { None };
        report.max_constraint_drift = sim.max_constraint_drift();
        report.energy_monotone = sim.energy_recorded().then(|| sim.energy_monotone());
        if options.trajectory {
            report.trajectory = trajectory(s, &setup, &sim, surface_curve);
        }
        Ok(report)
    }
}

pub(crate) fn wrap_if(s: &Scenario, x: f64) -> f64 {
    if is_planar(s) { wrap_angle(x) } else { x }
}

fn sample_curve<const D: usize>(surface: &AnySurface<D>) -> Vec<[f64; 2]> {
    // the zero set of Φ in the plane, by bisection along 720 rays from the centre
    let center = match surface {
        AnySurface::Sphere(s) => [s.center[0], s.center[1]],
        AnySurface::Ellipsoid(e) => [e.center[0], e.center[1]],
        AnySurface::Plane(_) => [0.0, 0.0],
    };
    let phi = |x: f64, y: f64| {
        let mut p = SVector::<f64, D>::zeros();
        p[0] = x;
        p[1] = y;
        surface.phi(&p)
    };
    let mut pts = Vec::new();
    for k in 0..=720 {
        let a = 2.0 * std::f64::consts::PI * k as f64 / 720.0;
        let (dx, dy) = (a.cos(), a.sin());
        let (mut lo, mut hi) = (0.0, 5.0);
        let f0 = phi(center[0], center[1]);
        if f0.signum() == phi(center[0] + hi * dx, center[1] + hi * dy).signum() {
            continue;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if phi(center[0] + mid * dx, center[1] + mid * dy).signum() == f0.signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        pts.push([center[0] + lo * dx, center[1] + lo * dy]);
    }
    pts
}

fn trajectory<M: ScenarioPlant, const D: usize>(
    s: &Scenario,
    setup: &Setup<M, D>,
    sim: &SimulationOf<M::Dim, D>,
    surface_curve: Vec<[f64; 2]>,
) -> Trajectory
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    let system = &setup.system;
    let mut tr = Trajectory {
        surface_curve,
        ..Trajectory::default()
    };
    for sample in &sim.samples {
        tr.t.push(sample.t);
        tr.q.push(reported(s, &sample.q));
        tr.v.push(reported(s, &sample.v));
        tr.tool.push(sample.tool.iter().copied().collect());
        let mut poly = vec![[0.0; 3]];
        let last_z = system.with_links(&sample.q, |links| {
            poly.extend(
                links
                    .iter()
                    .skip(1)
                    .map(|l| [l.position[0], l.position[1], l.position[2]]),
            );
            links.last().map_or(0.0, |l| l.position[2])
        });
        let x = sample.tool;
        let mut tip = [0.0; 3];
        for (i, t) in tip.iter_mut().enumerate().take(D) {
            *t = x[i];
        }
        if D == 2 {
            // planar: the tool lies in the arm's plane
            tip[2] = last_z;
        }
        poly.push(tip);
        tr.joints.push(poly);
        tr.potential.push(sample.potential);
        tr.energy.push(sample.energy);
        tr.psi.push(sample.psi);
        tr.control.push(sample.control);
        if let Some(Ok(e)) = setup
            .pose
            .as_ref()
            .map(|p| p.orientation_error(system, &sample.q))
        {
            tr.orientation_error.push(e);
        }
    }
    let mut csv = Vec::new();
    if sim.write_csv(&mut csv).is_ok() {
        tr.csv = String::from_utf8(csv).unwrap_or_default();
    }
    tr
}

/// Finds and classifies the closed loop's equilibria (critical points of `V`, or of `V|N`) for
/// a plant of either size, within the scenario's budget, and records the hypotheses that fail;
/// a failed analysis is a note, and so is a search that ran out of budget.
pub(crate) fn analyze_equilibria<M: ScenarioPlant, const D: usize>(
    s: &Scenario,
    setup: &Setup<M, D>,
    report: &mut RunReport,
) where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    use covariant_control::equilibria::{analyze_regulator, analyze_regulator_constrained};
    use covariant_control::singular::Starts;
    if setup.unilateral.is_some() {
        report.notes.push(
            "the equilibrium analysis does not cover a one-sided contact (equilibria pressed \
             on the surface): skipped"
                .to_string(),
        );
        return;
    }
    let grid = s.analysis.grid.max(1);
    let Ok(time) = std::time::Duration::try_from_secs_f64(s.analysis.budget_seconds) else {
        report.notes.push(format!(
            "equilibrium analysis skipped: analysis.budget_seconds = {} is not a duration",
            s.analysis.budget_seconds
        ));
        return;
    };
    let options = covariant_control::EquilibriumOptions {
        starts: if setup.system.chain().dof() <= 2 {
            Starts::Grid { per_axis: grid }
        } else {
            Starts::Kronecker { count: grid * grid }
        },
        budget: covariant_control::Budget {
            evaluations: Some(s.analysis.budget_evaluations),
            time: Some(time),
        },
        ..Default::default()
    };
    let analysis = match (
        s.controller.kind,
        &setup.surface,
        &setup.constrained2,
        &setup.pose,
    ) {
        (ControllerKind::Constrained, Some(surface), _, _) => {
            analyze_regulator_constrained(&setup.reg, &setup.system, surface, &options)
        }
        // two surfaces (a line or a circle in space): the critical points of V on N of
        // codimension 2
        (ControllerKind::Constrained, None, Some(two), _) => {
            analyze_regulator_constrained(&setup.reg, &setup.system, &two.surface, &options)
        }
        // the critical points of the whole potential V = V_x + V_p + V_R
        (_, _, _, Some(pose)) => {
            covariant_control::equilibria::analyze_pose(pose, &setup.system, &options)
        }
        _ => analyze_regulator(&setup.reg, &setup.system, &options),
    };
    let analysis = match analysis {
        Ok(a) => a,
        Err(e) => {
            report
                .notes
                .push(format!("equilibrium analysis failed: {e}"));
            return;
        }
    };
    if analysis.search.is_exhausted() {
        report.notes.push(format!(
            "the equilibrium search of this {}-joint chain (starts on {}) stopped at its \
             budget: {}",
            setup.system.chain().dof(),
            analysis.domain,
            analysis.search
        ));
    } else if !analysis.domain.is_torus() {
        // what a search on T^r × R^p covered (on the torus the counts are the whole story)
        report.notes.push(format!(
            "equilibrium analysis of this {}-joint chain with {} prismatic joint(s): {} \
             equilibria found on T^{} × R^{}, starts on {}: {}",
            setup.system.chain().dof(),
            analysis.domain.translations(),
            analysis.equilibria.len(),
            analysis.domain.angles(),
            analysis.domain.translations(),
            analysis.domain,
            analysis.search
        ));
    }
    let outside = analysis
        .equilibria
        .iter()
        .filter(|e| !e.outside_range.is_empty())
        .count();
    if outside > 0 {
        report.notes.push(format!(
            "{outside} of the {} equilibria have a prismatic coordinate beyond its searched \
             range (the joint's limits, or the default range without limits): the closed loop \
             models no joint stops, so they are equilibria all the same, but a robot with \
             stops cannot rest there",
            analysis.equilibria.len()
        ));
    }
    report.equilibria = analysis
        .equilibria
        .iter()
        .map(|e| EquilibriumRow {
            q: reported(s, &e.q)
                .into_iter()
                .map(|x| wrap_if(s, x))
                .collect(),
            tool: e.tool.iter().copied().collect(),
            morse_index: e.morse_index,
            kind: e.kind,
            // (a pose or pointing task's equilibrium is spurious by its orientation too)
            spurious: e.spurious,
            outside_range: e.outside_range.clone(),
        })
        .collect();
    report.hypotheses = analysis
        .hypotheses
        .failures
        .iter()
        .map(|f| Finding {
            summary: f.to_string(),
            points: f.points().iter().map(|q| q.as_slice().to_vec()).collect(),
        })
        .collect();
    let rows = &report.equilibria;
    report.components = analysis
        .components
        .iter()
        .map(|c| ComponentRow {
            dimension: c.dimension,
            morse_index: c.morse_index,
            value: c.value,
            spurious: c.spurious
                || c.members
                    .iter()
                    .any(|&m| rows.get(m).is_some_and(|e| e.spurious)),
            members: c.members.clone(),
        })
        .collect();
    if let Some(pose) = &setup.pose {
        let tol = options.orientation_tol;
        let off = |e: &&covariant_control::equilibria::EquilibriumOf<M::Dim, D>| {
            e.orientation_error.is_some_and(|r| r > tol)
        };
        let total = analysis.spurious().count();
        if pose.regulates_position() {
            let by_orientation = analysis
                .spurious()
                .filter(|e| e.tool_error <= options.tool_tol && off(e))
                .count();
            report.notes.push(format!(
                "{total} of the {} equilibria are spurious (the tool point or its orientation \
                 off target); {by_orientation} of them have the tool point at x_d with the \
                 orientation off target (for the trace form, rotations by pi)",
                rows.len()
            ));
        } else {
            let anti = analysis
                .spurious()
                .filter(|e| {
                    e.orientation_error
                        .is_some_and(|r| r > std::f64::consts::PI - 1e-6)
                })
                .count();
            report.notes.push(format!(
                "pointing alone: {total} of the {} equilibria have the axis off the target \
                 direction, {anti} of them anti-aligned (axis error pi, the maxima of \
                 1 - d . R e); the others are singular configurations of the pointing map",
                rows.len()
            ));
        }
    }
}
