//! Preimages `x⁻¹(x_d)` of a tool target, singular points and regular values (Section 2.B of the
//! paper), the objects behind the hypothesis of Theorem 3.2.
//!
//! A configuration `q` is a *singular point* of the tool `x: M → R^D` when `dx_q` is not onto
//! (rank < D); `x_d` is a *regular value* when every `q ∈ x⁻¹(x_d)` is a regular point. Theorem
//! 3.2 assumes that `x` has no singular points at all, which is impossible on the compact torus
//! of a revolute arm; what the regulator needs at the goal is only that `x_d` be a regular value.
//! This module computes the preimage:
//!
//! - in closed form for the planar two-link arm ([`two_link_preimage`]);
//! - numerically for any chain of revolute joints ([`preimage`]): multi-start
//!   Levenberg–Marquardt on the torus chart `[−π, π)ᴺ`, converged points deduplicated modulo 2π;
//!
//! and tests regularity ([`is_regular_value`]).
//!
//! ```
//! use covariant_control::Tool;
//! use covariant_control::singular::{PreimageOptions, is_regular_value, preimage, two_link_preimage};
//! use covariant_mechanics::sample_models::paper_arm;
//! use nalgebra::Vector2;
//!
//! let tool = Tool::<2, 2>::end_of_planar_arm(paper_arm()).unwrap();
//! let x_d = Vector2::new(0.0, 0.6);
//! // Two configurations reach x_d: elbow one way and the other.
//! let exact = two_link_preimage(0.5, 0.5, &x_d).unwrap();
//! let found = preimage(&tool, &x_d, &PreimageOptions::default()).unwrap();
//! assert_eq!((exact.len(), found.points.len()), (2, 2));
//! assert!(is_regular_value(&tool, &x_d, &PreimageOptions::default()).unwrap().regular);
//! // On the boundary circle |x| = l₁ + l₂ the arm is stretched: a singular value.
//! let edge = is_regular_value(&tool, &Vector2::new(0.6, 0.8), &PreimageOptions::default()).unwrap();
//! assert!(!edge.regular && edge.singular_points.len() == 1);
//! ```

use crate::error::ControlError;
use crate::tool::Tool;
use covariant_geom::{Chart, Coordinate};
use covariant_mechanics::JointKind;
use nalgebra::{DMatrix, DVector, SVector, Vector2};
use std::f64::consts::PI;

/// Relative tolerance on `cos q₂` within which a two-link target counts as lying on a workspace
/// boundary circle (the two elbow branches then coincide and are returned once).
const BOUNDARY_SNAP: f64 = 1e-14;

/// Starting points for multi-start searches on the torus chart `[−π, π)ᴺ`, deterministic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Starts {
    /// The centres of a regular grid of `per_axisᴺ` cells:
    /// `qᵢ = −π + 2π (kᵢ + ½) / per_axis`. Exhaustive but exponential in `N`.
    Grid {
        /// Cells per coordinate.
        per_axis: usize,
    },
    /// `count` points of the additive recurrence (Kronecker) sequence of Roberts,
    /// `tₖ = frac(½ + k α)` with `αᵢ = φ_N^{−(i+1)}` and `φ_N` the positive root of
    /// `φ^{N+1} = φ + 1`, scaled to `[−π, π)ᴺ`: a low-discrepancy set in any dimension.
    Kronecker {
        /// Number of points.
        count: usize,
    },
}

impl Default for Starts {
    /// 64 Kronecker points.
    fn default() -> Self {
        Starts::Kronecker { count: 64 }
    }
}

impl Starts {
    /// The number of starting points in dimension `N`.
    pub fn count<const N: usize>(&self) -> usize {
        match *self {
            Starts::Grid { per_axis } => per_axis.saturating_pow(N as u32),
            Starts::Kronecker { count } => count,
        }
    }

    /// The starting points in dimension `N`, each in `[−π, π)ᴺ`.
    pub fn points<const N: usize>(&self) -> Vec<SVector<f64, N>> {
        match *self {
            Starts::Grid { per_axis } => {
                let total = self.count::<N>();
                (0..total)
                    .map(|mut k| {
                        SVector::from_fn(|_, _| {
                            let i = k % per_axis;
                            k /= per_axis;
                            -PI + 2.0 * PI * (i as f64 + 0.5) / per_axis as f64
                        })
                    })
                    .collect()
            }
            Starts::Kronecker { count } => {
                // φ_N: the positive root of φ^{N+1} = φ + 1, by Newton from 2.
                let mut phi = 2.0f64;
                for _ in 0..64 {
                    let f = phi.powi(N as i32 + 1) - phi - 1.0;
                    let df = (N as f64 + 1.0) * phi.powi(N as i32) - 1.0;
                    phi -= f / df;
                }
                let alpha = SVector::<f64, N>::from_fn(|i, _| phi.powi(-(i as i32 + 1)));
                (0..count)
                    .map(|k| {
                        SVector::from_fn(|i, _| {
                            let t = (0.5 + k as f64 * alpha[i]).fract();
                            -PI + 2.0 * PI * t
                        })
                    })
                    .collect()
            }
        }
    }

    pub(crate) fn validate(&self) -> Result<(), ControlError> {
        let n = match *self {
            Starts::Grid { per_axis } => per_axis,
            Starts::Kronecker { count } => count,
        };
        if n == 0 {
            return Err(ControlError::InvalidParameter {
                name: "starts",
                reason: "at least one starting point is needed".into(),
            });
        }
        Ok(())
    }
}

/// Options of the numerical preimage search [`preimage`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreimageOptions {
    /// The starting points on `[−π, π)ᴺ`.
    pub starts: Starts,
    /// A start converges when `|x(q) − x_d| ≤ tol` (metres; default `1e-10`).
    pub tol: f64,
    /// Levenberg–Marquardt iterations per start (default 100).
    pub max_iterations: usize,
    /// Converged points closer than this (max-norm of the angle difference taken the short way
    /// round, radians) are the same point (default `1e-6`).
    pub dedup_tol: f64,
    /// Relative singular-value tolerance of the rank test: `q` is singular when
    /// `σ_min(dx_q) ≤ rank_tol · σ_max(dx_q)` (default `1e-6`; see [`Tool::rank`]).
    pub rank_tol: f64,
}

impl Default for PreimageOptions {
    fn default() -> Self {
        PreimageOptions {
            starts: Starts::default(),
            tol: 1e-10,
            max_iterations: 100,
            dedup_tol: 1e-6,
            rank_tol: 1e-6,
        }
    }
}

impl PreimageOptions {
    fn validate(&self) -> Result<(), ControlError> {
        self.starts.validate()?;
        positive("tol", self.tol)?;
        positive("dedup_tol", self.dedup_tol)?;
        positive("rank_tol", self.rank_tol)?;
        at_least_one("max_iterations", self.max_iterations)
    }
}

/// The points of `x⁻¹(x_d)` found by [`preimage`].
#[derive(Clone, Debug, PartialEq)]
pub struct Preimage<const N: usize> {
    /// Distinct preimage points, each coordinate wrapped to `(−π, π]`, sorted lexicographically.
    pub points: Vec<SVector<f64, N>>,
    /// `|x(q) − x_d|` at each point.
    pub residuals: Vec<f64>,
    /// Number of starting points tried.
    pub starts: usize,
    /// Number of starts that converged (before deduplication).
    pub converged_starts: usize,
    /// `N > D`: the chain is redundant, so the preimage of a regular value is an
    /// `(N − D)`-dimensional manifold (the self-motion manifold) and `points` are samples of it,
    /// not all of it. A singular value can have a continuum of preimages even when `N = D` (the
    /// origin of a two-link arm with `l₁ = l₂`, whose preimage is the circle `{q₂ = π}`); the
    /// points are then samples too, and all singular.
    pub continuous: bool,
}

/// The answer of [`is_regular_value`].
#[derive(Clone, Debug, PartialEq)]
pub struct RegularValue<const N: usize> {
    /// Whether every preimage point found is a regular point (`rank dx_q = D`).
    pub regular: bool,
    /// The preimage that was tested.
    pub preimage: Preimage<N>,
    /// The singular points among the preimage points (empty iff `regular`).
    pub singular_points: Vec<SVector<f64, N>>,
}

/// The preimage of `x_d` under the tool of the planar two-link arm, in closed form, in relative
/// joint angles `q₁ = θ₁`, `q₂ = θ₂ − θ₁` (the paper's absolute angles are `θ = (q₁, q₁ + q₂)`):
///
/// ```text
/// x(q) = l₁ (cos q₁, sin q₁) + l₂ (cos(q₁ + q₂), sin(q₁ + q₂)),
/// cos q₂ = (|x_d|² − l₁² − l₂²) / (2 l₁ l₂),   q₂ = ± arccos(·),
/// q₁ = atan2(x_d) − atan2(l₂ sin q₂, l₁ + l₂ cos q₂).
/// ```
///
/// Returns the two elbow branches, the one with `sin q₂ > 0` first, each coordinate wrapped to
/// `(−π, π]`. On the boundary circles `|x_d| = l₁ + l₂` (`q₂ = 0`) and `|x_d| = |l₁ − l₂|`
/// (`q₂ = π`), the singular values of the paper's Section 4, the branches coincide and the single
/// point is returned once (targets within a relative `1e-14` of `cos q₂ = ±1` are snapped to
/// the boundary).
///
/// # Errors
/// [`ControlError::InvalidParameter`] (`name = "target"`) if `x_d` is outside the workspace
/// annulus `|l₁ − l₂| ≤ |x| ≤ l₁ + l₂`, and also for the origin when `l₁ = l₂`: its preimage is
/// the whole circle `{q₂ = π}` (any `q₁`), which no finite list represents. Non-positive or
/// non-finite lengths and non-finite targets are `InvalidParameter` errors too.
pub fn two_link_preimage(
    l1: f64,
    l2: f64,
    x_d: &Vector2<f64>,
) -> Result<Vec<Vector2<f64>>, ControlError> {
    positive("l1", l1)?;
    positive("l2", l2)?;
    if !x_d.iter().all(|x| x.is_finite()) {
        return Err(ControlError::InvalidParameter {
            name: "target",
            reason: "not finite".into(),
        });
    }
    let r = x_d.norm();
    let (inner, outer) = ((l1 - l2).abs(), l1 + l2);
    if inner <= 1e-14 * outer && r <= 1e-14 * outer {
        return Err(ControlError::InvalidParameter {
            name: "target",
            reason: format!(
                "the origin with l1 = l2 = {l1} has infinitely many preimages: the whole circle \
                 {{q2 = π}} (every q1), all of them singular points"
            ),
        });
    }
    let c = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if !(-1.0 - BOUNDARY_SNAP..=1.0 + BOUNDARY_SNAP).contains(&c) {
        return Err(outside_annulus(x_d, inner, outer));
    }
    let phi = x_d[1].atan2(x_d[0]);
    let point = |q2: f64| {
        let q1 = phi - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        Vector2::new(wrap(q1), wrap(q2))
    };
    if c >= 1.0 - BOUNDARY_SNAP {
        return Ok(vec![point(0.0)]);
    }
    if c <= -1.0 + BOUNDARY_SNAP {
        return Ok(vec![point(PI)]);
    }
    let q2 = c.acos();
    Ok(vec![point(q2), point(-q2)])
}

/// The points of `x⁻¹(x_d)` for a chain of revolute joints, found numerically.
///
/// From every starting point of `options.starts` on `[−π, π)ᴺ`, Levenberg–Marquardt (a damped
/// Gauss–Newton method) minimises `½ |x(q) − x_d|²` with the analytic Jacobian `dx_q`; a start
/// converges when `|x(q) − x_d| ≤ options.tol`. Converged points are wrapped to `(−π, π]`
/// and deduplicated modulo 2π (the chart difference of the torus). Convergence is fast at
/// regular preimage points (quadratic) and linear at singular ones.
///
/// For a non-redundant chain (`N = D`) the preimage of a regular value is finite and a fine
/// enough start set finds all of it. For a redundant chain (`N > D`) it is a continuum, the
/// self-motion manifold: the distinct converged points found are returned, as samples
/// ([`Preimage::continuous`] is set).
///
/// # Errors
/// - [`ControlError::InvalidParameter`] with `name = "target"` if no start reaches the tolerance:
///   `x_d` is taken to be outside the workspace `x(M)`, and the reason names the best residual
///   and its configuration;
/// - `InvalidParameter` for invalid options, a non-finite target, or a chain with a prismatic
///   joint (its configuration space is not a torus).
pub fn preimage<const N: usize, const D: usize>(
    tool: &Tool<N, D>,
    x_d: &SVector<f64, D>,
    options: &PreimageOptions,
) -> Result<Preimage<N>, ControlError> {
    options.validate()?;
    check_revolute(tool)?;
    if !x_d.iter().all(|x| x.is_finite()) {
        return Err(ControlError::InvalidParameter {
            name: "target",
            reason: "not finite".into(),
        });
    }
    let starts = options.starts.points::<N>();
    let mut found = Vec::new();
    let mut best: Option<(f64, SVector<f64, N>)> = None;
    for start in &starts {
        let eval = |z: &DVector<f64>| {
            let q = SVector::<f64, N>::from_column_slice(z.as_slice());
            let (x, j) = tool.value_and_jacobian(&q);
            let r = DVector::from_column_slice((x - x_d).as_slice());
            let j = DMatrix::from_column_slice(D, N, j.as_slice());
            Some((r, j))
        };
        let tol = options.tol;
        let Some(out) = levenberg_marquardt(
            DVector::from_column_slice(start.as_slice()),
            options.max_iterations,
            eval,
            |r: &DVector<f64>| r.norm() <= tol,
        ) else {
            continue;
        };
        let q = SVector::<f64, N>::from_column_slice(out.z.as_slice());
        let res = out.residual.norm();
        if best.as_ref().is_none_or(|(b, _)| res < *b) {
            best = Some((res, q));
        }
        if res <= options.tol {
            found.push((q, res, ()));
        }
    }
    if found.is_empty() {
        let (res, q) = best.unwrap_or((f64::INFINITY, SVector::zeros()));
        return Err(ControlError::OutsideWorkspace {
            target: x_d.iter().copied().collect(),
            reason: format!(
                "x_d = {} appears to be outside the workspace x(M): none of {} starts reached \
                 |x(q) − x_d| ≤ {:e}; best residual {res:.3e} at q = {}",
                fmt_vec(x_d.as_slice()),
                starts.len(),
                options.tol,
                fmt_vec(Torus::<N>.wrap(&q).as_slice())
            ),
        });
    }
    let converged_starts = found.len();
    let kept = dedup(found, options.dedup_tol);
    let (points, residuals) = kept.into_iter().map(|(q, r, ())| (q, r)).unzip();
    Ok(Preimage {
        points,
        residuals,
        starts: starts.len(),
        converged_starts,
        continuous: N > D,
    })
}

/// Whether `x_d` is a regular value of the tool: every point of `x⁻¹(x_d)` found by
/// [`preimage`] is a regular point (`rank dx_q = D` with the relative tolerance
/// `options.rank_tol`). The singular preimage points are returned too. This is Theorem 3.2's
/// hypothesis "no singularities" restricted to where it matters, the goal set `x⁻¹(x_d)`.
///
/// # Errors
/// As [`preimage`]; in particular a target outside the workspace is an error (the paper defines
/// regular values only on the workspace `E_T = x(M)`).
pub fn is_regular_value<const N: usize, const D: usize>(
    tool: &Tool<N, D>,
    x_d: &SVector<f64, D>,
    options: &PreimageOptions,
) -> Result<RegularValue<N>, ControlError> {
    let preimage = preimage(tool, x_d, options)?;
    let singular_points: Vec<_> = preimage
        .points
        .iter()
        .filter(|q| tool.is_singular(q, options.rank_tol))
        .copied()
        .collect();
    Ok(RegularValue {
        regular: singular_points.is_empty(),
        preimage,
        singular_points,
    })
}

// ---------------------------------------------------------------------------------------------
// Shared machinery (also used by `equilibria`).

/// The torus chart `[−π, π)ᴺ`: every coordinate an angle.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Torus<const N: usize>;

impl<const N: usize> Chart<N> for Torus<N> {
    fn name(&self) -> &'static str {
        "torus"
    }

    fn coordinates(&self) -> [Coordinate; N] {
        [Coordinate::Angle; N]
    }
}

/// Wraps to `(−π, π]`.
pub(crate) fn wrap(x: f64) -> f64 {
    covariant_geom::chart::wrap_angle(x)
}

pub(crate) fn positive(name: &'static str, x: f64) -> Result<(), ControlError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            name,
            reason: format!("must be positive and finite, got {x}"),
        })
    }
}

/// An iteration budget must allow at least one iteration.
pub(crate) fn at_least_one(name: &'static str, n: usize) -> Result<(), ControlError> {
    if n == 0 {
        Err(ControlError::InvalidParameter {
            name,
            reason: "must be at least 1".into(),
        })
    } else {
        Ok(())
    }
}

pub(crate) fn fmt_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
    format!("({})", parts.join(", "))
}

fn outside_annulus(x_d: &Vector2<f64>, inner: f64, outer: f64) -> ControlError {
    ControlError::OutsideWorkspace {
        target: x_d.iter().copied().collect(),
        reason: format!(
            "x_d = {} is outside the workspace |l1 − l2| ≤ |x| ≤ l1 + l2, i.e. {inner} ≤ |x| ≤ \
             {outer}: |x_d| = {}",
            fmt_vec(x_d.as_slice()),
            x_d.norm()
        ),
    }
}

/// The configuration space must be a torus: every joint revolute.
pub(crate) fn check_revolute<const N: usize, const D: usize>(
    tool: &Tool<N, D>,
) -> Result<(), ControlError> {
    if let Some(link) = tool
        .chain()
        .links()
        .iter()
        .find(|l| l.joint.kind != JointKind::Revolute)
    {
        return Err(ControlError::InvalidParameter {
            name: "chain",
            reason: format!(
                "joint `{}` is not revolute: the multi-start search covers the torus [−π, π)ᴺ \
                 only",
                link.joint.name
            ),
        });
    }
    Ok(())
}

/// Keeps one point per class modulo 2π (the one with the smallest residual, the second entry),
/// sorted lexicographically by the wrapped point.
pub(crate) fn dedup<const N: usize, P>(
    mut found: Vec<(SVector<f64, N>, f64, P)>,
    tol: f64,
) -> Vec<(SVector<f64, N>, f64, P)> {
    found.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut kept: Vec<(SVector<f64, N>, f64, P)> = Vec::new();
    for (q, r, p) in found {
        let q = Torus::<N>.wrap(&q);
        if !kept
            .iter()
            .any(|(k, _, _)| Torus::<N>.difference(&q, k).amax() <= tol)
        {
            kept.push((q, r, p));
        }
    }
    kept.sort_by(|a, b| {
        a.0.iter()
            .zip(b.0.iter())
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    kept
}

/// The end of one Levenberg–Marquardt run.
pub(crate) struct LmOutcome {
    /// The final (best) point.
    pub z: DVector<f64>,
    /// The residual there.
    pub residual: DVector<f64>,
}

/// Levenberg–Marquardt for `r(z) = 0` (least squares when overdetermined, minimum-norm steps
/// when underdetermined): steps `(JᵀJ + λI) δ = −Jᵀ r`, accepted when they decrease `|r|²`, with
/// `λ` divided by 3 on success and multiplied by 4 on failure. As `λ → 0` near a root with
/// invertible Jacobian this is Newton's method. Once `done(r)` holds, iterations continue while
/// they still shrink the residual fast (polishing), then stop. `eval` returns `None` (or
/// non-finite values) where the residual is undefined; such trial steps are rejected.
///
/// Returns `None` only if `eval` fails at the start.
pub(crate) fn levenberg_marquardt<F, Done>(
    z0: DVector<f64>,
    max_iterations: usize,
    mut eval: F,
    done: Done,
) -> Option<LmOutcome>
where
    F: FnMut(&DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)>,
    Done: Fn(&DVector<f64>) -> bool,
{
    let finite =
        |(r, j): &(DVector<f64>, DMatrix<f64>)| r.iter().chain(j.iter()).all(|x| x.is_finite());
    let mut z = z0;
    let (mut r, mut j) = eval(&z).filter(finite)?;
    let mut cost = r.norm_squared();
    let mut lambda: Option<f64> = None;
    let mut polish = 0usize;
    for _ in 0..max_iterations {
        if cost == 0.0 {
            break;
        }
        let jt = j.transpose();
        let jtj = &jt * &j;
        let g = &jt * &r;
        let scale = jtj.diagonal().amax().max(1e-12);
        let lam = lambda.get_or_insert(1e-3 * scale);
        let mut accepted = None;
        while *lam <= 1e16 * scale {
            let mut a = jtj.clone();
            for i in 0..a.nrows() {
                a[(i, i)] += *lam;
            }
            let Some(chol) = a.cholesky() else {
                *lam *= 4.0;
                continue;
            };
            let delta = -chol.solve(&g);
            if delta.norm() <= 1e-15 * (1.0 + z.norm()) {
                break;
            }
            let trial = &z + &delta;
            match eval(&trial).filter(finite) {
                Some((r2, j2)) if r2.norm_squared() < cost => {
                    *lam = (*lam / 3.0).max(1e-14 * scale);
                    accepted = Some((trial, r2, j2));
                    break;
                }
                _ => *lam *= 4.0,
            }
        }
        let Some((trial, r2, j2)) = accepted else {
            break;
        };
        let new_cost = r2.norm_squared();
        let ratio = new_cost / cost;
        (z, r, j, cost) = (trial, r2, j2, new_cost);
        if done(&r) {
            polish += 1;
            // stop polishing once the residual no longer shrinks at least linearly and fast
            if ratio > 0.5 || polish > 30 {
                break;
            }
        }
    }
    Some(LmOutcome { z, residual: r })
}
