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
use crate::tool::{Tool, ToolJet};
use covariant_geom::{Real, ScalarField, SmoothMap};
use covariant_mechanics::{KineticMetric, Lagrangian};
use nalgebra::{SMatrix, SVector};

/// A posture term `V_p(q) = Σᵢ kᵢ (1 − cos(qᵢ − qᵢ*))` on revolute joint coordinates: the
/// Lyapunov variant of the paper's abstract. For the two-link arm in relative angles,
/// `q₂ = θ₂ − θ₁`, so `k = (0, k₂)`, `q* = (0, δ_d)` is the paper's
/// `V₂ = V + k₂ (1 − cos(θ₂ − θ₁ − δ_d))`, which selects the elbow branch `sign δ_d`. For
/// redundant chains it picks a posture within the self-motion manifold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Posture<const N: usize> {
    /// Stiffness per joint, `kᵢ ≥ 0` (zero leaves the joint free).
    pub stiffness: SVector<f64, N>,
    /// Target joint angles `qᵢ*`.
    pub target: SVector<f64, N>,
}

impl<const N: usize> Posture<N> {
    /// A validated posture term.
    ///
    /// # Errors
    /// If a stiffness is negative or anything is not finite.
    pub fn new(stiffness: SVector<f64, N>, target: SVector<f64, N>) -> Result<Self, ControlError> {
        if !(stiffness.iter().all(|k| k.is_finite() && *k >= 0.0)
            && target.iter().all(|x| x.is_finite()))
        {
            return Err(ControlError::InvalidParameter {
                name: "posture",
                reason: "stiffnesses must be finite and non-negative, targets finite".into(),
            });
        }
        Ok(Posture { stiffness, target })
    }

    /// `V_p(q)`, generic over the scalar.
    pub fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        let mut s = T::zero();
        for i in 0..N {
            if self.stiffness[i] != 0.0 {
                s += (T::one() - (q[i] - self.target[i]).cos()) * self.stiffness[i];
            }
        }
        s
    }

    /// `dV_p(q)ᵢ = kᵢ sin(qᵢ − qᵢ*)`.
    pub fn differential(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        SVector::from_fn(|i, _| self.stiffness[i] * (q[i] - self.target[i]).sin())
    }
}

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
    /// An optional posture term added to `V` (the Lyapunov variant).
    pub posture: Option<Posture<N>>,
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
            posture: None,
        })
    }

    /// Adds the posture term `V_p` to the artificial potential (the Lyapunov variant).
    pub fn with_posture(mut self, posture: Posture<N>) -> Self {
        self.posture = Some(posture);
        self
    }

    /// The artificial potential `V(q) = k₁/2 |x(q) − x_d|²` (plus `V_p(q)` with a posture term).
    pub fn potential(&self, model: &KineticMetric<N>, q: &SVector<f64, N>) -> f64 {
        self.potential_on(model).eval(q)
    }

    /// The potential `V` on `model` as a scalar field (for gradients, Hessians and the
    /// equilibrium analysis).
    pub fn potential_on<'a>(&'a self, model: &'a KineticMetric<N>) -> RegulatorPotential<'a, N, D> {
        RegulatorPotential {
            regulator: self,
            model,
        }
    }

    /// The differential `dV = k₁ dxᵀ (x − x_d)` (+ `dV_p`), a covector.
    pub fn potential_differential(
        &self,
        model: &KineticMetric<N>,
        q: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let (x, j) = self.tool.on(model).value_and_jacobian(q);
        self.differential_at(q, &x, &j)
    }

    /// [`ToolRegulator::potential_differential`] from the tool's jet at `q` (already computed).
    pub fn potential_differential_from(
        &self,
        tool: &ToolJet<N, D>,
        q: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.differential_at(q, &tool.position, &tool.jacobian)
    }

    fn differential_at(
        &self,
        q: &SVector<f64, N>,
        x: &SVector<f64, D>,
        j: &SMatrix<f64, D, N>,
    ) -> SVector<f64, N> {
        let dv = j.transpose() * (x - self.target) * self.k1;
        match &self.posture {
            Some(p) => dv + p.differential(q),
            None => dv,
        }
    }

    /// The tool error `|x(q) − x_d|`.
    pub fn tool_error(&self, model: &KineticMetric<N>, q: &SVector<f64, N>) -> f64 {
        (self.tool.on(model).value(q) - self.target).norm()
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
            - self.potential_differential(system.metric(), q)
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
            &(system.gravity_torque(q) - self.potential_differential(system.metric(), q)),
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
        system.kinetic_energy(q, v) + self.potential(system.metric(), q)
    }
}

/// The regulator's potential `V = k₁/2 |x(q) − x_d|²` (plus the posture term) on a model, as a
/// scalar field generic over the scalar, so that geom's gradients and covariant Hessians apply
/// to it: made by [`ToolRegulator::potential_on`].
#[derive(Clone, Copy, Debug)]
pub struct RegulatorPotential<'a, const N: usize, const D: usize> {
    /// The regulator (tool frame, target, gains).
    pub regulator: &'a ToolRegulator<N, D>,
    /// The model the tool is evaluated on.
    pub model: &'a KineticMetric<N>,
}

impl<const N: usize, const D: usize> ScalarField<N> for RegulatorPotential<'_, N, D> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        let reg = self.regulator;
        let x = reg.tool.on(self.model).eval(q);
        let mut e2 = T::zero();
        for i in 0..D {
            let d = x[i] - reg.target[i];
            e2 += d * d;
        }
        let v = e2 * (0.5 * reg.k1);
        match &reg.posture {
            Some(p) => v + p.eval(q),
            None => v,
        }
    }
}
