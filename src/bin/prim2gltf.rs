//! `prim2gltf IN.prim [OUT.glb]`: a `.prim` file as a GLB that any viewer
//! shows (one node per primitive, a base colour per type). The output
//! defaults to the input's name with `.glb`; a `.gltf` output also writes
//! its `.bin`. Exit codes: 0 ok, 2 error.

#[allow(dead_code)]
#[path = "../cli/common.rs"]
mod common;
#[allow(dead_code)]
#[path = "../cli/export.rs"]
mod export;

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// Convert a .prim file to glTF binary (.glb).
#[derive(Parser, Debug)]
#[command(
    name = "prim2gltf",
    version,
    about = "Convert a .prim file to a GLB (or .gltf) that any viewer shows"
)]
struct Cli {
    /// The `.prim` or `.prim.json` file.
    input: PathBuf,
    /// The output (`.glb` or `.gltf`); default: the input with `.glb`. Other
    /// mesh formats: `prim export`.
    #[arg(value_name = "OUT")]
    output_positional: Option<PathBuf>,
    /// The output, as the positional OUT.
    #[arg(short, long, value_name = "OUT", conflicts_with = "output_positional")]
    output: Option<PathBuf>,
    #[command(flatten)]
    mesh: export::MeshArgs,
    /// Print what was written as JSON.
    #[arg(long)]
    json: bool,
}

/// `model.prim` → `model.glb`, `model.prim.json` → `model.glb`.
fn default_output(input: &std::path::Path) -> PathBuf {
    let name = input.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let lower = name.to_ascii_lowercase();
    let stem = if lower.ends_with(".prim.json") {
        &name[..name.len() - ".prim.json".len()]
    } else if let Some((stem, _)) = name.rsplit_once('.') {
        stem
    } else {
        name
    };
    input.with_file_name(format!("{stem}.glb"))
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let output = cli
        .output
        .clone()
        .or(cli.output_positional.clone())
        .unwrap_or_else(|| default_output(&cli.input));
    let checked = if common::has_extension(&output, "glb") || common::has_extension(&output, "gltf") {
        common::check_output("OUT", &output, common::OutputKind::Mesh, false)
    } else {
        Err(anyhow::anyhow!(
            "{}: prim2gltf writes .glb or .gltf; for .obj or .stl use `prim export`",
            output.display()
        ))
    };
    let result =
        checked.and_then(|()| export::export_file(&cli.input, &output, &cli.mesh.options(), cli.mesh.solid, cli.json));
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", common::error_text(&e));
            ExitCode::from(2)
        }
    }
}
