//! Tests of the geometry layer against closed forms, identities and convergence orders.

mod atlas;
mod calculus;
mod charts;
mod conjugate;
mod connection;
mod curvature;
mod dynamic_state;
mod globalized_log;
mod indefinite;
mod integrate;
mod jet_checks;
mod lorentzian;
mod rattle;
mod rotations;
mod shooting;
mod strategies;
mod submanifold;
mod symplectic;
