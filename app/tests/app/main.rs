//! Tests of the application: scenario files and their reports, figures, and the `covariant`
//! command line.

mod any_chain;
mod cli;
mod figures;
mod fuzz;
mod hostile;
mod scenario;
mod sweep;

#[path = "../../../mechanics/tests/fixture_io.rs"]
mod fixture_io;
mod long_chain;
