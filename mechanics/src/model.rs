//! One interface to a chain's kinematics and equations of motion, whatever its size.
//!
//! [`crate::Lagrangian`] keeps every state in stack arrays, its size `N` fixed at compile time;
//! [`crate::DynamicLagrangian`] learns the size at run time (a URDF the user picks) and keeps
//! states in vectors. Both run the same recursions of [`Chain`] (kinematics, composite rigid
//! body, Newton-Euler, articulated body) on a workspace: the Model/Data split of Pinocchio. The
//! traits here are that split's front: code written once against [`Kinematics`] and [`Model`],
//! generic over nalgebra's dimension `Q` (`Const<N>` or `Dyn`), serves both sizes. The
//! regulators, contact forces and closed loops of `covariant-control` are written this way.
//!
//! Vectors are `OVector<f64, Q>` (for `Q = Const<N>` that is `SVector<f64, N>`, for `Q = Dyn`
//! a `DVector<f64>`). Every method checks its arguments: a run-time-sized vector of the wrong
//! length, or a non-finite one, is a [`MechanicsError`], never a panic.
//!
//! # Example
//! ```
//! use covariant_mechanics::{DynamicLagrangian, Kinematics, Lagrangian, Model, sample_models::paper_arm};
//! use covariant_mechanics::model::JointAllocator;
//! use nalgebra::{DVector, DefaultAllocator, OVector, Vector2, Vector3};
//!
//! // Written once: the torque that holds the chain still plus a joint damping `−b v`.
//! fn hold<M: Model>(m: &M, q: &OVector<f64, M::Dim>, v: &OVector<f64, M::Dim>) -> OVector<f64, M::Dim>
//! where
//!     DefaultAllocator: JointAllocator<M::Dim>,
//! {
//!     m.gravity_torque(q).unwrap() - v * 0.5
//! }
//! let gravity = Vector3::new(0.0, -9.81, 0.0);
//! let fixed = Lagrangian::<2>::new(paper_arm(), gravity).unwrap();
//! let dynamic = DynamicLagrangian::new(paper_arm(), gravity).unwrap();
//! let a = hold(&fixed, &Vector2::new(0.3, 0.1), &Vector2::new(1.0, 0.0));
//! let b = hold(&dynamic, &DVector::from_vec(vec![0.3, 0.1]), &DVector::from_vec(vec![1.0, 0.0]));
//! assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
//! // a run-time vector of the wrong length is an error, not a panic
//! assert!(dynamic.check_vector("q", &DVector::zeros(3)).is_err());
//! ```

use crate::chain::{Chain, LinkState};
use crate::dense::{DenseError, spd_solve};
use crate::error::MechanicsError;
use crate::{DynamicLagrangian, KineticMetric, Lagrangian};
use covariant_geom::{GeomError, ScalarField};
use nalgebra::allocator::Allocator;
use nalgebra::{Const, DMatrix, DVector, DefaultAllocator, Dim, Dyn, OMatrix, OVector, U1, U3};

/// The allocations joint-space code of dimension `Q` needs, as one bound: vectors, square
/// matrices, and the `D × Q` Jacobians of a tool in `D` world coordinates (and their
/// transposes; `D = 3` unless given). `DefaultAllocator` provides them for `Const<N>` and `Dyn`;
/// write `where DefaultAllocator: JointAllocator<Q, D>` once instead of a list of `Allocator`
/// bounds.
pub trait JointAllocator<Q: Dim, const D: usize = 3>:
    Allocator<Q>
    + Allocator<Q, Q>
    + Allocator<U1, Q>
    + Allocator<U3, Q>
    + Allocator<Q, U3>
    + Allocator<Const<D>, Q>
    + Allocator<Q, Const<D>>
{
}

impl<Q: Dim, A, const D: usize> JointAllocator<Q, D> for A where
    A: Allocator<Q>
        + Allocator<Q, Q>
        + Allocator<U1, Q>
        + Allocator<U3, Q>
        + Allocator<Q, U3>
        + Allocator<Const<D>, Q>
        + Allocator<Q, Const<D>>
{
}

/// A chain's configuration space with its forward kinematics: what a tool frame needs.
pub trait Kinematics
where
    DefaultAllocator: Allocator<Self::Dim> + Allocator<Self::Dim, Self::Dim>,
{
    /// The joint-space dimension: `Const<N>` for a size fixed at compile time, `Dyn` otherwise.
    type Dim: Dim;

    /// The chain.
    fn chain(&self) -> &Chain;

    /// The joint-space dimension as a value (for `OVector::zeros_generic`).
    fn dim(&self) -> Self::Dim;

    /// `Ok` if `x` has one finite entry per degree of freedom; else the error naming `what`.
    ///
    /// # Errors
    /// [`MechanicsError::Dimension`] for a wrong length, [`MechanicsError::NonFinite`] for a
    /// non-finite entry.
    fn check_vector(
        &self,
        what: &'static str,
        x: &OVector<f64, Self::Dim>,
    ) -> Result<(), MechanicsError> {
        self.chain().check_state(what, x.as_slice())
    }

    /// Forward kinematics at `q` into this size's workspace (a stack array for a fixed size, a
    /// `Vec` at run time), handed to `f`. `q` must have been checked by
    /// [`Kinematics::check_vector`].
    fn with_links<R>(
        &self,
        q: &OVector<f64, Self::Dim>,
        f: impl FnOnce(&[LinkState<f64>]) -> R,
    ) -> R;
}

/// A chain's equations of motion `M(q) q'' + C(q, v) v + dU(q) = τ`, whatever its size.
///
/// Implemented by [`Lagrangian`] (`Dim = Const<N>`) and [`DynamicLagrangian`] (`Dim = Dyn`),
/// each with its own fastest kernels: a fixed-size chain factors its mass matrix in registers,
/// a run-time-sized one uses the articulated-body algorithm and [`crate::dense::spd_solve`].
pub trait Model: Kinematics
where
    DefaultAllocator: Allocator<Self::Dim> + Allocator<Self::Dim, Self::Dim>,
{
    /// The mass matrix `M(q)` (the kinetic-energy metric).
    ///
    /// # Errors
    /// If `q` has the wrong length or is not finite.
    fn mass_matrix(
        &self,
        q: &OVector<f64, Self::Dim>,
    ) -> Result<OMatrix<f64, Self::Dim, Self::Dim>, MechanicsError>;

    /// The differential of the potential, `dU(q)`: the torque that holds the chain still.
    ///
    /// # Errors
    /// If `q` has the wrong length or is not finite.
    fn gravity_torque(
        &self,
        q: &OVector<f64, Self::Dim>,
    ) -> Result<OVector<f64, Self::Dim>, MechanicsError>;

    /// The potential energy `U(q)`.
    ///
    /// # Errors
    /// If `q` has the wrong length or is not finite.
    fn potential(&self, q: &OVector<f64, Self::Dim>) -> Result<f64, MechanicsError>;

    /// The kinetic energy `½ vᵀ M(q) v`.
    ///
    /// # Errors
    /// If `q` or `v` has the wrong length or is not finite.
    fn kinetic_energy(
        &self,
        q: &OVector<f64, Self::Dim>,
        v: &OVector<f64, Self::Dim>,
    ) -> Result<f64, MechanicsError> {
        let m = self.mass_matrix(q)?;
        self.check_vector("v", v)?;
        Ok(0.5 * (m * v).dot(v))
    }

    /// Forward dynamics `q'' = M(q)⁻¹ (τ − C(q, v) v − dU(q))`.
    ///
    /// # Errors
    /// If an argument has the wrong length or is not finite, or `M(q)` is not positive
    /// definite.
    fn forward_dynamics(
        &self,
        q: &OVector<f64, Self::Dim>,
        v: &OVector<f64, Self::Dim>,
        tau: &OVector<f64, Self::Dim>,
    ) -> Result<OVector<f64, Self::Dim>, MechanicsError>;

    /// The acceleration `M(q)⁻¹ (τ − C(q, v) v)` under a torque `τ` on top of an exact
    /// compensation of the potential (`dU` cancelled): the closed loop of every controller of
    /// the form `τ_total = dU + τ`.
    ///
    /// # Errors
    /// As [`Model::forward_dynamics`].
    fn compensated_dynamics(
        &self,
        q: &OVector<f64, Self::Dim>,
        v: &OVector<f64, Self::Dim>,
        tau: &OVector<f64, Self::Dim>,
    ) -> Result<OVector<f64, Self::Dim>, MechanicsError>;

    /// The sharp map `τ ↦ M(q)⁻¹ τ` (a covector to a vector).
    ///
    /// # Errors
    /// As [`Model::forward_dynamics`].
    fn sharp(
        &self,
        q: &OVector<f64, Self::Dim>,
        tau: &OVector<f64, Self::Dim>,
    ) -> Result<OVector<f64, Self::Dim>, MechanicsError>;

    /// The geodesic spray `Γ(v, v) = M(q)⁻¹ C(q, v) v` and the sharps `M(q)⁻¹ wₖ` of `K`
    /// covectors, from one factorization of `M(q)`: what a constrained controller needs at
    /// each step (the gradients of the constraint and of the potential).
    ///
    /// # Errors
    /// As [`Model::forward_dynamics`], and if a `wₖ` has the wrong length or is not finite.
    #[allow(clippy::type_complexity)]
    fn spray_and_sharps<const K: usize>(
        &self,
        q: &OVector<f64, Self::Dim>,
        v: &OVector<f64, Self::Dim>,
        w: [&OVector<f64, Self::Dim>; K],
    ) -> Result<(OVector<f64, Self::Dim>, [OVector<f64, Self::Dim>; K]), MechanicsError> {
        let (gamma, sharps, []) = self.spray_and_sharp_groups(q, v, w, [])?;
        Ok((gamma, sharps))
    }

    /// [`Model::spray_and_sharps`] for two groups of covectors, `K` and `L` of them, from one
    /// factorization of `M(q)`: a controller held on `c` constraints needs the sharps of the
    /// `c` constraint differentials and of `dV`, and `c + 1` is not a const expression.
    ///
    /// # Errors
    /// As [`Model::spray_and_sharps`].
    #[allow(clippy::type_complexity)]
    fn spray_and_sharp_groups<const K: usize, const L: usize>(
        &self,
        q: &OVector<f64, Self::Dim>,
        v: &OVector<f64, Self::Dim>,
        a: [&OVector<f64, Self::Dim>; K],
        b: [&OVector<f64, Self::Dim>; L],
    ) -> Result<
        (
            OVector<f64, Self::Dim>,
            [OVector<f64, Self::Dim>; K],
            [OVector<f64, Self::Dim>; L],
        ),
        MechanicsError,
    >;

    /// The geodesic spray `Γ(v, v) = M(q)⁻¹ C(q, v) v` of the kinetic-energy metric.
    ///
    /// # Errors
    /// As [`Model::forward_dynamics`].
    fn gamma_vv(
        &self,
        q: &OVector<f64, Self::Dim>,
        v: &OVector<f64, Self::Dim>,
    ) -> Result<OVector<f64, Self::Dim>, MechanicsError> {
        let zero = OVector::<f64, Self::Dim>::zeros_generic(self.dim(), Const::<1>);
        Ok(-self.compensated_dynamics(q, v, &zero)?)
    }
}

impl<const N: usize> Kinematics for KineticMetric<N> {
    type Dim = Const<N>;
    fn chain(&self) -> &Chain {
        KineticMetric::chain(self)
    }
    fn dim(&self) -> Const<N> {
        Const::<N>
    }
    #[inline]
    fn with_links<R>(
        &self,
        q: &OVector<f64, Const<N>>,
        f: impl FnOnce(&[LinkState<f64>]) -> R,
    ) -> R {
        f(&self.links(q))
    }
}

impl<const N: usize, P: ScalarField<N>> Kinematics for Lagrangian<N, P> {
    type Dim = Const<N>;
    fn chain(&self) -> &Chain {
        Lagrangian::chain(self)
    }
    fn dim(&self) -> Const<N> {
        Const::<N>
    }
    #[inline]
    fn with_links<R>(
        &self,
        q: &OVector<f64, Const<N>>,
        f: impl FnOnce(&[LinkState<f64>]) -> R,
    ) -> R {
        f(&self.metric().links(q))
    }
}

impl<const N: usize, P: ScalarField<N>> Model for Lagrangian<N, P> {
    fn mass_matrix(
        &self,
        q: &OVector<f64, Const<N>>,
    ) -> Result<OMatrix<f64, Const<N>, Const<N>>, MechanicsError> {
        self.check_vector("q", q)?;
        Ok(Lagrangian::mass_matrix(self, q))
    }
    fn gravity_torque(
        &self,
        q: &OVector<f64, Const<N>>,
    ) -> Result<OVector<f64, Const<N>>, MechanicsError> {
        self.check_vector("q", q)?;
        Ok(Lagrangian::gravity_torque(self, q))
    }
    fn potential(&self, q: &OVector<f64, Const<N>>) -> Result<f64, MechanicsError> {
        self.check_vector("q", q)?;
        Ok(Lagrangian::potential(self, q))
    }
    fn forward_dynamics(
        &self,
        q: &OVector<f64, Const<N>>,
        v: &OVector<f64, Const<N>>,
        tau: &OVector<f64, Const<N>>,
    ) -> Result<OVector<f64, Const<N>>, MechanicsError> {
        Lagrangian::forward_dynamics(self, q, v, tau)
    }
    #[inline]
    fn compensated_dynamics(
        &self,
        q: &OVector<f64, Const<N>>,
        v: &OVector<f64, Const<N>>,
        tau: &OVector<f64, Const<N>>,
    ) -> Result<OVector<f64, Const<N>>, MechanicsError> {
        self.check_vector("tau", tau)?;
        let (m, cv) = self.mass_factor_and_coriolis(q, v)?;
        Ok(m.solve(&(tau - cv)))
    }
    fn sharp(
        &self,
        q: &OVector<f64, Const<N>>,
        tau: &OVector<f64, Const<N>>,
    ) -> Result<OVector<f64, Const<N>>, MechanicsError> {
        self.check_vector("q", q)?;
        self.check_vector("tau", tau)?;
        Ok(Lagrangian::sharp(self, q, tau)?)
    }
    #[inline]
    #[allow(clippy::type_complexity)]
    fn spray_and_sharp_groups<const K: usize, const L: usize>(
        &self,
        q: &OVector<f64, Const<N>>,
        v: &OVector<f64, Const<N>>,
        a: [&OVector<f64, Const<N>>; K],
        b: [&OVector<f64, Const<N>>; L],
    ) -> Result<
        (
            OVector<f64, Const<N>>,
            [OVector<f64, Const<N>>; K],
            [OVector<f64, Const<N>>; L],
        ),
        MechanicsError,
    > {
        for wk in a.iter().chain(b.iter()) {
            self.check_vector("covector", wk)?;
        }
        let (m, cv) = self.mass_factor_and_coriolis(q, v)?;
        Ok((
            m.solve(&cv),
            a.map(|wk| m.solve(wk)),
            b.map(|wk| m.solve(wk)),
        ))
    }
}

impl Kinematics for DynamicLagrangian {
    type Dim = Dyn;
    fn chain(&self) -> &Chain {
        DynamicLagrangian::chain(self)
    }
    fn dim(&self) -> Dyn {
        Dyn(self.dof())
    }
    fn with_links<R>(&self, q: &DVector<f64>, f: impl FnOnce(&[LinkState<f64>]) -> R) -> R {
        let mut links = vec![LinkState::zero(); self.dof()];
        self.chain().forward_kinematics(q.as_slice(), &mut links);
        f(&links)
    }
}

impl Model for DynamicLagrangian {
    fn mass_matrix(&self, q: &DVector<f64>) -> Result<DMatrix<f64>, MechanicsError> {
        DynamicLagrangian::mass_matrix(self, q.as_slice())
    }
    fn gravity_torque(&self, q: &DVector<f64>) -> Result<DVector<f64>, MechanicsError> {
        DynamicLagrangian::gravity_torque(self, q.as_slice())
    }
    fn potential(&self, q: &DVector<f64>) -> Result<f64, MechanicsError> {
        DynamicLagrangian::potential(self, q.as_slice())
    }
    fn forward_dynamics(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> Result<DVector<f64>, MechanicsError> {
        DynamicLagrangian::forward_dynamics(self, q.as_slice(), v.as_slice(), tau.as_slice())
    }
    fn compensated_dynamics(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> Result<DVector<f64>, MechanicsError> {
        // the articulated-body algorithm without gravity: M⁻¹(τ − C v) in O(n)
        self.chain().forward_dynamics_aba(
            q.as_slice(),
            v.as_slice(),
            tau.as_slice(),
            &nalgebra::Vector3::zeros(),
        )
    }
    fn sharp(&self, q: &DVector<f64>, tau: &DVector<f64>) -> Result<DVector<f64>, MechanicsError> {
        self.check_vector("tau", tau)?;
        let m = DynamicLagrangian::mass_matrix(self, q.as_slice())?;
        let mut rhs = DMatrix::from_column_slice(tau.len(), 1, tau.as_slice());
        solve(&m, &mut rhs, q)?;
        Ok(DVector::from_column_slice(rhs.as_slice()))
    }
    #[allow(clippy::type_complexity)]
    fn spray_and_sharp_groups<const K: usize, const L: usize>(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: [&DVector<f64>; K],
        b: [&DVector<f64>; L],
    ) -> Result<(DVector<f64>, [DVector<f64>; K], [DVector<f64>; L]), MechanicsError> {
        for wk in a.iter().chain(b.iter()) {
            self.check_vector("covector", wk)?;
        }
        let n = self.dof();
        let (m, cv) = self.mass_matrix_and_coriolis(q.as_slice(), v.as_slice())?;
        let mut rhs = DMatrix::from_fn(n, K + L + 1, |i, j| match j {
            0 => cv[i],
            j if j <= K => a[j - 1][i],
            j => b[j - 1 - K][i],
        });
        solve(&m, &mut rhs, q)?;
        Ok((
            rhs.column(0).into_owned(),
            std::array::from_fn(|k| rhs.column(k + 1).into_owned()),
            std::array::from_fn(|k| rhs.column(k + 1 + K).into_owned()),
        ))
    }
}

/// `M X = B` in place by [`spd_solve`], with the geometric error naming `q` and the pivot.
fn solve(m: &DMatrix<f64>, rhs: &mut DMatrix<f64>, q: &DVector<f64>) -> Result<(), MechanicsError> {
    spd_solve(m, rhs).map_err(|e| {
        let pivot = match e {
            DenseError::NotPositiveDefinite { pivot } => Some(pivot),
            DenseError::Shape { .. } => None,
        };
        MechanicsError::from(GeomError::NotPositiveDefinite {
            q: q.as_slice().to_vec(),
            pivot,
        })
    })
}
