//! Shared proptest strategies for the geometry tests.

use covariant_geom::{Metric, Real};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

/// A random smooth metric on Rᴺ: `G(q) = L(q) L(q)ᵀ + ε I` with
/// `L(q)ᵢⱼ = aᵢⱼ + bᵢⱼ sin(cᵢⱼ · q + dᵢⱼ)`, positive definite everywhere.
#[derive(Clone, Debug)]
pub struct RandomMetric<const N: usize> {
    pub a: SMatrix<f64, N, N>,
    pub b: SMatrix<f64, N, N>,
    pub c: [[SVector<f64, N>; N]; N],
    pub d: SMatrix<f64, N, N>,
    pub eps: f64,
}

impl<const N: usize> Metric<N> for RandomMetric<N> {
    fn matrix<T: Real>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        let l = SMatrix::<T, N, N>::from_fn(|i, j| {
            let mut phase = T::from(self.d[(i, j)]);
            for k in 0..N {
                phase += q[k] * self.c[i][j][k];
            }
            phase.sin() * self.b[(i, j)] + self.a[(i, j)]
        });
        l * l.transpose() + SMatrix::<T, N, N>::identity() * T::from(self.eps)
    }
}

/// Strategy for [`RandomMetric`] with coefficients of order one.
pub fn random_metric<const N: usize>() -> impl Strategy<Value = RandomMetric<N>> {
    let m = || proptest::collection::vec(-1.0f64..1.0, N * N);
    let cs = proptest::collection::vec(-1.5f64..1.5, N * N * N);
    (m(), m(), cs, m(), 0.2f64..1.0).prop_map(|(a, b, c, d, eps)| RandomMetric {
        a: SMatrix::from_iterator(a) + SMatrix::identity() * 1.5,
        b: SMatrix::from_iterator(b) * 0.5,
        c: std::array::from_fn(|i| {
            std::array::from_fn(|j| SVector::from_fn(|k, _| c[(i * N + j) * N + k]))
        }),
        d: SMatrix::from_iterator(d),
        eps,
    })
}

/// Strategy for a point of Rᴺ in a box of half-width `r`.
pub fn point<const N: usize>(r: f64) -> impl Strategy<Value = SVector<f64, N>> {
    proptest::collection::vec(-r..r, N).prop_map(SVector::from_iterator)
}
