//! Potentials on the configuration space: uniform gravity, and any user function.

use crate::chain::LinkState;
use crate::kinetic::KineticMetric;
use covariant_geom::{Real, ScalarField};
use nalgebra::{SVector, Vector3};

/// The zero potential.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoPotential;

impl<const N: usize> ScalarField<N> for NoPotential {
    #[inline]
    fn eval<T: Real>(&self, _q: &SVector<T, N>) -> T {
        T::zero()
    }
}

/// The potential of uniform gravity `U(q) = −Σₖ mₖ g · cₖ(q)` of a chain, as a scalar field
/// (borrowing the chain's metric for its kinematics).
#[derive(Clone, Copy, Debug)]
pub struct GravityPotential<'a, const N: usize> {
    /// The chain (through its metric).
    pub metric: &'a KineticMetric<N>,
    /// The gravity vector in world coordinates, m/s².
    pub gravity: Vector3<f64>,
}

impl<const N: usize> ScalarField<N> for GravityPotential<'_, N> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        let links: [LinkState<T>; N] = self.metric.links(q);
        self.metric.chain().gravity_potential(&links, &self.gravity)
    }
}
