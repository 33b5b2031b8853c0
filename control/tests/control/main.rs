//! Tests of the control layer.

mod contact;
mod equilibria;
mod fast_paths;
mod pose;
mod regulator;
mod runtime;
mod singular;
mod structure;
