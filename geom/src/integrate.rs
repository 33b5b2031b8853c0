//! Integrators for second-order systems `q'' = a(t, q, q')` on a chart.
//!
//! Two methods, chosen with [`Method`]:
//! - [`Method::Rk4`]: classical fourth-order Runge-Kutta with a fixed step;
//! - [`Method::Dopri5`]: the Dormand-Prince 5(4) embedded pair with error control (FSAL, the
//!   standard step-size controller of Hairer, Nørsett & Wanner, *Solving ODEs I*, II.4).
//!
//! Output is sampled either at every step or on a uniform grid, by Hermite interpolation of
//! position (quintic, from `q, q', q''` at both ends of a step) and velocity (its derivative). An optional
//! [`Projection`] is applied after each step (for example onto a level set, to remove the drift
//! of a constrained motion). A state that goes non-finite, a step size that collapses, or an error
//! from the system itself ends the integration with an [`IntegrateError`] that carries the time.
//!
//! These are written here rather than taken from an ODE crate because the second-order
//! structure, the per-step projection and the fallible right-hand side all need to be expressed
//! directly, on stack-allocated `SVector`s, with no allocation per step.

use crate::error::GeomError;
use nalgebra::SVector;
use std::convert::Infallible;
use std::fmt;

/// A second-order system `q'' = a(t, q, v)` with `v = q'`.
pub trait SecondOrderSystem<const N: usize> {
    /// The error the right-hand side can report (use [`Infallible`] if none).
    type Error: std::error::Error + 'static;

    /// The acceleration `a(t, q, v)`.
    fn acceleration(
        &self,
        t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, Self::Error>;
}

/// A second-order system from an infallible closure `(t, q, v) ↦ a`.
///
/// # Example
/// ```
/// use covariant_geom::integrate::{FnSystem, Method, integrate};
/// use nalgebra::Vector1;
/// // The harmonic oscillator q'' = -q, q(0) = 1, v(0) = 0: q(t) = cos t.
/// let sys = FnSystem(|_t: f64, q: &Vector1<f64>, _v: &Vector1<f64>| -q);
/// let traj = integrate(&sys, &Method::dopri5(1e-10), 0.0, &Vector1::new(1.0), &Vector1::new(0.0), 2.0, None, None).unwrap();
/// assert!((traj.last().1[0] - 2.0f64.cos()).abs() < 1e-8);
/// ```
pub struct FnSystem<F>(pub F);

impl<F, const N: usize> SecondOrderSystem<N> for FnSystem<F>
where
    F: Fn(f64, &SVector<f64, N>, &SVector<f64, N>) -> SVector<f64, N>,
{
    type Error = Infallible;
    #[inline]
    fn acceleration(
        &self,
        t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, Infallible> {
        Ok((self.0)(t, q, v))
    }
}

/// A correction applied to the state after every step (e.g. projection onto a constraint
/// manifold and of the velocity onto its tangent space).
pub trait Projection<const N: usize> {
    /// Corrects `(q, v)` in place.
    fn project(&self, q: &mut SVector<f64, N>, v: &mut SVector<f64, N>) -> Result<(), GeomError>;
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
        }
    }
}

impl<E: std::error::Error + 'static> std::error::Error for IntegrateError<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            IntegrateError::System { source, .. } => Some(source),
            IntegrateError::Projection { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Settings of the adaptive Dormand-Prince 5(4) method.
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

/// An integration method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Classical RK4 with a fixed step (the last step is shortened to land on the horizon).
    Rk4 {
        /// The step size.
        step: f64,
    },
    /// Adaptive Dormand-Prince 5(4).
    Dopri5(Adaptive),
}

impl Method {
    /// Dormand-Prince 5(4) with relative tolerance `rtol`, absolute tolerance `rtol * 1e-2`, and
    /// generous step limits.
    pub fn dopri5(rtol: f64) -> Method {
        Method::Dopri5(Adaptive {
            rtol,
            atol: rtol * 1e-2,
            h0: None,
            h_max: f64::INFINITY,
            h_min: 1e-14,
            max_steps: 10_000_000,
        })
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
#[derive(Clone, Debug, Default)]
pub struct Trajectory<const N: usize> {
    /// Sample times, increasing.
    pub t: Vec<f64>,
    /// Positions `q(tᵢ)`.
    pub q: Vec<SVector<f64, N>>,
    /// Velocities `q'(tᵢ)`.
    pub v: Vec<SVector<f64, N>>,
    /// Accelerations `q''(tᵢ)`.
    pub a: Vec<SVector<f64, N>>,
    /// Counters.
    pub stats: Stats,
}

impl<const N: usize> Trajectory<N> {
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
    pub fn last(&self) -> (f64, SVector<f64, N>, SVector<f64, N>) {
        let i = self.t.len() - 1;
        (self.t[i], self.q[i], self.v[i])
    }

    /// Position and velocity at any `t` in the sampled range, by Hermite interpolation between
    /// neighbouring samples (quintic in position, its derivative in velocity). Outside the range the end
    /// samples are returned.
    pub fn at(&self, t: f64) -> (SVector<f64, N>, SVector<f64, N>) {
        let n = self.t.len();
        if n == 0 {
            return (SVector::zeros(), SVector::zeros());
        }
        if t <= self.t[0] {
            return (self.q[0], self.v[0]);
        }
        if t >= self.t[n - 1] {
            return (self.q[n - 1], self.v[n - 1]);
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
fn hermite<const N: usize>(
    (q0, v0, a0): (&SVector<f64, N>, &SVector<f64, N>, &SVector<f64, N>),
    (q1, v1, a1): (&SVector<f64, N>, &SVector<f64, N>, &SVector<f64, N>),
    h: f64,
    s: f64,
) -> (SVector<f64, N>, SVector<f64, N>) {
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
    let q = q0 * h00
        + v0 * (h * h10)
        + a0 * (h * h * h20)
        + q1 * h01
        + v1 * (h * h11)
        + a1 * (h * h * h21);
    // velocity: the derivative of the quintic (one order more accurate than a cubic in v)
    let d00 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4;
    let d10 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
    let d20 = s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4;
    let d11 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
    let d21 = 1.5 * s2 - 4.0 * s3 + 2.5 * s4;
    let v = (q1 - q0) * (-d00 / h) + v0 * d10 + a0 * (h * d20) + v1 * d11 + a1 * (h * d21);
    (q, v)
}

/// Integrates `q'' = a(t, q, v)` from `(t0, q0, v0)` to `t1 > t0`.
///
/// With `sample_dt = None` every step is recorded; with `Some(dt)` the output is on the grid
/// `t0, t0 + dt, …` (and `t1`), by Hermite interpolation. `projection`, if given, is applied to
/// the initial state and after every accepted step.
///
/// # Errors
/// [`IntegrateError`] with the time reached, for a non-finite state, a collapsed step size, too
/// many steps, a failing right-hand side or projection, or invalid arguments.
#[allow(clippy::too_many_arguments)]
pub fn integrate<S, const N: usize>(
    system: &S,
    method: &Method,
    t0: f64,
    q0: &SVector<f64, N>,
    v0: &SVector<f64, N>,
    t1: f64,
    sample_dt: Option<f64>,
    projection: Option<&dyn Projection<N>>,
) -> Result<Trajectory<N>, IntegrateError<S::Error>>
where
    S: SecondOrderSystem<N> + ?Sized,
{
    if let Some(dt) = sample_dt
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(IntegrateError::InvalidArgument(format!(
            "sample interval must be positive, got {dt}"
        )));
    }
    let mut out = Trajectory::<N>::default();
    let mut k = 0usize;
    let mut sample_error = None;
    let stats = integrate_with(system, method, t0, q0, v0, t1, projection, &mut |step| {
        if out.t.is_empty() {
            out.push(step.t0, step.q0, step.v0, step.a0);
            k = 1;
        }
        match sample_dt {
            None => out.push(step.t1, step.q1, step.v1, step.a1),
            Some(dt) => {
                loop {
                    let ts = t0 + dt * k as f64;
                    if ts >= step.t1 - 1e-12 * dt {
                        break;
                    }
                    let (mut q, mut v) = step.interpolate(ts);
                    if let Some(p) = projection {
                        // interpolants between projected steps leave the level set slightly
                        if let Err(source) = p.project(&mut q, &mut v) {
                            sample_error
                                .get_or_insert(IntegrateError::Projection { t: ts, source });
                        }
                    }
                    // The acceleration at an interpolated sample is interpolated linearly; it is
                    // only used by later Hermite look-ups through [`Trajectory::at`].
                    let s = (ts - step.t0) / (step.t1 - step.t0);
                    let a = step.a0 * (1.0 - s) + step.a1 * s;
                    out.push(ts, &q, &v, &a);
                    k += 1;
                }
                let ts = t0 + dt * k as f64;
                if (ts - step.t1).abs() <= 1e-12 * dt || step.t1 >= t1 {
                    out.push(step.t1, step.q1, step.v1, step.a1);
                    if (ts - step.t1).abs() <= 1e-12 * dt {
                        k += 1;
                    }
                }
            }
        }
    })?;
    if let Some(e) = sample_error {
        return Err(e);
    }
    out.stats = stats;
    Ok(out)
}

impl<const N: usize> Trajectory<N> {
    fn push(&mut self, t: f64, q: &SVector<f64, N>, v: &SVector<f64, N>, a: &SVector<f64, N>) {
        self.t.push(t);
        self.q.push(*q);
        self.v.push(*v);
        self.a.push(*a);
    }
}

/// One accepted step, as passed to the observer of [`integrate_with`].
#[derive(Clone, Copy, Debug)]
pub struct Step<'a, const N: usize> {
    /// Start time.
    pub t0: f64,
    /// State and acceleration at the start.
    pub q0: &'a SVector<f64, N>,
    /// Velocity at the start.
    pub v0: &'a SVector<f64, N>,
    /// Acceleration at the start.
    pub a0: &'a SVector<f64, N>,
    /// End time.
    pub t1: f64,
    /// Position at the end (after projection).
    pub q1: &'a SVector<f64, N>,
    /// Velocity at the end (after projection).
    pub v1: &'a SVector<f64, N>,
    /// Acceleration at the end.
    pub a1: &'a SVector<f64, N>,
}

impl<const N: usize> Step<'_, N> {
    /// Position and velocity at `t ∈ [t0, t1]` by Hermite interpolation.
    pub fn interpolate(&self, t: f64) -> (SVector<f64, N>, SVector<f64, N>) {
        let h = self.t1 - self.t0;
        hermite(
            (self.q0, self.v0, self.a0),
            (self.q1, self.v1, self.a1),
            h,
            (t - self.t0) / h,
        )
    }
}

fn finite<const N: usize>(x: &SVector<f64, N>) -> bool {
    x.iter().all(|c| c.is_finite())
}

/// Integrates like [`integrate`] but hands every accepted step to `observer` instead of
/// recording samples; allocation-free.
///
/// # Errors
/// As [`integrate`].
#[allow(clippy::too_many_arguments)]
pub fn integrate_with<S, const N: usize>(
    system: &S,
    method: &Method,
    t0: f64,
    q0: &SVector<f64, N>,
    v0: &SVector<f64, N>,
    t1: f64,
    projection: Option<&dyn Projection<N>>,
    observer: &mut dyn FnMut(Step<'_, N>),
) -> Result<Stats, IntegrateError<S::Error>>
where
    S: SecondOrderSystem<N> + ?Sized,
{
    if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
        return Err(IntegrateError::InvalidArgument(format!(
            "horizon [{t0}, {t1}] must be finite with t1 > t0"
        )));
    }
    if !(finite(q0) && finite(v0)) {
        return Err(IntegrateError::InvalidArgument(
            "initial state is not finite".into(),
        ));
    }
    let mut q = *q0;
    let mut v = *v0;
    if let Some(p) = projection {
        p.project(&mut q, &mut v)
            .map_err(|source| IntegrateError::Projection { t: t0, source })?;
    }
    let mut stats = Stats::default();
    let eval = |t: f64, q: &SVector<f64, N>, v: &SVector<f64, N>, stats: &mut Stats| {
        stats.evaluations += 1;
        system
            .acceleration(t, q, v)
            .map_err(|source| IntegrateError::System { t, source })
    };
    let mut a = eval(t0, &q, &v, &mut stats)?;
    if !finite(&a) {
        return Err(IntegrateError::NonFinite { t: t0 });
    }
    match *method {
        Method::Rk4 { step } => {
            if !(step.is_finite() && step > 0.0) {
                return Err(IntegrateError::InvalidArgument(format!(
                    "RK4 step must be positive, got {step}"
                )));
            }
            let n_steps = ((t1 - t0) / step).ceil().max(1.0) as usize;
            let mut t = t0;
            for k in 0..n_steps {
                let tn = if k + 1 == n_steps {
                    t1
                } else {
                    t0 + step * (k + 1) as f64
                };
                let h = tn - t;
                let (k1q, k1v) = (v, a);
                let (q2, v2) = (q + k1q * (0.5 * h), v + k1v * (0.5 * h));
                let k2v = eval(t + 0.5 * h, &q2, &v2, &mut stats)?;
                let k2q = v2;
                let (q3, v3) = (q + k2q * (0.5 * h), v + k2v * (0.5 * h));
                let k3v = eval(t + 0.5 * h, &q3, &v3, &mut stats)?;
                let k3q = v3;
                let (q4, v4) = (q + k3q * h, v + k3v * h);
                let k4v = eval(t + h, &q4, &v4, &mut stats)?;
                let k4q = v4;
                let mut qn = q + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
                let mut vn = v + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
                if let Some(p) = projection {
                    p.project(&mut qn, &mut vn)
                        .map_err(|source| IntegrateError::Projection { t: tn, source })?;
                }
                if !(finite(&qn) && finite(&vn)) {
                    return Err(IntegrateError::NonFinite { t });
                }
                let an = eval(tn, &qn, &vn, &mut stats)?;
                if !finite(&an) {
                    return Err(IntegrateError::NonFinite { t });
                }
                stats.accepted += 1;
                observer(Step {
                    t0: t,
                    q0: &q,
                    v0: &v,
                    a0: &a,
                    t1: tn,
                    q1: &qn,
                    v1: &vn,
                    a1: &an,
                });
                (t, q, v, a) = (tn, qn, vn, an);
            }
            Ok(stats)
        }
        Method::Dopri5(opts) => dopri5(&eval, &opts, t0, q, v, a, t1, projection, observer, stats),
    }
}

// Dormand-Prince 5(4) coefficients.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// error coefficients: b - b̂
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// The counted, error-mapped acceleration used by the steppers.
type Eval<'a, E, const N: usize> = dyn Fn(
        f64,
        &SVector<f64, N>,
        &SVector<f64, N>,
        &mut Stats,
    ) -> Result<SVector<f64, N>, IntegrateError<E>>
    + 'a;

#[allow(clippy::too_many_arguments)]
fn dopri5<E, const N: usize>(
    eval: &Eval<'_, E, N>,
    opts: &Adaptive,
    t0: f64,
    mut q: SVector<f64, N>,
    mut v: SVector<f64, N>,
    mut a: SVector<f64, N>,
    t1: f64,
    projection: Option<&dyn Projection<N>>,
    observer: &mut dyn FnMut(Step<'_, N>),
    mut stats: Stats,
) -> Result<Stats, IntegrateError<E>> {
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
            for i in 0..N {
                let sq = scale(q[i], q[i]);
                let sv = scale(v[i], v[i]);
                d0 += (q[i] / sq).powi(2) + (v[i] / sv).powi(2);
                d1 += (v[i] / sq).powi(2) + (a[i] / sv).powi(2);
            }
            let h0 = if d0 < 1e-10 || d1 < 1e-10 {
                1e-6
            } else {
                0.01 * (d0 / d1).sqrt()
            };
            h0.min(span)
        }
    };
    h = h.clamp(opts.h_min, opts.h_max.min(span));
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
        let (k1q, k1v) = (v, a);
        let q2 = q + k1q * (h * A21);
        let v2 = v + k1v * (h * A21);
        let k2v = eval(t + C2 * h, &q2, &v2, &mut stats)?;
        let k2q = v2;
        let q3 = q + (k1q * A31 + k2q * A32) * h;
        let v3 = v + (k1v * A31 + k2v * A32) * h;
        let k3v = eval(t + C3 * h, &q3, &v3, &mut stats)?;
        let k3q = v3;
        let q4 = q + (k1q * A41 + k2q * A42 + k3q * A43) * h;
        let v4 = v + (k1v * A41 + k2v * A42 + k3v * A43) * h;
        let k4v = eval(t + C4 * h, &q4, &v4, &mut stats)?;
        let k4q = v4;
        let q5 = q + (k1q * A51 + k2q * A52 + k3q * A53 + k4q * A54) * h;
        let v5 = v + (k1v * A51 + k2v * A52 + k3v * A53 + k4v * A54) * h;
        let k5v = eval(t + C5 * h, &q5, &v5, &mut stats)?;
        let k5q = v5;
        let q6 = q + (k1q * A61 + k2q * A62 + k3q * A63 + k4q * A64 + k5q * A65) * h;
        let v6 = v + (k1v * A61 + k2v * A62 + k3v * A63 + k4v * A64 + k5v * A65) * h;
        let k6v = eval(t + h, &q6, &v6, &mut stats)?;
        let k6q = v6;
        let qn = q + (k1q * B1 + k3q * B3 + k4q * B4 + k5q * B5 + k6q * B6) * h;
        let vn = v + (k1v * B1 + k3v * B3 + k4v * B4 + k5v * B5 + k6v * B6) * h;
        let k7v = eval(t + h, &qn, &vn, &mut stats)?;
        let k7q = vn;
        let eq = (k1q * E1 + k3q * E3 + k4q * E4 + k5q * E5 + k6q * E6 + k7q * E7) * h;
        let ev = (k1v * E1 + k3v * E3 + k4v * E4 + k5v * E5 + k6v * E6 + k7v * E7) * h;
        let mut err = 0.0;
        for i in 0..N {
            err += (eq[i] / scale(q[i], qn[i])).powi(2) + (ev[i] / scale(v[i], vn[i])).powi(2);
        }
        let err = (err / (2 * N) as f64).sqrt();
        if !err.is_finite() {
            // a stage went non-finite: retry with a much smaller step
            stats.rejected += 1;
            h *= 0.1;
            if h < opts.h_min {
                return Err(IntegrateError::NonFinite { t });
            }
            last_rejected = true;
            continue;
        }
        if err <= 1.0 {
            let tn = if last { t1 } else { t + h };
            let (mut qn, mut vn, mut an) = (qn, vn, k7v);
            if let Some(p) = projection {
                p.project(&mut qn, &mut vn)
                    .map_err(|source| IntegrateError::Projection { t: tn, source })?;
                an = eval(tn, &qn, &vn, &mut stats)?;
            }
            if !(finite(&qn) && finite(&vn) && finite(&an)) {
                return Err(IntegrateError::NonFinite { t });
            }
            stats.accepted += 1;
            observer(Step {
                t0: t,
                q0: &q,
                v0: &v,
                a0: &a,
                t1: tn,
                q1: &qn,
                v1: &vn,
                a1: &an,
            });
            (t, q, v, a) = (tn, qn, vn, an);
            let mut fac = 0.9 * err.max(1e-10).powf(-0.2);
            fac = fac.clamp(0.2, 10.0);
            if last_rejected {
                fac = fac.min(1.0);
            }
            last_rejected = false;
            h = (h * fac).min(opts.h_max);
        } else {
            stats.rejected += 1;
            last_rejected = true;
            h *= (0.9 * err.powf(-0.2)).max(0.2);
            if h < opts.h_min {
                return Err(IntegrateError::StepSizeCollapsed { t, h });
            }
        }
    }
    Ok(stats)
}
