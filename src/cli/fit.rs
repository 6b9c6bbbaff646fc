//! `prim fit GRID -o OUT.prim`: superquadric fit on a TSDF grid (docs/design.md §6).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Args as ClapArgs, ValueEnum};
use prim::fit::{fit, FitMode, FitOptions};
use prim::io::{write_model, WriteOptions};
use prim::model::Model;
use prim::sdf::read_grid;
use prim::Limits;

/// Arguments of `prim fit`.
#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Input grid: `.npy` with its `.json` sidecar (as `prim tsdf` writes), or a
    /// Marching-Primitives `.csv` grid.
    grid: PathBuf,
    /// Output `.prim` (or `.prim.json`).
    #[arg(short, long)]
    output: PathBuf,
    /// `default` (pruning, canonical parameters, measured best) or `mp`
    /// (Marching-Primitives as released).
    #[arg(long, value_enum, default_value_t = ModeArg::Default)]
    mode: ModeArg,
    /// Override one fit setting, `NAME=VALUE` (repeatable): any field of the
    /// `fit.*` metadata, e.g. `prune_evidence=0.01`, `prune_iou_tolerance=null`,
    /// `lm_iterations=3`, `distance=taubin`. Applied over the mode's preset.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    settings: Vec<String>,
    /// Write the fit report (rounds, regions, timing, settings) as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ModeArg {
    /// The measured-best settings.
    Default,
    /// Marching-Primitives' released defaults.
    Mp,
}

/// Applies `NAME=VALUE` overrides ([`FitOptions::with_setting`]) in order;
/// `flag` names the option in errors.
pub fn apply_settings(mut options: FitOptions, settings: &[String], flag: &str) -> anyhow::Result<FitOptions> {
    for setting in settings {
        let Some((name, value)) = setting.split_once('=') else {
            anyhow::bail!("{flag} expects NAME=VALUE, got `{setting}`");
        };
        options = options
            .with_setting(name.trim(), value.trim())
            .context(flag.to_string())?;
    }
    Ok(options)
}

/// Runs `prim fit`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let grid = read_grid(&args.grid, &Limits::DEFAULT).with_context(|| format!("reading {}", args.grid.display()))?;
    let t_read = t0.elapsed().as_secs_f64();
    let mode = match args.mode {
        ModeArg::Default => FitMode::Default,
        ModeArg::Mp => FitMode::Mp,
    };
    let options = apply_settings(FitOptions::for_mode(mode), &args.settings, "--set")?;
    let result = fit(&grid, &options).context("fitting")?;
    let mut model = Model::new(result.primitives.clone());
    for (k, v) in options.metadata() {
        model.set_metadata(k, v).context("recording the fit settings")?;
    }
    write_model(&args.output, &model, &WriteOptions::DEFAULT)
        .with_context(|| format!("writing {}", args.output.display()))?;
    if let Some(path) = &args.report {
        let text = serde_json::to_string_pretty(&result.report)?;
        prim::io::atomic_write(path, |w| w.write_all(text.as_bytes()).map_err(prim::Error::from))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if args.json {
        let summary = serde_json::json!({
            "grid": args.grid,
            "output": args.output,
            "mode": mode.name(),
            "primitives": result.primitives.len(),
            "accepted": result.report.accepted,
            "pruned": result.report.pruned.len(),
            "rounds": result.report.rounds.len(),
            "seconds": { "read": t_read, "fit": result.report.total_millis / 1e3 },
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !super::common::quiet() {
        eprintln!(
            "{}: {}³ grid → {} primitives ({} accepted, {} pruned, {} rounds), read {:.3} s, fit {:.3} s → {}",
            args.grid.display(),
            grid.n(),
            result.primitives.len(),
            result.report.accepted,
            result.report.pruned.len(),
            result.report.rounds.len(),
            t_read,
            result.report.total_millis / 1e3,
            args.output.display()
        );
    }
    Ok(ExitCode::from(super::EXIT_OK))
}
