//! Lagrangian systems `L(q, v) = ½ vᵀ M(q) v − U(q)` of chains, in the paper's two forms:
//!
//! ```text
//! acceleration form (the paper's eq. (5)):  D q'/dt = −grad_g U + u,      u ∈ T_q M (a vector),
//! torque form:                              M(q) q'' + C(q, q') q' + dU = τ,   τ ∈ T*_q M (a covector),
//! ```
//!
//! related by `u = G⁻¹ τ` (the paper's sharp map) and `D q'/dt = q'' + Γ(q', q')`, so that
//! `C(q, v) v = G Γ(v, v)`. With `u = 0` the motion is a forced geodesic; the total energy
//! `E = ½ |v|²_g + U` obeys the power identity `dE/dt = g(u, q') = τ · q'` (the paper's
//! Theorem 3.1).

use crate::aba::{AbaLink, check_pivots};
use crate::error::MechanicsError;
use crate::kinetic::KineticMetric;
use crate::potential::NoPotential;
use crate::workspace::Stack;
use covariant_geom::integrate::SecondOrderSystem;
use covariant_geom::scalar::SpdFactor;
use covariant_geom::{GeomError, LeviCivita, ScalarField};
use nalgebra::{SMatrix, SVector, Vector3};

/// From this many joints on, [`Lagrangian::forward_dynamics`] runs the articulated-body
/// algorithm instead of the composite-rigid-body solve: measured on the fixed-size path (stack
/// workspaces, `BENCHMARKS.md`, "Long chains (mechanics)"), ABA takes 2.8x the solve's time on
/// `planar2`, 1.02x on `spatial6` and 0.58x on `spatial20`: the crossover is at about N = 6.
pub const ABA_FROM: usize = 7;

/// A chain with uniform gravity and an optional extra potential `P`.
///
/// # Example
/// ```
/// use covariant_mechanics::{Lagrangian, sample_models::paper_arm};
/// use nalgebra::{Vector2, Vector3};
/// let sys = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
/// let (q, v, tau) = (Vector2::new(0.3, -0.2), Vector2::new(0.5, 1.0), Vector2::new(0.1, 0.0));
/// let a = sys.forward_dynamics(&q, &v, &tau).unwrap();
/// // inverse dynamics undoes forward dynamics
/// assert!((sys.inverse_dynamics(&q, &v, &a) - tau).norm() < 1e-12);
/// ```
#[derive(Clone, Debug)]
pub struct Lagrangian<const N: usize, P = NoPotential> {
    metric: KineticMetric<N>,
    /// Uniform gravity in world coordinates, m/s².
    pub gravity: Vector3<f64>,
    /// An extra potential added to gravity's.
    pub extra: P,
    /// Whether the joints' losses ([`crate::JointLosses`]) act on the motion.
    losses: bool,
}

impl<const N: usize> Lagrangian<N, NoPotential> {
    /// The chain under uniform gravity `gravity` (use zero for none).
    ///
    /// # Errors
    /// If `chain.dof() != N` or `gravity` is not finite.
    pub fn new(chain: crate::Chain, gravity: Vector3<f64>) -> Result<Self, MechanicsError> {
        if !gravity.iter().all(|x| x.is_finite()) {
            return Err(MechanicsError::NonFinite { what: "gravity" });
        }
        Ok(Lagrangian {
            metric: KineticMetric::new(chain)?,
            gravity,
            extra: NoPotential,
            losses: false,
        })
    }
}

impl<const N: usize, P: ScalarField<N>> Lagrangian<N, P> {
    /// Adds a user potential (a scalar field generic over the scalar) to gravity's.
    pub fn with_potential<Q: ScalarField<N>>(self, extra: Q) -> Lagrangian<N, Q> {
        Lagrangian {
            metric: self.metric,
            gravity: self.gravity,
            extra,
            losses: self.losses,
        }
    }

    /// The system with the joints' damping and friction ([`crate::JointLosses`], from the
    /// chain's joints) acting as plant forces (`on = true`) or not (the default): with them,
    /// the torque form reads `M q'' + C v + dU = τ + τ_loss(v)` in
    /// [`Lagrangian::forward_dynamics`], [`Lagrangian::acceleration`] and
    /// [`Lagrangian::inverse_dynamics`], and the energy obeys `dE/dt = τ · v − P_loss` with the
    /// dissipated power `P_loss = −τ_loss · v ≥ 0`.
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{JointLosses, Lagrangian, sample_models::paper_arm};
    /// use nalgebra::{Vector2, Vector3};
    /// let mut chain = paper_arm();
    /// chain.set_losses(0, JointLosses::new("joint1", 0.5, 0.0).unwrap()).unwrap();
    /// let sys = Lagrangian::<2>::new(chain, Vector3::zeros()).unwrap().with_losses(true);
    /// let (q, v) = (Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0));
    /// // the damping torque −b v acts like a commanded torque −1 on joint 1
    /// let lossless = Lagrangian::<2>::new(paper_arm(), Vector3::zeros()).unwrap();
    /// let want = lossless.forward_dynamics(&q, &v, &Vector2::new(-1.0, 0.0)).unwrap();
    /// assert!((sys.forward_dynamics(&q, &v, &Vector2::zeros()).unwrap() - want).norm() < 1e-12);
    /// ```
    pub fn with_losses(mut self, on: bool) -> Self {
        self.losses = on;
        self
    }

    /// Whether the joints' losses act on the motion (see [`Lagrangian::with_losses`]).
    pub fn has_losses(&self) -> bool {
        self.losses
    }

    /// The joint loss torque `τ_loss(v)` of the chain's joints and the power `−τ_loss · v` it
    /// dissipates, whether or not the losses are switched on.
    pub fn loss_torque(&self, v: &SVector<f64, N>) -> (SVector<f64, N>, f64) {
        let mut tau = SVector::<f64, N>::zeros();
        let power = self.chain().loss_torque(v.as_slice(), tau.as_mut_slice());
        (tau, power)
    }

    /// The loss torque if the losses act, else zero.
    fn active_losses(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        if self.losses {
            self.loss_torque(v).0
        } else {
            SVector::zeros()
        }
    }

    /// The kinetic-energy metric.
    pub fn metric(&self) -> &KineticMetric<N> {
        &self.metric
    }

    /// The chain.
    pub fn chain(&self) -> &crate::Chain {
        self.metric.chain()
    }

    /// The mass matrix `M(q)`.
    pub fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        // The one mass-matrix kernel (`Chain::mass_matrix_in`) on a stack workspace.
        covariant_geom::Metric::matrix(&self.metric, q)
    }

    /// `M(q) a + C(q, v) v + dU_gravity(q)` by the one Newton-Euler kernel
    /// ([`crate::Chain::dynamics_in`]) on a stack workspace.
    fn rnea(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
        a: Option<&SVector<f64, N>>,
        gravity: &Vector3<f64>,
    ) -> SVector<f64, N> {
        let mut tau = SVector::<f64, N>::zeros();
        self.chain().dynamics_in::<Stack<N>, f64>(
            q.as_slice(),
            v.as_slice(),
            a.map(|a| a.as_slice()),
            gravity,
            None,
            tau.as_mut_slice(),
        );
        tau
    }

    /// The potential energy `U(q)`: gravity's plus the extra potential.
    pub fn potential(&self, q: &SVector<f64, N>) -> f64 {
        let links = self.metric.links(q);
        self.chain().gravity_potential(&links, &self.gravity) + self.extra.value(q)
    }

    /// The differential `dU(q)`: the joint torque that holds the chain still (Pinocchio's `g`).
    pub fn gravity_torque(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        self.rnea(q, &SVector::zeros(), None, &self.gravity) + self.extra.differential(q).1
    }

    /// The Coriolis and centrifugal torque `C(q, v) v = G Γ(v, v)`.
    pub fn coriolis_torque(&self, q: &SVector<f64, N>, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.rnea(q, v, None, &Vector3::zeros())
    }

    /// The Coriolis matrix `C(q, v)ᵢⱼ = Σₖ Γᵢⱼₖ vᵏ` (first-kind Christoffel symbols), for which
    /// `Ṁ − 2C` is skew-symmetric.
    ///
    /// # Errors
    /// If the metric is invalid at `q`.
    pub fn coriolis_matrix(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SMatrix<f64, N, N>, GeomError> {
        let first = LeviCivita::at(&self.metric, q)?.christoffel_first();
        Ok(SMatrix::from_fn(|i, j| {
            (0..N).map(|k| first[i][(j, k)] * v[k]).sum()
        }))
    }

    /// Inverse dynamics `τ = M(q) a + C(q, v) v + dU(q)` by recursive Newton-Euler (plus the extra
    /// potential's differential, minus the loss torque when the losses act).
    pub fn inverse_dynamics(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
        a: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.rnea(q, v, Some(a), &self.gravity) + self.extra.differential(q).1
            - self.active_losses(v)
    }

    /// Forward dynamics `q'' = M(q)⁻¹ (τ − C(q, v) v − dU(q))`, by the faster algorithm for the
    /// size ([`ABA_FROM`]): below `N = 7`, one kinematics pass shared by the
    /// composite-rigid-body and Newton-Euler recursions, then an `L D Lᵀ` solve; from `N = 7`,
    /// the articulated-body algorithm ([`crate::Chain::aba`]) on a stack workspace, `O(N)`
    /// (the extra potential's differential enters as a torque `−dU_extra`).
    ///
    /// # Errors
    /// [`MechanicsError::NonFinite`] for a non-finite state or torque; a geometric error if the
    /// mass matrix is not positive definite (a non-positive pivot of the `L D Lᵀ`
    /// factorization, or of the articulated inertias from the tip).
    pub fn forward_dynamics(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, MechanicsError> {
        self.check(q, v)?;
        if !tau.iter().all(|x| x.is_finite()) {
            return Err(MechanicsError::NonFinite { what: "tau" });
        }
        if N >= ABA_FROM {
            let tau = tau - self.extra.differential(q).1;
            let mut work = [AbaLink::<f64>::zero(); N];
            let mut qdd = SVector::<f64, N>::zeros();
            self.chain().aba(
                q.as_slice(),
                v.as_slice(),
                tau.as_slice(),
                &self.gravity,
                &mut work,
                qdd.as_mut_slice(),
            );
            check_pivots(&work, q.as_slice())?;
            return Ok(qdd);
        }
        let (l, bias) = self.factor_and_bias(q, v)?;
        Ok(l.solve(&(tau + self.active_losses(v) - bias)))
    }

    /// The acceleration form: `q'' = −Γ(v, v) − grad_g U + u` for a control acceleration `u`
    /// (a vector). Equals [`Lagrangian::forward_dynamics`] with `τ = G u`.
    ///
    /// # Errors
    /// As [`Lagrangian::forward_dynamics`].
    pub fn acceleration(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
        u: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, MechanicsError> {
        self.check(q, v)?;
        let (l, bias) = self.factor_and_bias(q, v)?;
        Ok(u - l.solve(&(bias - self.active_losses(v))))
    }

    /// The sharp map `τ ↦ G⁻¹ τ`: the acceleration of a joint torque.
    ///
    /// # Errors
    /// If the mass matrix is not positive definite.
    pub fn sharp(
        &self,
        q: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        covariant_geom::calculus::sharp(&self.metric, q, tau)
    }

    /// The flat map `u ↦ G u`: the joint torque of an acceleration.
    pub fn flat(&self, q: &SVector<f64, N>, u: &SVector<f64, N>) -> SVector<f64, N> {
        self.mass_matrix(q) * u
    }

    /// Kinetic energy `½ vᵀ M(q) v`.
    pub fn kinetic_energy(&self, q: &SVector<f64, N>, v: &SVector<f64, N>) -> f64 {
        0.5 * (self.mass_matrix(q) * v).dot(v)
    }

    /// Total energy `E = ½ vᵀ M(q) v + U(q)`.
    pub fn total_energy(&self, q: &SVector<f64, N>, v: &SVector<f64, N>) -> f64 {
        self.kinetic_energy(q, v) + self.potential(q)
    }

    /// The factorization of `M(q)` and the Coriolis and centrifugal torque `C(q, v) v`, from one
    /// kinematics pass (the Newton-Euler recursion without gravity).
    ///
    /// A controller that compensates the potential exactly (`τ = dU + …`) closes the loop with
    /// these alone: `M q'' = τ − C v − dU`.
    ///
    /// # Errors
    /// [`MechanicsError::NonFinite`] for a non-finite state; a geometric error if the mass
    /// matrix is not positive definite.
    pub fn mass_factor_and_coriolis(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<(SpdFactor<N>, SVector<f64, N>), MechanicsError> {
        self.check(q, v)?;
        Ok(self.metric.mass_factor_and_coriolis(q, v)?)
    }

    /// The factorization of `M(q)` and the bias torque `C(q, v) v + dU(q)`, from one
    /// kinematics pass shared by the composite-rigid-body and Newton-Euler recursions.
    fn factor_and_bias(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<(SpdFactor<N>, SVector<f64, N>), MechanicsError> {
        let mut m = SMatrix::<f64, N, N>::zeros();
        let mut bias = SVector::<f64, N>::zeros();
        self.chain().dynamics_in::<Stack<N>, f64>(
            q.as_slice(),
            v.as_slice(),
            None,
            &self.gravity,
            Some(m.as_mut_slice()),
            bias.as_mut_slice(),
        );
        let bias = bias + self.extra.differential(q).1;
        let l = covariant_geom::metric::check_spd_factor(&m, q)?;
        Ok((l, bias))
    }

    fn check(&self, q: &SVector<f64, N>, v: &SVector<f64, N>) -> Result<(), MechanicsError> {
        if !q.iter().all(|x| x.is_finite()) {
            return Err(MechanicsError::NonFinite { what: "q" });
        }
        if !v.iter().all(|x| x.is_finite()) {
            return Err(MechanicsError::NonFinite { what: "v" });
        }
        Ok(())
    }

    /// The equations of motion under a joint-torque feedback `τ(t, q, v)` as a
    /// [`SecondOrderSystem`] for the integrators of `covariant-geom`.
    pub fn with_torque<F>(&self, torque: F) -> Driven<'_, N, P, F>
    where
        F: Fn(f64, &SVector<f64, N>, &SVector<f64, N>) -> SVector<f64, N>,
    {
        Driven {
            system: self,
            torque,
        }
    }
}

/// A [`Lagrangian`] driven by a joint-torque feedback, as a second-order system.
pub struct Driven<'a, const N: usize, P, F> {
    system: &'a Lagrangian<N, P>,
    torque: F,
}

impl<const N: usize, P, F> SecondOrderSystem<SVector<f64, N>> for Driven<'_, N, P, F>
where
    P: ScalarField<N>,
    F: Fn(f64, &SVector<f64, N>, &SVector<f64, N>) -> SVector<f64, N>,
{
    type Error = MechanicsError;
    fn acceleration(
        &self,
        t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, MechanicsError> {
        self.system.forward_dynamics(q, v, &(self.torque)(t, q, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    #[test]
    fn mass_matrix_factor_solves_like_cholesky_and_reports_the_failing_pivot() {
        use covariant_geom::metric::check_spd_factor;
        let a = Matrix4::new(
            4.0, 1.0, 0.5, 0.2, 1.0, 3.0, 0.2, -0.4, 0.5, 0.2, 2.0, 0.3, 0.2, -0.4, 0.3, 1.5,
        );
        let q = SVector::<f64, 4>::zeros();
        let b = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 3.0);
        let x = check_spd_factor(&a, &q).unwrap().solve(&b);
        let l = covariant_geom::scalar::cholesky(&a).unwrap();
        let y = covariant_geom::scalar::cholesky_solve(&l, &b);
        assert!((a * x - b).norm() < 1e-14);
        assert!((x - y).norm() < 1e-14);
        // the one-by-one case
        let one = check_spd_factor(&SMatrix::<f64, 1, 1>::new(2.0), &SVector::zeros()).unwrap();
        assert_eq!(one.solve(&SVector::<f64, 1>::new(3.0))[0], 1.5);
        // pivot 2 fails: the leading 3 × 3 block is singular
        let mut bad = a;
        bad[(2, 2)] = {
            let s = a.fixed_view::<2, 2>(0, 0).try_inverse().unwrap();
            let c = a.fixed_view::<2, 1>(0, 2);
            (c.transpose() * s * c)[0]
        } - 1e-3;
        match check_spd_factor(&bad, &q) {
            Err(GeomError::NotPositiveDefinite { pivot, .. }) => assert_eq!(pivot, Some(2)),
            other => panic!("expected a pivot failure, got {other:?}"),
        }
        assert!(covariant_geom::scalar::cholesky(&bad) == Err(2));
        let mut nan = a;
        nan[(3, 1)] = f64::NAN;
        assert!(matches!(
            check_spd_factor(&nan, &q),
            Err(GeomError::NonFinite { .. })
        ));
    }
}
