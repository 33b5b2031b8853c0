//! Multi-start Newton search on the torus chart `[−π, π)ᴺ`: the one home of the search that
//! finds preimages of a tool target ([`crate::singular::preimage`]) and the critical points of a
//! closed loop's potential, free and constrained ([`crate::equilibria`]).
//!
//! Each start runs Levenberg–Marquardt on a residual `r(z) = 0` with `z ∈ Rᴺ⁺ᵐ` (the
//! configuration `q`, then `m` extra unknowns such as Lagrange multipliers); converged runs are
//! deduplicated modulo 2π. The search is deterministic: the starts are a grid or a
//! low-discrepancy sequence ([`Starts`]), and its budget is the number of starts times the
//! iterations per start, reported back in [`Search::starts`].

use crate::error::ControlError;
use covariant_geom::Chart;
use covariant_geom::spaces::FlatTorus;
use nalgebra::{DMatrix, DVector, SVector};
use std::f64::consts::PI;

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

    /// At least one start.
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

/// Keeps one point per class modulo 2π (the one with the smallest residual, the second entry),
/// sorted lexicographically by the wrapped point.
pub(crate) fn dedup<const N: usize, P>(
    mut found: Vec<(SVector<f64, N>, f64, P)>,
    tol: f64,
) -> Vec<(SVector<f64, N>, f64, P)> {
    found.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut kept: Vec<(SVector<f64, N>, f64, P)> = Vec::new();
    for (q, r, p) in found {
        let q = FlatTorus::<N>.wrap(&q);
        if !kept
            .iter()
            .any(|(k, _, _)| FlatTorus::<N>.difference(&q, k).amax() <= tol)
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

/// A root-finding problem `r(z) = 0` in `z = (q, extra) ∈ Rᴺ⁺ᵐ` for the multi-start search.
pub(crate) trait Problem<const N: usize> {
    /// What a solution carries besides `q` (e.g. a Lagrange multiplier).
    type Payload;
    /// The initial `z` for a start `q` (its first `N` entries are `q`).
    fn start(&self, q: &SVector<f64, N>) -> DVector<f64>;
    /// The residual and its Jacobian at `z`, or `None` where undefined.
    fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)>;
    /// Whether a residual counts as converged.
    fn done(&self, r: &DVector<f64>) -> bool;
    /// A run's residual measure (for the best estimate and for deduplication) and payload.
    fn measure(&self, out: &LmOutcome) -> (f64, Self::Payload);
}

/// One Levenberg–Marquardt run of `problem` from `q`: the converged solution
/// `(q, residual measure, payload)`, with `q` wrapped to the torus, or `None`.
pub(crate) fn solve_from<const N: usize, P: Problem<N>>(
    problem: &P,
    q: &SVector<f64, N>,
    max_iterations: usize,
) -> Option<(SVector<f64, N>, f64, P::Payload)> {
    let out = run(problem, q, max_iterations)?;
    problem.done(&out.residual).then(|| {
        let (r, p) = problem.measure(&out);
        (FlatTorus::<N>.wrap(&head(&out)), r, p)
    })
}

fn run<const N: usize, P: Problem<N>>(
    problem: &P,
    q: &SVector<f64, N>,
    max_iterations: usize,
) -> Option<LmOutcome> {
    levenberg_marquardt(
        problem.start(q),
        max_iterations,
        |z| problem.eval(z),
        |r| problem.done(r),
    )
}

fn head<const N: usize>(out: &LmOutcome) -> SVector<f64, N> {
    SVector::<f64, N>::from_column_slice(&out.z.as_slice()[..N])
}

/// What a multi-start search found.
pub(crate) struct Search<const N: usize, P> {
    /// The converged runs, deduplicated modulo 2π: `(q, residual measure, payload)`, sorted
    /// lexicographically by the wrapped `q`.
    pub found: Vec<(SVector<f64, N>, f64, P)>,
    /// The number of starts tried.
    pub starts: usize,
    /// The number of starts that converged (before deduplication).
    pub converged: usize,
    /// The best run's residual measure and configuration, converged or not (`None` if every
    /// run failed at its start).
    pub best: Option<(f64, SVector<f64, N>)>,
}

/// The multi-start search: Levenberg–Marquardt on `problem` from each start, the converged runs
/// deduplicated modulo 2π (`dedup_tol`, max-norm of the short-way angle difference).
pub(crate) fn multistart<const N: usize, P: Problem<N>>(
    problem: &P,
    starts: &Starts,
    max_iterations: usize,
    dedup_tol: f64,
) -> Search<N, P::Payload> {
    let starts = starts.points::<N>();
    let mut found = Vec::new();
    let mut best: Option<(f64, SVector<f64, N>)> = None;
    for start in &starts {
        let Some(out) = run(problem, start, max_iterations) else {
            continue;
        };
        let q = head(&out);
        let (residual, payload) = problem.measure(&out);
        if best.as_ref().is_none_or(|(b, _)| residual < *b) {
            best = Some((residual, q));
        }
        if problem.done(&out.residual) {
            found.push((q, residual, payload));
        }
    }
    let converged = found.len();
    Search {
        found: dedup(found, dedup_tol),
        starts: starts.len(),
        converged,
        best,
    }
}
