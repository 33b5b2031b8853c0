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
        /// Why it is considered unreachable (the workspace bounds, or the best residual found).
        reason: String,
    },
    /// A geometric computation failed (e.g. a vanishing constraint gradient).
    Geom(GeomError),
    /// A mechanical computation failed.
    Mechanics(MechanicsError),
    /// A closed-loop integration failed; the message carries the time and the cause.
    Integration(String),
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
            ControlError::Geom(e) => write!(f, "{e}"),
            ControlError::Mechanics(e) => write!(f, "{e}"),
            ControlError::Integration(msg) => write!(f, "closed-loop integration failed: {msg}"),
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
            | ControlError::Integration(_) => None,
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
