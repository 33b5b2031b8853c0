//! `covariant sweep FILE.toml [--out DIR] [--threads N] [--shard K/N]` and
//! `covariant sweep merge OUT/shard-* [--out DIR]`.

use super::{BudgetArgs, CliError, commit, stage};
use covariant_app::scenario::RunOutcome;
use covariant_app::sweep::{
    Shard, Sweep, SweepError, SweepRow, counts, merge_with, shard_dir, write_shard, write_sweep,
};
use std::path::{Path, PathBuf};

/// Arguments of `covariant sweep`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// `merge`: join the shards of a sweep.
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// The sweep file: a scenario with a `[sweep]` table (see `examples/scenarios/sweeps/`).
    #[arg(required = true)]
    pub file: Option<PathBuf>,
    /// Output folder (with --shard, the part goes to DIR/shard-K).
    #[arg(long, default_value = "target/sweep")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only the K-th (from 0) of N disjoint parts of the samples: K, K + N, K + 2N, …
    #[arg(long, value_parser = shard)]
    pub shard: Option<Shard>,
    /// No progress line on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Limits on the sweep and on each of its runs.
    #[command(flatten)]
    pub budget: BudgetArgs,
}

/// The subcommands of `covariant sweep`.
#[derive(Debug, clap::Subcommand)]
pub enum SweepCommand {
    /// Join the parts written by `covariant sweep FILE --shard K/N` into the files of one run.
    Merge(MergeArgs),
}

/// Arguments of `covariant sweep merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shard folders (`OUT/shard-*`) or their `shard.json` files.
    #[arg(required = true, num_args = 1..)]
    pub shards: Vec<PathBuf>,
    /// Output folder (default: the folder holding the shard folders).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The sweep file the shards were run from: each shard's header must be its header.
    #[arg(long)]
    pub sweep: Option<PathBuf>,
    /// The most samples the merged sweep may have.
    #[arg(long, default_value_t = covariant_app::input::Budget::DEFAULT.samples)]
    pub max_samples: u64,
}

fn shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| match e {
        SweepError::BadShard { reason, .. } => format!("{reason} (expected K/N with 0 <= K < N)"),
        other => other.to_string(),
    })
}

fn failure(e: SweepError) -> CliError {
    CliError::failure(e.to_string())
}

/// Runs a sweep, or merges shards.
///
/// # Errors
/// A sweep file that cannot be read (the key at fault named), shards that do not make one
/// sweep, an unwritable output folder.
pub fn sweep(args: &SweepArgs) -> Result<(), CliError> {
    if let Some(SweepCommand::Merge(m)) = &args.command {
        return merge_shards(m);
    }
    let file = args
        .file
        .as_ref()
        .ok_or_else(|| CliError::usage("a sweep file is required"))?;
    let sweep = Sweep::from_file_with(file, args.budget.budget()).map_err(failure)?;
    // what is not swept is checked once, before the first sample
    sweep.check_unswept().map_err(failure)?;
    let part = args.shard.unwrap_or(Shard::ALL);
    let start = std::time::Instant::now();
    let run = || sweep.run_shard(part, !args.quiet);
    let (rows, threads) = match args.threads {
        Some(0) => return Err(CliError::usage("--threads: must be at least 1")),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| CliError::failure(format!("--threads {n}: {e}")))?;
            (pool.install(run), n)
        }
        None => (run(), rayon::current_num_threads()),
    };
    let elapsed = start.elapsed().as_secs_f64();
    let header = sweep.header();
    say!(
        "{}: {} of {} samples in {elapsed:.2} s on {threads} threads",
        sweep.name,
        rows.len(),
        sweep.len()
    );
    print_counts(&rows);
    if args.shard.is_some() {
        let dir = shard_dir(&args.out, part);
        let staged = stage(&dir)?;
        write_shard(staged.dir(), &header, part, &rows).map_err(failure)?;
        commit(staged)?;
        say!(
            "wrote {} (part {}/{}; join the parts with `covariant sweep merge {}/shard-*`)",
            dir.join("shard.json").display(),
            part.index,
            part.count,
            args.out.display()
        );
    } else {
        let staged = stage(&args.out)?;
        let files = write_sweep(staged.dir(), &header, &rows).map_err(failure)?;
        commit(staged)?;
        print_written(&args.out, &files);
    }
    Ok(())
}

fn print_counts(rows: &[SweepRow]) {
    for (o, c) in RunOutcome::ALL.iter().zip(counts(rows)) {
        say!("  {:<10} {c}", o.name());
    }
}

fn print_written(out: &Path, files: &[PathBuf]) {
    say!(
        "wrote {} (sweep.json, sweep.csv and {} figures as SVG + PNG)",
        out.display(),
        files.len().saturating_sub(2)
    );
}

fn merge_shards(args: &MergeArgs) -> Result<(), CliError> {
    let out = match &args.out {
        Some(out) => out.clone(),
        None => {
            let parent = |p: &PathBuf| {
                let dir = if p.is_dir() {
                    p.as_path()
                } else {
                    p.parent().unwrap_or(p)
                };
                match dir.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                    _ => PathBuf::from("."),
                }
            };
            let first = parent(&args.shards[0]);
            if args.shards.iter().any(|p| parent(p) != first) {
                return Err(CliError::usage(
                    "the shard folders are in different folders: choose the output with --out",
                ));
            }
            first
        }
    };
    let expected = match &args.sweep {
        Some(file) => Some(
            Sweep::from_file_with(
                file,
                covariant_app::input::Budget {
                    samples: args.max_samples,
                    ..covariant_app::input::Budget::DEFAULT
                },
            )
            .map_err(failure)?
            .header(),
        ),
        None => None,
    };
    let budget = covariant_app::input::Budget {
        samples: args.max_samples,
        ..covariant_app::input::Budget::DEFAULT
    };
    let (header, rows) = merge_with(&args.shards, expected.as_ref(), budget).map_err(failure)?;
    say!(
        "{}: {} samples from {} parts",
        header.name,
        rows.len(),
        args.shards.len()
    );
    print_counts(&rows);
    let staged = stage(&out)?;
    let files = write_sweep(staged.dir(), &header, &rows).map_err(failure)?;
    commit(staged)?;
    print_written(&out, &files);
    Ok(())
}
