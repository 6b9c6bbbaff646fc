//! The `prim` command-line tool: glue over the `prim` library.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
