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
//! # Several constraints (codimension c)
//!
//! For `Ψ: Q → Rᶜ` (a tool held on a line in space, two planes; on a circle, a sphere and a
//! plane) the same argument gives `u⊥ = Σₐ λₐ grad_g Ψₐ` with `λ ∈ Rᶜ` from the `c × c` Gram
//! system
//!
//! ```text
//! A λ = −(Hess Ψₐ(v, v) + 2α Ψₐ' + β² Ψₐ)ₐ,      Aₐᵦ = g(grad Ψₐ, grad Ψᵦ) = dΨₐ M⁻¹ dΨᵦᵀ,
//! ```
//!
//! which is exactly the Lagrange multiplier of the KKT system
//! `[M Jᵀ; J 0] [a; −λ] = [τ − b; −J̇ v]` with `J = DΨ` (the tests solve that system densely).
//! [`ConstraintForceOf`] holds the result; the single-constraint [`ContactOf`] is its `c = 1`
//! case, computed by the same code. Where the gradients lose rank (one vanishes, or one lies in
//! the span of the others) `A` is singular and `λ` undefined: a [`GeomError::RankDeficient`]
//! naming the first dependent constraint (see
//! [`covariant_geom::submanifold::gram_cholesky`]).
//!
//! Numerical integration drifts off `N`; [`Stabilization`] adds Baumgarte terms,
//! `Ψ'' = −2α Ψ' − β² Ψ`, i.e. `λ = (−g(D_v grad Ψ, v) − 2α Ψ' − β² Ψ) / |grad Ψ|²`, which leave
//! the exact solution (`Ψ = Ψ' = 0`) unchanged and make the constraint attractive.

use crate::error::ControlError;
use covariant_geom::chart::second_jet;
use covariant_geom::submanifold::gram_cholesky;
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

/// The normal geometry of `c` constraints `Ψ: Q → Rᶜ` at `(q, v)` and the constraint force
/// `u⊥ = Σₐ λₐ grad_g Ψₐ` of Theorem 3.3 in codimension `c`, for `Q` joints: see the aliases
/// [`ConstraintForce`] and [`DynConstraintForce`]. For `c = 1` it is [`ContactOf`]'s data.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintForceOf<Q: Dim, const C: usize>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// `Ψ(q)`.
    pub psi: SVector<f64, C>,
    /// `Ψ' = DΨ(v)`.
    pub psi_dot: SVector<f64, C>,
    /// The differentials `dΨₐ(q)` (covectors, the rows of `J = DΨ`).
    pub differentials: [OVector<f64, Q>; C],
    /// The normal gradients `grad_g Ψₐ = M⁻¹ dΨₐᵀ`.
    pub gradients: [OVector<f64, Q>; C],
    /// The Gram matrix `Aₐᵦ = g(grad Ψₐ, grad Ψᵦ) = dΨₐ(grad Ψᵦ)`.
    pub gram: SMatrix<f64, C, C>,
    /// The Cholesky factor of `gram`.
    gram_chol: SMatrix<f64, C, C>,
    /// The covariant Hessians along `v`, `Hess Ψₐ(v, v) = vᵀ ∇²Ψₐ v − dΨₐ(Γ(v, v))`.
    pub hessian_vv: SVector<f64, C>,
    /// The multipliers `λ` (with the stabilization terms, if any).
    pub lambda: SVector<f64, C>,
    /// The normal control `u⊥ = Σₐ λₐ grad_g Ψₐ`.
    pub normal_force: OVector<f64, Q>,
}

/// The constraint force for a chain whose size `N` is fixed at compile time.
pub type ConstraintForce<const N: usize, const C: usize> = ConstraintForceOf<Const<N>, C>;
/// The constraint force for a chain whose size is known at run time.
pub type DynConstraintForce<const C: usize> = ConstraintForceOf<Dyn, C>;

impl<const N: usize, const C: usize> Copy for ConstraintForceOf<Const<N>, C> {}

impl<Q: Dim, const C: usize> ConstraintForceOf<Q, C>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// The coefficients `μ = A⁻¹ DΨ(w)` of the g-normal part `w^⊥ = Σ μₐ grad Ψₐ` of `w`.
    pub fn normal_coefficients(&self, w: &OVector<f64, Q>) -> SVector<f64, C> {
        let dw = SVector::<f64, C>::from_fn(|a, _| self.differentials[a].dot(w));
        covariant_geom::scalar::cholesky_solve(&self.gram_chol, &dw)
    }

    /// The g-orthogonal projection of `w` onto `T_q N = (grad Ψ₁, …, grad Ψ_c)^⊥`:
    /// `w − Σₐ grad Ψₐ (A⁻¹ DΨ(w))ₐ`.
    pub fn tangent_part(&self, w: &OVector<f64, Q>) -> OVector<f64, Q> {
        let mu = self.normal_coefficients(w);
        let mut out = w.clone();
        for (a, g) in self.gradients.iter().enumerate() {
            out.axpy(-mu[a], g, 1.0);
        }
        out
    }

    /// Solves `A x = b` with the Gram matrix.
    pub fn solve_gram(&self, b: &SVector<f64, C>) -> SVector<f64, C> {
        covariant_geom::scalar::cholesky_solve(&self.gram_chol, b)
    }
}

impl<Q: Dim> From<ConstraintForceOf<Q, 1>> for ContactOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// The single-constraint view of the `c = 1` constraint force.
    fn from(f: ConstraintForceOf<Q, 1>) -> Self {
        let [differential] = f.differentials;
        let [gradient] = f.gradients;
        ContactOf {
            psi: f.psi[0],
            psi_dot: f.psi_dot[0],
            differential,
            gradient,
            gradient_norm2: f.gram[(0, 0)],
            hessian_vv: f.hessian_vv[0],
            covariant_derivative: None,
            lambda: f.lambda[0],
            normal_force: f.normal_force,
        }
    }
}

/// Relative tolerance of the Gram matrix's rank test of the contact force: constraint `a`
/// counts as dependent when the part of `grad Ψₐ` g-orthogonal to the earlier gradients has
/// squared norm below `RANK_TOL · |grad Ψₐ|²` (as [`LevelSet`](covariant_geom::LevelSet)'s
/// default).
pub const RANK_TOL: f64 = 1e-12;

/// The one home of Theorem 3.3's multiplier, for `c` constraints: the force at `(q, v)` from
/// the constraints' jets, their gradients `grad_g Ψₐ = G⁻¹ dΨₐ` and the geodesic spray
/// `Γ(v, v)`, with `A λ = −(Hess Ψₐ(v, v) + 2α Ψₐ' + β² Ψₐ)ₐ` and
/// `Hess Ψₐ(v, v) = vᵀ ∇²Ψₐ v − dΨₐ(Γ(v, v))`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn normal_contacts<Q: Dim, const C: usize>(
    q: &OVector<f64, Q>,
    jets: &[ConstraintJetOf<Q>; C],
    v: &OVector<f64, Q>,
    gradients: [OVector<f64, Q>; C],
    gamma_vv: &OVector<f64, Q>,
    stabilization: &Stabilization,
    tol: f64,
) -> Result<ConstraintForceOf<Q, C>, ControlError>
where
    DefaultAllocator: JointAllocator<Q>,
{
    let mut psi = SVector::<f64, C>::zeros();
    let mut psi_dot = SVector::<f64, C>::zeros();
    let mut worst = None::<usize>;
    for (a, jet) in jets.iter().enumerate() {
        if !(jet.value.is_finite()
            && jet.differential.iter().all(|x| x.is_finite())
            && jet.hessian_v.iter().all(|x| x.is_finite()))
        {
            return Err(GeomError::NonFinite {
                what: "constraint",
                q: q.iter().copied().collect(),
            }
            .into());
        }
        psi[a] = jet.value;
        psi_dot[a] = jet.differential.dot(v);
        if !(psi[a].abs() <= tol && psi_dot[a].abs() <= tol) {
            let size = |b: usize| psi[b].abs().max(psi_dot[b].abs());
            if worst.is_none_or(|b| size(a) > size(b)) {
                worst = Some(a);
            }
        }
    }
    if let Some(a) = worst {
        return Err(off_constraint(q.as_slice(), psi[a], psi_dot[a], tol));
    }
    let gram = SMatrix::<f64, C, C>::from_fn(|a, b| {
        0.5 * (jets[a].differential.dot(&gradients[b]) + jets[b].differential.dot(&gradients[a]))
    });
    let gram_chol = gram_cholesky(&gram, GRADIENT_TOL, RANK_TOL).map_err(|a| {
        ControlError::from(GeomError::RankDeficient {
            q: q.iter().copied().collect(),
            constraint: a,
        })
    })?;
    let hessian_vv = SVector::<f64, C>::from_fn(|a, _| {
        jets[a].hessian_v.dot(v) - jets[a].differential.dot(gamma_vv)
    });
    let rhs = -hessian_vv
        - psi_dot * (2.0 * stabilization.alpha)
        - psi * (stabilization.beta * stabilization.beta);
    let lambda = covariant_geom::scalar::cholesky_solve(&gram_chol, &rhs);
    let mut normal_force = OVector::<f64, Q>::zeros_generic(q.shape_generic().0, Const::<1>);
    for (a, g) in gradients.iter().enumerate() {
        normal_force.axpy(lambda[a], g, 1.0);
    }
    Ok(ConstraintForceOf {
        psi,
        psi_dot,
        differentials: std::array::from_fn(|a| jets[a].differential.clone()),
        gradients,
        gram,
        gram_chol,
        hessian_vv,
        lambda,
        normal_force,
    })
}

/// The single-constraint case of [`normal_contacts`].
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
    let jets = std::array::from_ref(jet);
    normal_contacts(q, jets, v, [gradient], gamma_vv, stabilization, tol).map(ContactOf::from)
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

/// The constraint force of Theorem 3.3 for `c` constraints `Ψ: Rᴺ → Rᶜ` at `(q, v)` on
/// `metric` (`Ψ`'s jet by second-order dual numbers), accepting states with `|Ψₐ(q)| ≤ tol`
/// and `|dΨₐ(v)| ≤ tol` (pass `f64::INFINITY` to evaluate the formula anywhere).
///
/// # Example
/// ```
/// use covariant_control::contact::{Stabilization, constraint_force_within};
/// use covariant_geom::{Real, SmoothMap, metric::Flat};
/// use nalgebra::{SVector, Vector2, Vector3};
/// /// A particle in R³ held on the unit circle of the plane z = 0 (a sphere and a plane).
/// struct Circle;
/// impl SmoothMap<3, 2> for Circle {
///     fn eval<T: Real>(&self, q: &SVector<T, 3>) -> SVector<T, 2> {
///         Vector2::new(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] - T::one(), q[2])
///     }
/// }
/// let (q, v) = (Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 2.0, 0.0));
/// let f = constraint_force_within(&Flat, &Circle, &q, &v, &Stabilization::default(), 1e-12).unwrap();
/// // the centripetal acceleration |v|²/r = 4 towards the centre
/// assert!((f.normal_force - Vector3::new(-4.0, 0.0, 0.0)).norm() < 1e-12);
/// ```
///
/// # Errors
/// [`ControlError::OffConstraint`] beyond `tol` (naming the constraint farthest off);
/// [`GeomError::RankDeficient`] naming the first vanishing or dependent constraint; a metric
/// that is not positive definite; a non-finite constraint.
pub fn constraint_force_within<G, F, const N: usize, const C: usize>(
    metric: &G,
    psi: &F,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    stabilization: &Stabilization,
    tol: f64,
) -> Result<ConstraintForce<N, C>, ControlError>
where
    G: Metric<N> + ?Sized,
    F: SmoothMap<N, C> + ?Sized,
{
    let lc = LeviCivita::at(metric, q)?;
    let (value, jac, hess) = second_jet(psi, q);
    let jets: [ConstraintJet<N>; C] = std::array::from_fn(|a| ConstraintJet {
        value: value[a],
        differential: jac.row(a).transpose(),
        hessian_v: hess[a] * v,
    });
    let gradients = std::array::from_fn(|a| lc.sharp(&jets[a].differential));
    normal_contacts(q, &jets, v, gradients, &lc.gamma_vv(v), stabilization, tol)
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
