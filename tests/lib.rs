//! Integration tests of the `covariant` workspace: one test binary, one module per layer.

mod alloc;
mod control;
mod figures;
mod mechanics;
mod scenario;
