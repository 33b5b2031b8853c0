//! The `[sweep]` table: parameters (key paths with a list of values or a distribution), the
//! number of random draws and the seed, and the sample set they define.

use super::error::SweepError;
use super::path::{KeyPath, describe};
use super::random;
use crate::input::Budget;
use crate::scenario::{Scenario, ScenarioError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The values a parameter takes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Values {
    /// Every value of the list, in order (`"controller.k1" = [100.0, 200.0]`).
    List {
        /// The values.
        values: Vec<f64>,
        /// Whether all entries were TOML integers (they are then written back as integers,
        /// for integer keys).
        integer: bool,
    },
    /// Uniform on `[low, high)`:
    /// `{ distribution = "uniform", low = 10.0, high = 50.0 }`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound (`> low`).
        high: f64,
    },
    /// Normal: `{ distribution = "normal", mean = 1.0, std = 0.1 }`.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (`> 0`).
        std: f64,
    },
    /// Log-uniform on `[low, high)`, i.e. `ln x` uniform:
    /// `{ distribution = "log-uniform", low = 1.0, high = 1000.0 }`.
    LogUniform {
        /// Lower bound (`> 0`).
        low: f64,
        /// Upper bound (`> low`).
        high: f64,
    },
}

impl Values {
    /// Draw `draw` of this distribution in `stream` under `seed`; `None` for a list.
    fn draw(&self, seed: u64, draw: u64, stream: u64) -> Option<f64> {
        let u = || random::unit(seed, draw, stream, 0);
        match *self {
            Values::List { .. } => None,
            Values::Uniform { low, high } => Some(low + (high - low) * u()),
            Values::Normal { mean, std } => Some(mean + std * random::normal(seed, draw, stream)),
            Values::LogUniform { low, high } => {
                Some((low.ln() + (high.ln() - low.ln()) * u()).exp())
            }
        }
    }

    /// Checks the values as [`Sweep::from_toml`] reads them: a list is not empty and holds
    /// numbers of magnitude at most [`MAX_MAGNITUDE`](crate::input::MAX_MAGNITUDE); a
    /// distribution's parameters are in that range too, with `low < high`, a positive `std`
    /// and, for a log-uniform law, a positive `low`.
    ///
    /// # Errors
    /// [`SweepError::BadValues`] or [`SweepError::BadDistribution`] naming `path`.
    pub fn check(&self, path: &str) -> Result<(), SweepError> {
        use crate::input::MAX_MAGNITUDE;
        let in_range = |x: f64| x.is_finite() && x.abs() <= MAX_MAGNITUDE;
        let dist = |reason: &str| {
            Err(SweepError::BadDistribution {
                path: path.to_string(),
                reason: reason.to_string(),
            })
        };
        match *self {
            Values::List { ref values, .. } => {
                if values.is_empty() {
                    return Err(SweepError::BadValues {
                        path: path.to_string(),
                        reason: "the list of values is empty".into(),
                    });
                }
                if let Some(i) = values.iter().position(|&x| !in_range(x)) {
                    return Err(SweepError::BadValues {
                        path: path.to_string(),
                        reason: format!(
                            "entry {i} is {:?}, beyond the limit of {MAX_MAGNITUDE:e} in magnitude",
                            values[i]
                        ),
                    });
                }
                Ok(())
            }
            Values::Uniform { low, high } | Values::LogUniform { low, high }
                if !(in_range(low) && in_range(high)) =>
            {
                dist("`low` and `high` must be finite, at most 1e300 in magnitude")
            }
            Values::Uniform { low, high } | Values::LogUniform { low, high } if low >= high => {
                dist("`low` must be less than `high`")
            }
            Values::LogUniform { low, .. } if low <= 0.0 => dist("`low` must be positive"),
            Values::Normal { mean, std } if !(in_range(mean) && in_range(std)) => {
                dist("`mean` and `std` must be finite, at most 1e300 in magnitude")
            }
            Values::Normal { std, .. } if std <= 0.0 => dist("`std` must be positive"),
            _ => Ok(()),
        }
    }

    /// A value the parameter takes, to check that the scenario accepts it.
    fn representative(&self) -> f64 {
        match self {
            Values::List { values, .. } => values[0],
            Values::Uniform { low, .. } | Values::LogUniform { low, .. } => *low,
            Values::Normal { mean, .. } => *mean,
        }
    }
}

/// One swept key.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// Where in the scenario document.
    pub path: KeyPath,
    /// What it takes.
    pub values: Values,
}

/// A `--shard K/N`: the `K`-th (from 0) of `N` disjoint parts of a sweep's samples, the
/// samples `K, K + N, K + 2N, …` (interleaved, so that slow regions of a grid are shared out).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// `K`, from 0.
    pub index: usize,
    /// `N`.
    pub count: usize,
}

impl Shard {
    /// The whole sample set as one part.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` with `0 <= K < N`.
    ///
    /// # Errors
    /// [`SweepError::BadShard`] saying what is wrong.
    ///
    /// # Example
    /// ```
    /// use covariant_app::sweep::Shard;
    /// assert_eq!(Shard::parse("2/3").unwrap(), Shard { index: 2, count: 3 });
    /// assert!(Shard::parse("3/3").is_err());
    /// assert!(Shard::parse("1").is_err());
    /// ```
    pub fn parse(spec: &str) -> Result<Shard, SweepError> {
        let bad = |reason: &str| SweepError::BadShard {
            spec: spec.to_string(),
            reason: reason.to_string(),
        };
        let (k, n) = spec.split_once('/').ok_or_else(|| bad("no `/`"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| bad("K is not a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad("N is not a whole number"))?;
        if n == 0 {
            return Err(bad("N must be positive"));
        }
        if k >= n {
            return Err(bad("K must be less than N (shards count from 0)"));
        }
        if n > crate::input::MAX_SHARDS {
            return Err(bad("N is more than the limit of 100000 parts"));
        }
        Ok(Shard { index: k, count: n })
    }

    /// The indices of this part among `total` samples.
    ///
    /// # Example
    /// ```
    /// use covariant_app::sweep::Shard;
    /// assert_eq!(Shard { index: 1, count: 3 }.indices(8), vec![1, 4, 7]);
    /// ```
    pub fn indices(&self, total: usize) -> Vec<usize> {
        (self.index..total).step_by(self.count).collect()
    }
}

/// A sweep: a scenario document, its swept parameters, and the sample set.
///
/// The samples are the grid of all list values (the last list parameter varies fastest)
/// crossed with `draws` random draws of the distributions: sample `i` is grid point
/// `i / draws` and draw `i % draws`. A draw's values are a function of the seed, the draw
/// and the parameter's path only (common random numbers across grid points; see
/// [`random`](mod@super::random)). Parameters are in the order of their paths (sorted as
/// strings).
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The scenario's name.
    pub name: String,
    base: toml::Table,
    file: Option<PathBuf>,
    /// The swept keys.
    pub parameters: Vec<Parameter>,
    /// Random draws per grid point (`sweep.samples`, default 1).
    pub draws: usize,
    /// `sweep.seed` (default 0).
    pub seed: u64,
    len: usize,
    /// The limits each sample's run is checked against.
    budget: Budget,
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(x) if x.is_finite() => Some(*x),
        _ => None,
    }
}

/// The entries of `[sweep]` as `(path, value)`, nested tables flattened (so both
/// `"controller.k1" = [..]` and `controller.k1 = [..]` name `controller.k1`).
fn leaves(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        if prefix.is_empty() && (k == "samples" || k == "seed") {
            continue;
        }
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) if !t.contains_key("distribution") => leaves(&path, t, out),
            _ => out.push((path, v.clone())),
        }
    }
}

fn values_of(path: &str, v: &toml::Value) -> Result<Values, SweepError> {
    let bad = |reason: String| SweepError::BadValues {
        path: path.to_string(),
        reason,
    };
    match v {
        toml::Value::Array(a) => {
            if a.is_empty() {
                return Err(bad("the list of values is empty".into()));
            }
            let values = a
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    number(x).ok_or_else(|| {
                        bad(format!(
                            "entry {i} is {}, not a finite number",
                            match x {
                                toml::Value::Float(_) => "not finite",
                                other => describe(other),
                            }
                        ))
                    })
                })
                .collect::<Result<Vec<f64>, _>>()?;
            let integer = a.iter().all(|x| matches!(x, toml::Value::Integer(_)));
            let v = Values::List { values, integer };
            v.check(path)?;
            Ok(v)
        }
        toml::Value::Table(t) => {
            let v = distribution(path, t)?;
            v.check(path)?;
            Ok(v)
        }
        other => Err(bad(format!(
            "{} is neither a list of values nor a distribution table",
            describe(other)
        ))),
    }
}

fn distribution(path: &str, t: &toml::Table) -> Result<Values, SweepError> {
    let bad = |reason: String| SweepError::BadDistribution {
        path: path.to_string(),
        reason,
    };
    let name = t
        .get("distribution")
        .and_then(toml::Value::as_str)
        .ok_or_else(|| bad("`distribution` must be a string".into()))?;
    let (a, b) = match name {
        "uniform" | "log-uniform" => ("low", "high"),
        "normal" => ("mean", "std"),
        other => {
            return Err(bad(format!(
                "unknown distribution `{other}` (use \"uniform\", \"normal\" or \"log-uniform\")"
            )));
        }
    };
    if let Some(k) = t
        .keys()
        .find(|k| ![a, b, "distribution"].contains(&k.as_str()))
    {
        return Err(bad(format!(
            "unknown field `{k}` (a {name} distribution has `{a}` and `{b}`)"
        )));
    }
    let field = |k: &str| {
        t.get(k)
            .ok_or_else(|| bad(format!("missing field `{k}`")))
            .and_then(|v| number(v).ok_or_else(|| bad(format!("`{k}` must be a finite number"))))
    };
    let (x, y) = (field(a)?, field(b)?);
    // the ranges are checked by `Values::check`
    Ok(match name {
        "normal" => Values::Normal { mean: x, std: y },
        "log-uniform" => Values::LogUniform { low: x, high: y },
        _ => Values::Uniform { low: x, high: y },
    })
}

fn toml_number(v: f64, integer: bool) -> toml::Value {
    if integer {
        toml::Value::Integer(v as i64)
    } else {
        toml::Value::Float(v)
    }
}

impl Sweep {
    /// Reads a sweep file: a scenario with a `[sweep]` table. A relative URDF path is resolved
    /// against the file's folder.
    ///
    /// # Errors
    /// As [`Sweep::from_toml`], and [`SweepError::Io`].
    pub fn from_file(path: &Path) -> Result<Sweep, SweepError> {
        Sweep::from_file_with(path, Budget::DEFAULT)
    }

    /// [`Sweep::from_file`] with the given budget (see [`Sweep::from_toml_with`]). The file is
    /// read only if it is a regular file of at most
    /// [`MAX_INPUT_BYTES`](crate::input::MAX_INPUT_BYTES).
    ///
    /// # Errors
    /// As [`Sweep::from_toml_with`], and [`SweepError::Io`].
    pub fn from_file_with(path: &Path, budget: Budget) -> Result<Sweep, SweepError> {
        let text =
            crate::input::read_input(path, crate::input::MAX_INPUT_BYTES).map_err(|source| {
                SweepError::Io {
                    path: path.into(),
                    source,
                }
            })?;
        Sweep::from_toml_with(&text, Some(path), budget)
    }

    /// Parses a sweep from the text of a scenario file with a `[sweep]` table; `file`, if
    /// given, is where the text came from (for messages and relative URDF paths). Every
    /// parameter is checked against the scenario: each list value, and one value of each
    /// distribution, is put in the document and parsed.
    ///
    /// # Errors
    /// A typed [`SweepError`] naming the key at fault: not a key path, unknown to the
    /// scenario, holding something other than a number, values that are not numbers, a bad
    /// distribution, a bad `samples` or `seed`; or the scenario's own error.
    ///
    /// # Example
    /// ```
    /// use covariant_app::sweep::{Sweep, SweepError};
    /// let scenario = covariant_app::scenario::PAPER_SCENARIOS[0].1;
    /// let text = format!("{scenario}\n[sweep]\n\"controller.k1\" = [100.0, 200.0]\n\"controller.k\" = [20, 30, 40]\n");
    /// let sweep = Sweep::from_toml(&text, None).unwrap();
    /// assert_eq!(sweep.len(), 6);
    /// // parameters sorted by path (k, then k1); the last one varies fastest
    /// assert_eq!(sweep.values(3), vec![30.0, 200.0]);
    /// let bad = format!("{scenario}\n[sweep]\n\"controller.k2\" = [1.0]\n");
    /// assert!(matches!(Sweep::from_toml(&bad, None), Err(SweepError::UnknownKey { .. })));
    /// ```
    pub fn from_toml(text: &str, file: Option<&Path>) -> Result<Sweep, SweepError> {
        Sweep::from_toml_with(text, file, Budget::DEFAULT)
    }

    /// [`Sweep::from_toml`] with the given budget: a sweep of more samples than
    /// `budget.samples` is refused with an estimate ([`SweepError::Budget`]), and each
    /// sample's run is checked against `budget` before it starts.
    ///
    /// # Errors
    /// As [`Sweep::from_toml`], and [`SweepError::Budget`].
    pub fn from_toml_with(
        text: &str,
        file: Option<&Path>,
        budget: Budget,
    ) -> Result<Sweep, SweepError> {
        let mut doc: toml::Table = toml::from_str(text).map_err(|source| SweepError::Toml {
            path: file.map(Path::to_path_buf),
            at: crate::scenario::error::toml_position(text, &source),
            source: Box::new(source),
        })?;
        let table = match doc.remove("sweep") {
            Some(toml::Value::Table(t)) => t,
            Some(other) => {
                return Err(SweepError::BadValues {
                    path: "sweep".into(),
                    reason: format!("`sweep` must be a table, not {}", describe(&other)),
                });
            }
            None => return Err(SweepError::NoParameters),
        };
        let setting = |key: &'static str, default: i64| -> Result<i64, SweepError> {
            match table.get(key.trim_start_matches("sweep.")) {
                None => Ok(default),
                Some(toml::Value::Integer(i)) => Ok(*i),
                Some(other) => Err(SweepError::BadSetting {
                    key,
                    reason: format!("must be an integer, not {}", describe(other)),
                }),
            }
        };
        let seed = setting("sweep.seed", 0)?;
        let seed = u64::try_from(seed).map_err(|_| SweepError::BadSetting {
            key: "sweep.seed",
            reason: format!("must be a whole number from 0, got {seed}"),
        })?;
        let draws_given = table.contains_key("samples");
        let draws = setting("sweep.samples", 1)?;
        if draws < 1 {
            return Err(SweepError::BadSetting {
                key: "sweep.samples",
                reason: format!("must be at least 1, got {draws}"),
            });
        }
        let draws = usize::try_from(draws).map_err(|_| SweepError::BadSetting {
            key: "sweep.samples",
            reason: "too large".into(),
        })?;
        let mut entries = Vec::new();
        leaves("", &table, &mut entries);
        let mut parameters = Vec::new();
        for (path, v) in &entries {
            parameters.push(Parameter {
                path: KeyPath::parse(path)?,
                values: values_of(path, v)?,
            });
        }
        if parameters.is_empty() {
            return Err(SweepError::NoParameters);
        }
        parameters.sort_by(|a, b| a.path.as_str().cmp(b.path.as_str()));
        for w in parameters.windows(2) {
            if w[0].path == w[1].path {
                return Err(SweepError::Duplicate {
                    path: w[0].path.to_string(),
                });
            }
        }
        let random = parameters
            .iter()
            .any(|p| !matches!(p.values, Values::List { .. }));
        if draws_given && !random && draws > 1 {
            return Err(SweepError::BadSetting {
                key: "sweep.samples",
                reason: "no parameter is a distribution, so every draw would repeat the same \
                         runs: remove `samples` or give a distribution"
                    .into(),
            });
        }
        let base = Scenario::from_document(doc.clone(), file)?;
        let mut len = draws;
        for p in &parameters {
            if let Values::List { values, .. } = &p.values {
                len = len
                    .checked_mul(values.len())
                    .ok_or_else(|| SweepError::BadSetting {
                        key: "sweep.samples",
                        reason: "the sample set has more than usize::MAX samples".into(),
                    })?;
            }
        }
        // a row is its index, its values, its outcome and its numbers and error text
        let row_bytes = 120.0 + 24.0 * parameters.len() as f64;
        budget
            .check_samples("sweep samples", len as f64, row_bytes)
            .map_err(SweepError::Budget)?;
        let sweep = Sweep {
            name: base.name,
            base: doc,
            file: file.map(Path::to_path_buf),
            parameters,
            draws,
            seed,
            len,
            budget,
        };
        sweep.check_parameters()?;
        Ok(sweep)
    }

    /// Puts each list value, and one value of each distribution, in the document alone and
    /// parses the scenario, so that a key the scenario does not know or a value of a type it
    /// does not take is reported before anything runs.
    fn check_parameters(&self) -> Result<(), SweepError> {
        for p in &self.parameters {
            let path = p.path.as_str();
            let (candidates, integer) = match &p.values {
                Values::List { values, integer } => (values.clone(), *integer),
                other => (vec![other.representative()], false),
            };
            let existed = p.path.exists(&self.base);
            for v in candidates {
                let mut doc = self.base.clone();
                p.path
                    .set(&mut doc, toml_number(v, integer))
                    .map_err(|e| SweepError::at(path, e))?;
                match Scenario::from_document(doc, self.file.as_deref()) {
                    Ok(_) => {}
                    Err(ScenarioError::Parse { source, .. }) => {
                        let message = source.to_string();
                        return Err(if !existed && message.contains("unknown field") {
                            SweepError::UnknownKey {
                                path: path.into(),
                                message,
                            }
                        } else {
                            SweepError::WrongType {
                                path: path.into(),
                                reason: format!(
                                    "the scenario refuses the value {v} there: {message}"
                                ),
                            }
                        });
                    }
                    Err(other) => return Err(SweepError::Scenario(other)),
                }
            }
        }
        Ok(())
    }

    /// The sweep a [`Header`](super::Header) describes, rebuilt from the header alone (the
    /// scenario document, the parameters, the draws and the seed), so that the rows of a shard
    /// can be checked against the values their indices stand for. Its size must be the
    /// header's, and at most `budget.samples`.
    ///
    /// # Errors
    /// [`SweepError::Merge`]-style reasons as [`SweepError::BadValues`],
    /// [`SweepError::BadPath`], [`SweepError::Toml`] or [`SweepError::BadSetting`] for a header
    /// that no sweep file makes; [`SweepError::Budget`] beyond the budget.
    pub fn from_header(header: &super::Header, budget: Budget) -> Result<Sweep, SweepError> {
        let base: toml::Table =
            toml::from_str(&header.scenario).map_err(|source| SweepError::Toml {
                path: None,
                at: crate::scenario::error::toml_position(&header.scenario, &source),
                source: Box::new(source),
            })?;
        if header.draws == 0 {
            return Err(SweepError::BadSetting {
                key: "sweep.samples",
                reason: "the header has 0 draws per grid point".into(),
            });
        }
        let mut parameters = Vec::with_capacity(header.parameters.len());
        let mut len = header.draws;
        for p in &header.parameters {
            let path = KeyPath::parse(&p.path)?;
            p.values.check(&p.path)?;
            if let Values::List { values, .. } = &p.values {
                len = len
                    .checked_mul(values.len())
                    .ok_or_else(|| SweepError::BadSetting {
                        key: "sweep.samples",
                        reason: "the header's sample set has more than usize::MAX samples".into(),
                    })?;
            }
            parameters.push(Parameter {
                path,
                values: p.values.clone(),
            });
        }
        if parameters.is_empty() {
            return Err(SweepError::NoParameters);
        }
        if !parameters
            .windows(2)
            .all(|w| w[0].path.as_str() < w[1].path.as_str())
        {
            return Err(SweepError::BadSetting {
                key: "sweep.samples",
                reason: "the header's parameters are not in the order of their paths, once each"
                    .into(),
            });
        }
        if len != header.samples {
            return Err(SweepError::BadSetting {
                key: "sweep.samples",
                reason: format!(
                    "the header says {} samples, its parameters and draws make {len}",
                    header.samples
                ),
            });
        }
        budget
            .check_samples("sweep samples", len as f64, 120.0)
            .map_err(SweepError::Budget)?;
        Ok(Sweep {
            name: header.name.clone(),
            base,
            file: None,
            parameters,
            draws: header.draws,
            seed: header.seed,
            len,
            budget,
        })
    }

    /// The limits each sample's run is checked against.
    pub fn budget(&self) -> Budget {
        self.budget
    }

    /// Checks what the sweep does not sweep, before its first sample: the scenario of sample 0
    /// is checked as a run checks it before starting
    /// ([`check`](crate::scenario::validate::check): fields, size, robot, controller, start),
    /// and an error that no swept key can change ([`depends_on`](crate::scenario::validate::depends_on))
    /// refuses the sweep, since every sample would fail the same way. An error that a swept key
    /// may cause is left to the samples: each one it breaks is a failed row with its reason.
    ///
    /// # Errors
    /// [`SweepError::Unswept`] with the scenario's error.
    pub fn check_unswept(&self) -> Result<(), SweepError> {
        use crate::scenario::validate::{check, depends_on};
        let error = match self.scenario(0) {
            Ok(s) => match check(&s, self.budget) {
                Ok(()) => return Ok(()),
                Err(e) => e,
            },
            Err(e) => e,
        };
        let swept = |dep: &str| {
            self.parameters.iter().any(|p| {
                let key = p.path.as_str().split('[').next().unwrap_or_default();
                key.starts_with(dep) || dep.starts_with(key)
            })
        };
        if depends_on(&error).iter().any(|d| swept(d)) {
            Ok(())
        } else {
            Err(SweepError::Unswept(error))
        }
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no samples (never: a sweep has at least one parameter and one draw).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The scenario document without the `[sweep]` table, as TOML text.
    pub fn base_toml(&self) -> String {
        toml::to_string(&self.base).unwrap_or_default()
    }

    /// The values of sample `index` (`< len()`), one per parameter in order.
    pub fn values(&self, index: usize) -> Vec<f64> {
        let draw = (index % self.draws) as u64;
        let mut grid = index / self.draws;
        let mut out = vec![0.0; self.parameters.len()];
        for (j, p) in self.parameters.iter().enumerate().rev() {
            if let Values::List { values, .. } = &p.values {
                out[j] = values[grid % values.len()];
                grid /= values.len();
            }
        }
        for (j, p) in self.parameters.iter().enumerate() {
            if let Some(x) = p
                .values
                .draw(self.seed, draw, random::stream(p.path.as_str()))
            {
                out[j] = x;
            }
        }
        out
    }

    /// The scenario of sample `index`: the document with the sample's values put at the
    /// parameters' paths, parsed as [`Scenario::from_document`] does.
    ///
    /// # Errors
    /// The scenario's parse error (the paths and types were checked when the sweep was read,
    /// so this does not happen for a sweep from [`Sweep::from_toml`]).
    pub fn scenario(&self, index: usize) -> Result<Scenario, ScenarioError> {
        let mut doc = self.base.clone();
        for (p, v) in self.parameters.iter().zip(self.values(index)) {
            let integer = matches!(p.values, Values::List { integer: true, .. });
            p.path
                .set(&mut doc, toml_number(v, integer))
                .map_err(|e| ScenarioError::Invalid {
                    field: p.path.to_string(),
                    reason: e.to_string(),
                })?;
        }
        Scenario::from_document(doc, self.file.as_deref())
    }
}
