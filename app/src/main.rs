//! The `covariant` command line: rigid-body dynamics of URDF robots as JSON.
//!
//! Run `covariant --help` for the subcommands; the parsing and the subcommands live in the
//! `cli` modules.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
