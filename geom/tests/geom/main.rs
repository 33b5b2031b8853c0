//! Tests of the geometry layer against closed forms, identities and convergence orders.

mod calculus;
mod charts;
mod connection;
mod curvature;
mod integrate;
mod lorentzian;
mod rotations;
mod shooting;
mod strategies;
mod submanifold;
