//! Sweeps: a scenario run over many values of its parameters, in parallel, split into shards
//! for a cluster and merged back.
//!
//! A sweep file is a scenario file (see [`scenario`](crate::scenario)) with a `[sweep]` table
//! whose keys are key paths into the scenario document ([`KeyPath`]: `controller.k1`,
//! `initial.q[1]`, any numeric key) and whose values are a list of numbers or a
//! distribution:
//!
//! ```toml
//! [sweep]
//! samples = 100       # random draws of the distributions per grid point (default 1)
//! seed = 7            # default 0
//! "controller.k1" = [100.0, 200.0, 400.0]                           # every value
//! "controller.k" = { distribution = "uniform", low = 10.0, high = 50.0 }
//! "robot.masses[1]" = { distribution = "normal", mean = 1.0, std = 0.1 }
//! "simulation.rtol" = { distribution = "log-uniform", low = 1e-10, high = 1e-6 }
//! ```
//!
//! The samples are the grid of the lists crossed with `samples` draws ([`Sweep`]); each is the
//! scenario document with the values put at their paths, parsed and run by the same
//! [`run_with`](crate::scenario::run_with) as `covariant simulate`, without its trajectory,
//! figures and equilibrium analysis ([`RunOptions::SUMMARY`](crate::scenario::RunOptions)).
//! The keys are not known here: whatever the scenario format accepts can be swept, and a key
//! it does not know is reported when the sweep is read ([`SweepError::UnknownKey`]).
//!
//! Random values are counter-based ([`random`](mod@random)), so a sample's values and result do
//! not depend on the number of threads or on how the samples are split into shards
//! ([`Shard`]): the files of a sweep ([`write_sweep`]) are the same bytes for the same file
//! and seed, and [`merge`] joins the `shard.json` of the parts into exactly those files.

pub mod error;
pub mod path;
pub mod progress;
pub mod random;
pub mod rows;
pub mod spec;

pub use error::SweepError;
pub use path::{KeyPath, PathProblem, Segment};
pub use progress::Progress;
pub use rows::{
    Header, ParameterInfo, SweepRow, counts, csv, json, merge, merge_with, shard_dir, write_shard,
    write_sweep,
};
pub use spec::{Parameter, Shard, Sweep, Values};
