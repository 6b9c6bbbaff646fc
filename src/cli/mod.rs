//! Argument parsing and dispatch for the `prim` binary. Exit codes: 0 ok,
//! 1 a check failed (validation, metric threshold), 2 error.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod tsdf;

/// Turn 3D meshes into parameterized primitives (.prim) and back.
#[derive(Parser, Debug)]
#[command(name = "prim", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Mesh → truncated signed distance grid (.npy + .json sidecar, or Marching-Primitives CSV).
    Tsdf(tsdf::TsdfArgs),
}

/// Exit code for success.
pub const EXIT_OK: u8 = 0;
/// Exit code for a failed check.
#[allow(dead_code)]
pub const EXIT_CHECK_FAILED: u8 = 1;
/// Exit code for an error.
pub const EXIT_ERROR: u8 = 2;

/// Parses the command line and runs the command.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_ERROR } else { EXIT_OK };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match cli.command {
        Command::Tsdf(args) => tsdf::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_ERROR)
        }
    }
}
