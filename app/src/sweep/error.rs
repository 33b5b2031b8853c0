//! The errors of reading a sweep, running its shards and merging them.

use super::path::PathProblem;
use crate::scenario::ScenarioError;
use std::fmt;
use std::path::PathBuf;

/// A sweep that cannot be read, split or merged, naming the place at fault.
#[derive(Debug)]
pub enum SweepError {
    /// The file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML (toml's message gives the line).
    Toml {
        /// The file, if the text came from one.
        path: Option<PathBuf>,
        /// toml's error.
        source: Box<toml::de::Error>,
        /// Where the error is in the text, when it points into it.
        at: Option<Box<crate::scenario::error::TextPosition>>,
    },
    /// The file has no `[sweep]` table, or it lists no parameter.
    NoParameters,
    /// A key of `[sweep]` is not a key path (see [`KeyPath::parse`](super::KeyPath::parse)).
    BadPath {
        /// The key as written.
        path: String,
        /// Why.
        reason: String,
    },
    /// Two keys of `[sweep]` name the same path (e.g. `"controller.k1"` and a nested
    /// `controller.k1`).
    Duplicate {
        /// The path.
        path: String,
    },
    /// The scenario has no such key: its parser refused the key once created.
    UnknownKey {
        /// The path.
        path: String,
        /// The scenario parser's message.
        message: String,
    },
    /// The path holds something a sweep cannot replace by a number, or the scenario refused the
    /// swept value's type (e.g. a float for an integer key).
    WrongType {
        /// The path.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A parameter's list of values is empty or holds something other than finite numbers.
    BadValues {
        /// The path.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A parameter's distribution is unknown or has bad or missing parameters.
    BadDistribution {
        /// The path.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// `sweep.samples` or `sweep.seed` has a bad value.
    BadSetting {
        /// `sweep.samples` or `sweep.seed`.
        key: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The scenario without the sweep's overrides is not valid.
    Scenario(ScenarioError),
    /// A `--shard K/N` that is not two integers with `0 <= K < N`.
    BadShard {
        /// The spec as given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
    /// The sweep would exceed its budget (see [`crate::input`]); refused before it starts.
    Budget(crate::input::BudgetError),
    /// An input the sweep does not sweep is invalid, so every sample would fail the same way:
    /// refused before the first sample.
    Unswept(ScenarioError),
    /// Shards that do not make up one sweep: another sweep's part, a missing or repeated
    /// part, a damaged file.
    Merge {
        /// The shard folder or file at fault.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

impl fmt::Display for SweepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SweepError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            SweepError::Toml { path, source, at } => {
                let message = crate::scenario::error::toml_message(source, at.as_deref());
                match path {
                    Some(p) => write!(f, "{}{message}", p.display()),
                    None => write!(f, "{}", message.trim_start_matches(": ")),
                }
            }
            SweepError::NoParameters => write!(
                f,
                "no parameter to sweep: add a `[sweep]` table with entries like \
                 \"controller.k1\" = [100.0, 200.0]"
            ),
            SweepError::BadPath { path, reason } => {
                write!(f, "sweep key `{path}`: not a key path: {reason}")
            }
            SweepError::Duplicate { path } => {
                write!(f, "sweep key `{path}`: given twice")
            }
            SweepError::UnknownKey { path, message } => write!(
                f,
                "sweep key `{path}`: the scenario has no such key ({})",
                message.trim()
            ),
            SweepError::WrongType { path, reason } => {
                write!(f, "sweep key `{path}`: {}", reason.trim())
            }
            SweepError::BadValues { path, reason } => write!(f, "sweep key `{path}`: {reason}"),
            SweepError::BadDistribution { path, reason } => {
                write!(f, "sweep key `{path}`: bad distribution: {reason}")
            }
            SweepError::BadSetting { key, reason } => write!(f, "`{key}`: {reason}"),
            SweepError::Scenario(e) => write!(f, "{e}"),
            SweepError::Budget(e) => write!(f, "{e}"),
            SweepError::Unswept(e) => write!(
                f,
                "{e} (not a swept value: every sample would fail, so the sweep does not start)"
            ),
            SweepError::BadShard { spec, reason } => {
                write!(
                    f,
                    "--shard {:?}: {reason} (expected K/N with 0 <= K < N)",
                    crate::input::clip(spec, 40)
                )
            }
            SweepError::Merge { path, reason } => write!(f, "{}: {reason}", path.display()),
        }
    }
}

impl std::error::Error for SweepError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SweepError::Io { source, .. } => Some(source),
            SweepError::Toml { source, .. } => Some(source.as_ref()),
            SweepError::Scenario(e) | SweepError::Unswept(e) => Some(e),
            SweepError::Budget(e) => Some(e),
            _ => None,
        }
    }
}

impl From<ScenarioError> for SweepError {
    fn from(e: ScenarioError) -> Self {
        SweepError::Scenario(e)
    }
}

impl SweepError {
    /// The error of a value that cannot be put at `path`.
    pub(crate) fn at(path: &str, problem: PathProblem) -> SweepError {
        SweepError::WrongType {
            path: path.to_string(),
            reason: problem.to_string(),
        }
    }
}
