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
use crate::tool::{ToolJetOf, ToolOf};
use covariant_geom::{Real, ScalarField, SmoothMap};
use covariant_mechanics::model::JointAllocator;
use covariant_mechanics::{Kinematics, KineticMetric, Model};
use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, OMatrix, OVector, SVector};

/// An artificial potential `V: M → R` of a task (a tool point, a pointing direction, a pose),
/// with its differential `dV` in the joint coordinates: what the intrinsic law of
/// [`IntrinsicRegulator`] needs. Implemented by the point regulator [`ToolRegulatorOf`] and the
/// frame regulator [`PoseRegulatorOf`](crate::pose::PoseRegulatorOf); implement it for a task
/// of your own to get the law, the closed loop and its energy for free.
pub trait TaskPotential<Q: Dim>
where
    DefaultAllocator: Allocator<Q> + Allocator<Q, Q>,
{
    /// `V(q)` on `model`.
    ///
    /// # Errors
    /// If `q` does not fit `model` or the task.
    fn task_potential<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<f64, ControlError>;

    /// The differential `dV_q`, a covector.
    ///
    /// # Errors
    /// If `q` does not fit `model` or the task.
    fn task_differential<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError>;
}

/// A [`TaskPotential`] whose coordinate Hessian is known in closed form: what the equilibrium
/// analysis needs to classify the critical points of `V` ([`TaskField`](crate::equilibria::TaskField)).
/// Implemented by [`ToolRegulatorOf`] and [`PoseRegulatorOf`](crate::pose::PoseRegulatorOf).
pub trait TaskSecondJet<Q: Dim>: TaskPotential<Q>
where
    DefaultAllocator: Allocator<Q> + Allocator<Q, Q>,
{
    /// `V(q)`, `dV(q)` and the coordinate Hessian `∂²V(q)` on `model`.
    ///
    /// # Errors
    /// If `q` does not fit `model` or the task.
    #[allow(clippy::type_complexity)]
    fn task_second_jet<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<(f64, OVector<f64, Q>, OMatrix<f64, Q, Q>), ControlError>;
}

/// The intrinsic PD law of Theorem 3.2 for any [`TaskPotential`] `V` and damping `k > 0`,
/// written once:
///
/// ```text
/// u = grad_g U − k v − grad_g V,     τ = G u = dU − k G v − dV,
/// ```
///
/// so that the closed loop is `D q'/dt = −grad_g V − k q'` and its energy `E = ½ |v|²_g + V`
/// decays as `dE/dt = −k |v|²_g`. LaSalle's principle then gives convergence of `(q, v)` to the
/// equilibria `{dV = 0} × {0}` (on a compact configuration space, or whenever the sublevel sets
/// of `E` are compact): the critical points of `V`, not only its minima.
///
/// Every method is provided; an implementation gives the damping.
pub trait IntrinsicRegulator<Q: Dim>: TaskPotential<Q>
where
    DefaultAllocator: Allocator<Q> + Allocator<Q, Q>,
{
    /// The damping `k`.
    fn damping(&self) -> f64;

    /// The control torque `τ = dU − k G v − dV` (a covector), for `system`.
    ///
    /// # Errors
    /// If `q` or `v` does not fit `system` or the task.
    fn torque<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        system.check_vector("v", v)?;
        Ok(system.gravity_torque(q)?
            - system.mass_matrix(q)? * v * self.damping()
            - self.task_differential(system, q)?)
    }

    /// The control acceleration `u = grad_g U − k v − grad_g V` (a vector), the paper's form.
    ///
    /// # Errors
    /// If `q` or `v` does not fit `system`, or the mass matrix is not positive definite at `q`.
    fn acceleration<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        system.check_vector("v", v)?;
        let grad = system.sharp(
            q,
            &(system.gravity_torque(q)? - self.task_differential(system, q)?),
        )?;
        Ok(grad - v * self.damping())
    }

    /// The closed-loop acceleration `q'' = −k v − M⁻¹ (C(q, v) v + dV)`: the plant under
    /// [`IntrinsicRegulator::torque`], whose gravity compensation cancels the plant's potential
    /// exactly, so one dynamics pass without gravity and the task's differential suffice.
    ///
    /// # Errors
    /// If `q` or `v` does not fit `system`, or the mass matrix is not positive definite at `q`.
    #[inline]
    fn closed_loop_acceleration<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        let dv = self.task_differential(system, q)?;
        Ok(system.compensated_dynamics(q, v, &(-dv))? - v * self.damping())
    }

    /// The closed-loop energy `E = ½ |v|²_g + V`, non-increasing along the motion.
    ///
    /// # Errors
    /// If `q` or `v` does not fit `system`.
    fn energy<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<f64, ControlError> {
        Ok(system.kinetic_energy(q, v)? + self.task_potential(system, q)?)
    }
}

/// A posture term `V_p(q) = Σᵢ kᵢ (1 − cos(qᵢ − qᵢ*))` on revolute joint coordinates: the
/// Lyapunov variant of the paper's abstract. For the two-link arm in relative angles,
/// `q₂ = θ₂ − θ₁`, so `k = (0, k₂)`, `q* = (0, δ_d)` is the paper's
/// `V₂ = V + k₂ (1 − cos(θ₂ − θ₁ − δ_d))`, which selects the elbow branch `sign δ_d`. For
/// redundant chains it picks a posture within the self-motion manifold.
///
/// `Q` is the joint dimension: see the aliases [`Posture`] (fixed size) and [`DynPosture`].
pub struct PostureOf<Q: Dim>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// Stiffness per joint, `kᵢ ≥ 0` (zero leaves the joint free).
    pub stiffness: OVector<f64, Q>,
    /// Target joint angles `qᵢ*`.
    pub target: OVector<f64, Q>,
}

/// A posture term for a chain whose size `N` is fixed at compile time.
pub type Posture<const N: usize> = PostureOf<Const<N>>;
/// A posture term for a chain whose size is known at run time.
pub type DynPosture = PostureOf<Dyn>;

impl<Q: Dim> Clone for PostureOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    fn clone(&self) -> Self {
        PostureOf {
            stiffness: self.stiffness.clone(),
            target: self.target.clone(),
        }
    }
}
impl<const N: usize> Copy for PostureOf<Const<N>> {}
impl<Q: Dim> std::fmt::Debug for PostureOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Posture")
            .field("stiffness", &self.stiffness)
            .field("target", &self.target)
            .finish()
    }
}
impl<Q: Dim> PartialEq for PostureOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    fn eq(&self, other: &Self) -> bool {
        self.stiffness == other.stiffness && self.target == other.target
    }
}

impl<Q: Dim> PostureOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// A validated posture term.
    ///
    /// # Errors
    /// If a stiffness is negative, anything is not finite, or the two vectors differ in length.
    pub fn new(stiffness: OVector<f64, Q>, target: OVector<f64, Q>) -> Result<Self, ControlError> {
        if stiffness.len() != target.len() {
            return Err(ControlError::InvalidParameter {
                name: "posture",
                reason: format!(
                    "{} stiffnesses but {} target angles",
                    stiffness.len(),
                    target.len()
                ),
            });
        }
        if !(stiffness.iter().all(|k| k.is_finite() && *k >= 0.0)
            && target.iter().all(|x| x.is_finite()))
        {
            return Err(ControlError::InvalidParameter {
                name: "posture",
                reason: "stiffnesses must be finite and non-negative, targets finite".into(),
            });
        }
        Ok(PostureOf { stiffness, target })
    }

    /// `V_p(q)` at a configuration of the right length.
    pub(crate) fn value(&self, q: &OVector<f64, Q>) -> f64 {
        (0..q.len())
            .map(|i| self.stiffness[i] * (1.0 - (q[i] - self.target[i]).cos()))
            .sum()
    }

    /// `dV_p(q)ᵢ = kᵢ sin(qᵢ − qᵢ*)`.
    ///
    /// # Panics
    /// Never for a fixed size; for a run-time size `q` must have the posture's length (the
    /// regulator checks it, see [`ToolRegulatorOf::potential_differential`]).
    pub fn differential(&self, q: &OVector<f64, Q>) -> OVector<f64, Q> {
        OVector::from_fn_generic(Q::from_usize(q.len()), Const::<1>, |i, _| {
            self.stiffness[i] * (q[i] - self.target[i]).sin()
        })
    }

    pub(crate) fn check(&self, q: &OVector<f64, Q>) -> Result<(), ControlError> {
        if self.stiffness.len() == q.len() {
            return Ok(());
        }
        Err(ControlError::InvalidParameter {
            name: "posture",
            reason: format!(
                "the posture has {} joints but the chain has {}",
                self.stiffness.len(),
                q.len()
            ),
        })
    }
}

impl<const N: usize> PostureOf<Const<N>> {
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
}

/// The tool regulator of Theorem 3.2: target `x_d`, stiffness `k₁ > 0`, damping `k > 0`.
///
/// Written once for both sizes of chain: `Q` is the joint dimension, see the aliases
/// [`ToolRegulator`] (size fixed at compile time) and [`DynToolRegulator`] (size known at run
/// time). Its methods take the model they act on, any [`Model`] of the right size.
pub struct ToolRegulatorOf<Q: Dim, const D: usize>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The tool map.
    pub tool: ToolOf<Q, D>,
    /// The target `x_d`.
    pub target: SVector<f64, D>,
    /// The stiffness `k₁` of `V = k₁/2 |x − x_d|²`.
    pub k1: f64,
    /// The damping `k`.
    pub k: f64,
    /// An optional posture term added to `V` (the Lyapunov variant).
    pub posture: Option<PostureOf<Q>>,
}

/// The tool regulator of a chain whose size `N` is fixed at compile time.
pub type ToolRegulator<const N: usize, const D: usize> = ToolRegulatorOf<Const<N>, D>;
/// The tool regulator of a chain whose size is known at run time.
pub type DynToolRegulator<const D: usize> = ToolRegulatorOf<Dyn, D>;

impl<Q: Dim, const D: usize> Clone for ToolRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn clone(&self) -> Self {
        ToolRegulatorOf {
            tool: self.tool,
            target: self.target,
            k1: self.k1,
            k: self.k,
            posture: self.posture.clone(),
        }
    }
}
impl<Q: Dim, const D: usize> std::fmt::Debug for ToolRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ToolRegulator")
            .field("tool", &self.tool)
            .field("target", &self.target)
            .field("k1", &self.k1)
            .field("k", &self.k)
            .field("posture", &self.posture)
            .finish()
    }
}
impl<Q: Dim, const D: usize> PartialEq for ToolRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn eq(&self, other: &Self) -> bool {
        self.tool == other.tool
            && self.target == other.target
            && self.k1 == other.k1
            && self.k == other.k
            && self.posture == other.posture
    }
}

impl<Q: Dim, const D: usize> ToolRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// A regulator with validated gains.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for non-positive or non-finite gains or a non-finite
    /// target.
    pub fn new(
        tool: ToolOf<Q, D>,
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
        Ok(ToolRegulatorOf {
            tool,
            target,
            k1,
            k,
            posture: None,
        })
    }

    /// The damping (and, with [`ToolRegulatorOf::with_posture`], posture) part of a task that
    /// has no position target, such as pointing alone
    /// ([`PoseRegulatorOf::orientation_only`](crate::pose::PoseRegulatorOf::orientation_only)):
    /// `k₁ = 0`, so the term `k₁/2 |x − x_d|²` vanishes and the target (set to 0) plays no part.
    /// Not a regulator of the tool point on its own (nothing pulls the tool anywhere).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming `k` if the damping is not positive and finite.
    pub fn damping_only(tool: ToolOf<Q, D>, k: f64) -> Result<Self, ControlError> {
        if !(k.is_finite() && k > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "k",
                reason: format!("must be positive, got {k}"),
            });
        }
        Ok(ToolRegulatorOf {
            tool,
            target: SVector::zeros(),
            k1: 0.0,
            k,
            posture: None,
        })
    }

    /// Adds the posture term `V_p` to the artificial potential (the Lyapunov variant).
    pub fn with_posture(mut self, posture: PostureOf<Q>) -> Self {
        self.posture = Some(posture);
        self
    }

    /// The artificial potential `V(q) = k₁/2 |x(q) − x_d|²` (plus `V_p(q)` with a posture term).
    ///
    /// # Errors
    /// If `q` does not fit `model` (or the posture term).
    pub fn potential<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<f64, ControlError> {
        let x = self.tool.position(model, q)?;
        let v = 0.5 * self.k1 * (x - self.target).norm_squared();
        match &self.posture {
            Some(p) => {
                p.check(q)?;
                Ok(v + p.value(q))
            }
            None => Ok(v),
        }
    }

    /// The differential `dV = k₁ dxᵀ (x − x_d)` (+ `dV_p`), a covector.
    ///
    /// # Errors
    /// If `q` does not fit `model` (or the posture term).
    pub fn potential_differential<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        let (x, j) = self.tool.position_and_jacobian(model, q)?;
        self.differential_at(q, &x, &j)
    }

    /// [`ToolRegulatorOf::potential_differential`] from the tool's jet at `q` (already computed).
    ///
    /// # Errors
    /// If `q` does not fit the posture term.
    pub fn potential_differential_from(
        &self,
        tool: &ToolJetOf<Q, D>,
        q: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        self.differential_at(q, &tool.position, &tool.jacobian)
    }

    #[inline]
    pub(crate) fn differential_at(
        &self,
        q: &OVector<f64, Q>,
        x: &SVector<f64, D>,
        j: &OMatrix<f64, Const<D>, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        let dv = j.tr_mul(&((x - self.target) * self.k1));
        match &self.posture {
            Some(p) => {
                p.check(q)?;
                Ok(dv + p.differential(q))
            }
            None => Ok(dv),
        }
    }

    /// The potential, its differential and its coordinate Hessian at `q`, analytically and for
    /// any size:
    ///
    /// ```text
    /// V = k₁/2 |e|² + V_p,   e = x(q) − x_d,
    /// dV = k₁ dxᵀ e + dV_p,
    /// ∂²V = k₁ (dxᵀ dx + Σᵢ eᵢ ∂²xᵢ) + diag(kᵢ cos(qᵢ − qᵢ*)),
    /// ```
    ///
    /// with `Σᵢ eᵢ ∂²xᵢ` from the tool's Jacobian rates ([`ToolOf::second_jet_from`]), one
    /// kinematics pass. At a critical point (`dV = 0`) the coordinate Hessian is the covariant
    /// Hessian `∂²V − Γ dV` of any metric, which the equilibrium analysis classifies.
    ///
    /// # Errors
    /// If `q` does not fit `model` (or the posture term).
    #[allow(clippy::type_complexity)]
    pub fn potential_second_jet<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<(f64, OVector<f64, Q>, OMatrix<f64, Q, Q>), ControlError> {
        self.tool.check_model(model)?;
        model.check_vector("q", q)?;
        if let Some(p) = &self.posture {
            p.check(q)?;
        }
        let chain = model.chain();
        let (e, j, he) = model.with_links(q, |links| {
            // the weight of the second-derivative term is e = x − x_d
            let x = chain.point_position(links, self.tool.link(), &self.tool.offset());
            let e = SVector::<f64, D>::from_fn(|r, _| x[r] - self.target[r]);
            let (_, j, he) = self.tool.second_jet_from(chain, links, &e);
            (e, j, he)
        });
        let mut value = 0.5 * self.k1 * e.norm_squared();
        let mut dv = j.tr_mul(&(e * self.k1));
        let mut h = (j.tr_mul(&j) + he) * self.k1;
        if let Some(p) = &self.posture {
            value += p.value(q);
            dv += p.differential(q);
            for i in 0..q.len() {
                h[(i, i)] += p.stiffness[i] * (q[i] - p.target[i]).cos();
            }
        }
        Ok((value, dv, h))
    }

    /// The tool error `|x(q) − x_d|`.
    ///
    /// # Errors
    /// If `q` does not fit `model`.
    pub fn tool_error<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<f64, ControlError> {
        Ok((self.tool.position(model, q)? - self.target).norm())
    }

    /// The control torque `τ = dU − k G v − dV` (a covector), for `system`: the law of
    /// [`IntrinsicRegulator::torque`].
    ///
    /// # Errors
    /// If `q` or `v` does not fit `system`.
    pub fn torque<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        IntrinsicRegulator::torque(self, system, q, v)
    }

    /// The control acceleration `u = grad_g U − k v − grad_g V` (a vector), the paper's form
    /// ([`IntrinsicRegulator::acceleration`]).
    ///
    /// # Errors
    /// If `q` or `v` does not fit `system`, or the mass matrix is not positive definite at `q`.
    pub fn acceleration<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        IntrinsicRegulator::acceleration(self, system, q, v)
    }

    /// The closed-loop acceleration `q'' = −k v − M⁻¹ (C(q, v) v + dV)`
    /// ([`IntrinsicRegulator::closed_loop_acceleration`]).
    ///
    /// # Errors
    /// If `q` or `v` does not fit `system`, or the mass matrix is not positive definite at `q`.
    #[inline]
    pub fn closed_loop_acceleration<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        IntrinsicRegulator::closed_loop_acceleration(self, system, q, v)
    }

    /// The closed-loop energy `E = ½ |v|²_g + V`, non-increasing along the motion.
    ///
    /// # Errors
    /// If `q` or `v` does not fit `system`.
    pub fn energy<M: Model<Dim = Q>>(
        &self,
        system: &M,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<f64, ControlError> {
        IntrinsicRegulator::energy(self, system, q, v)
    }
}

/// The point task: `V = k₁/2 |x − x_d|²` plus the posture term.
impl<Q: Dim, const D: usize> TaskPotential<Q> for ToolRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn task_potential<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<f64, ControlError> {
        self.potential(model, q)
    }
    #[inline]
    fn task_differential<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        self.potential_differential(model, q)
    }
}

impl<Q: Dim, const D: usize> TaskSecondJet<Q> for ToolRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn task_second_jet<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<(f64, OVector<f64, Q>, OMatrix<f64, Q, Q>), ControlError> {
        self.potential_second_jet(model, q)
    }
}

impl<Q: Dim, const D: usize> IntrinsicRegulator<Q> for ToolRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn damping(&self) -> f64 {
        self.k
    }
}

impl<const N: usize, const D: usize> ToolRegulatorOf<Const<N>, D> {
    /// The potential `V` on `model` as a scalar field (for gradients, Hessians and the
    /// equilibrium analysis).
    pub fn potential_on<'a>(&'a self, model: &'a KineticMetric<N>) -> RegulatorPotential<'a, N, D> {
        RegulatorPotential {
            regulator: self,
            model,
        }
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
