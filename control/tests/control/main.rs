//! Tests of the control layer.

mod contact;
mod equilibria;
mod fast_paths;
mod real_loop;
mod regulator;
mod runtime;
mod singular;
mod structure;
