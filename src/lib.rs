#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

/// Riemannian geometry in charts by automatic differentiation (the `covariant-geom` crate).
pub use covariant_geom as geom;

/// Lagrangian mechanics of rigid-body chains (the `covariant-mechanics` crate).
pub use covariant_mechanics as mechanics;

/// Geometric control of a robot's tool (the `covariant-control` crate).
pub use covariant_control as control;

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
