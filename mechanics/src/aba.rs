//! Forward dynamics in `O(n)` by the articulated-body algorithm (Featherstone, *Rigid Body
//! Dynamics Algorithms*, 2008, §7.3; Pinocchio's `aba`), generic over the scalar so that
//! automatic differentiation runs through it.
//!
//! Like the chain's other recursions it works in the world frame with spatial vectors at the
//! world origin, where no coordinate transforms between links are needed. With `Sₖ` the motion
//! subspace of joint `k`, `Iₖ` the spatial inertia of link `k` and `λ(k)` its parent (`k − 1`
//! in a serial chain, any earlier link in a tree, [`Chain::parent`]):
//!
//! ```text
//! pass 1 (base to tip):  vₖ = v_λ + Sₖ q̇ₖ,  cₖ = vₖ × Sₖ q̇ₖ,  Iᴬₖ = Iₖ,  pᴬₖ = vₖ ×* Iₖ vₖ
//! pass 2 (tip to base):  Uₖ = Iᴬₖ Sₖ,  Dₖ = Sₖ · Uₖ,  uₖ = τₖ − Sₖ · pᴬₖ,
//!                        Iᵃ = Iᴬₖ − Uₖ Uₖᵀ / Dₖ,   Iᴬ_λ += Iᵃ,
//!                        pᴬ_λ += pᴬₖ + Iᵃ cₖ + Uₖ uₖ / Dₖ
//! pass 3 (base to tip):  a' = a_λ + cₖ,  q̈ₖ = (uₖ − Uₖ · a') / Dₖ,  aₖ = a' + Sₖ q̈ₖ
//! ```
//!
//! with the base acceleration `a₋₁ = (0, −gravity)` (gravity as a fictitious upward acceleration
//! of the base, as in [`Chain::dynamics_in`]). The result is `q̈ = M(q)⁻¹ (τ − C(q, v) v − g(q))`, the
//! forward dynamics of the equations of motion `M q̈ + C(q, v) v + g = τ` (the torque form of
//! the paper's eq. (5)). The articulated inertias `Dₖ` are the pivots of a factorization of
//! `M(q)` in reverse joint order, so a non-positive or non-finite `Dₖ` says that `M(q)` is not
//! positive definite.
//!
//! The recursion reads slices and writes into a caller-provided workspace of [`AbaLink`]s:
//! a stack array `[AbaLink<T>; N]` for a size known at compile time, a `Vec` for a run-time size.
//! It does not allocate.

use crate::chain::Chain;
use crate::error::MechanicsError;
use crate::spatial::{Force, Motion, SpatialInertia};
use covariant_geom::{GeomError, Real};
use nalgebra::{DVector, Matrix3, Vector3};

/// A symmetric `6 × 6` articulated-body inertia about the world origin, in blocks acting on a
/// motion `(ω, v)`: the force `(n, f) = (A ω + B v, Bᵀ ω + C v)`, with `A` and `C` symmetric.
/// A rigid body's spatial inertia is the case `A = I_O`, `B = [h]ₓ`, `C = m 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Articulated<T: Real> {
    a: Matrix3<T>,
    b: Matrix3<T>,
    c: Matrix3<T>,
}

impl<T: Real> Articulated<T> {
    #[inline(always)]
    fn zero() -> Self {
        let z = T::zero();
        let m = Matrix3::new(z, z, z, z, z, z, z, z, z);
        Articulated { a: m, b: m, c: m }
    }

    /// The articulated inertia of a single rigid body.
    #[inline(always)]
    fn rigid(i: &SpatialInertia<T>) -> Self {
        let (h, z, m) = (&i.h, T::zero(), i.m);
        Articulated {
            a: i.i,
            b: Matrix3::new(z, -h[2], h[1], h[2], z, -h[0], -h[1], h[0], z),
            c: Matrix3::new(m, z, z, z, m, z, z, z, m),
        }
    }

    /// The force `Iᴬ x` of a motion `x`.
    #[inline(always)]
    fn apply(&self, x: &Motion<T>) -> Force<T> {
        Force {
            n: self.a * x.w + self.b * x.v,
            f: self.b.tr_mul(&x.w) + self.c * x.v,
        }
    }

    /// `self − u uᵀ / d` for a force `u` (the rank-one projection of pass 2).
    #[inline(always)]
    fn project(&self, u: &Force<T>, d: T) -> Self {
        let (un, uf) = (u.n / d, u.f / d);
        Articulated {
            a: self.a - un * u.n.transpose(),
            b: self.b - un * u.f.transpose(),
            c: self.c - uf * u.f.transpose(),
        }
    }

    #[inline(always)]
    fn add_assign(&mut self, o: &Self) {
        self.a += o.a;
        self.b += o.b;
        self.c += o.c;
    }
}

/// The per-link workspace of the articulated-body algorithm ([`Chain::aba`]): one entry per
/// link, a stack array for a size known at compile time or a `Vec` for a run-time size. Its
/// contents after a call are the algorithm's intermediate quantities; only
/// [`AbaLink::pivot`] is meant to be read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AbaLink<T: Real> {
    /// The link's aligned frame and origin, which its children's kinematics start from.
    frame: (Matrix3<T>, Vector3<T>),
    /// The link's velocity `vₖ` in pass 1, its acceleration `aₖ` in pass 3.
    motion: Motion<T>,
    /// Joint motion subspace `Sₖ` (world, at the origin).
    s: Motion<T>,
    /// Velocity-product acceleration `cₖ = vₖ × Sₖ q̇ₖ`.
    c: Motion<T>,
    /// Articulated inertia `Iᴬₖ`.
    ia: Articulated<T>,
    /// Articulated bias force `pᴬₖ`.
    pa: Force<T>,
    /// `Uₖ = Iᴬₖ Sₖ`.
    u_force: Force<T>,
    /// `Dₖ = Sₖ · Uₖ`.
    d: T,
    /// `uₖ = τₖ − Sₖ · pᴬₖ`.
    u: T,
}

impl<T: Real> AbaLink<T> {
    /// A zeroed entry (workspace initializer).
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::aba::AbaLink;
    /// let work = [AbaLink::<f64>::zero(); 3];
    /// assert_eq!(work[2].pivot(), 0.0);
    /// ```
    #[inline(always)]
    pub fn zero() -> Self {
        AbaLink {
            frame: (Matrix3::zeros(), Vector3::zeros()),
            motion: Motion::zero(),
            s: Motion::zero(),
            c: Motion::zero(),
            ia: Articulated::zero(),
            pa: Force::zero(),
            u_force: Force::zero(),
            d: T::zero(),
            u: T::zero(),
        }
    }

    /// The articulated inertia of the joint, `Dₖ = Sₖ · Iᴬₖ Sₖ`, after [`Chain::aba`]: the
    /// `k`-th pivot of a factorization of `M(q)` from the tip, positive exactly when `M(q)` is
    /// positive definite (for every `k`).
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{aba::AbaLink, sample_models::paper_arm};
    /// use nalgebra::Vector3;
    /// let arm = paper_arm();
    /// let mut work = [AbaLink::zero(); 2];
    /// let mut qdd = [0.0f64; 2];
    /// arm.aba(&[0.3, 0.5], &[0.0; 2], &[0.0; 2], &Vector3::zeros(), &mut work, &mut qdd);
    /// // the last joint's pivot is M₂₂ = J₂ + m₂ (l₂/2)² for the rod arm
    /// assert!((work[1].pivot() - (0.25 / 12.0 + 0.0625)).abs() < 1e-14);
    /// ```
    pub fn pivot(&self) -> T {
        self.d
    }
}

impl Chain {
    /// Forward dynamics by the articulated-body algorithm (see the [module](crate::aba) docs):
    /// writes `q̈ = M(q)⁻¹ (τ − C(q, v) v − g(q))` for uniform gravity `gravity` (world) into
    /// `qdd`, in `O(n)` operations. `q`, `v`, `tau`, `work` and `qdd` must have `dof` entries.
    /// Unchecked and allocation-free: use [`Chain::forward_dynamics_aba`] for a validated,
    /// allocating call. Generic over the scalar, so dual numbers give derivatives of `q̈`.
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{aba::AbaLink, sample_models::random_spatial, Lagrangian};
    /// use nalgebra::{SVector, Vector3};
    /// let chain = random_spatial(6, 7);
    /// let gravity = Vector3::new(0.0, 0.0, -9.81);
    /// let (q, v, tau) = ([0.1, -0.4, 0.7, 0.2, -1.0, 0.5], [0.3; 6], [0.5; 6]);
    /// let mut work = [AbaLink::zero(); 6]; // a stack workspace for a fixed size
    /// let mut qdd = [0.0; 6];
    /// chain.aba(&q, &v, &tau, &gravity, &mut work, &mut qdd);
    /// // the same as the composite-rigid-body solve M⁻¹ (τ − C v − g)
    /// let sys = Lagrangian::<6>::new(chain, gravity).unwrap();
    /// let crba = sys.forward_dynamics(&q.into(), &v.into(), &tau.into()).unwrap();
    /// assert!((SVector::from(qdd) - crba).amax() < 1e-10 * crba.amax());
    /// ```
    pub fn aba<T: Real>(
        &self,
        q: &[T],
        v: &[T],
        tau: &[T],
        gravity: &Vector3<f64>,
        work: &mut [AbaLink<T>],
        qdd: &mut [T],
    ) {
        let n = self.dof();
        debug_assert!(q.len() == n && v.len() == n && tau.len() == n);
        debug_assert!(work.len() == n && qdd.len() == n);
        let (q, v, tau, work, qdd) = (&q[..n], &v[..n], &tau[..n], &mut work[..n], &mut qdd[..n]);
        // Pass 1: velocities, velocity-product accelerations and rigid-body bias forces.
        for k in 0..n {
            let parent = self.parent(k);
            let (done, rest) = work.split_at_mut(k);
            let from = parent.map(|p| (&done[p].frame.0, &done[p].frame.1));
            let (g, pos, s, inertia) = self.link_motion(k, from, q[k]);
            let vj = Motion {
                w: s.w * v[k],
                v: s.v * v[k],
            };
            let w = &mut rest[0];
            let vel = match parent {
                // The base is at rest: v_λ × Sₖ q̇ₖ = 0 exactly.
                None => {
                    w.c = Motion::zero();
                    vj
                }
                Some(p) => {
                    let vp = &done[p].motion;
                    let vel = Motion {
                        w: vp.w + vj.w,
                        v: vp.v + vj.v,
                    };
                    w.c = vel.cross(&vj);
                    vel
                }
            };
            w.frame = (g, pos);
            w.motion = vel;
            w.s = s;
            w.ia = Articulated::rigid(&inertia);
            w.pa = vel.cross_force(&inertia.apply(&vel));
        }
        // Pass 2: articulated inertias and bias forces, from the tips.
        for k in (0..n).rev() {
            let (head, tail) = work.split_at_mut(k);
            let w = &mut tail[0];
            w.u_force = w.ia.apply(&w.s);
            w.d = w.s.dot(&w.u_force);
            w.u = tau[k] - w.s.dot(&w.pa);
            if let Some(parent) = self.parent(k).map(|p| &mut head[p]) {
                let ia = w.ia.project(&w.u_force, w.d);
                let ic = ia.apply(&w.c);
                let r = w.u / w.d;
                parent.ia.add_assign(&ia);
                parent.pa = Force {
                    n: parent.pa.n + w.pa.n + ic.n + w.u_force.n * r,
                    f: parent.pa.f + w.pa.f + ic.f + w.u_force.f * r,
                };
            }
        }
        // Pass 3: accelerations, from the base.
        let z = T::zero();
        let base = Motion {
            w: Vector3::new(z, z, z),
            v: -gravity.map(T::from),
        };
        for (k, a) in qdd.iter_mut().enumerate() {
            let (done, rest) = work.split_at_mut(k);
            let w = &mut rest[0];
            let acc = self.parent(k).map_or(base, |p| done[p].motion);
            let ap = Motion {
                w: acc.w + w.c.w,
                v: acc.v + w.c.v,
            };
            *a = (w.u - ap.dot(&w.u_force)) / w.d;
            w.motion = ap.add_scaled(&w.s, *a);
        }
    }

    /// Forward dynamics `q̈ = M(q)⁻¹ (τ − C(q, v) v − g(q))` by the articulated-body algorithm
    /// ([`Chain::aba`]) on the run-time-sized path, validated.
    ///
    /// # Errors
    /// [`MechanicsError::Dimension`] or [`MechanicsError::NonFinite`] if `q`, `v` or `tau` does
    /// not have `dof` finite entries or `gravity` is not finite;
    /// [`GeomError::NotPositiveDefinite`] (naming `q` and the first joint from the tip whose
    /// articulated inertia [`AbaLink::pivot`] is not positive) if `M(q)` is not positive definite.
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{dynamic::DynamicLagrangian, sample_models::random_spatial};
    /// use nalgebra::{DVector, Vector3};
    /// let chain = random_spatial(30, 1);
    /// let gravity = Vector3::new(0.0, 0.0, -9.81);
    /// let (q, v, tau) = (vec![0.2; 30], vec![-0.1; 30], vec![1.0; 30]);
    /// let qdd = chain.forward_dynamics_aba(&q, &v, &tau, &gravity).unwrap();
    /// // the composite-rigid-body solve M⁻¹ (τ − C v − g)
    /// let sys = DynamicLagrangian::new(chain.clone(), gravity).unwrap();
    /// let rhs = DVector::from_vec(tau.clone())
    ///     - sys.coriolis_torque(&q, &v).unwrap()
    ///     - sys.gravity_torque(&q).unwrap();
    /// let crba = sys.mass_matrix(&q).unwrap().cholesky().unwrap().solve(&rhs);
    /// assert!((&qdd - &crba).amax() < 1e-9 * crba.amax());
    /// assert!(chain.forward_dynamics_aba(&q[1..], &v, &tau, &gravity).is_err());
    /// ```
    pub fn forward_dynamics_aba(
        &self,
        q: &[f64],
        v: &[f64],
        tau: &[f64],
        gravity: &Vector3<f64>,
    ) -> Result<DVector<f64>, MechanicsError> {
        self.check_state("q", q)?;
        self.check_state("v", v)?;
        self.check_state("tau", tau)?;
        if !gravity.iter().all(|x| x.is_finite()) {
            return Err(MechanicsError::NonFinite { what: "gravity" });
        }
        let n = self.dof();
        let mut qdd = DVector::zeros(n);
        // The workspace is scratch memory that `aba` overwrites before it reads it (pass 1 sets
        // every link's `s`, `c`, `ia` and `pa`, pass 2 the rest), so one buffer per thread serves
        // every call and every chain: no allocation or zeroing of `n` links per call.
        ABA_WORK.with_borrow_mut(|work| {
            work.resize(n, AbaLink::zero());
            self.aba(q, v, tau, gravity, work, qdd.as_mut_slice());
            check_pivots(work, q)
        })?;
        Ok(qdd)
    }
}

thread_local! {
    /// The run-time path's reusable [`AbaLink`] workspace (see [`Chain::forward_dynamics_aba`]).
    static ABA_WORK: std::cell::RefCell<Vec<AbaLink<f64>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// `Ok` if every articulated inertia `Dₖ` of a finished [`Chain::aba`] pass is positive and
/// finite (`M(q)` positive definite); else [`GeomError::NotPositiveDefinite`] naming `q` and the
/// first failing joint from the tip.
pub(crate) fn check_pivots(work: &[AbaLink<f64>], q: &[f64]) -> Result<(), MechanicsError> {
    match (0..work.len())
        .rev()
        .find(|&k| !(work[k].d > 0.0 && work[k].d.is_finite()))
    {
        Some(k) => Err(GeomError::NotPositiveDefinite {
            q: q.to_vec(),
            pivot: Some(k),
        }
        .into()),
        None => Ok(()),
    }
}
