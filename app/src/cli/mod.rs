//! The command-line interface: argument parsing (clap) and the subcommands.
//!
//! Each subcommand is a variant of [`Command`] holding its clap `Args` struct, implemented in
//! its own module by a `run(&Args) -> Result<(), CliError>` function; adding one is a new
//! module, a new variant and a new arm in [`run`]. Shared parsing helpers are in [`parse`],
//! URDF loading and tool frames in [`model`].

/// `println!` for the command line's report, except that a closed standard output does not end
/// the run: `covariant sweep … | head` still computes and writes every file; only the printing
/// stops (see [`say_line`]).
macro_rules! say {
    () => {
        $crate::cli::say_line(format_args!(""))
    };
    ($($arg:tt)*) => {
        $crate::cli::say_line(format_args!($($arg)*))
    };
}

pub mod dynamics;
pub mod model;
pub mod parse;
pub mod simulate;
pub mod sweep;

use clap::{Parser, Subcommand};
use std::fmt;
use std::process::ExitCode;

/// Differential geometry and rigid-body dynamics of robots, by automatic differentiation.
#[derive(Debug, Parser)]
#[command(name = "covariant", version, about, propagate_version = true)]
pub struct Cli {
    /// The subcommand to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Mass matrix, gravity and Coriolis torques, forward dynamics, Christoffel symbols and a
    /// tool point's position and Jacobian of a URDF serial chain at one state, as one JSON
    /// object (choose the keys with `--keys`).
    Dynamics(dynamics::DynamicsArgs),
    /// Reproduce the paper's simulations: a table, `summary.json`, CSV files and figures.
    Reproduce(simulate::ReproduceArgs),
    /// Run one scenario file (TOML; the paper's in `app/scenarios/`, examples in `examples/scenarios/`).
    Simulate(simulate::SimulateArgs),
    /// Basin-of-attraction map of a two-link scenario over the torus, in parallel.
    Basins(simulate::BasinsArgs),
    /// Run a scenario over many values of its parameters (a `[sweep]` table), in parallel,
    /// writing `sweep.json`, `sweep.csv` and figures; `--shard K/N` and `sweep merge` split it
    /// over a cluster.
    Sweep(sweep::SweepArgs),
}

/// The limits a run is checked against before it starts (see [`covariant_app::input`]), for
/// the subcommands that run scenarios.
#[derive(Clone, Copy, Debug, clap::Args)]
pub struct BudgetArgs {
    /// The most samples a run may store: a trajectory's `horizon / sample_dt + 1`, a sweep's
    /// samples, a basin map's cells. A run beyond it is refused before it starts, with an
    /// estimate of its memory.
    #[arg(long, default_value_t = covariant_app::input::Budget::DEFAULT.samples)]
    pub max_samples: u64,
    /// The most steps of one run: a fixed-step integrator's `horizon / step`, a real loop's
    /// control periods `horizon · rate`.
    #[arg(long, default_value_t = covariant_app::input::Budget::DEFAULT.steps)]
    pub max_steps: u64,
}

impl BudgetArgs {
    /// The budget.
    pub fn budget(&self) -> covariant_app::input::Budget {
        covariant_app::input::Budget {
            samples: self.max_samples,
            steps: self.max_steps,
        }
    }
}

/// Puts a staged output folder in place ([`covariant_app::output::Staging::commit`]).
///
/// # Errors
/// A [`CliError::failure`] naming the folder.
pub fn commit(stage: covariant_app::output::Staging) -> Result<(), CliError> {
    let out = stage.out().to_path_buf();
    stage
        .commit()
        .map(|_| ())
        .map_err(|e| CliError::failure(format!("{}: {e}", out.display())))
}

/// Starts a staged output folder for `out` ([`covariant_app::output::Staging::new`]).
///
/// # Errors
/// A [`CliError::failure`] naming the folder.
pub fn stage(out: &std::path::Path) -> Result<covariant_app::output::Staging, CliError> {
    covariant_app::output::Staging::new(out)
        .map_err(|e| CliError::failure(format!("{}: {e}", out.display())))
}

/// A command-line failure: a one-line message for stderr and the process exit code.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CliError {
    /// What went wrong (printed on one line).
    pub message: String,
    /// The exit code: 2 for bad usage, 1 for a failed computation or unreadable input.
    pub code: u8,
}

impl CliError {
    /// Bad usage or a malformed argument (exit code 2).
    pub fn usage(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: 2,
        }
    }

    /// A failure of the input or of the computation (exit code 1).
    pub fn failure(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: 1,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&one_line(&self.message))
    }
}

impl From<covariant_mechanics::MechanicsError> for CliError {
    fn from(e: covariant_mechanics::MechanicsError) -> Self {
        CliError::failure(e.to_string())
    }
}

/// The longest message printed on stderr, in characters: the errors are written to stay well
/// below it (values from input are clipped where they are quoted), and this cut is the last
/// guard of the rule that an error is one short line whatever the input held.
pub const MAX_MESSAGE_CHARS: usize = 400;

/// Joins the non-empty lines of a message into one line, clipped to [`MAX_MESSAGE_CHARS`].
pub fn one_line(message: &str) -> String {
    covariant_app::input::clip(&covariant_app::input::one_line(message), MAX_MESSAGE_CHARS)
}

/// Writes one line of the report to standard output.
///
/// A reader that has gone away (`covariant sweep … | head`: the write fails with
/// `BrokenPipe`) is not an error of the computation, so the run goes on and its files are still
/// written; the rest of the report is dropped. Any other write error is reported once on
/// standard error, and the run goes on too: the files, not the terminal, are the results.
pub fn say_line(args: fmt::Arguments<'_>) {
    use std::io::Write;
    use std::sync::atomic::{AtomicBool, Ordering};
    static WARNED: AtomicBool = AtomicBool::new(false);
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.write_all(b"\n"))
        && e.kind() != std::io::ErrorKind::BrokenPipe
        && !WARNED.swap(true, Ordering::Relaxed)
    {
        eprintln!("covariant: cannot write the report to standard output: {e}");
    }
}

/// Runs a parsed command line.
///
/// # Errors
/// The subcommand's [`CliError`].
pub fn run(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Dynamics(args) => dynamics::run(args),
        Command::Reproduce(args) => simulate::reproduce(args),
        Command::Simulate(args) => simulate::simulate(args),
        Command::Basins(args) => simulate::basins(args),
        Command::Sweep(args) => sweep::sweep(args),
    }
}

/// Parses the process arguments, runs the subcommand and turns errors into one line on stderr
/// and a non-zero exit code (help and version requests print normally and succeed).
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // clap's message without the usage and the hint, on one line
            let rendered = e.render().to_string();
            let message: Vec<&str> = rendered
                .lines()
                .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
                .collect();
            let message = one_line(&message.join("\n"));
            let message = message.strip_prefix("error: ").unwrap_or(&message);
            eprintln!("covariant: {message}");
            return ExitCode::from(2);
        }
    };
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("covariant: {e}");
            ExitCode::from(e.code)
        }
    }
}
