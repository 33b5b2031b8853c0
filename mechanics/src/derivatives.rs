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
//! and `∂ₖ Mⱼᵢ = ∂ₖ Mᵢⱼ`. One kernel ([`mass_matrix_partials_into`]) serves both sizes. The
//! tests check these against the automatic-differentiation path and the Pinocchio fixtures.

use crate::chain::LinkState;
use crate::spatial::{Force, SpatialInertia};
use nalgebra::SMatrix;

/// `M(q)` and its partials `∂ₖM(q)` from link states of [`Chain::forward_kinematics`]
/// (`f64` only), for a size fixed at compile time: [`mass_matrix_partials_into`] on stack
/// arrays.
///
/// [`Chain::forward_kinematics`]: crate::Chain::forward_kinematics
#[inline]
pub fn mass_matrix_partials<const N: usize>(
    links: &[LinkState<f64>; N],
) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
    let mut composite = [SpatialInertia::<f64>::zero(); N];
    let mut forces = [Force::<f64>::zero(); N];
    let mut m = SMatrix::<f64, N, N>::zeros();
    let mut dm = [SMatrix::<f64, N, N>::zeros(); N];
    mass_matrix_partials_into(links, &mut composite, &mut forces, &mut m, &mut dm);
    (m, dm)
}

/// The kernel of the mass matrix and its partials over a workspace (the Model/Data split):
/// `links` from [`Chain::forward_kinematics`], scratch `composite` and `forces` of `n` entries
/// each, and outputs `m` (`n × n`) and `dm` (`n` matrices `∂ₖM`), of any matrix storage:
/// stack arrays for a fixed size ([`mass_matrix_partials`]), vectors and `DMatrix` at run time
/// ([`DynamicLagrangian::mass_matrix_partials`](crate::DynamicLagrangian::mass_matrix_partials)).
/// The composite inertias, then the three cases of the module documentation. Every entry of
/// `m` and `dm` is written.
///
/// [`Chain::forward_kinematics`]: crate::Chain::forward_kinematics
#[inline(always)]
pub fn mass_matrix_partials_into<Mat>(
    links: &[LinkState<f64>],
    composite: &mut [SpatialInertia<f64>],
    forces: &mut [Force<f64>],
    m: &mut Mat,
    dm: &mut [Mat],
) where
    Mat: std::ops::IndexMut<(usize, usize), Output = f64>,
{
    let n = links.len();
    debug_assert!(composite.len() == n && forces.len() == n && dm.len() == n);
    let (composite, forces, dm) = (&mut composite[..n], &mut forces[..n], &mut dm[..n]);
    let mut acc = SpatialInertia::zero();
    for j in (0..n).rev() {
        acc = acc.add(&links[j].inertia);
        composite[j] = acc;
    }
    for j in 0..n {
        forces[j] = composite[j].apply(&links[j].subspace);
        for i in 0..=j {
            let mij = links[i].subspace.dot(&forces[j]);
            m[(i, j)] = mij;
            m[(j, i)] = mij;
        }
    }
    for (k, dmk) in dm.iter_mut().enumerate() {
        let sk = &links[k].subspace;
        for j in 0..n {
            if k <= j {
                // k ≤ i: zero
                for i in k..=j {
                    dmk[(i, j)] = 0.0;
                    dmk[(j, i)] = 0.0;
                }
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
}
