//! The Riemannian logarithm and the distance, by shooting.
//!
//! `log_q(p)` is an initial velocity `v` of a geodesic from `q` that reaches `p` at `t = 1`:
//! a root of `F(v) = exp_q(v) − p`. It is found by Newton's method on `F`, whose Jacobian
//! `d(exp_q)_v` comes from Jacobi fields ([`crate::jacobi::exp_with_differential`]), with a
//! backtracking line search on `|F|`; once the residual is small the last differential is kept
//! (chord steps, each one exponential at the full tolerance, without Jacobi fields). The root
//! found depends on the initial guess (the second-order inverse of `exp`, `Δ + ½ Γ_q(Δ, Δ)`
//! with `Δ = p − q`, unless given): from there it is the geodesic Newton converges
//! to, which is the minimizing one when `p` is well inside the injectivity radius of `q`.
//!
//! The residual is taken in raw chart coordinates: with angle coordinates, give the target's
//! representative near the expected endpoint (e.g. `q + chart.difference(p, q)`).
//!
//! Failure modes, each a typed error:
//! - [`GeomError::ConjugatePoint`]: the differential of `exp_q` is singular at the velocity
//!   tried (`p` is conjugate to `q` along that geodesic, e.g. the antipode on a sphere), so the
//!   Newton step is undefined;
//! - [`GeomError::NotConverged`] with the best velocity found, when the iteration budget is
//!   spent (e.g. `p` beyond a cut locus that Newton cannot cross from the guess);
//! - errors of the metric or of the integration along a trial geodesic.

use crate::connection::exp;
use crate::error::GeomError;
use crate::jacobi::{exp_with_differential, first_conjugate_point, integration_error};
use crate::metric::Metric;
use crate::scalar::Lu;
use nalgebra::SVector;

/// Settings of [`log`] and [`distance`]. The iteration is an inexact Newton method: while the
/// residual is large the geodesics are integrated at a looser tolerance (down to `1e-6`),
/// tightening to `rtol` as it falls, and the answer is always confirmed at `rtol`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogOptions {
    /// Relative tolerance of each geodesic integration.
    pub rtol: f64,
    /// Stop when `|exp_q(v) − p|_∞ ≤ tol · (1 + |p|_∞)`.
    pub tol: f64,
    /// Most Newton iterations.
    pub max_iterations: usize,
    /// A differential of `exp_q` whose LU pivots span a ratio below this is singular (keep it
    /// above `jacobian_tol`: below that a pivot cannot be told from zero).
    pub singular_ratio: f64,
    /// Accuracy of the Jacobi fields that give Newton's Jacobian (it sets the convergence
    /// rate, not the accuracy of the result).
    pub jacobian_tol: f64,
}

impl Default for LogOptions {
    /// `rtol = 1e-12`, `tol = 1e-12`, 30 iterations, singular below a pivot ratio `1e-6`,
    /// Jacobian to `1e-7`.
    fn default() -> Self {
        LogOptions {
            rtol: 1e-12,
            tol: 1e-12,
            max_iterations: 30,
            singular_ratio: 1e-6,
            jacobian_tol: 1e-7,
        }
    }
}

/// `log_q(p)`: the initial velocity of a geodesic from `q` reaching `p` at `t = 1`, by Newton
/// shooting from the second-order guess `Δ + ½ Γ_q(Δ, Δ)`, `Δ = p − q` (see the module docs).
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
/// See the module docs: [`GeomError::ConjugatePoint`], [`GeomError::NotConverged`] (carrying
/// the best estimate), or an error of the metric along a trial geodesic.
pub fn log<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
    options: &LogOptions,
) -> Result<SVector<f64, N>, GeomError> {
    log_from(metric, q, p, &second_order_guess(metric, q, p), options)
}

/// [`log`] from the initial guess `guess` (e.g. a closed-form approximation, or the previous
/// solution along a path of targets).
///
/// # Errors
/// As [`log`].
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
    let scale = 1.0 + p.amax();
    // Inexact Newton: while the residual r is large, the trial geodesics are integrated with
    // their Jacobi fields at a tolerance near what a quadratically convergent step needs
    // (1e-2 r², from 1e-6 down), or at `rtol` once the quadratic rate predicts the chord
    // regime after the step; once the tolerance reaches `rtol` (the point re-integrated at
    // `rtol` if it was shot looser) the remaining steps are chord steps (the last differential
    // kept, exponentials only).
    let rtol_for = |residual: f64| (1e-2 * residual * residual / scale).clamp(options.rtol, 1e-6);
    let mut v = *guess;
    let mut used = 1e-6;
    let (mut x, mut d) = exp_with_differential(metric, q, &v, used, options.jacobian_tol)?;
    let mut residual = (x - p).amax();
    // the residual before the last full Newton step, for the convergence rate
    let mut previous: Option<f64> = None;
    let full_exp =
        |w: &SVector<f64, N>| exp(metric, q, w, options.rtol).map_err(|e| integration_error(e, q));
    for iteration in 0..options.max_iterations {
        let near = residual <= options.tol * scale || rtol_for(residual) <= options.rtol;
        if near && used > options.rtol {
            // the residual at the full accuracy (the differential is not needed for that)
            used = options.rtol;
            x = full_exp(&v)?;
            residual = (x - p).amax();
        }
        if residual <= options.tol * scale && used <= options.rtol {
            return Ok(polish(&v, &x, p, &d, options));
        }
        let lu = Lu::new(&d);
        let step = match lu.solve(&(x - p)) {
            Some(s) if lu.pivot_ratio() > options.singular_ratio => s,
            _ => {
                // singular differential: locate the conjugate point on the geodesic tried
                let t = first_conjugate_point(metric, q, &v, 1.0 + 1e-6, options.rtol)?
                    .unwrap_or(1.0)
                    .min(1.0);
                return Err(GeomError::ConjugatePoint {
                    q: q.iter().copied().collect(),
                    v: v.iter().copied().collect(),
                    t,
                });
            }
        };
        // backtracking on |F|: full Newton steps near the root, shorter ones far from it
        let mut lambda = 1.0;
        let mut accepted = false;
        // Newton's residual falls as r ↦ K r², with K measured on the last step: if the one
        // predicted for this step is already in the chord regime, shoot at the full `rtol` now
        // (the Jacobi fields' cost barely depends on it), so that the residual found needs no
        // re-integration to be confirmed.
        // near the root: chord steps, one exponential each without Jacobi fields
        let chord = rtol_for(residual) <= options.rtol;
        let predicted = previous.map(|r0: f64| residual * residual * residual / (r0 * r0));
        let rtol = match predicted {
            Some(r) if rtol_for(r) <= options.rtol => options.rtol,
            _ => rtol_for(residual),
        };
        for _ in 0..12 {
            let trial = v - step * lambda;
            let shot = if chord {
                full_exp(&trial).map(|xt| (xt, d))
            } else {
                exp_with_differential(metric, q, &trial, rtol, options.jacobian_tol)
            };
            if let Ok((xt, dt)) = shot {
                let rt = (xt - p).amax();
                if rt < residual || rt <= options.tol * scale {
                    previous = (lambda == 1.0 && !chord).then_some(residual);
                    (v, x, d, residual, used) = (trial, xt, dt, rt, rtol);
                    accepted = true;
                    break;
                }
            }
            lambda *= 0.5;
        }
        if !accepted {
            return Err(not_converged(iteration + 1, residual, &v));
        }
    }
    if residual <= options.tol * scale && used <= options.rtol {
        return Ok(polish(&v, &x, p, &d, options));
    }
    Err(not_converged(options.max_iterations, residual, &v))
}

/// The converged `v` with the last Newton (chord) correction `d⁻¹ (exp_q(v) − p)` applied: free
/// (no integration) and, in the quadratic regime the stopping test certifies, a reduction of
/// the error by the relative accuracy of `d`; `v` itself if `d` is singular.
fn polish<const N: usize>(
    v: &SVector<f64, N>,
    x: &SVector<f64, N>,
    p: &SVector<f64, N>,
    d: &nalgebra::SMatrix<f64, N, N>,
    options: &LogOptions,
) -> SVector<f64, N> {
    let lu = Lu::new(d);
    match lu.solve(&(x - p)) {
        Some(s) if lu.pivot_ratio() > options.singular_ratio => v - s,
        _ => *v,
    }
}

/// The initial guess of [`log`]: the inverse of the second-order expansion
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

#[cold]
fn not_converged<const N: usize>(
    iterations: usize,
    residual: f64,
    v: &SVector<f64, N>,
) -> GeomError {
    GeomError::NotConverged {
        what: "logarithm (Newton shooting on exp)",
        iterations,
        residual,
        estimate: v.iter().copied().collect(),
    }
}

/// The Riemannian distance `d(q, p) = |log_q(p)|_g`: the length of the geodesic [`log`] finds,
/// which is the distance when that geodesic is minimizing (`p` inside the injectivity radius
/// of `q`; on a complete manifold, whenever the guess lies in the basin of the minimizer).
///
/// # Example
/// ```
/// use covariant_geom::{log::{LogOptions, distance}, spaces::PoincareHalfPlane};
/// use nalgebra::Vector2;
/// let (q, p) = (Vector2::new(0.0, 1.0), Vector2::new(1.0, 2.0));
/// let d = distance(&PoincareHalfPlane, &q, &p, &LogOptions::default()).unwrap();
/// assert!((d - (1.0f64 + 2.0 / 4.0).acosh()).abs() < 1e-10); // arccosh(1 + |Δ|²/(2 y y'))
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
