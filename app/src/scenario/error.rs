//! The errors of reading, building and running a scenario.

use crate::input::{BudgetError, clip};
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
    /// The name contains a character other than an ASCII letter, a digit, `-` or `_`.
    Character,
    /// The name is longer than [`MAX_NAME_CHARS`](crate::input::MAX_NAME_CHARS).
    TooLong,
    /// The name is one the run's own files are named after (`sweep`, `summary`, …).
    Reserved,
}

impl fmt::Display for NameProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            NameProblem::Empty => "it is empty",
            NameProblem::PathSeparator => "it contains a path separator",
            NameProblem::Dots => "it is `.` or `..`",
            NameProblem::Character => {
                "it holds a character other than a letter, a digit, `-` or `_`"
            }
            NameProblem::TooLong => "it is longer than 100 characters",
            NameProblem::Reserved => "the run's own files are named so",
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
        source: Box<toml::de::Error>,
        /// Where the error is in the text, when it points into it.
        at: Option<Box<TextPosition>>,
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
    /// The run would exceed its budget (see [`crate::input`]); refused before it starts.
    Budget(BudgetError),
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            ScenarioError::Parse { path, source, at } => {
                let message = toml_message(source, at.as_deref());
                match path {
                    Some(p) => write!(f, "{}{message}", p.display()),
                    None => write!(f, "{}", message.trim_start_matches(": ")),
                }
            }
            ScenarioError::Name { name, problem } => write!(
                f,
                "field `name`: {:?} is not a plain file stem ({problem}); output files are \
                 named after it, so use letters, digits, `-` and `_` (at most 100)",
                clip(name, 40)
            ),
            ScenarioError::Invalid { field, reason } => write!(f, "field `{field}`: {reason}"),
            ScenarioError::Rejected { field, source } => write!(f, "field `{field}`: {source}"),
            ScenarioError::Run(e) => write!(f, "{e}"),
            ScenarioError::Budget(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ScenarioError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ScenarioError::Io { source, .. } => Some(source),
            ScenarioError::Parse { source, .. } => Some(source.as_ref()),
            ScenarioError::Rejected { source, .. } => Some(source.as_ref()),
            ScenarioError::Run(e) => Some(e),
            ScenarioError::Budget(e) => Some(e),
            ScenarioError::Name { .. } | ScenarioError::Invalid { .. } => None,
        }
    }
}

impl From<ControlError> for ScenarioError {
    fn from(e: ControlError) -> Self {
        ScenarioError::Run(e)
    }
}

impl From<BudgetError> for ScenarioError {
    fn from(e: BudgetError) -> Self {
        ScenarioError::Budget(e)
    }
}

/// Where toml's error points in the text: the line and column (from 1) and an excerpt of the
/// line around that column (at most 60 characters, control characters escaped).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TextPosition {
    /// The line, from 1.
    pub line: usize,
    /// The column (in bytes), from 1.
    pub column: usize,
    /// The line around the column.
    pub excerpt: String,
}

/// Where toml's error `e` points in `text`, if it points.
pub fn toml_position(text: &str, e: &toml::de::Error) -> Option<Box<TextPosition>> {
    let span = e.span()?;
    let start = span.start.min(text.len());
    let before = text.get(..start)?;
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = start - line_start + 1;
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    // at most 40 bytes before the column and 40 after, on character boundaries
    let mut a = start.saturating_sub(40).max(line_start);
    while !text.is_char_boundary(a) {
        a += 1;
    }
    let mut b = (start + 40).min(line_end);
    while !text.is_char_boundary(b) {
        b -= 1;
    }
    let mut excerpt = clip(text[a..b].trim(), 60);
    if a > line_start {
        excerpt.insert(0, '…');
    }
    if b < line_end && !excerpt.ends_with('…') {
        excerpt.push('…');
    }
    Some(Box::new(TextPosition {
        line,
        column,
        excerpt,
    }))
}

/// toml's error as one short line: `:LINE:COL: message (at `excerpt`)` (`: message` without a
/// position), without toml's quotation of the whole offending line, which may be megabytes
/// long; the message itself is clipped to 160 characters.
pub fn toml_message(e: &toml::de::Error, at: Option<&TextPosition>) -> String {
    let message = clip(&crate::input::one_line(e.message()), 160);
    match at {
        Some(p) => format!(":{}:{}: {message} (at `{}`)", p.line, p.column, p.excerpt),
        None => format!(": {message}"),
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
