//! # covariant-control
//!
//! Geometric control of a robot's tool: the Riemannian PD regulator, the normal contact force
//! and constrained regulation of the paper. This crate is being built; it currently re-exports
//! nothing beyond its dependencies.

#![warn(missing_docs)]

pub use covariant_mechanics as mechanics;
