//! `covariant simulate FILE.toml [--out DIR]` and `covariant reproduce [--out DIR]`: closed-loop
//! runs from scenario files, with a printed table, `summary.json` and per-run CSV files.

use super::{BudgetArgs, CliError, commit, stage};
use covariant_app::scenario::{PAPER_SCENARIOS, RunOptions, RunReport, Scenario, run, run_with};
use std::path::{Path, PathBuf};

/// Arguments of `covariant simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// The scenario file (the paper's in `app/scenarios/`, examples in `examples/scenarios/`).
    pub file: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "target/simulate")]
    pub out: PathBuf,
    /// Limits on the run.
    #[command(flatten)]
    pub budget: BudgetArgs,
}

/// Arguments of `covariant reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Output folder.
    #[arg(long, default_value = "target/paper")]
    pub out: PathBuf,
}

/// Runs one scenario file. Its results are whole or absent: they are written only when the
/// run ran to its horizon (an existing `--out` is replaced as
/// [`covariant_app::output`] says).
///
/// # Errors
/// A scenario that cannot be read, built or started, one beyond its budget, a run that failed
/// (its reason; nothing is written), or an unwritable output folder.
pub fn simulate(args: &SimulateArgs) -> Result<(), CliError> {
    let s = Scenario::from_file(&args.file).map_err(|e| CliError::failure(e.to_string()))?;
    let options = RunOptions {
        budget: args.budget.budget(),
        ..RunOptions::FULL
    };
    // everything that can be known before the run, its start included, is checked first
    covariant_app::scenario::validate::check(&s, options.budget)
        .map_err(|e| CliError::failure(format!("{}: {e}", args.file.display())))?;
    let report = run_with(&s, options)
        .map_err(|e| CliError::failure(format!("{}: {e}", args.file.display())))?;
    if let Some(e) = &report.error {
        return Err(CliError::failure(format!(
            "{}: the run failed, so nothing was written: {e}",
            args.file.display()
        )));
    }
    let staged = stage(&args.out)?;
    write_outputs(staged.dir(), &args.out, &[report])?;
    commit(staged)
}

/// Runs the paper's scenarios, then draws the geometry figures
/// ([`covariant_app::geometry::write_geometry_figures`]).
///
/// # Errors
/// An unwritable output folder (a scenario that fails is a row with its error).
pub fn reproduce(args: &ReproduceArgs) -> Result<(), CliError> {
    say!("covariant reproduce: the paper's two-link arm (Bousclet & Belhadjoudja)");
    say!(
        "parameters (the paper gives none): l1 = l2 = 0.5 m, m1 = m2 = 1 kg, uniform rods \
         J = m l^2 / 12, gravity (0, -9.81, 0) m/s^2 compensated by the controller"
    );
    let mut reports = Vec::new();
    for (file, text) in PAPER_SCENARIOS {
        let s = Scenario::from_toml(text).map_err(|e| CliError::failure(format!("{file}: {e}")))?;
        let report = run(&s).map_err(|e| CliError::failure(format!("{file}: {e}")))?;
        reports.push(report);
    }
    let staged = stage(&args.out)?;
    write_outputs(staged.dir(), &args.out, &reports)?;
    let written = covariant_app::geometry::write_geometry_figures(staged.dir())
        .map_err(|e| CliError::failure(format!("geometry figures: {e}")))?;
    commit(staged)?;
    let names: Vec<String> = written
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    say!(
        "wrote the geometry figures {} (SVG + PNG): the long-time energy of Dormand-Prince \
         against Gauss-Legendre, a chart switch on S², and light bending and perihelion \
         precession around a Schwarzschild black hole",
        names.join(", ")
    );
    Ok(())
}

/// Writes the table, the CSV files, the figures and `summary.json` of `reports` into `out` (a
/// staging folder; `shown` is the output folder named in the report).
fn write_outputs(out: &Path, shown: &Path, reports: &[RunReport]) -> Result<(), CliError> {
    let io = |e: std::io::Error, p: &Path| CliError::failure(format!("{}: {e}", p.display()));
    say!();
    say!("{}", RunReport::table_header());
    for r in reports {
        say!("{}", r.table_row());
    }
    say!("\nFindings (a summary; the full lists are in summary.json):");
    for r in reports {
        for line in r.findings() {
            say!("- {line}");
        }
    }
    for r in reports {
        if !r.trajectory.csv.is_empty() {
            let p = out.join(format!("{}.csv", r.name));
            std::fs::write(&p, &r.trajectory.csv).map_err(|e| io(e, &p))?;
        }
    }
    let mut figures = 0;
    for r in reports {
        let written = covariant_app::report::write_figures(r, out)
            .map_err(|e| CliError::failure(format!("figures of {}: {e}", r.name)))?;
        figures += written.len();
    }
    let rows: Vec<serde_json::Value> = reports.iter().map(RunReport::summary_json).collect();
    let p = out.join("summary.json");
    let text = serde_json::to_string_pretty(&rows).map_err(|e| CliError::failure(e.to_string()))?;
    std::fs::write(&p, text).map_err(|e| io(e, &p))?;
    say!(
        "\nwrote {} (summary.json, one CSV per run, {figures} figures as SVG + PNG, animations as GIF)",
        shown.display()
    );
    Ok(())
}

/// Arguments of `covariant basins`.
#[derive(Debug, clap::Args)]
pub struct BasinsArgs {
    /// The scenario file (a two-link planar arm; its initial state is replaced by the grid).
    pub file: PathBuf,
    /// Starts per angle.
    #[arg(long, default_value_t = 200)]
    pub grid: usize,
    /// Relative integration tolerance (replaces the scenario's; where each start ends is all
    /// that is needed).
    #[arg(long, default_value_t = 1e-7)]
    pub rtol: f64,
    /// Output folder.
    #[arg(long, default_value = "target/basins")]
    pub out: PathBuf,
    /// Limits on the map.
    #[command(flatten)]
    pub budget: BudgetArgs,
}

/// Draws the basin-of-attraction map of a scenario.
///
/// # Errors
/// A scenario that cannot be read or is not a two-link planar arm; an unwritable folder.
pub fn basins(args: &BasinsArgs) -> Result<(), CliError> {
    let s = Scenario::from_file(&args.file).map_err(|e| CliError::failure(e.to_string()))?;
    let start = std::time::Instant::now();
    let map = covariant_app::scenario::basins(&s, args.grid, Some(args.rtol), args.budget.budget())
        .map_err(|e| CliError::failure(format!("{}: {e}", args.file.display())))?;
    let elapsed = start.elapsed().as_secs_f64();
    let staged = stage(&args.out)?;
    let p = staged.dir().join("basins.json");
    let text = serde_json::to_string_pretty(&map.json(&s.name))
        .map_err(|e| CliError::failure(e.to_string()))?;
    std::fs::write(&p, text).map_err(|e| CliError::failure(format!("{}: {e}", p.display())))?;
    say!(
        "{}: {} x {} starts in {elapsed:.1} s on {} threads",
        s.name,
        args.grid,
        args.grid,
        rayon::current_num_threads()
    );
    for (o, c) in covariant_app::scenario::Outcome::ALL.iter().zip(map.counts) {
        say!("  {:<11} {c}", o.name());
    }
    covariant_app::report::write_basin_figure(&map, &s.name, staged.dir())
        .map_err(|e| CliError::failure(format!("basin figure: {e}")))?;
    commit(staged)?;
    say!(
        "wrote {} and {}.svg/.png",
        args.out.join("basins.json").display(),
        args.out.join("basins").display()
    );
    Ok(())
}
