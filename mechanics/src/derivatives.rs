//! Analytic partial derivatives of the mass matrix of a serial chain, `∂ₖM(q)`, in `O(n³)`
//! six-dimensional operations, used by [`KineticMetric`](crate::KineticMetric) in place of `n`
//! dual-number passes of the composite-rigid-body algorithm.
//!
//! With world-frame motion subspaces `Sᵢ`, composite inertias `Iᶜⱼ = Σ_{l ≥ j} I_l` and
//! `Fⱼ = Iᶜⱼ Sⱼ`, the mass matrix is `Mᵢⱼ = Sᵢ · Fⱼ` (`i ≤ j`). Joint `k` moves bodies `k, k+1, …`
//! rigidly, so a quantity attached to them changes by the spatial cross product with `S_k`
//! (`∂ₖ m = S_k × m` for motions, `∂ₖ f = S_k ×* f` for forces, `∂ₖ I = S_k ×* I − I S_k×` for
//! inertias), while quantities attached to earlier bodies do not change. Hence, for `i ≤ j`:
//!
//! ```text
//! k ≤ i:       ∂ₖ Mᵢⱼ = 0                                   (the whole product moves rigidly)
//! i < k ≤ j:   ∂ₖ Mᵢⱼ = Sᵢ · (S_k ×* Fⱼ)
//! j < k:       ∂ₖ Mᵢⱼ = Sᵢ · (S_k ×* (Iᶜ_k Sⱼ) − Iᶜ_k (S_k × Sⱼ))
//! ```
//!
//! and `∂ₖ Mⱼᵢ = ∂ₖ Mᵢⱼ`. The tests check these against the automatic-differentiation path and the
//! Pinocchio fixtures.

use crate::chain::LinkState;
use crate::spatial::{Force, SpatialInertia};
use nalgebra::SMatrix;

/// `M(q)` and its partials `∂ₖM(q)` from link states of [`Chain::forward_kinematics`]
/// (`f64` only): the composite inertias, then the three cases above.
///
/// [`Chain::forward_kinematics`]: crate::Chain::forward_kinematics
pub fn mass_matrix_partials<const N: usize>(
    links: &[LinkState<f64>; N],
) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
    let mut composite = [SpatialInertia::<f64>::zero(); N];
    let mut acc = SpatialInertia::zero();
    for j in (0..N).rev() {
        acc = acc.add(&links[j].inertia);
        composite[j] = acc;
    }
    let mut forces = [Force::<f64>::zero(); N];
    let mut m = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        forces[j] = composite[j].apply(&links[j].subspace);
        for i in 0..=j {
            let mij = links[i].subspace.dot(&forces[j]);
            m[(i, j)] = mij;
            m[(j, i)] = mij;
        }
    }
    let mut dm = [SMatrix::<f64, N, N>::zeros(); N];
    for (k, dmk) in dm.iter_mut().enumerate() {
        let sk = &links[k].subspace;
        for j in 0..N {
            if k <= j {
                // i < k ≤ j
                let f = sk.cross_force(&forces[j]);
                for i in 0..k {
                    let d = links[i].subspace.dot(&f);
                    dmk[(i, j)] = d;
                    dmk[(j, i)] = d;
                }
            } else {
                // j < k, all i ≤ j
                let sj = &links[j].subspace;
                let a = sk.cross_force(&composite[k].apply(sj));
                let b = composite[k].apply(&sk.cross(sj));
                let f = Force {
                    n: a.n - b.n,
                    f: a.f - b.f,
                };
                for i in 0..=j {
                    let d = links[i].subspace.dot(&f);
                    dmk[(i, j)] = d;
                    dmk[(j, i)] = d;
                }
            }
        }
    }
    (m, dm)
}
