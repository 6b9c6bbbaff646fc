//! `prim import MESH -o OUT.prim`: mesh → TSDF → fit → match → `.prim`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use super::common::{self, OutputKind};
use anyhow::Context;
use prim::fit::FitOptions;
use prim::import::{describe_counts, fidelity, import_mesh_with_groups, ImportOptions, Stage};
use prim::io::{read_mesh_bytes, write_model, WriteOptions};
use prim::metrics::EvalOptions;
use prim::model::{Model, RecordStorage};

/// Arguments of `prim import`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input mesh (OBJ, STL, glTF, GLB; `-` reads stdin), or a
    /// `transforms.json` of depth maps and cameras (fused as `prim fuse`
    /// does, docs/depth.md); several files or folders make a batch
    /// (docs/archive.md).
    #[arg(value_name = "MESH", required_unless_present = "list")]
    inputs: Vec<PathBuf>,
    /// Output `.prim` (or `.prim.json`; `-` writes a binary `.prim` to
    /// stdout); the output folder of a batch.
    #[arg(short, long)]
    output: PathBuf,
    /// TSDF grid points per axis, the same for every part (by default each
    /// part's grid starts at 100 and is refined for thin parts, up to
    /// `--max-resolution`).
    #[arg(long, value_name = "N")]
    resolution: Option<usize>,
    /// Cap of the resolution that adapts to each part's thickness.
    #[arg(long, value_name = "N", default_value_t = ImportOptions::DEFAULT.max_resolution.unwrap_or(160), conflicts_with = "resolution")]
    max_resolution: usize,
    /// Fit the whole mesh on one grid instead of splitting it into parts.
    #[arg(long)]
    no_parts: bool,
    /// Ignore the file's objects, groups and nodes when splitting into
    /// parts (by default they split a triangle soup and guide the part cap,
    /// docs/import.md).
    #[arg(long)]
    no_hints: bool,
    /// Fit every part, also those that are translated copies of an earlier
    /// part (by default a copy takes the earlier part's fit, moved).
    #[arg(long)]
    no_copies: bool,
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
    /// [default: 0.02]
    #[arg(long, value_name = "SHARE", conflicts_with = "raw")]
    prune_after_match: Option<f64>,
    /// Then drop primitives whose removal raises the union's misfit to the
    /// TSDF by no more than this share of it (0: only removals that do not
    /// worsen the fit).
    #[arg(long, value_name = "SHARE", default_value_t = ImportOptions::DEFAULT.prune_by_evidence.unwrap_or(0.0), conflicts_with_all = ["no_evidence_prune", "raw"])]
    evidence_tolerance: f64,
    /// Turn the evidence prune off.
    #[arg(long, conflicts_with = "raw")]
    no_evidence_prune: bool,
    /// Merge touching primitives into one while the union's misfit to the
    /// TSDF rises by at most this share of it (off by default).
    #[arg(long, value_name = "SHARE")]
    merge_tolerance: Option<f64>,
    /// Keep primitives that cover empty space (no stray rule).
    #[arg(long)]
    no_strays: bool,
    /// Try each concave part as a difference of primitives (format 1.1
    /// negatives), kept where smaller at no worse voxel IoU.
    #[arg(long, conflicts_with = "raw")]
    subtract: bool,
    /// Keep every part a union (the default; overrides `--subtract`).
    #[arg(long)]
    no_subtract: bool,
    /// The stray rule's bound, `SHARE,VOXELS`: a primitive may have at most
    /// this share of its volume, and its surface at most this many voxels,
    /// outside the shape (default 0.1,inf: no depth bound).
    #[arg(long, value_name = "SHARE,VOXELS", conflicts_with = "no_strays")]
    stray_bound: Option<String>,
    /// Skip the refit of the matched primitives against the whole union's
    /// misfit to the TSDF.
    #[arg(long, conflicts_with = "raw")]
    no_union_refit: bool,
    /// Keep the fit's own prunes when matching (by default the fit runs
    /// unpruned and the matching stage prunes; `--raw` always prunes in the fit).
    #[arg(long, conflicts_with = "raw")]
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
    #[command(flatten)]
    batch: super::batch::BatchArgs,
    #[command(flatten)]
    views: super::fuse::FuseFlags,
    #[command(flatten)]
    resources: super::args::ResourceArgs,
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
    /// How a `transforms.json` input's depth maps are read.
    pub views: super::fuse::FuseFlags,
    /// Where a `.gltf` input's buffers may come from.
    pub resources: super::args::ResourceArgs,
}

impl ImportSettings {
    /// The defaults of `prim import`.
    pub fn defaults() -> ImportSettings {
        ImportSettings {
            options: ImportOptions::DEFAULT,
            eval: false,
            storage: RecordStorage::Plain,
            views: super::fuse::FuseFlags::default(),
            resources: super::args::ResourceArgs::default(),
        }
    }
}

/// Prints the end-of-import summary (or nothing with `json`).
/// With the `.prim` on stdout (`-o -`) the summary goes to stderr.
pub fn report(summary: &Summary, json: bool) -> anyhow::Result<()> {
    let text = if json {
        serde_json::to_string_pretty(summary)?
    } else if common::quiet() {
        return Ok(());
    } else {
        summary_text(summary)
    };
    if summary.output == "-" {
        eprintln!("{text}");
    } else {
        println!("{text}");
    }
    Ok(())
}

/// Runs `prim import`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let batch = super::batch::is_batch(&args.inputs, &args.output, &args.batch);
    if !batch {
        common::check_output("-o", &args.output, OutputKind::Prim, true)?;
    }
    let mut options = ImportOptions::DEFAULT;
    match args.resolution {
        Some(n) => {
            options.tsdf = options.tsdf.with_resolution(n);
            options.max_resolution = None;
        }
        None => options.max_resolution = Some(args.max_resolution),
    }
    options.split_parts = !args.no_parts;
    options.hints = !args.no_hints;
    options.copies = !args.no_copies;
    options.fit = match args.mode {
        ModeArg::Default => FitOptions::DEFAULT,
        ModeArg::Mp => FitOptions::MP,
    };
    options.fit = super::fit::apply_settings(options.fit, &args.fit_settings, "--fit-set")?;
    options.raw = args.raw;
    options.max_primitives = args.max_primitives;
    let prune_after_match = args
        .prune_after_match
        .unwrap_or(ImportOptions::DEFAULT.prune_after_match);
    if !(prune_after_match.is_finite() && (0.0..1.0).contains(&prune_after_match)) {
        anyhow::bail!("--prune-after-match must be in [0, 1), got {prune_after_match}");
    }
    options.prune_after_match = prune_after_match;
    if !(args.evidence_tolerance.is_finite() && args.evidence_tolerance >= 0.0) {
        anyhow::bail!("--evidence-tolerance must be ≥ 0, got {}", args.evidence_tolerance);
    }
    options.prune_by_evidence = (!args.no_evidence_prune).then_some(args.evidence_tolerance);
    if let Some(t) = args.merge_tolerance {
        if !(t.is_finite() && t >= 0.0) {
            anyhow::bail!("--merge-tolerance must be ≥ 0, got {t}");
        }
        options.merge_tolerance = Some(t);
    }
    if args.no_strays {
        options.strays = None;
    }
    if args.subtract {
        options.subtract = Some(prim::import::SubtractOptions::DEFAULT);
    }
    if args.no_subtract {
        options.subtract = None;
    }
    if let Some(b) = &args.stray_bound {
        let parsed = b
            .split_once(',')
            .and_then(|(a, d)| Some((a.trim().parse::<f64>().ok()?, d.trim().parse::<f64>().ok()?)));
        match parsed {
            Some((share, depth)) if (0.0..=1.0).contains(&share) && depth >= 0.0 => {
                options.strays = Some(prim::import::StrayBound {
                    outside_share: share,
                    depth,
                });
            }
            _ => anyhow::bail!(
                "--stray-bound takes SHARE,VOXELS with SHARE in [0, 1] and VOXELS ≥ 0 (inf: no depth bound), got {b:?}"
            ),
        }
    }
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
        views: args.views,
        resources: args.resources,
    };
    if batch {
        return super::batch::run(args.inputs, &args.output, settings, &args.batch, args.json);
    }
    super::batch::check_single(&args.batch)?;
    let (_, summary) = import_file(
        &args.inputs[0],
        Some(&args.output),
        &settings,
        !args.json && !common::quiet(),
    )?;
    report(&summary, args.json)?;
    Ok(ExitCode::SUCCESS)
}

/// What an import did, for the summary and `--json`.
#[derive(serde::Serialize)]
pub struct Summary {
    input: String,
    pub(crate) output: String,
    /// Bytes written (0 when nothing was).
    triangles: usize,
    primitives: usize,
    per_type: std::collections::BTreeMap<String, usize>,
    pub(crate) bytes: u64,
    seconds: std::collections::BTreeMap<String, f64>,
    /// Wall seconds of every pipeline stage, in pipeline order.
    stages: Vec<(String, f64)>,
    fidelity: std::collections::BTreeMap<String, String>,
    parts: Vec<prim::import::PartReport>,
    matching: Vec<prim::import::MatchRecord>,
    merge: prim::import::merge::MergeReport,
    strays: Vec<prim::import::StrayRecord>,
    subtract: Vec<prim::import::SubtractRecord>,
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
    let views_input = super::fuse::is_views_path(mesh);
    if views_input && settings.eval {
        anyhow::bail!(
            "--eval needs a reference mesh and {} holds depth maps; run `prim eval OUT.prim MESH` against the mesh they show",
            mesh.display()
        );
    }
    // Bounded like every input: a link to /dev/zero named transforms.json is refused.
    let read_bytes = |path: &Path| common::context(prim::io::read_input(path, &prim::Limits::DEFAULT), "reading", path);
    let (read, bytes) = if views_input {
        let bytes = read_bytes(mesh)?;
        (None, bytes)
    } else if common::is_dash(mesh) {
        let bytes = common::read_stdin()?;
        let format = prim::io::guess_format(&bytes)
            .ok_or_else(|| anyhow::anyhow!("reading stdin: not a mesh format prim reads (OBJ, STL, glTF, GLB)"))?;
        let read =
            read_mesh_bytes(&bytes, format, None, &settings.resources.read_options()).context("reading stdin")?;
        (Some(read), bytes)
    } else {
        let read = common::context(settings.resources.read_mesh(mesh), "reading", mesh)?;
        let bytes = read_bytes(mesh)?;
        (Some(read), bytes)
    };
    if let (true, Some(read)) = (interactive, &read) {
        for w in &read.warnings {
            common::warn(w);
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
    let imported = match &read {
        Some(read) => import_mesh_with_groups(&read.mesh, &read.groups, &settings.options, &progress),
        None => {
            let views = settings.views.read(mesh, &settings.resources)?;
            let tf = Instant::now();
            let fuse = prim::sdf::FuseOptions::DEFAULT
                .with_resolution(settings.options.tsdf.resolution)
                .with_truncation_voxels(settings.options.tsdf.truncation_voxels);
            let (grid, _) = common::context(
                prim::sdf::fuse_views(&views, &fuse, &|d, t| progress(Stage::Tsdf, d, t)),
                "fusing the depth maps of",
                mesh,
            )?;
            let t_fuse = tf.elapsed().as_secs_f64();
            prim::import::import_grid(grid, &settings.options, &progress).map(|mut i| {
                i.seconds.tsdf = t_fuse;
                i
            })
        }
    };
    let mut import = common::context(imported, "importing", mesh)?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let model = &mut import.model;
    let triangles = read.as_ref().map_or(0, |r| r.mesh.triangle_count());
    stamp_source(model, mesh, &bytes, triangles)?;
    if read.is_none() {
        model.set_metadata("source.kind", "depth views")?;
    }
    let mut t_eval = None;
    let mut figures = std::collections::BTreeMap::new();
    if settings.eval && model.is_empty() {
        // Nothing to measure: the same file as without --eval, and a warning.
        common::warn(format_args!(
            "{}: no primitive, so no fidelity to measure (--eval ignored)",
            mesh.display()
        ));
    } else if let (true, Some(read)) = (settings.eval, &read) {
        let te = Instant::now();
        let (_, entries) = fidelity(model, &read.mesh, &EvalOptions::DEFAULT)
            .with_context(|| format!("evaluating against {}", mesh.display()))?;
        for (k, v) in entries {
            model.set_metadata(k.clone(), v.clone())?;
            figures.insert(k, v);
        }
        t_eval = Some(te.elapsed().as_secs_f64());
    }
    model.set_storage(settings.storage);
    let written = match output {
        Some(out) if common::is_dash(out) => {
            let bytes = prim::format::to_vec(model, &WriteOptions::DEFAULT).context("encoding the .prim")?;
            common::write_stdout(&bytes)?;
            bytes.len() as u64
        }
        Some(out) => {
            common::context(write_model(out, model, &WriteOptions::DEFAULT), "writing", out)?;
            common::file_size(out)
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
    ]
    .into_iter()
    .chain(t_eval.map(|t| ("eval", t)))
    .chain([("total", t0.elapsed().as_secs_f64())])
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    let summary = Summary {
        input: mesh.display().to_string(),
        output: output.map(|o| o.display().to_string()).unwrap_or_default(),
        triangles,
        primitives: model.len(),
        per_type,
        bytes: written,
        seconds,
        stages: import.stages.iter().map(|(n, t)| (n.to_string(), *t)).collect(),
        fidelity: figures,
        parts: import.parts,
        matching: import.matching,
        merge: import.merge,
        strays: import.strays.clone(),
        subtract: import.subtract.clone(),
    };
    Ok((import.model, summary))
}

// One code path for the `source.*` entries of the CLI, its batch and the bindings.
pub(crate) use prim::import::stamp_source;

/// Lower-case hexadecimal digits of `bytes`.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The stages in pipeline order, for the text summary (the JSON map is keyed).
const STAGES: [&str; 6] = ["read", "tsdf", "fit", "match", "eval", "total"];

/// Labels and units of the fidelity figures in the text summary.
fn fidelity_label(key: &str) -> Option<&'static str> {
    Some(match key {
        "fidelity.cd_l1" => "CD-L1",
        "fidelity.cd_l2" => "CD-L2",
        "fidelity.f1" => "F1",
        "fidelity.iou" => "IoU",
        "fidelity.nc" => "NC",
        _ => return None,
    })
}

fn summary_text(s: &Summary) -> String {
    let mut counts = [0usize; 10];
    for (name, n) in &s.per_type {
        if let Some(t) = prim::model::PrimType::from_name(name) {
            counts[t.code() as usize] = *n;
        }
    }
    let mut text = format!(
        "{} ({} triangles) -> {}: {} primitive(s): {}; {} bytes",
        s.input,
        s.triangles,
        s.output,
        s.primitives,
        describe_counts(&counts),
        s.bytes
    );
    let secs: Vec<String> = STAGES
        .iter()
        .filter_map(|k| s.seconds.get(*k).map(|v| format!("{k} {v:.3}")))
        .collect();
    text += &format!("\nseconds: {}", secs.join(", "));
    let grids: Vec<String> = s.parts.iter().map(|p| p.grid.to_string()).collect();
    let shells = s.parts.iter().filter(|p| p.shell.is_some()).count();
    text += &format!(
        "\nparts: {} (grids {}){}",
        s.parts.len(),
        grids.join(", "),
        if shells > 0 {
            format!(", {shells} fitted as a shell")
        } else {
            String::new()
        }
    );
    if !s.fidelity.is_empty() {
        let tau = s.fidelity.get("fidelity.f1_tau").map(String::as_str).unwrap_or("?");
        let f: Vec<String> = s
            .fidelity
            .iter()
            .filter_map(|(k, v)| {
                let label = fidelity_label(k)?;
                let value: f64 = v.parse().ok()?;
                // The stored CD-L2 is the figure ×10³ (docs/design.md §7): say so.
                Some(match k.as_str() {
                    "fidelity.f1" => format!("F1@{tau} {value:.4}"),
                    "fidelity.cd_l2" => format!("{label} {value:.4e} ×10⁻³"),
                    "fidelity.cd_l1" => format!("{label} {value:.4e}"),
                    _ => format!("{label} {value:.4}"),
                })
            })
            .collect();
        text += &format!("\nfidelity: {} (frame: the input's longest edge = 1)", f.join(", "));
    }
    if common::verbose() {
        for m in &s.matching {
            text += &format!("\nmatch: {}", serde_json::to_string(m).unwrap_or_default());
        }
    }
    text
}
