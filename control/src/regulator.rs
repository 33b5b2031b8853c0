//! Tool regulation: the Riemannian PD law of Theorem 3.2 of the paper.
//!
//! With `V(q) = k₁/2 |x(q) − x_d|²` and gravity compensated, the control acceleration
//!
//! ```text
//! u(q, v) = grad_g U(q) − k v − grad_g V(q)
//! ```
//!
//! turns the equation of motion `D q'/dt = −grad_g U + u` into `D q'/dt = −grad_g V − k q'`, along
//! which the closed-loop energy `E = ½ |v|²_g + V` decays as `dE/dt = −k |v|²_g`. In torque form
//! (`τ = G u`): `τ = dU − k G v − dV`, `dV = k₁ dxᵀ (x − x_d)`.
//!
//! **What the theorem needs, and what is true.** The paper assumes a tool function "without
//! singularities". On a compact configuration space (the torus of a revolute arm) that never
//! holds: `|x|²` attains a maximum, where `dx` is not onto. What LaSalle's principle gives is that
//! `(q, v)` converges to the set of equilibria `{dV = 0} × {0}`, and `dV_q = k₁ (x − x_d)ᵀ dx_q`
//! vanishes both on `x⁻¹(x_d)` and at singular points where `x − x_d ⊥ im dx_q`. Those are the
//! spurious equilibria; the equilibrium analysis of this crate finds and classifies them.

use crate::error::ControlError;
use crate::tool::Tool;
use covariant_geom::ScalarField;
use covariant_mechanics::Lagrangian;
use nalgebra::SVector;

/// The tool regulator of Theorem 3.2: target `x_d`, stiffness `k₁ > 0`, damping `k > 0`.
#[derive(Clone, Debug, PartialEq)]
pub struct ToolRegulator<const N: usize, const D: usize> {
    /// The tool map.
    pub tool: Tool<N, D>,
    /// The target `x_d`.
    pub target: SVector<f64, D>,
    /// The stiffness `k₁` of `V = k₁/2 |x − x_d|²`.
    pub k1: f64,
    /// The damping `k`.
    pub k: f64,
}

impl<const N: usize, const D: usize> ToolRegulator<N, D> {
    /// A regulator with validated gains.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for non-positive or non-finite gains or a non-finite
    /// target.
    pub fn new(
        tool: Tool<N, D>,
        target: SVector<f64, D>,
        k1: f64,
        k: f64,
    ) -> Result<Self, ControlError> {
        for (name, g) in [("k1", k1), ("k", k)] {
            if !(g.is_finite() && g > 0.0) {
                return Err(ControlError::InvalidParameter {
                    name,
                    reason: format!("must be positive, got {g}"),
                });
            }
        }
        if !target.iter().all(|x| x.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "target",
                reason: "not finite".into(),
            });
        }
        Ok(ToolRegulator {
            tool,
            target,
            k1,
            k,
        })
    }

    /// The artificial potential `V(q) = k₁/2 |x(q) − x_d|²`.
    pub fn potential(&self, q: &SVector<f64, N>) -> f64 {
        let e = covariant_geom::SmoothMap::value(&self.tool, q) - self.target;
        0.5 * self.k1 * e.norm_squared()
    }

    /// The differential `dV = k₁ dxᵀ (x − x_d)` (a covector).
    pub fn potential_differential(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        let (x, j) = self.tool.value_and_jacobian(q);
        j.transpose() * (x - self.target) * self.k1
    }

    /// The control torque `τ = dU − k G v − dV` (a covector), for `system`.
    pub fn torque<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        system.gravity_torque(q)
            - system.mass_matrix(q) * v * self.k
            - self.potential_differential(q)
    }

    /// The control acceleration `u = grad_g U − k v − grad_g V` (a vector), the paper's form.
    ///
    /// # Errors
    /// If the mass matrix is not positive definite at `q`.
    pub fn acceleration<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        let grad = system.sharp(
            q,
            &(system.gravity_torque(q) - self.potential_differential(q)),
        )?;
        Ok(grad - v * self.k)
    }

    /// The closed-loop energy `E = ½ |v|²_g + V`, non-increasing along the motion.
    pub fn energy<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> f64 {
        system.kinetic_energy(q, v) + self.potential(q)
    }
}
