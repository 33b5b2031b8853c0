//! Tests of the control layer.

mod regulator;
