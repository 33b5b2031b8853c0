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
//!
//! # Several constraints
//!
//! The same law holds the tool on the intersection of `c` surfaces ([`Surfaces`]; a line or a
//! circle in space, `c = 2`), with `u⊥ = Σₐ λₐ grad Ψₐ` from the Gram system (see
//! [`crate::contact`](mod@crate::contact)) and `P` the g-orthogonal projection onto
//! `T_q N = (grad Ψ₁, …, grad Ψ_c)^⊥`. LaSalle's argument is unchanged: on `N` (invariant, with
//! `Ψ = Ψ' = 0`) `E = ½|v|² + V` has `E' = −k |P v|²`, so bounded motions approach the critical
//! points of `V|N`. With `c ≥ D` the constraints in the workspace meet in isolated points (or
//! not at all): the tool cannot move, `V ∘ x` is constant on each component of `N`, and there
//! is nothing to regulate; the controller reports that as
//! [`ControlError::DegenerateConstraint`] instead of integrating a self-motion.

use crate::contact::{ConstraintForceOf, GRADIENT_TOL, RANK_TOL, Stabilization, normal_contacts};
use crate::error::ControlError;
use crate::regulator::ToolRegulatorOf;
use crate::surface::{Surfaces, ToolConstraint, constraint_jets};
use covariant_geom::GeomError;
use covariant_geom::integrate::{Holonomic, Projection};
use covariant_geom::submanifold::gram_cholesky;
use covariant_mechanics::model::JointAllocator;
use covariant_mechanics::{KineticMetric, Model};
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, OMatrix, OVector, SMatrix, SVector};

/// The constrained tool regulator of Theorem 3.4: a [`ToolRegulatorOf`] (target on the surface,
/// gains) and the surface `S = Φ⁻¹(0)` (or `C` surfaces, [`Surfaces`]), for `Q` joints: see the
/// aliases
/// [`ConstrainedRegulator`] (size fixed at compile time) and [`DynConstrainedRegulator`] (size
/// known at run time).
///
/// Its control is computed from the tool's jet, one factorization of `M` and the geodesic
/// spray `Γ(v, v)` ([`Model::spray_and_sharps`]): no `∂M`, so one code serves both sizes.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstrainedRegulatorOf<Q: Dim, const D: usize, S, const C: usize = 1>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The unconstrained regulator supplying `x`, `x_d`, `V`, `k₁` and `k`.
    pub regulator: ToolRegulatorOf<Q, D>,
    /// The surface function `Φ` (`C` of them).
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
pub type ConstrainedRegulator<const N: usize, const D: usize, S, const C: usize = 1> =
    ConstrainedRegulatorOf<Const<N>, D, S, C>;
/// The constrained regulator of a chain whose size is known at run time.
pub type DynConstrainedRegulator<const D: usize, S, const C: usize = 1> =
    ConstrainedRegulatorOf<Dyn, D, S, C>;

impl<Q: Dim, const D: usize, const C: usize, S: Surfaces<D, C>> ConstrainedRegulatorOf<Q, D, S, C>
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
    ) -> Result<SVector<f64, C>, ControlError> {
        Ok(self.surface.phis(&self.regulator.tool.position(system, q)?))
    }

    /// The control acceleration `u = Σₐ λₐ grad Ψₐ − k P v − P grad V`, the constraint force
    /// and the geodesic spray `Γ(v, v)` at `(q, v)`, from one kinematics pass (the tool's jet)
    /// and one factorization of `M` (any size).
    ///
    /// # Errors
    /// [`ControlError::DegenerateConstraint`] when `C ≥ D` (the constraints leave the tool
    /// isolated points); [`covariant_geom::GeomError::RankDeficient`] (wrapped) where a
    /// `grad_g Ψₐ` vanishes or depends on the others (naming it);
    /// [`ControlError::OffConstraint`] beyond [`ConstrainedRegulatorOf::drift_tol`]; a state
    /// that does not fit `system`; a mass matrix that is not positive definite.
    #[allow(clippy::type_complexity)]
    pub fn control<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<(OVector<f64, Q>, ConstraintForceOf<Q, C>, OVector<f64, Q>), ControlError> {
        if C >= D {
            return Err(degenerate::<C, D>());
        }
        let tool = self.regulator.tool.jet(system, q, v)?;
        let jets = constraint_jets(&self.surface, &tool, v);
        let dv = self.regulator.potential_differential_from(&tool, q)?;
        let (gamma, grad_psi, [grad_v]) =
            system.spray_and_sharp_groups(q, v, jets.each_ref().map(|j| &j.differential), [&dv])?;
        let c = normal_contacts(
            q,
            &jets,
            v,
            grad_psi,
            &gamma,
            &self.stabilization,
            self.drift_tol,
        )?;
        // u = u⊥ − P (k v + grad V): one projection of the combined tangent field
        let mut w = grad_v;
        w.axpy(self.regulator.k, v, 1.0);
        let u = &c.normal_force - c.tangent_part(&w);
        Ok((u, c, gamma))
    }

    /// The control acceleration `u = Σₐ λₐ grad Ψₐ − k P v − P grad V` and the constraint
    /// force.
    ///
    /// # Errors
    /// As [`ConstrainedRegulatorOf::control`].
    pub fn acceleration<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<(OVector<f64, Q>, ConstraintForceOf<Q, C>), ControlError> {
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
    ) -> SurfaceProjection<'a, M, D, S, C> {
        SurfaceProjection {
            regulator: self,
            system,
            tol: 1e-12,
            max_iterations: 50,
        }
    }
}

impl<const N: usize, const D: usize, const C: usize, S: Surfaces<D, C>>
    ConstrainedRegulatorOf<Const<N>, D, S, C>
{
    /// The constraint `Ψ = Φ ∘ x` on the configuration space, as a smooth map (for geom's
    /// level sets and the equilibrium analysis).
    pub fn constraint<'a>(&'a self, model: &'a KineticMetric<N>) -> ToolConstraint<'a, N, D, S> {
        ToolConstraint::new(self.regulator.tool.on(model), &self.surface)
    }

    /// `Ψ(q)`.
    pub fn psi(&self, model: &KineticMetric<N>, q: &SVector<f64, N>) -> SVector<f64, C> {
        self.surface.phis(&covariant_geom::SmoothMap::value(
            &self.regulator.tool.on(model),
            q,
        ))
    }
}

/// The projection of a state onto `N = Ψ⁻¹(0)` and its tangent bundle, for a chain of either
/// size and `C` constraints: Newton's iteration with the minimum-g-norm correction
/// `q ← q − Σₐ grad_g Ψₐ (A⁻¹ Ψ)ₐ` (for `c = 1`, `q − grad Ψ Ψ / |grad Ψ|²`) until
/// `|Ψ| ≤ 1e-12`, then `v ← P v`, the g-orthogonal projection onto `T_q N`. Made by
/// [`ConstrainedRegulatorOf::projection`]; it is [`covariant_geom::LevelSet`]'s projection
/// with the gradients from the plant model (one factorization of `M` per step) so that it
/// serves run-time sizes.
pub struct SurfaceProjection<'a, M: Model, const D: usize, S, const C: usize = 1>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    regulator: &'a ConstrainedRegulatorOf<M::Dim, D, S, C>,
    system: &'a M,
    tol: f64,
    max_iterations: usize,
}

/// `Ψ(q)`, `DΨ(q)`, the gradients `grad_g Ψₐ` and the Cholesky factor of their Gram matrix.
type Normal<Q, const C: usize> = (
    SVector<f64, C>,
    [OVector<f64, Q>; C],
    [OVector<f64, Q>; C],
    SMatrix<f64, C, C>,
);

impl<M: Model, const D: usize, const C: usize, S: Surfaces<D, C>> SurfaceProjection<'_, M, D, S, C>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    /// `Ψ(q)`, `DΨ(q)`, the gradients and the Gram factor, or the typed errors of vanishing or
    /// dependent gradients.
    fn normal(&self, q: &OVector<f64, M::Dim>) -> Result<Normal<M::Dim, C>, GeomError> {
        let tool = &self.regulator.regulator.tool;
        let (x, j) = tool
            .position_and_jacobian(self.system, q)
            .map_err(projection_error)?;
        let jets = self.regulator.surface.jets(&x);
        let value = SVector::<f64, C>::from_fn(|a, _| jets[a].0);
        let differentials = jets.map(|(_, grad_phi, _)| j.tr_mul(&grad_phi));
        let zero = OVector::<f64, M::Dim>::zeros_generic(self.system.dim(), Const::<1>);
        let (_, gradients, []) = self
            .system
            .spray_and_sharp_groups(q, &zero, differentials.each_ref(), [])
            .map_err(projection_error)?;
        let gram = SMatrix::<f64, C, C>::from_fn(|a, b| {
            0.5 * (differentials[a].dot(&gradients[b]) + differentials[b].dot(&gradients[a]))
        });
        let chol =
            gram_cholesky(&gram, GRADIENT_TOL, RANK_TOL).map_err(|a| GeomError::RankDeficient {
                q: q.iter().copied().collect(),
                constraint: a,
            })?;
        Ok((value, differentials, gradients, chol))
    }
}

impl<M: Model, const D: usize, const C: usize, S: Surfaces<D, C>> Projection<OVector<f64, M::Dim>>
    for SurfaceProjection<'_, M, D, S, C>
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
            let (value, differentials, gradients, chol) = self.normal(q)?;
            let r = value.norm();
            if r < best.0 {
                best = (r, q.clone());
            }
            if r <= self.tol {
                // v ← v − Σ grad Ψₐ (A⁻¹ DΨ v)ₐ
                let rate = SVector::<f64, C>::from_fn(|a, _| differentials[a].dot(v));
                let mu = covariant_geom::scalar::cholesky_solve(&chol, &rate);
                for (a, g) in gradients.iter().enumerate() {
                    v.axpy(-mu[a], g, 1.0);
                }
                return Ok(());
            }
            if it == self.max_iterations {
                break;
            }
            let step = covariant_geom::scalar::cholesky_solve(&chol, &value);
            for (a, g) in gradients.iter().enumerate() {
                q.axpy(-step[a], g, 1.0);
            }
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
impl<M: Model, const D: usize, const C: usize, S: Surfaces<D, C>> Holonomic<OVector<f64, M::Dim>>
    for SurfaceProjection<'_, M, D, S, C>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    fn count(&self) -> usize {
        C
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
                for (a, (phi, grad_phi, _)) in
                    self.regulator.surface.jets(&x).into_iter().enumerate()
                {
                    if a < value.len() {
                        value[a] = phi;
                        jacobian.set_row(a, &j.tr_mul(&grad_phi).transpose());
                    }
                }
            }
            Err(_) => value[0] = f64::NAN,
        }
        (value, jacobian)
    }
}

/// The typed report of `c ≥ D` constraints on a tool in `R^D`.
#[cold]
fn degenerate<const C: usize, const D: usize>() -> ControlError {
    ControlError::DegenerateConstraint {
        constraints: C,
        workspace: D,
    }
}

/// A plant or tool error met while projecting, as the geometric error the integrators report.
fn projection_error(e: impl std::fmt::Display) -> GeomError {
    GeomError::InvalidArgument {
        name: "projection onto the constraint surface",
        reason: e.to_string(),
    }
}
