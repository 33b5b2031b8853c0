//! Key paths into a scenario document: `controller.k1`, `initial.q[1]`, `robot.masses[0]`.

use super::error::SweepError;
use std::fmt;

/// One step of a [`KeyPath`].
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Segment {
    /// A key of a table.
    Key(String),
    /// An element of an array (from 0).
    Index(usize),
}

/// A dotted path into a TOML document: keys separated by `.`, each optionally followed by
/// `[i]` to pick an element of an array, e.g. `initial.q[1]`. Keys are ASCII letters, digits,
/// `_` and `-` (so a path never names a file outside its folder when it names a figure).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct KeyPath {
    text: String,
    segments: Vec<Segment>,
}

/// Why a value cannot be put at a path of a document.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PathProblem {
    /// The prefix `at` holds something other than a table, so it has no keys.
    NotATable {
        /// The prefix.
        at: String,
        /// What it holds (`"an array"`, `"a string"`, …).
        found: &'static str,
    },
    /// The prefix `at` holds something other than an array, so it has no elements.
    NotAnArray {
        /// The prefix.
        at: String,
        /// What it holds.
        found: &'static str,
    },
    /// The array at `at` has no element `index`.
    IndexOutOfRange {
        /// The prefix naming the array.
        at: String,
        /// The index asked for.
        index: usize,
        /// The array's length.
        len: usize,
    },
    /// The path holds a value that is not a number (a sweep replaces numbers only).
    NotANumber {
        /// What it holds.
        found: &'static str,
    },
}

impl fmt::Display for PathProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PathProblem::NotATable { at, found } => {
                write!(f, "`{at}` holds {found}, not a table")
            }
            PathProblem::NotAnArray { at, found } => {
                write!(f, "`{at}` holds {found}, not an array")
            }
            PathProblem::IndexOutOfRange { at, index, len } => {
                write!(f, "`{at}` has {len} elements, so no element [{index}]")
            }
            PathProblem::NotANumber { found } => {
                write!(f, "it holds {found}, and a sweep replaces numbers only")
            }
        }
    }
}

/// `"a string"`, `"a table"`, …: what a TOML value is, for messages.
pub(crate) fn describe(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

fn valid_key(k: &str) -> bool {
    !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

impl KeyPath {
    /// Parses `a.b[2].c`.
    ///
    /// # Errors
    /// [`SweepError::BadPath`] for an empty key, a character other than ASCII letters, digits,
    /// `_` and `-` in a key, or a malformed index.
    ///
    /// # Example
    /// ```
    /// use covariant_app::sweep::{KeyPath, Segment};
    /// let p = KeyPath::parse("initial.q[1]").unwrap();
    /// assert_eq!(p.segments(), &[Segment::Key("initial".into()), Segment::Key("q".into()), Segment::Index(1)]);
    /// assert!(KeyPath::parse("initial..q").is_err());
    /// assert!(KeyPath::parse("../x").is_err());
    /// ```
    pub fn parse(text: &str) -> Result<KeyPath, SweepError> {
        let bad = |reason: String| SweepError::BadPath {
            path: crate::input::clip(text, 60),
            reason,
        };
        if text.len() > crate::input::MAX_NAME_CHARS {
            return Err(bad(format!(
                "longer than {} characters (its figure's file is named after it)",
                crate::input::MAX_NAME_CHARS
            )));
        }
        let mut segments = Vec::new();
        for part in text.split('.') {
            let (key, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if !valid_key(key) {
                return Err(bad(format!(
                    "`{}` is not a key (keys are ASCII letters, digits, `_` and `-`, \
                     separated by `.`)",
                    crate::input::clip(key, 40)
                )));
            }
            segments.push(Segment::Key(key.to_string()));
            while !rest.is_empty() {
                let close = rest
                    .find(']')
                    .filter(|_| rest.starts_with('['))
                    .ok_or_else(|| {
                        bad(format!(
                            "`{}` is not an index like `[0]`",
                            crate::input::clip(rest, 40)
                        ))
                    })?;
                let index = rest[1..close].parse::<usize>().map_err(|_| {
                    bad(format!(
                        "`{}` is not an index like `[0]`",
                        crate::input::clip(&rest[..=close], 40)
                    ))
                })?;
                segments.push(Segment::Index(index));
                rest = &rest[close + 1..];
            }
        }
        Ok(KeyPath {
            text: text.to_string(),
            segments,
        })
    }

    /// The path as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Its steps.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// A file-name stem naming the path: `initial.q[1]` → `initial.q-1`.
    ///
    /// # Example
    /// ```
    /// use covariant_app::sweep::KeyPath;
    /// assert_eq!(KeyPath::parse("initial.q[1]").unwrap().file_stem(), "initial.q-1");
    /// ```
    pub fn file_stem(&self) -> String {
        self.text.replace('[', "-").replace(']', "")
    }

    /// Whether the document already holds a value at this path.
    pub fn exists(&self, doc: &toml::Table) -> bool {
        let mut at: Option<&toml::Value> = None;
        for (i, seg) in self.segments.iter().enumerate() {
            let next = match (seg, at) {
                (Segment::Key(k), None) if i == 0 => doc.get(k),
                (Segment::Key(k), Some(toml::Value::Table(t))) => t.get(k),
                (Segment::Index(j), Some(toml::Value::Array(a))) => a.get(*j),
                _ => None,
            };
            match next {
                Some(v) => at = Some(v),
                None => return false,
            }
        }
        true
    }

    /// Puts the number `value` at this path of `doc`, replacing the number there or creating
    /// the key (and missing tables on the way; whether the scenario knows the key is for its
    /// parser to say). Array elements must exist.
    ///
    /// # Errors
    /// A [`PathProblem`]: a prefix that is not a table or not an array, an index past the end,
    /// or a value there that is not a number.
    ///
    /// # Example
    /// ```
    /// use covariant_app::sweep::KeyPath;
    /// let mut doc: toml::Table = toml::from_str("[initial]\nq = [0.0, 0.0]\nkind = 'x'").unwrap();
    /// KeyPath::parse("initial.q[1]").unwrap().set(&mut doc, toml::Value::Float(0.5)).unwrap();
    /// assert_eq!(doc["initial"]["q"][1].as_float(), Some(0.5));
    /// assert!(KeyPath::parse("initial.kind").unwrap().set(&mut doc, toml::Value::Float(1.0)).is_err());
    /// ```
    pub fn set(&self, doc: &mut toml::Table, value: toml::Value) -> Result<(), PathProblem> {
        let mut root = toml::Value::Table(std::mem::take(doc));
        let result = self.set_in(&mut root, value);
        if let toml::Value::Table(t) = root {
            *doc = t;
        }
        result
    }

    /// The path up to segment `n` (excluded), as written.
    fn prefix(&self, n: usize) -> String {
        let mut s = String::new();
        for seg in &self.segments[..n] {
            match seg {
                Segment::Key(k) if s.is_empty() => s.push_str(k),
                Segment::Key(k) => {
                    s.push('.');
                    s.push_str(k);
                }
                Segment::Index(j) => s.push_str(&format!("[{j}]")),
            }
        }
        s
    }

    /// [`KeyPath::set`] on the document as one value: walks to the parent of the last
    /// segment (creating missing tables), then replaces or inserts there.
    fn set_in(&self, root: &mut toml::Value, value: toml::Value) -> Result<(), PathProblem> {
        let Some((last, inner)) = self.segments.split_last() else {
            return Err(PathProblem::NotATable {
                at: String::new(),
                found: "an empty path",
            });
        };
        let mut at = root;
        for (n, seg) in inner.iter().enumerate() {
            let found = describe(at);
            at = match (seg, at) {
                (Segment::Key(k), toml::Value::Table(t)) => t
                    .entry(k.clone())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new())),
                (Segment::Index(j), toml::Value::Array(a)) => {
                    let len = a.len();
                    a.get_mut(*j).ok_or(PathProblem::IndexOutOfRange {
                        at: self.prefix(n),
                        index: *j,
                        len,
                    })?
                }
                (Segment::Key(_), _) => {
                    return Err(PathProblem::NotATable {
                        at: self.prefix(n),
                        found,
                    });
                }
                (Segment::Index(_), _) => {
                    return Err(PathProblem::NotAnArray {
                        at: self.prefix(n),
                        found,
                    });
                }
            };
        }
        let n = inner.len();
        let found = describe(at);
        match (last, at) {
            (Segment::Key(k), toml::Value::Table(t)) => {
                let v = put(t.get_mut(k.as_str()), value)?;
                t.insert(k.clone(), v);
                Ok(())
            }
            (Segment::Index(j), toml::Value::Array(a)) => {
                let len = a.len();
                let slot = a.get_mut(*j).ok_or(PathProblem::IndexOutOfRange {
                    at: self.prefix(n),
                    index: *j,
                    len,
                })?;
                *slot = put(Some(slot), value)?;
                Ok(())
            }
            (Segment::Key(_), _) => Err(PathProblem::NotATable {
                at: self.prefix(n),
                found,
            }),
            (Segment::Index(_), _) => Err(PathProblem::NotAnArray {
                at: self.prefix(n),
                found,
            }),
        }
    }
}

/// The value to store where `old` is: only a number (or nothing) may be replaced.
fn put(old: Option<&mut toml::Value>, value: toml::Value) -> Result<toml::Value, PathProblem> {
    match old {
        None | Some(toml::Value::Integer(_) | toml::Value::Float(_)) => Ok(value),
        Some(other) => Err(PathProblem::NotANumber {
            found: describe(other),
        }),
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}
