//! Integration tests of the `covariant` workspace: one test binary, one module per layer.

mod geom;
mod mechanics;
mod control;
