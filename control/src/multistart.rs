//! Multi-start Newton search on the torus chart `[−π, π)ᴺ`: the one home of the search that
//! finds preimages of a tool target ([`crate::singular::preimage`]) and the critical points of a
//! closed loop's potential, free and constrained ([`crate::equilibria`]), for a chain of any size
//! (`Q = Const<N>` or `Dyn`).
//!
//! Each start runs Levenberg–Marquardt on a residual `r(z) = 0` with `z ∈ Rᴺ⁺ᵐ` (the
//! configuration `q`, then `m` extra unknowns such as Lagrange multipliers); converged runs are
//! deduplicated modulo 2π. The search is deterministic: the starts are a grid or a
//! low-discrepancy sequence ([`Starts`]), generated one at a time. It runs within a [`Budget`]
//! (residual evaluations and wall-clock time); what it searched and whether the budget ran out
//! is reported in a [`SearchReport`].

use crate::error::ControlError;
use covariant_geom::chart::wrap_angle;
use nalgebra::allocator::Allocator;
use nalgebra::{Const, DMatrix, DVector, DefaultAllocator, Dim, OVector};
use std::cell::Cell;
use std::f64::consts::PI;
use std::fmt;
use std::time::{Duration, Instant};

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
    /// The number of starting points in dimension `N` (saturating at `usize::MAX`).
    pub fn count<const N: usize>(&self) -> usize {
        self.count_in(N)
    }

    /// The number of starting points in dimension `n` (saturating at `usize::MAX`).
    pub fn count_in(&self, n: usize) -> usize {
        match *self {
            Starts::Grid { per_axis } => per_axis.saturating_pow(n.min(u32::MAX as usize) as u32),
            Starts::Kronecker { count } => count,
        }
    }

    /// The starting points in dimension `N`, each in `[−π, π)ᴺ`.
    pub fn points<const N: usize>(&self) -> Vec<nalgebra::SVector<f64, N>> {
        self.iter(Const::<N>).collect()
    }

    /// The starting points in dimension `q` (`Const<N>` or `Dyn(n)`), generated one at a time
    /// (a grid in many dimensions is never stored), each in `[−π, π)ᴺ`.
    pub fn iter<Q: Dim>(&self, q: Q) -> impl Iterator<Item = OVector<f64, Q>> + '_
    where
        DefaultAllocator: Allocator<Q>,
    {
        let n = q.value();
        let total = self.count_in(n);
        // φ_N: the positive root of φ^{N+1} = φ + 1, by Newton from 2.
        let mut phi = 2.0f64;
        for _ in 0..64 {
            let f = phi.powi(n as i32 + 1) - phi - 1.0;
            let df = (n as f64 + 1.0) * phi.powi(n as i32) - 1.0;
            phi -= f / df;
        }
        (0..total).map(move |k| match *self {
            Starts::Grid { per_axis } => {
                let mut k = k;
                OVector::<f64, Q>::from_fn_generic(q, Const::<1>, |_, _| {
                    let i = k % per_axis;
                    k /= per_axis;
                    -PI + 2.0 * PI * (i as f64 + 0.5) / per_axis as f64
                })
            }
            Starts::Kronecker { .. } => {
                OVector::<f64, Q>::from_fn_generic(q, Const::<1>, |i, _| {
                    let t = (0.5 + k as f64 * phi.powi(-(i as i32 + 1))).fract();
                    -PI + 2.0 * PI * t
                })
            }
        })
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

/// The budget of a search: at most `evaluations` residual evaluations (each one residual and
/// Jacobian, the unit of work of Levenberg–Marquardt) and at most `time` of wall-clock time,
/// whichever runs out first (`None`: no limit of that kind). A search that hits its budget stops
/// there and says so ([`SearchReport::exhausted`]); it never runs silently for hours.
///
/// The default, 1 000 000 evaluations or 60 s, is far above what the paper's arm needs (about
/// 10⁴ evaluations) and bounds the search of a long chain.
///
/// # Example
/// ```
/// use covariant_control::Budget;
/// use std::time::Duration;
/// let b = Budget { evaluations: Some(5_000), time: Some(Duration::from_secs(2)) };
/// assert!(b.validate().is_ok());
/// assert!(Budget { evaluations: Some(0), time: None }.validate().is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// The most residual evaluations (`None`: unlimited).
    pub evaluations: Option<usize>,
    /// The most wall-clock time (`None`: unlimited).
    pub time: Option<Duration>,
}

impl Default for Budget {
    fn default() -> Self {
        Budget {
            evaluations: Some(1_000_000),
            time: Some(Duration::from_secs(60)),
        }
    }
}

impl Budget {
    /// No limit at all (for tests that need a search to run to its end whatever the load).
    pub const UNLIMITED: Budget = Budget {
        evaluations: None,
        time: None,
    };

    /// `Ok` unless a limit is zero.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] (`name = "budget"`) for a zero limit.
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.evaluations == Some(0) || self.time == Some(Duration::ZERO) {
            return Err(ControlError::InvalidParameter {
                name: "budget",
                reason: "a limit of zero evaluations or zero time allows no search".into(),
            });
        }
        Ok(())
    }
}

/// Which limit of a [`Budget`] ran out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// The evaluation count (the limit).
    Evaluations(usize),
    /// The wall-clock time (the limit).
    Time(Duration),
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Limit::Evaluations(n) => write!(f, "the limit of {n} evaluations"),
            Limit::Time(t) => write!(f, "the time limit of {:.3} s", t.as_secs_f64()),
        }
    }
}

/// Where a search's budget ran out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Exhausted {
    /// The limit reached.
    pub limit: Limit,
    /// The phase of the search that was running (`"preimage"`, `"equilibria"`,
    /// `"surface condition"`, `"components"`).
    pub phase: &'static str,
}

/// What a search did: the starts it tried of those planned, how many converged, the work it
/// spent, and whether its [`Budget`] ran out (then the results are what was found so far).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchReport {
    /// The starts the options ask for (saturating at `usize::MAX` for a huge grid).
    pub starts_planned: usize,
    /// The starts tried before the search ended.
    pub starts_tried: usize,
    /// The starts that converged (before deduplication).
    pub converged_starts: usize,
    /// Residual evaluations spent, over every phase sharing the budget.
    pub evaluations: usize,
    /// Wall-clock seconds spent, over every phase sharing the budget.
    pub seconds: f64,
    /// The budget.
    pub budget: Budget,
    /// `Some` if the budget ran out, with where; `None` if every start was tried.
    pub exhausted: Option<Exhausted>,
}

impl SearchReport {
    /// Whether the budget ran out before the search ended.
    pub fn is_exhausted(&self) -> bool {
        self.exhausted.is_some()
    }
}

impl fmt::Display for SearchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} of {} starts tried, {} converged; {} evaluations in {:.3} s",
            self.starts_tried,
            self.starts_planned,
            self.converged_starts,
            self.evaluations,
            self.seconds
        )?;
        match self.exhausted {
            Some(e) => write!(
                f,
                "; the budget ran out ({}) during the {} search, so the results are incomplete",
                e.limit, e.phase
            ),
            None => Ok(()),
        }
    }
}

/// The running account of a [`Budget`], shared by the phases of one analysis.
pub(crate) struct Meter {
    budget: Budget,
    started: Instant,
    evaluations: Cell<usize>,
    phase: Cell<&'static str>,
    exhausted: Cell<Option<Exhausted>>,
}

impl Meter {
    pub(crate) fn new(budget: Budget) -> Self {
        Meter {
            budget,
            started: Instant::now(),
            evaluations: Cell::new(0),
            phase: Cell::new("search"),
            exhausted: Cell::new(None),
        }
    }

    /// Names the phase that spends from now on.
    pub(crate) fn phase(&self, phase: &'static str) {
        self.phase.set(phase);
    }

    /// Takes one evaluation from the budget; `false` (and the budget marked exhausted) if none
    /// is left.
    pub(crate) fn spend(&self) -> bool {
        if self.exhausted.get().is_some() {
            return false;
        }
        let used = self.evaluations.get();
        let limit = match (self.budget.evaluations, self.budget.time) {
            (Some(max), _) if used >= max => Some(Limit::Evaluations(max)),
            (_, Some(t)) if self.started.elapsed() >= t => Some(Limit::Time(t)),
            _ => None,
        };
        if let Some(limit) = limit {
            self.exhausted.set(Some(Exhausted {
                limit,
                phase: self.phase.get(),
            }));
            return false;
        }
        self.evaluations.set(used + 1);
        true
    }

    pub(crate) fn exhausted(&self) -> Option<Exhausted> {
        self.exhausted.get()
    }

    /// The report of a search of `planned` starts of which `tried` ran and `converged`
    /// converged, with the meter's totals.
    pub(crate) fn report(&self, planned: usize, tried: usize, converged: usize) -> SearchReport {
        SearchReport {
            starts_planned: planned,
            starts_tried: tried,
            converged_starts: converged,
            evaluations: self.evaluations.get(),
            seconds: self.started.elapsed().as_secs_f64(),
            budget: self.budget,
            exhausted: self.exhausted.get(),
        }
    }
}

/// Each coordinate wrapped to `(−π, π]`.
pub(crate) fn wrap<Q: Dim>(q: &OVector<f64, Q>) -> OVector<f64, Q>
where
    DefaultAllocator: Allocator<Q>,
{
    q.map(wrap_angle)
}

/// The chord `a − b` on the torus, each angle difference taken the short way round.
pub(crate) fn chord<Q: Dim>(a: &OVector<f64, Q>, b: &OVector<f64, Q>) -> OVector<f64, Q>
where
    DefaultAllocator: Allocator<Q>,
{
    a.zip_map(b, |x, y| wrap_angle(x - y))
}

/// The max-norm distance on the torus.
pub(crate) fn distance<Q: Dim>(a: &OVector<f64, Q>, b: &OVector<f64, Q>) -> f64
where
    DefaultAllocator: Allocator<Q>,
{
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| wrap_angle(x - y).abs())
        .fold(0.0, f64::max)
}

/// Keeps one point per class modulo 2π (the one with the smallest residual, the second entry),
/// sorted lexicographically by the wrapped point.
pub(crate) fn dedup<Q: Dim, P>(
    mut found: Vec<(OVector<f64, Q>, f64, P)>,
    tol: f64,
) -> Vec<(OVector<f64, Q>, f64, P)>
where
    DefaultAllocator: Allocator<Q>,
{
    found.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut kept: Vec<(OVector<f64, Q>, f64, P)> = Vec::new();
    for (q, r, p) in found {
        let q = wrap(&q);
        if !kept.iter().any(|(k, _, _)| distance(&q, k) <= tol) {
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
/// non-finite values) where the residual is undefined; such trial steps are rejected. Every
/// evaluation is taken from `meter`; the run stops (with its best point so far) when it is
/// empty.
///
/// Returns `None` only if `eval` fails at the start (or the budget is already spent).
pub(crate) fn levenberg_marquardt<F, Done>(
    z0: DVector<f64>,
    max_iterations: usize,
    meter: &Meter,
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
    if !meter.spend() {
        return None;
    }
    let (mut r, mut j) = eval(&z).filter(finite)?;
    let mut cost = r.norm_squared();
    let mut lambda: Option<f64> = None;
    let mut polish = 0usize;
    'outer: for _ in 0..max_iterations {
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
            if !meter.spend() {
                break 'outer;
            }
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

/// A root-finding problem `r(z) = 0` in `z = (q, extra) ∈ Rᴺ⁺ᵐ` for the multi-start search,
/// on a configuration space of dimension `Q`.
pub(crate) trait Problem<Q: Dim>
where
    DefaultAllocator: Allocator<Q>,
{
    /// What a solution carries besides `q` (e.g. a Lagrange multiplier).
    type Payload;
    /// The initial `z` for a start `q` (its first `N` entries are `q`).
    fn start(&self, q: &OVector<f64, Q>) -> DVector<f64>;
    /// The residual and its Jacobian at `z`, or `None` where undefined.
    fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)>;
    /// Whether a residual counts as converged.
    fn done(&self, r: &DVector<f64>) -> bool;
    /// A run's residual measure (for the best estimate and for deduplication) and payload.
    fn measure(&self, out: &LmOutcome) -> (f64, Self::Payload);
}

/// One Levenberg–Marquardt run of `problem` from `q`: the converged solution
/// `(q, residual measure, payload)`, with `q` wrapped to the torus, or `None`.
pub(crate) fn solve_from<Q: Dim, P: Problem<Q>>(
    problem: &P,
    q: &OVector<f64, Q>,
    max_iterations: usize,
    meter: &Meter,
) -> Option<(OVector<f64, Q>, f64, P::Payload)>
where
    DefaultAllocator: Allocator<Q>,
{
    let out = run(problem, q, max_iterations, meter)?;
    problem.done(&out.residual).then(|| {
        let (r, p) = problem.measure(&out);
        (wrap(&head(&out, q)), r, p)
    })
}

fn run<Q: Dim, P: Problem<Q>>(
    problem: &P,
    q: &OVector<f64, Q>,
    max_iterations: usize,
    meter: &Meter,
) -> Option<LmOutcome>
where
    DefaultAllocator: Allocator<Q>,
{
    levenberg_marquardt(
        problem.start(q),
        max_iterations,
        meter,
        |z| problem.eval(z),
        |r| problem.done(r),
    )
}

/// The configuration part of a run's end point, shaped like `like`.
fn head<Q: Dim>(out: &LmOutcome, like: &OVector<f64, Q>) -> OVector<f64, Q>
where
    DefaultAllocator: Allocator<Q>,
{
    let (rows, _) = like.shape_generic();
    OVector::<f64, Q>::from_column_slice_generic(
        rows,
        Const::<1>,
        &out.z.as_slice()[..rows.value()],
    )
}

/// What a multi-start search found.
pub(crate) struct Search<Q: Dim, P>
where
    DefaultAllocator: Allocator<Q>,
{
    /// The converged runs, deduplicated modulo 2π: `(q, residual measure, payload)`, sorted
    /// lexicographically by the wrapped `q`.
    pub found: Vec<(OVector<f64, Q>, f64, P)>,
    /// The number of starts planned.
    pub planned: usize,
    /// The number of starts tried.
    pub starts: usize,
    /// The number of starts that converged (before deduplication).
    pub converged: usize,
    /// The best run's residual measure and configuration, converged or not (`None` if every
    /// run failed at its start).
    pub best: Option<(f64, OVector<f64, Q>)>,
}

/// The multi-start search: Levenberg–Marquardt on `problem` from each start in dimension `dim`,
/// the converged runs deduplicated modulo 2π (`dedup_tol`, max-norm of the short-way angle
/// difference). Stops early when `meter`'s budget runs out.
pub(crate) fn multistart<Q: Dim, P: Problem<Q>>(
    problem: &P,
    dim: Q,
    starts: &Starts,
    max_iterations: usize,
    dedup_tol: f64,
    meter: &Meter,
) -> Search<Q, P::Payload>
where
    DefaultAllocator: Allocator<Q>,
{
    let mut found = Vec::new();
    let mut best: Option<(f64, OVector<f64, Q>)> = None;
    let mut tried = 0;
    for start in starts.iter(dim) {
        if meter.exhausted().is_some() {
            break;
        }
        tried += 1;
        let Some(out) = run(problem, &start, max_iterations, meter) else {
            continue;
        };
        let q = head(&out, &start);
        let (residual, payload) = problem.measure(&out);
        if best.as_ref().is_none_or(|(b, _)| residual < *b) {
            best = Some((residual, q.clone()));
        }
        if problem.done(&out.residual) {
            found.push((q, residual, payload));
        }
    }
    let converged = found.len();
    Search {
        found: dedup(found, dedup_tol),
        planned: starts.count_in(dim.value()),
        starts: tried,
        converged,
        best,
    }
}
