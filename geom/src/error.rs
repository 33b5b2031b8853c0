//! The error type of the geometry layer.

use std::fmt;

/// What can go wrong when evaluating geometry at a point.
///
/// Points are carried as plain `Vec<f64>` so that the error is independent of the dimension;
/// errors are cold paths and may allocate.
#[derive(Clone, Debug, PartialEq)]
pub enum GeomError {
    /// The metric matrix at `q` is not symmetric positive definite (pivot `pivot` of its
    /// Cholesky factorization was not positive), or it is not symmetric.
    NotPositiveDefinite {
        /// The point in the chart.
        q: Vec<f64>,
        /// Index of the failing Cholesky pivot, or `None` if the matrix was not symmetric.
        pivot: Option<usize>,
    },
    /// A value that must be finite was not.
    NonFinite {
        /// What was being evaluated.
        what: &'static str,
        /// The point in the chart.
        q: Vec<f64>,
    },
    /// A point lies outside the domain of a chart.
    OutsideDomain {
        /// The chart's name.
        chart: &'static str,
        /// Which coordinate is out of range.
        coordinate: usize,
        /// The point.
        q: Vec<f64>,
    },
    /// The differential of a constraint `Ψ: M → Rᶜ` does not have full rank `c` at `q`, so the
    /// level set is not a submanifold there (the normal space degenerates).
    RankDeficient {
        /// The point in the chart.
        q: Vec<f64>,
        /// Index of the first constraint that is (numerically) dependent on the previous ones.
        constraint: usize,
    },
    /// An iterative method did not converge; `estimate` is its best answer.
    NotConverged {
        /// What was being solved.
        what: &'static str,
        /// Iterations performed.
        iterations: usize,
        /// Residual norm at the estimate.
        residual: f64,
        /// The best estimate found.
        estimate: Vec<f64>,
    },
    /// Inconsistent sizes were combined (for example a product metric whose factor dimensions
    /// do not add up).
    DimensionMismatch {
        /// Expected dimension.
        expected: usize,
        /// Dimension found.
        found: usize,
    },
    /// An argument was invalid for a reason described in `reason`.
    InvalidArgument {
        /// The offending argument.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    // Issue 14: metrics of any signature, the logarithm, Jacobi fields.
    /// The metric matrix at `q` is singular (degenerate): the pivot block at `pivot` of its
    /// symmetric indefinite factorization vanished.
    Degenerate {
        /// The point in the chart.
        q: Vec<f64>,
        /// Index (in pivoted order) of the vanishing pivot.
        pivot: usize,
    },
    /// The metric matrix at `q` is nondegenerate but has another signature than the metric
    /// declares (`Metric::SIGNATURE`).
    WrongSignature {
        /// The point in the chart.
        q: Vec<f64>,
        /// Number of negative eigenvalues declared.
        expected_negative: usize,
        /// Number of negative eigenvalues found.
        found_negative: usize,
    },
    /// An operation defined for Riemannian metrics only (a distance, a norm-based stopping
    /// rule) was asked of a metric with negative directions.
    NotRiemannian {
        /// The operation.
        what: &'static str,
        /// Number of negative eigenvalues of the metric.
        negative: usize,
    },
    /// The geodesic from `q` with initial velocity `v` reaches a point conjugate to `q` at
    /// parameter `t` (the differential of the exponential map is singular there), so the
    /// logarithm cannot be continued through it.
    ConjugatePoint {
        /// The base point.
        q: Vec<f64>,
        /// The initial velocity of the geodesic tried.
        v: Vec<f64>,
        /// The parameter of the conjugate point (`t = 1` is the end of the shot).
        t: f64,
    },
    /// An integration stopped early for a reason of the integrator's own (a step size that
    /// collapsed, too many steps, a non-finite state, invalid settings): its message, with the
    /// time reached where it has one. An error of the integrated system itself (the metric, a
    /// chart's domain) converts to that error instead
    /// (`From<IntegrateError<GeomError>> for GeomError`, in [`crate::integrate`]).
    Integration {
        /// The time reached, if the error has one.
        t: Option<f64>,
        /// The integrator's message.
        reason: String,
    },
}

fn fmt_point(q: &[f64]) -> String {
    let parts: Vec<String> = q.iter().map(|x| format!("{x:.6}")).collect();
    format!("({})", parts.join(", "))
}

impl fmt::Display for GeomError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GeomError::NotPositiveDefinite { q, pivot: Some(k) } => write!(
                f,
                "metric is not positive definite at q = {} (Cholesky pivot {k} is not positive)",
                fmt_point(q)
            ),
            GeomError::NotPositiveDefinite { q, pivot: None } => {
                write!(f, "metric is not symmetric at q = {}", fmt_point(q))
            }
            GeomError::NonFinite { what, q } => {
                write!(f, "{what} is not finite at q = {}", fmt_point(q))
            }
            GeomError::OutsideDomain {
                chart,
                coordinate,
                q,
            } => write!(
                f,
                "q = {} is outside the domain of chart `{chart}` (coordinate {coordinate})",
                fmt_point(q)
            ),
            GeomError::RankDeficient { q, constraint } => write!(
                f,
                "constraint differential loses rank at q = {} (constraint {constraint} is dependent): \
                 the level set is not a submanifold there",
                fmt_point(q)
            ),
            GeomError::NotConverged {
                what,
                iterations,
                residual,
                estimate,
            } => write!(
                f,
                "{what} did not converge after {iterations} iterations (residual {residual:.3e}, \
                 estimate {})",
                fmt_point(estimate)
            ),
            GeomError::DimensionMismatch { expected, found } => {
                write!(f, "dimension mismatch: expected {expected}, found {found}")
            }
            GeomError::InvalidArgument { name, reason } => {
                write!(f, "invalid argument `{name}`: {reason}")
            }
            GeomError::Degenerate { q, pivot } => write!(
                f,
                "metric is degenerate at q = {} (pivot {pivot} of its L D Lᵀ factorization vanishes)",
                fmt_point(q)
            ),
            GeomError::WrongSignature {
                q,
                expected_negative,
                found_negative,
            } => write!(
                f,
                "metric at q = {} has {found_negative} negative eigenvalue(s), but its declared \
                 signature has {expected_negative}",
                fmt_point(q)
            ),
            GeomError::NotRiemannian { what, negative } => write!(
                f,
                "{what} needs a Riemannian metric, but this one has {negative} negative direction(s)"
            ),
            GeomError::ConjugatePoint { q, v, t } => write!(
                f,
                "the geodesic from q = {} with velocity {} meets a conjugate point at t = {t:.6}",
                fmt_point(q),
                fmt_point(v)
            ),
            GeomError::Integration { reason, .. } => write!(f, "integration failed: {reason}"),
        }
    }
}

impl std::error::Error for GeomError {}
