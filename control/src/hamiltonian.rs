//! The closed loop in Hamiltonian form, for the structure-preserving integrators
//! ([`Method::GaussLegendre`], [`Method::ConformalGaussLegendre`], [`Method::Rattle`]).
//!
//! The momenta are those of the mass matrix, `p = G(q) v`. With gravity compensated, the tool
//! regulator's closed loop (Theorem 3.2 of the paper) is the damped mechanical system
//!
//! ```text
//! D q'/dt = −grad_g V − k q',     H(q, p) = ½ pᵀ G⁻¹ p + V(q),     damping −k p,
//! ```
//!
//! so it is integrated in that form ([`HamiltonianForm::Mechanical`], through geom's
//! [`Mechanical`]): Gauss-Legendre is then symplectic for the undamped part and the
//! conformally symplectic method integrates the damping exactly, reproducing the decay
//! `dE/dt = −k |v|²_g` of the closed-loop energy `E = H`. Any other law is written in the same
//! momenta with its acceleration as a force ([`HamiltonianForm::Forced`], through geom's
//! [`InMomenta`]), which is exact but not structure-preserving.
//!
//! The Hamiltonian forms need the metric as a function of the scalar (geom's [`Mechanical`] and
//! [`InMomenta`] differentiate it), which a chain of size fixed at compile time has
//! ([`Lagrangian`]); a run-time-sized plant ([`DynamicLagrangian`]) runs the explicit methods,
//! and a structure-preserving method on it is the integrator's typed error. [`Plant`] says which.
//!
//! The constrained regulator (Theorem 3.4) is of the second kind: its control contains the
//! contact force, defined off `N = Ψ⁻¹(0)` too. Under RATTLE, [`simulate`](crate::simulate)
//! adds `Ψ` as a holonomic constraint ([`StateConstraint`]: the controller's drift projection,
//! which implements [`Holonomic`] too); as the control
//! already keeps `N` invariant, RATTLE's multipliers only remove the discretization's drift, and
//! `Ψ` and `dΨ(v)` stay at round-off with no projection.
//!
//! ```
//! use covariant_control::{SimOptions, Tool, ToolRegulator, simulate};
//! use covariant_geom::integrate::Method;
//! use covariant_mechanics::{Lagrangian, sample_models::paper_arm};
//! use nalgebra::{Vector2, Vector3};
//! // Simulation 1 of the paper by the conformally symplectic method
//! let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0))?;
//! let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain())?;
//! let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0)?;
//! let opts = SimOptions { method: Method::conformal_gauss_legendre(0.005), ..SimOptions::default() };
//! let sim = simulate(&arm, &reg, &Vector2::zeros(), &Vector2::zeros(), 10.0, &opts)?;
//! assert!(sim.final_error() < 1e-9 && sim.energy_monotone());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::error::ControlError;
use crate::regulator::RegulatorPotential;
use crate::simulation::{ClosedLoop, Controller};
use covariant_geom::ScalarField;
use covariant_geom::hamiltonian::{HamiltonianSystem, InMomenta, Mechanical};
use covariant_geom::integrate::{Holonomic, Method, Projection, StateVector};
use covariant_mechanics::model::JointAllocator;
use covariant_mechanics::{DynamicLagrangian, KineticMetric, Lagrangian, Model};
use nalgebra::{DefaultAllocator, OVector, SVector};

/// How a controller's closed loop reads in the momenta `p = G v` of the mass matrix
/// ([`Controller::hamiltonian_form`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HamiltonianForm {
    /// The closed loop is `D q'/dt = −grad_g V − k q'` with the potential `V` and damping `k`
    /// of [`Controller::regulator`]: `H = ½ pᵀ G⁻¹ p + V`, damping `−k p` (the tool regulator of
    /// Theorem 3.2, with its posture term if any).
    Mechanical,
    /// Any other law: `p' = (D_v G) v + G a(q, v)` with the closed-loop acceleration `a` as a
    /// force, exact but not symplectic.
    Forced,
}

/// A configuration constraint `N = Ψ⁻¹(0)` as the integrators use it: the projection of a
/// state onto `N` and `T N` ([`Projection`]) and the holonomic constraint of [`Method::Rattle`]
/// ([`Holonomic`]). Implemented by every type that is both.
pub trait StateConstraint<V: StateVector>: Projection<V> + Holonomic<V> {}

impl<V: StateVector, T: Projection<V> + Holonomic<V> + ?Sized> StateConstraint<V> for T {}

/// A plant model a closed loop can run on: a [`Model`] that says whether its closed loops have
/// a Hamiltonian form for the structure-preserving integrators.
pub trait Plant: Model + Sized
where
    DefaultAllocator: JointAllocator<Self::Dim>,
{
    /// The closed loop `closed` in the momenta of the mass matrix, if this plant has the form
    /// ([`HamiltonianForm`]); `None` runs the explicit methods only.
    fn closed_loop_hamiltonian<'s, C, const D: usize>(
        closed: &'s ClosedLoop<'_, Self, C, D>,
    ) -> Option<&'s dyn HamiltonianSystem<OVector<f64, Self::Dim>, Error = ControlError>>
    where
        C: Controller<Self, D>,
        DefaultAllocator: JointAllocator<Self::Dim, D>;
}

impl<const N: usize, P: ScalarField<N>> Plant for Lagrangian<N, P> {
    fn closed_loop_hamiltonian<'s, C, const D: usize>(
        closed: &'s ClosedLoop<'_, Self, C, D>,
    ) -> Option<&'s dyn HamiltonianSystem<OVector<f64, Self::Dim>, Error = ControlError>>
    where
        C: Controller<Self, D>,
    {
        Some(closed)
    }
}

impl Plant for DynamicLagrangian {
    fn closed_loop_hamiltonian<'s, C, const D: usize>(
        closed: &'s ClosedLoop<'_, Self, C, D>,
    ) -> Option<&'s dyn HamiltonianSystem<OVector<f64, Self::Dim>, Error = ControlError>>
    where
        C: Controller<Self, D>,
        DefaultAllocator: JointAllocator<Self::Dim, D>,
    {
        let _ = closed;
        None
    }
}

/// The damped mechanical system of a regulator, `(G, V, k)`.
type RegulatorSystem<'a, const N: usize, const D: usize> =
    Mechanical<'a, KineticMetric<N>, RegulatorPotential<'a, N, D>>;

impl<const N: usize, const D: usize, P, C> ClosedLoop<'_, Lagrangian<N, P>, C, D>
where
    P: ScalarField<N>,
    C: Controller<Lagrangian<N, P>, D>,
{
    /// Runs `f` on the regulator's damped mechanical system `(G, V, k)`.
    fn mechanical<R>(&self, f: impl FnOnce(&RegulatorSystem<'_, N, D>) -> R) -> R {
        let reg = self.controller.regulator();
        let metric = self.system.metric();
        let potential = reg.potential_on(metric);
        f(&Mechanical::new(metric, &potential).damped(reg.k))
    }

    fn form(&self) -> HamiltonianForm {
        self.controller.hamiltonian_form()
    }
}

/// The closed loop in the momenta of the mass matrix, as [`HamiltonianForm`] says; its energy
/// is the closed-loop energy `E = ½ |v|²_g + V` of the regulator in either form.
impl<const N: usize, const D: usize, P, C> HamiltonianSystem<SVector<f64, N>>
    for ClosedLoop<'_, Lagrangian<N, P>, C, D>
where
    P: ScalarField<N>,
    C: Controller<Lagrangian<N, P>, D>,
{
    type Error = ControlError;

    fn momentum(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        Ok(self.mechanical(|m| m.momentum(q, v))?)
    }

    fn velocity(
        &self,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, ControlError> {
        Ok(self.mechanical(|m| m.velocity(q, p))?)
    }

    fn phase_velocity(
        &self,
        t: f64,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), ControlError> {
        match self.form() {
            HamiltonianForm::Mechanical => Ok(self.mechanical(|m| m.phase_velocity(t, q, p))?),
            HamiltonianForm::Forced => {
                InMomenta::new(self, self.system.metric()).phase_velocity(t, q, p)
            }
        }
    }

    fn energy(&self, q: &SVector<f64, N>, p: &SVector<f64, N>) -> Result<f64, ControlError> {
        Ok(self.mechanical(|m| m.energy(q, p))?)
    }

    fn damping(&self) -> f64 {
        match self.form() {
            HamiltonianForm::Mechanical => self.controller.regulator().k,
            HamiltonianForm::Forced => 0.0,
        }
    }
}

/// The constraint RATTLE runs under in [`simulate`](crate::simulate): `Ψ` for
/// [`Method::Rattle`], nothing for the other methods.
///
/// # Errors
/// [`ControlError::InvalidParameter`] for RATTLE without a constraint (`method`) or together
/// with the per-step projection (`project`: RATTLE keeps `Ψ = 0` itself).
pub(crate) fn rattle_constraint<'a, V: StateVector>(
    method: &Method,
    constraint: Option<&'a dyn StateConstraint<V>>,
    project: bool,
) -> Result<Option<&'a dyn Holonomic<V>>, ControlError> {
    if !matches!(method, Method::Rattle { .. }) {
        return Ok(None);
    }
    let Some(n) = constraint else {
        return Err(ControlError::InvalidParameter {
            name: "method",
            reason: "RATTLE integrates a constrained closed loop, and this controller has no \
                     constraint: use dopri5, rk4, gauss_legendre or conformal_gauss_legendre"
                .into(),
        });
    };
    if project {
        return Err(ControlError::InvalidParameter {
            name: "project",
            reason: "RATTLE keeps the constraint to round-off itself: turn the projection off"
                .into(),
        });
    }
    Ok(Some(n))
}
