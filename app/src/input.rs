//! Reading input, and the limits on what input may ask for.
//!
//! Input files (scenario, sweep, URDF and shard files) are read only if they are regular files
//! (not a device such as `/dev/zero`, a FIFO or a folder) of at most [`MAX_INPUT_BYTES`]
//! ([`MAX_SHARD_BYTES`] for a shard file), by [`read_input`].
//!
//! Every size that comes from input is checked against a limit before anything is allocated
//! for it. The limits that a real study may need to raise are a [`Budget`] (the command line's
//! `--max-samples` and `--max-steps`); the others are constants:
//!
//! | what | limit |
//! |---|---|
//! | stored samples of one run (`horizon / sample_dt + 1`), samples of a sweep, cells of a basin map (`grid²`) | [`Budget::samples`], default 10⁶ (`--max-samples`) |
//! | steps of a fixed-step integrator (`horizon / step`), control periods of a real loop (`horizon · rate`) | [`Budget::steps`], default 10⁸ (`--max-steps`) |
//! | a real loop's delay | at most the horizon (`delay / rate <= horizon`) |
//! | shards of a sweep (`N` of `--shard K/N`) | [`MAX_SHARDS`] |
//! | a run's name | [`MAX_NAME_CHARS`] characters: letters, digits, `-` and `_` |
//! | a swept value, or a distribution's parameter | magnitude at most [`MAX_MAGNITUDE`] |
//! | the equilibrium analysis's grid (`analysis.grid`) | [`MAX_ANALYSIS_GRID`] per angle |
//!
//! A run beyond its budget is refused before it starts, with an estimate of what it would have
//! stored ([`BudgetError`]).

use std::fmt;
use std::io::Read;
use std::path::Path;

/// The largest scenario, sweep or URDF file read, in bytes (16 MiB).
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// The largest `shard.json` read by `covariant sweep merge`, in bytes (1 GiB: about five
/// million rows).
pub const MAX_SHARD_BYTES: u64 = 1 << 30;

/// The most parts a sweep may be split into (`N` of `--shard K/N`).
pub const MAX_SHARDS: usize = 100_000;

/// The longest run name, in characters.
pub const MAX_NAME_CHARS: usize = 100;

/// The largest magnitude of a swept value or of a distribution's parameter: beyond it, the
/// span of a sweep's values (and of its figure's axis) would not be a finite number.
pub const MAX_MAGNITUDE: f64 = 1e300;

/// The largest grid per angle of the equilibrium analysis (`analysis.grid`).
pub const MAX_ANALYSIS_GRID: usize = 1000;

/// Limits on the work of one command that a study may need to raise (`--max-samples`,
/// `--max-steps`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget {
    /// The most samples stored: of one run's trajectory (`horizon / sample_dt + 1`), of a
    /// sweep (its rows), of a basin map (`grid²` cells).
    pub samples: u64,
    /// The most steps of one run: a fixed-step integrator's `horizon / step`, a real loop's
    /// control periods `horizon · rate`.
    pub steps: u64,
}

impl Budget {
    /// The default budget: 10⁶ samples, 10⁸ steps.
    pub const DEFAULT: Budget = Budget {
        samples: 1_000_000,
        steps: 100_000_000,
    };

    /// Checks that `needed` samples fit the budget; `what` says what they are (e.g. "store …
    /// trajectory samples"), `bytes_each` is an estimate of the memory of one.
    ///
    /// # Errors
    /// [`BudgetError`] with the estimate.
    ///
    /// # Example
    /// ```
    /// use covariant_app::input::Budget;
    /// let e = Budget::DEFAULT.check_samples("trajectory samples", 1.2e12, 80.0).unwrap_err();
    /// assert_eq!(e.to_string(), "this run would store 1.2e12 trajectory samples, about 96 TB; \
    ///     the limit is 1e6 (raise it with --max-samples)");
    /// assert!(Budget::DEFAULT.check_samples("samples", 1000.0, 80.0).is_ok());
    /// ```
    pub fn check_samples(
        self,
        what: &str,
        needed: f64,
        bytes_each: f64,
    ) -> Result<(), BudgetError> {
        if needed.is_finite() && needed <= self.samples as f64 {
            return Ok(());
        }
        Err(BudgetError {
            what: format!("store {} {what}", count(needed)),
            bytes: Some(needed * bytes_each),
            limit: self.samples,
            flag: "--max-samples",
        })
    }

    /// Checks that `needed` steps fit the budget; `what` says what they are.
    ///
    /// # Errors
    /// [`BudgetError`].
    pub fn check_steps(self, what: &str, needed: f64) -> Result<(), BudgetError> {
        if needed.is_finite() && needed <= self.steps as f64 {
            return Ok(());
        }
        Err(BudgetError {
            what: format!("take {} {what}", count(needed)),
            bytes: None,
            limit: self.steps,
            flag: "--max-steps",
        })
    }
}

impl Default for Budget {
    fn default() -> Self {
        Budget::DEFAULT
    }
}

/// A run refused up front because it would exceed its [`Budget`].
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetError {
    /// What the run would do, e.g. `store 1.2e12 trajectory samples`.
    pub what: String,
    /// The estimated memory, in bytes, when it stores samples.
    pub bytes: Option<f64>,
    /// The limit.
    pub limit: u64,
    /// The option that raises it.
    pub flag: &'static str,
}

impl fmt::Display for BudgetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "this run would {}", self.what)?;
        if let Some(b) = self.bytes {
            write!(f, ", about {}", bytes(b))?;
        }
        write!(
            f,
            "; the limit is {} (raise it with {})",
            count(self.limit as f64),
            self.flag
        )
    }
}

impl std::error::Error for BudgetError {}

/// A count for messages: exact below 10⁴, else in scientific notation with two digits
/// (`1.2e12`, `1e6`); `∞` for a count that is not finite.
///
/// # Example
/// ```
/// assert_eq!(covariant_app::input::count(1001.0), "1001");
/// assert_eq!(covariant_app::input::count(1.23e12), "1.2e12");
/// assert_eq!(covariant_app::input::count(1e6), "1e6");
/// ```
pub fn count(n: f64) -> String {
    if !n.is_finite() {
        return "∞".into();
    }
    if n.abs() < 1e4 {
        return format!("{}", n.round());
    }
    let s = format!("{n:.1e}");
    s.replace(".0e", "e")
}

/// A number of bytes for messages, in decimal units: `96 TB`, `1.5 GB`, `800 B`.
///
/// # Example
/// ```
/// assert_eq!(covariant_app::input::bytes(9.6e13), "96 TB");
/// assert_eq!(covariant_app::input::bytes(1.5e9), "1.5 GB");
/// ```
pub fn bytes(b: f64) -> String {
    if !b.is_finite() {
        return "more bytes than a number can say".into();
    }
    if b >= 1e27 {
        return format!("{} B", count(b));
    }
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB", "ZB", "YB"];
    let mut x = b;
    let mut u = 0;
    while x >= 1000.0 && u + 1 < units.len() {
        x /= 1000.0;
        u += 1;
    }
    if x >= 10.0 || u == 0 {
        format!("{x:.0} {}", units[u])
    } else {
        format!("{x:.1} {}", units[u])
    }
}

/// Reads an input file as UTF-8 text: only a regular file (a device such as `/dev/zero`, a
/// FIFO or a folder is refused before it is opened), of at most `limit` bytes.
///
/// # Errors
/// The I/O error; [`std::io::ErrorKind::InvalidInput`] for a file that is not regular or is
/// larger than `limit` (checked on its size and again while reading, for a file that grows).
///
/// # Example
/// ```
/// use covariant_app::input::{MAX_INPUT_BYTES, read_input};
/// let e = read_input(std::path::Path::new("/dev/zero"), MAX_INPUT_BYTES).unwrap_err();
/// assert!(e.to_string().contains("not a regular file"));
/// ```
pub fn read_input(path: &Path, limit: u64) -> std::io::Result<String> {
    let refuse = |reason: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, reason);
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(refuse(
            "not a regular file (input is read from regular files only)".into(),
        ));
    }
    let too_big = || {
        refuse(format!(
            "larger than the limit of {} for this kind of input file",
            bytes(limit as f64)
        ))
    };
    if meta.len() > limit {
        return Err(too_big());
    }
    let file = std::fs::File::open(path)?;
    if !file.metadata()?.is_file() {
        return Err(refuse("not a regular file".into()));
    }
    let mut text = String::new();
    file.take(limit.saturating_add(1))
        .read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(too_big());
    }
    Ok(text)
}

/// Reads a URDF file with [`read_input`] (at most [`MAX_INPUT_BYTES`]) and imports it.
///
/// # Errors
/// A [`MechanicsError::Urdf`](covariant_mechanics::MechanicsError::Urdf) naming the file, for a
/// file that cannot be read or is not a regular file of at most the limit, and the errors of
/// [`UrdfModel::from_urdf_str`](covariant_mechanics::urdf::UrdfModel::from_urdf_str).
pub fn read_urdf(
    path: &Path,
) -> Result<covariant_mechanics::urdf::UrdfModel, covariant_mechanics::MechanicsError> {
    use covariant_mechanics::MechanicsError;
    let xml = read_input(path, MAX_INPUT_BYTES)
        .map_err(|e| MechanicsError::Urdf(format!("cannot read `{}`: {e}", path.display())))?;
    covariant_mechanics::urdf::UrdfModel::from_urdf_str(&xml).map_err(|e| match e {
        MechanicsError::Urdf(msg) => MechanicsError::Urdf(format!("`{}`: {msg}", path.display())),
        other => other,
    })
}

/// Shortens text from input for a message: at most `max` characters (an ellipsis marks the
/// cut), with control characters (line breaks, terminal escapes) shown escaped, so that an
/// error stays one short line whatever the input held.
///
/// # Example
/// ```
/// use covariant_app::input::clip;
/// assert_eq!(clip("a\nb\u{1b}[31m", 40), "a\\nb\\u{1b}[31m");
/// assert_eq!(clip(&"x".repeat(300), 10), "xxxxxxxxx…");
/// ```
pub fn clip(text: &str, max: usize) -> String {
    let escaped: String = text
        .chars()
        .flat_map(|c| {
            let piece: Vec<char> = if c.is_control() {
                c.escape_default().collect()
            } else {
                vec![c]
            };
            piece
        })
        .take(max.saturating_add(1))
        .collect();
    if escaped.chars().count() <= max {
        return escaped;
    }
    let mut out: String = escaped.chars().take(max.saturating_sub(1)).collect();
    out.push('…');
    out
}

/// Joins the non-empty lines of a message into one line.
///
/// # Example
/// ```
/// assert_eq!(covariant_app::input::one_line("a\n  b\n\n c"), "a b c");
/// ```
pub fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}
