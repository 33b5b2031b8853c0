//! The file format: the serde types of a scenario file, parsing, and the checks that need no
//! model (the run's name).

use super::error::{NameProblem, ScenarioError, toml_position};
use serde::{Deserialize, Deserializer};
use std::fmt;
use std::path::{Path, PathBuf};

/// A scenario file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The run's name, a plain file stem: the output files are named after it (see
    /// [`check_name`]).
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
    /// The surfaces: one `[surface]` table or an array of `[[surface]]` tables. A
    /// constrained controller holds the tool on all of them (on their intersection: two
    /// planes make a line in space, a sphere and a plane a circle); a regulator may have one
    /// surface with `unilateral = true`, which the tool can touch and leave but not cross.
    #[serde(default, deserialize_with = "one_or_many")]
    pub surface: Vec<SurfaceSpec>,
    /// The initial state.
    pub initial: InitialSpec,
    /// Horizon, integrator and tolerances.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Post-run analysis.
    #[serde(default)]
    pub analysis: AnalysisSpec,
    /// The real loop (actuator limits, losses, sampled control, noise, model error); absent:
    /// the ideal loop.
    #[serde(default)]
    pub real: Option<RealSpec>,
}

/// The `[real]` table: how the loop differs from the paper's ideal one (see
/// `covariant_control::real`). Every key is optional.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RealSpec {
    /// The control rate, Hz, with a zero-order hold (absent: continuous-time control).
    pub rate: Option<f64>,
    /// The measurement delay, in samples (needs `rate`).
    pub delay: usize,
    /// Standard deviation of the Gaussian noise on each measured joint coordinate.
    pub noise_q: f64,
    /// Standard deviation of the noise on each measured joint velocity.
    pub noise_v: f64,
    /// The noise seed.
    pub seed: u64,
    /// Actuator effort limits, one per joint (absent: the URDF's `<limit effort>`, none for a
    /// planar arm).
    pub effort: Option<Vec<f64>>,
    /// Viscous damping per joint, replacing the URDF's `<dynamics damping>`.
    pub damping: Option<Vec<f64>>,
    /// Coulomb friction per joint, replacing the URDF's `<dynamics friction>`.
    pub friction: Option<Vec<f64>>,
    /// Whether the joints' damping and friction act on the plant (default true).
    pub losses: bool,
    /// The controller model's factor on the masses.
    pub model_mass: f64,
    /// Its factor on the inertias.
    pub model_inertia: f64,
    /// Its factor on the lengths (joint placements, centres of mass).
    pub model_length: f64,
    /// Its factor on the tool offset.
    pub model_tool: f64,
    /// The joint speed (rad/s or m/s) at which the run is declared diverged and stopped
    /// (`covariant_control::Bounds`, default `1e3`).
    pub max_speed: f64,
    /// The integrator steps, over the whole run, after which it is declared diverged and
    /// stopped (default `1e7`).
    pub max_steps: usize,
}

impl Default for RealSpec {
    fn default() -> Self {
        RealSpec {
            rate: None,
            delay: 0,
            noise_q: 0.0,
            noise_v: 0.0,
            seed: 0,
            effort: None,
            damping: None,
            friction: None,
            losses: true,
            model_mass: 1.0,
            model_inertia: 1.0,
            model_length: 1.0,
            model_tool: 1.0,
            max_speed: covariant_control::Bounds::DEFAULT.speed,
            max_steps: covariant_control::Bounds::DEFAULT.steps,
        }
    }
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
        #[serde(default = "planar_gravity", deserialize_with = "three")]
        gravity: [f64; 3],
    },
    /// A serial chain from a URDF file (the tool a point on a link, in 3-D).
    Urdf {
        /// Path of the URDF file, relative to the scenario file.
        urdf: PathBuf,
        /// The link carrying the tool (default: the last link); links merged by fixed joints
        /// are allowed.
        #[serde(default)]
        tool_link: Option<String>,
        /// The tool point in that link's frame, m.
        #[serde(default, deserialize_with = "three")]
        tool_offset: [f64; 3],
        /// Gravity, m/s² (default `(0, 0, -9.81)`).
        #[serde(default = "spatial_gravity", deserialize_with = "three")]
        gravity: [f64; 3],
    },
}

/// A list of exactly `N` numbers (serde's arrays ignore entries past the `N`-th: a quaternion
/// of five numbers must be an error, not four of them).
fn exactly<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; N]>::try_from(v.as_slice()).map_err(|_| {
        serde::de::Error::custom(format!("expected exactly {N} numbers, got {}", v.len()))
    })
}

fn two_or_none<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    exactly::<D, 2>(d).map(Some)
}

fn three<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    exactly::<D, 3>(d)
}

fn four<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 4], D::Error> {
    exactly::<D, 4>(d)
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
    /// Stiffness `k₁` of `V = k₁/2 |x − x_d|²` (required with a position target `target.x`;
    /// absent without one).
    #[serde(default)]
    pub k1: Option<f64>,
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
    #[serde(default, deserialize_with = "two_or_none")]
    pub baumgarte: Option<[f64; 2]>,
    /// The orientation stiffness `k_r` of `V_R` (required with an orientation target in
    /// `[target]`).
    #[serde(default)]
    pub k_r: Option<f64>,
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
    /// `x_d` (2 entries for planar arms, 3 for URDF chains). Left out (empty) only with a
    /// pointing target `axis` alone: the potential is then the pointing term (plus the posture
    /// term), and the tool point is free.
    #[serde(default)]
    pub x: Vec<f64>,
    /// A pointing target (URDF chains): the world direction `d` (unit) the tool axis must point
    /// along, `V_R = k_r (1 − d · R e)`. Not together with `rotation`.
    #[serde(default)]
    pub axis: Option<Vec<f64>>,
    /// The tool axis `e` (unit, in the frame of the tool's link) that `axis` aims (default
    /// `[0, 0, 1]`).
    #[serde(default)]
    pub tool_axis: Option<Vec<f64>>,
    /// A full orientation target `R_d` of the tool link's frame (URDF chains), with the trace
    /// form `V_R = k_r (3 − tr(R_dᵀ R))`. Not together with `axis`.
    #[serde(default)]
    pub rotation: Option<RotationSpec>,
}

/// A rotation in a scenario file: `{ axis_angle = [ax, ay, az, angle] }` (a unit axis and an
/// angle in rad) or `{ quaternion = [w, x, y, z] }` (unit).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum RotationSpec {
    /// A unit axis and an angle, rad.
    #[serde(deserialize_with = "four")]
    AxisAngle([f64; 4]),
    /// A unit quaternion `(w, x, y, z)`.
    #[serde(deserialize_with = "four")]
    Quaternion([f64; 4]),
}

/// A built-in surface `Φ⁻¹(0)`, tagged by `kind`. The planar and spatial names are
/// synonyms: `line` = `plane`, `circle` = `sphere`, `ellipse` = `ellipsoid`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
pub enum SurfaceSpec {
    /// `n · x = c`.
    #[serde(alias = "line")]
    Plane {
        /// The normal `n` (need not be a unit vector).
        normal: Vec<f64>,
        /// The offset `c` (default 0).
        #[serde(default)]
        offset: f64,
        /// One-sided contact: the tool stays on the side `n · x ≥ c` (default false).
        #[serde(default)]
        unilateral: bool,
    },
    /// `|x − center| = radius`.
    #[serde(alias = "circle")]
    Sphere {
        /// The centre (default: the origin).
        #[serde(default)]
        center: Option<Vec<f64>>,
        /// The radius.
        radius: f64,
        /// One-sided contact: the tool stays outside, `|x − center| ≥ radius` (default false).
        #[serde(default)]
        unilateral: bool,
    },
    /// `Σᵢ ((xᵢ − centerᵢ) / semi_axesᵢ)² = 1`.
    #[serde(alias = "ellipse")]
    Ellipsoid {
        /// The centre (default: the origin).
        #[serde(default)]
        center: Option<Vec<f64>>,
        /// The semi-axes.
        semi_axes: Vec<f64>,
        /// One-sided contact: the tool stays outside (default false).
        #[serde(default)]
        unilateral: bool,
    },
}

impl SurfaceSpec {
    /// Whether the surface is one-sided (`unilateral = true`).
    pub fn unilateral(&self) -> bool {
        match self {
            SurfaceSpec::Plane { unilateral, .. }
            | SurfaceSpec::Sphere { unilateral, .. }
            | SurfaceSpec::Ellipsoid { unilateral, .. } => *unilateral,
        }
    }
}

/// `surface` as one table or an array of tables, with the surface's own error messages.
fn one_or_many<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<SurfaceSpec>, D::Error> {
    struct OneOrMany;
    impl<'de> serde::de::Visitor<'de> for OneOrMany {
        type Value = Vec<SurfaceSpec>;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a [surface] table or an array of [[surface]] tables")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
            SurfaceSpec::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                .map(|s| vec![s])
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<Self::Value, A::Error> {
            Vec::<SurfaceSpec>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq))
        }
    }
    d.deserialize_any(OneOrMany)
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

/// The integrators a scenario can ask for (`simulation.integrator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Dormand-Prince 5(4) with step-size control (`rtol`, `atol`).
    Dopri5,
    /// Classical Runge-Kutta with the fixed `step`.
    Rk4,
    /// Implicit Gauss-Legendre collocation (symplectic, order `2 · stages`) with the fixed
    /// `step` and `stages` (1 to 3, default 3), the damping in its vector field.
    GaussLegendre,
    /// The conformally symplectic method for the damped closed loop (the exact damping flow
    /// around a Gauss-Legendre step of `stages` stages, order 4 for 2 or 3 stages), fixed `step`.
    ConformalGaussLegendre,
    /// RATTLE with the fixed `step`: the constrained controller under its constraint
    /// `Ψ = Φ ∘ x`, which it keeps to round-off with no projection (constrained scenarios only,
    /// without `project`).
    Rattle,
}

impl Integrator {
    /// All integrators, with their names in scenario files.
    pub const ALL: [(Integrator, &'static str); 5] = [
        (Integrator::Dopri5, "dopri5"),
        (Integrator::Rk4, "rk4"),
        (Integrator::GaussLegendre, "gauss_legendre"),
        (
            Integrator::ConformalGaussLegendre,
            "conformal_gauss_legendre",
        ),
        (Integrator::Rattle, "rattle"),
    ];

    /// The name in scenario files (the library's [`Method::name`](covariant_geom::integrate::Method::name)).
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::Integrator;
    /// assert_eq!(Integrator::Rk4.name(), "rk4");
    /// assert_eq!(Integrator::ConformalGaussLegendre.name(), "conformal_gauss_legendre");
    /// ```
    pub fn name(self) -> &'static str {
        Integrator::ALL
            .iter()
            .find(|(i, _)| *i == self)
            .map(|(_, n)| *n)
            .unwrap_or_default()
    }
}

impl fmt::Display for Integrator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Integrator {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Integrator::ALL
            .iter()
            .find(|(_, n)| *n == name)
            .map(|(i, _)| *i)
            .ok_or_else(|| {
                let known: Vec<String> = Integrator::ALL
                    .iter()
                    .map(|(_, n)| format!("{n:?}"))
                    .collect();
                serde::de::Error::custom(format!(
                    "unknown integrator `{name}` in `simulation.integrator` (use one of {})",
                    known.join(", ")
                ))
            })
    }
}

/// Horizon, integrator and tolerances.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// Simulated time, s.
    pub horizon: f64,
    /// Output sampling interval, s.
    pub sample_dt: f64,
    /// The integrator (default `dopri5`).
    pub integrator: Integrator,
    /// Relative tolerance (dopri5).
    pub rtol: f64,
    /// Absolute tolerance (dopri5; default `rtol / 100`).
    pub atol: Option<f64>,
    /// Step of the fixed-step integrators (rk4, gauss_legendre, conformal_gauss_legendre,
    /// rattle), s.
    pub step: f64,
    /// Gauss-Legendre stages, 1 to 3 (gauss_legendre, conformal_gauss_legendre; default 3).
    pub stages: usize,
    /// Project onto the constraint after each step (constrained scenarios; not with rattle).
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
            integrator: Integrator::Dopri5,
            rtol: 1e-10,
            atol: None,
            step: 1e-3,
            stages: 3,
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
    /// Multi-start grid size per angle for the equilibrium search (a grid of `grid²` cells for
    /// two joints, `grid²` Kronecker points for more).
    pub grid: usize,
    /// The equilibrium analysis's wall-clock budget in seconds (default 20): a long chain's
    /// search stops there and the report says so.
    pub budget_seconds: f64,
    /// The equilibrium analysis's budget of residual evaluations (default 1 000 000).
    pub budget_evaluations: usize,
}

impl Default for AnalysisSpec {
    fn default() -> Self {
        AnalysisSpec {
            equilibria: true,
            grid: 12,
            budget_seconds: 20.0,
            budget_evaluations: 1_000_000,
        }
    }
}

/// The names a run may not take: the files a run writes besides its own are named so
/// (`summary.json`, `sweep.json`, `sweep.csv`, `manifest.json`, `basins.json`, `shard.json`).
pub const RESERVED_NAMES: [&str; 6] = [
    "summary",
    "sweep",
    "manifest",
    "basins",
    "shard",
    "settling-times",
];

/// Checks that a run's name is a plain file stem, so that the files named after it stay in the
/// output folder and print as they are: ASCII letters, digits, `-` and `_` only, at most
/// [`MAX_NAME_CHARS`](crate::input::MAX_NAME_CHARS) of them, and none of the names of the
/// run's own files ([`RESERVED_NAMES`]).
///
/// # Errors
/// [`ScenarioError::Name`] with the name and what is wrong with it.
///
/// # Example
/// ```
/// use covariant_app::scenario::{NameProblem, ScenarioError, check_name};
/// assert!(check_name("simulation-1").is_ok());
/// let err = check_name("../../x").unwrap_err();
/// assert!(matches!(err, ScenarioError::Name { problem: NameProblem::PathSeparator, .. }));
/// assert!(err.to_string().contains("field `name`"));
/// assert!(matches!(check_name("a\nb"), Err(ScenarioError::Name { problem: NameProblem::Character, .. })));
/// assert!(matches!(check_name("sweep"), Err(ScenarioError::Name { problem: NameProblem::Reserved, .. })));
/// ```
pub fn check_name(name: &str) -> Result<(), ScenarioError> {
    let plain = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    let problem = if name.is_empty() {
        Some(NameProblem::Empty)
    } else if name.contains(['/', '\\']) {
        Some(NameProblem::PathSeparator)
    } else if name == "." || name == ".." {
        Some(NameProblem::Dots)
    } else if !name.chars().all(plain) {
        Some(NameProblem::Character)
    } else if name.len() > crate::input::MAX_NAME_CHARS {
        Some(NameProblem::TooLong)
    } else if RESERVED_NAMES.contains(&name)
        || name.starts_with("shard-")
        || name.starts_with("success-")
    {
        Some(NameProblem::Reserved)
    } else {
        None
    };
    match problem {
        Some(problem) => Err(ScenarioError::Name {
            name: name.into(),
            problem,
        }),
        None => Ok(()),
    }
}

impl Scenario {
    /// Parses a scenario from TOML text and checks its name ([`check_name`]).
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] naming the offending key, or [`ScenarioError::Name`].
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::{PAPER_SCENARIOS, Scenario, SurfaceSpec};
    /// let s = Scenario::from_toml(PAPER_SCENARIOS[3].1).unwrap();
    /// assert_eq!(s.name, "constrained-consistent");
    /// assert!(matches!(s.surface.as_slice(), [SurfaceSpec::Ellipsoid { .. }]));
    /// ```
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|source| ScenarioError::Parse {
            path: None,
            at: toml_position(text, &source),
            source: Box::new(source),
        })?;
        check_name(&s.name)?;
        Ok(s)
    }

    /// Reads a scenario file (a regular file of at most
    /// [`MAX_INPUT_BYTES`](crate::input::MAX_INPUT_BYTES)); a relative URDF path is resolved
    /// against the file's folder.
    ///
    /// # Errors
    /// I/O and parse errors, and the errors of [`Scenario::from_toml`].
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::Scenario;
    /// let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    /// let s = Scenario::from_file(&dir.join("simulation-2.toml")).unwrap();
    /// assert_eq!(s.target.x, vec![-0.6, 0.0]);
    /// ```
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text =
            crate::input::read_input(path, crate::input::MAX_INPUT_BYTES).map_err(|source| {
                ScenarioError::Io {
                    path: path.into(),
                    source,
                }
            })?;
        let s = Scenario::from_toml(&text).map_err(|e| match e {
            ScenarioError::Parse { source, at, .. } => ScenarioError::Parse {
                path: Some(path.into()),
                source,
                at,
            },
            other => other,
        })?;
        Ok(s.located(Some(path)))
    }

    /// Builds a scenario from a parsed TOML document (a scenario file's table, e.g. with a
    /// sweep's overrides applied), as [`Scenario::from_file`] does from the file `file` (a
    /// relative URDF path is resolved against its folder), or as [`Scenario::from_toml`] does
    /// when `file` is `None`.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] naming the offending key (toml's message, without a line
    /// number), or [`ScenarioError::Name`].
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::{PAPER_SCENARIOS, Scenario};
    /// let mut doc: toml::Table = toml::from_str(PAPER_SCENARIOS[0].1).unwrap();
    /// doc["controller"]["k1"] = toml::Value::Float(50.0);
    /// let s = Scenario::from_document(doc, None).unwrap();
    /// assert_eq!(s.controller.k1, Some(50.0));
    /// ```
    pub fn from_document(doc: toml::Table, file: Option<&Path>) -> Result<Self, ScenarioError> {
        let s: Scenario = doc.try_into().map_err(|source| ScenarioError::Parse {
            path: file.map(Path::to_path_buf),
            source: Box::new(source),
            at: None,
        })?;
        check_name(&s.name)?;
        Ok(s.located(file))
    }

    /// Resolves a relative URDF path against the folder of the scenario file `file`.
    fn located(mut self, file: Option<&Path>) -> Self {
        if let RobotSpec::Urdf { urdf, .. } = &mut self.robot
            && urdf.is_relative()
            && let Some(dir) = file.and_then(Path::parent)
        {
            *urdf = dir.join(&*urdf);
        }
        self
    }
}

/// The paper's runs, as shipped in `app/scenarios/` (embedded, so `reproduce` runs from any
/// folder), in the order of the paper.
pub const PAPER_SCENARIOS: [(&str, &str); 6] = [
    (
        "simulation-1.toml",
        include_str!("../../scenarios/simulation-1.toml"),
    ),
    (
        "simulation-2.toml",
        include_str!("../../scenarios/simulation-2.toml"),
    ),
    (
        "constrained-as-printed.toml",
        include_str!("../../scenarios/constrained-as-printed.toml"),
    ),
    (
        "constrained-consistent.toml",
        include_str!("../../scenarios/constrained-consistent.toml"),
    ),
    (
        "lyapunov-elbow-up.toml",
        include_str!("../../scenarios/lyapunov-elbow-up.toml"),
    ),
    (
        "lyapunov-elbow-down.toml",
        include_str!("../../scenarios/lyapunov-elbow-down.toml"),
    ),
];
