//! Tests of the control layer.

mod contact;
mod regulator;
