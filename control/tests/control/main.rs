//! Tests of the control layer.

mod codimension;
mod contact;
mod equilibria;
mod equilibria_codim;
mod fast_paths;
mod hybrid;
mod pose;
mod prismatic;
mod real_loop;
mod regulator;
mod runtime;
mod singular;
mod structure;
mod trees;
