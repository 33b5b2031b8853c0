//! Tests of the geometry layer against closed forms, identities and convergence orders.

mod strategies;
