//! Argument parsing and dispatch for the `prim` binary. Exit codes: 0 ok,
//! 1 a check failed (validation, metric threshold), 2 error.

mod args;
mod batch;
pub mod common;
mod completions;
mod convert;
mod eval;
mod export;
mod fit;
mod import;
mod info;
mod render;
mod validate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod fuse;
mod tsdf;

/// Turn 3D meshes into parameterized primitives (.prim) and back.
#[derive(Parser, Debug)]
#[command(name = "prim", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Print nothing but errors (and `--json` reports).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Print more detail.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
}

#[derive(Subcommand, Debug)]
// One command is parsed per run: the size of the largest variant costs nothing.
#[allow(clippy::large_enum_variant)]
enum Command {
    /// Check .prim / .prim.json files against every rule of the spec (exit 1 if any is invalid).
    Validate(validate::Args),
    /// Show what a .prim / .prim.json file holds: counts per type, bounding box, bytes, metadata.
    Info(info::Args),
    /// Convert between formats by extension: .prim <-> .prim.json, .prim -> mesh (export), mesh -> .prim (import), mesh -> mesh.
    Convert(convert::Args),
    /// Mesh → .prim: TSDF, superquadric fit, nine-type matching (optionally measured with --eval).
    Import(import::Args),
    /// Tessellate a .prim / .prim.json file into a mesh (.obj, .stl, .gltf, .glb).
    Export(export::Args),
    /// Mesh → truncated signed distance grid (.npy + .json sidecar, or Marching-Primitives CSV).
    Tsdf(tsdf::TsdfArgs),
    /// Fit superquadrics to a TSDF grid (Marching-Primitives; `--mode mp` as released).
    Fit(fit::Args),
    /// Compare a candidate (.prim or mesh) with a reference: Chamfer, F1, NC, IoU (exit 1 if a gate fails).
    Eval(eval::Args),
    /// Draw a .prim file (coloured by primitive type) or a mesh into a PNG, headless.
    Render(render::Args),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(completions::Args),
    /// Multi-view depth maps + cameras (transforms.json) → TSDF grid (.npy + .json sidecar).
    Fuse(fuse::FuseArgs),
    /// Render depth maps of a mesh from many views, with a transforms.json (input of `prim fuse`).
    RenderDepth(fuse::RenderDepthArgs),
}

/// Exit code for success.
pub const EXIT_OK: u8 = 0;
/// Exit code for a failed check.
pub const EXIT_CHECK_FAILED: u8 = 1;
/// Exit code for an error.
pub const EXIT_ERROR: u8 = 2;

/// Parses the command line and runs the command.
pub fn main() -> ExitCode {
    // A closed pipe (`prim info f.prim | head -1`) is a normal end, not an
    // error: `println!` panics on it, so turn that one panic into exit 0.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("Broken pipe") {
            std::process::exit(EXIT_OK as i32);
        }
        default_hook(info);
    }));
    // An interrupted write must not leave its temporary file behind:
    // destructors do not run on a signal, so remove it here (130: killed by
    // SIGINT, as a shell reports it).
    let _ = ctrlc::set_handler(|| {
        prim::io::remove_pending_temp_files();
        std::process::exit(130);
    });
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_ERROR } else { EXIT_OK };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    common::set_verbosity(cli.quiet, cli.verbose);
    let result = match cli.command {
        Command::Validate(a) => validate::run(a),
        Command::Info(a) => info::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Export(a) => export::run(a),
        Command::Tsdf(args) => tsdf::run(args),
        Command::Import(a) => import::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Fit(a) => fit::run(a),
        Command::Render(a) => render::run(a),
        Command::Completions(a) => completions::run(a),
        Command::Fuse(a) => fuse::run(a),
        Command::RenderDepth(a) => fuse::run_render_depth(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", common::error_text(&e));
            ExitCode::from(EXIT_ERROR)
        }
    }
}
