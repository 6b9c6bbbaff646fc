//! `prim eval CANDIDATE REFERENCE`: Chamfer, F1, NC and IoU with the conventions of
//! docs/design.md §7, optionally gated by `--min-iou` / `--max-cd` (exit 1 when short).

use anyhow::Context;
use prim::io::FileFormat;
use prim::metrics::{evaluate, tess_options_for, EvalOptions, EvalReport, EvalShape};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Evaluate a candidate (.prim or mesh) against a reference (.prim or mesh).
///
/// Prints CD-L1, CD-L2 ×10³, F1, NC and IoU, and the conventions behind them.
/// Exit 0 ok, 1 a --min-iou / --max-cd gate failed, 2 error.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The candidate: .prim, .prim.json, .obj, .stl, .gltf or .glb.
    pub candidate: PathBuf,
    /// The reference, same choice of formats; it defines the frame.
    pub reference: PathBuf,
    /// Surface samples per side.
    #[arg(long, default_value_t = EvalOptions::DEFAULT_POINTS)]
    pub points: usize,
    /// Seed of the sample streams.
    #[arg(long, default_value_t = EvalOptions::DEFAULT_SEED)]
    pub seed: u64,
    /// F1 thresholds in frame units (reference's longest edge = 1), comma-separated [default: 0.01,0.02,0.05].
    #[arg(long, value_delimiter = ',', value_name = "TAU,...", hide_default_value = true, default_values_t = EvalOptions::DEFAULT_TAUS.to_vec())]
    pub tau: Vec<f64>,
    /// Uniform points in [-0.55, 0.55]^3 for the volumetric IoU.
    #[arg(long, default_value_t = EvalOptions::DEFAULT_IOU_POINTS)]
    pub iou_points: usize,
    /// Sample every primitive's whole surface instead of the outer surface of the union.
    #[arg(long)]
    pub concatenated: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Fail (exit 1) when IoU is below this value, or undefined.
    #[arg(long, value_name = "X")]
    pub min_iou: Option<f64>,
    /// Fail (exit 1) when CD-L2 x 10^3 is above this value (0.5 means 0.5e-3).
    #[arg(long, value_name = "X")]
    pub max_cd: Option<f64>,
    /// Where a .gltf candidate's or reference's buffers may come from.
    #[command(flatten)]
    pub resources: super::args::ResourceArgs,
}

/// One `--min-iou` / `--max-cd` gate and its outcome.
#[derive(Debug, serde::Serialize)]
struct Check {
    /// `"min_iou"` or `"max_cd"`.
    name: &'static str,
    /// The figure the gate reads.
    figure: &'static str,
    /// The threshold given.
    threshold: f64,
    /// The figure's value (`null` for an undefined IoU).
    value: Option<f64>,
    passed: bool,
}

#[derive(serde::Serialize)]
struct Output<'a> {
    candidate: &'a Path,
    reference: &'a Path,
    #[serde(flatten)]
    report: &'a EvalReport,
    checks: &'a [Check],
}

/// Reads a `.prim` / `.prim.json` as primitives or anything else as a mesh.
fn load(path: &Path, resources: &super::args::ResourceArgs) -> anyhow::Result<EvalShape<'static>> {
    match FileFormat::from_path(path) {
        Some(f) if f.is_prim() => {
            let model = prim::io::read_model(path).with_context(|| format!("reading {}", path.display()))?;
            EvalShape::from_solid(model.solid(), &tess_options_for(model.primitives()))
                .with_context(|| format!("evaluating {}", path.display()))
        }
        _ => {
            let read = resources
                .read_mesh(path)
                .with_context(|| format!("reading {}", path.display()))?;
            for w in &read.warnings {
                eprintln!("warning: {}: {w}", path.display());
            }
            EvalShape::from_mesh(read.mesh).with_context(|| format!("evaluating {}", path.display()))
        }
    }
}

fn gates(args: &Args, report: &EvalReport) -> anyhow::Result<Vec<Check>> {
    let mut checks = Vec::new();
    if let Some(t) = args.min_iou {
        anyhow::ensure!(t.is_finite(), "--min-iou {t} is not a finite number");
        checks.push(Check {
            name: "min_iou",
            figure: "iou",
            threshold: t,
            value: report.iou,
            passed: report.iou.is_some_and(|v| v >= t),
        });
    }
    if let Some(t) = args.max_cd {
        anyhow::ensure!(t.is_finite(), "--max-cd {t} is not a finite number");
        checks.push(Check {
            name: "max_cd",
            figure: "cd_l2_x1e3",
            threshold: t,
            value: Some(report.cd_l2_x1e3),
            passed: report.cd_l2_x1e3 <= t,
        });
    }
    Ok(checks)
}

/// Runs `prim eval`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let args = &args;
    let opts = EvalOptions::DEFAULT
        .with_points(args.points)
        .with_seed(args.seed)
        .with_iou_points(args.iou_points)
        .with_concatenated(args.concatenated)
        .with_taus(args.tau.clone());
    opts.validate()?;
    let candidate = load(&args.candidate, &args.resources)?;
    let reference = load(&args.reference, &args.resources)?;
    let report = evaluate(&candidate, &reference, &opts)?;
    let checks = gates(args, &report)?;
    if args.json {
        let out = Output {
            candidate: &args.candidate,
            reference: &args.reference,
            report: &report,
            checks: &checks,
        };
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!("candidate      {}", args.candidate.display());
        println!("reference      {}", args.reference.display());
        println!("{report}");
    }
    let mut failed = false;
    for c in checks.iter().filter(|c| !c.passed) {
        failed = true;
        let value = c.value.map_or("undefined".to_string(), |v| format!("{v:.6}"));
        match c.name {
            "min_iou" => eprintln!("check failed: IoU {value} is below --min-iou {}", c.threshold),
            _ => eprintln!("check failed: CD-L2 x1e3 {value} is above --max-cd {}", c.threshold),
        }
    }
    Ok(ExitCode::from(if failed {
        crate::cli::EXIT_CHECK_FAILED
    } else {
        crate::cli::EXIT_OK
    }))
}
