//! The Riemannian logarithm and the distance: closed forms where a space has one, and a
//! globalized shooting solver for every metric.
//!
//! [`log`] and [`distance`] take the closed form of a space that has one
//! ([`Metric::closed_form_log`]: Euclidean space, the flat torus and circle, the hyperbolic
//! half-plane, the sphere in spherical coordinates), and otherwise shoot ([`shooting_log`], also
//! callable by name on any metric).
//!
//! # The shooting solver
//!
//! `log_q(p)` is an initial velocity `v` of a geodesic from `q` that reaches `p` at `t = 1`: a
//! root of `F(v) = exp_q(v) − p`. Newton's method on `F` takes its Jacobian `d(exp_q)_v` from
//! Jacobi fields ([`crate::jacobi::exp_with_differential`]), with a backtracking line search
//! on the residual and a trust region on the geodesic's length (a step may at most double
//! `|v|_g`, so that no absurdly long geodesic is shot); once the residual is small the last
//! differential is kept (chord steps, one exponential each at the full tolerance, without
//! Jacobi fields).
//!
//! Newton is tried first straight from the guess (default: the second-order inverse of `exp`,
//! `Δ + ½ Γ_q(Δ, Δ)` with `Δ = p − q`, unless given). If that fails (its line search stalls,
//! the differential is singular at an iterate, a trial geodesic leaves the chart), the solver
//! is globalized by **continuation in the target**: it solves for the targets
//! `p(s) = q + s (p − q)` along the coordinate segment from `q` (where `v = 0`) to `p`, each
//! solve warm-started by the tangent predictor `v(s) + d(exp_q)⁻¹ (p(s′) − p(s))`, doubling
//! the step `s′ − s` after each success and halving it after each failure. The solution it
//! follows is the branch of geodesics that starts at `v = 0`: the minimizing geodesic for as
//! long as no target on the segment lies past the cut locus of `q`.
//!
//! Each component `i` of the residual is held to `tol · (1 + |pᵢ − qᵢ|) + 4 ε |pᵢ|`: relative
//! to the displacement, absolute, and the round-off of `p`'s own representation, so that an
//! offset of a cyclic coordinate neither loosens nor tightens it. The residual is taken in raw
//! chart coordinates: with angle coordinates, give the target's representative that the
//! geodesic reaches (e.g. `q + chart.difference(p, q)` for a short geodesic). The closed forms
//! take the point itself, whatever its representative, and return the minimizing geodesic.
//!
//! Failure modes, each a typed error, only where the problem has no solution the solver can
//! reach:
//! - [`GeomError::ConjugatePoint`]: the continuation stalls at a target conjugate to `q` along
//!   the geodesic followed (e.g. the antipode on a sphere): the differential of `exp_q` is
//!   singular there and the branch cannot be continued;
//! - [`GeomError::OutsideDomain`]: the geodesics towards `p` leave the chart (where the chart
//!   ends: shoot on an atlas, [`crate::spaces::TwoChartAtlas::shooting_log`]);
//! - [`GeomError::NotConverged`] with the best velocity found, saying why (the iteration budget
//!   spent, or the continuation stalled without a conjugate point in sight) and what to try;
//! - errors of the metric along a trial geodesic.

use crate::connection::exp;
use crate::error::GeomError;
use crate::jacobi::{exp_with_differential, first_conjugate_point, integration_error};
use crate::metric::Metric;
use crate::scalar::Lu;
use nalgebra::{SMatrix, SVector};

/// Settings of [`log`], [`shooting_log`] and [`distance`]. The iteration is an inexact Newton
/// method: while the residual is large the geodesics are integrated at a looser tolerance (down
/// to `1e-6`), tightening to `rtol` as it falls, and the answer is always confirmed at `rtol`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogOptions {
    /// Relative tolerance of each geodesic integration.
    pub rtol: f64,
    /// Stop when every component of `exp_q(v) − p` is within `tol · (1 + |pᵢ − qᵢ|)` (plus the
    /// round-off `4 ε |pᵢ|` of `p` itself).
    pub tol: f64,
    /// Most Newton iterations in all, over the direct attempt and every continuation step
    /// (each iteration shoots one geodesic with its Jacobi fields, plus the trial points of its
    /// line search).
    pub max_iterations: usize,
    /// A differential of `exp_q` whose LU pivots span a ratio below this is singular (keep it
    /// above `jacobian_tol`: below that a pivot cannot be told from zero).
    pub singular_ratio: f64,
    /// Accuracy of the Jacobi fields that give Newton's Jacobian (it sets the convergence
    /// rate, not the accuracy of the result).
    pub jacobian_tol: f64,
    /// The continuation gives up when its step in `s ∈ [0, 1]` falls below this.
    pub min_continuation_step: f64,
}

impl Default for LogOptions {
    /// `rtol = 1e-12`, `tol = 1e-12`, 300 iterations, singular below a pivot ratio `1e-6`,
    /// Jacobian to `1e-7`, continuation steps down to `2⁻¹⁴ ≈ 6e-5`.
    fn default() -> Self {
        LogOptions {
            rtol: 1e-12,
            tol: 1e-12,
            max_iterations: 300,
            singular_ratio: 1e-6,
            jacobian_tol: 1e-7,
            min_continuation_step: 1.0 / 16384.0,
        }
    }
}

/// `log_q(p)`: the closed form of the space if it has one ([`Metric::closed_form_log`], the
/// minimizing geodesic), else the initial velocity of a geodesic from `q` reaching `p` at
/// `t = 1` by the globalized shooting solver ([`shooting_log`], see the module docs).
///
/// # Example
/// ```
/// use covariant_geom::{connection::exp, log::{LogOptions, log}, spaces::EmbeddedTorus};
/// use nalgebra::Vector2;
/// let torus = EmbeddedTorus::new(2.0, 1.0);
/// let (q, v) = (Vector2::new(0.3, 0.2), Vector2::new(0.6, 0.9));
/// let p = exp(&torus, &q, &v, 1e-13).unwrap();
/// let w = log(&torus, &q, &p, &LogOptions::default()).unwrap();
/// assert!((w - v).norm() < 1e-10);
/// ```
///
/// # Errors
/// The closed form's error (e.g. antipodal points on the sphere), or as [`shooting_log`].
pub fn log<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
    options: &LogOptions,
) -> Result<SVector<f64, N>, GeomError> {
    match metric.closed_form_log(q, p) {
        Some(closed) => closed,
        None => shooting_log(metric, q, p, options),
    }
}

/// `log_q(p)` by the globalized shooting solver, whether or not the space has a closed form:
/// Newton from the second-order guess `Δ + ½ Γ_q(Δ, Δ)`, `Δ = p − q`, then continuation in the
/// target if that fails (see the module docs).
///
/// # Example
/// ```
/// use covariant_geom::{log::{LogOptions, shooting_log}, spaces::PoincareHalfPlane};
/// use nalgebra::Vector2;
/// // far from the boundary's scale: Newton straight from Δ stalls, the continuation does not
/// let (q, p) = (Vector2::new(0.0, 0.2), Vector2::new(1.5, 2.5));
/// let v = shooting_log(&PoincareHalfPlane, &q, &p, &LogOptions::default()).unwrap();
/// assert!((v - PoincareHalfPlane.log(&q, &p)).norm() < 1e-9);
/// ```
///
/// # Errors
/// See the module docs: [`GeomError::ConjugatePoint`], [`GeomError::OutsideDomain`],
/// [`GeomError::NotConverged`] (carrying the best estimate and saying why), or an error of the
/// metric along a trial geodesic.
pub fn shooting_log<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
    options: &LogOptions,
) -> Result<SVector<f64, N>, GeomError> {
    log_from(metric, q, p, &second_order_guess(metric, q, p), options)
}

/// [`shooting_log`] from the initial guess `guess` (e.g. a closed-form approximation, or the
/// previous solution along a path of targets): Newton from `guess` first, continuation from `q`
/// if that fails.
///
/// # Errors
/// As [`shooting_log`].
pub fn log_from<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
    guess: &SVector<f64, N>,
    options: &LogOptions,
) -> Result<SVector<f64, N>, GeomError> {
    if !(q
        .iter()
        .chain(p.iter())
        .chain(guess.iter())
        .all(|x| x.is_finite()))
    {
        return Err(GeomError::NonFinite {
            what: "logarithm arguments",
            q: q.iter().copied().collect(),
        });
    }
    if !(options.rtol > 0.0
        && options.tol > 0.0
        && options.jacobian_tol > 0.0
        && options.min_continuation_step > 0.0
        && options.min_continuation_step <= 1.0)
    {
        return Err(GeomError::InvalidArgument {
            name: "options",
            reason: format!(
                "rtol, tol and jacobian_tol must be positive and min_continuation_step in \
                 (0, 1], got {options:?}"
            ),
        });
    }
    let mut solver = Shooter {
        metric,
        q,
        options,
        iterations: 0,
    };
    // the per-component tolerance on the final target
    let tol = SVector::<f64, N>::from_fn(|i, _| {
        options.tol * (1.0 + (p[i] - q[i]).abs()) + 4.0 * f64::EPSILON * p[i].abs()
    });
    // 1. Newton straight from the guess (a good guess converges in a few steps)
    let direct = solver.newton(p, guess, &tol, options.rtol, DIRECT_ITERATIONS);
    let failure = match direct {
        Ok(shot) => return Ok(shot.polished(p, options)),
        Err(f) => f,
    };
    if solver.iterations >= options.max_iterations {
        return Err(budget_spent(solver.iterations, failure.residual, guess));
    }
    // 2. continuation along p(s) = q + s (p − q), from v = 0 (exp_q(0) = q, d(exp_q)_0 = I)
    let target = |s: f64| if s >= 1.0 { *p } else { q + (p - q) * s };
    // intermediate targets are solved loosely: they only seed the next predictor
    let loose = SVector::<f64, N>::from_fn(|i, _| {
        options.tol.max(1e-8) * (1.0 + (p[i] - q[i]).abs()) + 4.0 * f64::EPSILON * p[i].abs()
    });
    let loose_rtol = options.rtol.max(1e-9);
    let (mut s_done, mut v_done, mut d_done) =
        (0.0, SVector::<f64, N>::zeros(), SMatrix::identity());
    let mut ds = 0.5;
    // consecutive steps whose trial geodesics left the chart
    let mut outside = 0;
    loop {
        let s = if s_done + ds >= 1.0 - 1e-12 {
            1.0
        } else {
            s_done + ds
        };
        let ps = target(s);
        let predictor = match Lu::new(&d_done).solve(&(ps - target(s_done))) {
            Some(dv) => v_done + dv,
            None => v_done,
        };
        let final_target = s == 1.0;
        let attempt = if final_target {
            solver.newton(p, &predictor, &tol, options.rtol, FINAL_ITERATIONS)
        } else {
            solver.newton(&ps, &predictor, &loose, loose_rtol, STEP_ITERATIONS)
        };
        match attempt {
            Ok(shot) if final_target => return Ok(shot.polished(p, options)),
            Ok(shot) => {
                (s_done, v_done, d_done) = (s, shot.v, shot.d);
                ds = (2.0 * ds).min(1.0 - s_done);
                outside = 0;
            }
            Err(last) => {
                if let FailureKind::Integration(GeomError::OutsideDomain { .. }) = last.kind {
                    outside += 1;
                } else {
                    outside = 0;
                }
                if solver.iterations >= options.max_iterations {
                    let residual = (solver.full_exp(&v_done).unwrap_or(*q) - p).amax();
                    return Err(budget_spent(solver.iterations, residual, &v_done));
                }
                ds *= 0.5;
                // the chart's boundary is in the way if even an eighth of the step leaves it
                if ds < options.min_continuation_step || outside >= OUTSIDE_IN_A_ROW {
                    return Err(solver.stalled(s_done, &v_done, &d_done, p, last));
                }
            }
        }
    }
}

/// Continuation steps in a row whose geodesics leave the chart before the boundary is reported
/// ([`GeomError::OutsideDomain`]): the step was halved three times and the chart still ends on
/// the way.
const OUTSIDE_IN_A_ROW: usize = 4;
/// Newton iterations of the direct attempt from the guess.
const DIRECT_ITERATIONS: usize = 10;
/// Newton iterations of one intermediate continuation step (the predictor is close).
const STEP_ITERATIONS: usize = 8;
/// Newton iterations on the final target after the continuation.
const FINAL_ITERATIONS: usize = 20;
/// Trial points of the line search (steps `1, ½, …, 2⁻⁵`): a Newton direction that needs a
/// shorter step is left to the continuation, which moves the target instead (cheaper than
/// shooting ever shorter trials of a poor direction, each a whole geodesic).
const LINE_SEARCH_TRIALS: usize = 6;

/// A converged shot: the velocity, its end point `exp_q(v)` at the full tolerance, and the
/// (last computed) differential of `exp_q` near `v`.
struct Shot<const N: usize> {
    v: SVector<f64, N>,
    x: SVector<f64, N>,
    d: SMatrix<f64, N, N>,
}

impl<const N: usize> Shot<N> {
    /// The converged `v` with the last Newton (chord) correction `d⁻¹ (exp_q(v) − p)` applied:
    /// free (no integration) and, in the quadratic regime the stopping test certifies, a
    /// reduction of the error by the relative accuracy of `d`; `v` itself if `d` is singular.
    fn polished(&self, p: &SVector<f64, N>, options: &LogOptions) -> SVector<f64, N> {
        let lu = Lu::new(&self.d);
        match lu.solve(&(self.x - p)) {
            Some(s) if lu.pivot_ratio() > options.singular_ratio => self.v - s,
            _ => self.v,
        }
    }
}

/// Why one Newton solve failed, and the scaled residual it had reached.
struct Failure {
    kind: FailureKind,
    /// `max |exp_q(v) − target|` at the last iterate.
    residual: f64,
}

enum FailureKind {
    /// No step of the line search reduced the residual.
    Stalled,
    /// The iteration limit of this solve (or the whole budget) was reached.
    Budget,
    /// The differential was singular at an iterate.
    Singular,
    /// A geodesic could not be integrated (the error of the last one tried).
    Integration(GeomError),
}

/// The state of one shooting solve: the metric, the base point and the iterations spent.
struct Shooter<'a, G: ?Sized, const N: usize> {
    metric: &'a G,
    q: &'a SVector<f64, N>,
    options: &'a LogOptions,
    iterations: usize,
}

impl<G: Metric<N> + ?Sized, const N: usize> Shooter<'_, G, N> {
    fn full_exp(&self, w: &SVector<f64, N>) -> Result<SVector<f64, N>, GeomError> {
        exp(self.metric, self.q, w, self.options.rtol).map_err(|e| integration_error(e, self.q))
    }

    /// Newton on `exp_q(v) = target` from `guess`, to the per-component tolerance `tol`
    /// (confirmed at the integration tolerance `rtol`), in at most `max_iter` iterations.
    fn newton(
        &mut self,
        target: &SVector<f64, N>,
        guess: &SVector<f64, N>,
        tol: &SVector<f64, N>,
        rtol: f64,
        max_iter: usize,
    ) -> Result<Shot<N>, Failure> {
        let (metric, q, options) = (self.metric, self.q, self.options);
        let span = 1.0 + (target - q).amax();
        // Inexact Newton: while the residual r is large, the trial geodesics are integrated with
        // their Jacobi fields at a tolerance near what a quadratically convergent step needs
        // (1e-2 r², from 1e-6 down), or at `rtol` once the quadratic rate predicts the chord
        // regime after the step; once the tolerance reaches `rtol` (the point re-integrated at
        // `rtol` if it was shot looser) the remaining steps are chord steps (the last
        // differential kept, exponentials only).
        let rtol_for = |residual: f64| (1e-2 * residual * residual / span).clamp(rtol, 1e-6);
        let scaled = |x: &SVector<f64, N>| {
            (0..N).fold(0.0f64, |m, i| m.max((x[i] - target[i]).abs() / tol[i]))
        };
        let shoot = |w: &SVector<f64, N>, r: f64| {
            exp_with_differential(metric, q, w, r, options.jacobian_tol)
        };
        let full =
            |w: &SVector<f64, N>| exp(metric, q, w, rtol).map_err(|e| integration_error(e, q));
        let fail = |kind, x: &SVector<f64, N>| Failure {
            kind,
            residual: (x - target).amax(),
        };
        let riemannian = G::SIGNATURE.is_riemannian();
        let mut v = *guess;
        let mut used = 1e-6;
        self.iterations += 1;
        let (mut x, mut d) = shoot(&v, used).map_err(|e| Failure {
            kind: FailureKind::Integration(e),
            residual: f64::INFINITY,
        })?;
        let mut rho = scaled(&x);
        // the residual before the last full Newton step, for the convergence rate
        let mut previous: Option<f64> = None;
        for _ in 0..max_iter {
            let ra = (x - target).amax();
            let near = rho <= 1.0 || rtol_for(ra) <= rtol;
            if near && used > rtol {
                // the residual at the full accuracy (the differential is not needed for that)
                used = rtol;
                x = full(&v).map_err(|e| Failure {
                    kind: FailureKind::Integration(e),
                    residual: ra,
                })?;
                rho = scaled(&x);
            }
            if rho <= 1.0 && used <= rtol {
                return Ok(Shot { v, x, d });
            }
            if self.iterations >= options.max_iterations {
                return Err(fail(FailureKind::Budget, &x));
            }
            self.iterations += 1;
            let ra = (x - target).amax();
            let lu = Lu::new(&d);
            let step = match lu.solve(&(x - target)) {
                Some(s) if lu.pivot_ratio() > options.singular_ratio => s,
                _ => return Err(fail(FailureKind::Singular, &x)),
            };
            // the trust region on the geodesic's length: a step may at most double |v|_g
            // (or reach the length of the coordinate displacement, from v = 0)
            let mut lambda = 1.0;
            if riemannian {
                let radius = 2.0 * metric.norm(q, &v) + metric.norm(q, &(target - q));
                let length = metric.norm(q, &step);
                if length > radius && length.is_finite() {
                    lambda = radius / length;
                }
            }
            // Newton's residual falls as r ↦ K r², with K measured on the last step: if the
            // one predicted for this step is already in the chord regime, shoot at the full
            // `rtol` now (the Jacobi fields' cost barely depends on it), so that the residual
            // found needs no re-integration to be confirmed.
            // near the root: chord steps, one exponential each without Jacobi fields
            let chord = rtol_for(ra) <= rtol;
            let predicted = previous.map(|r0: f64| ra * ra * ra / (r0 * r0));
            let r_next = match predicted {
                Some(r) if rtol_for(r) <= rtol => rtol,
                _ => rtol_for(ra),
            };
            let mut accepted = false;
            let mut error = None;
            for _ in 0..LINE_SEARCH_TRIALS {
                let trial = v - step * lambda;
                let shot = if chord {
                    full(&trial).map(|xt| (xt, d))
                } else {
                    shoot(&trial, r_next)
                };
                match shot {
                    Ok((xt, dt)) => {
                        let rt = scaled(&xt);
                        if rt < rho || rt <= 1.0 {
                            previous = (lambda == 1.0 && !chord).then_some(ra);
                            (v, x, d, rho, used) = (trial, xt, dt, rt, r_next);
                            accepted = true;
                            break;
                        }
                    }
                    Err(e) => error = Some(e),
                }
                lambda *= 0.5;
            }
            if !accepted {
                let kind = match error {
                    Some(e) => FailureKind::Integration(e),
                    None => FailureKind::Stalled,
                };
                return Err(fail(kind, &x));
            }
        }
        if rho <= 1.0 && used <= rtol {
            return Ok(Shot { v, x, d });
        }
        Err(fail(FailureKind::Budget, &x))
    }

    /// The error of a continuation that stalled at `s_done` (last solved velocity `v_done`,
    /// differential `d_done` there) after the failure `last`.
    #[cold]
    fn stalled(
        &self,
        s_done: f64,
        v_done: &SVector<f64, N>,
        d_done: &SMatrix<f64, N, N>,
        p: &SVector<f64, N>,
        last: Failure,
    ) -> GeomError {
        let (metric, q, options) = (self.metric, self.q, self.options);
        // a conjugate point on the branch: the differential degenerates as s → s_done, and the
        // geodesic to the last target solved meets a conjugate point just past its end
        let lu = Lu::new(d_done);
        let degenerate = matches!(last.kind, FailureKind::Singular) || lu.pivot_ratio() < 1e-3;
        if degenerate && s_done > 0.0 {
            let reach = (1.5 / s_done).min(4.0);
            if let Ok(Some(t)) = first_conjugate_point(metric, q, v_done, reach, options.rtol) {
                return GeomError::ConjugatePoint {
                    q: q.iter().copied().collect(),
                    v: v_done.iter().copied().collect(),
                    t,
                };
            }
        }
        if let FailureKind::Integration(e) = last.kind
            && (matches!(e, GeomError::OutsideDomain { .. }) || s_done == 0.0)
        {
            return e;
        }
        let residual = (self.full_exp(v_done).unwrap_or(*q) - p).amax();
        GeomError::NotConverged {
            what: "the logarithm by shooting (the continuation from q towards p stalled: \
                   Newton's line search found no descent even with the target moved \
                   LogOptions::min_continuation_step along the way, with no conjugate point \
                   or chart boundary in sight; the estimate is the velocity to the last target \
                   reached. Check that a geodesic from q reaches this representative of p in \
                   the chart, or give a guess nearer the answer with log_from)",
            iterations: self.iterations,
            residual,
            estimate: v_done.iter().copied().collect(),
        }
    }
}

/// The error of a spent iteration budget.
#[cold]
fn budget_spent<const N: usize>(
    iterations: usize,
    residual: f64,
    v: &SVector<f64, N>,
) -> GeomError {
    GeomError::NotConverged {
        what: "the logarithm by shooting (its budget of LogOptions::max_iterations Newton \
               iterations ran out before the target was reached; raise max_iterations, or give \
               a guess nearer the answer with log_from)",
        iterations,
        residual,
        estimate: v.iter().copied().collect(),
    }
}

/// The initial guess of [`shooting_log`]: the inverse of the second-order expansion
/// `exp_q(v) = q + v − ½ Γ_q(v, v) + O(|v|³)`, i.e. `Δ + ½ Γ_q(Δ, Δ)` with `Δ = p − q`, kept
/// only while the correction is small against `Δ` (a fraction `1/4` in the max norm); `Δ`
/// otherwise.
fn second_order_guess<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
) -> SVector<f64, N> {
    let delta = p - q;
    match crate::LeviCivita::at(metric, q) {
        Ok(lc) => {
            let correction = lc.gamma_vv(&delta) * 0.5;
            if correction.amax() <= 0.25 * delta.amax() {
                delta + correction
            } else {
                delta
            }
        }
        Err(_) => delta,
    }
}

/// The Riemannian distance `d(q, p) = |log_q(p)|_g`: by the closed form of a space that has
/// one, else the length of the geodesic [`shooting_log`] finds, which is the distance when that
/// geodesic is minimizing (`p` inside the injectivity radius of `q`, or reached by the
/// continuation from `q` without crossing the cut locus).
///
/// # Example
/// ```
/// use covariant_geom::{log::{LogOptions, distance}, spaces::PoincareHalfPlane};
/// use nalgebra::Vector2;
/// let (q, p) = (Vector2::new(0.0, 1.0), Vector2::new(1.0, 2.0));
/// let d = distance(&PoincareHalfPlane, &q, &p, &LogOptions::default()).unwrap();
/// assert!((d - (1.0f64 + 2.0 / 4.0).acosh()).abs() < 1e-12); // arccosh(1 + |Δ|²/(2 y y'))
/// ```
///
/// # Errors
/// [`GeomError::NotRiemannian`] for a metric with negative directions (there is no distance),
/// otherwise as [`log`].
pub fn distance<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
    options: &LogOptions,
) -> Result<f64, GeomError> {
    if !G::SIGNATURE.is_riemannian() {
        return Err(GeomError::NotRiemannian {
            what: "distance",
            negative: G::SIGNATURE.negative,
        });
    }
    let v = log(metric, q, p, options)?;
    Ok(metric.norm(q, &v))
}
