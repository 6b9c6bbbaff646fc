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

/// A mesh format that fits in one stream.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamFormat {
    /// Wavefront OBJ.
    Obj,
    /// STL (binary, or ASCII with `--ascii`).
    Stl,
    /// Binary glTF.
    Glb,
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
    /// The `.prim` or `.prim.json` file; `-` reads stdin.
    pub input: PathBuf,
    /// The mesh file to write; its extension picks the format (.obj, .stl,
    /// .gltf, .glb). `-` writes to stdout in the format of `--to`.
    #[arg(short, long)]
    pub output: PathBuf,
    /// The format written to stdout with `-o -`.
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub to: Option<StreamFormat>,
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
    /// Refuse to write more than N triangles (counted before anything is written).
    #[arg(long, value_name = "N", default_value_t = prim::Limits::DEFAULT.max_triangles)]
    pub max_triangles: u64,
    /// Refuse to write more than N bytes (all output files together).
    #[arg(long, value_name = "N", default_value_t = prim::Limits::DEFAULT.max_output_bytes)]
    pub max_output_bytes: u64,
}

/// Reads `input`, writes `output`, prints a one-line summary (or JSON).
// Used by the prim2gltf binary, which includes this file.
#[allow(dead_code)]
pub fn export_file(
    input: &Path,
    output: &Path,
    options: &ExportOptions,
    solid: bool,
    json: bool,
) -> anyhow::Result<ExitCode> {
    if let Some(format) = prim::io::FileFormat::from_path(output) {
        let files = prim::io::export_files(output, format)?;
        let files: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
        prim::io::check_outputs_distinct(&[input], &files)?;
    }
    let model = read_model(input).with_context(|| format!("reading {}", input.display()))?;
    let summary =
        export_model(output, &model, options, solid).with_context(|| format!("writing {}", output.display()))?;
    print_summary(output, &summary, json)
}

/// The one-line summary of an export (or its JSON).
fn print_summary(output: &Path, summary: &prim::io::ExportSummary, json: bool) -> anyhow::Result<ExitCode> {
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !super::common::quiet() {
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
    // Refuse what cannot work before reading anything.
    let stream = super::common::is_dash(&args.output);
    if args.format == ExportFormat::MpCsv {
        if stream || !super::common::has_extension(&args.output, "csv") {
            anyhow::bail!("--format mp-csv writes a .csv file");
        }
        super::common::check_output("-o", &args.output, super::common::OutputKind::Any, false)?;
        if args.ascii || args.to.is_some() {
            anyhow::bail!("--ascii and --to are for mesh outputs, not --format mp-csv");
        }
    } else {
        super::common::check_output("-o", &args.output, super::common::OutputKind::Mesh, true)?;
        let stl = if stream {
            args.to == Some(StreamFormat::Stl)
        } else {
            super::common::has_extension(&args.output, "stl")
        };
        if args.ascii && !stl {
            anyhow::bail!("--ascii is only for STL output");
        }
        if stream && args.to.is_none() {
            anyhow::bail!("-o - (stdout) needs --to obj|stl|glb");
        }
        if !stream && args.to.is_some() {
            anyhow::bail!("--to is only for -o - (stdout); a file's extension picks its format");
        }
    }
    let model = super::common::read_model(&args.input)?;
    if args.format == ExportFormat::MpCsv {
        prim::io::check_outputs_distinct(&[&args.input], &[&args.output])?;
        prim::io::write_mp_rows(&args.output, model.primitives(), prim::io::MpRowFormat::Csv)
            .with_context(|| format!("writing {}", args.output.display()))?;
        if !args.json && !super::common::quiet() {
            println!("{}: {} Marching-Primitives rows", args.output.display(), model.len());
        } else if args.json {
            println!("{}", serde_json::json!({"output": args.output, "rows": model.len()}));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let limits = prim::Limits::DEFAULT
        .with_max_triangles(args.max_triangles)
        .with_max_output_bytes(args.max_output_bytes);
    let options = args.mesh.options().with_ascii(args.ascii).with_limits(limits);
    if stream {
        if args.mesh.solid || model.has_negatives() {
            anyhow::bail!("the boundary of a solid (--solid, or a file with negative primitives) is written to a file, not to stdout");
        }
        let format = match args.to {
            Some(StreamFormat::Obj) => prim::io::FileFormat::Obj,
            Some(StreamFormat::Stl) => prim::io::FileFormat::Stl,
            _ => prim::io::FileFormat::Glb,
        };
        let mut out = std::io::BufWriter::new(std::io::stdout().lock());
        let summary = prim::io::export_primitives_to(&mut out, format, model.primitives(), &options)?;
        std::io::Write::flush(&mut out).context("writing stdout")?;
        if args.json {
            eprintln!("{}", serde_json::to_string(&summary)?);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let format = prim::io::FileFormat::from_path(&args.output).unwrap_or(prim::io::FileFormat::Glb);
    let files = prim::io::export_files(&args.output, format)?;
    let files: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
    prim::io::check_outputs_distinct(&[&args.input], &files)?;
    let summary = super::common::context(
        export_model(&args.output, &model, &options, args.mesh.solid),
        "writing",
        &args.output,
    )?;
    print_summary(&args.output, &summary, args.json)
}
