//! The report of a run: its row in the printed table and in `summary.json`, the printed
//! findings (a summary: counts per kind and a few examples; the full lists are in
//! `summary.json`), and the sampled trajectory the figures and the CSV file are drawn from.

use super::format::{RobotSpec, Scenario};
use covariant_control::equilibria::Kind;
use std::fmt::Write as _;

/// How many example points the printed findings show per list.
pub const EXAMPLES: usize = 3;

/// One equilibrium of the closed loop, as reported.
#[derive(Clone, Debug, PartialEq)]
pub struct EquilibriumRow {
    /// Configuration (absolute angles for planar arms), wrapped.
    pub q: Vec<f64>,
    /// Tool position.
    pub tool: Vec<f64>,
    /// Morse index (number of descending directions).
    pub morse_index: usize,
    /// Minimum, saddle, maximum or degenerate (the library's classification).
    pub kind: Kind,
    /// Whether the tool is not at the target there.
    pub spurious: bool,
    /// The prismatic coordinates (indices into `q`) beyond their searched range: the joint's
    /// limits where the URDF gives them (a robot with stops cannot rest there), else the
    /// default range (empty inside).
    pub outside_range: Vec<usize>,
}

/// A connected set of equilibria (one point, or samples of one critical manifold such as a
/// self-motion manifold of a redundant arm), as reported.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentRow {
    /// The dimension of the critical manifold (0 for an isolated point).
    pub dimension: usize,
    /// The number of negative Hessian eigenvalues on it (the Morse–Bott index).
    pub morse_index: usize,
    /// `V` on the component.
    pub value: f64,
    /// Whether the tool misses the target there.
    pub spurious: bool,
    /// Its samples: indices into [`RunReport::equilibria`].
    pub members: Vec<usize>,
}

impl ComponentRow {
    /// `isolated point` or `1-dimensional manifold`, with the index and whether spurious.
    fn describe(&self) -> String {
        let what = if self.dimension == 0 {
            "isolated critical point".to_string()
        } else {
            format!("{}-dimensional critical manifold", self.dimension)
        };
        let samples = if self.members.len() == 1 {
            String::new()
        } else {
            format!(" ({} samples)", self.members.len())
        };
        format!(
            "{what}{samples}, index {}, V = {:.4}, {}",
            self.morse_index,
            self.value,
            if self.spurious { "spurious" } else { "at x_d" }
        )
    }
}

/// How many connected components that are not isolated points (manifolds, or joined samples) the
/// printed findings describe one by one.
pub const COMPONENTS_PRINTED: usize = 5;

/// A failed hypothesis of Theorem 3.2 or 3.4: the sentence to print (with at most a few example
/// points) and every point it concerns.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// The sentence.
    pub summary: String,
    /// All the configurations concerned (the library's joint coordinates: relative angles for
    /// planar arms); empty for a failure without points.
    pub points: Vec<Vec<f64>>,
}

/// A crossing of a joint's position limit in a real loop.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossingRow {
    /// Time, s.
    pub t: f64,
    /// Joint index from the base.
    pub joint: usize,
    /// Joint name.
    pub name: String,
    /// `lower` or `upper`.
    pub bound: &'static str,
}

/// What a real loop (`[real]`) adds to a run's report.
#[derive(Clone, Debug, PartialEq)]
pub struct RealReport {
    /// Whether any actuator has a torque limit.
    pub limited: bool,
    /// The fraction of the horizon with at least one actuator saturated.
    pub saturated_fraction: f64,
    /// The same per joint.
    pub joint_saturated_fraction: Vec<f64>,
    /// Position-limit crossings.
    pub limit_crossings: Vec<CrossingRow>,
    /// Work dissipated by damping and friction, J.
    pub dissipated_energy: f64,
    /// Work done by the actuators, J.
    pub actuator_work: f64,
    /// The plant's energy balance `E(T) − E(0) − W_act + W_loss` (zero up to integration error).
    pub energy_residual: f64,
    /// Control samples taken (0 for continuous control).
    pub control_samples: usize,
    /// Why and when the run was stopped as diverged (`real.max_speed`, `real.max_steps`:
    /// `covariant_control::Bounds`), if it was.
    pub diverged: Option<String>,
}

impl RealReport {
    /// The report of a real-loop run.
    pub fn of<const N: usize, const D: usize>(
        run: &covariant_control::RealSimulation<N, D>,
    ) -> RealReport {
        RealReport {
            limited: run.limited,
            saturated_fraction: run.saturated_fraction,
            joint_saturated_fraction: run.joint_saturated_fraction.iter().copied().collect(),
            limit_crossings: run
                .crossings
                .iter()
                .map(|c| CrossingRow {
                    t: c.t,
                    joint: c.joint,
                    name: c.name.clone(),
                    bound: match c.bound {
                        covariant_mechanics::Bound::Lower => "lower",
                        covariant_mechanics::Bound::Upper => "upper",
                    },
                })
                .collect(),
            dissipated_energy: run.energy.dissipated,
            actuator_work: run.energy.actuator_work,
            energy_residual: run.energy.residual(),
            control_samples: run.control_samples,
            diverged: run.diverged.as_ref().map(ToString::to_string),
        }
    }

    /// The `real` object of `summary.json`.
    pub fn json(&self) -> serde_json::Value {
        let crossings: Vec<serde_json::Value> = self
            .limit_crossings
            .iter()
            .map(|c| serde_json::json!({"t": c.t, "joint": c.joint, "name": c.name, "bound": c.bound}))
            .collect();
        serde_json::json!({
            "saturated_fraction": opt_num(Some(self.saturated_fraction)),
            "joint_saturated_fraction": self.joint_saturated_fraction,
            "limit_crossings": crossings,
            "dissipated_energy": opt_num(Some(self.dissipated_energy)),
            "actuator_work": opt_num(Some(self.actuator_work)),
            "energy_residual": opt_num(Some(self.energy_residual)),
            "control_samples": self.control_samples,
            "diverged": self.diverged,
        })
    }

    /// One line for the printed findings.
    pub fn describe(&self) -> String {
        let mut line = format!(
            "real loop: actuators saturated {:.1}% of the time, {:.3e} J dissipated by damping \
             and friction, {} position-limit crossing(s)",
            100.0 * self.saturated_fraction,
            self.dissipated_energy,
            self.limit_crossings.len()
        );
        if let Some(c) = self.limit_crossings.first() {
            let _ = write!(
                line,
                " (first: joint `{}` past its {} limit at t = {:.3} s)",
                c.name, c.bound, c.t
            );
        }
        if let Some(d) = &self.diverged {
            let _ = write!(line, "; stopped: {d}");
        }
        line
    }
}

/// The outcome of one run: its summary row, or its error, plus the trajectory for figures.
#[derive(Clone, Debug, PartialEq)]
pub struct RunReport {
    /// The scenario's name.
    pub name: String,
    /// The target.
    pub x_d: Vec<f64>,
    /// The parameters used, in words.
    pub parameters: String,
    /// What went wrong, for an invalid setup (then the other results are empty).
    pub error: Option<String>,
    /// Findings about the setup that do not stop the run (e.g. a target off the surface).
    pub notes: Vec<String>,
    /// The hypotheses of Theorems 3.2 and 3.4 that fail, found by the equilibrium analysis.
    pub hypotheses: Vec<Finding>,
    /// Final configuration (absolute angles for planar arms, wrapped to (-π, π]).
    pub final_q: Vec<f64>,
    /// Final velocity, in the chart of [`RunReport::final_q`] (absolute angle rates for planar
    /// arms).
    pub final_v: Vec<f64>,
    /// Final tool position.
    pub final_tool: Vec<f64>,
    /// `|x − x_d|` at the end of the horizon.
    pub final_error: Option<f64>,
    /// The tool's orientation error at the end of the horizon, rad (geodesic: the angle of
    /// `R_dᵀ R`, or between the tool axis and its target direction), for a scenario with an
    /// orientation target.
    pub final_orientation_error: Option<f64>,
    /// For a target outside the workspace `x(M)`: its distance to the workspace, the smallest
    /// `|x(q) − x_d|` the preimage search found before the run (a lower bound on any final
    /// error). `None` for a reachable target (or one the search could not decide within its
    /// budget).
    pub target_distance: Option<f64>,
    /// First time after which `|x − x_d|` stays below the settling tolerance.
    pub settling_time: Option<f64>,
    /// `max |Ψ|` (constrained runs only).
    pub max_constraint_drift: Option<f64>,
    /// Whether `E` was non-increasing.
    pub energy_monotone: Option<bool>,
    /// The closed loop's equilibria (critical points of `V`, or of `V|N`).
    pub equilibria: Vec<EquilibriumRow>,
    /// The equilibria grouped into connected components (empty if the analysis did not group
    /// them).
    pub components: Vec<ComponentRow>,
    /// The lift-offs, touchdowns and impacts of a one-sided contact (`None` without one).
    pub contact: Option<super::build::ContactEvents>,
    /// The sampled trajectory (empty for an invalid setup).
    pub trajectory: Trajectory,
    /// What the real loop added (`None` for the ideal loop).
    pub real: Option<RealReport>,
}

/// A sampled closed-loop trajectory in plain vectors, for figures and CSV.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Times, s.
    pub t: Vec<f64>,
    /// Configurations (absolute angles for planar arms, unwrapped).
    pub q: Vec<Vec<f64>>,
    /// Velocities (in the same chart as `q`).
    pub v: Vec<Vec<f64>>,
    /// Tool positions.
    pub tool: Vec<Vec<f64>>,
    /// Joint positions base → … → tool at each sample (workspace polylines).
    pub joints: Vec<Vec<[f64; 3]>>,
    /// `V(q)`.
    pub potential: Vec<f64>,
    /// `E = ½|v|²_g + V`.
    pub energy: Vec<f64>,
    /// `Ψ(q)` (zero when unconstrained).
    pub psi: Vec<f64>,
    /// `|u|_g`.
    pub control: Vec<f64>,
    /// The tool frame's orientation error at each sample, rad (runs with an orientation
    /// target; empty otherwise).
    pub orientation_error: Vec<f64>,
    /// The CSV text of the run (`Simulation::write_csv`).
    pub csv: String,
    /// Sampled points of the constraint curve in the plane (planar constrained runs).
    pub surface_curve: Vec<[f64; 2]>,
}

/// The parameters of a scenario in words (the `parameters` entry of `summary.json`).
pub(crate) fn parameters(s: &Scenario) -> String {
    let robot = match &s.robot {
        RobotSpec::Planar {
            masses,
            lengths,
            gravity,
        } => format!(
            "planar rods m = {masses:?} kg, l = {lengths:?} m, J = m l^2/12, gravity {gravity:?} m/s^2 (compensated)"
        ),
        RobotSpec::Urdf { urdf, .. } => format!("URDF {}", urdf.display()),
    };
    let c = &s.controller;
    let t = &s.target;
    let orientation = match (&t.axis, &t.rotation, c.k_r) {
        (Some(a), _, Some(k_r)) => format!(", pointing axis {a:?} with k_r = {k_r}"),
        (None, Some(r), Some(k_r)) => format!(", orientation {r:?} with k_r = {k_r}"),
        _ => String::new(),
    };
    format!(
        "{robot}; {:?} {}, k = {}{}{orientation}",
        c.kind,
        match c.k1 {
            Some(k1) => format!("k1 = {k1}"),
            None => "no position term".to_string(),
        },
        c.k,
        match (&c.posture_stiffness, c.elbow) {
            (Some(k), Some(e)) => format!(", posture {k:?} toward the {e:?} elbow"),
            (Some(k), None) => format!(", posture {k:?} toward {:?}", c.posture_target),
            _ => String::new(),
        }
    )
}

fn opt_num(x: Option<f64>) -> serde_json::Value {
    match x {
        Some(v) if v.is_finite() => serde_json::json!(v),
        _ => serde_json::Value::Null,
    }
}

/// `(1.571, −0.5)`: a point with 3 decimals.
fn point(x: &[f64]) -> String {
    let parts: Vec<String> = x.iter().map(|v| format!("{v:.3}")).collect();
    format!("({})", parts.join(", "))
}

/// Counts per kind in order of first appearance: `[(Kind::Minimum, 2), (Kind::Saddle(1), 1)]`.
pub fn kind_counts<'a>(kinds: impl IntoIterator<Item = &'a Kind>) -> Vec<(Kind, usize)> {
    let mut counts: Vec<(Kind, usize)> = Vec::new();
    for k in kinds {
        match counts.iter_mut().find(|(c, _)| c == k) {
            Some((_, n)) => *n += 1,
            None => counts.push((*k, 1)),
        }
    }
    counts
}

impl RunReport {
    /// The row of `summary.json`: `name`, `x_d`, `final_q`, `final_tool`, `final_error`,
    /// `final_orientation_error` (rad; null without an orientation target),
    /// `target_distance` (null for a reachable target),
    /// `settling_time`, `max_constraint_drift` (null if unconstrained), `energy_monotone`,
    /// `equilibria` (each with `q`, `tool`, `morse_index`, `kind`, `spurious`, `outside_range`:
    /// the prismatic coordinates beyond their searched range; every one found),
    /// `equilibrium_counts` (per kind), `components` (each with `dimension`, `morse_index`,
    /// `value`, `spurious` and its `members`, indices into `equilibria`), `hypotheses` (each failure with its sentence and all its
    /// points), `liftoff_times`, `touchdown_times` and `impact_energy_lost` (s, s and J per
    /// impact, for a one-sided contact; null otherwise), plus `error` (null for a valid run),
    /// `notes`, `parameters` and `real` (null for the ideal loop; else `saturated_fraction`,
    /// `joint_saturated_fraction`, `limit_crossings` with `t`, `joint`, `name`, `bound`,
    /// `dissipated_energy`, `actuator_work`, `energy_residual`, `control_samples`).
    pub fn summary_json(&self) -> serde_json::Value {
        let eq: Vec<serde_json::Value> = self
            .equilibria
            .iter()
            .map(|e| {
                serde_json::json!({
                    "q": e.q, "tool": e.tool, "morse_index": e.morse_index,
                    "kind": e.kind.to_string(), "spurious": e.spurious,
                    "outside_range": e.outside_range,
                })
            })
            .collect();
        let counts: serde_json::Map<String, serde_json::Value> =
            kind_counts(self.equilibria.iter().map(|e| &e.kind))
                .into_iter()
                .map(|(k, n)| (k.to_string(), serde_json::json!(n)))
                .collect();
        let components: Vec<serde_json::Value> = self
            .components
            .iter()
            .map(|c| {
                serde_json::json!({
                    "dimension": c.dimension, "morse_index": c.morse_index,
                    "value": opt_num(Some(c.value)), "spurious": c.spurious,
                    "members": c.members,
                })
            })
            .collect();
        let hypotheses: Vec<serde_json::Value> = self
            .hypotheses
            .iter()
            .map(|f| serde_json::json!({"summary": f.summary, "points": f.points}))
            .collect();
        serde_json::json!({
            "name": self.name,
            "x_d": self.x_d,
            "final_q": self.final_q,
            "final_tool": self.final_tool,
            "final_error": opt_num(self.final_error),
            "final_orientation_error": opt_num(self.final_orientation_error),
            "target_distance": opt_num(self.target_distance),
            "settling_time": opt_num(self.settling_time),
            "max_constraint_drift": opt_num(self.max_constraint_drift),
            "energy_monotone": self.energy_monotone,
            "equilibria": eq,
            "equilibrium_counts": counts,
            "components": components,
            "hypotheses": hypotheses,
            "liftoff_times": self.contact.as_ref().map(|c| &c.liftoff_times),
            "touchdown_times": self.contact.as_ref().map(|c| &c.touchdown_times),
            "impact_energy_lost": self.contact.as_ref().map(|c| &c.energy_lost),
            "error": self.error,
            "notes": self.notes,
            "parameters": self.parameters,
            "real": self.real.as_ref().map(RealReport::json),
        })
    }

    /// The printed findings of the run, one line each, prefixed by the run's name: the notes,
    /// the equilibria as counts per kind with at most [`EXAMPLES`] spurious ones, and the
    /// failed hypotheses (each sentence names at most a few points). The full lists are in
    /// [`RunReport::summary_json`].
    pub fn findings(&self) -> Vec<String> {
        let name = &self.name;
        // reported configurations: the paper's absolute angles θ for planar arms
        let q = if self.x_d.len() == 2 { "θ" } else { "q" };
        let mut out: Vec<String> = self.notes.iter().map(|n| format!("{name}: {n}")).collect();
        if let Some(r) = &self.real {
            out.push(format!("{name}: {}", r.describe()));
        }
        if !self.equilibria.is_empty() {
            let counts: Vec<String> = kind_counts(self.equilibria.iter().map(|e| &e.kind))
                .into_iter()
                .map(|(k, n)| format!("{n} {k}"))
                .collect();
            let mut line = format!(
                "{name}: {} equilibria ({})",
                self.equilibria.len(),
                counts.join(", ")
            );
            if self.components.is_empty() {
                let spurious: Vec<&EquilibriumRow> =
                    self.equilibria.iter().filter(|e| e.spurious).collect();
                if !spurious.is_empty() {
                    let _ = write!(line, ", {} spurious", spurious.len());
                    let examples: Vec<String> = spurious
                        .iter()
                        .take(EXAMPLES)
                        .map(|e| format!("{q} = {} ({})", point(&e.q), e.kind))
                        .collect();
                    let more = if spurious.len() > EXAMPLES {
                        ", …"
                    } else {
                        ""
                    };
                    let _ = write!(line, ": {}{more}", examples.join("; "));
                }
                out.push(line);
            } else {
                // isolated points are in the counts; manifolds (or joined samples) get a line
                let extended: Vec<&ComponentRow> = self
                    .components
                    .iter()
                    .filter(|c| c.dimension > 0 || c.members.len() > 1)
                    .collect();
                let _ = write!(
                    line,
                    " in {} connected component(s), {} of them isolated points",
                    self.components.len(),
                    self.components.len() - extended.len()
                );
                out.push(line);
                for (k, c) in extended.iter().take(COMPONENTS_PRINTED).enumerate() {
                    let example = c
                        .members
                        .first()
                        .and_then(|&i| self.equilibria.get(i))
                        .map(|e| format!(", e.g. {q} = {}", point(&e.q)))
                        .unwrap_or_default();
                    out.push(format!(
                        "{name}: component {}: {}{example}",
                        k + 1,
                        c.describe()
                    ));
                }
                if extended.len() > COMPONENTS_PRINTED {
                    out.push(format!(
                        "{name}: … and {} more component(s) (summary.json)",
                        extended.len() - COMPONENTS_PRINTED
                    ));
                }
            }
        }
        let chart = if self.x_d.len() == 2 {
            " (q in relative joint angles)"
        } else {
            ""
        };
        for f in &self.hypotheses {
            out.push(format!("{name}: hypothesis fails{chart}: {}", f.summary));
        }
        out
    }

    /// The number of spurious equilibria, a connected manifold of them counted once (the
    /// number of spurious points where the analysis did not group them).
    pub fn spurious_components(&self) -> usize {
        if self.components.is_empty() {
            self.equilibria.iter().filter(|e| e.spurious).count()
        } else {
            self.components.iter().filter(|c| c.spurious).count()
        }
    }

    /// One row of the printed table: target, final tool error, settling time to the tolerance,
    /// max |Ψ|, whether E was non-increasing, and the number of spurious equilibria (connected
    /// components of them).
    pub fn table_row(&self) -> String {
        let num = |x: Option<f64>, prec: usize| match x {
            Some(v) => format!("{v:.prec$e}"),
            None => "-".into(),
        };
        let target: Vec<String> = self.x_d.iter().map(|x| format!("{x}")).collect();
        match &self.error {
            Some(e) => format!(
                "{:<24} ({:<10}) INVALID SETUP: {e}",
                self.name,
                target.join(", ")
            ),
            None => format!(
                "{:<24} ({:<10}) {:>10} {:>10} {:>10} {:>8} {:>9}",
                self.name,
                target.join(", "),
                num(self.final_error, 2),
                self.settling_time
                    .map_or("never".into(), |t| format!("{t:.2} s")),
                num(self.max_constraint_drift, 1),
                match self.energy_monotone {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "-",
                },
                self.spurious_components(),
            ),
        }
    }

    /// The header matching [`RunReport::table_row`].
    pub fn table_header() -> String {
        format!(
            "{:<24} ({:<10}) {:>10} {:>10} {:>10} {:>8} {:>9}",
            "run", "target", "error [m]", "settling", "max|Psi|", "E down", "spurious"
        )
    }
}
