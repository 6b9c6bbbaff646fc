//! `prim export IN.prim -o OUT.{obj,stl,gltf,glb}`: tessellate a `.prim` /
//! `.prim.json` file into a mesh file. Shared with the `prim2gltf` binary,
//! which includes this file as a module (so it refers to nothing in `super`).

use anyhow::Context;
use prim::io::{export_model, read_model, ExportOptions};
use prim::tess::TessOptions;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Resolution and layout options shared by `prim export` and `prim2gltf`.
#[derive(clap::Args, Debug, Clone)]
pub struct MeshArgs {
    /// Resolution: N/2 arc-length segments around each profile plus what tight
    /// bends need (default 64; the meridian gets the same spacing; flat parts one).
    #[arg(long, value_name = "N", conflicts_with = "tolerance")]
    pub segments: Option<u32>,
    /// Chordal tolerance: the largest distance between surface and triangles,
    /// in model units (instead of --segments).
    #[arg(long, value_name = "T")]
    pub tolerance: Option<f64>,
    /// One object / node for all primitives instead of one per primitive.
    #[arg(long)]
    pub merge: bool,
    /// One watertight mesh of the solid's boundary (positives united,
    /// negatives subtracted, spec §7.5) instead of one per primitive; the
    /// default for a file with negative primitives.
    #[arg(long, conflicts_with = "merge")]
    pub solid: bool,
}

impl MeshArgs {
    /// The export options these arguments ask for.
    pub fn options(&self) -> ExportOptions {
        let mut tess = TessOptions::DEFAULT.with_tolerance(self.tolerance);
        if let Some(n) = self.segments {
            tess = tess.with_segments(n);
        }
        ExportOptions::DEFAULT.with_tess(tess).with_merge(self.merge)
    }
}

/// What `prim export` writes.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExportFormat {
    /// A tessellated mesh, by the output's extension.
    Mesh,
    /// Marching-Primitives CSV rows.
    MpCsv,
}

/// Arguments of `prim export`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.prim` or `.prim.json` file.
    pub input: PathBuf,
    /// The mesh file to write; its extension picks the format (.obj, .stl, .gltf, .glb).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Write ASCII STL instead of binary (only for .stl).
    #[arg(long)]
    pub ascii: bool,
    /// `mesh` (by the output's extension) or `mp-csv`: Marching-Primitives / EMS
    /// result rows `[ε1, ε2, a, b, c, rz, ry, rx, tx, ty, tz]`, one per
    /// primitive (exact for type 0; other types keep their stored ε).
    #[arg(long, value_enum, default_value_t = ExportFormat::Mesh)]
    pub format: ExportFormat,
    /// Print what was written as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Reads `input`, writes `output`, prints a one-line summary (or JSON).
pub fn export_file(
    input: &Path,
    output: &Path,
    options: &ExportOptions,
    solid: bool,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let model = read_model(input).with_context(|| format!("reading {}", input.display()))?;
    let summary =
        export_model(output, &model, options, solid).with_context(|| format!("writing {}", output.display()))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{}: {} primitives, {} triangles, {} vertices",
            output.display(),
            summary.primitives,
            summary.triangles,
            summary.vertices
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `prim export`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if args.format == ExportFormat::MpCsv {
        let model = read_model(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
        prim::io::write_mp_rows(&args.output, model.primitives(), prim::io::MpRowFormat::Csv)
            .with_context(|| format!("writing {}", args.output.display()))?;
        if !args.json {
            println!("{}: {} Marching-Primitives rows", args.output.display(), model.len());
        } else {
            println!("{}", serde_json::json!({"output": args.output, "rows": model.len()}));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let options = args.mesh.options().with_ascii(args.ascii);
    export_file(&args.input, &args.output, &options, args.mesh.solid, args.json)
}
