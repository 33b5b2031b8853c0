//! Tests of the geometry layer against closed forms, identities and convergence orders.

mod strategies;
mod charts;
mod connection;
mod curvature;
mod calculus;
mod submanifold;
mod integrate;
