//! The error type of the control layer.

use covariant_geom::GeomError;
use covariant_mechanics::MechanicsError;
use std::fmt;

/// What can go wrong when building or running a controller.
#[derive(Clone, Debug, PartialEq)]
pub enum ControlError {
    /// A gain or target is invalid.
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// A tool target outside the workspace `x(M)`.
    OutsideWorkspace {
        /// The target.
        target: Vec<f64>,
        /// Its distance to the workspace: the smallest `|x(q) − x_d|` found (exact for the
        /// closed-form two-link workspace, the best of a multi-start search otherwise).
        distance: f64,
        /// Why it is considered unreachable (the workspace bounds, or the best residual found).
        reason: String,
    },
    /// The contact force was asked for at a state off the constraint `N = Ψ⁻¹(0)`, or with a
    /// velocity that is not tangent to it, beyond the caller's tolerance.
    OffConstraint {
        /// The configuration.
        q: Vec<f64>,
        /// `Ψ(q)`.
        psi: f64,
        /// `dΨ_q(v)`, the rate at which the motion leaves `N`.
        psi_dot: f64,
        /// The tolerance on both.
        tol: f64,
    },
    /// `constraints ≥ workspace` constraints on a tool in `R^workspace`: their common zero set
    /// is isolated points (or empty), the tool cannot move along it, and a regulator on it has
    /// nothing to regulate (every configuration of `N` at rest is an equilibrium).
    DegenerateConstraint {
        /// The number of constraints `c`.
        constraints: usize,
        /// The workspace dimension `D`.
        workspace: usize,
    },
    /// A geometric computation failed (e.g. a vanishing constraint gradient).
    Geom(GeomError),
    /// A mechanical computation failed.
    Mechanics(MechanicsError),
    /// A closed-loop integration failed; the message carries the time and the cause.
    Integration(String),
    /// A search ran out of its budget before it found anything, so it can say nothing (neither
    /// that the target is reachable nor that it is not).
    BudgetExhausted {
        /// Which search (`"preimage"`, …).
        what: &'static str,
        /// What it searched and which limit it hit.
        report: Box<crate::multistart::SearchReport>,
    },
}

impl fmt::Display for ControlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControlError::InvalidParameter { name, reason } => {
                write!(f, "invalid parameter `{name}`: {reason}")
            }
            ControlError::OutsideWorkspace { reason, .. } => {
                write!(f, "target outside the workspace: {reason}")
            }
            ControlError::OffConstraint {
                q,
                psi,
                psi_dot,
                tol,
            } => write!(
                f,
                "the contact force is defined on the constraint with tangent velocity, but at \
                 q = {q:?} Psi = {psi:.3e} and dPsi(v) = {psi_dot:.3e} (tolerance {tol:.1e})"
            ),
            ControlError::DegenerateConstraint {
                constraints,
                workspace,
            } => write!(
                f,
                "{constraints} constraints on a tool in R^{workspace} meet in isolated points: \
                 the tool cannot move along them, so there is nothing to regulate (use at most \
                 {} constraints)",
                workspace.saturating_sub(1)
            ),
            ControlError::Geom(e) => write!(f, "{e}"),
            ControlError::Mechanics(e) => write!(f, "{e}"),
            ControlError::Integration(msg) => write!(f, "closed-loop integration failed: {msg}"),
            ControlError::BudgetExhausted { what, report } => {
                write!(
                    f,
                    "the {what} search found nothing within its budget: {report}"
                )
            }
        }
    }
}

impl std::error::Error for ControlError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ControlError::Geom(e) => Some(e),
            ControlError::Mechanics(e) => Some(e),
            ControlError::InvalidParameter { .. }
            | ControlError::OutsideWorkspace { .. }
            | ControlError::OffConstraint { .. }
            | ControlError::DegenerateConstraint { .. }
            | ControlError::Integration(_)
            | ControlError::BudgetExhausted { .. } => None,
        }
    }
}

impl From<GeomError> for ControlError {
    fn from(e: GeomError) -> Self {
        ControlError::Geom(e)
    }
}

impl From<MechanicsError> for ControlError {
    fn from(e: MechanicsError) -> Self {
        ControlError::Mechanics(e)
    }
}
