//! Integrators for second-order systems `q'' = a(t, q, q')` on a chart.
//!
//! The explicit methods, chosen with [`Method`]:
//! - [`Method::Rk4`]: classical fourth-order Runge-Kutta with a fixed step;
//! - [`Method::Dopri5`]: the Dormand-Prince 5(4) embedded pair with error control (FSAL, the
//!   standard step-size controller of Hairer, Nørsett & Wanner, *Solving ODEs I*, II.4);
//! - [`Method::Dop853`]: the Dormand-Prince 8(5,3) pair of Hairer, Nørsett & Wanner (II.10),
//!   order 8 with the same controller, for smooth problems at tight tolerances, where it takes
//!   far fewer evaluations than Dopri5 ([`Method::adaptive`] chooses between the two by `rtol`).
//!
//! Both adaptive pairs run one stepper over their Butcher tableaux.
//! The implicit and constrained methods (Gauss-Legendre, RATTLE) are described on their
//! variants.
//!
//! Output is sampled either at every step or on a uniform grid, by the step's dense output
//! ([`Step::interpolate`]): DOP853's own interpolant of order 7, or for the other methods the
//! Hermite interpolant of position (quintic, from `q, q', q''` at both ends of a step) and
//! velocity (its derivative). An optional
//! [`Projection`] is applied after each step (for example onto a level set, to remove the drift
//! of a constrained motion). A state that goes non-finite, a step size that collapses, or an error
//! from the system itself ends the integration with an [`IntegrateError`] that carries the time.
//!
//! These are written here rather than taken from an ODE crate because the second-order
//! structure, the per-step projection and the fallible right-hand side all need to be expressed
//! directly, with no allocation per step at a fixed size.
//!
//! One implementation serves every size: the state is any [`StateVector`], a fixed-size
//! `SVector<f64, N>` (on the stack, no allocation per step, loops of a length known at compile
//! time) or a run-time-sized `DVector<f64>` (a robot chosen at run time). Lengths of
//! run-time-sized vectors are checked where they enter (the initial state, and everything the
//! system, the projection or the constraint returns): a mismatch is
//! [`IntegrateError::DimensionMismatch`].
//!
//! # Example
//! ```
//! use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, integrate};
//! use nalgebra::DVector;
//! // Three uncoupled oscillators q''ᵢ = −ωᵢ² qᵢ, of a size known only at run time.
//! let omega = DVector::from_vec(vec![1.0, 2.0, 3.0]);
//! let sys = FnSystem(|_t: f64, q: &DVector<f64>, _v: &DVector<f64>| -q.component_mul(&omega).component_mul(&omega));
//! let (q0, v0) = (DVector::from_element(3, 1.0), DVector::zeros(3));
//! let traj = integrate(&sys, &q0, &v0, &IntegrateOptions::new(Method::dopri5(1e-10), 2.0)).unwrap();
//! let (_, q, _) = traj.last();
//! for i in 0..3 {
//!     assert!((q[i] - (omega[i] * 2.0).cos()).abs() < 1e-8);
//! }
//! ```

use crate::error::GeomError;
use crate::hamiltonian::HamiltonianSystem;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};
use std::cell::{Cell, OnceCell, RefCell};
use std::convert::Infallible;
use std::fmt;
use std::ops::ControlFlow;

/// The state vector of the integrators: a fixed-size `SVector<f64, N>` or a run-time-sized
/// `DVector<f64>` (both are nalgebra's `OVector<f64, D>`, for which it is implemented once).
///
/// It carries the few operations the methods need, so that one implementation of each method
/// serves every size: the linear combinations of the Runge-Kutta stages, finiteness, the scaled
/// error norm, and for Gauss-Legendre and RATTLE a square matrix of the same size with a small
/// solve. For `SVector` every operation is on the stack and allocation-free, with loops of a
/// length known at compile time.
///
/// # Example
/// ```
/// use covariant_geom::integrate::StateVector;
/// use nalgebra::{DVector, Vector3};
/// let mut x = Vector3::new(1.0, 2.0, 3.0);
/// x.add_scaled(2.0, &Vector3::new(1.0, 1.0, 1.0));
/// assert_eq!(x, Vector3::new(3.0, 4.0, 5.0));
/// let y = DVector::from_vec(vec![1.0, -4.0]);
/// assert_eq!((StateVector::dim(&y), y.max_abs(), y.zeros_like()), (2, 4.0, DVector::zeros(2)));
/// ```
pub trait StateVector: Clone + fmt::Debug + PartialEq + 'static {
    /// A square matrix of the vector's size (`SMatrix<f64, N, N>`, `DMatrix<f64>`).
    type Square: Clone + fmt::Debug + 'static;

    /// The number of components.
    fn dim(&self) -> usize;

    /// The zero vector of the same length.
    fn zeros_like(&self) -> Self;

    /// The components, in order.
    fn components(&self) -> &[f64];

    /// The components, in order, mutably.
    fn components_mut(&mut self) -> &mut [f64];

    /// `self ← self + a x` (nalgebra's `axpy` with `β = 1`).
    fn add_scaled(&mut self, a: f64, x: &Self);

    /// `self ← a self`.
    fn scale_by(&mut self, a: f64);

    /// Whether every component is finite.
    #[inline(always)]
    fn all_finite(&self) -> bool {
        self.components().iter().all(|c| c.is_finite())
    }

    /// `maxᵢ |xᵢ|` (0 for an empty vector).
    #[inline(always)]
    fn max_abs(&self) -> f64 {
        self.components().iter().fold(0.0, |m, c| m.max(c.abs()))
    }

    /// The Euclidean inner product `Σᵢ xᵢ yᵢ`.
    fn dot_with(&self, y: &Self) -> f64;

    /// The zero square matrix of the vector's size.
    fn square_zeros(&self) -> Self::Square;

    /// `(rows, columns)` of a square matrix.
    fn square_shape(m: &Self::Square) -> (usize, usize);

    /// Column `j` of `m` set to `x`.
    fn set_square_column(m: &mut Self::Square, j: usize, x: &Self);

    /// Row `i` of `m`, as a vector.
    fn square_row(m: &Self::Square, i: usize) -> Self;

    /// `M x`.
    fn square_mul(m: &Self::Square, x: &Self) -> Self;

    /// `Mᵀ x`.
    fn square_tr_mul(m: &Self::Square, x: &Self) -> Self;

    /// Solves `A x = b` for the leading `c × c` block of `a` (scaled by `scale`) and the first
    /// `c` entries of `b`, by Gaussian elimination with partial pivoting; the entries of `x`
    /// past `c` are zero. `None` if the block is singular or `c` exceeds the size.
    fn solve_leading(a: &Self::Square, scale: f64, b: &Self, c: usize) -> Option<Self>;
}

impl<D: Dim + 'static> StateVector for OVector<f64, D>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D>,
{
    type Square = OMatrix<f64, D, D>;

    #[inline(always)]
    fn dim(&self) -> usize {
        self.nrows()
    }

    #[inline(always)]
    fn zeros_like(&self) -> Self {
        OVector::zeros_generic(self.shape_generic().0, U1)
    }

    #[inline(always)]
    fn components(&self) -> &[f64] {
        self.as_slice()
    }

    #[inline(always)]
    fn components_mut(&mut self) -> &mut [f64] {
        self.as_mut_slice()
    }

    #[inline(always)]
    fn add_scaled(&mut self, a: f64, x: &Self) {
        self.axpy(a, x, 1.0);
    }

    #[inline(always)]
    fn scale_by(&mut self, a: f64) {
        *self *= a;
    }

    #[inline(always)]
    fn dot_with(&self, y: &Self) -> f64 {
        self.dot(y)
    }

    #[inline(always)]
    fn square_zeros(&self) -> Self::Square {
        let d = self.shape_generic().0;
        OMatrix::zeros_generic(d, d)
    }

    #[inline(always)]
    fn square_shape(m: &Self::Square) -> (usize, usize) {
        m.shape()
    }

    #[inline(always)]
    fn set_square_column(m: &mut Self::Square, j: usize, x: &Self) {
        m.set_column(j, x);
    }

    #[inline(always)]
    fn square_row(m: &Self::Square, i: usize) -> Self {
        m.row(i).transpose()
    }

    #[inline(always)]
    fn square_mul(m: &Self::Square, x: &Self) -> Self {
        m * x
    }

    #[inline(always)]
    fn square_tr_mul(m: &Self::Square, x: &Self) -> Self {
        m.tr_mul(x)
    }

    fn solve_leading(a: &Self::Square, scale: f64, b: &Self, c: usize) -> Option<Self> {
        if c > b.nrows() || a.shape() != (b.nrows(), b.nrows()) {
            return None;
        }
        let mut m = a * scale;
        let mut x = b.clone();
        for k in 0..c {
            let piv = (k..c).max_by(|&i, &j| m[(i, k)].abs().total_cmp(&m[(j, k)].abs()))?;
            let pivot = m[(piv, k)].abs();
            if pivot == 0.0 || pivot.is_nan() {
                return None;
            }
            m.swap_rows(k, piv);
            x.swap_rows(k, piv);
            for i in (k + 1)..c {
                let f = m[(i, k)] / m[(k, k)];
                for j in k..c {
                    m[(i, j)] -= f * m[(k, j)];
                }
                x[i] -= f * x[k];
            }
        }
        for k in (0..c).rev() {
            let mut s = x[k];
            for j in (k + 1)..c {
                s -= m[(k, j)] * x[j];
            }
            x[k] = s / m[(k, k)];
        }
        for xi in x.iter_mut().skip(c) {
            *xi = 0.0;
        }
        Some(x)
    }
}

/// A second-order system `q'' = a(t, q, v)` with `v = q'`, on the state vector `V`
/// (`SVector<f64, N>` for a size fixed at compile time, `DVector<f64>` for one known at run
/// time).
pub trait SecondOrderSystem<V: StateVector> {
    /// The error the right-hand side can report (use [`Infallible`] if none).
    type Error: std::error::Error + 'static;

    /// The acceleration `a(t, q, v)`.
    fn acceleration(&self, t: f64, q: &V, v: &V) -> Result<V, Self::Error>;

    /// `Ok` if `q` lies in the domain of the chart the system is written in, else the
    /// [`GeomError::OutsideDomain`] that names the coordinate. The integrators check every
    /// accepted step and stop with [`IntegrateError::OutsideDomain`] at the time the solution
    /// leaves the domain, rather than return a point outside the chart. The default accepts
    /// every point.
    fn check_domain(&self, q: &V) -> Result<(), GeomError> {
        let _ = q;
        Ok(())
    }

    /// The system in Hamiltonian form, if it has one; the symplectic methods
    /// ([`Method::GaussLegendre`], [`Method::ConformalGaussLegendre`]) need it. `None` by default.
    fn hamiltonian(&self) -> Option<&dyn HamiltonianSystem<V, Error = Self::Error>> {
        None
    }
}

/// A second-order system from an infallible closure `(t, q, v) ↦ a`.
///
/// # Example
/// ```
/// use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, integrate};
/// use nalgebra::Vector1;
/// // The harmonic oscillator q'' = -q, q(0) = 1, v(0) = 0: q(t) = cos t.
/// let sys = FnSystem(|_t: f64, q: &Vector1<f64>, _v: &Vector1<f64>| -q);
/// let opts = IntegrateOptions::new(Method::dopri5(1e-10), 2.0);
/// let traj = integrate(&sys, &Vector1::new(1.0), &Vector1::new(0.0), &opts).unwrap();
/// assert!((traj.last().1[0] - 2.0f64.cos()).abs() < 1e-8);
/// ```
pub struct FnSystem<F>(pub F);

impl<F, V: StateVector> SecondOrderSystem<V> for FnSystem<F>
where
    F: Fn(f64, &V, &V) -> V,
{
    type Error = Infallible;
    #[inline]
    fn acceleration(&self, t: f64, q: &V, v: &V) -> Result<V, Infallible> {
        Ok((self.0)(t, q, v))
    }
}

/// A correction applied to the state after every step (e.g. projection onto a constraint
/// manifold and of the velocity onto its tangent space).
pub trait Projection<V: StateVector> {
    /// Corrects `(q, v)` in place.
    fn project(&self, q: &mut V, v: &mut V) -> Result<(), GeomError>;
}

/// A reference to a projection projects as it does (so `projected_by(&proj)` also takes a
/// `proj: &dyn Projection<V>`).
impl<V: StateVector, P: Projection<V> + ?Sized> Projection<V> for &P {
    #[inline]
    fn project(&self, q: &mut V, v: &mut V) -> Result<(), GeomError> {
        (**self).project(q, v)
    }
}

/// Holonomic constraints `Φ(q) = 0`, `Φ: Rᴺ → Rᶜ` with `1 ≤ c ≤ N`, as [`Method::Rattle`]
/// needs them: the value and the differential at a point, in buffers of the state's size
/// (object-safe; allocation-free for any `c` at a fixed size). [`crate::LevelSet`] implements it.
pub trait Holonomic<V: StateVector> {
    /// The number of constraints `c`.
    fn count(&self) -> usize;

    /// `Φ(q)` in the first `c` entries and `DΦ(q)` in the first `c` rows (the rest zero).
    fn jet(&self, q: &V) -> (V, V::Square);
}

/// Why an integration stopped early.
#[derive(Debug)]
pub enum IntegrateError<E> {
    /// The state or its acceleration became non-finite at time `t`.
    NonFinite {
        /// Time of the last finite state.
        t: f64,
    },
    /// The adaptive step size fell below the minimum at time `t`.
    StepSizeCollapsed {
        /// Time reached.
        t: f64,
        /// The step size that was rejected.
        h: f64,
    },
    /// More than the allowed number of steps were needed.
    TooManySteps {
        /// Time reached.
        t: f64,
        /// Steps taken.
        steps: usize,
    },
    /// The system's right-hand side failed at time `t`.
    System {
        /// Time of the failing evaluation.
        t: f64,
        /// The system's error.
        source: E,
    },
    /// The per-step projection failed at time `t`.
    Projection {
        /// Time of the failing projection.
        t: f64,
        /// The projection's error.
        source: GeomError,
    },
    /// The arguments were invalid (non-finite initial state, bad tolerances or horizon).
    InvalidArgument(String),
    /// The solution left the domain of its chart at time `t` (the last time it was inside, to
    /// round-off); integrate on an [`crate::atlas::Atlas`] to continue in another chart.
    OutsideDomain {
        /// Time at which the solution leaves the domain.
        t: f64,
        /// The domain error at the first point found outside.
        source: GeomError,
    },
    /// The implicit equations of a step from time `t` did not converge (the step is too large
    /// for the fixed-point iteration, or the solution is not finite).
    NotConverged {
        /// Start time of the step.
        t: f64,
        /// Most iterations allowed.
        iterations: usize,
        /// Size of the last update (or constraint residual).
        residual: f64,
    },
    /// Carrying the state to another chart of an atlas failed at time `t`.
    ChartSwitch {
        /// Time of the switch.
        t: f64,
        /// The transition's error.
        source: GeomError,
    },
    /// A vector of a run-time-sized state had the wrong length at time `t`: `what` (the
    /// initial velocity, the system's acceleration, the projection's output, …) has `found`
    /// components where the state has `expected`.
    DimensionMismatch {
        /// Time at which it was met.
        t: f64,
        /// The vector that has the wrong length.
        what: &'static str,
        /// The state's length.
        expected: usize,
        /// The vector's length.
        found: usize,
    },
}

impl<E: fmt::Display> fmt::Display for IntegrateError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IntegrateError::NonFinite { t } => write!(f, "state became non-finite at t = {t}"),
            IntegrateError::StepSizeCollapsed { t, h } => {
                write!(f, "step size collapsed to {h:.3e} at t = {t}")
            }
            IntegrateError::TooManySteps { t, steps } => {
                write!(f, "gave up after {steps} steps at t = {t}")
            }
            IntegrateError::System { t, source } => write!(f, "at t = {t}: {source}"),
            IntegrateError::Projection { t, source } => {
                write!(f, "projection failed at t = {t}: {source}")
            }
            IntegrateError::InvalidArgument(s) => write!(f, "invalid integration argument: {s}"),
            IntegrateError::OutsideDomain { t, source } => {
                write!(f, "the solution leaves its chart at t = {t}: {source}")
            }
            IntegrateError::NotConverged {
                t,
                iterations,
                residual,
            } => write!(
                f,
                "the implicit step from t = {t} did not converge in {iterations} iterations \
                 (last update {residual:.3e}): reduce the step"
            ),
            IntegrateError::ChartSwitch { t, source } => {
                write!(f, "chart switch failed at t = {t}: {source}")
            }
            IntegrateError::DimensionMismatch {
                t,
                what,
                expected,
                found,
            } => write!(
                f,
                "at t = {t}: {what} has {found} components, the state has {expected}"
            ),
        }
    }
}

impl<E: std::error::Error + 'static> std::error::Error for IntegrateError<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            IntegrateError::System { source, .. } => Some(source),
            IntegrateError::Projection { source, .. } => Some(source),
            IntegrateError::OutsideDomain { source, .. }
            | IntegrateError::ChartSwitch { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl<E> IntegrateError<E> {
    /// The time the integration reached when it stopped, if the error has one (all but
    /// [`IntegrateError::InvalidArgument`]).
    pub fn time(&self) -> Option<f64> {
        match self {
            IntegrateError::NonFinite { t }
            | IntegrateError::StepSizeCollapsed { t, .. }
            | IntegrateError::TooManySteps { t, .. }
            | IntegrateError::System { t, .. }
            | IntegrateError::Projection { t, .. }
            | IntegrateError::OutsideDomain { t, .. }
            | IntegrateError::NotConverged { t, .. }
            | IntegrateError::ChartSwitch { t, .. }
            | IntegrateError::DimensionMismatch { t, .. } => Some(*t),
            IntegrateError::InvalidArgument(_) => None,
        }
    }
}

/// An integration of a geometric system (a geodesic, a transport) as a [`GeomError`], so that
/// `?` works in closures that return `Result<_, GeomError>` (the `exp` and `log` of a Fréchet
/// mean, a shooting residual): the system's, projection's, chart's or transition's own error
/// where there is one (its time dropped), else [`GeomError::Integration`] with the message and
/// the time.
///
/// # Example
/// ```
/// use covariant_geom::{GeomError, connection::exp, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// fn end(v: f64) -> Result<Vector2<f64>, GeomError> {
///     Ok(exp(&SphereSpherical::unit(), &Vector2::new(1.0, 0.0), &Vector2::new(v, 0.0), 1e-10)?)
/// }
/// assert!(end(0.5).is_ok());
/// // heading for the pole θ = 0: the chart's domain error, converted
/// assert!(matches!(end(-2.0), Err(GeomError::OutsideDomain { .. })));
/// ```
impl From<IntegrateError<GeomError>> for GeomError {
    fn from(e: IntegrateError<GeomError>) -> GeomError {
        match e {
            IntegrateError::System { source, .. }
            | IntegrateError::Projection { source, .. }
            | IntegrateError::OutsideDomain { source, .. }
            | IntegrateError::ChartSwitch { source, .. } => source,
            other => GeomError::Integration {
                t: other.time(),
                reason: other.to_string(),
            },
        }
    }
}

/// Settings of the adaptive methods, Dormand-Prince 5(4) and 8(5,3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptive {
    /// Relative tolerance per component.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: f64,
    /// First trial step (`None`: chosen automatically).
    pub h0: Option<f64>,
    /// Largest step allowed.
    pub h_max: f64,
    /// Smallest step allowed before reporting [`IntegrateError::StepSizeCollapsed`].
    pub h_min: f64,
    /// Most steps (accepted and rejected) allowed.
    pub max_steps: usize,
}

impl Adaptive {
    /// Relative tolerance `rtol`, absolute tolerance `rtol * 1e-2`, no step limit but
    /// `h_min = 1e-14`, at most 10⁷ steps.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::integrate::{Adaptive, Method};
    /// let a = Adaptive::with_rtol(1e-8);
    /// assert_eq!((a.rtol, a.atol), (1e-8, 1e-10));
    /// assert_eq!(Method::dopri5(1e-8), Method::Dopri5(a));
    /// assert_eq!(Adaptive::default(), Adaptive::with_rtol(1e-9));
    /// ```
    pub fn with_rtol(rtol: f64) -> Adaptive {
        Adaptive {
            rtol,
            atol: rtol * 1e-2,
            h0: None,
            h_max: f64::INFINITY,
            h_min: 1e-14,
            max_steps: 10_000_000,
        }
    }
}

impl Default for Adaptive {
    /// [`Adaptive::with_rtol`] at `rtol = 1e-9`.
    fn default() -> Self {
        Adaptive::with_rtol(1e-9)
    }
}

/// An integration method.
///
/// Every variant carries named plain-data fields (or [`Adaptive`], which has a [`Default`]), so
/// that a tagged serialization (`{ "method": "gauss_legendre", "step": 0.01, "stages": 3 }`,
/// tag [`Method::name`]) can be derived for it where serde is available.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Classical RK4 with a fixed step (the last step is shortened to land on the horizon).
    Rk4 {
        /// The step size.
        step: f64,
    },
    /// Adaptive Dormand-Prince 5(4).
    Dopri5(Adaptive),
    /// Adaptive Dormand-Prince 8(5,3) ("DOP853", Hairer, Nørsett & Wanner, *Solving ODEs I*,
    /// §II.10): 12 stages of order 8 per step (11 new evaluations of the right-hand side and
    /// the FSAL one at the accepted end), with the combined fifth- and third-order error
    /// estimate of Hairer's code. Its dense output (a sampled grid, [`Step::interpolate`],
    /// event location) is the method's own continuous extension of order 7 (`contd8` of
    /// Hairer's `dop853.f`), accurate across its long steps: three more evaluations of the
    /// right-hand side for each step that is interpolated, none for the others.
    Dop853(Adaptive),
    /// Implicit Gauss-Legendre collocation with `stages` stages (order `2 · stages`; 1 to 3
    /// stages) and a fixed step, applied to the system's Hamiltonian form `(q, p)`
    /// ([`SecondOrderSystem::hamiltonian`]). It is symplectic for any Hamiltonian, separable or
    /// not, so the energy error stays bounded with no secular drift. A damping force is
    /// integrated as part of the vector field.
    GaussLegendre {
        /// The step size.
        step: f64,
        /// The number of stages.
        stages: usize,
    },
    /// RATTLE for a mechanical system under holonomic constraints `Φ(q) = 0`
    /// ([`IntegrateOptions::constrained_by`]), with a fixed step: the symmetric, symplectic,
    /// second-order method of Andersen and Leimkuhler-Skeel, in its form for non-separable
    /// `H(q, p)` (Leimkuhler & Reich, *Simulating Hamiltonian Dynamics*, §7.2.3). Each step
    /// puts `q` on `Φ = 0` and the velocity on its tangent space `DΦ(q) v = 0` by solving for the
    /// multipliers, to round-off, with no projection afterwards.
    Rattle {
        /// The step size.
        step: f64,
    },
    /// The conformally symplectic method for a damped Hamiltonian system (damping `−k p`,
    /// [`HamiltonianSystem::damping`]): the exact damping flow `p ↦ e^{−k h/2} p` around a
    /// Gauss-Legendre step of the undamped system (Strang), composed by the Yoshida triple jump
    /// to order 4 when `stages ≥ 2`. It maps the symplectic form to `e^{−k h}` times itself, as
    /// the exact flow does, and reproduces the decay `dE/dt = −k |v|²_g` at that order.
    ConformalGaussLegendre {
        /// The step size.
        step: f64,
        /// The number of Gauss-Legendre stages of the inner step.
        stages: usize,
    },
}

impl Method {
    /// RATTLE with a fixed step.
    pub fn rattle(step: f64) -> Method {
        Method::Rattle { step }
    }

    /// Classical RK4 with a fixed step.
    pub fn rk4(step: f64) -> Method {
        Method::Rk4 { step }
    }

    /// Three-stage (sixth-order) Gauss-Legendre with a fixed step.
    pub fn gauss_legendre(step: f64) -> Method {
        Method::GaussLegendre { step, stages: 3 }
    }

    /// The conformally symplectic method around three-stage Gauss-Legendre (order 4 overall).
    pub fn conformal_gauss_legendre(step: f64) -> Method {
        Method::ConformalGaussLegendre { step, stages: 3 }
    }

    /// A short name of the method's kind, as a tagged serialization would use it:
    /// `"rk4"`, `"dopri5"`, `"dop853"`, `"gauss_legendre"`, `"conformal_gauss_legendre"`,
    /// `"rattle"`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::integrate::Method;
    /// assert_eq!(Method::gauss_legendre(0.1), Method::GaussLegendre { step: 0.1, stages: 3 });
    /// assert_eq!(Method::gauss_legendre(0.1).name(), "gauss_legendre");
    /// assert_eq!(Method::rattle(0.01).name(), "rattle");
    /// assert_eq!(Method::conformal_gauss_legendre(0.1).name(), "conformal_gauss_legendre");
    /// assert_eq!(Method::rk4(0.1).name(), "rk4");
    /// assert_eq!(Method::dop853(1e-10).name(), "dop853");
    /// ```
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk4 { .. } => "rk4",
            Method::Dopri5(_) => "dopri5",
            Method::Dop853(_) => "dop853",
            Method::GaussLegendre { .. } => "gauss_legendre",
            Method::ConformalGaussLegendre { .. } => "conformal_gauss_legendre",
            Method::Rattle { .. } => "rattle",
        }
    }

    /// Dormand-Prince 5(4) with relative tolerance `rtol`, absolute tolerance `rtol * 1e-2`, and
    /// generous step limits.
    pub fn dopri5(rtol: f64) -> Method {
        Method::Dopri5(Adaptive::with_rtol(rtol))
    }

    /// DOP853 with relative tolerance `rtol`, absolute tolerance `rtol * 1e-2`, and generous
    /// step limits.
    pub fn dop853(rtol: f64) -> Method {
        Method::Dop853(Adaptive::with_rtol(rtol))
    }

    /// The adaptive explicit method that takes fewer evaluations at `rtol` on smooth
    /// problems: [`Method::dop853`] from `rtol ≤ 1e-7`, [`Method::dopri5`] above.
    ///
    /// Measured on geodesics over `t ∈ [0, 1]` (`exp`), evaluations of the right-hand side
    /// Dopri5 → DOP853: on a torus of revolution 43 → 38 at `rtol = 1e-6`, 67 → 38 at `1e-7`,
    /// 199 → 74 at `1e-10`, 481 → 122 at `1e-12`; on a great circle of the unit sphere 37 → 38
    /// at `1e-6`, 61 → 50 at `1e-8`, 127 → 74 at `1e-10`, 295 → 110 at `1e-12`, each at a
    /// comparable or smaller error. At loose tolerances Dopri5's cheaper steps win.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::integrate::Method;
    /// assert_eq!(Method::adaptive(1e-10), Method::dop853(1e-10));
    /// assert_eq!(Method::adaptive(1e-6), Method::dopri5(1e-6));
    /// ```
    pub fn adaptive(rtol: f64) -> Method {
        if rtol <= 1e-7 {
            Method::dop853(rtol)
        } else {
            Method::dopri5(rtol)
        }
    }
}

/// Counters of one integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps (adaptive method only).
    pub rejected: usize,
    /// Evaluations of the acceleration.
    pub evaluations: usize,
}

/// A sampled solution: times, positions, velocities and accelerations.
#[derive(Clone, Debug)]
pub struct Trajectory<V> {
    /// Sample times, increasing.
    pub t: Vec<f64>,
    /// Positions `q(tᵢ)`.
    pub q: Vec<V>,
    /// Velocities `q'(tᵢ)`.
    pub v: Vec<V>,
    /// Accelerations `q''(tᵢ)`.
    pub a: Vec<V>,
    /// The chart each sample is expressed in: an index into the atlas the integration ran on
    /// (always 0 for a single chart).
    pub chart: Vec<usize>,
    /// Counters.
    pub stats: Stats,
}

/// One sample of a trajectory: time, chart, position and velocity.
///
/// Compared with `approx`'s traits component-wise on `t`, `q` and `v` (samples in different
/// charts are never equal).
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, Sample, integrate};
/// use nalgebra::Vector1;
/// let sys = FnSystem(|_t: f64, q: &Vector1<f64>, _v: &Vector1<f64>| -q);
/// let opts = IntegrateOptions::new(Method::dopri5(1e-11), std::f64::consts::TAU);
/// let traj = integrate(&sys, &Vector1::new(1.0), &Vector1::new(0.0), &opts).unwrap();
/// // after one period the oscillator is back where it started
/// let start = Sample { t: std::f64::consts::TAU, ..traj.sample(0) };
/// assert_relative_eq!(traj.sample(traj.len() - 1), start, epsilon = 1e-8);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<V> {
    /// Time.
    pub t: f64,
    /// The chart `q` and `v` are expressed in.
    pub chart: usize,
    /// Position.
    pub q: V,
    /// Velocity.
    pub v: V,
}

impl<V: approx::AbsDiffEq<Epsilon = f64>> approx::AbsDiffEq for Sample<V> {
    type Epsilon = f64;
    fn default_epsilon() -> f64 {
        f64::EPSILON
    }
    fn abs_diff_eq(&self, other: &Self, epsilon: f64) -> bool {
        self.chart == other.chart
            && self.t.abs_diff_eq(&other.t, epsilon)
            && self.q.abs_diff_eq(&other.q, epsilon)
            && self.v.abs_diff_eq(&other.v, epsilon)
    }
}

impl<V: approx::RelativeEq<Epsilon = f64>> approx::RelativeEq for Sample<V> {
    fn default_max_relative() -> f64 {
        f64::EPSILON
    }
    fn relative_eq(&self, other: &Self, epsilon: f64, max_relative: f64) -> bool {
        self.chart == other.chart
            && self.t.relative_eq(&other.t, epsilon, max_relative)
            && self.q.relative_eq(&other.q, epsilon, max_relative)
            && self.v.relative_eq(&other.v, epsilon, max_relative)
    }
}

impl<V: approx::UlpsEq<Epsilon = f64>> approx::UlpsEq for Sample<V> {
    fn default_max_ulps() -> u32 {
        4
    }
    fn ulps_eq(&self, other: &Self, epsilon: f64, max_ulps: u32) -> bool {
        self.chart == other.chart
            && self.t.ulps_eq(&other.t, epsilon, max_ulps)
            && self.q.ulps_eq(&other.q, epsilon, max_ulps)
            && self.v.ulps_eq(&other.v, epsilon, max_ulps)
    }
}

impl<V> Default for Trajectory<V> {
    /// No samples.
    fn default() -> Self {
        Trajectory {
            t: Vec::new(),
            q: Vec::new(),
            v: Vec::new(),
            a: Vec::new(),
            chart: Vec::new(),
            stats: Stats::default(),
        }
    }
}

impl<V: StateVector> Trajectory<V> {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The last sample `(t, q, v)`.
    ///
    /// # Panics
    /// If the trajectory is empty (an integration always records its initial state).
    pub fn last(&self) -> (f64, V, V) {
        let i = self.t.len() - 1;
        (self.t[i], self.q[i].clone(), self.v[i].clone())
    }

    /// Sample `i` (time, chart, position, velocity).
    ///
    /// # Panics
    /// If `i >= self.len()`.
    pub fn sample(&self, i: usize) -> Sample<V> {
        Sample {
            t: self.t[i],
            chart: self.chart[i],
            q: self.q[i].clone(),
            v: self.v[i].clone(),
        }
    }

    /// Position and velocity at any `t` in the sampled range, by Hermite interpolation between
    /// neighbouring samples (quintic in position, its derivative in velocity). Outside the range the end
    /// samples are returned.
    ///
    /// # Panics
    /// If the trajectory is empty (an integration always records its initial state).
    pub fn at(&self, t: f64) -> (V, V) {
        let n = self.t.len();
        assert!(n > 0, "Trajectory::at on an empty trajectory");
        if t <= self.t[0] {
            return (self.q[0].clone(), self.v[0].clone());
        }
        if t >= self.t[n - 1] {
            return (self.q[n - 1].clone(), self.v[n - 1].clone());
        }
        let i = self.t.partition_point(|&s| s <= t) - 1;
        let h = self.t[i + 1] - self.t[i];
        hermite(
            (&self.q[i], &self.v[i], &self.a[i]),
            (&self.q[i + 1], &self.v[i + 1], &self.a[i + 1]),
            h,
            (t - self.t[i]) / h,
        )
    }
}

/// Hermite interpolation on one step of length `h` at fraction `s ∈ [0, 1]`: quintic position
/// from `(q, v, a)` at both ends, and its derivative for the velocity.
fn hermite<V: StateVector>(
    (q0, v0, a0): (&V, &V, &V),
    (q1, v1, a1): (&V, &V, &V),
    h: f64,
    s: f64,
) -> (V, V) {
    let s2 = s * s;
    let s3 = s2 * s;
    let s4 = s3 * s;
    let s5 = s4 * s;
    // quintic Hermite basis
    let h00 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h10 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h20 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5;
    let h01 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    let h11 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h21 = 0.5 * s3 - s4 + 0.5 * s5;
    let mut q = q0.clone();
    q.scale_by(h00);
    let q = combine(
        &q,
        1.0,
        [
            (h * h10, v0),
            (h * h * h20, a0),
            (h01, q1),
            (h * h11, v1),
            (h * h * h21, a1),
        ],
    );
    // velocity: the derivative of the quintic (one order more accurate than a cubic in v)
    let d00 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4;
    let d10 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
    let d20 = s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4;
    let d11 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
    let d21 = 1.5 * s2 - 4.0 * s3 + 2.5 * s4;
    let mut dq = q1.clone();
    for (d, x) in dq.components_mut().iter_mut().zip(q0.components()) {
        *d -= x;
    }
    dq.scale_by(-d00 / h);
    let v = combine(
        &dq,
        1.0,
        [(d10, v0), (h * d20, a0), (d11, v1), (h * d21, a1)],
    );
    (q, v)
}

/// Where and how to integrate: the method, the time span, the output grid and an optional
/// per-step projection. Build it with [`IntegrateOptions::new`] and the chained setters.
///
/// # Example
/// ```
/// use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, integrate};
/// use nalgebra::Vector1;
/// let sys = FnSystem(|_t: f64, q: &Vector1<f64>, _v: &Vector1<f64>| -q);
/// let opts = IntegrateOptions::new(Method::dopri5(1e-10), 2.0).starting_at(0.5).sampled_every(0.25);
/// let traj = integrate(&sys, &Vector1::new(1.0), &Vector1::new(0.0), &opts).unwrap();
/// assert_eq!(traj.len(), 7); // 0.5, 0.75, …, 2.0
/// assert!((traj.last().1[0] - 1.5f64.cos()).abs() < 1e-8);
/// ```
pub struct IntegrateOptions<'a, V> {
    /// The method.
    pub method: Method,
    /// Start time.
    pub t0: f64,
    /// End time, `t1 > t0`.
    pub t1: f64,
    /// `None`: record every step; `Some(dt)`: record on the grid `t0, t0 + dt, …` (and `t1`).
    /// Ignored by [`integrate_with`], which hands over steps, not samples.
    pub sample_dt: Option<f64>,
    /// Applied to the initial state and after every accepted step.
    pub projection: Option<&'a dyn Projection<V>>,
    /// The holonomic constraint `Φ(q) = 0` that [`Method::Rattle`] keeps.
    pub constraint: Option<&'a dyn Holonomic<V>>,
}

// by hand: a derive would ask `V: Copy`, and a `DVector` state's options are plain data too
impl<V> Clone for IntegrateOptions<'_, V> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<V> Copy for IntegrateOptions<'_, V> {}

impl<V> fmt::Debug for IntegrateOptions<'_, V> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("IntegrateOptions")
            .field("method", &self.method)
            .field("t0", &self.t0)
            .field("t1", &self.t1)
            .field("sample_dt", &self.sample_dt)
            .field("projection", &self.projection.is_some())
            .field("constraint", &self.constraint.is_some())
            .finish()
    }
}

impl<'a, V: StateVector> IntegrateOptions<'a, V> {
    /// Integrate with `method` from `t = 0` to `t1`, recording every step, with no projection.
    pub fn new(method: Method, t1: f64) -> Self {
        IntegrateOptions {
            method,
            t0: 0.0,
            t1,
            sample_dt: None,
            projection: None,
            constraint: None,
        }
    }

    /// The holonomic constraint for [`Method::Rattle`].
    pub fn constrained_by(mut self, constraint: &'a dyn Holonomic<V>) -> Self {
        self.constraint = Some(constraint);
        self
    }

    /// Starts at `t0` instead of 0.
    pub fn starting_at(mut self, t0: f64) -> Self {
        self.t0 = t0;
        self
    }

    /// Records samples on the grid `t0, t0 + dt, …` (and `t1`) by the steps' dense output
    /// ([`Step::interpolate`]).
    pub fn sampled_every(mut self, dt: f64) -> Self {
        self.sample_dt = Some(dt);
        self
    }

    /// Records samples as [`IntegrateOptions::sampled_every`] if `dt` is `Some`, else every step.
    pub fn sampling(mut self, dt: Option<f64>) -> Self {
        self.sample_dt = dt;
        self
    }

    /// Applies `projection` to the initial state and after every accepted step.
    pub fn projected_by(mut self, projection: &'a dyn Projection<V>) -> Self {
        self.projection = Some(projection);
        self
    }

    /// Applies `projection` if it is `Some`.
    pub fn projection(mut self, projection: Option<&'a dyn Projection<V>>) -> Self {
        self.projection = projection;
        self
    }
}

/// Integrates `q'' = a(t, q, v)` from `(opts.t0, q0, v0)` to `opts.t1 > opts.t0`.
///
/// With `opts.sample_dt = None` every step is recorded; with `Some(dt)` the output is on the
/// grid `t0, t0 + dt, …` (and `t1`), by the steps' dense output ([`Step::interpolate`]).
/// `opts.projection`, if given, is
/// applied to the initial state and after every accepted step (and to interpolated samples).
///
/// # Example
/// ```
/// use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, integrate};
/// use nalgebra::Vector1;
/// // The harmonic oscillator q'' = -q, q(0) = 1, v(0) = 0: q(t) = cos t.
/// let sys = FnSystem(|_t: f64, q: &Vector1<f64>, _v: &Vector1<f64>| -q);
/// let opts = IntegrateOptions::new(Method::dopri5(1e-10), 2.0);
/// let traj = integrate(&sys, &Vector1::new(1.0), &Vector1::new(0.0), &opts).unwrap();
/// assert!((traj.last().1[0] - 2.0f64.cos()).abs() < 1e-8);
/// ```
///
/// # Errors
/// [`IntegrateError`] with the time reached, for a non-finite state, a collapsed step size, too
/// many steps, a failing right-hand side or projection, or invalid arguments.
pub fn integrate<S, V: StateVector>(
    system: &S,
    q0: &V,
    v0: &V,
    opts: &IntegrateOptions<'_, V>,
) -> Result<Trajectory<V>, IntegrateError<S::Error>>
where
    S: SecondOrderSystem<V> + ?Sized,
{
    let mut sampler = Sampler::new(opts)?;
    let stats = integrate_with(system, q0, v0, opts, &mut |step| sampler.record(&step, 0))?;
    sampler.finish(stats)
}

/// Collects the samples of a [`Trajectory`] from accepted steps: every step, or a uniform grid
/// by the steps' dense output (projected if the integration projects). [`integrate`] is
/// [`integrate_with`] feeding one; a caller that restarts the integration (at the sample
/// instants of a sampled-data controller, say) feeds the steps of every restart to one sampler
/// made with the whole span, and gets the grid `t0, t0 + dt, …, t1` across the restarts.
///
/// # Example
/// ```
/// use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, Sampler, integrate_with};
/// use nalgebra::Vector1;
/// let sys = FnSystem(|_t: f64, q: &Vector1<f64>, _v: &Vector1<f64>| -q);
/// let whole = IntegrateOptions::new(Method::dopri5(1e-11), 1.0).sampled_every(0.1);
/// let mut sampler = Sampler::new::<()>(&whole).unwrap();
/// // two integrations, restarted at t = 0.35 (off the grid)
/// let (mut q, mut v) = (Vector1::new(1.0), Vector1::new(0.0));
/// for (a, b) in [(0.0, 0.35), (0.35, 1.0)] {
///     let opts = IntegrateOptions::new(Method::dopri5(1e-11), b).starting_at(a);
///     let mut end = (q, v);
///     integrate_with(&sys, &q, &v, &opts, &mut |s| {
///         sampler.record(&s, 0);
///         end = (*s.q1, *s.v1);
///     })
///     .unwrap();
///     (q, v) = end;
/// }
/// let traj = sampler.finish::<()>(Default::default()).unwrap();
/// assert_eq!(traj.len(), 11); // 0, 0.1, …, 1.0
/// assert!((traj.t[4] - 0.4).abs() < 1e-15 && (traj.q[4][0] - 0.4f64.cos()).abs() < 1e-8);
/// ```
pub struct Sampler<'a, V> {
    out: Trajectory<V>,
    t0: f64,
    t1: f64,
    sample_dt: Option<f64>,
    projection: Option<&'a dyn Projection<V>>,
    /// Index of the next grid point.
    k: usize,
    error: Option<(f64, GeomError)>,
}

impl<'a, V: StateVector> Sampler<'a, V> {
    /// A sampler for the span `opts.t0..opts.t1`, the grid `opts.sample_dt` (every step if
    /// `None`) and the projection `opts.projection` of interpolated samples.
    ///
    /// # Errors
    /// [`IntegrateError::InvalidArgument`] for a sample interval that is not positive and
    /// finite.
    pub fn new<E>(opts: &IntegrateOptions<'a, V>) -> Result<Self, IntegrateError<E>> {
        if let Some(dt) = opts.sample_dt
            && !(dt.is_finite() && dt > 0.0)
        {
            return Err(IntegrateError::InvalidArgument(format!(
                "sample interval must be positive, got {dt}"
            )));
        }
        Ok(Sampler {
            out: Trajectory::default(),
            t0: opts.t0,
            t1: opts.t1,
            sample_dt: opts.sample_dt,
            projection: opts.projection,
            k: 0,
            error: None,
        })
    }

    /// Records the samples that `step` (taken in chart `chart`) covers. Steps must come in
    /// time order, each starting where the last ended.
    pub fn record(&mut self, step: &Step<'_, V>, chart: usize) {
        if self.out.t.is_empty() {
            self.out.push(step.t0, step.q0, step.v0, step.a0, chart);
            self.k = 1;
        }
        let Some(dt) = self.sample_dt else {
            self.out.push(step.t1, step.q1, step.v1, step.a1, chart);
            return;
        };
        loop {
            let ts = self.t0 + dt * self.k as f64;
            if ts >= step.t1 - 1e-12 * dt {
                break;
            }
            let (mut q, mut v) = step.interpolate(ts);
            if let Some(p) = self.projection {
                // interpolants between projected steps leave the level set slightly
                if let Err(source) = p.project(&mut q, &mut v) {
                    self.error.get_or_insert((ts, source));
                }
            }
            // The acceleration at an interpolated sample is interpolated linearly; it is only
            // used by later Hermite look-ups through [`Trajectory::at`].
            let s = (ts - step.t0) / (step.t1 - step.t0);
            let mut a = step.a0.clone();
            a.scale_by(1.0 - s);
            a.add_scaled(s, step.a1);
            self.out.push(ts, &q, &v, &a, chart);
            self.k += 1;
        }
        let ts = self.t0 + dt * self.k as f64;
        let on_grid = (ts - step.t1).abs() <= 1e-12 * dt;
        if on_grid || step.t1 >= self.t1 {
            self.out.push(step.t1, step.q1, step.v1, step.a1, chart);
            if on_grid {
                self.k += 1;
            }
        }
    }

    /// The number of samples recorded so far.
    pub fn len(&self) -> usize {
        self.out.t.len()
    }

    /// Whether no sample is recorded yet.
    pub fn is_empty(&self) -> bool {
        self.out.t.is_empty()
    }

    /// The trajectory with the counters `stats`, or the first projection error met while
    /// sampling.
    ///
    /// # Errors
    /// [`IntegrateError::Projection`] with the time of the first sample the projection failed
    /// at.
    pub fn finish<E>(mut self, stats: Stats) -> Result<Trajectory<V>, IntegrateError<E>> {
        if let Some((t, source)) = self.error {
            return Err(IntegrateError::Projection { t, source });
        }
        self.out.stats = stats;
        Ok(self.out)
    }
}

impl<V: StateVector> Trajectory<V> {
    fn push(&mut self, t: f64, q: &V, v: &V, a: &V, chart: usize) {
        self.t.push(t);
        self.q.push(q.clone());
        self.v.push(v.clone());
        self.a.push(a.clone());
        self.chart.push(chart);
    }
}

/// One accepted step, as passed to the observer of [`integrate_with`].
pub struct Step<'a, V> {
    /// Start time.
    pub t0: f64,
    /// State and acceleration at the start.
    pub q0: &'a V,
    /// Velocity at the start.
    pub v0: &'a V,
    /// Acceleration at the start.
    pub a0: &'a V,
    /// End time.
    pub t1: f64,
    /// Position at the end (after projection).
    pub q1: &'a V,
    /// Velocity at the end (after projection).
    pub v1: &'a V,
    /// Acceleration at the end.
    pub a1: &'a V,
    /// The method's own interpolant of the step, where it has one (DOP853).
    dense: Option<&'a dyn DenseOutput<V>>,
}

impl<V: fmt::Debug> fmt::Debug for Step<'_, V> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Step")
            .field("t0", &self.t0)
            .field("q0", self.q0)
            .field("v0", self.v0)
            .field("a0", self.a0)
            .field("t1", &self.t1)
            .field("q1", self.q1)
            .field("v1", self.v1)
            .field("a1", self.a1)
            .field("dense", &self.dense.is_some())
            .finish()
    }
}

// by hand: a derive would ask `V: Copy`; a step only holds references
impl<V> Clone for Step<'_, V> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<V> Copy for Step<'_, V> {}

impl<V: StateVector> Step<'_, V> {
    /// Position and velocity at `t ∈ [t0, t1]`: the step's dense output.
    ///
    /// For [`Method::Dop853`] it is the method's own continuous extension of order 7 (Hairer's
    /// `contd8` of `dop853.f`; Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.6 and II.10),
    /// for position and velocity alike: three more evaluations of the right-hand side, made the
    /// first time the step is interpolated (a step nobody interpolates costs none). For the
    /// other methods it is the Hermite interpolant of the step's ends, quintic in position
    /// from `q, q′, q″` at both ends, its derivative in velocity.
    ///
    /// If an extra evaluation fails (an error of the system, a non-finite value), the Hermite
    /// interpolant is returned for this call and the integration ends with that error as soon
    /// as the observer returns.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, integrate_with};
    /// use nalgebra::Vector1;
    /// // q'' = −q from (1, 0): DOP853 steps far past t = 0.5 at this tolerance, and its dense
    /// // output there is as accurate as its steps.
    /// let sys = FnSystem(|_t: f64, q: &Vector1<f64>, _v: &Vector1<f64>| -q);
    /// let mut mid = None;
    /// integrate_with(&sys, &Vector1::new(1.0), &Vector1::new(0.0),
    ///     &IntegrateOptions::new(Method::dop853(1e-12), 3.0), &mut |step| {
    ///         if step.t0 <= 0.5 && 0.5 <= step.t1 { mid = Some(step.interpolate(0.5)); }
    ///     }).unwrap();
    /// let (q, v) = mid.unwrap();
    /// assert!((q[0] - 0.5f64.cos()).abs() < 1e-11 && (v[0] + 0.5f64.sin()).abs() < 1e-11);
    /// ```
    pub fn interpolate(&self, t: f64) -> (V, V) {
        let h = self.t1 - self.t0;
        let s = (t - self.t0) / h;
        if let Some(out) = self.dense.and_then(|d| d.at(self, s)) {
            return out;
        }
        hermite(
            (self.q0, self.v0, self.a0),
            (self.q1, self.v1, self.a1),
            h,
            s,
        )
    }
}

/// A method's own interpolant of one step, built on first use.
trait DenseOutput<V> {
    /// `(q, v)` at the fraction `s` of `step`, or `None` if building the interpolant failed
    /// (the integration then reports the error when the observer returns).
    fn at(&self, step: &Step<'_, V>, s: f64) -> Option<(V, V)>;
}

/// The continuous extension ([`Extension`]) of an accepted step of [`explicit_adaptive`],
/// evaluated lazily: its stages borrowed from the stepper, the extra stages and the
/// coefficients `r₀ … r₇` (for `q` and for `v`) computed on the first interpolation, into a
/// cache the stepper keeps across steps.
struct LazyDense<'a, S: SecondOrderSystem<V> + ?Sized, V: StateVector, const ST: usize> {
    system: &'a S,
    extension: &'a Extension<ST>,
    /// Start and length of the step, as the stages were evaluated.
    t: f64,
    h: f64,
    /// The stage velocities and accelerations.
    kq: &'a [V; ST],
    kv: &'a [V; ST],
    cache: &'a DenseCache<V, S::Error>,
}

/// What [`LazyDense`] builds for one step.
struct DenseCache<V, E> {
    /// `r₀ … r₇` for position and velocity, `None` if an extra stage failed.
    coefficients: OnceCell<Option<[[V; 8]; 2]>>,
    /// Evaluations made, for [`Stats::evaluations`].
    evaluations: Cell<usize>,
    /// The first failure of an extra stage.
    error: RefCell<Option<IntegrateError<E>>>,
}

impl<S: SecondOrderSystem<V> + ?Sized, V: StateVector, const ST: usize> LazyDense<'_, S, V, ST> {
    /// The extra stages and the coefficients of the interpolant, or `None` (the error kept).
    fn build(&self, step: &Step<'_, V>) -> Option<[[V; 8]; 2]> {
        let (x, h) = (self.extension, self.h);
        let zero = step.q0.zeros_like();
        // the extra stages' velocities (the derivative of q) and accelerations
        let mut eq: [V; 3] = std::array::from_fn(|_| zero.clone());
        let mut ev: [V; 3] = std::array::from_fn(|_| zero.clone());
        for e in 0..3 {
            let mut qe = step.q0.clone();
            let mut ve = step.v0.clone();
            for j in 0..ST {
                let c = x.a[e][j];
                if c != 0.0 {
                    qe.add_scaled(h * c, &self.kq[j]);
                    ve.add_scaled(h * c, &self.kv[j]);
                }
            }
            qe.add_scaled(h * x.a_end[e], step.v1);
            ve.add_scaled(h * x.a_end[e], step.a1);
            for m in 0..e {
                qe.add_scaled(h * x.a_extra[e][m], &eq[m]);
                ve.add_scaled(h * x.a_extra[e][m], &ev[m]);
            }
            let te = self.t + x.c[e] * h;
            let evaluations = &self.cache.evaluations;
            evaluations.set(evaluations.get() + 1);
            let failure = match self.system.acceleration(te, &qe, &ve) {
                Ok(a) if a.dim() != qe.dim() => Some(IntegrateError::DimensionMismatch {
                    t: te,
                    what: "the system's acceleration",
                    expected: qe.dim(),
                    found: a.dim(),
                }),
                Ok(a) if !finite(&a) => Some(IntegrateError::NonFinite { t: te }),
                Ok(a) => {
                    ev[e] = a;
                    None
                }
                Err(source) => Some(IntegrateError::System { t: te, source }),
            };
            if let Some(failure) = failure {
                self.cache.error.borrow_mut().get_or_insert(failure);
                return None;
            }
            eq[e] = ve;
        }
        // r₀ … r₇ of one component block: `y`, its stage derivatives `k`, its end `y1` and
        // end derivative `k_end`, the extra stages `kx`
        let block = |y0: &V, k: &[V; ST], y1: &V, k_end: &V, kx: &[V; 3]| -> [V; 8] {
            let mut r: [V; 8] = std::array::from_fn(|_| zero.clone());
            r[0].clone_from(y0);
            r[1].clone_from(y1);
            r[1].add_scaled(-1.0, y0);
            r[2].clone_from(&k[0]);
            r[2].scale_by(h);
            r[2].add_scaled(-1.0, &r[1].clone());
            let (r1, r2) = (r[1].clone(), r[2].clone());
            r[3].clone_from(&r1);
            r[3].add_scaled(-h, k_end);
            r[3].add_scaled(-1.0, &r2);
            for row in 0..4 {
                let out = &mut r[4 + row];
                for (c, kj) in x.d[row].iter().zip(k) {
                    if *c != 0.0 {
                        out.add_scaled(h * c, kj);
                    }
                }
                out.add_scaled(h * x.d_end[row], k_end);
                for (m, kxm) in kx.iter().enumerate() {
                    out.add_scaled(h * x.d_extra[row][m], kxm);
                }
            }
            r
        };
        Some([
            block(step.q0, self.kq, step.q1, step.v1, &eq),
            block(step.v0, self.kv, step.v1, step.a1, &ev),
        ])
    }
}

impl<S: SecondOrderSystem<V> + ?Sized, V: StateVector, const ST: usize> DenseOutput<V>
    for LazyDense<'_, S, V, ST>
{
    fn at(&self, step: &Step<'_, V>, s: f64) -> Option<(V, V)> {
        let r = self
            .cache
            .coefficients
            .get_or_init(|| self.build(step))
            .as_ref()?;
        let s1 = 1.0 - s;
        // r₀ + s (r₁ + s₁ (r₂ + s (r₃ + s₁ (r₄ + s (r₅ + s₁ (r₆ + s r₇)))))), inside out
        let horner = |r: &[V; 8]| {
            let mut y = r[7].clone();
            for (i, ri) in r[..7].iter().enumerate().rev() {
                y.scale_by(if i % 2 == 0 { s } else { s1 });
                y.add_scaled(1.0, ri);
            }
            y
        };
        Some((horner(&r[0]), horner(&r[1])))
    }
}

// The vector arithmetic of the steppers lives in these few helpers, so that the methods read as
// their Butcher tableaux and a run-time-sized state can later be served by the same code.

/// `y + h Σᵢ cᵢ kᵢ`: every stage and every update of an explicit Runge-Kutta method.
#[inline(always)]
fn combine<V: StateVector, const K: usize>(y: &V, h: f64, terms: [(f64, &V); K]) -> V {
    let mut out = y.clone();
    for (c, k) in terms {
        out.add_scaled(h * c, k);
    }
    out
}

/// One classical RK4 step of the first-order equation `w' = f(t, w)` from `(t, w)` over `h`
/// (parallel transport along a given curve uses it).
pub(crate) fn rk4_first_order_step<E, F, V: StateVector>(
    f: &mut F,
    t: f64,
    w: &V,
    h: f64,
) -> Result<V, E>
where
    F: FnMut(f64, &V) -> Result<V, E>,
{
    let k1 = f(t, w)?;
    let k2 = f(t + 0.5 * h, &combine(w, h, [(0.5, &k1)]))?;
    let k3 = f(t + 0.5 * h, &combine(w, h, [(0.5, &k2)]))?;
    let k4 = f(t + h, &combine(w, h, [(1.0, &k3)]))?;
    let sixth = 1.0 / 6.0;
    Ok(combine(
        w,
        h,
        [
            (sixth, &k1),
            (2.0 * sixth, &k2),
            (2.0 * sixth, &k3),
            (sixth, &k4),
        ],
    ))
}

/// Whether every component is finite.
#[inline(always)]
fn finite<V: StateVector>(x: &V) -> bool {
    x.all_finite()
}

/// `maxᵢ |xᵢ − yᵢ|`.
#[inline(always)]
fn max_abs_diff<V: StateVector>(x: &V, y: &V) -> f64 {
    x.components()
        .iter()
        .zip(y.components())
        .fold(0.0, |m, (a, b)| m.max((a - b).abs()))
}

/// `Ok` if a vector of `found` components has the state's length `expected`, else the typed
/// error naming it `what`.
#[inline(always)]
fn check_len<E>(
    t: f64,
    what: &'static str,
    found: usize,
    expected: usize,
) -> Result<(), IntegrateError<E>> {
    if found == expected {
        Ok(())
    } else {
        Err(IntegrateError::DimensionMismatch {
            t,
            what,
            expected,
            found,
        })
    }
}

/// The sum of squares `Σᵢ (eᵢ / (atol + rtol max(|yᵢ|, |ŷᵢ|)))²` of an error estimate `e`
/// scaled by the states `y`, `ŷ` at both ends of a step.
#[inline(always)]
fn scaled_sq<V: StateVector>(e: &V, y: &V, yn: &V, rtol: f64, atol: f64) -> f64 {
    let mut s = 0.0;
    for ((e, y), yn) in e
        .components()
        .iter()
        .zip(y.components())
        .zip(yn.components())
    {
        s += (e / (atol + rtol * y.abs().max(yn.abs()))).powi(2);
    }
    s
}

/// Integrates like [`integrate`] but hands every accepted step to `observer` instead of
/// recording samples; allocation-free. `opts.sample_dt` is ignored.
///
/// # Example
/// ```
/// use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, integrate_with};
/// use nalgebra::Vector1;
/// let sys = FnSystem(|_t: f64, q: &Vector1<f64>, _v: &Vector1<f64>| -q);
/// let mut end = 0.0;
/// let opts = IntegrateOptions::new(Method::Rk4 { step: 0.01 }, 1.0);
/// let stats = integrate_with(&sys, &Vector1::new(1.0), &Vector1::new(0.0), &opts, &mut |s| end = s.q1[0]).unwrap();
/// assert_eq!(stats.accepted, 100);
/// assert!((end - 1.0f64.cos()).abs() < 1e-9);
/// ```
///
/// # Errors
/// As [`integrate`].
pub fn integrate_with<S, V: StateVector>(
    system: &S,
    q0: &V,
    v0: &V,
    opts: &IntegrateOptions<'_, V>,
    observer: &mut dyn FnMut(Step<'_, V>),
) -> Result<Stats, IntegrateError<S::Error>>
where
    S: SecondOrderSystem<V> + ?Sized,
{
    drive(system, q0, v0, opts, false, &mut |step| {
        observer(step);
        ControlFlow::Continue(())
    })
    .map(|(stats, _)| stats)
}

/// Where an event function changed sign during an integration: see [`integrate_until`].
#[derive(Clone, Debug, PartialEq)]
pub struct Crossing<V> {
    /// The located time: the first `t` at which the event function is `≤ 0`, to within
    /// `1e-12 (1 + |t|)` on the step's dense output.
    pub t: f64,
    /// Position at `t` (interpolated).
    pub q: V,
    /// Velocity at `t` (interpolated).
    pub v: V,
    /// The event function at `t` (`≤ 0`, and `0` up to the location tolerance).
    pub value: f64,
}

/// [`integrate_with`] until the event function `g(t, q, v)` falls from positive to `≤ 0`: each
/// accepted step is handed to `observer` (the step that contains the event too, in full), then
/// `g` is evaluated at the step's end; when it is no longer positive while it was positive at
/// the step's start, the crossing is located by the Illinois variant of regula falsi on the
/// step's dense output ([`Step::interpolate`]: DOP853's own, else quintic Hermite), so to the
/// integrator's own accuracy, and the integration stops there. `g ≤ 0` at the start arms nothing until `g` has
/// become positive (a motion that starts on the switching surface and leaves it).
///
/// Only sign changes visible at step ends are found: an event function that dips below zero and
/// comes back within one step is missed, as in every step-end event detector; the adaptive
/// step of [`Method::Dopri5`] keeps steps short where the motion changes fast.
///
/// # Example
/// ```
/// use covariant_geom::integrate::{FnSystem, IntegrateOptions, Method, integrate_until};
/// use nalgebra::Vector1;
/// // free fall from 1 m: the ground q = 0 is reached at t = √(2/g)
/// let g = 9.81;
/// let sys = FnSystem(move |_t: f64, _q: &Vector1<f64>, _v: &Vector1<f64>| Vector1::new(-g));
/// let opts = IntegrateOptions::new(Method::dopri5(1e-10), 5.0);
/// let (_, hit) = integrate_until(&sys, &Vector1::new(1.0), &Vector1::new(0.0), &opts,
///     &mut |_t, q, _v| Ok(q[0]), &mut |_step| {}).unwrap();
/// let hit = hit.unwrap();
/// assert!((hit.t - (2.0 / g).sqrt()).abs() < 1e-10);
/// assert!((hit.v[0] + (2.0 * g).sqrt()).abs() < 1e-9);
/// ```
///
/// # Errors
/// As [`integrate`]; an error of `g` is an [`IntegrateError::System`] at the time it was
/// evaluated.
#[allow(clippy::type_complexity)]
pub fn integrate_until<S, V: StateVector>(
    system: &S,
    q0: &V,
    v0: &V,
    opts: &IntegrateOptions<'_, V>,
    event: &mut dyn FnMut(f64, &V, &V) -> Result<f64, S::Error>,
    observer: &mut dyn FnMut(Step<'_, V>),
) -> Result<(Stats, Option<Crossing<V>>), IntegrateError<S::Error>>
where
    S: SecondOrderSystem<V> + ?Sized,
{
    let mut prev =
        event(opts.t0, q0, v0).map_err(|source| IntegrateError::System { t: opts.t0, source })?;
    let mut outcome: Result<Option<Crossing<V>>, IntegrateError<S::Error>> = Ok(None);
    let (stats, _) = drive(system, q0, v0, opts, false, &mut |step| {
        observer(step);
        let g1 = match event(step.t1, step.q1, step.v1) {
            Ok(g) => g,
            Err(source) => {
                outcome = Err(IntegrateError::System { t: step.t1, source });
                return ControlFlow::Break(());
            }
        };
        if prev > 0.0 && (g1 <= 0.0 || g1.is_nan()) {
            outcome = locate(&step, prev, g1, event).map(Some);
            return ControlFlow::Break(());
        }
        prev = g1;
        ControlFlow::Continue(())
    })?;
    outcome.map(|c| (stats, c))
}

/// The Illinois iteration on a step whose event function goes from `ga > 0` at `t0` to
/// `gb ≤ 0` at `t1`; keeps the bracket's non-positive end.
fn locate<V: StateVector, E>(
    step: &Step<'_, V>,
    mut ga: f64,
    mut gb: f64,
    event: &mut dyn FnMut(f64, &V, &V) -> Result<f64, E>,
) -> Result<Crossing<V>, IntegrateError<E>> {
    let (mut a, mut b) = (step.t0, step.t1);
    let (mut qb, mut vb) = (step.q1.clone(), step.v1.clone());
    let mut side = 0i8;
    for _ in 0..200 {
        if b - a <= 1e-12 * (1.0 + b.abs()) {
            break;
        }
        // regula falsi, falling back to bisection where the secant leaves the bracket (a NaN
        // end value)
        let mut t = b - gb * (b - a) / (gb - ga);
        if !(t > a && t < b) {
            t = 0.5 * (a + b);
        }
        let (q, v) = step.interpolate(t);
        let g = event(t, &q, &v).map_err(|source| IntegrateError::System { t, source })?;
        if g > 0.0 {
            a = t;
            ga = g;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            b = t;
            gb = g;
            qb = q;
            vb = v;
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
    }
    Ok(Crossing {
        t: b,
        q: qb,
        v: vb,
        value: gb,
    })
}

/// The one integration loop behind [`integrate_with`] and the atlas integrators: validates the
/// arguments, runs the method and hands each accepted step to `observer`, which may stop the
/// integration early (`ControlFlow::Break`). Returns the counters and whether it was stopped.
///
/// With `retry_outside`, an adaptive step that ends outside the chart's domain is rejected and
/// retried with a smaller step (an atlas will switch charts before the boundary); otherwise it
/// ends the integration with [`IntegrateError::OutsideDomain`].
pub(crate) fn drive<S, V: StateVector>(
    system: &S,
    q0: &V,
    v0: &V,
    opts: &IntegrateOptions<'_, V>,
    retry_outside: bool,
    observer: &mut dyn FnMut(Step<'_, V>) -> ControlFlow<()>,
) -> Result<(Stats, bool), IntegrateError<S::Error>>
where
    S: SecondOrderSystem<V> + ?Sized,
{
    let (t0, t1) = (opts.t0, opts.t1);
    if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
        return Err(IntegrateError::InvalidArgument(format!(
            "horizon [{t0}, {t1}] must be finite with t1 > t0"
        )));
    }
    let n = q0.dim();
    check_len(t0, "the initial velocity", v0.dim(), n)?;
    if !(finite(q0) && finite(v0)) {
        return Err(IntegrateError::InvalidArgument(
            "initial state is not finite".into(),
        ));
    }
    let mut core = Core {
        system,
        projection: opts.projection,
        observer,
        stats: Stats::default(),
        stopped: false,
        retry_outside,
        n,
    };
    let mut q = q0.clone();
    let mut v = v0.clone();
    if let Some(p) = core.projection {
        p.project(&mut q, &mut v)
            .map_err(|source| IntegrateError::Projection { t: t0, source })?;
        core.check_projected(t0, &q, &v)?;
    }
    system
        .check_domain(&q)
        .map_err(|source| IntegrateError::OutsideDomain { t: t0, source })?;
    let a = core.eval(t0, &q, &v)?;
    if !finite(&a) {
        return Err(IntegrateError::NonFinite { t: t0 });
    }
    let start = State { t: t0, q, v, a };
    match opts.method {
        Method::Rk4 { step } => rk4(&mut core, step, start, t1)?,
        Method::Dopri5(ref adaptive) => dopri5(&mut core, adaptive, start, t1)?,
        Method::Dop853(ref adaptive) => dop853(&mut core, adaptive, start, t1)?,
        Method::GaussLegendre { step, stages } => {
            gauss_legendre(&mut core, step, stages, false, start, t1)?
        }
        Method::ConformalGaussLegendre { step, stages } => {
            gauss_legendre(&mut core, step, stages, true, start, t1)?
        }
        Method::Rattle { step } => rattle(&mut core, step, opts.constraint, start, t1)?,
    }
    Ok((core.stats, core.stopped))
}

/// A state with its acceleration, at one time.
#[derive(Clone, Debug)]
struct State<V> {
    t: f64,
    q: V,
    v: V,
    a: V,
}

/// What every method shares: the counted, error-mapped right-hand side and the acceptance of a
/// step (projection, finiteness, the chart's domain, the observer).
struct Core<'a, S: ?Sized, V> {
    system: &'a S,
    projection: Option<&'a dyn Projection<V>>,
    observer: &'a mut dyn FnMut(Step<'_, V>) -> ControlFlow<()>,
    stats: Stats,
    stopped: bool,
    retry_outside: bool,
    /// The state's length.
    n: usize,
}

/// The outcome of [`Core::accept`].
enum Accepted<V> {
    /// The step is taken; the state at its end.
    Next(State<V>),
    /// The observer stopped the integration.
    Stopped,
    /// The step ended outside the chart's domain and should be retried with a smaller one.
    Retry,
}

impl<S: SecondOrderSystem<V> + ?Sized, V: StateVector> Core<'_, S, V> {
    #[inline]
    fn eval(&mut self, t: f64, q: &V, v: &V) -> Result<V, IntegrateError<S::Error>> {
        self.stats.evaluations += 1;
        let a = self
            .system
            .acceleration(t, q, v)
            .map_err(|source| IntegrateError::System { t, source })?;
        // against `q`'s length, a constant for a fixed size (the check then compiles away)
        check_len(t, "the system's acceleration", a.dim(), q.dim())?;
        Ok(a)
    }

    /// `Ok` if the projection kept the state's length.
    #[inline]
    fn check_projected(&self, t: f64, q: &V, v: &V) -> Result<(), IntegrateError<S::Error>> {
        check_len(t, "the projected position", q.dim(), self.n)?;
        check_len(t, "the projected velocity", v.dim(), self.n)
    }

    /// Accepts the step from `from` to `(tn, qn, vn)`; `an` is the acceleration at the end if the
    /// method has it (it is re-evaluated after a projection). `adaptive`: the method can retry
    /// the step with a smaller one. `dense`: the method's own dense output of the step.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn accept(
        &mut self,
        from: &State<V>,
        tn: f64,
        mut qn: V,
        mut vn: V,
        an: Option<V>,
        adaptive: bool,
        dense: Option<&dyn DenseOutput<V>>,
    ) -> Result<Accepted<V>, IntegrateError<S::Error>> {
        let mut an = an;
        if let Some(p) = self.projection {
            p.project(&mut qn, &mut vn)
                .map_err(|source| IntegrateError::Projection { t: tn, source })?;
            self.check_projected(tn, &qn, &vn)?;
            an = None;
        }
        if !(finite(&qn) && finite(&vn)) {
            return Err(IntegrateError::NonFinite { t: from.t });
        }
        if let Err(source) = self.system.check_domain(&qn) {
            if adaptive && self.retry_outside {
                return Ok(Accepted::Retry);
            }
            return Err(self.left_domain(from, tn, &qn, &vn, source));
        }
        let an = match an {
            Some(a) => a,
            None => self.eval(tn, &qn, &vn)?,
        };
        if !finite(&an) {
            return Err(IntegrateError::NonFinite { t: from.t });
        }
        self.stats.accepted += 1;
        let flow = (self.observer)(Step {
            t0: from.t,
            q0: &from.q,
            v0: &from.v,
            a0: &from.a,
            t1: tn,
            q1: &qn,
            v1: &vn,
            a1: &an,
            dense,
        });
        if flow.is_break() {
            self.stopped = true;
            return Ok(Accepted::Stopped);
        }
        Ok(Accepted::Next(State {
            t: tn,
            q: qn,
            v: vn,
            a: an,
        }))
    }

    /// The error of a step that ended outside the chart's domain, at the time the step's
    /// interpolant leaves it (by bisection, to round-off in `t`).
    #[cold]
    fn left_domain(
        &mut self,
        from: &State<V>,
        tn: f64,
        qn: &V,
        vn: &V,
        mut source: GeomError,
    ) -> IntegrateError<S::Error> {
        // the acceleration at the end, outside the domain, may not exist: then the start's
        // stands in for it, which still locates the exit to the accuracy of the step
        let a1 = match self.system.acceleration(tn, qn, vn) {
            Ok(a) if a.dim() == self.n && finite(&a) => a,
            _ => from.a.clone(),
        };
        let step = Step {
            t0: from.t,
            q0: &from.q,
            v0: &from.v,
            a0: &from.a,
            t1: tn,
            q1: qn,
            v1: vn,
            a1: &a1,
            dense: None,
        };
        let (mut lo, mut hi) = (from.t, tn);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            match self.system.check_domain(&step.interpolate(mid).0) {
                Ok(()) => lo = mid,
                Err(e) => {
                    hi = mid;
                    source = e;
                }
            }
        }
        IntegrateError::OutsideDomain { t: lo, source }
    }
}

/// The end times of the fixed steps of size `step` from `t0` to `t1`, the last one shortened
/// to land on `t1`; an error names `method` if the step is not positive.
fn fixed_steps<E>(
    method: &str,
    step: f64,
    t0: f64,
    t1: f64,
) -> Result<impl Iterator<Item = f64>, IntegrateError<E>> {
    if !(step.is_finite() && step > 0.0) {
        return Err(IntegrateError::InvalidArgument(format!(
            "{method} step must be positive, got {step}"
        )));
    }
    let n = ((t1 - t0) / step).ceil().max(1.0) as usize;
    Ok((1..=n).map(move |k| if k == n { t1 } else { t0 + step * k as f64 }))
}

/// Classical RK4 with a fixed step, the last one shortened to land on `t1`.
fn rk4<S: SecondOrderSystem<V> + ?Sized, V: StateVector>(
    core: &mut Core<'_, S, V>,
    step: f64,
    start: State<V>,
    t1: f64,
) -> Result<(), IntegrateError<S::Error>> {
    let grid = fixed_steps("RK4", step, start.t, t1)?;
    let mut s = start;
    for tn in grid {
        let State {
            t,
            ref q,
            ref v,
            ref a,
        } = s;
        let h = tn - t;
        let (k1q, k1v) = (v, a);
        let (q2, v2) = (combine(q, h, [(0.5, k1q)]), combine(v, h, [(0.5, k1v)]));
        let k2v = core.eval(t + 0.5 * h, &q2, &v2)?;
        let k2q = v2;
        let (q3, v3) = (combine(q, h, [(0.5, &k2q)]), combine(v, h, [(0.5, &k2v)]));
        let k3v = core.eval(t + 0.5 * h, &q3, &v3)?;
        let k3q = v3;
        let (q4, v4) = (combine(q, h, [(1.0, &k3q)]), combine(v, h, [(1.0, &k3v)]));
        let k4v = core.eval(t + h, &q4, &v4)?;
        let k4q = v4;
        let w = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];
        let qn = combine(
            q,
            h,
            [(w[0], k1q), (w[1], &k2q), (w[2], &k3q), (w[3], &k4q)],
        );
        let vn = combine(
            v,
            h,
            [(w[0], k1v), (w[1], &k2v), (w[2], &k3v), (w[3], &k4v)],
        );
        match core.accept(&s, tn, qn, vn, None, false, None)? {
            Accepted::Next(next) => s = next,
            Accepted::Stopped | Accepted::Retry => return Ok(()),
        }
    }
    Ok(())
}

/// An explicit embedded Runge-Kutta pair of `S` stages, as its Butcher tableau: the data that
/// [`explicit_adaptive`] steps with. Stage `i` is `kᵢ = f(t + cᵢ h, y + h Σⱼ aᵢⱼ kⱼ)`, the
/// solution `y₁ = y + h Σ bᵢ kᵢ`, and the error estimate `h (Σ eᵢ kᵢ + e_end f(t + h, y₁))`
/// (the last term is the first stage of the next step, FSAL).
struct Pair<const S: usize> {
    /// The nodes `cᵢ`.
    c: [f64; S],
    /// The coefficients `aᵢⱼ`, strictly lower triangular (zeros are skipped).
    a: [[f64; S]; S],
    /// The weights `bᵢ` of the solution carried on.
    b: [f64; S],
    /// The error weights `eᵢ` of the stages.
    e: [f64; S],
    /// The error weight of `f(t + h, y₁)`; when it is 0 that evaluation waits until the step is
    /// accepted (a rejected step then costs one evaluation less).
    e_end: f64,
    /// A second error estimate of lower order (DOP853's third-order one), combined with the
    /// first as `err₅² / sqrt(err₅² + 0.01 err₃²)` (Hairer, Nørsett & Wanner, II.10).
    e_low: Option<[f64; S]>,
    /// The step-size controller's `1 / (q + 1)`, `q` the order of the error estimate.
    exponent: f64,
    /// `Some(p)`: choose the first step as Hairer's `hinit` does for a method of order `p`
    /// (one more evaluation, an explicit Euler step, to estimate the second derivative);
    /// `None`: from the first derivative alone (`0.01 |y| / |y'|` in the scaled norm).
    initial_step_order: Option<i32>,
    /// The pair's own dense output, if it has one ([`Step::interpolate`] uses it); `None`: the
    /// quintic Hermite interpolant of the step's ends.
    dense: Option<Extension<S>>,
}

/// The continuous extension of an `S`-stage pair as Hairer's `dop853.f` builds it (`contd8`):
/// three more stages after the FSAL one `k_end = f(t + h, y₁)`,
/// `k_{S+1+e} = f(t + cₑ h, y + h (Σⱼ aₑⱼ kⱼ + a_endₑ k_end + Σ_{m<e} a_extraₑₘ k_{S+1+m}))`,
/// and the interpolant on `θ ∈ [0, 1]`, `θ₁ = 1 − θ`,
///
/// ```text
/// y(t + θh) = r₀ + θ (r₁ + θ₁ (r₂ + θ (r₃ + θ₁ (r₄ + θ (r₅ + θ₁ (r₆ + θ r₇))))))
/// r₀ = y,  r₁ = y₁ − y,  r₂ = h k₁ − r₁,  r₃ = r₁ − h k_end − r₂,
/// r₄₊ᵣ = h (Σⱼ dᵣⱼ kⱼ + d_endᵣ k_end + Σₘ d_extraᵣₘ k_{S+1+m})   (r = 0, …, 3),
/// ```
///
/// which matches `y`, `y₁` and the derivatives `k₁`, `k_end` at both ends.
struct Extension<const S: usize> {
    /// The nodes `cₑ` of the three extra stages.
    c: [f64; 3],
    /// Their coefficients on the step's `S` stages.
    a: [[f64; S]; 3],
    /// Their coefficients on `k_end`.
    a_end: [f64; 3],
    /// Their coefficients on the earlier extra stages (strictly lower triangular).
    a_extra: [[f64; 3]; 3],
    /// The weights of `r₄ … r₇` on the step's stages.
    d: [[f64; S]; 4],
    /// Their weights on `k_end`.
    d_end: [f64; 4],
    /// Their weights on the extra stages.
    d_extra: [[f64; 3]; 4],
}

/// Dormand-Prince 5(4) (Dormand & Prince 1980; Hairer, Nørsett & Wanner, *Solving ODEs I*,
/// Table II.5.2): 6 stages plus the FSAL one, which the error estimate uses.
const DOPRI5: Pair<6> = {
    const Z: f64 = 0.0;
    Pair {
        c: [Z, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0],
        a: [
            [Z; 6],
            [1.0 / 5.0, Z, Z, Z, Z, Z],
            [3.0 / 40.0, 9.0 / 40.0, Z, Z, Z, Z],
            [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, Z, Z, Z],
            [
                19372.0 / 6561.0,
                -25360.0 / 2187.0,
                64448.0 / 6561.0,
                -212.0 / 729.0,
                Z,
                Z,
            ],
            [
                9017.0 / 3168.0,
                -355.0 / 33.0,
                46732.0 / 5247.0,
                49.0 / 176.0,
                -5103.0 / 18656.0,
                Z,
            ],
        ],
        b: [
            35.0 / 384.0,
            Z,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ],
        // b − b̂
        e: [
            71.0 / 57600.0,
            Z,
            -71.0 / 16695.0,
            71.0 / 1920.0,
            -17253.0 / 339200.0,
            22.0 / 525.0,
        ],
        e_end: -1.0 / 40.0,
        e_low: None,
        exponent: 1.0 / 5.0,
        initial_step_order: None,
        dense: None,
    }
};

/// DOP853, the Dormand-Prince 8(5,3) pair of Hairer, Nørsett & Wanner (*Solving ODEs I*, 2nd
/// ed., §II.10, and the coefficients of Hairer's code `dop853.f`): 12 stages of order 8, with a
/// fifth-order and a third-order error estimate from the same stages; the FSAL evaluation at the
/// new point only starts the next step. The coefficients are quoted with the published digits
/// (beyond `f64`'s), so that they can be checked against the source line by line.
#[allow(clippy::excessive_precision)]
const DOP853: Pair<12> = {
    const Z: f64 = 0.0;
    const B: [f64; 12] = [
        5.42937341165687622380535766363e-2,
        Z,
        Z,
        Z,
        Z,
        4.45031289275240888144113950566,
        1.89151789931450038304281599044,
        -5.8012039600105847814672114227,
        3.1116436695781989440891606237e-1,
        -1.52160949662516078556178806805e-1,
        2.01365400804030348374776537501e-1,
        4.47106157277725905176885569043e-2,
    ];
    Pair {
        c: [
            Z,
            0.526001519587677318785587544488e-1,
            0.789002279381515978178381316732e-1,
            0.118350341907227396726757197510,
            0.281649658092772603273242802490,
            0.333333333333333333333333333333,
            0.25,
            0.307692307692307692307692307692,
            0.651282051282051282051282051282,
            0.6,
            0.857142857142857142857142857142,
            1.0,
        ],
        a: [
            [Z; 12],
            [
                5.26001519587677318785587544488e-2,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
            ],
            [
                1.97250569845378994544595329183e-2,
                5.91751709536136983633785987549e-2,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
            ],
            [
                2.95875854768068491816892993775e-2,
                Z,
                8.87627564304205475450678981324e-2,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
            ],
            [
                2.41365134159266685502369798665e-1,
                Z,
                -8.84549479328286085344864962717e-1,
                9.24834003261792003115737966543e-1,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
            ],
            [
                3.7037037037037037037037037037e-2,
                Z,
                Z,
                1.70828608729473871279604482173e-1,
                1.25467687566822425016691814123e-1,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
            ],
            [
                3.7109375e-2,
                Z,
                Z,
                1.70252211019544039314978060272e-1,
                6.02165389804559606850219397283e-2,
                -1.7578125e-2,
                Z,
                Z,
                Z,
                Z,
                Z,
                Z,
            ],
            [
                3.70920001185047927108779319836e-2,
                Z,
                Z,
                1.70383925712239993810214054705e-1,
                1.07262030446373284651809199168e-1,
                -1.53194377486244017527936158236e-2,
                8.27378916381402288758473766002e-3,
                Z,
                Z,
                Z,
                Z,
                Z,
            ],
            [
                6.24110958716075717114429577812e-1,
                Z,
                Z,
                -3.36089262944694129406857109825,
                -8.68219346841726006818189891453e-1,
                2.75920996994467083049415600797e1,
                2.01540675504778934086186788979e1,
                -4.34898841810699588477366255144e1,
                Z,
                Z,
                Z,
                Z,
            ],
            [
                4.77662536438264365890433908527e-1,
                Z,
                Z,
                -2.48811461997166764192642586468,
                -5.90290826836842996371446475743e-1,
                2.12300514481811942347288949897e1,
                1.52792336328824235832596922938e1,
                -3.32882109689848629194453265587e1,
                -2.03312017085086261358222928593e-2,
                Z,
                Z,
                Z,
            ],
            [
                -9.3714243008598732571704021658e-1,
                Z,
                Z,
                5.18637242884406370830023853209,
                1.09143734899672957818500254654,
                -8.14978701074692612513997267357,
                -1.85200656599969598641566180701e1,
                2.27394870993505042818970056734e1,
                2.49360555267965238987089396762,
                -3.0467644718982195003823669022,
                Z,
                Z,
            ],
            [
                2.27331014751653820792359768449,
                Z,
                Z,
                -1.05344954667372501984066689879e1,
                -2.00087205822486249909675718444,
                -1.79589318631187989172765950534e1,
                2.79488845294199600508499808837e1,
                -2.85899827713502369474065508674,
                -8.87285693353062954433549289258,
                1.23605671757943030647266201528e1,
                6.43392746015763530355970484046e-1,
                Z,
            ],
        ],
        b: B,
        // the fifth-order estimate b − b̂₅
        e: [
            0.1312004499419488073250102996e-1,
            Z,
            Z,
            Z,
            Z,
            -0.1225156446376204440720569753e1,
            -0.4957589496572501915214079952,
            0.1664377182454986536961530415e1,
            -0.3503288487499736816886487290,
            0.3341791187130174790297318841,
            0.8192320648511571246570742613e-1,
            -0.2235530786388629525884427845e-1,
        ],
        e_end: Z,
        // the third-order estimate b − b̂₃ (b̂₃ on stages 1, 9 and 12)
        e_low: Some([
            B[0] - 0.244094488188976377952755905512,
            Z,
            Z,
            Z,
            Z,
            B[5],
            B[6],
            B[7],
            B[8] - 0.733846688281611857341361741547,
            B[9],
            B[10],
            B[11] - 0.220588235294117647058823529412e-1,
        ]),
        exponent: 1.0 / 8.0,
        initial_step_order: Some(8),
        // the seventh-order dense output of `dop853.f` (its coefficients c14-c16, a14j-a16j
        // and d4j-d7j, with stage j of the code at index j − 1 here; k_end is its stage 13)
        dense: Some(Extension {
            c: [0.1, 0.2, 0.777777777777777777777777777778],
            a: [
                [
                    5.61675022830479523392909219681e-2,
                    Z,
                    Z,
                    Z,
                    Z,
                    Z,
                    2.53500210216624811088794765333e-1,
                    -2.46239037470802489917441475441e-1,
                    -1.24191423263816360469010140626e-1,
                    1.5329179827876569731206322685e-1,
                    8.20105229563468988491666602057e-3,
                    7.56789766054569976138603589584e-3,
                ],
                [
                    3.18346481635021405060768473261e-2,
                    Z,
                    Z,
                    Z,
                    Z,
                    2.83009096723667755288322961402e-2,
                    5.35419883074385676223797384372e-2,
                    -5.49237485713909884646569340306e-2,
                    Z,
                    Z,
                    -1.08347328697249322858509316994e-4,
                    3.82571090835658412954920192323e-4,
                ],
                [
                    -4.28896301583791923408573538692e-1,
                    Z,
                    Z,
                    Z,
                    Z,
                    -4.69762141536116384314449447206,
                    7.68342119606259904184240953878,
                    4.06898981839711007970213554331,
                    3.56727187455281109270669543021e-1,
                    Z,
                    Z,
                    Z,
                ],
            ],
            a_end: [
                -8.298e-3,
                -3.40465008687404560802977114492e-4,
                -1.39902416515901462129418009734e-3,
            ],
            a_extra: [
                [Z, Z, Z],
                [1.41312443674632500278074618366e-1, Z, Z],
                [
                    2.9475147891527723389556272149,
                    -9.15095847217987001081870187138,
                    Z,
                ],
            ],
            d: [
                [
                    -0.84289382761090128651353491142e1,
                    Z,
                    Z,
                    Z,
                    Z,
                    0.56671495351937776962531783590,
                    -0.30689499459498916912797304727e1,
                    0.23846676565120698287728149680e1,
                    0.21170345824450282767155149946e1,
                    -0.87139158377797299206789907490,
                    0.22404374302607882758541771650e1,
                    0.63157877876946881815570249290,
                ],
                [
                    0.10427508642579134603413151009e2,
                    Z,
                    Z,
                    Z,
                    Z,
                    0.24228349177525818288430175319e3,
                    0.16520045171727028198505394887e3,
                    -0.37454675472269020279518312152e3,
                    -0.22113666853125306036270938578e2,
                    0.77334326684722638389603898808e1,
                    -0.30674084731089398182061213626e2,
                    -0.93321305264302278729567221706e1,
                ],
                [
                    0.19985053242002433820987653617e2,
                    Z,
                    Z,
                    Z,
                    Z,
                    -0.38703730874935176555105901742e3,
                    -0.18917813819516756882830838328e3,
                    0.52780815920542364900561016686e3,
                    -0.11573902539959630126141871134e2,
                    0.68812326946963000169666922661e1,
                    -0.10006050966910838403183860980e1,
                    0.77771377980534432092869265740,
                ],
                [
                    -0.25693933462703749003312586129e2,
                    Z,
                    Z,
                    Z,
                    Z,
                    -0.15418974869023643374053993627e3,
                    -0.23152937917604549567536039109e3,
                    0.35763911791061412378285349910e3,
                    0.93405324183624310003907691704e2,
                    -0.37458323136451633156875139351e2,
                    0.10409964950896230045147246184e3,
                    0.29840293426660503123344363579e2,
                ],
            ],
            d_end: [
                -0.88990336451333310820698117400e-1,
                0.15697238121770843886131091075e2,
                -0.27782057523535084065932004339e1,
                -0.43533456590011143754432175058e2,
            ],
            d_extra: [
                [
                    0.18148505520854727256656404962e2,
                    -0.91946323924783554000451984436e1,
                    -0.44360363875948939664310572000e1,
                ],
                [
                    -0.31139403219565177677282850411e2,
                    -0.93529243588444783865713862664e1,
                    0.35816841486394083752465898540e2,
                ],
                [
                    -0.60196695231264120758267380846e2,
                    0.84320405506677161018159903784e2,
                    0.11992291136182789328035130030e2,
                ],
                [
                    0.96324553959188282948394950600e2,
                    -0.39177261675615439165231486172e2,
                    -0.14972683625798562581422125276e3,
                ],
            ],
        }),
    }
};

/// Adaptive Dormand-Prince 5(4) (FSAL), with the standard step-size controller.
fn dopri5<S: SecondOrderSystem<V> + ?Sized, V: StateVector>(
    core: &mut Core<'_, S, V>,
    opts: &Adaptive,
    start: State<V>,
    t1: f64,
) -> Result<(), IntegrateError<S::Error>> {
    explicit_adaptive(core, opts, start, t1, &DOPRI5)
}

/// Adaptive DOP853, with the same step-size controller.
fn dop853<S: SecondOrderSystem<V> + ?Sized, V: StateVector>(
    core: &mut Core<'_, S, V>,
    opts: &Adaptive,
    start: State<V>,
    t1: f64,
) -> Result<(), IntegrateError<S::Error>> {
    explicit_adaptive(core, opts, start, t1, &DOP853)
}

/// `h Σᵢ wᵢ kᵢ` over the nonzero weights, from zero (an error estimate).
#[inline(always)]
fn weighted<V: StateVector, const S: usize>(zero: &V, h: f64, w: &[f64; S], k: &[V; S]) -> V {
    let mut out = zero.clone();
    for (wi, ki) in w.iter().zip(k) {
        if *wi != 0.0 {
            out.add_scaled(h * wi, ki);
        }
    }
    out
}

/// An adaptive explicit embedded pair on `q'' = a(t, q, v)` as the first-order system
/// `(q, v)' = (v, a)`: the stage derivatives are the stage velocities `kq` and accelerations
/// `kv`. Step-size control as Hairer, Nørsett & Wanner, II.4: the scaled RMS error `err`
/// (atol + rtol · max(|y|, |y₁|) per component), steps accepted at `err ≤ 1`, the next step
/// `h · clamp(0.9 err^(−exponent), 0.2, 10)` (no growth right after a rejection).
fn explicit_adaptive<S: SecondOrderSystem<V> + ?Sized, V: StateVector, const ST: usize>(
    core: &mut Core<'_, S, V>,
    opts: &Adaptive,
    start: State<V>,
    t1: f64,
    pair: &Pair<ST>,
) -> Result<(), IntegrateError<S::Error>> {
    let t0 = start.t;
    let State {
        t: _,
        mut q,
        mut v,
        mut a,
    } = start;
    if !(opts.rtol > 0.0 && opts.atol >= 0.0 && opts.h_min > 0.0 && opts.h_max > opts.h_min) {
        return Err(IntegrateError::InvalidArgument(format!(
            "need rtol > 0, atol >= 0 and 0 < h_min < h_max, got {opts:?}"
        )));
    }
    let span = t1 - t0;
    let scale = |y: f64, yn: f64| opts.atol + opts.rtol * y.abs().max(yn.abs());
    // initial step: Hairer's heuristic on the first derivative
    let mut h = match opts.h0 {
        Some(h0) => h0,
        None => {
            let mut d0 = 0.0;
            let mut d1 = 0.0;
            for ((&qi, &vi), &ai) in q
                .components()
                .iter()
                .zip(v.components())
                .zip(a.components())
            {
                let sq = scale(qi, qi);
                let sv = scale(vi, vi);
                d0 += (qi / sq).powi(2) + (vi / sv).powi(2);
                d1 += (vi / sq).powi(2) + (ai / sv).powi(2);
            }
            let h0 = if d0 < 1e-10 || d1 < 1e-10 {
                1e-6
            } else {
                0.01 * (d0 / d1).sqrt()
            };
            let h0 = h0.min(span).min(opts.h_max);
            match pair.initial_step_order {
                None => h0,
                Some(order) => {
                    // Hairer's hinit: the second derivative from an explicit Euler step of h0,
                    // then the step whose leading error term h^p max(|y'|, |y''|) is 0.01
                    let q1 = combine(&q, h0, [(1.0, &v)]);
                    let v1 = combine(&v, h0, [(1.0, &a)]);
                    let a1 = core.eval(t0 + h0, &q1, &v1)?;
                    let mut d2 = 0.0;
                    for ((((&qi, &vi), &ai), &v1i), &a1i) in q
                        .components()
                        .iter()
                        .zip(v.components())
                        .zip(a.components())
                        .zip(v1.components())
                        .zip(a1.components())
                    {
                        d2 += ((v1i - vi) / scale(qi, qi)).powi(2)
                            + ((a1i - ai) / scale(vi, vi)).powi(2);
                    }
                    let d2 = d2.sqrt() / h0;
                    let d12 = d2.max(d1.sqrt());
                    let h1 = if d12 <= 1e-15 {
                        (h0 * 1e-3).max(1e-6)
                    } else {
                        (0.01 / d12).powf(1.0 / order as f64)
                    };
                    (100.0 * h0).min(h1)
                }
            }
        }
    };
    h = h.clamp(opts.h_min, opts.h_max.min(span));
    let zero = q.zeros_like();
    // the stage derivatives: kq[i] is stage i's velocity, kv[i] its acceleration
    let mut kq: [V; ST] = std::array::from_fn(|_| zero.clone());
    let mut kv: [V; ST] = std::array::from_fn(|_| zero.clone());
    let n_components = (2 * q.dim()) as f64;
    // the dense output's extra stages and coefficients, built for a step on its first
    // interpolation and reset after it
    let mut cache = DenseCache {
        coefficients: OnceCell::new(),
        evaluations: Cell::new(0),
        error: RefCell::new(None),
    };
    let mut t = t0;
    let mut steps = 0usize;
    let mut last_rejected = false;
    while t < t1 {
        steps += 1;
        if steps > opts.max_steps {
            return Err(IntegrateError::TooManySteps { t, steps });
        }
        let last = t + h >= t1 - 1e-14 * span;
        if last {
            h = t1 - t;
        }
        kq[0].clone_from(&v);
        kv[0].clone_from(&a);
        for i in 1..ST {
            let mut qi = q.clone();
            let mut vi = v.clone();
            for j in 0..i {
                let aij = pair.a[i][j];
                if aij != 0.0 {
                    qi.add_scaled(h * aij, &kq[j]);
                    vi.add_scaled(h * aij, &kv[j]);
                }
            }
            kv[i] = core.eval(t + pair.c[i] * h, &qi, &vi)?;
            kq[i] = vi;
        }
        let mut qn = q.clone();
        let mut vn = v.clone();
        for (j, bj) in pair.b.iter().enumerate() {
            if *bj != 0.0 {
                qn.add_scaled(h * bj, &kq[j]);
                vn.add_scaled(h * bj, &kv[j]);
            }
        }
        let mut eq = weighted(&zero, h, &pair.e, &kq);
        let mut ev = weighted(&zero, h, &pair.e, &kv);
        let end = if pair.e_end != 0.0 {
            let an = core.eval(t + h, &qn, &vn)?;
            eq.add_scaled(h * pair.e_end, &vn);
            ev.add_scaled(h * pair.e_end, &an);
            Some(an)
        } else {
            None
        };
        let sq = scaled_sq(&eq, &q, &qn, opts.rtol, opts.atol)
            + scaled_sq(&ev, &v, &vn, opts.rtol, opts.atol);
        let err = match pair.e_low {
            None => (sq / n_components).sqrt(),
            Some(ref e_low) => {
                let lq = weighted(&zero, h, e_low, &kq);
                let lv = weighted(&zero, h, e_low, &kv);
                let sl = scaled_sq(&lq, &q, &qn, opts.rtol, opts.atol)
                    + scaled_sq(&lv, &v, &vn, opts.rtol, opts.atol);
                let denominator = sq + 0.01 * sl;
                if denominator > 0.0 {
                    sq / (n_components * denominator).sqrt()
                } else if denominator == 0.0 {
                    0.0
                } else {
                    f64::NAN
                }
            }
        };
        if !err.is_finite() {
            // a stage went non-finite: retry with a much smaller step
            core.stats.rejected += 1;
            h *= 0.1;
            if h < opts.h_min {
                return Err(IntegrateError::NonFinite { t });
            }
            last_rejected = true;
            continue;
        }
        if err <= 1.0 {
            let tn = if last { t1 } else { t + h };
            let from = State { t, q, v, a };
            let dense = pair.dense.as_ref().map(|extension| LazyDense {
                system: core.system,
                extension,
                t,
                h,
                kq: &kq,
                kv: &kv,
                cache: &cache,
            });
            let accepted = core.accept(
                &from,
                tn,
                qn,
                vn,
                end,
                true,
                dense.as_ref().map(|d| d as &dyn DenseOutput<V>),
            )?;
            // (`dense`, which borrows the cache, is not used past here)
            if cache.evaluations.get() > 0 {
                // the step was interpolated: count the extra stages, reset the cache
                core.stats.evaluations += cache.evaluations.replace(0);
                cache.coefficients.take();
                if let Some(e) = cache.error.take() {
                    return Err(e);
                }
            }
            match accepted {
                Accepted::Next(next) => (t, q, v, a) = (next.t, next.q, next.v, next.a),
                Accepted::Stopped => return Ok(()),
                Accepted::Retry => {
                    (q, v, a) = (from.q, from.v, from.a);
                    core.stats.rejected += 1;
                    last_rejected = true;
                    h *= 0.5;
                    if h < opts.h_min {
                        return Err(IntegrateError::StepSizeCollapsed { t, h });
                    }
                    continue;
                }
            }
            let mut fac = 0.9 * err.max(1e-10).powf(-pair.exponent);
            fac = fac.clamp(0.2, 10.0);
            if last_rejected {
                fac = fac.min(1.0);
            }
            last_rejected = false;
            h = (h * fac).min(opts.h_max);
        } else {
            core.stats.rejected += 1;
            last_rejected = true;
            h *= (0.9 * err.powf(-pair.exponent)).max(0.2);
            if h < opts.h_min {
                return Err(IntegrateError::StepSizeCollapsed { t, h });
            }
        }
    }
    Ok(())
}
/// The Butcher tableau `(A, b, c)` of `s`-stage Gauss-Legendre collocation (`s ≤ 3`), stored in
/// 3 × 3 arrays.
fn gauss_tableau(s: usize) -> ([[f64; 3]; 3], [f64; 3], [f64; 3]) {
    match s {
        1 => (
            [[0.5, 0.0, 0.0], [0.0; 3], [0.0; 3]],
            [1.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
        ),
        2 => {
            let r = 3f64.sqrt() / 6.0;
            (
                [[0.25, 0.25 - r, 0.0], [0.25 + r, 0.25, 0.0], [0.0; 3]],
                [0.5, 0.5, 0.0],
                [0.5 - r, 0.5 + r, 0.0],
            )
        }
        _ => {
            let r = 15f64.sqrt();
            (
                [
                    [5.0 / 36.0, 2.0 / 9.0 - r / 15.0, 5.0 / 36.0 - r / 30.0],
                    [5.0 / 36.0 + r / 24.0, 2.0 / 9.0, 5.0 / 36.0 - r / 24.0],
                    [5.0 / 36.0 + r / 30.0, 2.0 / 9.0 + r / 15.0, 5.0 / 36.0],
                ],
                [5.0 / 18.0, 4.0 / 9.0, 5.0 / 18.0],
                [0.5 - r / 10.0, 0.5, 0.5 + r / 10.0],
            )
        }
    }
}
/// The phase-space state `(q, p)` after an implicit step, or the size of the last update if its
/// equations did not converge.
type Implicit<V> = Result<(V, V), f64>;

/// The stage derivatives `(h, K_q, K_p)` of the last Gauss-Legendre step, from which the next
/// step's starting guess is extrapolated.
type StageGuess<V> = (f64, [V; 3], [V; 3]);

/// Most fixed-point sweeps of the Gauss-Legendre stage equations per step.
const GL_MAX_SWEEPS: usize = 100;

/// The phase velocity `(q', p')` of `ham` at `(t, q, p)`, its lengths checked against `p`'s.
fn phase_velocity<V: StateVector, E: std::error::Error + 'static>(
    ham: &dyn HamiltonianSystem<V, Error = E>,
    t: f64,
    q: &V,
    p: &V,
) -> Result<(V, V), IntegrateError<E>> {
    let (dq, dp) = sys(ham.phase_velocity(t, q, p), t)?;
    check_len(t, "the phase velocity's q'", dq.dim(), p.dim())?;
    check_len(t, "the phase velocity's p'", dp.dim(), p.dim())?;
    Ok((dq, dp))
}

/// The momentum `p = G(q) v` of `ham`, its length checked.
fn momentum<V: StateVector, E: std::error::Error + 'static>(
    ham: &dyn HamiltonianSystem<V, Error = E>,
    t: f64,
    q: &V,
    v: &V,
) -> Result<V, IntegrateError<E>> {
    let p = sys(ham.momentum(q, v), t)?;
    check_len(t, "the momentum", p.dim(), v.dim())?;
    Ok(p)
}

/// The velocity `v = G(q)⁻¹ p` of `ham`, its length checked.
fn velocity<V: StateVector, E: std::error::Error + 'static>(
    ham: &dyn HamiltonianSystem<V, Error = E>,
    t: f64,
    q: &V,
    p: &V,
) -> Result<V, IntegrateError<E>> {
    let v = sys(ham.velocity(q, p), t)?;
    check_len(t, "the velocity of a momentum", v.dim(), p.dim())?;
    Ok(v)
}

/// One Gauss-Legendre step of `(q, p)' = f(t, q, p)` (with `−k p` added to `p'` if `k ≠ 0`)
/// over `h`, its stage equations solved by fixed-point iteration to round-off. Returns the new
/// `(q, p)`, or the residual of the last sweep if it did not converge.
#[allow(clippy::too_many_arguments)]
fn gauss_step<E: std::error::Error + 'static, V: StateVector>(
    ham: &dyn HamiltonianSystem<V, Error = E>,
    tableau: &([[f64; 3]; 3], [f64; 3], [f64; 3]),
    stages: usize,
    k: f64,
    t: f64,
    q: &V,
    p: &V,
    h: f64,
    evaluations: &mut usize,
    guess: &mut Option<StageGuess<V>>,
) -> Result<Implicit<V>, IntegrateError<E>> {
    let (a, b, c) = tableau;
    let f = |tt: f64, qq: &V, pp: &V| {
        phase_velocity(ham, tt, qq, pp).map(|(dq, dp)| (dq, combine(&dp, -k, [(1.0, pp)])))
    };
    let (mut kq, mut kp) = match guess.take() {
        // the previous step's collocation polynomial, extrapolated: its derivative at
        // t + cᵢ h is Σⱼ Kⱼ ℓⱼ(1 + cᵢ h / h_prev), with ℓⱼ the Lagrange basis on the nodes
        Some((h_prev, gq, gp)) => {
            let zero = q.zeros_like();
            let mut kq: [V; 3] = std::array::from_fn(|_| zero.clone());
            let mut kp: [V; 3] = std::array::from_fn(|_| zero.clone());
            for i in 0..stages {
                let theta = 1.0 + c[i] * h / h_prev;
                for j in 0..stages {
                    let mut l = 1.0;
                    for m in (0..stages).filter(|&m| m != j) {
                        l *= (theta - c[m]) / (c[j] - c[m]);
                    }
                    kq[i].add_scaled(l, &gq[j]);
                    kp[i].add_scaled(l, &gp[j]);
                }
            }
            (kq, kp)
        }
        None => {
            let (f0q, f0p) = f(t, q, p)?;
            *evaluations += 1;
            (
                std::array::from_fn(|_| f0q.clone()),
                std::array::from_fn(|_| f0p.clone()),
            )
        }
    };
    let scale = 1.0 + q.max_abs().max(p.max_abs());
    let mut prev = f64::INFINITY;
    let mut converged = false;
    let mut delta = f64::INFINITY;
    for sweep in 0..GL_MAX_SWEEPS {
        delta = 0.0;
        for i in 0..stages {
            let qi = combine(
                q,
                h,
                [(a[i][0], &kq[0]), (a[i][1], &kq[1]), (a[i][2], &kq[2])],
            );
            let pi = combine(
                p,
                h,
                [(a[i][0], &kp[0]), (a[i][1], &kp[1]), (a[i][2], &kp[2])],
            );
            let (nq, np) = f(t + c[i] * h, &qi, &pi)?;
            *evaluations += 1;
            delta = delta.max(max_abs_diff(&nq, &kq[i]).max(max_abs_diff(&np, &kp[i])) * h.abs());
            kq[i] = nq;
            kp[i] = np;
        }
        if !delta.is_finite() {
            return Ok(Err(delta));
        }
        // converged to round-off: the update no longer shrinks, or is below it
        if delta <= 1e-16 * scale || (sweep > 2 && delta >= prev) {
            converged = delta <= 1e-10 * scale;
            break;
        }
        prev = delta;
    }
    if !converged {
        return Ok(Err(delta));
    }
    let qn = combine(q, h, [(b[0], &kq[0]), (b[1], &kq[1]), (b[2], &kq[2])]);
    let pn = combine(p, h, [(b[0], &kp[0]), (b[1], &kp[1]), (b[2], &kp[2])]);
    *guess = Some((h, kq, kp));
    Ok(Ok((qn, pn)))
}

/// Gauss-Legendre with a fixed step on the Hamiltonian form; with `conformal`, the damping is
/// split off and integrated exactly (Strang, triple jump for order 4).
fn gauss_legendre<S: SecondOrderSystem<V> + ?Sized, V: StateVector>(
    core: &mut Core<'_, S, V>,
    step: f64,
    stages: usize,
    conformal: bool,
    start: State<V>,
    t1: f64,
) -> Result<(), IntegrateError<S::Error>> {
    let grid = fixed_steps("Gauss-Legendre", step, start.t, t1)?;
    if !(1..=3).contains(&stages) {
        return Err(IntegrateError::InvalidArgument(format!(
            "Gauss-Legendre stages must be 1, 2 or 3, got {stages}"
        )));
    }
    let Some(ham) = core.system.hamiltonian() else {
        return Err(IntegrateError::InvalidArgument(
            "the symplectic methods need the system's Hamiltonian form \
             (SecondOrderSystem::hamiltonian returned None)"
                .into(),
        ));
    };
    let k = ham.damping();
    if !(k.is_finite() && k >= 0.0) {
        return Err(IntegrateError::InvalidArgument(format!(
            "damping must be finite and non-negative, got {k}"
        )));
    }
    let tableau = gauss_tableau(stages);
    // Yoshida's triple jump: a symmetric order-2 step composed to order 4
    let cbrt2 = 2f64.cbrt();
    let jump = [
        1.0 / (2.0 - cbrt2),
        -cbrt2 / (2.0 - cbrt2),
        1.0 / (2.0 - cbrt2),
    ];
    let mut s = start;
    let mut p = momentum(ham, s.t, &s.q, &s.v)?;
    let mut guess = None;
    for tn in grid {
        let h = tn - s.t;
        let mut evaluations = 0;
        let result = if conformal {
            // e^{−k h/2} ∘ GL(h) ∘ e^{−k h/2}, composed by the triple jump for stages ≥ 2
            let parts: &[f64] = if stages >= 2 { &jump } else { &[1.0] };
            let (mut q, mut pp, mut t) = (s.q.clone(), p.clone(), s.t);
            let mut out = Ok((q.clone(), pp.clone()));
            for &g in parts {
                let hg = h * g;
                pp.scale_by((-0.5 * k * hg).exp());
                let mut fresh = None;
                match gauss_step(
                    ham,
                    &tableau,
                    stages,
                    0.0,
                    t,
                    &q,
                    &pp,
                    hg,
                    &mut evaluations,
                    &mut fresh,
                )? {
                    Ok((qn, mut pn)) => {
                        q = qn;
                        pn.scale_by((-0.5 * k * hg).exp());
                        pp = pn;
                        t += hg;
                        out = Ok((q.clone(), pp.clone()));
                    }
                    Err(r) => {
                        out = Err(r);
                        break;
                    }
                }
            }
            out
        } else {
            gauss_step(
                ham,
                &tableau,
                stages,
                k,
                s.t,
                &s.q,
                &p,
                h,
                &mut evaluations,
                &mut guess,
            )?
        };
        core.stats.evaluations += evaluations;
        let (qn, pn) = match result {
            Ok(x) => x,
            Err(residual) => {
                return Err(IntegrateError::NotConverged {
                    t: s.t,
                    iterations: GL_MAX_SWEEPS,
                    residual,
                });
            }
        };
        let vn = velocity(ham, tn, &qn, &pn)?;
        match core.accept(&s, tn, qn, vn, None, false, None)? {
            Accepted::Next(next) => {
                // a projection changes (q, v): the momentum follows
                p = if core.projection.is_some() {
                    momentum(ham, tn, &next.q, &next.v)?
                } else {
                    pn
                };
                s = next;
            }
            Accepted::Stopped | Accepted::Retry => return Ok(()),
        }
    }
    Ok(())
}

/// A system error at time `t`.
fn sys<T, E>(r: Result<T, E>, t: f64) -> Result<T, IntegrateError<E>> {
    r.map_err(|source| IntegrateError::System { t, source })
}

/// Most iterations of each of RATTLE's nonlinear solves per step.
const RATTLE_MAX_ITERATIONS: usize = 100;

/// The jet `(Φ(q), DΦ(q))` of the constraint, its shapes checked against the state's length `n`.
fn constraint_jet<V: StateVector, E>(
    phi: &dyn Holonomic<V>,
    t: f64,
    q: &V,
    n: usize,
) -> Result<(V, V::Square), IntegrateError<E>> {
    let (r, j) = phi.jet(q);
    check_len(t, "the constraint's value", r.dim(), n)?;
    let (rows, cols) = V::square_shape(&j);
    check_len(t, "the constraint's differential (rows)", rows, n)?;
    check_len(t, "the constraint's differential (columns)", cols, n)?;
    Ok((r, j))
}

/// RATTLE with a fixed step (see [`Method::Rattle`]). With `DΦ` written `J` and the multipliers
/// `λ`, `μ`, one step is
///
/// ```text
/// p½ = p₀ + h/2 [ṗ(q₀, p½) − J(q₀)ᵀ λ],      q₁ = q₀ + h/2 [v(q₀, p½) + v(q₁, p½)],   Φ(q₁) = 0,
/// p₁ = p½ + h/2 [ṗ(q₁, p½) − J(q₁)ᵀ μ],      J(q₁) v(q₁, p₁) = 0,
/// ```
///
/// with `v = G⁻¹ p` and `ṗ = −∂H/∂q` (plus forces). The implicit equations in `p½` and `q₁` are
/// solved by fixed-point iteration, `λ` by a quasi-Newton iteration with the matrix
/// `−h²/2 J G⁻¹ Jᵀ` at `q₀`, and `μ` exactly (the equation is linear).
fn rattle<S: SecondOrderSystem<V> + ?Sized, V: StateVector>(
    core: &mut Core<'_, S, V>,
    step: f64,
    constraint: Option<&dyn Holonomic<V>>,
    start: State<V>,
    t1: f64,
) -> Result<(), IntegrateError<S::Error>> {
    let grid = fixed_steps("RATTLE", step, start.t, t1)?;
    let Some(phi) = constraint else {
        return Err(IntegrateError::InvalidArgument(
            "RATTLE needs a constraint (IntegrateOptions::constrained_by)".into(),
        ));
    };
    let n = core.n;
    let c = phi.count();
    if !(1..=n).contains(&c) {
        return Err(IntegrateError::InvalidArgument(format!(
            "the number of constraints must be in 1..={n}, got {c}"
        )));
    }
    if core.projection.is_some() {
        return Err(IntegrateError::InvalidArgument(
            "RATTLE keeps the constraint itself: do not combine it with a projection".into(),
        ));
    }
    let Some(ham) = core.system.hamiltonian() else {
        return Err(IntegrateError::InvalidArgument(
            "RATTLE needs the system's Hamiltonian form (SecondOrderSystem::hamiltonian)".into(),
        ));
    };
    let k = ham.damping();
    let evaluations = std::cell::Cell::new(0usize);
    // (v, ṗ) at (q, p), with the damping force
    let flow = |t: f64, q: &V, p: &V| {
        evaluations.set(evaluations.get() + 1);
        phase_velocity(ham, t, q, p).map(|(v, dp)| (v, combine(&dp, -k, [(1.0, p)])))
    };
    // G⁻¹ Jᵀ, column by column, and J G⁻¹ Jᵀ
    let sharp_rows = |q: &V, j: &V::Square, t: f64| {
        let mut w = q.square_zeros();
        let mut m = q.square_zeros();
        for a in 0..c {
            let col = velocity(ham, t, q, &V::square_row(j, a))?;
            V::set_square_column(&mut m, a, &V::square_mul(j, &col));
            V::set_square_column(&mut w, a, &col);
        }
        Ok::<_, IntegrateError<S::Error>>((w, m))
    };
    let mut s = start;
    let mut p = momentum(ham, s.t, &s.q, &s.v)?;
    let not_converged = |t: f64, residual: f64| IntegrateError::NotConverged {
        t,
        iterations: RATTLE_MAX_ITERATIONS,
        residual,
    };
    for tn in grid {
        let (t, h) = (s.t, tn - s.t);
        let (q0, p0) = (&s.q, &p);
        let (_, j0) = constraint_jet(phi, t, q0, n)?;
        let (_, m0) = sharp_rows(q0, &j0, t)?;
        let scale = 1.0 + q0.max_abs();
        let mut lambda = q0.zeros_like();
        let mut best = f64::INFINITY;
        let mut solved = None;
        for _ in 0..RATTLE_MAX_ITERATIONS {
            // p½ by fixed point
            let force = V::square_tr_mul(&j0, &lambda);
            let mut half = p0.clone();
            let mut prev = f64::INFINITY;
            for it in 0..RATTLE_MAX_ITERATIONS {
                let (_, dp) = flow(t, q0, &half)?;
                let next = combine(p0, 0.5 * h, [(1.0, &dp), (-1.0, &force)]);
                let d = max_abs_diff(&next, &half);
                half = next;
                if d <= 1e-16 * (1.0 + half.max_abs()) || (it > 2 && d >= prev) {
                    break;
                }
                prev = d;
            }
            // q₁ by fixed point
            let (v0h, _) = flow(t, q0, &half)?;
            let mut q1 = combine(q0, h, [(1.0, &v0h)]);
            let mut prev = f64::INFINITY;
            for it in 0..RATTLE_MAX_ITERATIONS {
                let (v1h, _) = flow(tn, &q1, &half)?;
                let next = combine(q0, 0.5 * h, [(1.0, &v0h), (1.0, &v1h)]);
                let d = max_abs_diff(&next, &q1);
                q1 = next;
                if d <= 1e-16 * scale || (it > 2 && d >= prev) {
                    break;
                }
                prev = d;
            }
            let (r, _) = constraint_jet(phi, tn, &q1, n)?;
            let res = r.components()[..c]
                .iter()
                .fold(0.0f64, |m, x| m.max(x.abs()));
            if !res.is_finite() || !r.components()[..c].iter().all(|x| x.is_finite()) {
                return Err(IntegrateError::NonFinite { t });
            }
            if res >= best && res <= 1e-12 * scale {
                // no further progress at round-off
                break;
            }
            if res < best {
                best = res;
                solved = Some((half, q1));
            }
            if res <= 4.0 * f64::EPSILON * scale {
                break;
            }
            // Φ(q₁(λ)) ≈ Φ − h²/2 J G⁻¹ Jᵀ δλ
            let Some(delta) = V::solve_leading(&m0, 0.5 * h * h, &r, c) else {
                return Err(not_converged(t, res));
            };
            lambda.add_scaled(1.0, &delta);
        }
        let Some((half, q1)) = solved.filter(|_| best <= 1e-10 * scale) else {
            return Err(not_converged(t, best));
        };
        // p₁ and μ: linear
        let (_, j1) = constraint_jet(phi, tn, &q1, n)?;
        let (_, dp1) = flow(tn, &q1, &half)?;
        let p_star = combine(&half, 0.5 * h, [(1.0, &dp1)]);
        let (w1, m1) = sharp_rows(&q1, &j1, tn)?;
        let v_star = velocity(ham, tn, &q1, &p_star)?;
        let Some(mu) = V::solve_leading(&m1, 1.0, &V::square_mul(&j1, &v_star), c) else {
            return Err(not_converged(tn, f64::INFINITY));
        };
        let p1 = combine(&p_star, -1.0, [(1.0, &V::square_tr_mul(&j1, &mu))]);
        let v1 = combine(&v_star, -1.0, [(1.0, &V::square_mul(&w1, &mu))]);
        core.stats.evaluations += evaluations.replace(0);
        // the acceleration over the step, for the Hermite interpolation of samples
        let mut a1 = v1.clone();
        for (a, v0) in a1.components_mut().iter_mut().zip(s.v.components()) {
            *a = (*a - v0) / h;
        }
        match core.accept(&s, tn, q1, v1, Some(a1), false, None)? {
            Accepted::Next(next) => {
                s = next;
                p = p1;
            }
            Accepted::Stopped | Accepted::Retry => return Ok(()),
        }
    }
    Ok(())
}
