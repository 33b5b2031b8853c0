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

use crate::contact::{ContactOf, GRADIENT_TOL, Stabilization, normal_contact};
use crate::error::ControlError;
use crate::regulator::ToolRegulatorOf;
use crate::surface::{Surface, ToolConstraint, constraint_jet};
use covariant_geom::GeomError;
use covariant_geom::integrate::{Holonomic, Projection};
use covariant_mechanics::model::JointAllocator;
use covariant_mechanics::{KineticMetric, Model};
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, OMatrix, OVector, SVector};

/// The constrained tool regulator of Theorem 3.4: a [`ToolRegulatorOf`] (target on the surface,
/// gains) and the surface `S = Φ⁻¹(0)`, for `Q` joints: see the aliases
/// [`ConstrainedRegulator`] (size fixed at compile time) and [`DynConstrainedRegulator`] (size
/// known at run time).
///
/// Its control is computed from the tool's jet, one factorization of `M` and the geodesic
/// spray `Γ(v, v)` ([`Model::spray_and_sharps`]): no `∂M`, so one code serves both sizes.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstrainedRegulatorOf<Q: Dim, const D: usize, S>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The unconstrained regulator supplying `x`, `x_d`, `V`, `k₁` and `k`.
    pub regulator: ToolRegulatorOf<Q, D>,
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

/// The constrained regulator of a chain whose size `N` is fixed at compile time.
pub type ConstrainedRegulator<const N: usize, const D: usize, S> =
    ConstrainedRegulatorOf<Const<N>, D, S>;
/// The constrained regulator of a chain whose size is known at run time.
pub type DynConstrainedRegulator<const D: usize, S> = ConstrainedRegulatorOf<Dyn, D, S>;

impl<Q: Dim, const D: usize, S: Surface<D>> ConstrainedRegulatorOf<Q, D, S>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The constrained regulator.
    pub fn new(regulator: ToolRegulatorOf<Q, D>, surface: S) -> Self {
        ConstrainedRegulatorOf {
            regulator,
            surface,
            stabilization: Stabilization::default(),
            drift_tol: f64::INFINITY,
        }
    }

    /// Sets the drift from `N` the closed loop accepts ([`ConstrainedRegulatorOf::drift_tol`]).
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

    /// `Ψ(q) = Φ(x(q))` on `system` (any size).
    ///
    /// # Errors
    /// If `q` does not fit `system`.
    pub fn constraint_value<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
    ) -> Result<f64, ControlError> {
        Ok(self.surface.phi(&self.regulator.tool.position(system, q)?))
    }

    /// The control acceleration `u = λ grad Ψ − k P v − P grad V`, the contact terms and the
    /// geodesic spray `Γ(v, v)` at `(q, v)`, from one kinematics pass (the tool's jet) and one
    /// factorization of `M` (any size).
    ///
    /// # Errors
    /// [`covariant_geom::GeomError::RankDeficient`] (wrapped) where `grad_g Ψ` vanishes;
    /// [`ControlError::OffConstraint`] beyond [`ConstrainedRegulatorOf::drift_tol`]; a state
    /// that does not fit `system`; a mass matrix that is not positive definite.
    #[allow(clippy::type_complexity)]
    pub fn control<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<(OVector<f64, Q>, ContactOf<Q>, OVector<f64, Q>), ControlError> {
        let tool = self.regulator.tool.jet(system, q, v)?;
        let jet = constraint_jet(&self.surface, &tool, v);
        let dv = self.regulator.potential_differential_from(&tool, q)?;
        let (gamma, [grad_psi, grad_v]) =
            system.spray_and_sharps(q, v, [&jet.differential, &dv])?;
        let c = normal_contact(
            q,
            &jet,
            v,
            grad_psi,
            &gamma,
            &self.stabilization,
            self.drift_tol,
        )?;
        let u = &c.normal_force - c.tangent_part(v) * self.regulator.k - c.tangent_part(&grad_v);
        Ok((u, c, gamma))
    }

    /// The control acceleration `u = λ grad Ψ − k P v − P grad V` and the contact terms.
    ///
    /// # Errors
    /// As [`ConstrainedRegulatorOf::control`].
    pub fn acceleration<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<(OVector<f64, Q>, ContactOf<Q>), ControlError> {
        let (u, c, _) = self.control(system, q, v)?;
        Ok((u, c))
    }

    /// The closed-loop acceleration `q'' = u − Γ(v, v)`: the torque `dU + G u` makes the
    /// plant's equation `D q'/dt = u`.
    ///
    /// # Errors
    /// As [`ConstrainedRegulatorOf::control`].
    #[inline]
    pub fn closed_loop_acceleration<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        let (u, _, gamma) = self.control(system, q, v)?;
        Ok(u - gamma)
    }

    /// The joint torque `τ = dU + G u`.
    ///
    /// # Errors
    /// As [`ConstrainedRegulatorOf::control`].
    pub fn torque<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        let (u, _) = self.acceleration(system, q, v)?;
        Ok(system.gravity_torque(q)? + system.mass_matrix(q)? * u)
    }

    /// The projection of `(q, v)` onto `N` and `T N` on `system`, against drift.
    pub fn projection<'a, M: Model<Dim = Q>>(
        &'a self,
        system: &'a M,
    ) -> SurfaceProjection<'a, M, D, S> {
        SurfaceProjection {
            regulator: self,
            system,
            tol: 1e-12,
            max_iterations: 50,
        }
    }
}

impl<const N: usize, const D: usize, S: Surface<D>> ConstrainedRegulatorOf<Const<N>, D, S> {
    /// The constraint `Ψ = Φ ∘ x` on the configuration space, as a smooth map (for geom's
    /// level sets and the equilibrium analysis).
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
}

/// The projection of a state onto `N = Ψ⁻¹(0)` and its tangent bundle, for a chain of either
/// size: Newton's iteration `q ← q − grad_g Ψ Ψ / |grad_g Ψ|²` (g-orthogonal steps) until
/// `|Ψ| ≤ 1e-12`, then `v ← P v`, the g-orthogonal projection onto `T_q N`. Made by
/// [`ConstrainedRegulatorOf::projection`]; it is the codimension-one case of
/// [`covariant_geom::LevelSet`]'s projection, with the gradient from the plant model so that it
/// serves run-time sizes.
pub struct SurfaceProjection<'a, M: Model, const D: usize, S>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    regulator: &'a ConstrainedRegulatorOf<M::Dim, D, S>,
    system: &'a M,
    tol: f64,
    max_iterations: usize,
}

impl<M: Model, const D: usize, S: Surface<D>> SurfaceProjection<'_, M, D, S>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    /// `Ψ(q)`, `dΨ(q)` and `grad_g Ψ(q)`, or the typed errors of a vanishing gradient.
    #[allow(clippy::type_complexity)]
    fn normal(
        &self,
        q: &OVector<f64, M::Dim>,
    ) -> Result<(f64, OVector<f64, M::Dim>, OVector<f64, M::Dim>), GeomError> {
        let tool = &self.regulator.regulator.tool;
        let (x, j) = tool
            .position_and_jacobian(self.system, q)
            .map_err(projection_error)?;
        let (value, grad_phi, _) = self.regulator.surface.jet(&x);
        let differential = j.tr_mul(&grad_phi);
        let gradient = self
            .system
            .sharp(q, &differential)
            .map_err(projection_error)?;
        let norm2 = differential.dot(&gradient);
        if norm2.is_nan() || norm2 <= GRADIENT_TOL * GRADIENT_TOL {
            return Err(GeomError::RankDeficient {
                q: q.iter().copied().collect(),
                constraint: 0,
            });
        }
        Ok((value, differential, gradient / norm2))
    }
}

impl<M: Model, const D: usize, S: Surface<D>> Projection<OVector<f64, M::Dim>>
    for SurfaceProjection<'_, M, D, S>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    fn project(
        &self,
        q: &mut OVector<f64, M::Dim>,
        v: &mut OVector<f64, M::Dim>,
    ) -> Result<(), GeomError> {
        let mut best = (f64::INFINITY, q.clone());
        for it in 0..=self.max_iterations {
            let (value, differential, scaled_gradient) = self.normal(q)?;
            if value.abs() < best.0 {
                best = (value.abs(), q.clone());
            }
            if value.abs() <= self.tol {
                // v ← v − grad Ψ dΨ(v) / |grad Ψ|²
                let rate = differential.dot(v);
                *v -= scaled_gradient * rate;
                return Ok(());
            }
            if it == self.max_iterations {
                break;
            }
            *q -= scaled_gradient * value;
        }
        Err(GeomError::NotConverged {
            what: "projection onto the constraint surface",
            iterations: self.max_iterations,
            residual: best.0,
            estimate: best.1.iter().copied().collect(),
        })
    }
}

/// `Ψ` as the holonomic constraint of [`covariant_geom::integrate::Method::Rattle`], for a
/// chain of either size.
impl<M: Model, const D: usize, S: Surface<D>> Holonomic<OVector<f64, M::Dim>>
    for SurfaceProjection<'_, M, D, S>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    fn count(&self) -> usize {
        1
    }

    fn jet(
        &self,
        q: &OVector<f64, M::Dim>,
    ) -> (OVector<f64, M::Dim>, OMatrix<f64, M::Dim, M::Dim>) {
        let dim = self.system.dim();
        let mut value = OVector::<f64, M::Dim>::zeros_generic(dim, Const::<1>);
        let mut jacobian = OMatrix::<f64, M::Dim, M::Dim>::zeros_generic(dim, dim);
        // a state the tool is not defined at (it fits the plant: the integrator checked it)
        // gives a non-finite jet, which RATTLE reports as a non-finite state
        match self
            .regulator
            .regulator
            .tool
            .position_and_jacobian(self.system, q)
        {
            Ok((x, j)) => {
                let (phi, grad_phi, _) = self.regulator.surface.jet(&x);
                value[0] = phi;
                jacobian.set_row(0, &j.tr_mul(&grad_phi).transpose());
            }
            Err(_) => value[0] = f64::NAN,
        }
        (value, jacobian)
    }
}

/// A plant or tool error met while projecting, as the geometric error the integrators report.
fn projection_error(e: impl std::fmt::Display) -> GeomError {
    GeomError::InvalidArgument {
        name: "projection onto the constraint surface",
        reason: e.to_string(),
    }
}
