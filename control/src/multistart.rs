//! Multi-start Newton search on a chain's configuration space: the one home of the search that
//! finds preimages of a tool target ([`crate::singular::preimage`]) and the critical points of a
//! closed loop's potential, free and constrained ([`crate::equilibria`]), for a chain of any size
//! (`Q = Const<N>` or `Dyn`) and any mix of revolute and prismatic joints.
//!
//! **The domain.** The configuration space of a chain of `r` revolute and `p` prismatic joints
//! is `Tʳ × Rᵖ`. The search covers it through a [`SearchDomain`], one [`Coordinate`] per joint:
//! an angle is started in `[−π, π)` and identified modulo 2π; a translation is started in an
//! interval `[lower, upper]` (the joint's URDF `<limit lower upper>`, or a default range scaled
//! by the chain's reach, [`SearchDomain::default_prismatic_range`]) and never identified. For an
//! all-revolute chain the domain is the torus chart `[−π, π)ᴺ`.
//!
//! Each start runs Levenberg–Marquardt on a residual `r(z) = 0` with `z ∈ Rᴺ⁺ᵐ` (the
//! configuration `q`, then `m` extra unknowns such as Lagrange multipliers); the runs are not
//! confined to the start domain (the closed loop does not model joint stops, so a critical
//! point beyond a translation's interval is still one; [`SearchDomain::outside`] says which
//! coordinates are out). Converged runs are deduplicated by the domain's distance: angles modulo
//! 2π, translations by their plain difference. The search is deterministic: the starts are a
//! grid or a low-discrepancy sequence ([`Starts`]) on the unit cube, scaled to the domain and
//! generated one at a time. It runs within a [`Budget`] (residual evaluations and wall-clock
//! time); what it searched and whether the budget ran out is reported in a [`SearchReport`].

use crate::error::ControlError;
use covariant_geom::chart::wrap_angle;
use covariant_mechanics::dense::spd_solve;
use covariant_mechanics::{Chain, JointKind};
use nalgebra::allocator::Allocator;
use nalgebra::{Const, DMatrix, DVector, DefaultAllocator, Dim, OVector};
use std::cell::Cell;
use std::f64::consts::PI;
use std::fmt;
use std::time::{Duration, Instant};

/// Starting points for multi-start searches, deterministic: points `t` of the unit cube
/// `[0, 1)ᴺ` scaled to a [`SearchDomain`] (by default the torus chart `[−π, π)ᴺ`,
/// `qᵢ = −π + 2π tᵢ`; a translation's interval: `qᵢ = lowerᵢ + (upperᵢ − lowerᵢ) tᵢ`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Starts {
    /// The centres of a regular grid of `per_axisᴺ` cells: `tᵢ = (kᵢ + ½) / per_axis`
    /// (on the torus `qᵢ = −π + 2π (kᵢ + ½) / per_axis`). Exhaustive but exponential in `N`.
    Grid {
        /// Cells per coordinate.
        per_axis: usize,
    },
    /// `count` points of the additive recurrence (Kronecker) sequence of Roberts,
    /// `tₖ = frac(½ + k α)` with `αᵢ = φ_N^{−(i+1)}` and `φ_N` the positive root of
    /// `φ^{N+1} = φ + 1`, scaled to the domain: a low-discrepancy set in any dimension.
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
        let torus = SearchDomain::torus(q.value());
        self.unit(q).map(move |t| torus.scale(&t))
    }

    /// The starting points in `domain` (of dimension `q.value()`), generated one at a time:
    /// the unit-cube points of [`Starts::iter`]'s construction scaled coordinate by coordinate
    /// ([`SearchDomain::scale`]).
    ///
    /// # Example
    /// ```
    /// use covariant_control::{Coordinate, SearchDomain, Starts};
    /// use nalgebra::Dyn;
    /// let domain = SearchDomain::new(vec![
    ///     Coordinate::Angle,
    ///     Coordinate::Interval { lower: -0.2, upper: 1.0, from_limits: true },
    /// ])
    /// .unwrap();
    /// for q in (Starts::Grid { per_axis: 4 }).iter_in(Dyn(2), &domain) {
    ///     assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&q[0]));
    ///     assert!((-0.2..=1.0).contains(&q[1]));
    /// }
    /// ```
    pub fn iter_in<'a, Q: Dim>(
        &'a self,
        q: Q,
        domain: &'a SearchDomain,
    ) -> impl Iterator<Item = OVector<f64, Q>> + 'a
    where
        DefaultAllocator: Allocator<Q>,
    {
        self.unit(q).map(move |t| domain.scale(&t))
    }

    /// The points `t ∈ [0, 1)ᴺ` of the start set.
    fn unit<Q: Dim>(&self, q: Q) -> impl Iterator<Item = OVector<f64, Q>> + '_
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
                    (i as f64 + 0.5) / per_axis as f64
                })
            }
            Starts::Kronecker { .. } => {
                OVector::<f64, Q>::from_fn_generic(q, Const::<1>, |i, _| {
                    (0.5 + k as f64 * phi.powi(-(i as i32 + 1))).fract()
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

/// One coordinate of a [`SearchDomain`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Coordinate {
    /// An angle (a revolute or continuous joint): starts in `[−π, π)`, points identified
    /// modulo 2π (reported wrapped to `(−π, π]`), differences taken the short way round.
    Angle,
    /// A translation (a prismatic joint), metres: starts in `[lower, upper]`, no identification.
    Interval {
        /// The lower end.
        lower: f64,
        /// The upper end.
        upper: f64,
        /// Whether the interval is the joint's own position limits (URDF `<limit lower upper>`)
        /// rather than the default range of a joint without limits.
        from_limits: bool,
    },
}

/// Where a multi-start search places its starts and how it identifies the points it finds: the
/// chart of the configuration space `Tʳ × Rᵖ` of a chain of `r` revolute and `p` prismatic
/// joints, one [`Coordinate`] per joint, in the chain's order. The starts fill
/// `[−π, π)ʳ × Π [lowerᵢ, upperᵢ]`; the searches themselves are not confined to it.
///
/// # Example
/// ```
/// use covariant_control::{Coordinate, SearchDomain};
/// let d = SearchDomain::new(vec![
///     Coordinate::Angle,
///     Coordinate::Interval { lower: -0.2, upper: 1.0, from_limits: true },
/// ])
/// .unwrap();
/// assert_eq!((d.angles(), d.translations()), (1, 1));
/// assert_eq!(d.euler_characteristic(), 0); // χ(T¹ × R) = χ(T¹) χ(R) = 0
/// assert_eq!(d.outside(&[4.0, 1.5], 1e-9), vec![1]); // an angle is never outside
/// assert_eq!(d.to_string(), "T^1 × [-0.2, 1] (limits)");
/// // an empty or reversed interval is an error naming the coordinate
/// assert!(SearchDomain::new(vec![Coordinate::Interval { lower: 1.0, upper: 1.0, from_limits: false }]).is_err());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct SearchDomain {
    coordinates: Vec<Coordinate>,
}

impl SearchDomain {
    /// The torus chart `[−π, π)ⁿ`: `n` angles.
    pub fn torus(n: usize) -> Self {
        SearchDomain {
            coordinates: vec![Coordinate::Angle; n],
        }
    }

    /// A domain of the given coordinates.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] (`name = "domain"`) naming the coordinate for an
    /// interval with a non-finite end or `lower ≥ upper` (no interior to place starts in).
    pub fn new(coordinates: Vec<Coordinate>) -> Result<Self, ControlError> {
        for (i, c) in coordinates.iter().enumerate() {
            if let Coordinate::Interval { lower, upper, .. } = *c {
                check_interval("domain", &format!("coordinate {i}"), lower, upper)?;
            }
        }
        Ok(SearchDomain { coordinates })
    }

    /// The domain of `chain`: an angle per revolute joint; per prismatic joint its position
    /// limits `[lower, upper]`, or `default` for a joint without limits (`None`: the range
    /// [`SearchDomain::default_prismatic_range`]).
    ///
    /// Revolute joints are searched on the whole circle even where the URDF gives them limits:
    /// the closed loop does not model joint stops, so its equilibria are the critical points of
    /// `V` on all of `Tʳ × Rᵖ`.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] with `name = "chain"` naming the joint for a prismatic
    /// joint whose limits have `lower = upper` (a locked joint: no interval to search; model it as
    /// a fixed joint), or `name = "prismatic_range"` for a `default` with a non-finite end or
    /// `lower ≥ upper`.
    pub fn of_chain(chain: &Chain, default: Option<(f64, f64)>) -> Result<Self, ControlError> {
        if let Some((lower, upper)) = default {
            check_interval("prismatic_range", "the default range", lower, upper)?;
        }
        let (dl, du) = default.unwrap_or_else(|| Self::default_prismatic_range(chain));
        let mut coordinates = Vec::with_capacity(chain.dof());
        for link in chain.links() {
            let joint = &link.joint;
            coordinates.push(match (joint.kind, joint.limits.position()) {
                (JointKind::Revolute, _) => Coordinate::Angle,
                (JointKind::Prismatic, Some((lower, upper))) => {
                    check_interval(
                        "chain",
                        &format!("the position limits of prismatic joint `{}`", joint.name),
                        lower,
                        upper,
                    )?;
                    Coordinate::Interval {
                        lower,
                        upper,
                        from_limits: true,
                    }
                }
                (JointKind::Prismatic, None) => Coordinate::Interval {
                    lower: dl,
                    upper: du,
                    from_limits: false,
                },
            });
        }
        Ok(SearchDomain { coordinates })
    }

    /// The range searched for a prismatic joint without position limits: `[−ρ, ρ]` with `ρ`
    /// the chain's reach, the sum of the lengths of its joint placements `Σ |tⱼ|` (the longest
    /// the chain can be at zero translation), or `[−1, 1]` m if every placement is at the
    /// origin. A slide longer than the whole chain is unusual, and for the point regulator the
    /// translations of a critical point are `q_p = A⁺ (x_d − b(q_r))` (the tool is affine in
    /// them, `x = b(q_r) + A(q_r) q_p`), of the size of the chain and the target; a critical
    /// point beyond the range is still found if a start runs to it, and is reported as
    /// outside.
    pub fn default_prismatic_range(chain: &Chain) -> (f64, f64) {
        let reach: f64 = chain
            .links()
            .iter()
            .map(|l| l.joint.translation.norm())
            .sum();
        let r = if reach.is_finite() && reach > 0.0 {
            reach
        } else {
            1.0
        };
        (-r, r)
    }

    /// The coordinates, in the chain's order.
    pub fn coordinates(&self) -> &[Coordinate] {
        &self.coordinates
    }

    /// The dimension `r + p`.
    pub fn dim(&self) -> usize {
        self.coordinates.len()
    }

    /// The number `r` of angles.
    pub fn angles(&self) -> usize {
        self.coordinates
            .iter()
            .filter(|c| matches!(c, Coordinate::Angle))
            .count()
    }

    /// The number `p` of translations.
    pub fn translations(&self) -> usize {
        self.dim() - self.angles()
    }

    /// Whether every coordinate is an angle (the compact torus `Tᴺ`).
    pub fn is_torus(&self) -> bool {
        self.translations() == 0
    }

    /// The Euler characteristic of the configuration space `Tʳ × Rᵖ`:
    /// `χ(Tʳ) χ(Rᵖ) = 0` if `r ≥ 1`, and `1` for `r = 0` (`Rᵖ` is contractible).
    ///
    /// For a Morse function `V` on the compact torus the critical points satisfy
    /// `Σ (−1)^index = χ`. On `Tʳ × Rᵖ` with `p ≥ 1` (non-compact) the identity needs `V`
    /// proper and bounded below (compact sublevel sets, so no critical point escapes to
    /// infinity); it holds for the point regulator when the prismatic axes' world directions
    /// `A(q_r)` are independent at every revolute configuration (then `V` grows like
    /// `|A q_p|²`), and fails otherwise (a translation the tool does not feel makes `V`
    /// constant along a line). With the stops of a box `Tʳ × Π [lᵢ, uᵢ]`, a manifold with
    /// boundary, the identity for `V` restricted to the box does not hold as such (minima of
    /// `V` on the box can sit on its boundary, where `dV ≠ 0`); the closed loop does not model
    /// stops, so its equilibria are those of `Tʳ × Rᵖ` wherever they lie.
    pub fn euler_characteristic(&self) -> i64 {
        if self.angles() > 0 { 0 } else { 1 }
    }

    /// The point of the domain at `t ∈ [0, 1)ᴺ`: an angle `−π + 2π tᵢ`, a translation
    /// `lowerᵢ + (upperᵢ − lowerᵢ) tᵢ`.
    pub fn scale<Q: Dim>(&self, t: &OVector<f64, Q>) -> OVector<f64, Q>
    where
        DefaultAllocator: Allocator<Q>,
    {
        let mut q = t.clone();
        for (x, c) in q.iter_mut().zip(&self.coordinates) {
            *x = match *c {
                Coordinate::Angle => -PI + 2.0 * PI * *x,
                Coordinate::Interval { lower, upper, .. } => lower + (upper - lower) * *x,
            };
        }
        q
    }

    /// The translations of `q` (indices into `q`) more than `tol` outside their interval.
    pub fn outside(&self, q: &[f64], tol: f64) -> Vec<usize> {
        q.iter()
            .zip(&self.coordinates)
            .enumerate()
            .filter(|(_, (x, c))| match **c {
                Coordinate::Angle => false,
                Coordinate::Interval { lower, upper, .. } => {
                    !(**x >= lower - tol && **x <= upper + tol)
                }
            })
            .map(|(i, _)| i)
            .collect()
    }

    /// `q` with each angle wrapped to `(−π, π]` (translations unchanged).
    pub(crate) fn wrap<Q: Dim>(&self, mut q: OVector<f64, Q>) -> OVector<f64, Q>
    where
        DefaultAllocator: Allocator<Q>,
    {
        for (x, c) in q.iter_mut().zip(&self.coordinates) {
            if let Coordinate::Angle = c {
                *x = wrap_angle(*x);
            }
        }
        q
    }

    /// The chord `a − b`: each angle difference taken the short way round, translations
    /// subtracted.
    pub(crate) fn chord<Q: Dim>(&self, a: &OVector<f64, Q>, b: &OVector<f64, Q>) -> OVector<f64, Q>
    where
        DefaultAllocator: Allocator<Q>,
    {
        self.wrap(a - b)
    }

    /// The max-norm of [`SearchDomain::chord`] (radians and metres alike).
    pub(crate) fn distance<Q: Dim>(&self, a: &OVector<f64, Q>, b: &OVector<f64, Q>) -> f64
    where
        DefaultAllocator: Allocator<Q>,
    {
        self.chord(a, b).amax()
    }

    /// Keeps one point per class (angles modulo 2π, translations by distance: the max-norm of
    /// the chord at most `tol`), the one with the smallest residual (the second entry), sorted
    /// lexicographically by the wrapped point.
    pub(crate) fn dedup<Q: Dim, P>(
        &self,
        mut found: Vec<(OVector<f64, Q>, f64, P)>,
        tol: f64,
    ) -> Vec<(OVector<f64, Q>, f64, P)>
    where
        DefaultAllocator: Allocator<Q>,
    {
        found.sort_by(|a, b| a.1.total_cmp(&b.1));
        let mut kept: Vec<(OVector<f64, Q>, f64, P)> = Vec::new();
        for (q, r, p) in found {
            let q = self.wrap(q);
            if !kept.iter().any(|(k, _, _)| self.distance(&q, k) <= tol) {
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

    /// `Ok` if the domain has `n` coordinates.
    pub(crate) fn check_dim(&self, n: usize) -> Result<(), ControlError> {
        if self.dim() == n {
            Ok(())
        } else {
            Err(ControlError::InvalidParameter {
                name: "domain",
                reason: format!("{} coordinates for a chain of {n} joints", self.dim()),
            })
        }
    }
}

impl fmt::Display for SearchDomain {
    /// `T^r × [l, u]^k (limits) × …`: the angles, then each distinct interval with the number of
    /// translations that share it and whether it is their limits or the default range; `T^0`
    /// for an empty domain.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts: Vec<String> = Vec::new();
        let r = self.angles();
        if r > 0 || self.dim() == 0 {
            parts.push(format!("T^{r}"));
        }
        let mut seen: Vec<Coordinate> = Vec::new();
        for c in &self.coordinates {
            let Coordinate::Interval {
                lower,
                upper,
                from_limits,
            } = *c
            else {
                continue;
            };
            if seen.contains(c) {
                continue;
            }
            seen.push(*c);
            let k = self.coordinates.iter().filter(|d| *d == c).count();
            let power = if k > 1 {
                format!("^{k}")
            } else {
                String::new()
            };
            let what = if from_limits {
                "limits"
            } else {
                "default range"
            };
            parts.push(format!(
                "[{}, {}]{power} ({what})",
                short(lower),
                short(upper)
            ));
        }
        write!(f, "{}", parts.join(" × "))
    }
}

/// `x` as Rust prints it when that is short (`-0.2`, `3`), else to 4 decimals.
fn short(x: f64) -> String {
    let s = format!("{x}");
    if s.len() <= 8 { s } else { format!("{x:.4}") }
}

/// An interval with finite ends and `lower < upper`.
fn check_interval(
    name: &'static str,
    what: &str,
    lower: f64,
    upper: f64,
) -> Result<(), ControlError> {
    if lower.is_finite() && upper.is_finite() && lower < upper {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            name,
            reason: format!(
                "{what} [{lower}, {upper}] is not an interval with finite ends and lower < upper,                  so the search has no range to place starts in"
            ),
        })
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

/// The end of one Levenberg–Marquardt run.
pub(crate) struct LmOutcome {
    /// The final (best) point.
    pub z: DVector<f64>,
    /// The residual there.
    pub residual: DVector<f64>,
}

/// Levenberg–Marquardt for `r(z) = 0` (least squares when overdetermined, minimum-norm steps
/// when underdetermined): steps `(JᵀJ + λI) δ = −Jᵀ r` (solved by
/// [`covariant_mechanics::dense::spd_solve`], which picks nalgebra or faer by size), accepted when they decrease `|r|²`, with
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
            // the one run-time SPD solve (`dense::spd_solve`: nalgebra's Cholesky below 75
            // unknowns, faer's from there, as measured in BENCHMARKS.md); not positive
            // definite in floating point: more damping
            let mut delta = DMatrix::from_iterator(g.len(), 1, g.iter().map(|x| -x));
            if spd_solve(&a, &mut delta).is_err() {
                *lam *= 4.0;
                continue;
            }
            let delta: DVector<f64> = delta.reshape_generic(nalgebra::Dyn(g.len()), nalgebra::U1);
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
/// `(q, residual measure, payload)`, with the angles of `q` wrapped ([`SearchDomain::wrap`]),
/// or `None`.
pub(crate) fn solve_from<Q: Dim, P: Problem<Q>>(
    problem: &P,
    domain: &SearchDomain,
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
        (domain.wrap(head(&out, q)), r, p)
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
    /// The converged runs, deduplicated by the domain ([`SearchDomain::dedup`]):
    /// `(q, residual measure, payload)`, sorted lexicographically by the wrapped `q`.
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

/// The multi-start search: Levenberg–Marquardt on `problem` from each start in `domain` (of
/// dimension `dim`), the converged runs deduplicated by the domain (`dedup_tol`, max-norm of
/// the chord: angles the short way round, translations plainly). Stops early when `meter`'s
/// budget runs out.
pub(crate) fn multistart<Q: Dim, P: Problem<Q>>(
    problem: &P,
    dim: Q,
    domain: &SearchDomain,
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
    for start in starts.iter_in(dim, domain) {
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
        found: domain.dedup(found, dedup_tol),
        planned: starts.count_in(dim.value()),
        starts: tried,
        converged,
        best,
    }
}
