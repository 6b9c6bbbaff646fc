//! `prim import MESH -o OUT.prim`: mesh → TSDF → fit → match → `.prim`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use prim::fit::FitOptions;
use prim::import::{describe_counts, fidelity, import_mesh, ImportOptions, Stage};
use prim::io::{read_mesh, write_model, MeshReadOptions, WriteOptions};
use prim::metrics::EvalOptions;
use prim::model::{Model, RecordStorage};
use prim::sdf::TsdfOptions;

/// Arguments of `prim import`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input mesh (OBJ, STL, glTF, GLB).
    mesh: PathBuf,
    /// Output `.prim` (or `.prim.json`).
    #[arg(short, long)]
    output: PathBuf,
    /// TSDF grid points per axis.
    #[arg(long, default_value_t = TsdfOptions::DEFAULT_RESOLUTION)]
    resolution: usize,
    /// Fit mode: `default` (measured best) or `mp` (Marching-Primitives as published).
    #[arg(long, value_enum, default_value_t = ModeArg::Default)]
    mode: ModeArg,
    /// Override one fit setting over the mode's preset, `NAME=VALUE`
    /// (repeatable; the names and values of `prim fit --set`).
    #[arg(long = "fit-set", value_name = "NAME=VALUE")]
    fit_settings: Vec<String>,
    /// Keep the raw superquadrics (type 0) instead of matching the nine types.
    #[arg(long)]
    raw: bool,
    /// After matching, drop primitives of which less than this share of their
    /// own volume is covered by no other (0 turns the post-match prune off).
    #[arg(long, value_name = "SHARE", default_value_t = ImportOptions::DEFAULT.prune_after_match)]
    prune_after_match: f64,
    /// Then drop primitives whose removal raises the union's misfit to the
    /// TSDF by no more than this share of it (0: only removals that do not
    /// worsen the fit).
    #[arg(long, value_name = "SHARE", default_value_t = ImportOptions::DEFAULT.prune_by_evidence.unwrap_or(0.0), conflicts_with = "no_evidence_prune")]
    evidence_tolerance: f64,
    /// Turn the evidence prune off.
    #[arg(long)]
    no_evidence_prune: bool,
    /// Skip the refit of the matched primitives against the whole union's
    /// misfit to the TSDF.
    #[arg(long)]
    no_union_refit: bool,
    /// Keep the fit's own prunes when matching (by default the fit runs
    /// unpruned and the matching stage prunes; `--raw` always prunes in the fit).
    #[arg(long)]
    prune_in_fit: bool,
    /// Keep at most K primitives (the largest by volume).
    #[arg(long, value_name = "K")]
    max_primitives: Option<usize>,
    /// Measure the result against the input mesh (`prim eval` conventions) and
    /// store the figures in the metadata (`fidelity.*`).
    #[arg(long)]
    eval: bool,
    /// Store the records deflate-compressed.
    #[arg(long)]
    compress: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum ModeArg {
    Default,
    Mp,
}

/// Options shared by `prim import` and `prim convert MESH OUT.prim`.
pub struct ImportSettings {
    /// Library options.
    pub options: ImportOptions,
    /// Evaluate against the input and store `fidelity.*`.
    pub eval: bool,
    /// Record storage of the written `.prim`.
    pub storage: RecordStorage,
}

impl ImportSettings {
    /// The defaults of `prim import`.
    pub fn defaults() -> ImportSettings {
        ImportSettings {
            options: ImportOptions::DEFAULT,
            eval: false,
            storage: RecordStorage::Plain,
        }
    }
}

/// Prints the end-of-import summary (or nothing with `json`).
pub fn report(summary: &Summary, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(summary)?);
    } else {
        print_summary(summary);
    }
    Ok(())
}

/// Runs `prim import`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut options = ImportOptions::DEFAULT;
    options.tsdf = options.tsdf.with_resolution(args.resolution);
    options.fit = match args.mode {
        ModeArg::Default => FitOptions::DEFAULT,
        ModeArg::Mp => FitOptions::MP,
    };
    options.fit = super::fit::apply_settings(options.fit, &args.fit_settings, "--fit-set")?;
    options.raw = args.raw;
    options.max_primitives = args.max_primitives;
    if !(args.prune_after_match.is_finite() && (0.0..1.0).contains(&args.prune_after_match)) {
        anyhow::bail!("--prune-after-match must be in [0, 1), got {}", args.prune_after_match);
    }
    options.prune_after_match = args.prune_after_match;
    if !(args.evidence_tolerance.is_finite() && args.evidence_tolerance >= 0.0) {
        anyhow::bail!("--evidence-tolerance must be ≥ 0, got {}", args.evidence_tolerance);
    }
    options.prune_by_evidence = (!args.no_evidence_prune).then_some(args.evidence_tolerance);
    options.refine_union = !args.no_union_refit;
    options.prune_in_fit = args.prune_in_fit;
    let settings = ImportSettings {
        options,
        eval: args.eval,
        storage: if args.compress {
            RecordStorage::Deflate
        } else {
            RecordStorage::Plain
        },
    };
    let (_, summary) = import_file(&args.mesh, Some(&args.output), &settings, !args.json)?;
    report(&summary, args.json)?;
    Ok(ExitCode::SUCCESS)
}

/// What an import did, for the summary and `--json`.
#[derive(serde::Serialize)]
pub struct Summary {
    input: String,
    pub(crate) output: String,
    triangles: usize,
    primitives: usize,
    per_type: std::collections::BTreeMap<String, usize>,
    bytes: u64,
    seconds: std::collections::BTreeMap<String, f64>,
    fidelity: std::collections::BTreeMap<String, String>,
    matching: Vec<prim::import::MatchRecord>,
}

/// Reads `mesh` and imports it; writes `output` atomically when given; shows
/// progress on a terminal when `interactive`.
pub fn import_file(
    mesh: &Path,
    output: Option<&Path>,
    settings: &ImportSettings,
    interactive: bool,
) -> anyhow::Result<(Model, Summary)> {
    let t0 = Instant::now();
    let bytes = std::fs::read(mesh).with_context(|| format!("reading {}", mesh.display()))?;
    let read = read_mesh(mesh, &MeshReadOptions::DEFAULT).with_context(|| format!("reading {}", mesh.display()))?;
    if interactive {
        for w in &read.warnings {
            eprintln!("warning: {w}");
        }
    }
    let t_read = t0.elapsed().as_secs_f64();
    let bar = (interactive && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(1);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{msg:8} {bar:40} {pos}/{len} {elapsed}") {
            b.set_style(style);
        }
        b
    });
    let progress = |stage: Stage, done: usize, total: usize| {
        if let Some(b) = &bar {
            let msg = match stage {
                Stage::Tsdf => "tsdf",
                Stage::Fit => "fit",
                Stage::Match => "match",
            };
            b.set_message(msg);
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    };
    let mut import = import_mesh(&read.mesh, &settings.options, &progress)
        .with_context(|| format!("importing {}", mesh.display()))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let model = &mut import.model;
    let name = mesh
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    for (k, v) in prim::import::source_metadata(&name, &bytes, read.mesh.triangle_count()) {
        model.set_metadata(k, v)?;
    }
    let mut t_eval = 0.0;
    let mut figures = std::collections::BTreeMap::new();
    if settings.eval {
        let te = Instant::now();
        let (_, entries) = fidelity(model.primitives(), &read.mesh, &EvalOptions::DEFAULT)
            .with_context(|| format!("evaluating against {}", mesh.display()))?;
        for (k, v) in entries {
            model.set_metadata(k.clone(), v.clone())?;
            figures.insert(k, v);
        }
        t_eval = te.elapsed().as_secs_f64();
    }
    model.set_storage(settings.storage);
    let written = match output {
        Some(out) => {
            write_model(out, model, &WriteOptions::DEFAULT).with_context(|| format!("writing {}", out.display()))?;
            std::fs::metadata(out).map(|m| m.len()).unwrap_or(0)
        }
        None => 0,
    };
    let counts = model.count_by_type();
    let per_type = prim::model::PrimType::ALL
        .iter()
        .filter(|t| counts[t.code() as usize] > 0)
        .map(|t| (t.name().to_string(), counts[t.code() as usize]))
        .collect();
    let seconds = [
        ("read", t_read),
        ("tsdf", import.seconds.tsdf),
        ("fit", import.seconds.fit),
        ("match", import.seconds.matching),
        ("eval", t_eval),
        ("total", t0.elapsed().as_secs_f64()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    let summary = Summary {
        input: mesh.display().to_string(),
        output: output.map(|o| o.display().to_string()).unwrap_or_default(),
        triangles: read.mesh.triangle_count(),
        primitives: model.len(),
        per_type,
        bytes: written,
        seconds,
        fidelity: figures,
        matching: import.matching,
    };
    Ok((import.model, summary))
}

fn print_summary(s: &Summary) {
    let mut counts = [0usize; 10];
    for (name, n) in &s.per_type {
        if let Some(t) = prim::model::PrimType::from_name(name) {
            counts[t.code() as usize] = *n;
        }
    }
    println!(
        "{} ({} triangles) -> {}: {} primitive(s): {}; {} bytes",
        s.input,
        s.triangles,
        s.output,
        s.primitives,
        describe_counts(&counts),
        s.bytes
    );
    let secs: Vec<String> = s.seconds.iter().map(|(k, v)| format!("{k} {v:.3}")).collect();
    println!("seconds: {}", secs.join(", "));
    if !s.fidelity.is_empty() {
        let f: Vec<String> = s.fidelity.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        println!("fidelity: {}", f.join(", "));
    }
}
