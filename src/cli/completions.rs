//! `prim completions SHELL`: a completion script for the shell on stdout.

use clap::CommandFactory;
use std::process::ExitCode;

/// Arguments of `prim completions`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The shell: bash, zsh, fish, elvish or powershell.
    shell: clap_complete::Shell,
}

/// Prints the script; install it as the shell's documentation says, e.g.
/// `prim completions bash > ~/.local/share/bash-completion/completions/prim`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut cmd = super::Cli::command();
    clap_complete::generate(args.shell, &mut cmd, "prim", &mut std::io::stdout());
    Ok(ExitCode::SUCCESS)
}
