//! The error type of the mechanics layer.

use covariant_geom::GeomError;
use std::fmt;

/// What can go wrong when building or evaluating a mechanical system.
#[derive(Clone, Debug, PartialEq)]
pub enum MechanicsError {
    /// A rigid body's mass is not positive and finite.
    NonPositiveMass {
        /// The body (link) name.
        body: String,
        /// The mass given.
        mass: f64,
    },
    /// A rigid body's inertia tensor is not physical: not symmetric, not positive definite, or its
    /// principal moments break the triangle inequality `I₁ + I₂ ≥ I₃`.
    InvalidInertia {
        /// The body (link) name.
        body: String,
        /// What is wrong.
        reason: String,
    },
    /// A joint is malformed (zero axis, non-finite placement).
    InvalidJoint {
        /// The joint name.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A joint limit or loss coefficient is invalid (non-finite, negative, `lower > upper`).
    InvalidLimit {
        /// The joint name.
        joint: String,
        /// Which value (`lower`, `upper`, `effort`, `velocity`, `damping`, `friction`, …).
        what: &'static str,
        /// The value given.
        value: f64,
        /// What is wrong with it.
        reason: String,
    },
    /// A model-scaling factor is not positive and finite.
    InvalidScale {
        /// Which factor (`mass`, `inertia`, `length`).
        what: &'static str,
        /// The factor given.
        factor: f64,
    },
    /// A state or argument has the wrong number of entries.
    Dimension {
        /// What was being passed.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// A state contains a non-finite number.
    NonFinite {
        /// What was being passed.
        what: &'static str,
    },
    /// A link or frame name does not exist in the model.
    UnknownLink {
        /// The name asked for.
        name: String,
        /// The names the model has (its links; for a URDF import every URDF link, moving or
        /// merged), in model order.
        known: Vec<String>,
    },
    /// A link index past the end of the chain.
    LinkIndexOutOfRange {
        /// The index given.
        index: usize,
        /// The number of links in the chain (valid indices are `0..links`).
        links: usize,
    },
    /// The URDF could not be read or describes something this crate does not model.
    Urdf(String),
    /// A geometric computation failed.
    Geom(GeomError),
}

impl fmt::Display for MechanicsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MechanicsError::NonPositiveMass { body, mass } => {
                write!(
                    f,
                    "body `{body}`: mass must be positive and finite, got {mass}"
                )
            }
            MechanicsError::InvalidInertia { body, reason } => {
                write!(f, "body `{body}`: invalid inertia tensor: {reason}")
            }
            MechanicsError::InvalidJoint { joint, reason } => {
                write!(f, "joint `{joint}`: {reason}")
            }
            MechanicsError::InvalidLimit {
                joint,
                what,
                value,
                reason,
            } => write!(f, "joint `{joint}`: {what} = {value} {reason}"),
            MechanicsError::InvalidScale { what, factor } => write!(
                f,
                "model scale factor `{what}` must be positive and finite, got {factor}"
            ),
            MechanicsError::Dimension {
                what,
                expected,
                found,
            } => {
                write!(f, "{what}: expected {expected} entries, got {found}")
            }
            MechanicsError::NonFinite { what } => write!(f, "{what} contains a non-finite value"),
            MechanicsError::UnknownLink { name, known } => {
                // at most 20 names, so that a message stays one readable line
                const SHOWN: usize = 20;
                let mut list = known
                    .iter()
                    .take(SHOWN)
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(", ");
                if known.len() > SHOWN {
                    list += &format!(" and {} more", known.len() - SHOWN);
                }
                if known.is_empty() {
                    list = "none".into();
                }
                write!(f, "no link named `{name}` (the model has: {list})")
            }
            MechanicsError::LinkIndexOutOfRange { index, links } => write!(
                f,
                "link index {index} is out of range: the chain has {links} links (indices 0 to {})",
                links.saturating_sub(1)
            ),
            MechanicsError::Urdf(msg) => write!(f, "URDF: {msg}"),
            MechanicsError::Geom(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for MechanicsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            MechanicsError::Geom(e) => Some(e),
            _ => None,
        }
    }
}

impl From<GeomError> for MechanicsError {
    fn from(e: GeomError) -> Self {
        MechanicsError::Geom(e)
    }
}
