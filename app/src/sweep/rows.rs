//! Running a sweep's samples, and its files: `sweep.json`, `sweep.csv` and the figures of a
//! whole sweep, and the `shard.json` of one part, which [`merge`] joins.

use super::error::SweepError;
use super::progress::Progress;
use super::spec::{Shard, Sweep, Values};
use crate::input::{Budget, MAX_SHARD_BYTES, MAX_SHARDS};
use crate::scenario::{RunOptions, RunOutcome, run_with};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One sample's result: a row of `sweep.csv` and of `sweep.json`'s `rows`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// The sample's index in the sweep.
    pub index: usize,
    /// Its parameter values, in the order of [`Sweep::parameters`].
    pub values: Vec<f64>,
    /// How the run ended.
    pub outcome: RunOutcome,
    /// `|x − x_d|` at the horizon (`None` if the run failed or the error is not finite).
    pub final_error: Option<f64>,
    /// When `|x − x_d|` last entered the settling tolerance for good (`None` if never).
    pub settling_time: Option<f64>,
    /// The fraction of the horizon spent at an actuator limit, when the scenario has limits.
    pub saturated_fraction: Option<f64>,
    /// The error of a failed run, or why and when a diverged real loop was stopped.
    pub error: Option<String>,
}

fn finite(x: Option<f64>) -> Option<f64> {
    x.filter(|v| v.is_finite())
}

impl Sweep {
    /// Runs sample `index` through [`run_with`] with [`RunOptions::SUMMARY`] (the same runner
    /// as `covariant simulate`, without trajectory, figures or equilibrium analysis). A
    /// scenario that cannot be built or run is a `Failed` row with its error.
    ///
    /// # Example
    /// ```
    /// use covariant_app::scenario::RunOutcome;
    /// use covariant_app::sweep::Sweep;
    /// let scenario = covariant_app::scenario::PAPER_SCENARIOS[0].1;
    /// let text = format!("{scenario}\n[sweep]\n\"controller.k1\" = [200.0, -1.0]\n\"simulation.horizon\" = [4.0]\n");
    /// let sweep = Sweep::from_toml(&text, None).unwrap();
    /// assert_eq!(sweep.run_sample(0).outcome, RunOutcome::Converged);
    /// let failed = sweep.run_sample(1);
    /// assert_eq!(failed.outcome, RunOutcome::Failed);
    /// assert!(failed.error.unwrap().contains("k1"));
    /// ```
    pub fn run_sample(&self, index: usize) -> SweepRow {
        let values = self.values(index);
        let report = self.scenario(index).and_then(|s| {
            let options = RunOptions {
                budget: self.budget(),
                ..RunOptions::SUMMARY
            };
            run_with(&s, options).map(|r| (r, s.simulation.settle_tol))
        });
        match report {
            Ok((r, settle_tol)) => SweepRow {
                index,
                values,
                outcome: r.outcome(settle_tol),
                final_error: finite(r.final_error),
                settling_time: finite(r.settling_time),
                saturated_fraction: finite(r.saturated_fraction()),
                error: r.error.clone().or_else(|| r.diverged().map(str::to_string)),
            },
            Err(e) => SweepRow {
                index,
                values,
                outcome: RunOutcome::Failed,
                final_error: None,
                settling_time: None,
                saturated_fraction: None,
                error: Some(e.to_string()),
            },
        }
    }

    /// Runs the samples of `shard` in parallel on rayon's current pool (all cores, or the
    /// pool a caller installs), in index order whatever the number of threads; with
    /// `progress`, a progress line with the time left is drawn on stderr.
    pub fn run_shard(&self, shard: Shard, progress: bool) -> Vec<SweepRow> {
        use rayon::prelude::*;
        let indices = shard.indices(self.len());
        let counter = Progress::new(indices.len());
        std::thread::scope(|scope| {
            if progress {
                scope.spawn(|| counter.report());
            }
            let rows = indices
                .par_iter()
                .map(|&i| {
                    let row = self.run_sample(i);
                    counter.tick();
                    row
                })
                .collect();
            counter.finish();
            rows
        })
    }

    /// What identifies the sweep in its files (and makes shards of one sweep recognisable).
    pub fn header(&self) -> Header {
        Header {
            name: self.name.clone(),
            samples: self.len(),
            draws: self.draws,
            seed: self.seed,
            parameters: self
                .parameters
                .iter()
                .map(|p| ParameterInfo {
                    path: p.path.to_string(),
                    values: p.values.clone(),
                })
                .collect(),
            scenario: self.base_toml(),
        }
    }
}

/// A parameter as written in `sweep.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParameterInfo {
    /// Its key path.
    pub path: String,
    /// Its values or distribution.
    #[serde(flatten)]
    pub values: Values,
}

/// The head of `sweep.json` and `shard.json`: the sweep's name, size, seed, parameters and
/// scenario (without `[sweep]`, as TOML).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// The scenario's name.
    pub name: String,
    /// Number of samples.
    pub samples: usize,
    /// Random draws per grid point.
    pub draws: usize,
    /// The seed.
    pub seed: u64,
    /// The parameters, in column order.
    pub parameters: Vec<ParameterInfo>,
    /// The scenario document without `[sweep]`.
    pub scenario: String,
}

#[derive(Serialize)]
struct SweepFile<'a> {
    #[serde(flatten)]
    header: &'a Header,
    counts: serde_json::Map<String, serde_json::Value>,
    rows: &'a [SweepRow],
}

#[derive(Serialize, Deserialize)]
struct ShardFile {
    format: String,
    shard: usize,
    shards: usize,
    header: Header,
    rows: Vec<SweepRow>,
}

const SHARD_FORMAT: &str = "covariant sweep shard, version 1";

/// How many rows have each outcome, in the order of [`RunOutcome::ALL`].
///
/// # Example
/// ```
/// use covariant_app::scenario::RunOutcome;
/// use covariant_app::sweep::{SweepRow, counts};
/// let row = |outcome| SweepRow { index: 0, values: vec![], outcome, final_error: None,
///     settling_time: None, saturated_fraction: None, error: None };
/// assert_eq!(counts(&[row(RunOutcome::Failed), row(RunOutcome::Converged)]), [1, 0, 0, 0, 1]);
/// ```
pub fn counts(rows: &[SweepRow]) -> [usize; 5] {
    let mut c = [0; 5];
    for r in rows {
        c[RunOutcome::ALL
            .iter()
            .position(|&o| o == r.outcome)
            .unwrap_or(4)] += 1;
    }
    c
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.into(),
        source,
    }
}

fn json_text(value: &impl Serialize) -> String {
    let mut text = serde_json::to_string_pretty(value).unwrap_or_default();
    text.push('\n');
    text
}

/// A CSV field: quoted (with `"` doubled) when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The text of `sweep.csv`: `index`, one column per parameter, `outcome`, `final_error`,
/// `settling_time`, `saturated_fraction`, `error` (empty where there is nothing). Numbers are
/// written in Rust's shortest round-trip form.
pub fn csv(header: &Header, rows: &[SweepRow]) -> String {
    let mut out = String::from("index");
    for p in &header.parameters {
        out.push(',');
        out.push_str(&csv_field(&p.path));
    }
    out.push_str(",outcome,final_error,settling_time,saturated_fraction,error\n");
    let opt = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
    for r in rows {
        let _ = write!(out, "{}", r.index);
        for v in &r.values {
            let _ = write!(out, ",{v}");
        }
        let _ = writeln!(
            out,
            ",{},{},{},{},{}",
            r.outcome.name(),
            opt(r.final_error),
            opt(r.settling_time),
            opt(r.saturated_fraction),
            csv_field(r.error.as_deref().unwrap_or(""))
        );
    }
    out
}

/// The text of `sweep.json`: the [`Header`], the counts per outcome and the rows.
pub fn json(header: &Header, rows: &[SweepRow]) -> String {
    let counts = RunOutcome::ALL
        .iter()
        .zip(counts(rows))
        .map(|(o, c)| (o.name().to_string(), serde_json::json!(c)))
        .collect();
    json_text(&SweepFile {
        header,
        counts,
        rows,
    })
}

/// Writes `sweep.json`, `sweep.csv` and the figures ([`crate::report::write_sweep_figures`])
/// of a whole sweep into `dir` (created if missing); returns the files written. The bytes
/// depend on the header and the rows only.
///
/// # Errors
/// [`SweepError::Io`] for a file that cannot be written; a figure that cannot be drawn is
/// [`SweepError::Io`] with its path too.
pub fn write_sweep(
    dir: &Path,
    header: &Header,
    rows: &[SweepRow],
) -> Result<Vec<PathBuf>, SweepError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let json_path = dir.join("sweep.json");
    std::fs::write(&json_path, json(header, rows)).map_err(io(&json_path))?;
    let csv_path = dir.join("sweep.csv");
    std::fs::write(&csv_path, csv(header, rows)).map_err(io(&csv_path))?;
    let mut files = vec![json_path, csv_path];
    let figures =
        crate::report::write_sweep_figures(header, rows, dir).map_err(|e| SweepError::Io {
            path: dir.into(),
            source: std::io::Error::other(format!("sweep figures: {e}")),
        })?;
    files.extend(figures);
    Ok(files)
}

/// The folder of part `shard` under `out`: `out/shard-K`.
pub fn shard_dir(out: &Path, shard: Shard) -> PathBuf {
    out.join(format!("shard-{}", shard.index))
}

/// Writes `shard.json` (the header, `K`, `N` and the part's rows) into `dir`.
///
/// # Errors
/// [`SweepError::Io`].
pub fn write_shard(
    dir: &Path,
    header: &Header,
    shard: Shard,
    rows: &[SweepRow],
) -> Result<PathBuf, SweepError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join("shard.json");
    let file = ShardFile {
        format: SHARD_FORMAT.into(),
        shard: shard.index,
        shards: shard.count,
        header: header.clone(),
        rows: rows.to_vec(),
    };
    std::fs::write(&path, json_text(&file)).map_err(io(&path))?;
    Ok(path)
}

/// Reads the `shard.json` of each folder (or file) in `parts` and joins the rows of all `N`
/// parts of one sweep in index order, checking that they belong to the same sweep, that
/// each part is there once and that each holds exactly its samples, with the values its
/// indices stand for ([`merge_with`] with the default budget and no sweep file).
///
/// # Errors
/// As [`merge_with`].
pub fn merge(parts: &[PathBuf]) -> Result<(Header, Vec<SweepRow>), SweepError> {
    merge_with(parts, None, Budget::DEFAULT)
}

fn finite_or_null(x: Option<f64>) -> bool {
    x.is_none_or(f64::is_finite)
}

/// Reads the `shard.json` of each folder (or file) in `parts` and joins the rows of all `N`
/// parts of one sweep in index order. Nothing in a shard file is trusted:
///
/// - each file is a regular file of at most [`MAX_SHARD_BYTES`], in the shard format;
/// - its header is the header of `expected` (the sweep file's, when given) and of the other
///   parts, and describes a sweep ([`Sweep::from_header`]: its size is what its parameters and
///   draws make, at most `budget.samples`); `N` is at most [`MAX_SHARDS`];
/// - each part is there once, and holds exactly the samples `K, K + N, …`;
/// - each row has one value per parameter, and they are the values that the sweep's seed and
///   the row's index give (recomputed, compared bit for bit); its numbers are finite or null.
///
/// Nothing is allocated from a count that has not been bounded, and nothing panics.
///
/// # Errors
/// [`SweepError::Merge`] naming the part at fault and the rule, [`SweepError::Io`] for an
/// unreadable file.
pub fn merge_with(
    parts: &[PathBuf],
    expected: Option<&Header>,
    budget: Budget,
) -> Result<(Header, Vec<SweepRow>), SweepError> {
    let Some(first_part) = parts.first() else {
        return Err(SweepError::Merge {
            path: PathBuf::from("."),
            reason: "no shard folder given".into(),
        });
    };
    if parts.len() > MAX_SHARDS {
        return Err(SweepError::Merge {
            path: first_part.clone(),
            reason: format!(
                "{} parts given, more than the limit of {MAX_SHARDS}",
                parts.len()
            ),
        });
    }
    let mut sweep: Option<(Header, Sweep)> = None;
    let mut shards = 0;
    let mut seen: Vec<Option<PathBuf>> = Vec::new();
    let mut rows: Vec<Option<SweepRow>> = Vec::new();
    for part in parts {
        let path = if part.is_dir() {
            part.join("shard.json")
        } else {
            part.clone()
        };
        let bad = |reason: String| SweepError::Merge {
            path: path.clone(),
            reason,
        };
        let text = crate::input::read_input(&path, MAX_SHARD_BYTES).map_err(io(&path))?;
        let file: ShardFile = serde_json::from_str(&text).map_err(|e| {
            bad(format!(
                "not a sweep shard file: {}",
                crate::input::clip(&e.to_string(), 120)
            ))
        })?;
        drop(text);
        if file.format != SHARD_FORMAT {
            return Err(bad(format!(
                "format {:?}, expected {SHARD_FORMAT:?}",
                crate::input::clip(&file.format, 60)
            )));
        }
        match &sweep {
            None => {
                if let Some(h) = expected
                    && *h != file.header
                {
                    return Err(bad(
                        "a part of another sweep than the sweep file (its name, parameters, \
                         seed, size or scenario differ)"
                            .into(),
                    ));
                }
                crate::scenario::check_name(&file.header.name)
                    .map_err(|e| bad(format!("its header's name: {e}")))?;
                let s = Sweep::from_header(&file.header, budget)
                    .map_err(|e| bad(format!("its header is not a sweep's: {e}")))?;
                if file.shards == 0 || file.shards > MAX_SHARDS || file.shard >= file.shards {
                    return Err(bad(format!(
                        "shard {}/{} is not a part (0 <= K < N <= {MAX_SHARDS})",
                        file.shard, file.shards
                    )));
                }
                shards = file.shards;
                rows = vec![None; s.len()];
                seen = vec![None; file.shards];
                sweep = Some((file.header.clone(), s));
            }
            Some((h, _)) => {
                if *h != file.header {
                    return Err(bad(format!(
                        "a part of another sweep than {} (its name, parameters, seed, size or \
                         scenario differ)",
                        first_part.display()
                    )));
                }
                if file.shards != shards {
                    return Err(bad(format!(
                        "a part of {} shards, the others are of {shards}",
                        file.shards
                    )));
                }
            }
        }
        let Some((_, s)) = &sweep else {
            return Err(bad("no header read".into()));
        };
        if file.shard >= shards {
            return Err(bad(format!(
                "shard {} of {shards} is out of range",
                file.shard
            )));
        }
        if let Some(other) = &seen[file.shard] {
            return Err(bad(format!(
                "shard {}/{shards} is given twice (also {})",
                file.shard,
                other.display()
            )));
        }
        seen[file.shard] = Some(path.clone());
        let part_of = Shard {
            index: file.shard,
            count: shards,
        };
        let expected_rows = rows.len().saturating_sub(file.shard).div_ceil(shards);
        let in_order = file.rows.len() == expected_rows
            && file
                .rows
                .iter()
                .enumerate()
                .all(|(i, r)| Some(r.index) == i.checked_mul(shards).map(|x| x + file.shard));
        if !in_order {
            return Err(bad(format!(
                "holds {} rows, not the {expected_rows} samples of shard {}/{shards} in order",
                file.rows.len(),
                part_of.index
            )));
        }
        for r in file.rows {
            let i = r.index;
            let want = s.values(i);
            if r.values.len() != want.len() {
                return Err(bad(format!(
                    "row {i} has {} values, the sweep has {} parameters",
                    r.values.len(),
                    want.len()
                )));
            }
            if let Some(j) = (0..want.len()).find(|&j| r.values[j].to_bits() != want[j].to_bits()) {
                return Err(bad(format!(
                    "row {i}: {} = {}, but the sweep's seed and the row's index give {}",
                    s.parameters[j].path, r.values[j], want[j]
                )));
            }
            if !(finite_or_null(r.final_error)
                && finite_or_null(r.settling_time)
                && finite_or_null(r.saturated_fraction))
            {
                return Err(bad(format!("row {i} has a number that is not finite")));
            }
            rows[i] = Some(r);
        }
    }
    if let Some(missing) = seen.iter().position(Option::is_none) {
        return Err(SweepError::Merge {
            path: first_part.clone(),
            reason: format!("shard {missing}/{shards} is missing"),
        });
    }
    let (header, _) = sweep.ok_or_else(|| SweepError::Merge {
        path: first_part.clone(),
        reason: "no shard read".into(),
    })?;
    Ok((header, rows.into_iter().flatten().collect()))
}
