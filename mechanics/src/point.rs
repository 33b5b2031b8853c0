//! Velocity kinematics of a point fixed on a link: its Jacobian and the Jacobian's rate of
//! change along a joint velocity, from one forward-kinematics pass, in `f64`.
//!
//! With world-frame motion subspaces at the origin `Sᵢ = (ωᵢ, vᵢ)`, the velocity of a point `x`
//! is `Σᵢ (vᵢ + ωᵢ × x) q'ᵢ`, so column `i` of the point Jacobian is `Jᵢ = vᵢ + ωᵢ × x` (zero for
//! joints that do not move the link, `i ⋠ link`). Along a joint velocity `q'`, the subspace moves with its link:
//! `Sᵢ' = Vᵢ × Sᵢ` (spatial motion cross product) with `Vᵢ = Σ_{j ⪯ i} Sⱼ q'ⱼ` the spatial
//! velocity of link `i`, and the point moves with `x' = J q'`. Hence
//!
//! ```text
//! J'ᵢ = vᵢ' + ωᵢ' × x + ωᵢ × x'        (J' = D_{q'} J = Σₖ ∂ₖJ q'ₖ),
//! ```
//!
//! and `J' q'` is the point's acceleration at `q'' = 0` (the "velocity product" term). These
//! give the second derivatives of anything composed with the tool map, e.g. the Hessian-vector
//! product of a constraint `Ψ = Φ ∘ x`: `∇²Ψ q' = Jᵀ ∇²Φ (J q') + J'ᵀ ∇Φ`, without
//! second-order dual numbers. The tests check `J'` against a dual-number derivative of `J`.

use crate::chain::{Chain, LinkState};
use crate::spatial::Motion;
use nalgebra::Vector3;

/// A point's position, Jacobian and Jacobian rate (each 3 × n, row-major slices of length `3n`).
impl Chain {
    /// The translational Jacobian `J` of the point `offset` fixed on link `link` and its rate
    /// `J' = D_v J` along the joint velocity `v`, into `jac` and `jac_dot` (3 × n, row-major);
    /// returns the point's world position. `links` are the `f64` link states at `q`.
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{LinkState, sample_models::paper_arm};
    /// use nalgebra::Vector3;
    /// let arm = paper_arm();
    /// let mut links = [LinkState::zero(); 2];
    /// arm.forward_kinematics(&[0.0, 0.0], &mut links);
    /// let (mut j, mut jd) = ([0.0; 6], [0.0; 6]);
    /// let x = arm.point_jacobian_rate(&links, 1, &Vector3::new(0.5, 0.0, 0.0), &[1.0, 0.0], &mut j, &mut jd);
    /// // stretched arm of length 1 turning at 1 rad/s about the base: centripetal −1 along x.
    /// let acc_x = jd[0] * 1.0 + jd[1] * 0.0;
    /// assert!((x[0] - 1.0).abs() < 1e-15 && (acc_x + 1.0).abs() < 1e-15);
    /// ```
    pub fn point_jacobian_rate(
        &self,
        links: &[LinkState<f64>],
        link: usize,
        offset: &Vector3<f64>,
        v: &[f64],
        jac: &mut [f64],
        jac_dot: &mut [f64],
    ) -> Vector3<f64> {
        let n = self.dof();
        debug_assert!(links.len() == n && v.len() == n && jac.len() == 3 * n);
        debug_assert_eq!(jac_dot.len(), 3 * n);
        let x = self.point_position(links, link, offset);
        // x' = Σ_{i ≤ link} Jᵢ vᵢ
        let mut x_dot = Vector3::zeros();
        for i in (0..=link.min(n.saturating_sub(1))).filter(|&i| self.supports(i, link)) {
            let s = &links[i].subspace;
            x_dot += (s.v + s.w.cross(&x)) * v[i];
        }
        let mut vel = Motion::<f64>::zero();
        for i in 0..n {
            let (col, col_dot) = if !self.supports(i, link) {
                (Vector3::zeros(), Vector3::zeros())
            } else {
                let s = &links[i].subspace;
                vel.w += s.w * v[i];
                vel.v += s.v * v[i];
                let s_dot = vel.cross(s);
                (
                    s.v + s.w.cross(&x),
                    s_dot.v + s_dot.w.cross(&x) + s.w.cross(&x_dot),
                )
            };
            for r in 0..3 {
                jac[r * n + i] = col[r];
                jac_dot[r * n + i] = col_dot[r];
            }
        }
        x
    }
}
