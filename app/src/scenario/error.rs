//! The errors of reading, building and running a scenario.

use covariant_control::ControlError;
use std::fmt;
use std::path::PathBuf;

/// What is wrong with a run's name (see [`check_name`](super::check_name)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NameProblem {
    /// The name is empty.
    Empty,
    /// The name contains `/` or `\`.
    PathSeparator,
    /// The name is `.` or `..`.
    Dots,
    /// The name contains a NUL character.
    Nul,
}

impl fmt::Display for NameProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            NameProblem::Empty => "it is empty",
            NameProblem::PathSeparator => "it contains a path separator",
            NameProblem::Dots => "it is `.` or `..`",
            NameProblem::Nul => "it contains a NUL character",
        })
    }
}

/// A scenario that cannot be read or run, naming the field at fault and keeping the error that
/// caused it ([`std::error::Error::source`]).
#[derive(Debug)]
pub enum ScenarioError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed or a field has the wrong type or name (toml's message names it).
    Parse {
        /// The file, if the text came from one.
        path: Option<PathBuf>,
        /// toml's error.
        source: toml::de::Error,
    },
    /// The run's name is not a plain file stem (output files are named after it).
    Name {
        /// The name.
        name: String,
        /// What is wrong with it.
        problem: NameProblem,
    },
    /// A field has an inconsistent or invalid value.
    Invalid {
        /// The field, e.g. `controller.k1`.
        field: String,
        /// Why.
        reason: String,
    },
    /// The library refused a field's value (a gain, a surface, a URDF file).
    Rejected {
        /// The field, e.g. `controller.k1`.
        field: String,
        /// The library's error.
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// The run itself failed (an invalid setup, a singular constraint, a failed integration).
    Run(ControlError),
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            ScenarioError::Parse { path, source } => {
                let message = source.to_string();
                match path {
                    Some(p) => write!(f, "{}: {}", p.display(), message.trim()),
                    None => write!(f, "{}", message.trim()),
                }
            }
            ScenarioError::Name { name, problem } => write!(
                f,
                "field `name`: {name:?} is not a plain file stem ({problem}); output files are \
                 named after it, so use letters, digits, `-` and `_`"
            ),
            ScenarioError::Invalid { field, reason } => write!(f, "field `{field}`: {reason}"),
            ScenarioError::Rejected { field, source } => write!(f, "field `{field}`: {source}"),
            ScenarioError::Run(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ScenarioError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ScenarioError::Io { source, .. } => Some(source),
            ScenarioError::Parse { source, .. } => Some(source),
            ScenarioError::Rejected { source, .. } => Some(source.as_ref()),
            ScenarioError::Run(e) => Some(e),
            ScenarioError::Name { .. } | ScenarioError::Invalid { .. } => None,
        }
    }
}

impl From<ControlError> for ScenarioError {
    fn from(e: ControlError) -> Self {
        ScenarioError::Run(e)
    }
}

/// [`ScenarioError::Invalid`].
pub(crate) fn invalid(field: &str, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

/// [`ScenarioError::Rejected`].
pub(crate) fn rejected(
    field: &str,
    source: impl std::error::Error + Send + Sync + 'static,
) -> ScenarioError {
    ScenarioError::Rejected {
        field: field.into(),
        source: Box::new(source),
    }
}
