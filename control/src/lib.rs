//! # covariant-control
//!
//! Geometric control of a robot's tool, after *Geometric Control of a Robot's Tool* (Bousclet &
//! Belhadjoudja), for any serial chain: the tool function and its singularities ([`tool`],
//! [`singular`]), the Riemannian PD regulator of Theorem 3.2 and its posture (Lyapunov) variant
//! ([`regulator`]), surfaces ([`surface`]), the normal contact force of Theorem 3.3
//! ([`contact`](mod@contact)), regulation on a surface, Theorem 3.4 ([`constrained`]), the equilibria of the
//! closed loop and the theorems' hypotheses ([`equilibria`]), closed-loop simulation
//! ([`simulation`]), one-sided contact with lift-off, touchdown and the plastic impact
//! ([`hybrid`]), and real loops ([`real`]: the controller's own model, actuator saturation,
//! joint losses, sampled-data control with a zero-order hold, sensor noise from the seeded
//! stream of [`noise`], and delay). Several constraints at once (a tool on a line or a circle
//! in space) go through the same contact force and regulator ([`Surfaces`]). The page [`theorems`] states each theorem, its hypotheses, where they fail,
//! and what the code checks.
//!
//! ```
//! use covariant_control::{SimOptions, Tool, ToolRegulator, simulate};
//! use covariant_mechanics::{Lagrangian, sample_models::paper_arm};
//! use nalgebra::{Vector2, Vector3};
//!
//! let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
//! let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
//! // Simulation 1 of the paper: x_d = (0, 0.6), k₁ = 200, k = 30, from rest at θ = (0, 0).
//! let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
//! let sim = simulate(&arm, &reg, &Vector2::zeros(), &Vector2::zeros(), 10.0, &SimOptions::default()).unwrap();
//! assert!(sim.final_error() < 1e-3);
//! assert!(reg.tool_error(&arm, &sim.last().q).unwrap() < 1e-3);
//! ```
//!
//! The same types serve a chain whose size is known only at run time (a URDF the user picks):
//! `DynTool`, `DynToolRegulator`, `DynConstrainedRegulator` and [`simulate`] on a
//! [`DynamicLagrangian`](covariant_mechanics::DynamicLagrangian), with `DVector` states. Both
//! sizes run one implementation, written against [`covariant_mechanics::Model`] (see the
//! example in [`simulation`]); so does the equilibrium analysis ([`DynAnalysis`], within a
//! [`Budget`]).

#![warn(missing_docs)]

pub mod constrained;
pub mod contact;
pub mod equilibria;
pub mod error;
pub mod hamiltonian;
pub mod hybrid;
mod multistart;
pub mod noise;
pub mod pose;
pub mod real;
pub mod regulator;
pub mod simulation;
pub mod singular;
pub mod surface;
pub mod tool;

#[doc = include_str!("theorems.md")]
pub mod theorems {}

pub use constrained::{
    ConstrainedRegulator, ConstrainedRegulatorOf, DynConstrainedRegulator, SurfaceProjection,
};
pub use contact::{
    ConstraintForce, ConstraintForceOf, ConstraintJet, ConstraintJetOf, Contact, ContactOf,
    DynConstraintForce, DynContact, Stabilization, constraint_force_within, contact,
    contact_within,
};
pub use covariant_mechanics as mechanics;
pub use equilibria::{
    Analysis, AnalysisOf, Budget, CriticalField, DynAnalysis, DynEquilibrium, DynFailure,
    Equilibrium, EquilibriumOf, EquilibriumOptions, Failure, FailureOf, Hypotheses, HypothesesOf,
    Kind, SearchReport, TaskField, analyze_pose, analyze_regulator, analyze_regulator_constrained,
};
pub use error::ControlError;
pub use hamiltonian::{HamiltonianForm, Plant, StateConstraint};
pub use hybrid::{
    HybridOptions, HybridSimulation, HybridSimulationOf, Impact, simulate_unilateral,
};
pub use pose::{
    DynPoseRegulator, Orientation, PoseField, PosePotential, PoseRegulator, PoseRegulatorOf,
};
pub use real::{
    Bounds, Divergence, DivergenceReason, EnergyBalance, LimitCrossing, ModelError, RealLoop,
    RealPlant, RealSimulation, Saturation, SensorNoise, simulate_real,
};
pub use regulator::{
    DynPosture, DynToolRegulator, IntrinsicRegulator, Posture, PostureOf, RegulatorPotential,
    TaskPotential, TaskSecondJet, ToolRegulator, ToolRegulatorOf,
};
pub use simulation::{
    Controller, DynSample, DynSimulation, Record, Sample, SampleOf, SimOptions, Simulation,
    SimulationOf, check_start, simulate,
};
pub use singular::{
    Coordinate, DynPreimage, Preimage, PreimageOf, PreimageOptions, SearchDomain, Starts,
    is_regular_value, preimage, preimage_on,
};
pub use surface::{
    Ellipsoid, Plane, Sphere, Surface, Surfaces, ToolConstraint, circle_in_space, constraint_jet,
    constraint_jets, line_in_space,
};
pub use tool::{
    DynTool, DynToolFrame, DynToolJet, Tool, ToolFrame, ToolFrameOf, ToolJacobian, ToolJet,
    ToolJetOf, ToolMap, ToolOf,
};

/// The items a controller script reaches for, for `use covariant_control::prelude::*`: tools,
/// regulators, surfaces, the contact force, simulation and the equilibrium analysis.
pub mod prelude {
    pub use crate::{
        Analysis, ConstrainedRegulator, Contact, ControlError, Ellipsoid, EquilibriumOptions,
        IntrinsicRegulator, Kind, Orientation, Plane, PoseRegulator, Posture, SimOptions,
        Simulation, Sphere, Stabilization, Surface, Tool, ToolConstraint, ToolRegulator,
        analyze_regulator, analyze_regulator_constrained, contact, simulate,
    };
}
