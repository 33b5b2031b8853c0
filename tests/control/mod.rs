//! Tests of the control layer.

mod contact;
mod equilibria;
mod regulator;
mod singular;
