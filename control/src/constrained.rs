//! Tool regulation on a surface: Theorem 3.4 of the paper.
//!
//! With the contact force `u⊥ = λ grad_g Ψ` of Theorem 3.3 and the projection `P` onto
//! `T_q N = (grad_g Ψ)^⊥`, the control (gravity compensated)
//!
//! ```text
//! u = u⊥ − k P v − P grad_g V
//! ```
//!
//! keeps a tool that starts on `S` with tangent velocity on `S` and, by LaSalle's principle on
//! `N`, drives it to the critical points of `V|N`. The paper's extra hypothesis — for every
//! `q ∈ N` with `x(q) − x_d ⊥ T_{x(q)} S`, `x(q) = x_d` — says those critical points are only
//! the preimages of `x_d`; where it fails there are spurious constrained equilibria (see the
//! equilibrium analysis). In torque form `τ = dU + G u`.

use crate::contact::{Contact, Stabilization, contact_from_jet};
use crate::error::ControlError;
use crate::regulator::ToolRegulator;
use crate::surface::{Surface, ToolConstraint};
use covariant_geom::{LeviCivita, ScalarField};
use covariant_mechanics::Lagrangian;
use covariant_mechanics::derivatives::mass_matrix_partials;
use nalgebra::SVector;

/// The constrained tool regulator of Theorem 3.4: a [`ToolRegulator`] (target on the surface,
/// gains) and the surface `S = Φ⁻¹(0)`.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstrainedRegulator<const N: usize, const D: usize, S> {
    /// The unconstrained regulator supplying `x`, `x_d`, `V`, `k₁` and `k`.
    pub regulator: ToolRegulator<N, D>,
    /// The surface function `Φ`.
    pub surface: S,
    /// Baumgarte stabilization of the constraint (default: none).
    pub stabilization: Stabilization,
}

impl<const N: usize, const D: usize, S: Surface<D>> ConstrainedRegulator<N, D, S> {
    /// The constrained regulator.
    pub fn new(regulator: ToolRegulator<N, D>, surface: S) -> Self {
        ConstrainedRegulator {
            regulator,
            surface,
            stabilization: Stabilization::default(),
        }
    }

    /// With Baumgarte stabilization `Ψ'' + 2α Ψ' + β² Ψ = 0`.
    ///
    /// # Errors
    /// If `α` or `β` is negative or not finite.
    pub fn with_stabilization(mut self, alpha: f64, beta: f64) -> Result<Self, ControlError> {
        if !(alpha.is_finite() && beta.is_finite() && alpha >= 0.0 && beta >= 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "stabilization",
                reason: format!(
                    "alpha and beta must be finite and non-negative, got {alpha}, {beta}"
                ),
            });
        }
        self.stabilization = Stabilization { alpha, beta };
        Ok(self)
    }

    /// The constraint `Ψ = Φ ∘ x` on the configuration space.
    pub fn constraint(&self) -> ToolConstraint<'_, N, D, S> {
        ToolConstraint {
            tool: &self.regulator.tool,
            surface: &self.surface,
        }
    }

    /// `Ψ(q)`.
    pub fn psi(&self, q: &SVector<f64, N>) -> f64 {
        self.surface
            .phi(&covariant_geom::SmoothMap::value(&self.regulator.tool, q))
    }

    /// The control acceleration `u = λ grad Ψ − k P v − P grad V` and the contact terms.
    ///
    /// # Errors
    /// [`covariant_geom::GeomError::RankDeficient`] (wrapped) where `grad_g Ψ` vanishes; metric
    /// errors.
    pub fn acceleration<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, Contact<N>), ControlError> {
        let (u, c, _) = self.acceleration_with_connection(system, q, v)?;
        Ok((u, c))
    }

    /// [`ConstrainedRegulator::acceleration`] and the Levi-Civita connection at `q` it used.
    ///
    /// The connection comes from the analytic `∂M` of one kinematics pass, and the constraint's
    /// Hessian from the tool's jet ([`ToolConstraint::jet_from`]), so no second-order dual
    /// numbers run through the kinematics.
    ///
    /// # Errors
    /// As [`ConstrainedRegulator::acceleration`].
    pub fn acceleration_with_connection<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, Contact<N>, LeviCivita<N>), ControlError> {
        // One kinematics pass for the connection (analytic ∂M) and, when the tool is on the
        // same chain, for the tool's jet.
        let metric = system.metric();
        let links = metric.links(q);
        let (g, dg) = mass_matrix_partials(&links);
        let lc = LeviCivita::from_partials(q, g, dg)?;
        let tool = if self.regulator.tool.chain().same_kinematics(metric.chain()) {
            self.regulator.tool.jet_from(&links, v)
        } else {
            self.regulator.tool.jet(q, v)
        };
        let jet = self.constraint().jet_from(&tool, v);
        let c = contact_from_jet(&lc, &jet, v, &self.stabilization)?;
        let grad_v = lc.sharp(&self.regulator.potential_differential_from(&tool, q));
        let u = c.normal_force - c.tangent_part(v) * self.regulator.k - c.tangent_part(&grad_v);
        Ok((u, c, lc))
    }

    /// The joint torque `τ = dU + G u`.
    ///
    /// # Errors
    /// As [`ConstrainedRegulator::acceleration`].
    pub fn torque<P: ScalarField<N>>(
        &self,
        system: &Lagrangian<N, P>,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        let (u, _) = self.acceleration(system, q, v)?;
        Ok(system.gravity_torque(q) + system.flat(q, &u))
    }
}
