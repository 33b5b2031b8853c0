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
//! # [surface]            # required by "constrained"; [[surface]] tables for several (the
//! # kind = "ellipse"      # tool on their intersection: two planes are a line in space)
//! # center = [0.0, 0.0]   # "line"/"plane", "circle"/"sphere", "ellipse"/"ellipsoid"
//! # semi_axes = [0.3, 0.6]
//! # unilateral = true     # with "regulator"/"lyapunov": a one-sided surface the tool can
//! #                       # touch, leave and land on (lift-off, touchdown, plastic impact)
//!
//! [initial]
//! q = [0.0, 0.0]          # planar arms: the paper's absolute angles unless angles = "relative"
//! v = [0.0, 0.0]
//!
//! [simulation]
//! horizon = 10.0
//! sample_dt = 0.01
//! integrator = "dopri5"   # adaptive, with rtol (and atol, default rtol / 100)
//! rtol = 1e-10
//! # fixed step = 1e-3: "rk4"; "gauss_legendre" (symplectic) or "conformal_gauss_legendre"
//! # (conformally symplectic, for the damped closed loop), both with stages = 1 to 3 (3);
//! # "rattle" (constrained controllers: keeps Psi = 0 to round-off, not with project = true)
//! # project = false       # constrained: project onto N after each step
//!
//! # [real]               # optional: a real loop instead of the ideal one
//! # rate = 200.0         # Hz, zero-order hold (absent: continuous control)
//! # delay = 1            # samples
//! # noise_q = 1e-4       # Gaussian sensor noise on q and v, seeded
//! # noise_v = 1e-3
//! # seed = 7
//! # effort = [20.0, 10.0]   # actuator limits (absent: the URDF's <limit effort>)
//! # damping = [0.1, 0.1]    # plant losses (absent: the URDF's <dynamics>)
//! # friction = [0.05, 0.05]
//! # model_mass = 1.2     # the controller's model: masses, inertias, lengths, tool offset
//! # model_inertia = 1.2
//! ```
//!
//! Angles reported by a run are the paper's absolute link angles for planar arms
//! (`θₖ = q₁ + … + qₖ`, wrapped to `(-π, π]`) and the joint coordinates for URDF chains.
//!
//! The modules follow the jobs: [`format`](mod@format) (the file format), [`build`] (the robot, tool,
//! surface, controller and integrator), [`run`](mod@run) (integrating and analysing),
//! [`summary`] (the table, the findings and `summary.json`), [`basins`](mod@basins), and
//! [`validate`] (the checks of every field, of the run's size and of its start, before
//! anything runs).

pub mod basins;
pub mod build;
pub mod error;
pub mod format;
pub mod run;
pub mod summary;
pub mod validate;

pub use basins::{BasinMap, Outcome, basins};
pub use build::{AnySurface, ContactEvents};
pub use error::{NameProblem, ScenarioError};
pub use format::{
    AnalysisSpec, AngleKind, ControllerKind, ControllerSpec, Elbow, InitialSpec, Integrator,
    PAPER_SCENARIOS, RESERVED_NAMES, RealSpec, RobotSpec, RotationSpec, Scenario, SimulationSpec,
    SurfaceSpec, TargetSpec, check_name,
};
pub use run::{REST_SPEED, RunOptions, RunOutcome, run, run_with};
pub use summary::{
    ComponentRow, CrossingRow, EquilibriumRow, Finding, RealReport, RunReport, Trajectory,
};
