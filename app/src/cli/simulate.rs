//! `covariant simulate FILE.toml [--out DIR]` and `covariant reproduce [--out DIR]`: closed-loop
//! runs from scenario files, with a printed table, `summary.json` and per-run CSV files.

use super::CliError;
use covariant_app::scenario::{PAPER_SCENARIOS, RunReport, Scenario, run};
use std::path::{Path, PathBuf};

/// Arguments of `covariant simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// The scenario file (the paper's in `app/scenarios/`, examples in `examples/scenarios/`).
    pub file: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "target/simulate")]
    pub out: PathBuf,
}

/// Arguments of `covariant reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Output folder.
    #[arg(long, default_value = "target/paper")]
    pub out: PathBuf,
}

/// Runs one scenario file.
///
/// # Errors
/// A scenario that cannot be read or built, or an unwritable output folder.
pub fn simulate(args: &SimulateArgs) -> Result<(), CliError> {
    let s = Scenario::from_file(&args.file).map_err(|e| CliError::failure(e.to_string()))?;
    let report = run(&s).map_err(|e| CliError::failure(format!("{}: {e}", args.file.display())))?;
    write_outputs(&args.out, &[report])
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
    write_outputs(&args.out, &reports)?;
    let written = covariant_app::geometry::write_geometry_figures(&args.out)
        .map_err(|e| CliError::failure(format!("geometry figures: {e}")))?;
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

fn write_outputs(out: &Path, reports: &[RunReport]) -> Result<(), CliError> {
    let io = |e: std::io::Error, p: &Path| CliError::failure(format!("{}: {e}", p.display()));
    std::fs::create_dir_all(out).map_err(|e| io(e, out))?;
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
        out.display()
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
}

/// Draws the basin-of-attraction map of a scenario.
///
/// # Errors
/// A scenario that cannot be read or is not a two-link planar arm; an unwritable folder.
pub fn basins(args: &BasinsArgs) -> Result<(), CliError> {
    let s = Scenario::from_file(&args.file).map_err(|e| CliError::failure(e.to_string()))?;
    let start = std::time::Instant::now();
    let map = covariant_app::scenario::basins(&s, args.grid, Some(args.rtol))
        .map_err(|e| CliError::failure(format!("{}: {e}", args.file.display())))?;
    let elapsed = start.elapsed().as_secs_f64();
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::failure(format!("{}: {e}", args.out.display())))?;
    let p = args.out.join("basins.json");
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
    let fig = covariant_app::report::write_basin_figure(&map, &s.name, &args.out)
        .map_err(|e| CliError::failure(format!("basin figure: {e}")))?;
    say!("wrote {} and {}.svg/.png", p.display(), fig.display());
    Ok(())
}
