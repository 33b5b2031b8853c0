//! Integration tests of the `covariant` workspace: one test binary, one module per layer.

mod control;
mod geom;
mod mechanics;
