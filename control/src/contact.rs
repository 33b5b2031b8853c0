//! The normal contact force of Theorem 3.3: the unique normal component of the control that
//! keeps the tool on a surface.
//!
//! For `N = Ψ⁻¹(0)`, a motion starting on `N` with tangent velocity stays on `N` iff
//! `Ψ'' = g(D_v grad_g Ψ, v) + g(grad_g Ψ, D q'/dt) = 0`. Writing the control as
//! `u = λ grad_g Ψ + u_∥` with `u_∥ ⊥ grad_g Ψ`, this fixes
//!
//! ```text
//! λ = −g(D_v grad_g Ψ, v) / |grad_g Ψ|²_g,
//! ```
//!
//! the paper's formula. `D_v grad_g Ψ` is the covariant derivative of the gradient field along
//! `v`, `D(grad Ψ)·v + Γ(v, grad Ψ)`, with `D(grad Ψ)·v = G⁻¹ (∂²Ψ v − (D_v G) grad Ψ)`; it
//! satisfies `g(D_v grad Ψ, v) = Hess Ψ(v, v)` (the covariant Hessian), which the tests check.
//!
//! Where `|grad_g Ψ|` vanishes (a singular point of the tool on the constraint, or a critical
//! point of `Φ`) λ is undefined: that is a [`GeomError::RankDeficient`], not the paper's
//! `ε₁ = 10⁻²⁸` in the denominator.
//!
//! The controllers compute `g(D_v grad Ψ, v)` as that covariant Hessian,
//! `Hess Ψ(v, v) = vᵀ ∇²Ψ v − dΨ(Γ(v, v))`, from the tool's jet and the geodesic spray alone, so
//! the same code serves chains of any size (one factorization of `M`, no `∂M`).
//!
//! Numerical integration drifts off `N`; [`Stabilization`] adds Baumgarte terms,
//! `Ψ'' = −2α Ψ' − β² Ψ`, i.e. `λ = (−g(D_v grad Ψ, v) − 2α Ψ' − β² Ψ) / |grad Ψ|²`, which leave
//! the exact solution (`Ψ = Ψ' = 0`) unchanged and make the constraint attractive.

use crate::error::ControlError;
use covariant_geom::chart::second_jet;
use covariant_geom::{GeomError, LeviCivita, Metric, SmoothMap};
use covariant_mechanics::model::JointAllocator;
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, OVector, SMatrix, SVector};

/// Baumgarte constraint stabilization `Ψ'' + 2α Ψ' + β² Ψ = 0` (`α = β = 0`: none).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stabilization {
    /// Damping rate `α ≥ 0`, 1/s.
    pub alpha: f64,
    /// Stiffness rate `β ≥ 0`, 1/s.
    pub beta: f64,
}

/// The normal geometry of the constraint at `(q, v)` and the contact force, for `Q` joints:
/// see the aliases [`Contact`] and [`DynContact`].
#[derive(Clone, Debug, PartialEq)]
pub struct ContactOf<Q: Dim>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// `Ψ(q)`.
    pub psi: f64,
    /// `Ψ' = dΨ(v)`.
    pub psi_dot: f64,
    /// `dΨ(q)` (a covector).
    pub differential: OVector<f64, Q>,
    /// `grad_g Ψ(q)`.
    pub gradient: OVector<f64, Q>,
    /// `|grad_g Ψ|²_g`.
    pub gradient_norm2: f64,
    /// The covariant Hessian along `v`, `Hess Ψ(v, v) = g(D_v grad_g Ψ, v)`: the curvature
    /// term of `λ`.
    pub hessian_vv: f64,
    /// `D_v grad_g Ψ`, the covariant derivative of the gradient along `v`, where the
    /// connection's `∂G` was at hand ([`contact_from_jet`]); `None` from the controllers'
    /// one-factorization path.
    pub covariant_derivative: Option<OVector<f64, Q>>,
    /// The multiplier `λ` (with the stabilization terms, if any).
    pub lambda: f64,
    /// The normal control `u⊥ = λ grad_g Ψ`.
    pub normal_force: OVector<f64, Q>,
}

/// The contact force for a chain whose size `N` is fixed at compile time.
pub type Contact<const N: usize> = ContactOf<Const<N>>;
/// The contact force for a chain whose size is known at run time.
pub type DynContact = ContactOf<Dyn>;

impl<Q: Dim> ContactOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// The g-orthogonal projection of `w` onto `T_q N = (grad_g Ψ)^⊥`:
    /// `w − grad Ψ dΨ(w) / |grad Ψ|²`.
    pub fn tangent_part(&self, w: &OVector<f64, Q>) -> OVector<f64, Q> {
        w - &self.gradient * (self.differential.dot(w) / self.gradient_norm2)
    }
}

/// `Ψ(q)`, `dΨ(q)` and `∇²Ψ(q) v` of a scalar constraint at `q` along `v`, for `Q` joints: see
/// the alias [`ConstraintJet`].
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintJetOf<Q: Dim>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// `Ψ(q)`.
    pub value: f64,
    /// `dΨ(q)` (a covector, the coordinate gradient).
    pub differential: OVector<f64, Q>,
    /// The coordinate Hessian applied to `v`, `∇²Ψ(q) v` (`(∂ᵢ∂ⱼΨ) vʲ`).
    pub hessian_v: OVector<f64, Q>,
}

/// A constraint's jet for a chain whose size `N` is fixed at compile time.
pub type ConstraintJet<const N: usize> = ConstraintJetOf<Const<N>>;

impl<const N: usize> Copy for ConstraintJetOf<Const<N>> {}

/// The one home of Theorem 3.3's multiplier: the contact at `(q, v)` from the constraint's jet,
/// `grad_g Ψ = G⁻¹ dΨ` and the geodesic spray `Γ(v, v)`, with
/// `λ = −(Hess Ψ(v, v) + 2α Ψ' + β² Ψ) / |grad Ψ|²` and `Hess Ψ(v, v) = vᵀ ∇²Ψ v − dΨ(Γ(v, v))`.
pub(crate) fn normal_contact<Q: Dim>(
    q: &OVector<f64, Q>,
    jet: &ConstraintJetOf<Q>,
    v: &OVector<f64, Q>,
    gradient: OVector<f64, Q>,
    gamma_vv: &OVector<f64, Q>,
    stabilization: &Stabilization,
    tol: f64,
) -> Result<ContactOf<Q>, ControlError>
where
    DefaultAllocator: JointAllocator<Q>,
{
    let value = jet.value;
    if !(value.is_finite()
        && jet.differential.iter().all(|x| x.is_finite())
        && jet.hessian_v.iter().all(|x| x.is_finite()))
    {
        return Err(GeomError::NonFinite {
            what: "constraint",
            q: q.iter().copied().collect(),
        }
        .into());
    }
    let psi_dot = jet.differential.dot(v);
    if !(value.abs() <= tol && psi_dot.abs() <= tol) {
        return Err(off_constraint(q.as_slice(), value, psi_dot, tol));
    }
    let gradient_norm2 = jet.differential.dot(&gradient);
    if gradient_norm2.is_nan() || gradient_norm2 <= GRADIENT_TOL * GRADIENT_TOL {
        return Err(GeomError::RankDeficient {
            q: q.iter().copied().collect(),
            constraint: 0,
        }
        .into());
    }
    let hessian_vv = jet.hessian_v.dot(v) - jet.differential.dot(gamma_vv);
    let lambda = (-hessian_vv
        - 2.0 * stabilization.alpha * psi_dot
        - stabilization.beta * stabilization.beta * value)
        / gradient_norm2;
    Ok(ContactOf {
        psi: value,
        psi_dot,
        differential: jet.differential.clone(),
        normal_force: &gradient * lambda,
        gradient,
        gradient_norm2,
        hessian_vv,
        covariant_derivative: None,
        lambda,
    })
}

/// The default bound on `|Ψ(q)|` and `|dΨ_q(v)|` for [`contact`]: the force of Theorem 3.3 is
/// the one that keeps a motion *on* `N` with *tangent* velocity; elsewhere it is a different
/// quantity, so a state farther off is a [`ControlError::OffConstraint`] unless the caller
/// passes its own tolerance ([`contact_within`]; a closed loop with Baumgarte stabilization
/// passes the drift it accepts).
pub const ON_CONSTRAINT_TOL: f64 = 1e-9;

/// Smallest `|grad_g Ψ|_g` for which the contact force is defined (as
/// [`LevelSet`](covariant_geom::LevelSet)'s default gradient tolerance).
pub const GRADIENT_TOL: f64 = 1e-10;

/// The contact force of Theorem 3.3 at `(q, v)` for the constraint `psi` on `metric`, with the
/// Levi-Civita connection `lc` already evaluated at `q`.
///
/// `tol` bounds `|Ψ(q)|` and `|dΨ_q(v)|` (see [`ON_CONSTRAINT_TOL`]).
///
/// # Errors
/// [`ControlError::OffConstraint`] beyond `tol`; [`GeomError::RankDeficient`] where
/// `|grad_g Ψ|_g ≤ GRADIENT_TOL`; a non-finite constraint.
pub fn contact_with<F, const N: usize>(
    lc: &LeviCivita<N>,
    psi: &F,
    v: &SVector<f64, N>,
    stabilization: &Stabilization,
    tol: f64,
) -> Result<Contact<N>, ControlError>
where
    F: SmoothMap<N, 1> + ?Sized,
{
    let (value, jac, hess) = second_jet(psi, lc.point());
    let jet = ConstraintJet {
        value: value[0],
        differential: jac.transpose(),
        hessian_v: hess[0] * v,
    };
    contact_from_jet(lc, &jet, v, stabilization, tol)
}

/// The contact force of Theorem 3.3 from the constraint's jet at `(q, v)` (computed by the
/// caller, e.g. analytically through the tool's kinematics by
/// [`ToolConstraint::jet_from`](crate::ToolConstraint::jet_from)):
///
/// ```text
/// λ = −(g(D_v grad Ψ, v) + 2α Ψ' + β² Ψ) / |grad Ψ|²,   D_v grad Ψ = G⁻¹(∇²Ψ v − (D_v G) grad Ψ) + Γ(v, grad Ψ).
/// ```
///
/// # Errors
/// As [`contact_with`].
pub fn contact_from_jet<const N: usize>(
    lc: &LeviCivita<N>,
    jet: &ConstraintJet<N>,
    v: &SVector<f64, N>,
    stabilization: &Stabilization,
    tol: f64,
) -> Result<Contact<N>, ControlError> {
    let gradient = lc.sharp(&jet.differential);
    let mut c = normal_contact(
        lc.point(),
        jet,
        v,
        gradient,
        &lc.gamma_vv(v),
        stabilization,
        tol,
    )?;
    // D(grad Ψ)·v = G⁻¹ (∂²Ψ v − (D_v G) grad Ψ)
    let mut dvg = SMatrix::<f64, N, N>::zeros();
    for (l, dgl) in lc.partials().iter().enumerate() {
        dvg += dgl * v[l];
    }
    let derivative = lc.sharp(&(jet.hessian_v - dvg * c.gradient));
    c.covariant_derivative = Some(derivative + lc.gamma(v, &c.gradient));
    Ok(c)
}

/// The contact force of Theorem 3.3 at a state `(q, v)` on the constraint: `|Ψ(q)|` and
/// `|dΨ_q(v)|` at most [`ON_CONSTRAINT_TOL`].
///
/// # Example
/// ```
/// use covariant_control::contact::{Stabilization, contact};
/// use covariant_control::{ControlError, Sphere, Tool, ToolConstraint};
/// use covariant_mechanics::{KineticMetric, sample_models::paper_arm};
/// use nalgebra::Vector2;
/// let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
/// let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
/// let circle = Sphere::new(Vector2::zeros(), 1.0).unwrap(); // the stretched arm's reach
/// let psi = ToolConstraint::new(tool.on(&arm), &circle);
/// let q = Vector2::new(0.3, 0.3); // stretched: on the circle, but dΨ vanishes there
/// let at_rest = contact(&arm, &psi, &q, &Vector2::zeros(), &Stabilization::default());
/// assert!(at_rest.is_err()); // RankDeficient: the circle is the workspace boundary
/// let q = Vector2::new(0.0, 0.1); // off the circle: a typed error, not a number
/// let off = contact(&arm, &psi, &q, &Vector2::zeros(), &Stabilization::default());
/// assert!(matches!(off, Err(ControlError::OffConstraint { .. })));
/// ```
///
/// # Errors
/// As [`contact_within`] with `tol = ON_CONSTRAINT_TOL`.
pub fn contact<G, F, const N: usize>(
    metric: &G,
    psi: &F,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    stabilization: &Stabilization,
) -> Result<Contact<N>, ControlError>
where
    G: Metric<N> + ?Sized,
    F: SmoothMap<N, 1> + ?Sized,
{
    contact_within(metric, psi, q, v, stabilization, ON_CONSTRAINT_TOL)
}

/// The contact force of Theorem 3.3 at `(q, v)`, accepting states with `|Ψ(q)| ≤ tol` and
/// `|dΨ_q(v)| ≤ tol` (pass `f64::INFINITY` to evaluate the formula anywhere).
///
/// # Errors
/// [`ControlError::OffConstraint`] beyond `tol`; a metric that is not positive definite at
/// `q`; as [`contact_with`].
pub fn contact_within<G, F, const N: usize>(
    metric: &G,
    psi: &F,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    stabilization: &Stabilization,
    tol: f64,
) -> Result<Contact<N>, ControlError>
where
    G: Metric<N> + ?Sized,
    F: SmoothMap<N, 1> + ?Sized,
{
    let lc = LeviCivita::at(metric, q)?;
    contact_with(&lc, psi, v, stabilization, tol)
}

#[cold]
fn off_constraint(q: &[f64], psi: f64, psi_dot: f64, tol: f64) -> ControlError {
    ControlError::OffConstraint {
        q: q.to_vec(),
        psi,
        psi_dot,
        tol,
    }
}
