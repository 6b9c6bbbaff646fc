//! `prim fuse transforms.json -o GRID.npy`: multi-view depth maps + cameras →
//! TSDF grid (`docs/depth.md`), and `prim render-depth MESH -o DIR`, which
//! writes such views from a mesh.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, ValueEnum};
use prim::io::views::{read_views, read_views_in, write_views, DepthEncoding, DepthKind, View, ViewsOptions};
use prim::render::depth::{png_depth_scale, render_depth_views, DepthViewsOptions};
use prim::sdf::{fuse_views, write_grid, FuseOptions, FuseReport, GridFormat, Tsdf};

/// How `--depth-kind` is spelled.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq, Default)]
pub enum DepthKindArg {
    /// z-depth along the optical axis (nerfstudio, Open3D).
    #[default]
    Z,
    /// Length of the pixel's ray from the camera centre.
    Ray,
}

/// The view-reading and fusion flags shared by `prim fuse` and `prim import transforms.json`.
#[derive(Args, Debug, Clone, Default)]
pub struct FuseFlags {
    /// Depth of one unit of a 16-bit PNG sample, in the poses' units (default: the file's
    /// `depth_unit_scale_factor` or `integer_depth_scale`, else 0.001).
    #[arg(long)]
    pub depth_scale: Option<f64>,
    /// What a depth sample measures.
    #[arg(long, value_enum, default_value = "z")]
    pub depth_kind: DepthKindArg,
}

impl FuseFlags {
    /// Reads the views of `path` with these flags, the depth maps where
    /// `resources` allows.
    pub fn read(&self, path: &Path, resources: &super::args::ResourceArgs) -> anyhow::Result<Vec<View>> {
        let mut opts = ViewsOptions::DEFAULT;
        opts.allow_outside_resources = resources.allow_outside_resources;
        opts.depth_scale = self.depth_scale;
        opts.depth_kind = match self.depth_kind {
            DepthKindArg::Z => DepthKind::ZDepth,
            DepthKindArg::Ray => DepthKind::RayLength,
        };
        match &resources.resource_root {
            Some(root) => read_views_in(path, root, &opts),
            None => read_views(path, &opts),
        }
        .with_context(|| format!("reading {}", path.display()))
    }
}

/// True for a path that names multi-view input (`*.json` that is not `.prim.json`).
pub fn is_views_path(path: &Path) -> bool {
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    name.ends_with(".json") && !name.ends_with(".prim.json")
}

/// Fuses views with a progress bar on a terminal.
pub fn fuse_with_progress(views: &[View], opts: &FuseOptions) -> anyhow::Result<(Tsdf, FuseReport)> {
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(opts.resolution as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("fuse {bar:40} {pos}/{len} slabs {elapsed}") {
            b.set_style(style);
        }
        b
    });
    let out = fuse_views(views, opts, &|done, _| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
    })
    .context("fusing the depth maps")?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    Ok(out)
}

/// Arguments of `prim fuse`.
#[derive(Args, Debug)]
pub struct FuseArgs {
    /// `transforms.json` (nerfstudio / instant-ngp convention) naming the depth maps.
    views: PathBuf,
    /// Output grid: `.npy` (with a `.json` sidecar beside it) or `.csv`.
    #[arg(short, long)]
    output: PathBuf,
    /// Grid points per axis, N.
    #[arg(long, default_value_t = FuseOptions::DEFAULT.resolution)]
    resolution: usize,
    /// Truncation distance in voxel spacings.
    #[arg(long, default_value_t = FuseOptions::DEFAULT.truncation_voxels)]
    truncation: f64,
    #[command(flatten)]
    flags: FuseFlags,
    /// Print a JSON report on stdout.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    resources: super::args::ResourceArgs,
}

/// Runs `prim fuse`.
pub fn run(args: FuseArgs) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let views = args.flags.read(&args.views, &args.resources)?;
    let t_read = t0.elapsed().as_secs_f64();
    let opts = FuseOptions::DEFAULT
        .with_resolution(args.resolution)
        .with_truncation_voxels(args.truncation);
    let t1 = Instant::now();
    let (tsdf, report) = fuse_with_progress(&views, &opts)?;
    let t_fuse = t1.elapsed().as_secs_f64();
    let format = if args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
        GridFormat::MpCsv
    } else {
        GridFormat::Npy
    };
    write_grid(&args.output, &tsdf, format).with_context(|| format!("writing {}", args.output.display()))?;
    if args.json {
        let out = serde_json::json!({
            "views": args.views,
            "output": args.output,
            "report": report,
            "grid": { "n": tsdf.n(), "range": [tsdf.lo(), tsdf.hi()], "spacing": tsdf.spacing() },
            "truncation": tsdf.truncation(),
            "normalization": tsdf.normalization(),
            "seconds": { "read": t_read, "fuse": t_fuse },
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        eprintln!(
            "{}: {} views, {} depth samples → {}³ grid, {} voxels inside, {} unseen; read {:.3} s, fuse {:.3} s → {}",
            args.views.display(),
            report.views,
            report.measured_pixels,
            tsdf.n(),
            report.inside_voxels,
            report.unknown_voxels,
            t_read,
            t_fuse,
            args.output.display()
        );
    }
    Ok(ExitCode::from(super::EXIT_OK))
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum DepthFormatArg {
    /// 16-bit PNG with `depth_unit_scale_factor` in transforms.json.
    Png,
    /// float32 .npy in the mesh's units.
    Npy,
}

/// Arguments of `prim render-depth`.
#[derive(Args, Debug)]
pub struct RenderDepthArgs {
    /// Input mesh (OBJ, STL, glTF, GLB).
    mesh: PathBuf,
    /// Output folder: `transforms.json`, `depth/`, `mask/`.
    #[arg(short, long)]
    output: PathBuf,
    /// Number of views (48 = 8 azimuths × 6 elevations; other counts on a Fibonacci spiral).
    #[arg(long, default_value_t = DepthViewsOptions::DEFAULT.views)]
    views: usize,
    /// Image side in pixels.
    #[arg(long, default_value_t = DepthViewsOptions::DEFAULT.size)]
    size: u32,
    /// Depth file format.
    #[arg(long, value_enum, default_value = "png")]
    format: DepthFormatArg,
    /// Do not write object masks.
    #[arg(long)]
    no_mask: bool,
    /// Print a JSON report on stdout.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    resources: super::args::ResourceArgs,
}

/// Runs `prim render-depth`.
pub fn run_render_depth(args: RenderDepthArgs) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let read = args
        .resources
        .read_mesh(&args.mesh)
        .with_context(|| format!("reading {}", args.mesh.display()))?;
    let mut opts = DepthViewsOptions::DEFAULT;
    opts.views = args.views;
    opts.size = args.size;
    opts.masks = !args.no_mask;
    let views = render_depth_views(&read.mesh, &opts).context("rendering depth maps")?;
    let encoding = match args.format {
        DepthFormatArg::Npy => DepthEncoding::Npy,
        DepthFormatArg::Png => DepthEncoding::Png16 {
            scale: png_depth_scale(&views),
        },
    };
    let files =
        write_views(&args.output, &views, encoding).with_context(|| format!("writing {}", args.output.display()))?;
    let seconds = t0.elapsed().as_secs_f64();
    if args.json {
        let out = serde_json::json!({
            "mesh": args.mesh,
            "output": args.output,
            "views": views.len(),
            "size": args.size,
            "files": files.len(),
            "depth_unit_scale_factor": match encoding { DepthEncoding::Png16 { scale } => Some(scale), DepthEncoding::Npy => None },
            "seconds": seconds,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        eprintln!(
            "{}: {} views of {}² pixels → {} ({} files, {:.3} s)",
            args.mesh.display(),
            views.len(),
            args.size,
            args.output.join("transforms.json").display(),
            files.len(),
            seconds
        );
    }
    Ok(ExitCode::from(super::EXIT_OK))
}
