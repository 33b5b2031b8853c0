//! Integration tests of the `covariant` workspace: one test binary, one module per layer.

mod alloc;
mod control;
mod figures;
mod geom;
mod mechanics;
mod scenario;
