//! Scenario files: one closed-loop run described in TOML (robot, controller and gains, target,
//! surface, initial state, horizon, integrator and tolerances), parsed, validated and run on the
//! same code path as `covariant reproduce`.
//!
//! ```toml
//! name = "simulation-1"
//!
//! [robot]                 # planar rods (the paper's arm) ...
//! kind = "planar"
//! masses = [1.0, 1.0]
//! lengths = [0.5, 0.5]
//! gravity = [0.0, -9.81, 0.0]
//! # ... or kind = "urdf", urdf = "robot.urdf", tool_link = "link6", tool_offset = [0, 0, 0.1]
//!
//! [controller]
//! kind = "regulator"      # "regulator" (Theorem 3.2), "constrained" (3.4) or "lyapunov"
//! k1 = 200.0
//! k = 30.0
//! # lyapunov: posture_stiffness = [0.0, 50.0] with posture_target = [...] or elbow = "up"
//!
//! [target]
//! x = [0.0, 0.6]
//!
//! # [surface]            # required by "constrained"
//! # kind = "ellipse"      # "line"/"plane", "circle"/"sphere", "ellipse"/"ellipsoid"
//! # center = [0.0, 0.0]
//! # semi_axes = [0.3, 0.6]
//!
//! [initial]
//! q = [0.0, 0.0]          # planar arms: the paper's absolute angles unless angles = "relative"
//! v = [0.0, 0.0]
//!
//! [simulation]
//! horizon = 10.0
//! sample_dt = 0.01
//! integrator = "dopri5"   # or "rk4" with step = 1e-3
//! rtol = 1e-10
//! ```
//!
//! Angles reported by a run are the paper's absolute link angles for planar arms
//! (`θₖ = q₁ + … + qₖ`, wrapped to `(-π, π]`) and the joint coordinates for URDF chains.

use covariant_control::{
    ConstrainedRegulator, ControlError, Ellipsoid, Plane, Posture, SimOptions, Simulation, Sphere,
    Surface, Tool, ToolRegulator, simulate,
};
use covariant_geom::chart::wrap_angle;
use covariant_geom::integrate::{Adaptive, Method};
use covariant_geom::{Real, SmoothMap, Transition};
use covariant_mechanics::sample_models::planar_rods;
use covariant_mechanics::urdf::UrdfModel;
use covariant_mechanics::{AbsoluteFromRelative, Chain, KineticMetric, Lagrangian, LinkState};
use nalgebra::{SVector, Vector3};
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};

/// A scenario file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The run's name (used for output file names).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// The robot.
    pub robot: RobotSpec,
    /// The controller and its gains.
    pub controller: ControllerSpec,
    /// The tool target.
    pub target: TargetSpec,
    /// The constraint surface (constrained controllers only).
    #[serde(default)]
    pub surface: Option<SurfaceSpec>,
    /// The initial state.
    pub initial: InitialSpec,
    /// Horizon, integrator and tolerances.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Post-run analysis.
    #[serde(default)]
    pub analysis: AnalysisSpec,
}

/// The robot of a scenario.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
pub enum RobotSpec {
    /// A planar arm of uniform rods in the x-y plane (the tool at the far end of the last rod).
    Planar {
        /// Rod masses, kg.
        masses: Vec<f64>,
        /// Rod lengths, m.
        lengths: Vec<f64>,
        /// Gravity, m/s² (default `(0, -9.81, 0)`).
        #[serde(default = "planar_gravity")]
        gravity: [f64; 3],
    },
    /// A serial chain from a URDF file (the tool a point on a link, in 3-D).
    Urdf {
        /// Path of the URDF file, relative to the scenario file.
        urdf: PathBuf,
        /// The link carrying the tool (default: the last link).
        #[serde(default)]
        tool_link: Option<String>,
        /// The tool point in that link's frame, m.
        #[serde(default)]
        tool_offset: [f64; 3],
        /// Gravity, m/s² (default `(0, 0, -9.81)`).
        #[serde(default = "spatial_gravity")]
        gravity: [f64; 3],
    },
}

fn planar_gravity() -> [f64; 3] {
    [0.0, -9.81, 0.0]
}

fn spatial_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// The controller of a scenario.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Which law.
    pub kind: ControllerKind,
    /// Stiffness `k₁` of `V = k₁/2 |x − x_d|²`.
    pub k1: f64,
    /// Damping `k`.
    pub k: f64,
    /// Posture stiffnesses `kᵢ` (Lyapunov variant), one per joint.
    #[serde(default)]
    pub posture_stiffness: Option<Vec<f64>>,
    /// Posture targets `qᵢ*` in relative joint angles (Lyapunov variant).
    #[serde(default)]
    pub posture_target: Option<Vec<f64>>,
    /// For a two-link planar arm: the elbow branch whose relative angle becomes the posture
    /// target (`δ_d` of the paper's variant), instead of `posture_target`.
    #[serde(default)]
    pub elbow: Option<Elbow>,
    /// Baumgarte stabilization `[α, β]` of the constraint (constrained only).
    #[serde(default)]
    pub baumgarte: Option<[f64; 2]>,
}

/// The control laws.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Theorem 3.2: `u = grad U − k v − grad V`.
    Regulator,
    /// Theorem 3.4: `u = u⊥ − k P v − P grad V` on a surface.
    Constrained,
    /// The Lyapunov variant: the regulator with a posture term.
    Lyapunov,
}

/// An elbow branch of the two-link arm.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Elbow {
    /// `θ₂ − θ₁ > 0`.
    Up,
    /// `θ₂ − θ₁ < 0`.
    Down,
}

/// The target.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// `x_d` (2 entries for planar arms, 3 for URDF chains).
    pub x: Vec<f64>,
}

/// A built-in surface `Φ⁻¹(0)`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSpec {
    /// `line`/`plane`, `circle`/`sphere` or `ellipse`/`ellipsoid`.
    pub kind: String,
    /// Centre (sphere, ellipsoid).
    #[serde(default)]
    pub center: Option<Vec<f64>>,
    /// Radius (sphere).
    #[serde(default)]
    pub radius: Option<f64>,
    /// Semi-axes (ellipsoid).
    #[serde(default)]
    pub semi_axes: Option<Vec<f64>>,
    /// Normal (plane).
    #[serde(default)]
    pub normal: Option<Vec<f64>>,
    /// Offset `c` of `n · x = c` (plane).
    #[serde(default)]
    pub offset: Option<f64>,
}

/// The initial state.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Configuration.
    pub q: Vec<f64>,
    /// Velocity (default zero).
    #[serde(default)]
    pub v: Option<Vec<f64>>,
    /// `absolute` (default for planar arms: the paper's θ) or `relative` joint angles.
    #[serde(default)]
    pub angles: Option<AngleKind>,
}

/// How planar arm angles are given.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum AngleKind {
    /// Link angles from the horizontal (the paper's θ).
    Absolute,
    /// Joint angles relative to the previous link.
    Relative,
}

/// Horizon, integrator and tolerances.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// Simulated time, s.
    pub horizon: f64,
    /// Output sampling interval, s.
    pub sample_dt: f64,
    /// `dopri5` or `rk4`.
    pub integrator: String,
    /// Relative tolerance (dopri5).
    pub rtol: f64,
    /// Absolute tolerance (dopri5; default `rtol / 100`).
    pub atol: Option<f64>,
    /// Step (rk4).
    pub step: f64,
    /// Project onto the constraint after each step.
    pub project: bool,
    /// Tolerance on `Ψ(q₀)` and `dΨ(v₀)` for a constrained start.
    pub start_tol: f64,
    /// Settling tolerance on `|x − x_d|`, m.
    pub settle_tol: f64,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        SimulationSpec {
            horizon: 10.0,
            sample_dt: 0.01,
            integrator: "dopri5".into(),
            rtol: 1e-10,
            atol: None,
            step: 1e-3,
            project: false,
            start_tol: 1e-9,
            settle_tol: 1e-3,
        }
    }
}

/// Post-run analysis.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisSpec {
    /// Find and classify the closed loop's equilibria.
    pub equilibria: bool,
    /// Multi-start grid size per angle for the equilibrium search.
    pub grid: usize,
}

impl Default for AnalysisSpec {
    fn default() -> Self {
        AnalysisSpec {
            equilibria: true,
            grid: 12,
        }
    }
}

/// A scenario that cannot be read or run, naming the field at fault.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        message: String,
    },
    /// The TOML is malformed or a field has the wrong type or name (toml's message names it).
    Parse(String),
    /// A field has an inconsistent or invalid value.
    Invalid {
        /// The field, e.g. `controller.k1`.
        field: String,
        /// Why.
        reason: String,
    },
    /// The run itself failed (an invalid setup, a singular constraint, a failed integration).
    Run(String),
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Io { path, message } => write!(f, "{}: {message}", path.display()),
            ScenarioError::Parse(m) => write!(f, "{m}"),
            ScenarioError::Invalid { field, reason } => write!(f, "field `{field}`: {reason}"),
            ScenarioError::Run(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for ScenarioError {}

impl From<ControlError> for ScenarioError {
    fn from(e: ControlError) -> Self {
        ScenarioError::Run(e.to_string())
    }
}

fn invalid(field: &str, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

impl Scenario {
    /// Parses a scenario from TOML text.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] naming the offending key.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string().trim().to_string()))
    }

    /// Reads a scenario file; a relative URDF path is resolved against the file's folder.
    ///
    /// # Errors
    /// I/O and parse errors.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: path.into(),
            message: e.to_string(),
        })?;
        let mut s = Scenario::from_toml(&text)
            .map_err(|e| ScenarioError::Parse(format!("{}: {e}", path.display())))?;
        if let RobotSpec::Urdf { urdf, .. } = &mut s.robot
            && urdf.is_relative()
            && let Some(dir) = path.parent()
        {
            *urdf = dir.join(&*urdf);
        }
        Ok(s)
    }
}

/// A built-in surface in `R^D`, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnySurface<const D: usize> {
    /// A plane (line).
    Plane(Plane<D>),
    /// A sphere (circle).
    Sphere(Sphere<D>),
    /// An ellipsoid (ellipse).
    Ellipsoid(Ellipsoid<D>),
}

impl<const D: usize> Surface<D> for AnySurface<D> {
    fn phi<T: Real>(&self, x: &SVector<T, D>) -> T {
        match self {
            AnySurface::Plane(s) => s.phi(x),
            AnySurface::Sphere(s) => s.phi(x),
            AnySurface::Ellipsoid(s) => s.phi(x),
        }
    }
}

fn vector<const D: usize>(field: &str, x: &[f64]) -> Result<SVector<f64, D>, ScenarioError> {
    if x.len() != D {
        return Err(invalid(
            field,
            format!("expected {D} numbers, got {}", x.len()),
        ));
    }
    if !x.iter().all(|v| v.is_finite()) {
        return Err(invalid(field, "numbers must be finite"));
    }
    Ok(SVector::from_column_slice(x))
}

impl SurfaceSpec {
    fn build<const D: usize>(&self) -> Result<AnySurface<D>, ScenarioError> {
        let need = |name: &str| invalid(&format!("surface.{name}"), "missing");
        let center = |s: &Self| -> Result<SVector<f64, D>, ScenarioError> {
            match &s.center {
                Some(c) => vector::<D>("surface.center", c),
                None => Ok(SVector::zeros()),
            }
        };
        let err = |field: &str, e: ControlError| invalid(field, e.to_string());
        match self.kind.as_str() {
            "line" | "plane" => {
                let n = vector::<D>(
                    "surface.normal",
                    self.normal.as_ref().ok_or(need("normal"))?,
                )?;
                Plane::new(n, self.offset.unwrap_or(0.0))
                    .map(AnySurface::Plane)
                    .map_err(|e| err("surface.normal", e))
            }
            "circle" | "sphere" => {
                let r = self.radius.ok_or(need("radius"))?;
                Sphere::new(center(self)?, r)
                    .map(AnySurface::Sphere)
                    .map_err(|e| err("surface.radius", e))
            }
            "ellipse" | "ellipsoid" => {
                let a = vector::<D>(
                    "surface.semi_axes",
                    self.semi_axes.as_ref().ok_or(need("semi_axes"))?,
                )?;
                Ellipsoid::new(center(self)?, a)
                    .map(AnySurface::Ellipsoid)
                    .map_err(|e| err("surface.semi_axes", e))
            }
            other => Err(invalid(
                "surface.kind",
                format!(
                    "unknown surface `{other}` (line, plane, circle, sphere, ellipse, ellipsoid)"
                ),
            )),
        }
    }
}

/// One equilibrium of the closed loop, as reported.
#[derive(Clone, Debug, PartialEq)]
pub struct EquilibriumRow {
    /// Configuration (absolute angles for planar arms), wrapped.
    pub q: Vec<f64>,
    /// Tool position.
    pub tool: Vec<f64>,
    /// Morse index (number of descending directions).
    pub morse_index: usize,
    /// `minimum`, `saddle (index i)`, `maximum` or `degenerate`.
    pub kind: String,
    /// Whether the tool is not at the target there.
    pub spurious: bool,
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
    /// Final configuration (absolute angles for planar arms, wrapped to (-π, π]).
    pub final_q: Vec<f64>,
    /// Final tool position.
    pub final_tool: Vec<f64>,
    /// `|x − x_d|` at the end of the horizon.
    pub final_error: Option<f64>,
    /// First time after which `|x − x_d|` stays below the settling tolerance.
    pub settling_time: Option<f64>,
    /// `max |Ψ|` (constrained runs only).
    pub max_constraint_drift: Option<f64>,
    /// Whether `E` was non-increasing.
    pub energy_monotone: Option<bool>,
    /// The closed loop's equilibria (critical points of `V`, or of `V|N`).
    pub equilibria: Vec<EquilibriumRow>,
    /// The sampled trajectory (empty for an invalid setup).
    pub trajectory: Trajectory,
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
    /// The CSV text of the run (`Simulation::write_csv`).
    pub csv: String,
    /// Sampled points of the constraint curve in the plane (planar constrained runs).
    pub surface_curve: Vec<[f64; 2]>,
}

/// Runs a scenario. Invalid setups (a start off the surface, a vanishing constraint gradient at
/// the start, …) are reported in [`RunReport::error`], not as an `Err`.
///
/// # Errors
/// Only a scenario that cannot be built at all (bad field values, an unreadable URDF, an
/// unsupported number of joints).
pub fn run(s: &Scenario) -> Result<RunReport, ScenarioError> {
    match &s.robot {
        RobotSpec::Planar {
            masses, lengths, ..
        } => {
            if masses.len() != lengths.len() {
                return Err(invalid(
                    "robot.lengths",
                    format!("{} lengths for {} masses", lengths.len(), masses.len()),
                ));
            }
            let chain =
                planar_rods(masses, lengths).map_err(|e| invalid("robot.masses", e.to_string()))?;
            match chain.dof() {
                1 => run_typed::<1, 2>(s, chain),
                2 => run_typed::<2, 2>(s, chain),
                3 => run_typed::<3, 2>(s, chain),
                4 => run_typed::<4, 2>(s, chain),
                n => Err(invalid(
                    "robot.masses",
                    format!("planar arms of 1 to 4 links are supported, got {n}"),
                )),
            }
        }
        RobotSpec::Urdf { urdf, .. } => {
            let model = UrdfModel::from_urdf_file(urdf)
                .map_err(|e| invalid("robot.urdf", e.to_string()))?;
            let chain = model.chain.clone();
            match chain.dof() {
                1 => run_typed::<1, 3>(s, chain),
                2 => run_typed::<2, 3>(s, chain),
                3 => run_typed::<3, 3>(s, chain),
                4 => run_typed::<4, 3>(s, chain),
                5 => run_typed::<5, 3>(s, chain),
                6 => run_typed::<6, 3>(s, chain),
                7 => run_typed::<7, 3>(s, chain),
                n => Err(invalid(
                    "robot.urdf",
                    format!("chains of 1 to 7 joints are supported, got {n}"),
                )),
            }
        }
    }
}

fn tool_for<const N: usize, const D: usize>(
    s: &Scenario,
    chain: Chain,
) -> Result<Tool<N, D>, ScenarioError> {
    match &s.robot {
        RobotSpec::Planar { .. } => {
            Tool::end_of_planar_arm(&chain).map_err(|e| invalid("robot", e.to_string()))
        }
        RobotSpec::Urdf {
            urdf,
            tool_link,
            tool_offset,
            ..
        } => {
            let model = UrdfModel::from_urdf_file(urdf)
                .map_err(|e| invalid("robot.urdf", e.to_string()))?;
            let offset = Vector3::from_column_slice(tool_offset);
            let (link, offset) = match tool_link {
                None => (chain.dof() - 1, offset),
                Some(name) => {
                    let frame = model.frame(name).ok_or_else(|| {
                        invalid("robot.tool_link", format!("no link named `{name}`"))
                    })?;
                    let link = frame.link.ok_or_else(|| {
                        invalid("robot.tool_link", format!("`{name}` is fixed to the base"))
                    })?;
                    (link, frame.point_in_link(&offset))
                }
            };
            Tool::new(&chain, link, offset).map_err(|e| invalid("robot.tool_link", e.to_string()))
        }
    }
}

fn gravity(s: &Scenario) -> Vector3<f64> {
    match &s.robot {
        RobotSpec::Planar { gravity, .. } | RobotSpec::Urdf { gravity, .. } => {
            Vector3::from_column_slice(gravity)
        }
    }
}

fn is_planar(s: &Scenario) -> bool {
    matches!(s.robot, RobotSpec::Planar { .. })
}

/// Relative joint angles from the scenario's initial angles.
fn to_relative<const N: usize>(s: &Scenario, q: SVector<f64, N>) -> SVector<f64, N> {
    if is_planar(s) && s.initial.angles != Some(AngleKind::Relative) {
        AbsoluteFromRelative::<N>.inverse(&q)
    } else {
        q
    }
}

/// The reported angles: absolute link angles for planar arms.
fn reported<const N: usize>(s: &Scenario, q: &SVector<f64, N>) -> SVector<f64, N> {
    if is_planar(s) {
        AbsoluteFromRelative::<N>.value(q)
    } else {
        *q
    }
}

fn method(spec: &SimulationSpec) -> Result<Method, ScenarioError> {
    match spec.integrator.as_str() {
        "dopri5" => {
            if !(spec.rtol.is_finite() && spec.rtol > 0.0) {
                return Err(invalid("simulation.rtol", "must be positive"));
            }
            Ok(Method::Dopri5(Adaptive {
                rtol: spec.rtol,
                atol: spec.atol.unwrap_or(spec.rtol * 1e-2),
                h0: None,
                h_max: f64::INFINITY,
                h_min: 1e-14,
                max_steps: 50_000_000,
            }))
        }
        "rk4" => {
            if !(spec.step.is_finite() && spec.step > 0.0) {
                return Err(invalid("simulation.step", "must be positive"));
            }
            Ok(Method::Rk4 { step: spec.step })
        }
        other => Err(invalid(
            "simulation.integrator",
            format!("unknown integrator `{other}` (dopri5, rk4)"),
        )),
    }
}

/// The two-link closed-form elbow angle `q₂ = ±acos((|x|² − l₁² − l₂²) / (2 l₁ l₂))`.
fn elbow_angle(lengths: &[f64], x: &[f64], elbow: Elbow) -> Result<f64, ScenarioError> {
    let (l1, l2) = (lengths[0], lengths[1]);
    let r2 = x[0] * x[0] + x[1] * x[1];
    let c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if !(-1.0..=1.0).contains(&c) {
        return Err(invalid(
            "target.x",
            format!(
                "outside the workspace {} <= |x| <= {} of the two-link arm",
                (l1 - l2).abs(),
                l1 + l2
            ),
        ));
    }
    let q2 = c.acos();
    Ok(match elbow {
        Elbow::Up => q2,
        Elbow::Down => -q2,
    })
}

fn regulator<const N: usize, const D: usize>(
    s: &Scenario,
    tool: Tool<N, D>,
) -> Result<ToolRegulator<N, D>, ScenarioError> {
    let c = &s.controller;
    let target = vector::<D>("target.x", &s.target.x)?;
    let field = |e: ControlError| match &e {
        ControlError::InvalidParameter { name, .. } => {
            invalid(&format!("controller.{name}"), e.to_string())
        }
        _ => invalid("controller", e.to_string()),
    };
    let reg = ToolRegulator::new(tool, target, c.k1, c.k).map_err(field)?;
    if c.kind != ControllerKind::Lyapunov {
        if c.posture_stiffness.is_some() || c.posture_target.is_some() || c.elbow.is_some() {
            return Err(invalid(
                "controller.posture_stiffness",
                "posture terms belong to kind = \"lyapunov\"",
            ));
        }
        return Ok(reg);
    }
    let stiffness = vector::<N>(
        "controller.posture_stiffness",
        c.posture_stiffness
            .as_ref()
            .ok_or_else(|| invalid("controller.posture_stiffness", "required by lyapunov"))?,
    )?;
    let target_q = match (&c.posture_target, c.elbow, &s.robot) {
        (Some(t), None, _) => vector::<N>("controller.posture_target", t)?,
        (None, Some(elbow), RobotSpec::Planar { lengths, .. }) if N == 2 => {
            let mut t = SVector::<f64, N>::zeros();
            t[1] = elbow_angle(lengths, &s.target.x, elbow)?;
            t
        }
        (None, Some(_), _) => {
            return Err(invalid(
                "controller.elbow",
                "elbow branches are defined for the two-link planar arm only",
            ));
        }
        _ => {
            return Err(invalid(
                "controller.posture_target",
                "give exactly one of posture_target and elbow",
            ));
        }
    };
    let posture = Posture::new(stiffness, target_q).map_err(field)?;
    Ok(reg.with_posture(posture))
}

fn run_typed<const N: usize, const D: usize>(
    s: &Scenario,
    chain: Chain,
) -> Result<RunReport, ScenarioError> {
    let system = Lagrangian::<N>::new(chain.clone(), gravity(s))
        .map_err(|e| invalid("robot.gravity", e.to_string()))?;
    let tool = tool_for::<N, D>(s, chain)?;
    let reg = regulator(s, tool)?;
    let q0 = to_relative(s, vector::<N>("initial.q", &s.initial.q)?);
    let v0_given = match &s.initial.v {
        Some(v) => vector::<N>("initial.v", v)?,
        None => SVector::zeros(),
    };
    // velocities transform like the angles (the chart change is linear)
    let v0 = to_relative(s, v0_given);
    let spec = &s.simulation;
    if !(spec.horizon.is_finite() && spec.horizon > 0.0) {
        return Err(invalid("simulation.horizon", "must be positive"));
    }
    if !(spec.sample_dt.is_finite() && spec.sample_dt > 0.0) {
        return Err(invalid("simulation.sample_dt", "must be positive"));
    }
    let options = SimOptions {
        method: method(spec)?,
        sample_dt: spec.sample_dt,
        project: spec.project,
        start_tol: spec.start_tol,
        settle_tol: spec.settle_tol,
    };
    let mut report = RunReport {
        name: s.name.clone(),
        x_d: s.target.x.clone(),
        parameters: parameters(s),
        error: None,
        notes: Vec::new(),
        final_q: Vec::new(),
        final_tool: Vec::new(),
        final_error: None,
        settling_time: None,
        max_constraint_drift: None,
        energy_monotone: None,
        equilibria: Vec::new(),
        trajectory: Trajectory::default(),
    };
    let result: Result<Simulation<N, D>, ControlError> = match s.controller.kind {
        ControllerKind::Regulator | ControllerKind::Lyapunov => {
            if s.surface.is_some() {
                return Err(invalid(
                    "surface",
                    "a surface needs controller.kind = \"constrained\"",
                ));
            }
            simulate(&system, &reg, &q0, &v0, spec.horizon, &options)
        }
        ControllerKind::Constrained => {
            let surface = s
                .surface
                .as_ref()
                .ok_or_else(|| invalid("surface", "required by controller.kind = \"constrained\""))?
                .build::<D>()?;
            let mut ctrl = ConstrainedRegulator::new(reg.clone(), surface);
            if let Some([a, b]) = s.controller.baumgarte {
                ctrl = ctrl
                    .with_stabilization(a, b)
                    .map_err(|e| invalid("controller.baumgarte", e.to_string()))?;
            }
            if D == 2 {
                report.trajectory.surface_curve = sample_curve(&surface);
            }
            let phi_target = surface.phi(&reg.target);
            if phi_target.is_nan() || phi_target.abs() > 1e-9 {
                report.notes.push(format!(
                    "the target {:?} is not on the surface (Phi(x_d) = {phi_target:.3e}), so \
                     Theorem 3.4 does not apply",
                    s.target.x
                ));
            }
            simulate(&system, &ctrl, &q0, &v0, spec.horizon, &options)
        }
    };
    if s.analysis.equilibria {
        analyze_equilibria(s, system.metric(), &reg, &mut report)?;
    }
    let sim = match result {
        Ok(sim) => sim,
        Err(e) => {
            report.error = Some(e.to_string());
            return Ok(report);
        }
    };
    let last = sim.last();
    report.final_q = reported(s, &last.q)
        .iter()
        .map(|&x| wrap_if(s, x))
        .collect();
    report.final_tool = last.tool.iter().copied().collect();
    report.final_error = Some(sim.final_error());
    report.settling_time = sim.settling();
    report.max_constraint_drift = sim.max_constraint_drift();
    report.energy_monotone = Some(sim.energy_monotone());
    report.trajectory = trajectory(
        s,
        &system,
        &reg,
        &sim,
        std::mem::take(&mut report.trajectory.surface_curve),
    );
    Ok(report)
}

fn wrap_if(s: &Scenario, x: f64) -> f64 {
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

fn trajectory<const N: usize, const D: usize>(
    s: &Scenario,
    system: &Lagrangian<N>,
    reg: &ToolRegulator<N, D>,
    sim: &Simulation<N, D>,
    surface_curve: Vec<[f64; 2]>,
) -> Trajectory {
    let mut tr = Trajectory {
        surface_curve,
        ..Trajectory::default()
    };
    for sample in &sim.samples {
        tr.t.push(sample.t);
        tr.q.push(reported(s, &sample.q).iter().copied().collect());
        tr.v.push(reported(s, &sample.v).iter().copied().collect());
        tr.tool.push(sample.tool.iter().copied().collect());
        let links: [LinkState<f64>; N] = system.metric().links(&sample.q);
        let mut poly = vec![[0.0; 3]];
        poly.extend(
            links
                .iter()
                .skip(1)
                .map(|l| [l.position[0], l.position[1], l.position[2]]),
        );
        let x = reg.tool.on(system.metric()).value(&sample.q);
        let mut tip = [0.0; 3];
        for (i, t) in tip.iter_mut().enumerate().take(D) {
            *t = x[i];
        }
        if D == 2 {
            // planar: the tool lies in the arm's plane
            tip[2] = links[N - 1].position[2];
        }
        poly.push(tip);
        tr.joints.push(poly);
        tr.potential.push(sample.potential);
        tr.energy.push(sample.energy);
        tr.psi.push(sample.psi);
        tr.control.push(sample.control);
    }
    let mut csv = Vec::new();
    if sim.write_csv(&mut csv).is_ok() {
        tr.csv = String::from_utf8(csv).unwrap_or_default();
    }
    tr
}

fn parameters(s: &Scenario) -> String {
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
    format!(
        "{robot}; {:?} k1 = {}, k = {}{}",
        c.kind,
        c.k1,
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

impl RunReport {
    /// The row of `summary.json`: `name`, `x_d`, `final_q`, `final_tool`, `final_error`,
    /// `settling_time`, `max_constraint_drift` (null if unconstrained), `energy_monotone`,
    /// `equilibria` (each with `q`, `tool`, `morse_index`, `kind`, `spurious`), plus `error` (null for
    /// a valid run), `notes` and `parameters`.
    pub fn summary_json(&self) -> serde_json::Value {
        let eq: Vec<serde_json::Value> = self
            .equilibria
            .iter()
            .map(|e| {
                serde_json::json!({
                    "q": e.q, "tool": e.tool, "morse_index": e.morse_index, "kind": e.kind,
                    "spurious": e.spurious,
                })
            })
            .collect();
        serde_json::json!({
            "name": self.name,
            "x_d": self.x_d,
            "final_q": self.final_q,
            "final_tool": self.final_tool,
            "final_error": opt_num(self.final_error),
            "settling_time": opt_num(self.settling_time),
            "max_constraint_drift": opt_num(self.max_constraint_drift),
            "energy_monotone": self.energy_monotone,
            "equilibria": eq,
            "error": self.error,
            "notes": self.notes,
            "parameters": self.parameters,
        })
    }

    /// One row of the printed table: target, final tool error, settling time to the tolerance,
    /// max |Ψ|, whether E was non-increasing, and the number of spurious equilibria.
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
                self.equilibria.iter().filter(|e| e.spurious).count(),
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

/// The paper's runs, as shipped in `app/scenarios/` (embedded, so `reproduce` runs from any
/// folder), in the order of the paper.
pub const PAPER_SCENARIOS: [(&str, &str); 6] = [
    (
        "simulation-1.toml",
        include_str!("../scenarios/simulation-1.toml"),
    ),
    (
        "simulation-2.toml",
        include_str!("../scenarios/simulation-2.toml"),
    ),
    (
        "constrained-as-printed.toml",
        include_str!("../scenarios/constrained-as-printed.toml"),
    ),
    (
        "constrained-consistent.toml",
        include_str!("../scenarios/constrained-consistent.toml"),
    ),
    (
        "lyapunov-elbow-up.toml",
        include_str!("../scenarios/lyapunov-elbow-up.toml"),
    ),
    (
        "lyapunov-elbow-down.toml",
        include_str!("../scenarios/lyapunov-elbow-down.toml"),
    ),
];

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
    pub fn name(self) -> &'static str {
        match self {
            Outcome::ElbowUp => "elbow-up",
            Outcome::ElbowDown => "elbow-down",
            Outcome::Spurious => "spurious",
            Outcome::Unsettled => "unsettled",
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

impl BasinMap {
    /// The start of cell `(i, j)` in absolute angles.
    pub fn start(&self, i: usize, j: usize) -> [f64; 2] {
        let c = |k: usize| {
            -std::f64::consts::PI + 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / self.grid as f64
        };
        [c(j), c(i)]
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
/// over all cores, and classifies where each ends: at `x_d` on either elbow branch, at a
/// spurious equilibrium, or unsettled (speed above `1e-3` at the horizon). `rtol`, if given,
/// replaces the scenario's integration tolerance (a map needs only where each start ends).
///
/// # Errors
/// A scenario that is not a two-link planar arm, or cannot be built.
pub fn basins(s: &Scenario, grid: usize, rtol: Option<f64>) -> Result<BasinMap, ScenarioError> {
    use rayon::prelude::*;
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
    let tol = s.simulation.settle_tol;
    let mut probe = s.clone();
    probe.analysis.equilibria = false;
    probe.simulation.sample_dt = probe.simulation.horizon;
    if let Some(rtol) = rtol {
        probe.simulation.rtol = rtol;
        probe.simulation.atol = None;
    }
    let cells: Vec<(usize, usize)> = (0..grid)
        .flat_map(|i| (0..grid).map(move |j| (i, j)))
        .collect();
    let map = BasinMap {
        grid,
        outcomes: Vec::new(),
        counts: [0; 4],
    };
    let results: Vec<Result<Outcome, ScenarioError>> = cells
        .par_iter()
        .map(|&(i, j)| {
            let mut sc = probe.clone();
            let [t1, t2] = map.start(i, j);
            sc.initial = InitialSpec {
                q: vec![t1, t2],
                v: None,
                angles: Some(AngleKind::Absolute),
            };
            let r = run(&sc)?;
            Ok(classify(&r, tol))
        })
        .collect();
    let mut outcomes = vec![vec![Outcome::Unsettled; grid]; grid];
    let mut counts = [0usize; 4];
    for (&(i, j), r) in cells.iter().zip(results) {
        let o = r?;
        outcomes[i][j] = o;
        counts[Outcome::ALL.iter().position(|&x| x == o).expect("listed")] += 1;
    }
    Ok(BasinMap {
        grid,
        outcomes,
        counts,
    })
}

fn classify(r: &RunReport, tol: f64) -> Outcome {
    let (Some(err), Some(q)) = (r.final_error, r.trajectory.q.last()) else {
        return Outcome::Unsettled;
    };
    let speed = r
        .trajectory
        .v
        .last()
        .map_or(f64::NAN, |v| v.iter().map(|x| x * x).sum::<f64>().sqrt());
    if speed.is_nan() || speed >= 1e-3 {
        return Outcome::Unsettled;
    }
    if err < tol {
        if (q[1] - q[0]).sin() > 0.0 {
            Outcome::ElbowUp
        } else {
            Outcome::ElbowDown
        }
    } else {
        Outcome::Spurious
    }
}

/// Finds and classifies the closed loop's equilibria (critical points of `V`, or of `V|N`),
/// and records the hypotheses that fail as notes.
fn analyze_equilibria<const N: usize, const D: usize>(
    s: &Scenario,
    model: &KineticMetric<N>,
    reg: &ToolRegulator<N, D>,
    report: &mut RunReport,
) -> Result<(), ScenarioError> {
    use covariant_control::equilibria::{analyze_regulator, analyze_regulator_constrained};
    use covariant_control::singular::Starts;
    let grid = s.analysis.grid.max(1);
    let options = covariant_control::EquilibriumOptions {
        starts: if N <= 2 {
            Starts::Grid { per_axis: grid }
        } else {
            Starts::Kronecker { count: grid * grid }
        },
        ..Default::default()
    };
    let analysis = match (s.controller.kind, &s.surface) {
        (ControllerKind::Constrained, Some(surface)) => {
            analyze_regulator_constrained(reg, model, &surface.build::<D>()?, &options)
        }
        _ => analyze_regulator(reg, model, &options),
    };
    let analysis = match analysis {
        Ok(a) => a,
        Err(e) => {
            report
                .notes
                .push(format!("equilibrium analysis failed: {e}"));
            return Ok(());
        }
    };
    report.equilibria = analysis
        .equilibria
        .iter()
        .map(|e| EquilibriumRow {
            q: reported(s, &e.q).iter().map(|&x| wrap_if(s, x)).collect(),
            tool: e.tool.iter().copied().collect(),
            morse_index: e.morse_index,
            kind: e.kind.to_string(),
            spurious: e.spurious,
        })
        .collect();
    let chart = if is_planar(s) {
        " (q in relative joint angles)"
    } else {
        ""
    };
    for f in &analysis.hypotheses.failures {
        report.notes.push(format!("hypothesis fails{chart}: {f}"));
    }
    Ok(())
}
