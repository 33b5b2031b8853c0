//! # covariant-mechanics
//!
//! Lagrangian mechanics of rigid-body serial chains, where the kinetic energy is the Riemannian
//! metric of the configuration space and the equations of motion are the forced geodesic
//! equation. This crate is being built; it currently re-exports nothing beyond its dependency on
//! `covariant-geom`.

#![warn(missing_docs)]

pub use covariant_geom as geom;
