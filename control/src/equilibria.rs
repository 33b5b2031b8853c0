//! The equilibria of the closed loop, found and classified (Theorems 3.2 and 3.4 of the paper, in
//! the form that is true).
//!
//! **Unconstrained.** Under the regulator of Theorem 3.2 the closed loop is
//! `D q'/dt = −grad_g V − k q'`, whose equilibria are `{dV = 0} × {0}`: the critical points of the
//! artificial potential `V` on `M`. With `V = k₁/2 |x − x_d|²`, `dV_q = k₁ (x − x_d)ᵀ dx_q`
//! vanishes on `x⁻¹(x_d)` and also at singular points where `x − x_d ⊥ im dx_q`: the *spurious*
//! equilibria. They are found by multi-start Newton on `dV = 0` (Levenberg–Marquardt, a damped
//! Newton method, with the coordinate Hessian of `V` by automatic differentiation) from a
//! deterministic start set on the chain's configuration space (the torus `[−π, π)ᴺ` for
//! revolute joints; see *Prismatic joints* below), deduplicated modulo 2π, and classified by
//! the Morse index of the covariant Hessian `Hess V = ∂²V − Γ dV` of the kinetic metric: the
//! number of negative eigenvalues of `Hess V` as a g-self-adjoint operator (`Hess V w = λ G w`).
//! At a critical point `Hess V` equals the coordinate Hessian, and by Sylvester's law of inertia
//! the index does not depend on the metric. On the torus (Euler characteristic 0) the critical
//! points of a Morse function satisfy `Σ (−1)^index = 0` and number at least 4 for `N = 2`.
//!
//! **Constrained.** Under the constrained regulator of Theorem 3.4 the motion stays on
//! `N = Ψ⁻¹(0)`, `Ψ = Φ ∘ x: Q → Rᶜ` (one surface, `c = 1`, or the intersection of `c`
//! surfaces, [`Surfaces`]: a line or a circle in space is `c = 2`), and the equilibria are the
//! critical points of `V|N`: `dV_q = Σₐ μₐ dΨₐ_q` with `Ψ(q) = 0`. They are found by Newton
//! (Levenberg–Marquardt) on the bordered Lagrange system of `N + c` equations in
//! `(q, μ) ∈ Rᴺ × Rᶜ`,
//!
//! ```text
//! dV(q) − Σₐ μₐ dΨₐ(q) = 0,   Ψ(q) = 0,
//! Jacobian [ ∂²V − Σₐ μₐ ∂²Ψₐ   −DΨᵀ ]
//!          [ DΨ                   0  ],
//! ```
//!
//! and classified by the covariant Hessian of the Lagrangian `L = V − μ · Ψ` restricted to
//! `T_q N = ker DΨ_q` (dimension `N − c`), which is the covariant Hessian of `V|N` for the
//! induced metric. The same code serves every `c`; `c = 1` is its case.
//!
//! Where `c ≥ D` the constraints leave the tool isolated points of the workspace: `N` is then
//! the union of the preimages of those points (self-motion manifolds of dimension `N − D` where
//! `x` is regular), the tool term of `V` is constant on each of their components, and the
//! analysis reports [`FailureOf::IsolatedTool`] with the degenerate equilibria it finds (the
//! constrained regulator itself refuses `c ≥ D` with
//! [`ControlError::DegenerateConstraint`]).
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

//! **Any size.** The analysis is written once over nalgebra's dimension `Q` (`Const<N>` for a
//! chain whose size is fixed at compile time, `Dyn` for one chosen at run time): the types are
//! [`EquilibriumOf`], [`AnalysisOf`], [`HypothesesOf`] and [`FailureOf`], with the aliases
//! [`Equilibrium`], [`Analysis`], … for a fixed size and [`DynEquilibrium`], [`DynAnalysis`], …
//! for a run-time size. The model is any [`Kinematics`] of the chain (a [`KineticMetric`](covariant_mechanics::KineticMetric), a
//! `Lagrangian` or a `DynamicLagrangian`): the potential's Hessian comes from the tool's
//! analytic Jacobian rates ([`ToolRegulatorOf::potential_second_jet`]), the metric from the
//! composite-rigid-body algorithm. A general potential of a fixed-size chain goes through
//! [`analyze`] by automatic differentiation.
//!
//! **Prismatic joints.** A chain of `r` revolute and `p` prismatic joints has the configuration
//! space `Tʳ × Rᵖ`. The starts fill [`AnalysisOf::domain`]: `[−π, π)` per angle and, per
//! translation, the joint's URDF limits `[lower, upper]` or, without limits,
//! [`EquilibriumOptions::prismatic_range`] (default `±` the chain's reach,
//! [`SearchDomain::default_prismatic_range`]). Points are identified modulo 2π in the angles
//! only; translations are compared by distance. What is claimed, and what is not:
//!
//! - every equilibrium reported is a critical point of `V` on `Tʳ × Rᵖ` to the tolerance, and
//!   its Morse index is that of the covariant Hessian, as on the torus;
//! - the closed loop models no joint stops, so its equilibria are the critical points of `V`
//!   wherever they lie: Newton runs are not confined to the limits, and a critical point found
//!   beyond them is reported with [`EquilibriumOf::outside_range`] set, never dropped. A robot
//!   with stops cannot rest there; it can rest *on* a stop where `−grad V` points outward (a
//!   critical point of `V` restricted to the box, not an equilibrium of this closed loop), and
//!   those points are not searched;
//! - the completeness check changes: on the compact torus a Morse `V` has `Σ (−1)^index = 0`;
//!   `Tʳ × Rᵖ` is not compact (`χ = 0` for `r ≥ 1`, `1` for `r = 0`:
//!   [`SearchDomain::euler_characteristic`]) and the identity holds there only when `V` is
//!   proper and bounded below. For the point regulator the tool is affine in the translations,
//!   `x = b(q_r) + A(q_r) q_p` (`A`'s columns the prismatic axes in the world), so `V` is proper
//!   when `A(q_r)` has full column rank for every `q_r`, and then every critical point has
//!   `q_p = A⁺ (x_d − b(q_r))`. Where a translation does not move the tool, `V` is constant
//!   along it: critical points come in lines (degenerate) and the sum is no check. A box of
//!   limits is a manifold with boundary and the identity does not hold for it as such;
//! - the start domain is bounded, so a critical point far outside it is found only if some run
//!   gets there: a finite search shows what it found, within [`AnalysisOf::search`].
//!
//! ```
//! use covariant_control::{EquilibriumOptions, Kind, Tool, ToolRegulator, analyze_regulator};
//! use covariant_mechanics::{Chain, Joint, JointKind, KineticMetric, RigidBody};
//! use nalgebra::{Matrix3, Vector2, Vector3};
//!
//! // a revolute–prismatic (RP) arm in the plane: x = (0.5 + q₂) (cos q₁, sin q₁)
//! let slide = Joint::new("slide", JointKind::Prismatic, Matrix3::identity(),
//!     Vector3::new(0.5, 0.0, 0.0), Vector3::x()).unwrap();
//! let chain = Chain::new("base")
//!     .with("arm", Joint::revolute_z("turn", Vector3::zeros()), RigidBody::rod("arm", 1.0, 0.5).unwrap())
//!     .with("ram", slide, RigidBody::rod("ram", 0.5, 0.3).unwrap());
//! let arm = KineticMetric::<2>::new(chain).unwrap();
//! let tool = Tool::<2, 2>::new(arm.chain(), 1, Vector3::zeros()).unwrap();
//! let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.8), 10.0, 1.0).unwrap();
//! let options = EquilibriumOptions { prismatic_range: Some((-2.0, 2.0)), ..Default::default() };
//! let a = analyze_regulator(&reg, &arm, &options).unwrap();
//! // minima: the ram out along x_d (q = (π/2, 0.3)) and reversed behind the base
//! // (q = (−π/2, −1.3)); saddles with the tool at the base (q₂ = −0.5, q₁ = 0 or π), singular
//! // and spurious: Σ(−1)^index = 0 = χ(T¹ × R)
//! assert_eq!((a.minima().count(), a.spurious().count()), (2, 2));
//! assert_eq!(a.euler_sum(), Some(a.domain.euler_characteristic()));
//! ```
//!
//! **Budget.** Every analysis runs within [`EquilibriumOptions::budget`] (evaluations and
//! wall-clock time, shared by all its phases: the preimage of the target, the critical points,
//! the surface condition, the connected components) and reports what it searched in
//! [`AnalysisOf::search`]. A search that runs out stops, keeps what it found, and adds
//! [`FailureOf::Incomplete`] to the hypotheses report, so that the report never claims what an
//! unfinished search did not show.
//!
//! ```
//! use covariant_control::{DynToolRegulator, DynTool, EquilibriumOptions, Budget};
//! use covariant_control::equilibria::analyze_regulator;
//! use covariant_mechanics::{DynamicLagrangian, sample_models::paper_arm};
//! use nalgebra::{Vector2, Vector3};
//!
//! // the paper's arm, its size known only at run time
//! let arm = DynamicLagrangian::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
//! let tool = DynTool::<2>::end_of_planar_arm(arm.chain()).unwrap();
//! let reg = DynToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
//! let a = analyze_regulator(&reg, &arm, &EquilibriumOptions::default()).unwrap();
//! assert_eq!((a.minima().count(), a.spurious().count()), (2, 4));
//! assert!(!a.search.is_exhausted() && a.search.starts_tried == 128);
//! // a budget of 50 evaluations is not enough, and the analysis says so
//! let tight = EquilibriumOptions {
//!     budget: Budget { evaluations: Some(50), time: None },
//!     ..Default::default()
//! };
//! let a = analyze_regulator(&reg, &arm, &tight).unwrap();
//! assert!(a.search.is_exhausted() && a.search.evaluations <= 50);
//! assert!(!a.hypotheses.holds());
//! ```

use crate::contact::{GRADIENT_TOL, RANK_TOL};
use crate::error::ControlError;
pub use crate::multistart::{Budget, Exhausted, Limit, SearchReport};
use crate::multistart::{LmOutcome, Meter, Problem, SearchDomain, Starts, multistart, solve_from};
use crate::pose::{Orientation, PoseRegulatorOf};
use crate::regulator::{TaskSecondJet, ToolRegulatorOf};
use crate::singular::{PreimageOptions, at_least_one, config, fmt_vec, positive, preimage_metered};
use crate::surface::Surfaces;
use crate::tool::{ToolMap, ToolOf, is_rank_deficient};
use covariant_geom::submanifold::gram_cholesky;
use covariant_geom::{GeomError, ScalarField};
use covariant_mechanics::Kinematics;
use covariant_mechanics::model::JointAllocator;
use nalgebra::{
    Const, DMatrix, DVector, DefaultAllocator, Dim, Dyn, OMatrix, OVector, SMatrix, SVector,
};
use std::fmt;

/// The type of a critical point, by the Morse index of its (covariant) Hessian on a manifold of
/// dimension `n` (`n = N` unconstrained, `n = N − c` on `N = Ψ⁻¹(0)` of codimension `c`).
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

/// One equilibrium `(q, 0)` of the closed loop: a critical point of `V` (or of `V|N`), for `Q`
/// joints (see the aliases [`Equilibrium`] and [`DynEquilibrium`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EquilibriumOf<Q: Dim, const D: usize>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The configuration, each angle wrapped to `(−π, π]` (prismatic coordinates, metres, as
    /// found).
    pub q: OVector<f64, Q>,
    /// The prismatic coordinates (indices into `q`) beyond their searched interval
    /// ([`AnalysisOf::domain`]) by more than `dedup_tol`: the joint's position limits where the
    /// URDF gives them (a robot with stops cannot rest there; the closed loop, which models no
    /// stops, can), else the default range. Empty for a point inside the domain.
    pub outside_range: Vec<usize>,
    /// The tool position `x(q)`.
    pub tool: SVector<f64, D>,
    /// The potential `V(q)`.
    pub value: f64,
    /// The residual of the critical-point equations: `|dV_q|` unconstrained,
    /// `|dV_q − Σₐ μₐ dΨₐ_q| + |Ψ(q)|` constrained.
    pub residual: f64,
    /// The Lagrange multipliers `μ ∈ Rᶜ` of `dV = Σₐ μₐ dΨₐ` (constrained only; empty
    /// unconstrained). Not unique where `DΨ` loses rank (then `kind` is [`Kind::Degenerate`]).
    pub multipliers: Vec<f64>,
    /// The eigenvalues, ascending, of the covariant Hessian as a g-self-adjoint operator
    /// (`Hess w = λ G w`; on `T_q N` for the constrained case). Their signs are the inertia of
    /// the Hessian. Empty where `DΨ` loses rank (and where `N` is `0`-dimensional).
    pub eigenvalues: Vec<f64>,
    /// The Morse index: the number of negative eigenvalues (beyond the degeneracy tolerance).
    pub morse_index: usize,
    /// The number of zero eigenvalues (within the degeneracy tolerance of the Hessian's scale:
    /// on `N`, of the Lagrangian's Hessian before its restriction to `T_q N`): the dimension of
    /// the critical manifold through `q` where it is Morse–Bott.
    pub nullity: usize,
    /// Minimum, saddle, maximum or degenerate.
    pub kind: Kind,
    /// `|x(q) − x_d| > tool_tol` (or, for a pose or pointing task, the orientation error
    /// `> orientation_tol`): an equilibrium that is not at the target.
    pub spurious: bool,
    /// `|x(q) − x_d|` (0 for a task without a position target: pointing alone).
    pub tool_error: f64,
    /// The tool frame's orientation error (rad, [`Orientation::error`]) for a pose or pointing
    /// task ([`analyze_pose`]); `None` for a point task.
    pub orientation_error: Option<f64>,
    /// Whether `q` is a singular point of the tool (`rank dx_q < D`).
    pub singular: bool,
}

/// An equilibrium of a chain whose size `N` is fixed at compile time.
pub type Equilibrium<const N: usize, const D: usize> = EquilibriumOf<Const<N>, D>;
/// An equilibrium of a chain whose size is known at run time.
pub type DynEquilibrium<const D: usize> = EquilibriumOf<Dyn, D>;

/// Options of the equilibrium search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EquilibriumOptions {
    /// Starting points on the chain's [`SearchDomain`]: `[−π, π)` per revolute joint, the
    /// limits (or [`EquilibriumOptions::prismatic_range`]) per prismatic joint (default: 128
    /// Kronecker points).
    pub starts: Starts,
    /// Levenberg–Marquardt iterations per start (default 100).
    pub max_iterations: usize,
    /// A start converges when `|dV| ≤ gradient_tol` (constrained:
    /// `|dV − Σₐ μₐ dΨₐ| ≤ gradient_tol`)
    /// (default `1e-8`).
    pub gradient_tol: f64,
    /// and, constrained, `|Ψ| ≤ constraint_tol` (default `1e-10`).
    pub constraint_tol: f64,
    /// Converged points closer than this (max-norm; angles modulo 2π, radians; translations,
    /// metres) are the same point (default `1e-6`).
    pub dedup_tol: f64,
    /// An eigenvalue `λ` is zero when `|λ| ≤ degenerate_tol · max |λ|` (default `1e-6`).
    pub degenerate_tol: f64,
    /// An equilibrium is spurious when `|x(q) − x_d| > tool_tol` (metres; default `1e-6`).
    /// Also the tolerance on `|Φ(x_d)|` for "`x_d` lies on `S`".
    pub tool_tol: f64,
    /// Relative singular-value tolerance of the tool's rank test (default `1e-6`).
    pub rank_tol: f64,
    /// A pose or pointing equilibrium ([`analyze_pose`]) is spurious when its orientation error
    /// exceeds this (rad; default `1e-6`).
    pub orientation_tol: f64,
    /// `x(q) − x_d` counts as normal to `S` when its tangential part is at most
    /// `normal_tol · |x(q) − x_d|` (default `1e-6`).
    pub normal_tol: f64,
    /// Options of the preimage search behind hypothesis (a) (its budget and prismatic range
    /// are not used: the analysis's `budget` and `prismatic_range` cover it).
    pub preimage: PreimageOptions,
    /// The budget of the whole analysis, every phase included (default [`Budget::default`]).
    pub budget: Budget,
    /// The range `[lower, upper]` (metres) searched for a prismatic joint without position
    /// limits (`None`, the default: `±` the chain's reach,
    /// [`SearchDomain::default_prismatic_range`]); a prismatic joint with limits is searched on
    /// its limits ([`SearchDomain::of_chain`]).
    pub prismatic_range: Option<(f64, f64)>,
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
            orientation_tol: 1e-6,
            normal_tol: 1e-6,
            preimage: PreimageOptions::default(),
            budget: Budget::default(),
            prismatic_range: None,
        }
    }
}

impl EquilibriumOptions {
    fn validate(&self) -> Result<(), ControlError> {
        self.starts.validate()?;
        self.budget.validate()?;
        for (name, x) in [
            ("gradient_tol", self.gradient_tol),
            ("constraint_tol", self.constraint_tol),
            ("dedup_tol", self.dedup_tol),
            ("degenerate_tol", self.degenerate_tol),
            ("tool_tol", self.tool_tol),
            ("rank_tol", self.rank_tol),
            ("orientation_tol", self.orientation_tol),
            ("normal_tol", self.normal_tol),
        ] {
            positive(name, x)?;
        }
        at_least_one("max_iterations", self.max_iterations)
    }

    /// The validated options and the search domain of `chain`.
    fn domain(&self, chain: &covariant_mechanics::Chain) -> Result<SearchDomain, ControlError> {
        self.validate()?;
        SearchDomain::of_chain(chain, self.prismatic_range)
    }
}

/// Hypothesis (b) and (c) of Theorem 3.4, for a surface `S = Φ⁻¹(0)` (or the intersection
/// of `c` surfaces) and a target `x_d`.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceHypothesesOf<Q: Dim>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// `Φ(x_d) ∈ Rᶜ` (one entry per surface), which is `Ψ(q)` at every preimage point
    /// `q ∈ x⁻¹(x_d)`.
    pub target_value: Vec<f64>,
    /// (c) `|Φ(x_d)| ≤ tool_tol`: the target lies on `S`, so `x⁻¹(x_d) ⊂ N`.
    pub target_on_surface: bool,
    /// (b) No configuration `q ∈ N` was found with `x(q) − x_d` normal to `S` at `x(q)` and
    /// `x(q) ≠ x_d`: Theorem 3.4's surface condition (for `c` surfaces, `x(q) − x_d` in the
    /// span of the normals `∇Φₐ(x(q))`).
    pub condition_holds: bool,
    /// The configurations violating (b): `q ∈ N`, `x(q) ≠ x_d`, `x(q) − x_d ⊥ T_{x(q)} S`.
    pub violations: Vec<OVector<f64, Q>>,
    /// Points of `N` met by the search where `DΨ_q` loses rank (a `dΨₐ` vanishes or depends
    /// on the others for the kinetic metric: `N` is not a submanifold of codimension `c` there
    /// and the contact force of Theorem 3.3 is 0/0).
    pub constraint_singular: Vec<OVector<f64, Q>>,
    /// Whether `N = Ψ⁻¹(0)` was found to be non-empty (some start reached `Ψ = 0`).
    pub surface_reachable: bool,
    /// What the search for the surface condition searched (its budget may have run out).
    pub search: SearchReport,
}

/// The surface hypotheses of a chain whose size `N` is fixed at compile time.
pub type SurfaceHypotheses<const N: usize> = SurfaceHypothesesOf<Const<N>>;

/// One way in which the hypotheses of Theorems 3.2 and 3.4 fail, with its data, for `Q` joints
/// (see the alias [`Failure`]). `Display` gives the sentence a report prints (with at most
/// [`FailureOf::EXAMPLES`] example points; the full lists are in the variant).
#[derive(Clone, Debug, PartialEq)]
pub enum FailureOf<Q: Dim>
where
    DefaultAllocator: JointAllocator<Q>,
{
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
        points: Vec<OVector<f64, Q>>,
    },
    /// Equilibria with `x(q) ≠ x_d`: LaSalle's principle gives convergence to the equilibria, a
    /// larger set than `x⁻¹(x_d) × {0}`; states on their stable manifolds miss the target.
    Spurious {
        /// Critical points of `V|N` (Theorem 3.4) rather than of `V` (Theorem 3.2).
        constrained: bool,
        /// The spurious configurations.
        points: Vec<OVector<f64, Q>>,
        /// How many connected components they form ([`AnalysisOf::components`]).
        components: usize,
    },
    /// Equilibria with a zero Hessian eigenvalue: not isolated or not Morse (for example points
    /// of a self-motion manifold of a redundant chain; a posture term makes them isolated).
    Degenerate {
        /// The degenerate configurations.
        points: Vec<OVector<f64, Q>>,
        /// How many connected components they form ([`AnalysisOf::components`]).
        components: usize,
    },
    /// (c) The target is not on the surface: `Φ(x_d) ≠ 0`, so no configuration of `N` puts the
    /// tool at the target.
    TargetOffSurface {
        /// `Φ(x_d)` (one entry per surface).
        value: Vec<f64>,
    },
    /// `c ≥ D` constraints on a tool in `R^D`: they leave the tool isolated points of the
    /// workspace, so `N` is the union of their preimages (self-motion manifolds of dimension
    /// `N − D` at regular points), the tool term of `V` is constant on each component, and
    /// there is no tangential motion to regulate (the constrained regulator refuses this case
    /// with [`ControlError::DegenerateConstraint`]). The equilibria reported are degenerate.
    IsolatedTool {
        /// The number of constraints `c`.
        constraints: usize,
        /// The workspace dimension `D`.
        workspace: usize,
    },
    /// `N = Ψ⁻¹(0)` appears empty: no start reached `Ψ = 0`, so `S` misses the workspace.
    SurfaceUnreachable,
    /// (b) Theorem 3.4's surface condition fails: `x(q) − x_d` is normal to `S` at `x(q) ≠ x_d`.
    SurfaceCondition {
        /// The violating configurations of `N`.
        points: Vec<OVector<f64, Q>>,
    },
    /// `DΨ` loses rank on `N` (for one surface: `dΨ` vanishes): `N` is not a submanifold there
    /// and the contact force of Theorem 3.3 is 0/0.
    ConstraintSingular {
        /// The configurations of `N` where `DΨ` loses rank.
        points: Vec<OVector<f64, Q>>,
    },
    /// The budget ran out before the search ended: the equilibria and hypotheses reported are
    /// those found so far, and equilibria (or violations) may be missing.
    Incomplete {
        /// What was searched, and which limit was reached where.
        search: SearchReport,
    },
}

/// A failure of the hypotheses for a chain whose size `N` is fixed at compile time.
pub type Failure<const N: usize> = FailureOf<Const<N>>;
/// A failure of the hypotheses for a chain whose size is known at run time.
pub type DynFailure = FailureOf<Dyn>;

impl<Q: Dim> FailureOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// How many example points `Display` prints.
    pub const EXAMPLES: usize = 3;

    /// The configurations the failure is about (empty for those without points).
    pub fn points(&self) -> &[OVector<f64, Q>] {
        match self {
            FailureOf::SingularTarget { points }
            | FailureOf::Spurious { points, .. }
            | FailureOf::Degenerate { points, .. }
            | FailureOf::SurfaceCondition { points }
            | FailureOf::ConstraintSingular { points } => points,
            FailureOf::Unreachable { .. }
            | FailureOf::TargetOffSurface { .. }
            | FailureOf::IsolatedTool { .. }
            | FailureOf::SurfaceUnreachable
            | FailureOf::Incomplete { .. } => &[],
        }
    }
}

impl<Q: Dim> fmt::Display for FailureOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let pts = || join_points(self.points(), Self::EXAMPLES);
        match self {
            FailureOf::Unreachable { reason, .. } => write!(f, "x_d is not reachable: {reason}"),
            FailureOf::SingularTarget { .. } => write!(
                f,
                "(a) x_d is a singular value: x⁻¹(x_d) contains the singular point(s) q = {} \
                 (Theorem 3.2's hypothesis fails on the goal set itself)",
                pts()
            ),
            FailureOf::Spurious {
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
            FailureOf::Degenerate { points, components } => write!(
                f,
                "{} degenerate equilibria in {components} connected component(s) (a zero \
                 Hessian eigenvalue: not isolated or not Morse, e.g. a self-motion manifold of a \
                 redundant chain; a posture term makes them isolated) at q = {}",
                points.len(),
                pts()
            ),
            FailureOf::TargetOffSurface { value } => write!(
                f,
                "(c) x_d is not on S: Φ(x_d) = {} ≠ 0, so Ψ ≠ 0 on x⁻¹(x_d) and no \
                 configuration of N puts the tool at the target",
                match value.as_slice() {
                    [one] => format!("{one:.6}"),
                    more => fmt_vec(more),
                }
            ),
            FailureOf::IsolatedTool {
                constraints,
                workspace,
            } => write!(
                f,
                "{constraints} constraints on a tool in R^{workspace} leave it isolated points: \
                 N is the union of their preimages (self-motion manifolds), the tool term of V \
                 is constant on each, and there is no motion along N to regulate (the \
                 constrained regulator refuses this case); a degenerate case"
            ),
            FailureOf::SurfaceUnreachable => write!(
                f,
                "N = Ψ⁻¹(0) appears empty: no start reached Ψ = 0, so S does not meet the workspace"
            ),
            FailureOf::SurfaceCondition { points } => write!(
                f,
                "(b) Theorem 3.4's surface condition fails: x(q) − x_d is normal to S at \
                 x(q) ≠ x_d for {} configuration(s), q = {}",
                points.len(),
                pts()
            ),
            FailureOf::ConstraintSingular { points } => write!(
                f,
                "DΨ loses rank on N at {} configuration(s), q = {} (a dΨₐ vanishes or depends \
                 on the others): N is not a submanifold there and the contact force of Theorem \
                 3.3 is 0/0",
                points.len(),
                pts()
            ),
            FailureOf::Incomplete { search } => write!(
                f,
                "the search is incomplete: {search}; equilibria may be missing, so nothing here \
                 shows that the hypotheses hold"
            ),
        }
    }
}

/// What Theorems 3.2 and 3.4 assume, checked where it matters, with the reasons it fails, for
/// `Q` joints (see the alias [`Hypotheses`]).
#[derive(Clone, Debug, PartialEq)]
pub struct HypothesesOf<Q: Dim>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// `x_d ∈ x(M)`: the preimage search converged (`false` also when the budget ran out
    /// before it did; then the failures say so).
    pub target_reachable: bool,
    /// The preimage points found, `x⁻¹(x_d)` (samples of it for a redundant chain).
    pub preimage: Vec<OVector<f64, Q>>,
    /// (a) The singular points in `x⁻¹(x_d)`.
    pub singular_preimage: Vec<OVector<f64, Q>>,
    /// (a) `x_d` is reachable and a regular value: every preimage point is regular. This is
    /// Theorem 3.2's hypothesis "no singularities" restricted to the goal set, the only place
    /// it can hold on a compact configuration space.
    pub regular_value: bool,
    /// (b), (c): the surface hypotheses of Theorem 3.4 (constrained analyses only).
    pub surface: Option<SurfaceHypothesesOf<Q>>,
    /// What fails, one entry per kind of failure (empty when everything holds): unreachable or
    /// singular targets, spurious or degenerate equilibria, surface-condition violations, a target
    /// off the surface, vanishing constraint gradients, an incomplete search.
    pub failures: Vec<FailureOf<Q>>,
}

/// The hypotheses report of a chain whose size `N` is fixed at compile time.
pub type Hypotheses<const N: usize> = HypothesesOf<Const<N>>;

impl<Q: Dim> HypothesesOf<Q>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// The report of a task without a point target (pointing alone): hypothesis (a) is about
    /// `x⁻¹(x_d)` and holds vacuously (no preimage, nothing singular in it).
    fn without_point_target() -> Self {
        HypothesesOf {
            target_reachable: true,
            preimage: Vec::new(),
            singular_preimage: Vec::new(),
            regular_value: true,
            surface: None,
            failures: Vec::new(),
        }
    }

    /// Whether nothing failed: the search ran to its end, the target is a reachable regular
    /// value, every equilibrium is at the target and non-degenerate, and (constrained)
    /// `x_d ∈ S` and the surface condition holds. If the search found every equilibrium,
    /// LaSalle's principle then gives convergence to `x⁻¹(x_d)` from every initial state (a
    /// multi-start search can miss points; compare [`AnalysisOf::euler_sum`] with the Euler
    /// characteristic as a check).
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
/// critical set: the chord of the search domain (angles the short way round, translations
/// plainly, [`SearchDomain`]), in steps of at most [`Component::STEP`] (radians, or metres for a
/// prismatic joint), each point pulled back onto the critical set by Newton, with
/// consecutive points within three steps of each other. Samples that no such path joins stay
/// apart (a sparse sampling can split one manifold; it never merges two; nor does a search
/// whose budget ran out).
#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    /// Indices into [`AnalysisOf::equilibria`], in its order.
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
    /// The largest step of the connecting paths, in radians (metres for a prismatic
    /// coordinate).
    pub const STEP: f64 = 0.05;
}

/// The equilibria of the closed loop and the hypotheses report, for `Q` joints (see the aliases
/// [`Analysis`] and [`DynAnalysis`]).
#[derive(Clone, Debug, PartialEq)]
pub struct AnalysisOf<Q: Dim, const D: usize>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The distinct equilibria found, by increasing `V`.
    pub equilibria: Vec<EquilibriumOf<Q, D>>,
    /// Whether these are the critical points of `V|N` (constrained) or of `V` on `M`.
    pub constrained: bool,
    /// The codimension `c` of `N = Ψ⁻¹(0)` (the number of constraints; 0 unconstrained): the
    /// equilibria are classified on a manifold of dimension `N − c`.
    pub codimension: usize,
    /// The number of joints `N`.
    pub dof: usize,
    /// Where the starts were placed, and how points were identified: `Tʳ × Π [lᵢ, uᵢ]` for
    /// `r` revolute and the prismatic joints' ranges (see the module documentation for what the
    /// search claims on a non-compact or bounded configuration space).
    pub domain: SearchDomain,
    /// Number of starting points tried by the equilibrium search.
    pub starts: usize,
    /// Number of starts that converged (before deduplication).
    pub converged_starts: usize,
    /// What the whole analysis searched and spent, and whether its budget ran out (the starts
    /// are those of the equilibrium search; evaluations and time cover every phase).
    pub search: SearchReport,
    /// The equilibria grouped into connected components (see [`Component`]), by increasing
    /// `V`: a self-motion manifold of a redundant chain is one component however many of its
    /// points the search found.
    pub components: Vec<Component>,
    /// What the theorems assume, and where it fails.
    pub hypotheses: HypothesesOf<Q>,
}

/// The analysis of a chain whose size `N` is fixed at compile time.
pub type Analysis<const N: usize, const D: usize> = AnalysisOf<Const<N>, D>;
/// The analysis of a chain whose size is known at run time.
pub type DynAnalysis<const D: usize> = AnalysisOf<Dyn, D>;

impl<Q: Dim, const D: usize> AnalysisOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The non-degenerate minima (the asymptotically stable equilibria).
    pub fn minima(&self) -> impl Iterator<Item = &EquilibriumOf<Q, D>> {
        self.equilibria.iter().filter(|e| e.kind == Kind::Minimum)
    }

    /// The spurious equilibria (`x(q) ≠ x_d`).
    pub fn spurious(&self) -> impl Iterator<Item = &EquilibriumOf<Q, D>> {
        self.equilibria.iter().filter(|e| e.spurious)
    }

    /// `Σ (−1)^index` over the equilibria if all are non-degenerate (`None` otherwise). For a
    /// Morse function on a compact manifold this is its Euler characteristic (0 on the torus
    /// `Tᴺ`, 0 on a union of circles such as `N ⊂ T²` or a curve `N ⊂ T³` of codimension 2),
    /// so a non-zero sum means the search missed points. On `Tʳ × Rᵖ` (a chain with prismatic
    /// joints, [`SearchDomain::euler_characteristic`]: 0 for `r ≥ 1`, 1 for `r = 0`) the same
    /// holds only for a proper `V` bounded below; otherwise critical points can escape to
    /// infinity and the sum is no check. Equilibria beyond the start domain
    /// ([`EquilibriumOf::outside_range`]) count, being critical points all the same.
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
        let n = self.dof.saturating_sub(self.codimension);
        let mut counts = vec![0; n + 1];
        for e in &self.equilibria {
            if e.kind != Kind::Degenerate && e.morse_index <= n {
                counts[e.morse_index] += 1;
            }
        }
        counts
    }
}

impl<Q: Dim, const D: usize> fmt::Display for AnalysisOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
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
            let outside = if e.outside_range.is_empty() {
                String::new()
            } else {
                format!(
                    ", outside the searched range of q{:?}",
                    e.outside_range.as_slice()
                )
            };
            writeln!(
                f,
                "  q = {}  x = {}  V = {:.6}  {}{}{}{outside}{manifold}",
                fmt_vec(e.q.as_slice()),
                fmt_vec(e.tool.as_slice()),
                e.value,
                e.kind,
                if e.spurious { ", spurious" } else { "" },
                if e.singular { ", singular point" } else { "" }
            )?;
        }
        writeln!(f, "search: {} on {}", self.search, self.domain)?;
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

/// A potential `V` on the configuration space as the analysis evaluates it: its value,
/// differential and coordinate Hessian at a configuration, for `Q` joints. Implemented by
/// [`RegulatorField`] (a regulator's potential, analytic, any size) and [`AutoDiff`] (any
/// [`ScalarField`] of a fixed-size chain, by dual numbers).
pub trait CriticalField<Q: Dim>
where
    DefaultAllocator: JointAllocator<Q>,
{
    /// `V(q)`, `dV(q)` and the coordinate Hessian `∂²V(q)`.
    ///
    /// # Errors
    /// Where `V` is undefined or `q` does not fit.
    #[allow(clippy::type_complexity)]
    fn second_jet(
        &self,
        q: &OVector<f64, Q>,
    ) -> Result<(f64, OVector<f64, Q>, OMatrix<f64, Q, Q>), ControlError>;

    /// `V(q)` (by default from [`CriticalField::second_jet`]).
    ///
    /// # Errors
    /// As [`CriticalField::second_jet`].
    fn value(&self, q: &OVector<f64, Q>) -> Result<f64, ControlError> {
        Ok(self.second_jet(q)?.0)
    }
}

/// A task's potential on a model of its chain, any size, as a [`CriticalField`]: its
/// closed-form second jet ([`TaskSecondJet`]). The one adapter for every regulator: the point
/// regulator's `V = k₁/2 |x − x_d|² (+ V_p)` ([`RegulatorField`]) and the tool frame's
/// `V + V_R` ([`PoseField`](crate::pose::PoseField)).
#[derive(Debug)]
pub struct TaskField<'a, R: ?Sized, K> {
    /// The regulator (its task potential).
    pub regulator: &'a R,
    /// The model its tool is evaluated on.
    pub model: &'a K,
}

/// The point regulator's potential as a [`CriticalField`].
pub type RegulatorField<'a, Q, const D: usize, K> = TaskField<'a, ToolRegulatorOf<Q, D>, K>;

impl<Q, K, R> CriticalField<Q> for TaskField<'_, R, K>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    R: TaskSecondJet<Q> + ?Sized,
    DefaultAllocator: JointAllocator<Q>,
{
    fn second_jet(
        &self,
        q: &OVector<f64, Q>,
    ) -> Result<(f64, OVector<f64, Q>, OMatrix<f64, Q, Q>), ControlError> {
        self.regulator.task_second_jet(self.model, q)
    }
    fn value(&self, q: &OVector<f64, Q>) -> Result<f64, ControlError> {
        self.regulator.task_potential(self.model, q)
    }
}

/// Any scalar field of a fixed-size chain (generic over the scalar) as a [`CriticalField`]:
/// its Hessian by hyper-dual numbers ([`ScalarField::hessian`]).
#[derive(Debug)]
pub struct AutoDiff<'a, V: ?Sized>(pub &'a V);

impl<V, const N: usize> CriticalField<Const<N>> for AutoDiff<'_, V>
where
    V: ScalarField<N> + ?Sized,
{
    fn second_jet(
        &self,
        q: &SVector<f64, N>,
    ) -> Result<(f64, SVector<f64, N>, nalgebra::SMatrix<f64, N, N>), ControlError> {
        Ok(self.0.hessian(q))
    }
    fn value(&self, q: &SVector<f64, N>) -> Result<f64, ControlError> {
        Ok(self.0.value(q))
    }
}

/// The equilibria of the unconstrained closed loop `D q'/dt = −grad_g V − k q'` of Theorem 3.2
/// for a fixed-size chain and any 2π-periodic potential `V` (generic over the scalar, Hessians
/// by automatic differentiation), for the tool `tool` and target `target`, classified with the
/// kinetic metric of the tool's chain, and the hypotheses report (a) (see the module
/// documentation). [`analyze_field`] is the same for any size.
///
/// # Errors
/// As [`analyze_field`].
pub fn analyze<V, const N: usize, const D: usize>(
    potential: &V,
    tool: ToolMap<'_, N, D>,
    target: &SVector<f64, D>,
    options: &EquilibriumOptions,
) -> Result<Analysis<N, D>, ControlError>
where
    V: ScalarField<N> + ?Sized,
{
    analyze_field(&AutoDiff(potential), tool.tool, tool.model, target, options)
}

/// The equilibria of the unconstrained closed loop of Theorem 3.2 for a potential `potential`
/// on a chain of any size (`model`, any [`Kinematics`] of it), with the tool frame `tool` and
/// target `target`; classified by the generalized eigenvalues of the Hessian against the
/// kinetic metric `G(q)` (composite-rigid-body algorithm), and the hypotheses report (a).
///
/// The search runs within `options.budget` and reports what it did in
/// [`AnalysisOf::search`]; a search cut short adds [`FailureOf::Incomplete`].
///
/// # Errors
/// Invalid options or target, a bad search range for a prismatic joint
/// ([`EquilibriumOptions::prismatic_range`] not a finite interval with `lower < upper`, or a
/// prismatic joint locked by limits with `lower = upper`: [`SearchDomain::of_chain`]), a tool
/// frame not on the model, a metric that is not positive definite at an equilibrium, or
/// [`GeomError::NotConverged`] if every start was tried and none converged.
///
/// A chain with prismatic joints is searched on `Tʳ × Π [lᵢ, uᵢ]` (the module documentation
/// says what is claimed there).
pub fn analyze_field<F, K, Q, const D: usize>(
    potential: &F,
    tool: &ToolOf<Q, D>,
    model: &K,
    target: &SVector<f64, D>,
    options: &EquilibriumOptions,
) -> Result<AnalysisOf<Q, D>, ControlError>
where
    Q: Dim,
    F: CriticalField<Q> + ?Sized,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let goal = Goal {
        point: Some(target),
        orientation: None,
    };
    analyze_goal(potential, tool, model, &goal, options)
}

/// What an equilibrium is measured against: the tool point's target `x_d` and the tool frame's
/// orientation target, either of which a task may lack (pointing alone has no point target).
struct Goal<'a, const D: usize> {
    point: Option<&'a SVector<f64, D>>,
    orientation: Option<&'a Orientation>,
}

/// [`analyze_field`] against a [`Goal`].
fn analyze_goal<F, K, Q, const D: usize>(
    potential: &F,
    tool: &ToolOf<Q, D>,
    model: &K,
    goal: &Goal<'_, D>,
    options: &EquilibriumOptions,
) -> Result<AnalysisOf<Q, D>, ControlError>
where
    Q: Dim,
    F: CriticalField<Q> + ?Sized,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let domain = options.domain(model.chain())?;
    tool.check_model(model)?;
    let meter = Meter::new(options.budget);
    let mut hypotheses = match goal.point {
        Some(target) => {
            check_target(target)?;
            goal_hypotheses(tool, model, &domain, target, options, &meter)?
        }
        None => HypothesesOf::without_point_target(),
    };
    meter.phase("equilibria");
    let problem = Critical {
        v: potential,
        dim: model.dim(),
        tol: options.gradient_tol,
    };
    let search = search(&problem, model.dim(), &domain, options, &meter);
    if search.found.is_empty() && meter.exhausted().is_none() {
        let (residual, q) = search
            .best
            .map(|(r, q)| (r, q.iter().copied().collect()))
            .unwrap_or((f64::INFINITY, vec![0.0; model.chain().dof()]));
        return Err(GeomError::NotConverged {
            what: "critical points of the potential (no start converged)",
            iterations: options.max_iterations,
            residual,
            estimate: q,
        }
        .into());
    }
    let mut equilibria = Vec::with_capacity(search.found.len());
    for (q, residual, ()) in &search.found {
        let (value, _, h) = potential.second_jet(q)?;
        let g = metric_at(model, q)?;
        let eigenvalues = generalized_eigenvalues(&to_dmatrix(&h), &g).ok_or_else(|| not_pd(q))?;
        let classified = classify(eigenvalues, q.len(), options.degenerate_tol, 0.0);
        equilibria.push(equilibrium(
            tool,
            model,
            &domain,
            goal,
            q.clone(),
            value,
            *residual,
            Vec::new(),
            classified,
            options,
        )?);
    }
    sort_by_value(&mut equilibria);
    meter.phase("components");
    let components = components(&equilibria, &problem, potential, &domain, options, &meter);
    push_equilibrium_failures(&mut hypotheses.failures, &equilibria, &components, false);
    let report = meter.report(search.planned, search.starts, search.converged);
    if report.is_exhausted() {
        hypotheses
            .failures
            .push(FailureOf::Incomplete { search: report });
    }
    Ok(AnalysisOf {
        equilibria,
        components,
        constrained: false,
        codimension: 0,
        dof: model.chain().dof(),
        domain,
        starts: search.starts,
        converged_starts: search.converged,
        search: report,
        hypotheses,
    })
}

/// [`analyze_field`] for a regulator's own potential, tool and target, on a model of its chain
/// of either size (a [`KineticMetric`](covariant_mechanics::KineticMetric), a `Lagrangian` or a `DynamicLagrangian`).
///
/// # Errors
/// As [`analyze_field`].
pub fn analyze_regulator<Q, K, const D: usize>(
    regulator: &ToolRegulatorOf<Q, D>,
    model: &K,
    options: &EquilibriumOptions,
) -> Result<AnalysisOf<Q, D>, ControlError>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    analyze_field(
        &RegulatorField { regulator, model },
        &regulator.tool,
        model,
        &regulator.target,
        options,
    )
}

/// The equilibria of the tool-frame regulator's closed loop ([`PoseRegulatorOf`]: Theorem
/// 3.2's law with `V = k₁/2 |x − x_d|² + V_p + V_R`), on a model of its chain of either size:
/// the critical points of the whole potential (its closed-form second jet,
/// [`PoseRegulatorOf::potential_second_jet`]), classified as by [`analyze_field`], each with its
/// orientation error and marked spurious when the tool point is off `x_d` or the orientation
/// error exceeds [`EquilibriumOptions::orientation_tol`].
///
/// For pointing alone ([`PoseRegulatorOf::orientation_only`], `V = k_r (1 − d · R e) + V_p`)
/// there is no point target: hypothesis (a) holds vacuously, `tool_error` is 0, and an
/// equilibrium is spurious by its axis error only. Without a posture term LaSalle's set is then
/// `{R e = d} ∪ {R e = −d}` (where `dV = J_ωᵀ k_r (d × R e)` vanishes because `d × R e = 0`)
/// together with the configurations where `J_ωᵀ` annihilates `d × R e ≠ 0`; for a redundant
/// chain both of the first two are manifolds of dimension `N − 2`, so their points are
/// degenerate (Morse–Bott: index 0 aligned, 2 anti-aligned).
///
/// # Errors
/// As [`analyze_field`].
pub fn analyze_pose<Q, K, const D: usize>(
    regulator: &PoseRegulatorOf<Q, D>,
    model: &K,
    options: &EquilibriumOptions,
) -> Result<AnalysisOf<Q, D>, ControlError>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let goal = Goal {
        point: regulator
            .regulates_position()
            .then_some(&regulator.point.target),
        orientation: Some(&regulator.orientation),
    };
    analyze_goal(
        &regulator.field(model),
        &regulator.point.tool,
        model,
        &goal,
        options,
    )
}

/// The equilibria of the constrained closed loop of Theorem 3.4 for a fixed-size chain and any
/// potential generic over the scalar (Hessians by automatic differentiation): see
/// [`analyze_field_constrained`], the same for any size.
///
/// # Errors
/// As [`analyze_field_constrained`].
pub fn analyze_constrained<V, S, const N: usize, const D: usize, const C: usize>(
    potential: &V,
    tool: ToolMap<'_, N, D>,
    target: &SVector<f64, D>,
    surface: &S,
    options: &EquilibriumOptions,
) -> Result<Analysis<N, D>, ControlError>
where
    V: ScalarField<N> + ?Sized,
    S: Surfaces<D, C>,
{
    analyze_field_constrained(
        &AutoDiff(potential),
        tool.tool,
        tool.model,
        target,
        surface,
        options,
    )
}

/// The equilibria of the constrained closed loop of Theorem 3.4: the critical points of
/// `V|N` on `N = Ψ⁻¹(0)`, `Ψ = Φ ∘ x: Q → Rᶜ` (one surface, or `c` of them: [`Surfaces`]),
/// i.e. the solutions `(q, μ) ∈ Rᴺ × Rᶜ` of `dV = Σₐ μₐ dΨₐ`, `Ψ = 0` (the bordered
/// `(N + c) × (N + c)` Lagrange system of the module documentation), classified by the
/// Hessian of `V − μ · Ψ` restricted to `T_q N = ker DΨ_q` (dimension `N − c`) against the
/// induced metric; with the hypotheses report (a), (b), (c) (see the module documentation and
/// [`surface_condition_on`]). Any size of chain; each `Ψₐ`'s Hessian is
/// `dxᵀ ∇²Φₐ dx + Σᵢ ∂ᵢΦₐ ∂²xᵢ` from the tool's Jacobian rates.
///
/// At a solution `d(V − μ · Ψ) = 0`, so the coordinate Hessian used is the covariant one (to
/// within the residual times the Christoffel symbols).
///
/// If no start reaches `Ψ = 0` the surfaces miss the workspace: the analysis has no
/// equilibria and the report says so. With `c ≥ D` the report adds
/// [`FailureOf::IsolatedTool`] (see the module documentation).
///
/// # Errors
/// As [`analyze_field`], except that an empty result is not an error.
pub fn analyze_field_constrained<F, S, K, Q, const D: usize, const C: usize>(
    potential: &F,
    tool: &ToolOf<Q, D>,
    model: &K,
    target: &SVector<f64, D>,
    surface: &S,
    options: &EquilibriumOptions,
) -> Result<AnalysisOf<Q, D>, ControlError>
where
    Q: Dim,
    F: CriticalField<Q> + ?Sized,
    S: Surfaces<D, C>,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let domain = options.domain(model.chain())?;
    tool.check_model(model)?;
    check_target(target)?;
    let meter = Meter::new(options.budget);
    let mut hypotheses = goal_hypotheses(tool, model, &domain, target, options, &meter)?;
    meter.phase("equilibria");
    let psi = ToolSurface {
        tool,
        model,
        surface,
    };
    let problem = constrained_critical(potential, &psi, options);
    let search = search(&problem, model.dim(), &domain, options, &meter);
    let mut equilibria = Vec::with_capacity(search.found.len());
    for (q, residual, mu) in &search.found {
        let classified = classify_constrained(potential, &psi, q, mu, options)?;
        let goal = Goal {
            point: Some(target),
            orientation: None,
        };
        equilibria.push(equilibrium(
            tool,
            model,
            &domain,
            &goal,
            q.clone(),
            potential.value(q)?,
            *residual,
            mu.iter().copied().collect(),
            classified,
            options,
        )?);
    }
    sort_by_value(&mut equilibria);
    let surf = surface_condition_metered(tool, model, &domain, target, surface, options, &meter)?;
    let failures = &mut hypotheses.failures;
    if C >= D {
        failures.push(FailureOf::IsolatedTool {
            constraints: C,
            workspace: D,
        });
    }
    if !surf.target_on_surface {
        failures.push(FailureOf::TargetOffSurface {
            value: surf.target_value.clone(),
        });
    }
    if !surf.surface_reachable && !surf.search.is_exhausted() {
        failures.push(FailureOf::SurfaceUnreachable);
    }
    if !surf.condition_holds {
        failures.push(FailureOf::SurfaceCondition {
            points: surf.violations.clone(),
        });
    }
    let mut singular_n: Vec<OVector<f64, Q>> = surf.constraint_singular.clone();
    for e in &equilibria {
        if e.eigenvalues.is_empty() && e.kind == Kind::Degenerate {
            singular_n.push(e.q.clone());
        }
    }
    let singular_n: Vec<_> = domain
        .dedup(
            singular_n.into_iter().map(|q| (q, 0.0, ())).collect(),
            options.dedup_tol,
        )
        .into_iter()
        .map(|(q, _, ())| q)
        .collect();
    if !singular_n.is_empty() {
        failures.push(FailureOf::ConstraintSingular {
            points: singular_n.clone(),
        });
    }
    meter.phase("components");
    let components = components(&equilibria, &problem, potential, &domain, options, &meter);
    push_equilibrium_failures(failures, &equilibria, &components, true);
    let report = meter.report(search.planned, search.starts, search.converged);
    if report.is_exhausted() {
        failures.push(FailureOf::Incomplete { search: report });
    }
    hypotheses.surface = Some(SurfaceHypothesesOf {
        constraint_singular: singular_n,
        ..surf
    });
    Ok(AnalysisOf {
        equilibria,
        components,
        constrained: true,
        codimension: C,
        dof: model.chain().dof(),
        domain,
        starts: search.starts,
        converged_starts: search.converged,
        search: report,
        hypotheses,
    })
}

/// [`analyze_field_constrained`] for a regulator's own potential, tool and target, on a model
/// of its chain of either size.
///
/// # Errors
/// As [`analyze_field_constrained`].
pub fn analyze_regulator_constrained<S, Q, K, const D: usize, const C: usize>(
    regulator: &ToolRegulatorOf<Q, D>,
    model: &K,
    surface: &S,
    options: &EquilibriumOptions,
) -> Result<AnalysisOf<Q, D>, ControlError>
where
    Q: Dim,
    S: Surfaces<D, C>,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    analyze_field_constrained(
        &RegulatorField { regulator, model },
        &regulator.tool,
        model,
        &regulator.target,
        surface,
        options,
    )
}

/// Theorem 3.4's hypotheses on the surface for a fixed-size chain: see [`surface_condition_on`].
///
/// # Errors
/// As [`surface_condition_on`].
pub fn surface_condition<S, const N: usize, const D: usize, const C: usize>(
    tool: ToolMap<'_, N, D>,
    target: &SVector<f64, D>,
    surface: &S,
    options: &EquilibriumOptions,
) -> Result<SurfaceHypotheses<N>, ControlError>
where
    S: Surfaces<D, C>,
{
    surface_condition_on(tool.tool, tool.model, target, surface, options)
}

/// Theorem 3.4's hypotheses on the surface: (c) whether `x_d ∈ S` (`Φ(x_d) = 0`), and (b) the
/// surface condition "for every `q ∈ N` with `x(q) − x_d ∈ (T_{x(q)} S)^⊥`, `x(q) = x_d`", for a
/// chain of any size and `c` surfaces (`S` their intersection, whose normal space at `x` is
/// spanned by the `∇Φₐ(x)`).
///
/// Every `q ∈ N` with `x(q) − x_d = Σₐ cₐ ∇Φₐ(x(q))` is a critical point of
/// `V₀ = ½ |x − x_d|²` on `N` (`dV₀ = dxᵀ (x − x_d) = Σₐ cₐ dΨₐ`), and conversely at a regular
/// point of `x` (`dxᵀ` injective) a critical point of `V₀|N` has `x − x_d` normal to `S`. So the
/// condition fails exactly when `V₀|N` has a spurious critical point that is a regular point of
/// `x`, or a spurious singular one where normality happens to hold. This function finds the
/// critical points of `V₀|N` (as [`analyze_field_constrained`] does) and tests normality at
/// each spurious one directly. The condition involves `x`, `x_d` and `S` only, not the gains or
/// a posture term.
///
/// Points of `N` where `DΨ` loses rank (the Gram matrix `A = DΨ G⁻¹ DΨᵀ` fails the pivoted
/// test of the contact force: a diagonal `|grad_g Ψₐ|² ≤ 10⁻²⁰`, the default of
/// [`LevelSet`](covariant_geom::LevelSet), or a Cholesky pivot below `10⁻¹²` of its diagonal)
/// are listed separately in [`SurfaceHypothesesOf::constraint_singular`].
///
/// # Errors
/// Invalid options or target, a bad search range for a prismatic joint (as
/// [`analyze_field`]), or a metric that is not positive definite at a critical point.
pub fn surface_condition_on<S, K, Q, const D: usize, const C: usize>(
    tool: &ToolOf<Q, D>,
    model: &K,
    target: &SVector<f64, D>,
    surface: &S,
    options: &EquilibriumOptions,
) -> Result<SurfaceHypothesesOf<Q>, ControlError>
where
    Q: Dim,
    S: Surfaces<D, C>,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let domain = options.domain(model.chain())?;
    tool.check_model(model)?;
    check_target(target)?;
    surface_condition_metered(
        tool,
        model,
        &domain,
        target,
        surface,
        options,
        &Meter::new(options.budget),
    )
}

// ---------------------------------------------------------------------------------------------

/// `|grad_g Ψₐ|` at or below this is a vanishing constraint gradient: [`LevelSet`]'s default
/// `gradient_tol` (the contact force's [`GRADIENT_TOL`]).
///
/// [`LevelSet`]: covariant_geom::LevelSet
const CONSTRAINT_GRADIENT_TOL: f64 = GRADIENT_TOL;

fn surface_condition_metered<S, K, Q, const D: usize, const C: usize>(
    tool: &ToolOf<Q, D>,
    model: &K,
    domain: &SearchDomain,
    target: &SVector<f64, D>,
    surface: &S,
    options: &EquilibriumOptions,
    meter: &Meter,
) -> Result<SurfaceHypothesesOf<Q>, ControlError>
where
    Q: Dim,
    S: Surfaces<D, C>,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let target_value: SVector<f64, C> = surface.phis(target);
    let psi = ToolSurface {
        tool,
        model,
        surface,
    };
    // V₀ = ½ |x − x_d|²: the regulator potential with k₁ = 1 (the damping plays no part)
    let distance = ToolRegulatorOf::new(*tool, *target, 1.0, 1.0)?;
    let v0 = RegulatorField {
        regulator: &distance,
        model,
    };
    meter.phase("surface condition");
    let search = search(
        &constrained_critical(&v0, &psi, options),
        model.dim(),
        domain,
        options,
        meter,
    );
    let mut violations = Vec::new();
    let mut constraint_singular = Vec::new();
    for (q, _, _) in &search.found {
        let x = tool.position(model, q)?;
        let e = x - target;
        let (_, dpsi, _) = psi.jet(q)?;
        if rank_deficient(&dpsi, &metric_at(model, q)?, q)? {
            constraint_singular.push(q.clone());
        }
        if e.norm() <= options.tool_tol {
            continue;
        }
        let Some(tangential) = tangential_part(&e, &surface.jets(&x)) else {
            // Φ is not submersive at x(q): S has no normal space of dimension c there
            continue;
        };
        if tangential.norm() <= options.normal_tol * e.norm() {
            violations.push(q.clone());
        }
    }
    Ok(SurfaceHypothesesOf {
        target_value: target_value.iter().copied().collect(),
        target_on_surface: target_value.norm() <= options.tool_tol,
        condition_holds: violations.is_empty(),
        violations,
        constraint_singular,
        surface_reachable: search.converged > 0,
        search: meter.report(search.planned, search.starts, search.converged),
    })
}

/// `Ψ(q)`, the differentials `dΨₐ` and the coordinate Hessians `∂²Ψₐ` of `c` constraints.
type ConstraintSecondJet<Q, const C: usize> = (
    SVector<f64, C>,
    [OVector<f64, Q>; C],
    [OMatrix<f64, Q, Q>; C],
);

/// `Ψ = Φ ∘ x: Q → Rᶜ` with its differentials and coordinate Hessians
/// `∂²Ψₐ = dxᵀ ∇²Φₐ dx + Σᵢ ∂ᵢΦₐ ∂²xᵢ`, on a model of any size.
struct ToolSurface<'a, Q: Dim, const D: usize, K, S> {
    tool: &'a ToolOf<Q, D>,
    model: &'a K,
    surface: &'a S,
}

impl<Q, K, S, const D: usize> ToolSurface<'_, Q, D, K, S>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// One kinematics pass, then one Jacobian-rate contraction per constraint.
    fn jet<const C: usize>(
        &self,
        q: &OVector<f64, Q>,
    ) -> Result<ConstraintSecondJet<Q, C>, ControlError>
    where
        S: Surfaces<D, C>,
    {
        self.model.check_vector("q", q)?;
        let chain = self.model.chain();
        Ok(self.model.with_links(q, |links| {
            let p = chain.point_position(links, self.tool.link(), &self.tool.offset());
            let x = SVector::<f64, D>::from_fn(|r, _| p[r]);
            let jets = self.surface.jets(&x);
            let value = SVector::<f64, C>::from_fn(|a, _| jets[a].0);
            let parts = jets.map(|(_, grad, hess)| {
                let (_, j, hx) = self.tool.second_jet_from(chain, links, &grad);
                (j.tr_mul(&grad), j.tr_mul(&(hess * &j)) + hx)
            });
            let differentials = std::array::from_fn(|a| parts[a].0.clone());
            let hessians = parts.map(|(_, h)| h);
            (value, differentials, hessians)
        }))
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

fn not_pd<Q: Dim>(q: &OVector<f64, Q>) -> ControlError
where
    DefaultAllocator: JointAllocator<Q>,
{
    GeomError::NotPositiveDefinite {
        q: q.iter().copied().collect(),
        pivot: None,
    }
    .into()
}

/// The kinetic metric `G(q)` by the composite-rigid-body algorithm.
fn metric_at<K: Kinematics>(
    model: &K,
    q: &OVector<f64, K::Dim>,
) -> Result<DMatrix<f64>, ControlError>
where
    DefaultAllocator: JointAllocator<K::Dim>,
{
    Ok(model.chain().mass_matrix_dyn(q.as_slice())?)
}

/// Whether `DΨ` loses rank for the metric `g`: the Gram matrix `A = DΨ G⁻¹ DΨᵀ` of the
/// gradients `grad_g Ψₐ` fails the contact force's pivoted Cholesky test (a diagonal
/// `|grad_g Ψₐ|² ≤ 10⁻²⁰`, or a pivot below `10⁻¹²` of its diagonal: a dependent gradient).
fn rank_deficient<Q: Dim, const C: usize>(
    dpsi: &[OVector<f64, Q>; C],
    g: &DMatrix<f64>,
    q: &OVector<f64, Q>,
) -> Result<bool, ControlError>
where
    DefaultAllocator: JointAllocator<Q>,
{
    let chol = g.clone().cholesky().ok_or_else(|| not_pd(q))?;
    let d = dpsi
        .each_ref()
        .map(|d| DVector::from_column_slice(d.as_slice()));
    let sharp = d.each_ref().map(|d| chol.solve(d));
    let gram =
        SMatrix::<f64, C, C>::from_fn(|a, b| 0.5 * (d[a].dot(&sharp[b]) + d[b].dot(&sharp[a])));
    Ok(gram_cholesky(&gram, CONSTRAINT_GRADIENT_TOL, RANK_TOL).is_err())
}

/// The part of `e` tangent to the intersection of the surfaces at `x`: `e` minus its
/// least-squares projection onto the normals `∇Φₐ(x)` (`None` where they are dependent or one
/// vanishes: no normal space of dimension `c`).
fn tangential_part<const D: usize, const C: usize>(
    e: &SVector<f64, D>,
    jets: &[(f64, SVector<f64, D>, SMatrix<f64, D, D>); C],
) -> Option<SVector<f64, D>> {
    let gram = SMatrix::<f64, C, C>::from_fn(|a, b| jets[a].1.dot(&jets[b].1));
    let chol = gram_cholesky(&gram, 0.0, RANK_TOL).ok()?;
    let rhs = SVector::<f64, C>::from_fn(|a, _| jets[a].1.dot(e));
    let alpha = covariant_geom::scalar::cholesky_solve(&chol, &rhs);
    let mut t = *e;
    for (a, (_, n, _)) in jets.iter().enumerate() {
        t -= n * alpha[a];
    }
    Some(t)
}

/// `dV(q) = 0`: the critical points of `V`.
struct Critical<'a, F: ?Sized, Q> {
    v: &'a F,
    dim: Q,
    tol: f64,
}

impl<F, Q> Problem<Q> for Critical<'_, F, Q>
where
    Q: Dim,
    F: CriticalField<Q> + ?Sized,
    DefaultAllocator: JointAllocator<Q>,
{
    type Payload = ();
    fn start(&self, q: &OVector<f64, Q>) -> DVector<f64> {
        DVector::from_column_slice(q.as_slice())
    }
    fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let q = config(self.dim, z)?;
        let (_, dv, h) = self.v.second_jet(&q).ok()?;
        let n = q.len();
        Some((
            DVector::from_column_slice(dv.as_slice()),
            DMatrix::from_column_slice(n, n, h.as_slice()),
        ))
    }
    fn done(&self, r: &DVector<f64>) -> bool {
        r.norm() <= self.tol
    }
    fn measure(&self, out: &LmOutcome) -> (f64, ()) {
        (out.residual.norm(), ())
    }
}

/// The bordered Lagrange system `dV − Σₐ μₐ dΨₐ = 0`, `Ψ = 0` in `(q, μ) ∈ Rᴺ × Rᶜ`: the
/// critical points of `V|N` with their multipliers.
struct ConstrainedCritical<'a, F: ?Sized, Q: Dim, const D: usize, K, S, const C: usize> {
    v: &'a F,
    psi: &'a ToolSurface<'a, Q, D, K, S>,
    gradient_tol: f64,
    constraint_tol: f64,
}

impl<F, Q, K, S, const D: usize, const C: usize> Problem<Q>
    for ConstrainedCritical<'_, F, Q, D, K, S, C>
where
    Q: Dim,
    F: CriticalField<Q> + ?Sized,
    K: Kinematics<Dim = Q>,
    S: Surfaces<D, C>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    type Payload = SVector<f64, C>;
    /// `μ₀` from the least-squares fit `dV ≈ Σₐ μₐ dΨₐ` at the start (zero where the
    /// constraints' differentials are dependent there).
    fn start(&self, q: &OVector<f64, Q>) -> DVector<f64> {
        let n = q.len();
        let mut z0 = DVector::zeros(n + C);
        z0.rows_mut(0, n).copy_from_slice(q.as_slice());
        if let (Ok((_, dv, _)), Ok((_, dpsi, _))) = (self.v.second_jet(q), self.psi.jet(q)) {
            let gram = SMatrix::<f64, C, C>::from_fn(|a, b| dpsi[a].dot(&dpsi[b]));
            if let Ok(chol) = gram_cholesky(&gram, 0.0, RANK_TOL) {
                let rhs = SVector::<f64, C>::from_fn(|a, _| dpsi[a].dot(&dv));
                let mu = covariant_geom::scalar::cholesky_solve(&chol, &rhs);
                z0.rows_mut(n, C).copy_from_slice(mu.as_slice());
            }
        }
        z0
    }
    fn eval(&self, z: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let n = z.len() - C;
        let q = config(self.psi.model.dim(), z)?;
        let (_, dv, hv) = self.v.second_jet(&q).ok()?;
        let (val, dpsi, hpsi) = self.psi.jet(&q).ok()?;
        let mut r = DVector::zeros(n + C);
        let mut j = DMatrix::zeros(n + C, n + C);
        for a in 0..n {
            r[a] = dv[a];
            for b in 0..n {
                j[(a, b)] = hv[(a, b)];
            }
        }
        for c in 0..C {
            let mu = z[n + c];
            for a in 0..n {
                r[a] -= mu * dpsi[c][a];
                for b in 0..n {
                    j[(a, b)] -= mu * hpsi[c][(a, b)];
                }
                j[(a, n + c)] = -dpsi[c][a];
                j[(n + c, a)] = dpsi[c][a];
            }
            r[n + c] = val[c];
        }
        Some((r, j))
    }
    fn done(&self, r: &DVector<f64>) -> bool {
        let n = r.len() - C;
        r.rows(0, n).norm() <= self.gradient_tol && r.rows(n, C).amax() <= self.constraint_tol
    }
    fn measure(&self, out: &LmOutcome) -> (f64, SVector<f64, C>) {
        let (r, n) = (&out.residual, out.residual.len() - C);
        (
            r.rows(0, n).norm() + r.rows(n, C).norm(),
            SVector::from_fn(|c, _| out.z[n + c]),
        )
    }
}

fn constrained_critical<'a, F: ?Sized, Q: Dim, const D: usize, K, S, const C: usize>(
    v: &'a F,
    psi: &'a ToolSurface<'a, Q, D, K, S>,
    options: &EquilibriumOptions,
) -> ConstrainedCritical<'a, F, Q, D, K, S, C> {
    ConstrainedCritical {
        v,
        psi,
        gradient_tol: options.gradient_tol,
        constraint_tol: options.constraint_tol,
    }
}

fn search<Q: Dim, P: Problem<Q>>(
    problem: &P,
    dim: Q,
    domain: &SearchDomain,
    options: &EquilibriumOptions,
    meter: &Meter,
) -> crate::multistart::Search<Q, P::Payload>
where
    DefaultAllocator: JointAllocator<Q>,
{
    multistart(
        problem,
        dim,
        domain,
        &options.starts,
        options.max_iterations,
        options.dedup_tol,
        meter,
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

/// The Hessian eigenvalues at a critical point and what they say.
struct Classified {
    eigenvalues: Vec<f64>,
    morse_index: usize,
    kind: Kind,
    nullity: usize,
}

/// Morse index, kind and nullity from eigenvalues of a Hessian on a manifold of dimension `n`:
/// an eigenvalue is zero when `|λ| ≤ tol · max(scale, max |λ|)` (`scale` is the size of the
/// Hessian before restriction to `T N`, which keeps a Hessian that vanishes on `T N` from
/// being measured against itself).
fn classify(eigenvalues: Vec<f64>, n: usize, tol: f64, scale: f64) -> Classified {
    let scale = eigenvalues.iter().fold(scale, |m, x| m.max(x.abs()));
    let zero = tol * scale;
    let morse_index = eigenvalues.iter().filter(|&&x| x < -zero).count();
    let nullity = eigenvalues.iter().filter(|x| x.abs() <= zero).count();
    let kind = if nullity > 0 {
        Kind::Degenerate
    } else if morse_index == 0 {
        Kind::Minimum
    } else if morse_index == n {
        Kind::Maximum
    } else {
        Kind::Saddle(morse_index)
    };
    Classified {
        eigenvalues,
        morse_index,
        kind,
        nullity,
    }
}

/// Classifies a critical point of `V|N` by the Hessian of `V − μ · Ψ` on `ker DΨ_q`, with
/// the induced metric there; degenerate (no eigenvalues) where `DΨ_q` loses rank.
fn classify_constrained<F, Q, K, S, const D: usize, const C: usize>(
    v: &F,
    psi: &ToolSurface<'_, Q, D, K, S>,
    q: &OVector<f64, Q>,
    mu: &SVector<f64, C>,
    options: &EquilibriumOptions,
) -> Result<Classified, ControlError>
where
    Q: Dim,
    F: CriticalField<Q> + ?Sized,
    K: Kinematics<Dim = Q>,
    S: Surfaces<D, C>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let g = metric_at(psi.model, q)?;
    let (_, dpsi, hpsi) = psi.jet(q)?;
    if rank_deficient(&dpsi, &g, q)? {
        return Ok(Classified {
            eigenvalues: Vec::new(),
            morse_index: 0,
            kind: Kind::Degenerate,
            nullity: 0,
        });
    }
    let (_, _, hv) = v.second_jet(q)?;
    let mut h = to_dmatrix(&hv);
    for (a, ha) in hpsi.iter().enumerate() {
        h -= to_dmatrix(ha) * mu[a];
    }
    // the scale of zero: the Lagrangian's Hessian on all of T_q Q
    let scale = generalized_eigenvalues(&h, &g)
        .ok_or_else(|| not_pd(q))?
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let z = kernel_basis(&dpsi);
    let hz = z.transpose() * h * &z;
    let gz = z.transpose() * g * &z;
    let eigenvalues = generalized_eigenvalues(&hz, &gz).ok_or_else(|| not_pd(q))?;
    Ok(classify(
        eigenvalues,
        q.len().saturating_sub(C),
        options.degenerate_tol,
        scale,
    ))
}

/// An orthonormal basis (columns, `N × (N − c)`) of `ker DΨ` for independent rows `dΨₐ`: the
/// last `N − c` columns of the orthogonal factor of the Householder QR of `DΨᵀ` (for `c = 1`,
/// the reflection that maps `dΨᵀ / |dΨ|` to `∓e₁`).
fn kernel_basis<Q: Dim, const C: usize>(dpsi: &[OVector<f64, Q>; C]) -> DMatrix<f64>
where
    DefaultAllocator: JointAllocator<Q>,
{
    let n = dpsi.first().map_or(0, |d| d.len());
    let k = n.saturating_sub(C);
    let mut a = DMatrix::zeros(n, C);
    for (c, d) in dpsi.iter().enumerate() {
        a.set_column(c, &DVector::from_column_slice(d.as_slice()));
    }
    // Qᵀ from the Householder reflections; its last N − c rows span ker DΨ
    let mut qt = DMatrix::identity(n, n);
    a.qr().q_tr_mul(&mut qt);
    qt.rows(n - k, k).transpose()
}

fn to_dmatrix<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> DMatrix<f64>
where
    DefaultAllocator: nalgebra::allocator::Allocator<R, C>,
{
    DMatrix::from_column_slice(m.nrows(), m.ncols(), m.as_slice())
}

#[allow(clippy::too_many_arguments)]
fn equilibrium<Q, K, const D: usize>(
    tool: &ToolOf<Q, D>,
    model: &K,
    domain: &SearchDomain,
    goal: &Goal<'_, D>,
    q: OVector<f64, Q>,
    value: f64,
    residual: f64,
    multipliers: Vec<f64>,
    classified: Classified,
    options: &EquilibriumOptions,
) -> Result<EquilibriumOf<Q, D>, ControlError>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let (x, j) = model.with_links(&q, |links| {
        tool.value_and_jacobian_from(model.chain(), links)
    });
    let tool_error = goal.point.map_or(0.0, |target| (x - target).norm());
    let orientation_error = match goal.orientation {
        Some(o) => Some(o.error(&tool.rotation(model, &q)?)),
        None => None,
    };
    let off = orientation_error.is_some_and(|e| e.is_nan() || e > options.orientation_tol);
    Ok(EquilibriumOf {
        outside_range: domain.outside(q.as_slice(), options.dedup_tol),
        q,
        tool: x,
        value,
        residual,
        multipliers,
        eigenvalues: classified.eigenvalues,
        morse_index: classified.morse_index,
        kind: classified.kind,
        nullity: classified.nullity,
        spurious: tool_error > options.tool_tol || off,
        tool_error,
        orientation_error,
        singular: is_rank_deficient(&j, options.rank_tol),
    })
}

fn sort_by_value<Q: Dim, const D: usize>(e: &mut [EquilibriumOf<Q, D>])
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    e.sort_by(|a, b| a.value.total_cmp(&b.value));
}

/// The first `most` points, then how many more there are.
fn join_points<Q: Dim>(points: &[OVector<f64, Q>], most: usize) -> String
where
    DefaultAllocator: JointAllocator<Q>,
{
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
fn goal_hypotheses<Q, K, const D: usize>(
    tool: &ToolOf<Q, D>,
    model: &K,
    domain: &SearchDomain,
    target: &SVector<f64, D>,
    options: &EquilibriumOptions,
    meter: &Meter,
) -> Result<HypothesesOf<Q>, ControlError>
where
    Q: Dim,
    K: Kinematics<Dim = Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let mut failures = Vec::new();
    let (reachable, points) =
        match preimage_metered(tool, model, domain, target, &options.preimage, meter) {
            Ok(p) => (true, p.points),
            Err(ControlError::OutsideWorkspace {
                distance, reason, ..
            }) => {
                failures.push(FailureOf::Unreachable { distance, reason });
                (false, Vec::new())
            }
            // out of budget: neither reachable nor shown unreachable (the analysis reports it)
            Err(ControlError::BudgetExhausted { .. }) => (false, Vec::new()),
            Err(e) => return Err(e),
        };
    let singular: Vec<_> = points
        .iter()
        .filter(|q| {
            let (_, j) = model.with_links(q, |links| {
                tool.value_and_jacobian_from(model.chain(), links)
            });
            is_rank_deficient(&j, options.preimage.rank_tol)
        })
        .cloned()
        .collect();
    if !singular.is_empty() {
        failures.push(FailureOf::SingularTarget {
            points: singular.clone(),
        });
    }
    Ok(HypothesesOf {
        target_reachable: reachable,
        regular_value: reachable && singular.is_empty(),
        preimage: points,
        singular_preimage: singular,
        surface: None,
        failures,
    })
}

fn push_equilibrium_failures<Q: Dim, const D: usize>(
    failures: &mut Vec<FailureOf<Q>>,
    equilibria: &[EquilibriumOf<Q, D>],
    components: &[Component],
    constrained: bool,
) where
    DefaultAllocator: JointAllocator<Q, D>,
{
    let count = |pick: &dyn Fn(&EquilibriumOf<Q, D>) -> bool| {
        components
            .iter()
            .filter(|c| pick(&equilibria[c.members[0]]))
            .count()
    };
    let spurious: Vec<_> = equilibria
        .iter()
        .filter(|e| e.spurious)
        .map(|e| e.q.clone())
        .collect();
    if !spurious.is_empty() {
        failures.push(FailureOf::Spurious {
            constrained,
            points: spurious,
            components: count(&|e| e.spurious),
        });
    }
    let degenerate =
        |e: &EquilibriumOf<Q, D>| e.kind == Kind::Degenerate && !e.eigenvalues.is_empty();
    let points: Vec<_> = equilibria
        .iter()
        .filter(|e| degenerate(e))
        .map(|e| e.q.clone())
        .collect();
    if !points.is_empty() {
        failures.push(FailureOf::Degenerate {
            points,
            components: count(&degenerate),
        });
    }
}

/// Groups equilibria into connected components (see [`Component`]) by Kruskal's algorithm over
/// candidate pairs, nearest first, each joined only by a verified path on the critical set.
fn components<F, P, Q, const D: usize>(
    equilibria: &[EquilibriumOf<Q, D>],
    problem: &P,
    potential: &F,
    domain: &SearchDomain,
    options: &EquilibriumOptions,
    meter: &Meter,
) -> Vec<Component>
where
    Q: Dim,
    F: CriticalField<Q> + ?Sized,
    P: Problem<Q>,
    DefaultAllocator: JointAllocator<Q, D>,
{
    let n = equilibria.len();
    let dims: Vec<usize> = equilibria.iter().map(|e| e.nullity).collect();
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
                let d = domain.distance(&b.q, &a.q);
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
                domain,
                options,
                meter,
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

/// Whether a path along the critical set joins `a` to `b` (see [`Component`]); `false` when
/// the budget runs out on the way.
#[allow(clippy::too_many_arguments)]
fn joined<F, P, Q>(
    a: &OVector<f64, Q>,
    b: &OVector<f64, Q>,
    value: f64,
    problem: &P,
    potential: &F,
    domain: &SearchDomain,
    options: &EquilibriumOptions,
    meter: &Meter,
) -> bool
where
    Q: Dim,
    F: CriticalField<Q> + ?Sized,
    P: Problem<Q>,
    DefaultAllocator: JointAllocator<Q>,
{
    let chord = domain.chord(b, a);
    let steps = (chord.amax() / Component::STEP).ceil().max(1.0) as usize;
    let near =
        |x: &OVector<f64, Q>, y: &OVector<f64, Q>| domain.distance(x, y) <= 3.0 * Component::STEP;
    let mut prev = a.clone();
    for k in 1..steps {
        let p = a + &chord * (k as f64 / steps as f64);
        let Some((c, _, _)) = solve_from(problem, domain, &p, options.max_iterations, meter) else {
            return false;
        };
        let Ok(v) = potential.value(&c) else {
            return false;
        };
        if !((v - value).abs() <= 1e-8 * (1.0 + value.abs()) && near(&c, &prev)) {
            return false;
        }
        prev = c;
    }
    near(b, &prev)
}
