//! The equilibria of the closed loop, found and classified (Theorems 3.2 and 3.4 of the paper, in
//! the form that is true).
//!
//! **Unconstrained.** Under the regulator of Theorem 3.2 the closed loop is
//! `D q'/dt = −grad_g V − k q'`, whose equilibria are `{dV = 0} × {0}`: the critical points of the
//! artificial potential `V` on `M`. With `V = k₁/2 |x − x_d|²`, `dV_q = k₁ (x − x_d)ᵀ dx_q`
//! vanishes on `x⁻¹(x_d)` and also at singular points where `x − x_d ⊥ im dx_q`: the *spurious*
//! equilibria. They are found by multi-start Newton on `dV = 0` (Levenberg–Marquardt, a damped
//! Newton method, with the coordinate Hessian of `V` by automatic differentiation) from a
//! deterministic start set on the torus `[−π, π)ᴺ`, deduplicated modulo 2π, and classified by
//! the Morse index of the covariant Hessian `Hess V = ∂²V − Γ dV` of the kinetic metric: the
//! number of negative eigenvalues of `Hess V` as a g-self-adjoint operator (`Hess V w = λ G w`).
//! At a critical point `Hess V` equals the coordinate Hessian, and by Sylvester's law of inertia
//! the index does not depend on the metric. On the torus (Euler characteristic 0) the critical
//! points of a Morse function satisfy `Σ (−1)^index = 0` and number at least 4 for `N = 2`.
//!
//! **Constrained.** Under the constrained regulator of Theorem 3.4 the motion stays on
//! `N = Ψ⁻¹(0)`, `Ψ = Φ ∘ x`, and the equilibria are the critical points of `V|N`:
//! `dV_q = μ dΨ_q` with `Ψ(q) = 0`. They are found by Newton (Levenberg–Marquardt) on the
//! Lagrange system of `N + 1` equations in `(q, μ)`,
//!
//! ```text
//! dV(q) − μ dΨ(q) = 0,   Ψ(q) = 0,
//! Jacobian [ ∂²V − μ ∂²Ψ   −dΨᵀ ]
//!          [ dΨ              0  ],
//! ```
//!
//! and classified by the covariant Hessian of the Lagrangian `L = V − μ Ψ` restricted to
//! `T_q N = ker dΨ_q`, which is the covariant Hessian of `V|N` for the induced metric.
//!
//! **Hypotheses.** Each [`Analysis`] carries a [`Hypotheses`] report of what the theorems need
//! and where it fails: (a) whether `x⁻¹(x_d)` contains singular points (Theorem 3.2's hypothesis
//! restricted to the goal set); (b) Theorem 3.4's surface condition "for all `q ∈ N` with
//! `x(q) − x_d` normal to `S` at `x(q)`, `x(q) = x_d`"; (c) whether `x_d ∈ S` at all.
//!
//! ```
//! use covariant_control::{Tool, ToolRegulator};
//! use covariant_control::equilibria::{EquilibriumOptions, Kind, analyze_regulator};
//! use covariant_mechanics::{KineticMetric, sample_models::paper_arm};
//! use nalgebra::Vector2;
//!
//! let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
//! let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
//! let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
//! let a = analyze_regulator(&reg, &arm, &EquilibriumOptions::default()).unwrap();
//! // Two minima at x_d (the elbow branches) and four spurious equilibria at singular points.
//! assert_eq!(a.minima().count(), 2);
//! assert_eq!(a.spurious().count(), 4);
//! assert_eq!(a.euler_sum(), Some(0));
//! assert!(a.hypotheses.regular_value && !a.hypotheses.holds());
//! ```

use crate::error::ControlError;
use crate::multistart::{LmOutcome, Problem, Search, Starts, dedup, multistart, solve_from};
use crate::regulator::ToolRegulator;
use crate::singular::{PreimageOptions, at_least_one, check_revolute, fmt_vec, positive, preimage};
use crate::surface::{Surface, ToolConstraint};
use crate::tool::ToolMap;
use covariant_geom::chart::second_jet;
use covariant_geom::spaces::FlatTorus;
use covariant_geom::{Chart, GeomError, LevelSet, Metric, Real, ScalarField, SmoothMap, calculus};
use covariant_mechanics::KineticMetric;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use std::fmt;

/// The type of a critical point, by the Morse index of its (covariant) Hessian on a manifold of
/// dimension `n` (`n = N` unconstrained, `n = N − 1` on `N = Ψ⁻¹(0)`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Index 0, non-degenerate: a strict local minimum (asymptotically stable under damping).
    Minimum,
    /// Index `i` with `0 < i < n`, non-degenerate (unstable).
    Saddle(usize),
    /// Index `n`, non-degenerate: a strict local maximum (unstable).
    Maximum,
    /// A zero eigenvalue within tolerance: not a Morse critical point (for example a point of a
    /// continuum of critical points such as a self-motion manifold), or a point of `N` where
    /// `dΨ` vanishes and `N` is not a submanifold.
    Degenerate,
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Kind::Minimum => write!(f, "minimum"),
            Kind::Saddle(i) => write!(f, "saddle (index {i})"),
            Kind::Maximum => write!(f, "maximum"),
            Kind::Degenerate => write!(f, "degenerate"),
        }
    }
}

/// One equilibrium `(q, 0)` of the closed loop: a critical point of `V` (or of `V|N`).
#[derive(Clone, Debug, PartialEq)]
pub struct Equilibrium<const N: usize, const D: usize> {
    /// The configuration, each coordinate wrapped to `(−π, π]`.
    pub q: SVector<f64, N>,
    /// The tool position `x(q)`.
    pub tool: SVector<f64, D>,
    /// The potential `V(q)`.
    pub value: f64,
    /// The residual of the critical-point equations: `|dV_q|` unconstrained,
    /// `|dV_q − μ dΨ_q| + |Ψ(q)|` constrained.
    pub residual: f64,
    /// The Lagrange multiplier `μ` of `dV = μ dΨ` (constrained only). Not unique where `dΨ`
    /// vanishes (then `kind` is [`Kind::Degenerate`]).
    pub multiplier: Option<f64>,
    /// The eigenvalues, ascending, of the covariant Hessian as a g-self-adjoint operator
    /// (`Hess w = λ G w`; on `T_q N` for the constrained case). Their signs are the inertia of
    /// the Hessian. Empty where `dΨ` vanishes.
    pub eigenvalues: Vec<f64>,
    /// The Morse index: the number of negative eigenvalues (beyond the degeneracy tolerance).
    pub morse_index: usize,
    /// Minimum, saddle, maximum or degenerate.
    pub kind: Kind,
    /// `|x(q) − x_d| > tool_tol`: an equilibrium that is not at the target.
    pub spurious: bool,
    /// `|x(q) − x_d|`.
    pub tool_error: f64,
    /// Whether `q` is a singular point of the tool (`rank dx_q < D`).
    pub singular: bool,
}

/// Options of the equilibrium search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EquilibriumOptions {
    /// Starting points on `[−π, π)ᴺ` (default: 128 Kronecker points).
    pub starts: Starts,
    /// Levenberg–Marquardt iterations per start (default 100).
    pub max_iterations: usize,
    /// A start converges when `|dV| ≤ gradient_tol` (constrained: `|dV − μ dΨ| ≤ gradient_tol`)
    /// (default `1e-8`).
    pub gradient_tol: f64,
    /// and, constrained, `|Ψ| ≤ constraint_tol` (default `1e-10`).
    pub constraint_tol: f64,
    /// Converged points closer than this modulo 2π (max-norm, radians) are the same point
    /// (default `1e-6`).
    pub dedup_tol: f64,
    /// An eigenvalue `λ` is zero when `|λ| ≤ degenerate_tol · max |λ|` (default `1e-6`).
    pub degenerate_tol: f64,
    /// An equilibrium is spurious when `|x(q) − x_d| > tool_tol` (metres; default `1e-6`).
    /// Also the tolerance on `|Φ(x_d)|` for "`x_d` lies on `S`".
    pub tool_tol: f64,
    /// Relative singular-value tolerance of the tool's rank test (default `1e-6`).
    pub rank_tol: f64,
    /// `x(q) − x_d` counts as normal to `S` when its tangential part is at most
    /// `normal_tol · |x(q) − x_d|` (default `1e-6`).
    pub normal_tol: f64,
    /// Options of the preimage search behind hypothesis (a).
    pub preimage: PreimageOptions,
}

impl Default for EquilibriumOptions {
    fn default() -> Self {
        EquilibriumOptions {
            starts: Starts::Kronecker { count: 128 },
            max_iterations: 100,
            gradient_tol: 1e-8,
            constraint_tol: 1e-10,
            dedup_tol: 1e-6,
            degenerate_tol: 1e-6,
            tool_tol: 1e-6,
            rank_tol: 1e-6,
            normal_tol: 1e-6,
            preimage: PreimageOptions::default(),
        }
    }
}

impl EquilibriumOptions {
    fn validate(&self) -> Result<(), ControlError> {
        self.starts.validate()?;
        for (name, x) in [
            ("gradient_tol", self.gradient_tol),
            ("constraint_tol", self.constraint_tol),
            ("dedup_tol", self.dedup_tol),
            ("degenerate_tol", self.degenerate_tol),
            ("tool_tol", self.tool_tol),
            ("rank_tol", self.rank_tol),
            ("normal_tol", self.normal_tol),
        ] {
            positive(name, x)?;
        }
        at_least_one("max_iterations", self.max_iterations)
    }
}

/// Hypothesis (b) and (c) of Theorem 3.4, for a surface `S = Φ⁻¹(0)` and a target `x_d`.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceHypotheses<const N: usize> {
    /// `Φ(x_d)`, which is `Ψ(q)` at every preimage point `q ∈ x⁻¹(x_d)`.
    pub target_value: f64,
    /// (c) `|Φ(x_d)| ≤ tool_tol`: the target lies on `S`, so `x⁻¹(x_d) ⊂ N`.
    pub target_on_surface: bool,
    /// (b) No configuration `q ∈ N` was found with `x(q) − x_d` normal to `S` at `x(q)` and
    /// `x(q) ≠ x_d`: Theorem 3.4's surface condition.
    pub condition_holds: bool,
    /// The configurations violating (b): `q ∈ N`, `x(q) ≠ x_d`, `x(q) − x_d ⊥ T_{x(q)} S`.
    pub violations: Vec<SVector<f64, N>>,
    /// Points of `N` met by the search where `dΨ_q` vanishes (`N` is not a submanifold there and
    /// the contact force of Theorem 3.3 is 0/0).
    pub constraint_singular: Vec<SVector<f64, N>>,
    /// Whether `N = Ψ⁻¹(0)` was found to be non-empty (some start reached `Ψ = 0`).
    pub surface_reachable: bool,
}

/// One way in which the hypotheses of Theorems 3.2 and 3.4 fail, with its data. `Display` gives
/// the sentence a report prints (with at most [`Failure::EXAMPLES`] example points; the full
/// lists are in the variant).
#[derive(Clone, Debug, PartialEq)]
pub enum Failure<const N: usize> {
    /// The target is outside the workspace `x(M)`.
    Unreachable {
        /// Its distance to the workspace (the smallest `|x(q) − x_d|` found).
        distance: f64,
        /// The search's explanation.
        reason: String,
    },
    /// (a) The target is a singular value: `x⁻¹(x_d)` contains singular points, so Theorem
    /// 3.2's hypothesis fails on the goal set itself.
    SingularTarget {
        /// The singular preimage points.
        points: Vec<SVector<f64, N>>,
    },
    /// Equilibria with `x(q) ≠ x_d`: LaSalle's principle gives convergence to the equilibria, a
    /// larger set than `x⁻¹(x_d) × {0}`; states on their stable manifolds miss the target.
    Spurious {
        /// Critical points of `V|N` (Theorem 3.4) rather than of `V` (Theorem 3.2).
        constrained: bool,
        /// The spurious configurations.
        points: Vec<SVector<f64, N>>,
        /// How many connected components they form ([`Analysis::components`]).
        components: usize,
    },
    /// Equilibria with a zero Hessian eigenvalue: not isolated or not Morse (for example points
    /// of a self-motion manifold of a redundant chain; a posture term makes them isolated).
    Degenerate {
        /// The degenerate configurations.
        points: Vec<SVector<f64, N>>,
        /// How many connected components they form ([`Analysis::components`]).
        components: usize,
    },
    /// (c) The target is not on the surface: `Φ(x_d) ≠ 0`, so no configuration of `N` puts the
    /// tool at the target.
    TargetOffSurface {
        /// `Φ(x_d)`.
        value: f64,
    },
    /// `N = Ψ⁻¹(0)` appears empty: no start reached `Ψ = 0`, so `S` misses the workspace.
    SurfaceUnreachable,
    /// (b) Theorem 3.4's surface condition fails: `x(q) − x_d` is normal to `S` at `x(q) ≠ x_d`.
    SurfaceCondition {
        /// The violating configurations of `N`.
        points: Vec<SVector<f64, N>>,
    },
    /// `dΨ` vanishes on `N`: `N` is not a submanifold there and the contact force of Theorem
    /// 3.3 is 0/0.
    ConstraintSingular {
        /// The configurations of `N` where `dΨ = 0`.
        points: Vec<SVector<f64, N>>,
    },
}

impl<const N: usize> Failure<N> {
    /// How many example points `Display` prints.
    pub const EXAMPLES: usize = 3;

    /// The configurations the failure is about (empty for those without points).
    pub fn points(&self) -> &[SVector<f64, N>] {
        match self {
            Failure::SingularTarget { points }
            | Failure::Spurious { points, .. }
            | Failure::Degenerate { points, .. }
            | Failure::SurfaceCondition { points }
            | Failure::ConstraintSingular { points } => points,
            Failure::Unreachable { .. }
            | Failure::TargetOffSurface { .. }
            | Failure::SurfaceUnreachable => &[],
        }
    }
}

impl<const N: usize> fmt::Display for Failure<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let pts = || join_points(self.points(), Failure::<N>::EXAMPLES);
        match self {
            Failure::Unreachable { reason, .. } => write!(f, "x_d is not reachable: {reason}"),
            Failure::SingularTarget { .. } => write!(
                f,
                "(a) x_d is a singular value: x⁻¹(x_d) contains the singular point(s) q = {} \
                 (Theorem 3.2's hypothesis fails on the goal set itself)",
                pts()
            ),
            Failure::Spurious {
                constrained,
                points,
                components,
            } => write!(
                f,
                "{} spurious equilibria in {components} connected component(s) ({} with \
                 x(q) ≠ x_d) at q = {}. LaSalle's principle gives convergence to the equilibria, \
                 a larger set than x⁻¹(x_d) × {{0}}; initial states on their stable manifolds do \
                 not reach the target (Theorem {}'s conclusion fails there)",
                points.len(),
                if *constrained {
                    "critical points of V on N"
                } else {
                    "{dV = 0}"
                },
                pts(),
                if *constrained { "3.4" } else { "3.2" }
            ),
            Failure::Degenerate { points, components } => write!(
                f,
                "{} degenerate equilibria in {components} connected component(s) (a zero \
                 Hessian eigenvalue: not isolated or not Morse, e.g. a self-motion manifold of a \
                 redundant chain; a posture term makes them isolated) at q = {}",
                points.len(),
                pts()
            ),
            Failure::TargetOffSurface { value } => write!(
                f,
                "(c) x_d is not on S: Φ(x_d) = {value:.6} ≠ 0, so Ψ ≠ 0 on x⁻¹(x_d) and no \
                 configuration of N puts the tool at the target"
            ),
            Failure::SurfaceUnreachable => write!(
                f,
                "N = Ψ⁻¹(0) appears empty: no start reached Ψ = 0, so S does not meet the workspace"
            ),
            Failure::SurfaceCondition { points } => write!(
                f,
                "(b) Theorem 3.4's surface condition fails: x(q) − x_d is normal to S at \
                 x(q) ≠ x_d for {} configuration(s), q = {}",
                points.len(),
                pts()
            ),
            Failure::ConstraintSingular { points } => write!(
                f,
                "dΨ vanishes on N at {} configuration(s), q = {}: N is not a submanifold there \
                 and the contact force of Theorem 3.3 is 0/0",
                points.len(),
                pts()
            ),
        }
    }
}

/// What Theorems 3.2 and 3.4 assume, checked where it matters, with the reasons it fails.
#[derive(Clone, Debug, PartialEq)]
pub struct Hypotheses<const N: usize> {
    /// `x_d ∈ x(M)`: the preimage search converged.
    pub target_reachable: bool,
    /// The preimage points found, `x⁻¹(x_d)` (samples of it for a redundant chain).
    pub preimage: Vec<SVector<f64, N>>,
    /// (a) The singular points in `x⁻¹(x_d)`.
    pub singular_preimage: Vec<SVector<f64, N>>,
    /// (a) `x_d` is reachable and a regular value: every preimage point is regular. This is
    /// Theorem 3.2's hypothesis "no singularities" restricted to the goal set, the only place
    /// it can hold on a compact configuration space.
    pub regular_value: bool,
    /// (b), (c): the surface hypotheses of Theorem 3.4 (constrained analyses only).
    pub surface: Option<SurfaceHypotheses<N>>,
    /// What fails, one entry per kind of failure (empty when everything holds): unreachable or
    /// singular targets, spurious or degenerate equilibria, surface-condition violations, a target
    /// off the surface, vanishing constraint gradients.
    pub failures: Vec<Failure<N>>,
}

impl<const N: usize> Hypotheses<N> {
    /// Whether nothing failed: the target is a reachable regular value, every equilibrium is at
    /// the target and non-degenerate, and (constrained) `x_d ∈ S` and the surface condition
    /// holds. If the search found every equilibrium, LaSalle's principle then gives convergence
    /// to `x⁻¹(x_d)` from every initial state (a multi-start search can miss points; compare
    /// [`Analysis::euler_sum`] with the Euler characteristic as a check).
    pub fn holds(&self) -> bool {
        self.failures.is_empty()
    }
}

/// A connected set of equilibria: one isolated critical point, or the samples the search found
/// of one connected manifold of critical points (for example a self-motion manifold of a
/// redundant chain, on which the tool does not move), which a report should show once.
///
/// Two equilibria are put in one component when they have the same value of `V`, the same
/// number of zero and of negative Hessian eigenvalues, and a path between them along the
/// critical set: the short-way chord on the torus, in steps of at most
/// [`Component::STEP`] radians, each point pulled back onto the critical set by Newton, with
/// consecutive points within three steps of each other. Samples that no such path joins stay
/// apart (a sparse sampling can split one manifold; it never merges two).
#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    /// Indices into [`Analysis::equilibria`], in its order.
    pub members: Vec<usize>,
    /// The dimension of the critical manifold: the number of zero Hessian eigenvalues at its
    /// members (0 for a non-degenerate, isolated point; `N − D` for a self-motion manifold of a
    /// regular value). Not known (0) where `dΨ` vanishes and the Hessian on `T N` is undefined.
    pub dimension: usize,
    /// The number of negative Hessian eigenvalues (the Morse–Bott index): 0 for a manifold of
    /// minima.
    pub morse_index: usize,
    /// `V` on the component (constant on a connected set of critical points).
    pub value: f64,
    /// Whether the tool is away from the target there.
    pub spurious: bool,
}

impl Component {
    /// The largest step, in radians, of the connecting paths.
    pub const STEP: f64 = 0.05;
}

/// The equilibria of the closed loop and the hypotheses report.
#[derive(Clone, Debug, PartialEq)]
pub struct Analysis<const N: usize, const D: usize> {
    /// The distinct equilibria found, by increasing `V`.
    pub equilibria: Vec<Equilibrium<N, D>>,
    /// Whether these are the critical points of `V|N` (constrained) or of `V` on `M`.
    pub constrained: bool,
    /// Number of starting points tried.
    pub starts: usize,
    /// Number of starts that converged (before deduplication).
    pub converged_starts: usize,
    /// The equilibria grouped into connected components (see [`Component`]), by increasing
    /// `V`: a self-motion manifold of a redundant chain is one component however many of its
    /// points the search found.
    pub components: Vec<Component>,
    /// What the theorems assume, and where it fails.
    pub hypotheses: Hypotheses<N>,
}

impl<const N: usize, const D: usize> Analysis<N, D> {
    /// The non-degenerate minima (the asymptotically stable equilibria).
    pub fn minima(&self) -> impl Iterator<Item = &Equilibrium<N, D>> {
        self.equilibria.iter().filter(|e| e.kind == Kind::Minimum)
    }

    /// The spurious equilibria (`x(q) ≠ x_d`).
    pub fn spurious(&self) -> impl Iterator<Item = &Equilibrium<N, D>> {
        self.equilibria.iter().filter(|e| e.spurious)
    }

    /// `Σ (−1)^index` over the equilibria if all are non-degenerate (`None` otherwise). For a
    /// Morse function on a compact manifold this is its Euler characteristic (0 on the torus
    /// `Tᴺ`, 0 on a union of circles `N ⊂ T²`), so a non-zero sum means the search missed points.
    pub fn euler_sum(&self) -> Option<i64> {
        self.equilibria
            .iter()
            .map(|e| match e.kind {
                Kind::Degenerate => None,
                _ => Some(if e.morse_index % 2 == 0 { 1 } else { -1 }),
            })
            .sum()
    }

    /// How many equilibria have each Morse index `0..=n` (degenerate ones excluded).
    pub fn index_counts(&self) -> Vec<usize> {
        let n = if self.constrained {
            N.saturating_sub(1)
        } else {
            N
        };
        let mut counts = vec![0; n + 1];
        for e in &self.equilibria {
            if e.kind != Kind::Degenerate && e.morse_index <= n {
                counts[e.morse_index] += 1;
            }
        }
        counts
    }
}

impl<const N: usize, const D: usize> fmt::Display for Analysis<N, D> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} equilibria in {} connected component(s) ({}; {} of {} starts converged):",
            self.equilibria.len(),
            self.components.len(),
            if self.constrained {
                "critical points of V on N"
            } else {
                "critical points of V"
            },
            self.converged_starts,
            self.starts
        )?;
        for c in &self.components {
            let e = &self.equilibria[c.members[0]];
            let manifold = if c.members.len() > 1 || c.dimension > 0 {
                format!(
                    "  ({} sample(s) of a {}-dimensional manifold of critical points, \
                     Morse–Bott index {})",
                    c.members.len(),
                    c.dimension,
                    c.morse_index
                )
            } else {
                String::new()
            };
            writeln!(
                f,
                "  q = {}  x = {}  V = {:.6}  {}{}{}{manifold}",
                fmt_vec(e.q.as_slice()),
                fmt_vec(e.tool.as_slice()),
                e.value,
                e.kind,
                if e.spurious { ", spurious" } else { "" },
                if e.singular { ", singular point" } else { "" }
            )?;
        }
        if self.hypotheses.holds() {
            writeln!(f, "hypotheses: all hold")
        } else {
            writeln!(f, "hypotheses fail:")?;
            for r in &self.hypotheses.failures {
                writeln!(f, "  - {r}")?;
            }
            Ok(())
        }
    }
}

/// The equilibria of the unconstrained closed loop `D q'/dt = −grad_g V − k q'` of Theorem 3.2:
/// the critical points of the potential `V` (any 2π-periodic scalar field on the torus chart,
/// typically a [`ToolRegulator`], which includes its posture term) for the tool `tool` and target
/// `target`, classified with the kinetic metric of the tool's chain, and the hypotheses report
/// (a) (see the module documentation).
///
/// # Errors
/// Invalid options or target, a chain with a prismatic joint, a metric that is not positive
/// definite at an equilibrium, or [`GeomError::NotConverged`] if no start converged.
pub fn analyze<V, const N: usize, const D: usize>(
    potential: &V,
    tool: ToolMap<'_, N, D>,
    target: &SVector<f64, D>,
    options: &EquilibriumOptions,
) -> Result<Analysis<N, D>, ControlError>
where
    V: ScalarField<N> + ?Sized,
{
    options.validate()?;
    check_revolute(tool)?;
    check_target(target)?;
    let metric = tool.model;
    let problem = critical(potential, options);
    let search = search(&problem, options);
    if search.found.is_empty() {
        let (residual, q) = search.best.unwrap_or((f64::INFINITY, SVector::zeros()));
        return Err(GeomError::NotConverged {
            what: "critical points of the potential (no start converged)",
            iterations: options.max_iterations,
            residual,
            estimate: q.iter().copied().collect(),
        }
        .into());
    }
    let mut equilibria = Vec::with_capacity(search.found.len());
    for &(q, residual, ()) in &search.found {
        let h = calculus::hessian(metric, potential, &q)?;
        let (g, _) = metric.factor(&q)?;
        let eigenvalues =
            generalized_eigenvalues(&to_dmatrix(&h), &to_dmatrix(&g)).ok_or_else(|| not_pd(&q))?;
        let (morse_index, kind) = classify(&eigenvalues, N, options.degenerate_tol);
        equilibria.push(equilibrium(
            tool,
            target,
            q,
            potential.value(&q),
            residual,
            None,
            eigenvalues,
            morse_index,
            kind,
            options,
        ));
    }
    sort_by_value(&mut equilibria);
    let components = components(&equilibria, &problem, potential, options);
    let mut hypotheses = goal_hypotheses(tool, target, options)?;
    push_equilibrium_failures(&mut hypotheses.failures, &equilibria, &components, false);
    Ok(Analysis {
        equilibria,
        components,
        constrained: false,
        starts: search.starts,
        converged_starts: search.converged,
        hypotheses,
    })
}

/// [`analyze`] for a regulator's own potential, tool and target.
///
/// # Errors
/// As [`analyze`].
pub fn analyze_regulator<const N: usize, const D: usize>(
    regulator: &ToolRegulator<N, D>,
    model: &KineticMetric<N>,
    options: &EquilibriumOptions,
) -> Result<Analysis<N, D>, ControlError> {
    analyze(
        &regulator.potential_on(model),
        regulator.tool.on(model),
        &regulator.target,
        options,
    )
}

/// The equilibria of the constrained closed loop of Theorem 3.4: the critical points of
/// `V|N` on `N = Ψ⁻¹(0)`, `Ψ = Φ ∘ x`, i.e. the solutions `(q, μ)` of `dV = μ dΨ`, `Ψ = 0`,
/// classified by the covariant Hessian of `V − μ Ψ` restricted to `T_q N = ker dΨ_q`; with the
/// hypotheses report (a), (b), (c) (see the module documentation and [`surface_condition`]).
///
/// If no start reaches `Ψ = 0` the surface misses the workspace: the analysis has no equilibria
/// and the report says so.
///
/// # Errors
/// As [`analyze`], except that an empty result is not an error.
pub fn analyze_constrained<V, S, const N: usize, const D: usize>(
    potential: &V,
    tool: ToolMap<'_, N, D>,
    target: &SVector<f64, D>,
    surface: &S,
    options: &EquilibriumOptions,
) -> Result<Analysis<N, D>, ControlError>
where
    V: ScalarField<N> + ?Sized,
    S: Surface<D>,
{
    options.validate()?;
    check_revolute(tool)?;
    check_target(target)?;
    let metric = tool.model;
    let psi = ToolConstraint::new(tool, surface);
    let problem = constrained_critical(potential, &psi, options);
    let search = search(&problem, options);
    let mut equilibria = Vec::with_capacity(search.found.len());
    for &(q, residual, mu) in &search.found {
        let (eigenvalues, morse_index, kind) =
            classify_constrained(potential, &psi, metric, &q, mu, options)?;
        equilibria.push(equilibrium(
            tool,
            target,
            q,
            potential.value(&q),
            residual,
            Some(mu),
            eigenvalues,
            morse_index,
            kind,
            options,
        ));
    }
    sort_by_value(&mut equilibria);
    let mut hypotheses = goal_hypotheses(tool, target, options)?;
    let surf = surface_condition(tool, target, surface, options)?;
    let failures = &mut hypotheses.failures;
    if !surf.target_on_surface {
        failures.push(Failure::TargetOffSurface {
            value: surf.target_value,
        });
    }
    if !surf.surface_reachable {
        failures.push(Failure::SurfaceUnreachable);
    }
    if !surf.condition_holds {
        failures.push(Failure::SurfaceCondition {
            points: surf.violations.clone(),
        });
    }
    let mut singular_n: Vec<SVector<f64, N>> = surf.constraint_singular.clone();
    for e in &equilibria {
        if e.eigenvalues.is_empty() && e.kind == Kind::Degenerate {
            singular_n.push(e.q);
        }
    }
    let singular_n: Vec<_> = dedup(
        singular_n.into_iter().map(|q| (q, 0.0, ())).collect(),
        options.dedup_tol,
    )
    .into_iter()
    .map(|(q, _, ())| q)
    .collect();
    if !singular_n.is_empty() {
        failures.push(Failure::ConstraintSingular {
            points: singular_n.clone(),
        });
    }
    let components = components(&equilibria, &problem, potential, options);
    push_equilibrium_failures(failures, &equilibria, &components, true);
    hypotheses.surface = Some(SurfaceHypotheses {
        constraint_singular: singular_n,
        ..surf
    });
    Ok(Analysis {
        equilibria,
        components,
        constrained: true,
        starts: search.starts,
        converged_starts: search.converged,
        hypotheses,
    })
}

/// [`analyze_constrained`] for a regulator's own potential, tool and target.
///
/// # Errors
/// As [`analyze_constrained`].
pub fn analyze_regulator_constrained<S: Surface<D>, const N: usize, const D: usize>(
    regulator: &ToolRegulator<N, D>,
    model: &KineticMetric<N>,
    surface: &S,
    options: &EquilibriumOptions,
) -> Result<Analysis<N, D>, ControlError> {
    analyze_constrained(
        &regulator.potential_on(model),
        regulator.tool.on(model),
        &regulator.target,
        surface,
        options,
    )
}

/// Theorem 3.4's hypotheses on the surface: (c) whether `x_d ∈ S` (`Φ(x_d) = 0`), and (b) the
/// surface condition "for every `q ∈ N` with `x(q) − x_d ∈ (T_{x(q)} S)^⊥`, `x(q) = x_d`".
///
/// Every `q ∈ N` with `x(q) − x_d = c ∇Φ(x(q))` is a critical point of
/// `V₀ = ½ |x − x_d|²` on `N` (`dV₀ = dxᵀ (x − x_d) = c dΨ`), and conversely at a regular point
/// of `x` (`dxᵀ` injective) a critical point of `V₀|N` has `x − x_d` normal to `S`. So the
/// condition fails exactly when `V₀|N` has a spurious critical point that is a regular point of
/// `x`, or a spurious singular one where normality happens to hold. This function finds the
/// critical points of `V₀|N` (as [`analyze_constrained`] does) and tests normality at each
/// spurious one directly. The condition involves `x`, `x_d` and `S` only, not the gains or a
/// posture term.
///
/// Points of `N` where `dΨ` vanishes (the [`LevelSet`] rank test with the kinetic metric) are
/// listed separately in [`SurfaceHypotheses::constraint_singular`].
///
/// # Errors
/// Invalid options or target, a chain with a prismatic joint, or a metric that is not positive
/// definite at a critical point.
pub fn surface_condition<S, const N: usize, const D: usize>(
    tool: ToolMap<'_, N, D>,
    target: &SVector<f64, D>,
    surface: &S,
    options: &EquilibriumOptions,
) -> Result<SurfaceHypotheses<N>, ControlError>
where
    S: Surface<D>,
{
    options.validate()?;
    check_revolute(tool)?;
    check_target(target)?;
    let target_value = surface.phi(target);
    let metric = tool.model;
    let psi = ToolConstraint::new(tool, surface);
    let level = LevelSet::new(metric, &psi);
    let v0 = ToolDistance { tool, target };
    let search = search(&constrained_critical(&v0, &psi, options), options);
    let mut violations = Vec::new();
    let mut constraint_singular = Vec::new();
    for &(q, _, _) in &search.found {
        let x = tool.value(&q);
        let e = x - target;
        let (_, grad_phi) = PhiField(surface).differential(&x);
        match level.normal_space(&q) {
            Ok(_) => {}
            Err(GeomError::RankDeficient { .. }) => constraint_singular.push(q),
            Err(e) => return Err(e.into()),
        }
        if e.norm() <= options.tool_tol {
            continue;
        }
        let gn = grad_phi.norm();
        if gn == 0.0 {
            // Φ is not submersive at x(q): S has no normal line there
            continue;
        }
        let n = grad_phi / gn;
        let tangential = e - n * e.dot(&n);
        if tangential.norm() <= options.normal_tol * e.norm() {
            violations.push(q);
        }
    }
    Ok(SurfaceHypotheses {
        target_value,
        target_on_surface: target_value.abs() <= options.tool_tol,
        condition_holds: violations.is_empty(),
        violations,
        constraint_singular,
        surface_reachable: search.converged > 0,
    })
}

// ---------------------------------------------------------------------------------------------

/// `V₀ = ½ |x − x_d|²`.
struct ToolDistance<'a, const N: usize, const D: usize> {
    tool: ToolMap<'a, N, D>,
    target: &'a SVector<f64, D>,
}

impl<const N: usize, const D: usize> ScalarField<N> for ToolDistance<'_, N, D> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        let x = self.tool.eval(q);
        let mut s = T::zero();
        for i in 0..D {
            let d = x[i] - self.target[i];
            s += d * d;
        }
        s * 0.5
    }
}

/// `Φ` as a scalar field on the workspace.
struct PhiField<'a, S>(&'a S);

impl<S: Surface<D>, const D: usize> ScalarField<D> for PhiField<'_, S> {
    fn eval<T: Real>(&self, x: &SVector<T, D>) -> T {
        self.0.phi(x)
    }
}

/// The Lagrangian `L = V − μ Ψ`.
struct LagrangeField<'a, V: ?Sized, C: ?Sized> {
    v: &'a V,
    psi: &'a C,
    mu: f64,
}

impl<V, C, const N: usize> ScalarField<N> for LagrangeField<'_, V, C>
where
    V: ScalarField<N> + ?Sized,
    C: SmoothMap<N, 1> + ?Sized,
{
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        self.v.eval(q) - self.psi.eval(q)[0] * self.mu
    }
}

fn check_target<const D: usize>(target: &SVector<f64, D>) -> Result<(), ControlError> {
    if target.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            name: "target",
            reason: "not finite".into(),
        })
    }
}

fn not_pd<const N: usize>(q: &SVector<f64, N>) -> ControlError {
    GeomError::NotPositiveDefinite {
        q: q.iter().copied().collect(),
        pivot: None,
    }
    .into()
}

/// `dV(q) = 0`: the critical points of `V`.
struct Critical<'a, V: ?Sized> {
    v: &'a V,
    tol: f64,
}

impl<V: ScalarField<N> + ?Sized, const N: usize> Problem<N> for Critical<'_, V> {
    type Payload = ();
    fn start(&self, q: &SVector<f64, N>) -> DVector<f64> {
        DVector::from_column_slice(q.as_slice())
    }
    fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let q = SVector::<f64, N>::from_column_slice(z.as_slice());
        let (_, dv, h) = self.v.hessian(&q);
        Some((
            DVector::from_column_slice(dv.as_slice()),
            DMatrix::from_column_slice(N, N, h.as_slice()),
        ))
    }
    fn done(&self, r: &DVector<f64>) -> bool {
        r.norm() <= self.tol
    }
    fn measure(&self, out: &LmOutcome) -> (f64, ()) {
        (out.residual.norm(), ())
    }
}

/// The Lagrange system `dV − μ dΨ = 0`, `Ψ = 0` in `(q, μ) ∈ Rᴺ⁺¹`: the critical points of
/// `V|N` with their multipliers.
struct ConstrainedCritical<'a, V: ?Sized, C: ?Sized> {
    v: &'a V,
    psi: &'a C,
    gradient_tol: f64,
    constraint_tol: f64,
}

impl<V, C, const N: usize> Problem<N> for ConstrainedCritical<'_, V, C>
where
    V: ScalarField<N> + ?Sized,
    C: SmoothMap<N, 1> + ?Sized,
{
    type Payload = f64;
    /// `μ₀` from the least-squares fit `dV ≈ μ dΨ` at the start.
    fn start(&self, q: &SVector<f64, N>) -> DVector<f64> {
        let (_, dv) = self.v.differential(q);
        let (_, dpsi) = self.psi.jacobian(q);
        let d2 = dpsi.norm_squared();
        let mut z0 = DVector::zeros(N + 1);
        z0.rows_mut(0, N).copy_from_slice(q.as_slice());
        z0[N] = if d2 > 0.0 { (dpsi * dv)[0] / d2 } else { 0.0 };
        z0
    }
    fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let q = SVector::<f64, N>::from_column_slice(&z.as_slice()[..N]);
        let mu = z[N];
        let (_, dv, hv) = self.v.hessian(&q);
        let (val, dpsi, hpsi) = second_jet(self.psi, &q);
        let mut r = DVector::zeros(N + 1);
        let mut j = DMatrix::zeros(N + 1, N + 1);
        for a in 0..N {
            r[a] = dv[a] - mu * dpsi[(0, a)];
            for b in 0..N {
                j[(a, b)] = hv[(a, b)] - mu * hpsi[0][(a, b)];
            }
            j[(a, N)] = -dpsi[(0, a)];
            j[(N, a)] = dpsi[(0, a)];
        }
        r[N] = val[0];
        Some((r, j))
    }
    fn done(&self, r: &DVector<f64>) -> bool {
        let n = r.len() - 1;
        r.rows(0, n).norm() <= self.gradient_tol && r[n].abs() <= self.constraint_tol
    }
    fn measure(&self, out: &LmOutcome) -> (f64, f64) {
        let (r, n) = (&out.residual, out.residual.len() - 1);
        (r.rows(0, n).norm() + r[n].abs(), out.z[n])
    }
}

fn critical<'a, V: ?Sized>(v: &'a V, options: &EquilibriumOptions) -> Critical<'a, V> {
    Critical {
        v,
        tol: options.gradient_tol,
    }
}

fn constrained_critical<'a, V: ?Sized, C: ?Sized>(
    v: &'a V,
    psi: &'a C,
    options: &EquilibriumOptions,
) -> ConstrainedCritical<'a, V, C> {
    ConstrainedCritical {
        v,
        psi,
        gradient_tol: options.gradient_tol,
        constraint_tol: options.constraint_tol,
    }
}

fn search<const N: usize, P: Problem<N>>(
    problem: &P,
    options: &EquilibriumOptions,
) -> Search<N, P::Payload> {
    multistart(
        problem,
        &options.starts,
        options.max_iterations,
        options.dedup_tol,
    )
}

/// Eigenvalues (ascending) of the pencil `A w = λ B w` for symmetric `A` and SPD `B`, as the
/// ordinary eigenvalues of `L⁻¹ A L⁻ᵀ` with `B = L Lᵀ`; `None` if `B` is not positive definite.
fn generalized_eigenvalues(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<Vec<f64>> {
    if a.nrows() == 0 {
        return Some(Vec::new());
    }
    let l = b.clone().cholesky()?.l();
    let x = l.solve_lower_triangular(a)?; // L⁻¹ A
    let c = l.solve_lower_triangular(&x.transpose())?; // L⁻¹ (L⁻¹ A)ᵀ = L⁻¹ A L⁻ᵀ
    let c = (&c + c.transpose()) * 0.5;
    let mut e: Vec<f64> = c.symmetric_eigen().eigenvalues.iter().copied().collect();
    if !e.iter().all(|x| x.is_finite()) {
        return None;
    }
    e.sort_by(f64::total_cmp);
    Some(e)
}

/// Morse index and kind from eigenvalues of a Hessian on a manifold of dimension `n`.
fn classify(eigenvalues: &[f64], n: usize, tol: f64) -> (usize, Kind) {
    let scale = eigenvalues.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let zero = tol * scale;
    let index = eigenvalues.iter().filter(|&&x| x < -zero).count();
    let degenerate = eigenvalues.iter().any(|x| x.abs() <= zero);
    let kind = if degenerate {
        Kind::Degenerate
    } else if index == 0 {
        Kind::Minimum
    } else if index == n {
        Kind::Maximum
    } else {
        Kind::Saddle(index)
    };
    (index, kind)
}

/// Classifies a critical point of `V|N` by the covariant Hessian of `V − μ Ψ` on `ker dΨ_q`,
/// with the induced metric there; degenerate (no eigenvalues) where `dΨ_q` vanishes.
fn classify_constrained<V, C, const N: usize>(
    v: &V,
    psi: &C,
    metric: &KineticMetric<N>,
    q: &SVector<f64, N>,
    mu: f64,
    options: &EquilibriumOptions,
) -> Result<(Vec<f64>, usize, Kind), ControlError>
where
    V: ScalarField<N> + ?Sized,
    C: SmoothMap<N, 1> + ?Sized,
{
    let level = LevelSet::new(metric, psi);
    let ns = match level.normal_space(q) {
        Ok(ns) => ns,
        Err(GeomError::RankDeficient { .. }) => return Ok((Vec::new(), 0, Kind::Degenerate)),
        Err(e) => return Err(e.into()),
    };
    let lagrangian = LagrangeField { v, psi, mu };
    let h = calculus::hessian(metric, &lagrangian, q)?;
    let (g, _) = metric.factor(q)?;
    let z = kernel_basis(&ns.differential);
    let hz = z.transpose() * to_dmatrix(&h) * &z;
    let gz = z.transpose() * to_dmatrix(&g) * &z;
    let eigenvalues = generalized_eigenvalues(&hz, &gz).ok_or_else(|| not_pd(q))?;
    let (index, kind) = classify(&eigenvalues, N - 1, options.degenerate_tol);
    Ok((eigenvalues, index, kind))
}

/// An orthonormal basis (columns, N × (N − 1)) of `ker dΨ` for a non-zero row `dΨ`, from the
/// Householder reflection that maps `dΨᵀ / |dΨ|` to `∓e₁`.
fn kernel_basis<const N: usize>(dpsi: &SMatrix<f64, 1, N>) -> DMatrix<f64> {
    let n = DVector::from_iterator(N, dpsi.iter().copied()) / dpsi.norm();
    let mut w = n.clone();
    w[0] += if n[0] >= 0.0 { 1.0 } else { -1.0 };
    let w2 = w.norm_squared();
    let reflector = DMatrix::identity(N, N) - &w * w.transpose() * (2.0 / w2);
    reflector.columns(1, N - 1).into_owned()
}

fn to_dmatrix<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}

#[allow(clippy::too_many_arguments)]
fn equilibrium<const N: usize, const D: usize>(
    tool: ToolMap<'_, N, D>,
    target: &SVector<f64, D>,
    q: SVector<f64, N>,
    value: f64,
    residual: f64,
    multiplier: Option<f64>,
    eigenvalues: Vec<f64>,
    morse_index: usize,
    kind: Kind,
    options: &EquilibriumOptions,
) -> Equilibrium<N, D> {
    let x = tool.value(&q);
    let tool_error = (x - target).norm();
    Equilibrium {
        q,
        tool: x,
        value,
        residual,
        multiplier,
        eigenvalues,
        morse_index,
        kind,
        spurious: tool_error > options.tool_tol,
        tool_error,
        singular: tool.is_singular(&q, options.rank_tol),
    }
}

fn sort_by_value<const N: usize, const D: usize>(e: &mut [Equilibrium<N, D>]) {
    e.sort_by(|a, b| a.value.total_cmp(&b.value));
}

/// The first `most` points, then how many more there are.
fn join_points<const N: usize>(points: &[SVector<f64, N>], most: usize) -> String {
    let shown: Vec<_> = points
        .iter()
        .take(most)
        .map(|q| fmt_vec(q.as_slice()))
        .collect();
    match points.len().saturating_sub(most) {
        0 => shown.join(", "),
        more => format!("{} and {more} more", shown.join(", ")),
    }
}

/// Hypothesis (a), with its failure reasons.
fn goal_hypotheses<const N: usize, const D: usize>(
    tool: ToolMap<'_, N, D>,
    target: &SVector<f64, D>,
    options: &EquilibriumOptions,
) -> Result<Hypotheses<N>, ControlError> {
    let mut failures = Vec::new();
    let (reachable, points) = match preimage(tool, target, &options.preimage) {
        Ok(p) => (true, p.points),
        Err(ControlError::OutsideWorkspace {
            distance, reason, ..
        }) => {
            failures.push(Failure::Unreachable { distance, reason });
            (false, Vec::new())
        }
        Err(e) => return Err(e),
    };
    let singular: Vec<_> = points
        .iter()
        .filter(|q| tool.is_singular(q, options.preimage.rank_tol))
        .copied()
        .collect();
    if !singular.is_empty() {
        failures.push(Failure::SingularTarget {
            points: singular.clone(),
        });
    }
    Ok(Hypotheses {
        target_reachable: reachable,
        regular_value: reachable && singular.is_empty(),
        preimage: points,
        singular_preimage: singular,
        surface: None,
        failures,
    })
}

fn push_equilibrium_failures<const N: usize, const D: usize>(
    failures: &mut Vec<Failure<N>>,
    equilibria: &[Equilibrium<N, D>],
    components: &[Component],
    constrained: bool,
) {
    let count = |pick: &dyn Fn(&Equilibrium<N, D>) -> bool| {
        components
            .iter()
            .filter(|c| pick(&equilibria[c.members[0]]))
            .count()
    };
    let spurious: Vec<_> = equilibria
        .iter()
        .filter(|e| e.spurious)
        .map(|e| e.q)
        .collect();
    if !spurious.is_empty() {
        failures.push(Failure::Spurious {
            constrained,
            points: spurious,
            components: count(&|e| e.spurious),
        });
    }
    let degenerate =
        |e: &Equilibrium<N, D>| e.kind == Kind::Degenerate && !e.eigenvalues.is_empty();
    let points: Vec<_> = equilibria
        .iter()
        .filter(|e| degenerate(e))
        .map(|e| e.q)
        .collect();
    if !points.is_empty() {
        failures.push(Failure::Degenerate {
            points,
            components: count(&degenerate),
        });
    }
}

/// The number of eigenvalues within `tol` (relative to the largest) of zero.
fn nullity(eigenvalues: &[f64], tol: f64) -> usize {
    let scale = eigenvalues.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    eigenvalues
        .iter()
        .filter(|x| x.abs() <= tol * scale)
        .count()
}

/// Groups equilibria into connected components (see [`Component`]) by Kruskal's algorithm over
/// candidate pairs, nearest first, each joined only by a verified path on the critical set.
fn components<V, P, const N: usize, const D: usize>(
    equilibria: &[Equilibrium<N, D>],
    problem: &P,
    potential: &V,
    options: &EquilibriumOptions,
) -> Vec<Component>
where
    V: ScalarField<N> + ?Sized,
    P: Problem<N>,
{
    let n = equilibria.len();
    let dims: Vec<usize> = equilibria
        .iter()
        .map(|e| nullity(&e.eigenvalues, options.degenerate_tol))
        .collect();
    let same_value = |a: f64, b: f64| (a - b).abs() <= 1e-8 * (1.0 + a.abs().max(b.abs()));
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (&equilibria[i], &equilibria[j]);
            if dims[i] > 0
                && dims[i] == dims[j]
                && a.morse_index == b.morse_index
                && a.spurious == b.spurious
                && same_value(a.value, b.value)
            {
                let d = FlatTorus::<N>.difference(&b.q, &a.q).amax();
                if d <= std::f64::consts::FRAC_PI_2 {
                    pairs.push((d, i, j));
                }
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for (_, i, j) in pairs {
        let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
        if ri != rj
            && joined(
                &equilibria[i].q,
                &equilibria[j].q,
                equilibria[i].value,
                problem,
                potential,
                options,
            )
        {
            parent[ri.max(rj)] = ri.min(rj);
        }
    }
    let mut out: Vec<Component> = Vec::new();
    let mut slot = vec![usize::MAX; n];
    for i in 0..n {
        let r = root(&mut parent, i);
        if slot[r] == usize::MAX {
            slot[r] = out.len();
            let e = &equilibria[i];
            out.push(Component {
                members: Vec::new(),
                dimension: dims[i],
                morse_index: e.morse_index,
                value: e.value,
                spurious: e.spurious,
            });
        }
        out[slot[r]].members.push(i);
    }
    out
}

/// Whether a path along the critical set joins `a` to `b` (see [`Component`]).
fn joined<V, P, const N: usize>(
    a: &SVector<f64, N>,
    b: &SVector<f64, N>,
    value: f64,
    problem: &P,
    potential: &V,
    options: &EquilibriumOptions,
) -> bool
where
    V: ScalarField<N> + ?Sized,
    P: Problem<N>,
{
    let chord = FlatTorus::<N>.difference(b, a);
    let steps = (chord.amax() / Component::STEP).ceil().max(1.0) as usize;
    let near = |x: &SVector<f64, N>, y: &SVector<f64, N>| {
        FlatTorus::<N>.difference(x, y).amax() <= 3.0 * Component::STEP
    };
    let mut prev = *a;
    for k in 1..steps {
        let p = a + chord * (k as f64 / steps as f64);
        let Some((c, _, _)) = solve_from(problem, &p, options.max_iterations) else {
            return false;
        };
        let v = potential.value(&c);
        if !((v - value).abs() <= 1e-8 * (1.0 + value.abs()) && near(&c, &prev)) {
            return false;
        }
        prev = c;
    }
    near(b, &prev)
}
