//! # covariant-mechanics
//!
//! Lagrangian mechanics of rigid-body kinematic trees on a fixed base (serial chains, two arms on
//! a torso, legged robots: [`Chain`], with Featherstone's parent array), by hand or from URDF.
//! The configuration space of a robot is a
//! Riemannian manifold whose metric is the kinetic energy ([`KineticMetric`]); the equations of
//! motion are the forced geodesic equation `D q'/dt = −grad_g U + u` ([`Lagrangian`]). Every
//! algorithm (forward kinematics, composite-rigid-body mass matrix, recursive Newton-Euler) is
//! generic over the scalar, so the Levi-Civita connection and curvature of the configuration
//! space come from `covariant-geom` by automatic differentiation with no new code.
//!
//! ```
//! use covariant_geom::{LeviCivita, Metric};
//! use covariant_mechanics::{Lagrangian, sample_models::paper_arm};
//! use nalgebra::{Vector2, Vector3};
//!
//! let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
//! let (q, v) = (Vector2::new(0.2, 0.9), Vector2::new(1.0, -0.5));
//! // C(q, v) v = G Γ(v, v): Newton-Euler agrees with the AD Christoffel symbols.
//! let lc = LeviCivita::at(arm.metric(), &q).unwrap();
//! let cv = lc.metric() * lc.gamma_vv(&v);
//! assert!((arm.coriolis_torque(&q, &v) - cv).norm() < 1e-12);
//! ```
//!
//! See [`notation`] for the tree's conventions: the parent array, the order of `q`, frames and
//! spatial vectors.

#![warn(missing_docs)]

pub mod aba;
pub mod body;
pub mod chain;
pub mod charts;
pub mod dense;
pub mod derivatives;
pub mod dynamic;
pub mod error;
pub mod joint;
pub mod kinetic;
pub mod lagrangian;
pub mod model;
#[doc = include_str!("notation.md")]
pub mod notation {}
mod planar;
pub mod point;
pub mod potential;
pub mod sample_models;
pub mod spatial;
#[cfg(feature = "urdf")]
pub mod urdf;
pub mod workspace;

pub use aba::AbaLink;
pub use body::RigidBody;
pub use chain::{Chain, ChainScale, Link, LinkState};
pub use charts::{AbsoluteFromRelative, RelativeFromAbsolute};
pub use covariant_geom as geom;
pub use dynamic::DynamicLagrangian;
pub use error::MechanicsError;
pub use joint::{Bound, Joint, JointKind, JointLimits, JointLosses};
pub use kinetic::KineticMetric;
pub use lagrangian::{Driven, Lagrangian};
pub use model::{JointAllocator, Kinematics, Model};
/// The nalgebra this crate's vectors and matrices come from.
pub use nalgebra;
pub use potential::{GravityPotential, NoPotential};
