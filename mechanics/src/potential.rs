//! Potentials on the configuration space: uniform gravity, and any user function.

use crate::chain::LinkState;
use crate::kinetic::KineticMetric;
use covariant_geom::{Real, ScalarField};
use nalgebra::{SMatrix, SVector, Vector3};

/// The zero potential.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoPotential;

impl<const N: usize> ScalarField<N> for NoPotential {
    #[inline]
    fn eval<T: Real>(&self, _q: &SVector<T, N>) -> T {
        T::zero()
    }

    // Zero, without seeding the `N`-dimensional dual numbers of the defaults (on the hot
    // paths of `Lagrangian<N>`, which add the extra potential's differential).
    #[inline]
    fn value(&self, _q: &SVector<f64, N>) -> f64 {
        0.0
    }

    #[inline]
    fn differential(&self, _q: &SVector<f64, N>) -> (f64, SVector<f64, N>) {
        (0.0, SVector::zeros())
    }

    #[inline]
    fn hessian(&self, _q: &SVector<f64, N>) -> (f64, SVector<f64, N>, SMatrix<f64, N, N>) {
        (0.0, SVector::zeros(), SMatrix::zeros())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The zero field with only `eval`: the automatic-differentiation defaults.
    struct Zero;
    impl<const N: usize> ScalarField<N> for Zero {
        fn eval<T: Real>(&self, _q: &SVector<T, N>) -> T {
            T::zero()
        }
    }

    #[test]
    fn no_potential_fast_paths_match_the_ad_defaults() {
        let q = SVector::<f64, 3>::new(0.3, -1.0, 2.0);
        assert_eq!(NoPotential.value(&q), Zero.value(&q));
        assert_eq!(NoPotential.differential(&q), Zero.differential(&q));
        assert_eq!(NoPotential.hessian(&q), Zero.hessian(&q));
    }
}
