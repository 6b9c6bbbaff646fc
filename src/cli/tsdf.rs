//! `prim tsdf MESH -o GRID.npy`: mesh → TSDF grid file (docs/design.md §5).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, ValueEnum};
use prim::sdf::{compute_tsdf_with_progress, write_grid, GridFormat, TsdfOptions};

/// Arguments of `prim tsdf`.
#[derive(Args, Debug)]
pub struct TsdfArgs {
    /// Input mesh (OBJ, STL, glTF, GLB).
    mesh: PathBuf,
    /// Output grid: `.npy` (with a `.json` sidecar beside it) or `.csv`.
    #[arg(short, long)]
    output: PathBuf,
    /// Grid points per axis, N (the grid is linspace(−1, 1, N) per axis).
    #[arg(long, default_value_t = TsdfOptions::DEFAULT_RESOLUTION)]
    resolution: usize,
    /// Truncation distance in voxel spacings.
    #[arg(long, default_value_t = TsdfOptions::DEFAULT_TRUNCATION_VOXELS)]
    truncation: f64,
    /// Output format; by default from the extension (`.csv` → mp-csv, else npy).
    #[arg(long, value_enum)]
    format: Option<FormatArg>,
    /// Print a JSON report on stdout.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    resources: super::args::ResourceArgs,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum FormatArg {
    /// float32 .npy plus GRID.json sidecar.
    Npy,
    /// Marching-Primitives CSV grid.
    MpCsv,
}

/// Runs `prim tsdf`.
pub fn run(args: TsdfArgs) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let sidecar = prim::sdf::sidecar_path(&args.output);
    let csv_ext = args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let npy = !matches!(args.format, Some(FormatArg::MpCsv)) && (args.format.is_some() || !csv_ext);
    let outputs: Vec<&std::path::Path> = if npy {
        vec![&args.output, &sidecar]
    } else {
        vec![&args.output]
    };
    prim::io::check_outputs_distinct(&[&args.mesh], &outputs)?;
    let read = args
        .resources
        .read_mesh(&args.mesh)
        .with_context(|| format!("reading {}", args.mesh.display()))?;
    let resources: Vec<&std::path::Path> = read.resources.iter().map(PathBuf::as_path).collect();
    prim::io::check_outputs_distinct(&resources, &outputs)?;
    let mut warnings: Vec<String> = read.warnings.iter().map(|w| w.to_string()).collect();
    // spec-free but documented: the TSDF takes inside as |winding number| ≥ ½,
    // so an inward-wound mesh still has an inside; say so, it is usually a bug upstream.
    if read.mesh.signed_volume() < 0.0 {
        warnings.push(format!(
            "the mesh is wound inward (signed volume {:.4e} < 0); inside is taken as |winding number| ≥ ½",
            read.mesh.signed_volume()
        ));
    }
    let t_read = t0.elapsed().as_secs_f64();
    if !args.json {
        for w in &warnings {
            eprintln!("warning: {w}");
        }
    }
    let options = TsdfOptions::DEFAULT
        .with_resolution(args.resolution)
        .with_truncation_voxels(args.truncation);
    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(args.resolution as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("tsdf {bar:40} {pos}/{len} slabs {elapsed}") {
            b.set_style(style);
        }
        Some(b)
    } else {
        None
    };
    let t1 = Instant::now();
    let tsdf = compute_tsdf_with_progress(&read.mesh, &options, &|done, _| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
    })
    .context("computing the TSDF")?;
    let t_tsdf = t1.elapsed().as_secs_f64();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let format = match args.format {
        Some(FormatArg::Npy) => GridFormat::Npy,
        Some(FormatArg::MpCsv) => GridFormat::MpCsv,
        None if args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) => GridFormat::MpCsv,
        None => GridFormat::Npy,
    };
    write_grid(&args.output, &tsdf, format).with_context(|| format!("writing {}", args.output.display()))?;
    let inside = tsdf.values().iter().filter(|&&v| v < 0.0).count();
    if args.json {
        let report = serde_json::json!({
            "mesh": args.mesh,
            "triangles": read.mesh.triangle_count(),
            "warnings": warnings,
            "output": args.output,
            "sidecar": matches!(format, GridFormat::Npy).then(|| prim::sdf::sidecar_path(&args.output)),
            "format": match format { GridFormat::MpCsv => "mp-csv", _ => "npy" },
            "grid": { "n": tsdf.n(), "range": [tsdf.lo(), tsdf.hi()], "spacing": tsdf.spacing() },
            "truncation": tsdf.truncation(),
            "normalization": tsdf.normalization(),
            "inside_voxels": inside,
            "seconds": { "read": t_read, "tsdf": t_tsdf },
        });
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if !super::common::quiet() {
        eprintln!(
            "{}: {} triangles → {}³ grid, {} voxels inside, read {:.3} s, tsdf {:.3} s → {}",
            args.mesh.display(),
            read.mesh.triangle_count(),
            tsdf.n(),
            inside,
            t_read,
            t_tsdf,
            args.output.display()
        );
    }
    Ok(ExitCode::from(super::EXIT_OK))
}
