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
use covariant_mechanics::derivatives::mass_matrix_partials;
use covariant_mechanics::{KineticMetric, Lagrangian};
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
    /// The drift from `N` that the closed loop accepts: the contact force is evaluated where
    /// `|Ψ(q)| ≤ drift_tol` and `|dΨ_q(v)| ≤ drift_tol`, and beyond that the right-hand side is a
    /// [`ControlError::OffConstraint`].
    ///
    /// The default is `f64::INFINITY`: with the stabilization terms the closed loop is a vector
    /// field on the whole state space, of which `N` (with `Ψ' = 0`) is an invariant, and with
    /// `α, β > 0` attracting, set; an integrator's trial stages and a perturbed start leave `N`
    /// slightly, and the simulation reports the drift (`max |Ψ|`). A finite value turns leaving
    /// `N` by more than that into an error.
    pub drift_tol: f64,
}

impl<const N: usize, const D: usize, S: Surface<D>> ConstrainedRegulator<N, D, S> {
    /// The constrained regulator.
    pub fn new(regulator: ToolRegulator<N, D>, surface: S) -> Self {
        ConstrainedRegulator {
            regulator,
            surface,
            stabilization: Stabilization::default(),
            drift_tol: f64::INFINITY,
        }
    }

    /// Sets the drift from `N` the closed loop accepts ([`ConstrainedRegulator::drift_tol`]).
    ///
    /// # Errors
    /// If `tol` is not positive (it may be infinite: no check).
    pub fn with_drift_tolerance(mut self, tol: f64) -> Result<Self, ControlError> {
        if tol.is_nan() || tol <= 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "drift_tol",
                reason: format!("must be positive, got {tol}"),
            });
        }
        self.drift_tol = tol;
        Ok(self)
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
    pub fn constraint<'a>(&'a self, model: &'a KineticMetric<N>) -> ToolConstraint<'a, N, D, S> {
        ToolConstraint::new(self.regulator.tool.on(model), &self.surface)
    }

    /// `Ψ(q)`.
    pub fn psi(&self, model: &KineticMetric<N>, q: &SVector<f64, N>) -> f64 {
        self.surface.phi(&covariant_geom::SmoothMap::value(
            &self.regulator.tool.on(model),
            q,
        ))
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
        // One kinematics pass for the connection (analytic ∂M) and the tool's jet.
        let metric = system.metric();
        let links = metric.links(q);
        let (g, dg) = mass_matrix_partials(&links);
        let lc = LeviCivita::from_partials(q, g, dg)?;
        let tool = self.regulator.tool.jet_from(metric.chain(), &links, v);
        let jet = self.constraint(metric).jet_from(&tool, v);
        let c = contact_from_jet(&lc, &jet, v, &self.stabilization, self.drift_tol)?;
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
