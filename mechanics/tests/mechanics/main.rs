//! Tests of the mechanics layer: URDF import, dynamics against Pinocchio reference values
//! (`tests/data/pinocchio`, see its README), and the run-time-sized path.

mod aba;
mod dense;
mod derivatives;
mod dynamic;
mod fixtures;
mod paper_arm;
mod point;
mod real_joints;
mod trees;
mod urdf;

#[path = "../fixture_io.rs"]
mod fixture_io;
pub use fixture_io::*;
