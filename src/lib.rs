#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

/// Riemannian geometry in charts by automatic differentiation (the `covariant-geom` crate).
pub use covariant_geom as geom;

/// Lagrangian mechanics of rigid-body kinematic trees and chains (the `covariant-mechanics`
/// crate).
pub use covariant_mechanics as mechanics;

/// Geometric control of a robot's tool (the `covariant-control` crate).
pub use covariant_control as control;

/// The nalgebra every layer is built on, re-exported so that a user's vectors and matrices are
/// the same types as the library's (`covariant::nalgebra::SVector`), whatever nalgebra version
/// the user's own `Cargo.toml` would pick.
pub use covariant_mechanics::nalgebra;

/// The most used items of all three layers, for `use covariant::prelude::*`.
pub mod prelude {
    pub use covariant_control::prelude::*;
    pub use covariant_geom::{
        Chart, Christoffel, Coordinate, Curvature, GeomError, LevelSet, LeviCivita, Metric, Real,
        ScalarField, SmoothMap, Transition,
    };
    pub use covariant_mechanics::{
        Chain, Joint, JointKind, KineticMetric, Lagrangian, MechanicsError, RigidBody,
    };
}
