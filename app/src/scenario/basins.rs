//! Basin-of-attraction maps: where rest starts on the torus of a two-link planar arm end. A
//! cell needs only the final state of its run, so the closed loop is built once and each cell
//! integrates it without samples, figures, analysis or CSV text.

use super::build::{ScenarioPlant, Setup, WithSetup, reported, to_relative, with_setup};
use super::error::{ScenarioError, invalid};
use super::format::{AngleKind, RobotSpec, Scenario};
use super::run::RunOutcome;
use crate::input::Budget;
use covariant_mechanics::model::JointAllocator;
use nalgebra::{Const, DefaultAllocator, OVector};

/// Where one start of a basin map ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// At the target with the elbow up (`θ₂ − θ₁ ∈ (0, π)`).
    ElbowUp,
    /// At the target with the elbow down.
    ElbowDown,
    /// At rest away from the target: a spurious equilibrium.
    Spurious,
    /// Still moving at the horizon, or the integration failed.
    Unsettled,
}

impl Outcome {
    /// All outcomes, in the order of [`BasinMap::counts`].
    pub const ALL: [Outcome; 4] = [
        Outcome::ElbowUp,
        Outcome::ElbowDown,
        Outcome::Spurious,
        Outcome::Unsettled,
    ];

    /// A short name.
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::Outcome;
    /// assert_eq!(Outcome::ElbowUp.name(), "elbow-up");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Outcome::ElbowUp => "elbow-up",
            Outcome::ElbowDown => "elbow-down",
            Outcome::Spurious => "spurious",
            Outcome::Unsettled => "unsettled",
        }
    }

    /// Classifies a final state in the paper's absolute angles `θ` (unwrapped) with velocity
    /// `θ̇` and tool error `|x − x_d|` by [`RunOutcome::classify`]: at rest
    /// (`|θ̇| <` [`REST_SPEED`](super::REST_SPEED)) within `settle_tol` of the target
    /// on either elbow branch (the sign of `sin(θ₂ − θ₁)`), at rest elsewhere (spurious), or
    /// moving (or not finite: unsettled).
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::Outcome;
    /// assert_eq!(Outcome::classify([0.0, 1.0], [0.0, 0.0], 1e-6, 1e-3), Outcome::ElbowUp);
    /// assert_eq!(Outcome::classify([0.0, 0.0], [0.0, 0.0], 1.6, 1e-3), Outcome::Spurious);
    /// assert_eq!(Outcome::classify([0.0, 0.0], [0.1, 0.0], 1e-6, 1e-3), Outcome::Unsettled);
    /// ```
    pub fn classify(theta: [f64; 2], theta_dot: [f64; 2], error: f64, settle_tol: f64) -> Outcome {
        let speed = theta_dot[0].hypot(theta_dot[1]);
        match RunOutcome::classify(speed, error, settle_tol) {
            RunOutcome::Converged if (theta[1] - theta[0]).sin() > 0.0 => Outcome::ElbowUp,
            RunOutcome::Converged => Outcome::ElbowDown,
            RunOutcome::Spurious => Outcome::Spurious,
            RunOutcome::Unsettled | RunOutcome::Diverged | RunOutcome::Failed => Outcome::Unsettled,
        }
    }
}

/// A basin-of-attraction map on the torus of a two-link planar arm.
#[derive(Clone, Debug, PartialEq)]
pub struct BasinMap {
    /// Grid size per angle.
    pub grid: usize,
    /// `outcomes[i][j]` for the start `θ₁ = −π + 2π (j + ½) / grid`, `θ₂ = −π + 2π (i + ½) / grid`
    /// (absolute angles, zero velocity).
    pub outcomes: Vec<Vec<Outcome>>,
    /// How many starts ended in each of [`Outcome::ALL`].
    pub counts: [usize; 4],
}

/// The start of cell `(i, j)` of a `grid × grid` map, in absolute angles.
fn start(grid: usize, i: usize, j: usize) -> [f64; 2] {
    let c = |k: usize| {
        -std::f64::consts::PI + 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / grid as f64
    };
    [c(j), c(i)]
}

impl BasinMap {
    /// The start of cell `(i, j)` in absolute angles.
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::{BasinMap, Outcome};
    /// let map = BasinMap { grid: 2, outcomes: vec![vec![Outcome::Unsettled; 2]; 2], counts: [0, 0, 0, 4] };
    /// let [t1, t2] = map.start(1, 0);
    /// assert!((t1 + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    /// assert!((t2 - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    /// ```
    pub fn start(&self, i: usize, j: usize) -> [f64; 2] {
        start(self.grid, i, j)
    }

    /// `basins.json`: the grid size, the counts per outcome and the outcome names row by row.
    pub fn json(&self, name: &str) -> serde_json::Value {
        let counts: serde_json::Map<String, serde_json::Value> = Outcome::ALL
            .iter()
            .zip(self.counts)
            .map(|(o, c)| (o.name().to_string(), serde_json::json!(c)))
            .collect();
        serde_json::json!({
            "name": name,
            "grid": self.grid,
            "counts": counts,
            "rows_theta2_columns_theta1": self.outcomes.iter().map(|row| row.iter().map(|o| o.name()).collect::<Vec<_>>()).collect::<Vec<_>>(),
        })
    }
}

/// Integrates the scenario's closed loop from a `grid × grid` set of rest configurations over
/// the torus (two-link planar arms; the scenario's own initial state is ignored), in parallel
/// over all cores, and classifies where each ends ([`Outcome::classify`]): at `x_d` on either
/// elbow branch, at a spurious equilibrium, or unsettled. `rtol`, if given, replaces the
/// scenario's integration tolerance (a map needs only where each start ends). The closed loop is
/// built once; each cell keeps only its final state.
///
/// # Errors
/// A scenario that is not a two-link planar arm, or cannot be built; a grid whose `grid²`
/// cells exceed `budget`'s samples.
pub fn basins(
    s: &Scenario,
    grid: usize,
    rtol: Option<f64>,
    budget: Budget,
) -> Result<BasinMap, ScenarioError> {
    let RobotSpec::Planar { masses, .. } = &s.robot else {
        return Err(invalid(
            "robot.kind",
            "basin maps are drawn for two-link planar arms",
        ));
    };
    if masses.len() != 2 {
        return Err(invalid(
            "robot.masses",
            "basin maps are drawn for two-link planar arms",
        ));
    }
    if grid == 0 {
        return Err(invalid("grid", "must be positive"));
    }
    let cells = grid as f64 * grid as f64;
    // a cell's outcome is one byte, its run's final state some hundred
    budget.check_samples("basin cells (grid²)", cells, 120.0)?;
    let mut probe = s.clone();
    probe.analysis.equilibria = false;
    probe.simulation.sample_dt = probe.simulation.horizon;
    if let Some(rtol) = rtol {
        probe.simulation.rtol = rtol;
        probe.simulation.atol = None;
    }
    with_setup(&probe, budget, BasinJob { grid })
}

struct BasinJob {
    grid: usize,
}

impl WithSetup for BasinJob {
    type Output = BasinMap;

    fn call<M: ScenarioPlant, const D: usize>(
        self,
        s: &Scenario,
        setup: Setup<M, D>,
    ) -> Result<BasinMap, ScenarioError>
    where
        DefaultAllocator: JointAllocator<M::Dim, D>,
        OVector<f64, M::Dim>: Send + Sync,
    {
        use rayon::prelude::*;
        let grid = self.grid;
        let settle_tol = s.simulation.settle_tol;
        let cells: Vec<(usize, usize)> = (0..grid)
            .flat_map(|i| (0..grid).map(move |j| (i, j)))
            .collect();
        let results: Vec<Outcome> = cells
            .par_iter()
            .map(|&(i, j)| {
                let dim = setup.system.dim();
                let mut theta = OVector::<f64, M::Dim>::zeros_generic(dim, Const::<1>);
                let [t1, t2] = start(grid, i, j);
                theta[0] = t1;
                theta[1] = t2;
                let q0 = to_relative(s, Some(AngleKind::Absolute), theta);
                match setup.simulate_from(&q0, &OVector::zeros_generic(dim, Const::<1>)) {
                    Ok(sim) => {
                        let last = sim.last();
                        let (q, v) = (reported(s, &last.q), reported(s, &last.v));
                        Outcome::classify([q[0], q[1]], [v[0], v[1]], sim.final_error(), settle_tol)
                    }
                    Err(_) => Outcome::Unsettled,
                }
            })
            .collect();
        let mut outcomes = vec![vec![Outcome::Unsettled; grid]; grid];
        let mut counts = [0usize; 4];
        for (&(i, j), o) in cells.iter().zip(results) {
            outcomes[i][j] = o;
            counts[Outcome::ALL.iter().position(|&x| x == o).expect("listed")] += 1;
        }
        Ok(BasinMap {
            grid,
            outcomes,
            counts,
        })
    }
}
