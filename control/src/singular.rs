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
//! - numerically for any chain ([`preimage`]): multi-start Levenberg–Marquardt on the chain's
//!   configuration space `Tʳ × Rᵖ` ([`SearchDomain`]: angles on `[−π, π)`, prismatic joints on
//!   their limits or a default range), converged points deduplicated with angles modulo 2π and
//!   translations by distance;
//!
//! and tests regularity ([`is_regular_value`]).
//!
//! ```
//! use covariant_control::Tool;
//! use covariant_control::singular::{PreimageOptions, is_regular_value, preimage, two_link_preimage};
//! use covariant_mechanics::{KineticMetric, sample_models::paper_arm};
//! use nalgebra::Vector2;
//!
//! let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
//! let frame = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
//! let tool = frame.on(&arm);
//! let x_d = Vector2::new(0.0, 0.6);
//! // Two configurations reach x_d: elbow one way and the other.
//! let exact = two_link_preimage(0.5, 0.5, &x_d).unwrap();
//! let found = preimage(tool, &x_d, &PreimageOptions::default()).unwrap();
//! assert_eq!((exact.len(), found.points.len()), (2, 2));
//! assert!(is_regular_value(tool, &x_d, &PreimageOptions::default()).unwrap().regular);
//! // On the boundary circle |x| = l₁ + l₂ the arm is stretched: a singular value.
//! let edge = is_regular_value(tool, &Vector2::new(0.6, 0.8), &PreimageOptions::default()).unwrap();
//! assert!(!edge.regular && edge.singular_points.len() == 1);
//! ```

use crate::error::ControlError;
pub use crate::multistart::{
    Budget, Coordinate, Exhausted, Limit, SearchDomain, SearchReport, Starts,
};
use crate::multistart::{LmOutcome, Meter, Problem, multistart};
use crate::tool::{ToolMap, ToolOf};
use covariant_mechanics::Kinematics;
use covariant_mechanics::model::JointAllocator;
use nalgebra::{Const, DMatrix, DVector, DefaultAllocator, Dim, OVector, SVector, Vector2};
use std::f64::consts::PI;

/// Relative tolerance on `cos q₂` within which a two-link target counts as lying on a workspace
/// boundary circle (the two elbow branches then coincide and are returned once).
const BOUNDARY_SNAP: f64 = 1e-14;

/// Options of the numerical preimage search [`preimage`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreimageOptions {
    /// The starting points, on `[−π, π)` per revolute joint and the search range of each
    /// prismatic joint ([`SearchDomain::of_chain`]).
    pub starts: Starts,
    /// A start converges when `|x(q) − x_d| ≤ tol` (metres; default `1e-10`).
    pub tol: f64,
    /// Levenberg–Marquardt iterations per start (default 100).
    pub max_iterations: usize,
    /// Converged points closer than this (max-norm of the difference, angles taken the short
    /// way round: radians, and metres for prismatic joints) are the same point (default
    /// `1e-6`).
    pub dedup_tol: f64,
    /// Relative singular-value tolerance of the rank test: `q` is singular when
    /// `σ_min(dx_q) ≤ rank_tol · σ_max(dx_q)` (default `1e-6`; see [`ToolMap::rank`](crate::tool::ToolMap::rank)).
    pub rank_tol: f64,
    /// The search's budget (default [`Budget::default`]). Inside an equilibrium analysis the
    /// analysis's own budget is shared instead.
    pub budget: Budget,
    /// The range `[lower, upper]` (metres) searched for a prismatic joint without position
    /// limits (`None`, the default: [`SearchDomain::default_prismatic_range`], `±` the chain's
    /// reach). A prismatic joint with limits is searched on its limits. Inside an equilibrium
    /// analysis the analysis's own `prismatic_range` is used instead.
    pub prismatic_range: Option<(f64, f64)>,
}

impl Default for PreimageOptions {
    fn default() -> Self {
        PreimageOptions {
            starts: Starts::default(),
            tol: 1e-10,
            max_iterations: 100,
            dedup_tol: 1e-6,
            rank_tol: 1e-6,
            budget: Budget::default(),
            prismatic_range: None,
        }
    }
}

impl PreimageOptions {
    fn validate(&self) -> Result<(), ControlError> {
        self.starts.validate()?;
        positive("tol", self.tol)?;
        positive("dedup_tol", self.dedup_tol)?;
        positive("rank_tol", self.rank_tol)?;
        self.budget.validate()?;
        at_least_one("max_iterations", self.max_iterations)
    }
}

/// The points of `x⁻¹(x_d)` found by [`preimage`] and [`preimage_on`], for `Q` joints
/// (`Const<N>` or `Dyn`): see the alias [`Preimage`].
#[derive(Clone, Debug, PartialEq)]
pub struct PreimageOf<Q: Dim>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// Distinct preimage points, each angle wrapped to `(−π, π]` (prismatic coordinates as
    /// found), sorted lexicographically.
    pub points: Vec<OVector<f64, Q>>,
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
    /// What was searched, and whether the budget ran out (then `points` are those found so
    /// far).
    pub search: SearchReport,
}

/// The preimage of a target under the tool of a chain whose size `N` is fixed at compile time.
pub type Preimage<const N: usize> = PreimageOf<Const<N>>;
/// The preimage of a target under the tool of a chain whose size is known at run time.
pub type DynPreimage = PreimageOf<nalgebra::Dyn>;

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

/// The points of `x⁻¹(x_d)` for a chain of revolute and prismatic joints, found numerically.
///
/// From every starting point of `options.starts` on the chain's [`SearchDomain`] (`[−π, π)`
/// per revolute joint; per prismatic joint its limits, or `options.prismatic_range`, or
/// `±` the chain's reach), Levenberg–Marquardt (a damped Gauss–Newton method) minimises
/// `½ |x(q) − x_d|²` with the analytic Jacobian `dx_q`; a start converges when
/// `|x(q) − x_d| ≤ options.tol`. Converged points have their angles wrapped to `(−π, π]` and
/// are deduplicated with angles modulo 2π (the chart difference of the torus) and translations
/// by distance. The runs are not confined to the start domain: a preimage point with a
/// translation beyond its limits is returned too ([`SearchDomain::outside`] tells). Convergence
/// is fast at regular preimage points (quadratic) and linear at singular ones.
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
/// - `InvalidParameter` for invalid options, a non-finite target, or a bad search range
///   (`options.prismatic_range` not a finite interval with `lower < upper`, or a prismatic
///   joint locked by limits with `lower = upper`: [`SearchDomain::of_chain`]).
pub fn preimage<const N: usize, const D: usize>(
    tool: ToolMap<'_, N, D>,
    x_d: &SVector<f64, D>,
    options: &PreimageOptions,
) -> Result<Preimage<N>, ControlError> {
    preimage_on(tool.tool, tool.model, x_d, options)
}

/// [`preimage`] for a tool frame on any model of its chain, of any size (`Q = Const<N>` or
/// `Dyn`): one implementation for both.
///
/// # Errors
/// As [`preimage`]; and [`ControlError::BudgetExhausted`] if the budget ran out before any
/// start converged (the target is then neither found nor shown unreachable).
///
/// # Example
/// ```
/// use covariant_control::{DynTool, PreimageOptions, singular::preimage_on};
/// use covariant_mechanics::{DynamicLagrangian, sample_models::planar_rods};
/// use nalgebra::{Vector2, Vector3};
/// let arm = DynamicLagrangian::new(planar_rods(&[1.0; 5], &[0.2; 5]).unwrap(), Vector3::zeros()).unwrap();
/// let tool = DynTool::<2>::end_of_planar_arm(arm.chain()).unwrap();
/// let p = preimage_on(&tool, &arm, &Vector2::new(0.5, 0.3), &PreimageOptions::default()).unwrap();
/// assert!(p.continuous && !p.points.is_empty() && !p.search.is_exhausted());
/// for q in &p.points {
///     assert!((tool.position(&arm, q).unwrap() - Vector2::new(0.5, 0.3)).norm() < 1e-10);
/// }
/// ```
pub fn preimage_on<Q, K, const D: usize>(
    tool: &ToolOf<Q, D>,
    model: &K,
    x_d: &SVector<f64, D>,
    options: &PreimageOptions,
) -> Result<PreimageOf<Q>, ControlError>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    options.validate()?;
    let domain = SearchDomain::of_chain(model.chain(), options.prismatic_range)?;
    preimage_metered(
        tool,
        model,
        &domain,
        x_d,
        options,
        &Meter::new(options.budget),
    )
}

/// [`preimage_on`] on `domain`, spending from `meter` (an analysis's shared budget).
pub(crate) fn preimage_metered<Q, K, const D: usize>(
    tool: &ToolOf<Q, D>,
    model: &K,
    domain: &SearchDomain,
    x_d: &SVector<f64, D>,
    options: &PreimageOptions,
    meter: &Meter,
) -> Result<PreimageOf<Q>, ControlError>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    options.validate()?;
    domain.check_dim(model.chain().dof())?;
    tool.check_model(model)?;
    if !x_d.iter().all(|x| x.is_finite()) {
        return Err(ControlError::InvalidParameter {
            name: "target",
            reason: "not finite".into(),
        });
    }
    meter.phase("preimage");
    let search = multistart(
        &Reach {
            tool,
            model,
            x_d,
            tol: options.tol,
        },
        model.dim(),
        domain,
        &options.starts,
        options.max_iterations,
        options.dedup_tol,
        meter,
    );
    let report = meter.report(search.planned, search.starts, search.converged);
    if search.found.is_empty() {
        if report.is_exhausted() {
            return Err(ControlError::BudgetExhausted {
                what: "preimage",
                report: Box::new(report),
            });
        }
        let (res, q) = match search.best {
            Some((r, q)) => (r, domain.wrap(q)),
            None => (
                f64::INFINITY,
                OVector::<f64, Q>::zeros_generic(model.dim(), Const::<1>),
            ),
        };
        return Err(ControlError::OutsideWorkspace {
            target: x_d.iter().copied().collect(),
            distance: res,
            reason: format!(
                "x_d = {} appears to be outside the workspace x(M): none of {} starts reached \
                 |x(q) − x_d| ≤ {:e}; the closest point found is {res:.3e} away, at q = {}",
                fmt_vec(x_d.as_slice()),
                search.starts,
                options.tol,
                fmt_vec(q.as_slice())
            ),
        });
    }
    let (points, residuals) = search.found.into_iter().map(|(q, r, ())| (q, r)).unzip();
    Ok(PreimageOf {
        points,
        residuals,
        starts: search.starts,
        converged_starts: search.converged,
        continuous: model.chain().dof() > D,
        search: report,
    })
}

/// `x(q) − x_d = 0`, the preimage problem.
struct Reach<'a, Q: Dim, K, const D: usize> {
    tool: &'a ToolOf<Q, D>,
    model: &'a K,
    x_d: &'a SVector<f64, D>,
    tol: f64,
}

impl<Q, K, const D: usize> Problem<Q> for Reach<'_, Q, K, D>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    type Payload = ();
    fn start(&self, q: &OVector<f64, Q>) -> DVector<f64> {
        DVector::from_column_slice(q.as_slice())
    }
    fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let q = config(self.model.dim(), z)?;
        let (x, j) = self.model.with_links(&q, |links| {
            self.tool.value_and_jacobian_from(self.model.chain(), links)
        });
        let r = DVector::from_column_slice((x - self.x_d).as_slice());
        Some((r, DMatrix::from_column_slice(D, j.ncols(), j.as_slice())))
    }
    fn done(&self, r: &DVector<f64>) -> bool {
        r.norm() <= self.tol
    }
    fn measure(&self, out: &LmOutcome) -> (f64, ()) {
        (out.residual.norm(), ())
    }
}

/// The configuration `q`, the first `dim` entries of `z`, if finite.
pub(crate) fn config<Q: Dim>(dim: Q, z: &DVector<f64>) -> Option<OVector<f64, Q>>
where
    DefaultAllocator: JointAllocator<Q>,
{
    let q = &z.as_slice()[..dim.value()];
    q.iter()
        .all(|x| x.is_finite())
        .then(|| OVector::<f64, Q>::from_column_slice_generic(dim, Const::<1>, q))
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
    tool: ToolMap<'_, N, D>,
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
    let r = x_d.norm();
    ControlError::OutsideWorkspace {
        target: x_d.iter().copied().collect(),
        distance: (inner - r).max(r - outer),
        reason: format!(
            "x_d = {} is outside the workspace |l1 − l2| ≤ |x| ≤ l1 + l2, i.e. {inner} ≤ |x| ≤ \
             {outer}: |x_d| = {}",
            fmt_vec(x_d.as_slice()),
            x_d.norm()
        ),
    }
}
