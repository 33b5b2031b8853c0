//! # covariant-app
//!
//! The application on top of the covariant library: scenario files (one closed-loop run in
//! TOML), their reports and figures, and the `covariant` command line (`reproduce`, `simulate`,
//! `basins`, `sweep`, `dynamics`). A researcher who only needs the mathematics depends on the `covariant`
//! facade (or on `covariant-geom`, `covariant-mechanics` and `covariant-control`) instead, and
//! does not pay for the plotting, parsing and parallel crates this one uses.

#![warn(missing_docs)]

pub mod figures;

pub mod geometry;

pub mod input;

pub mod output;

pub mod scenario;

pub mod sweep;

pub mod tool_frame;

/// Figures of runs and basin maps, drawn with [`figures`].
pub mod report;
