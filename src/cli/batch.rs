//! `prim import IN... -o OUTDIR`: the batch import. The rules (discovery,
//! shards, resume, the gate) are `prim::import::batch`; this file is the
//! glue: worker threads, the progress bar, error rows and the summary file.

use std::io::IsTerminal;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use prim::import::batch::{
    discover, import_gated_with_groups, is_up_to_date, read_list, settings_text, BatchItem, Gate, Rejected, Shard,
    SETTINGS_KEY, SOURCE_SHA_KEY,
};
use prim::io::{read_model, write_model, WriteOptions};
use prim::metrics::EvalOptions;
use sha2::Digest;

use super::import::{hex, stamp_source, ImportSettings};

/// Options of `prim import` that only a batch uses.
#[derive(clap::Args, Debug, Default)]
pub struct BatchArgs {
    /// Batch: read the inputs (files or folders) from FILE, one path per line.
    #[arg(long, value_name = "FILE")]
    list: Option<PathBuf>,
    /// Batch: files imported at once (default: all cores; each import runs
    /// on one thread).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Batch: take share I of N (0 <= I < N) of the inputs, by a hash of
    /// each file's relative path; N jobs with I = 0..N cover every file once.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Batch: write one row per input and a closing totals row to FILE
    /// (`.csv` or `.jsonl`).
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Batch: import again even where the output records the same source
    /// SHA-256 and settings.
    #[arg(long)]
    force: bool,
    /// Gate: lowest F1 at --tau; a miss retries with more capacity.
    #[arg(long, value_name = "X")]
    min_f1: Option<f64>,
    /// Gate: highest CD-L2 (×10³, as `prim eval` prints it).
    #[arg(long, value_name = "X")]
    max_cd: Option<f64>,
    /// Gate: lowest volumetric IoU.
    #[arg(long, value_name = "X")]
    min_iou: Option<f64>,
    /// Gate: the F1 threshold τ (frame units of `prim eval`).
    #[arg(long, value_name = "TAU", default_value_t = 0.01)]
    tau: f64,
    /// Gate: imports per file at most (the first plus retries with a finer
    /// grid, smaller regions, less merging).
    #[arg(long, value_name = "N", default_value_t = 3)]
    max_tries: u32,
    /// Gate: what a file that still misses gets: `keep` (written, flagged
    /// `missed`), `skip` (not written) or `fail` (not written, an error row).
    #[arg(long, value_enum, default_value_t = OnMiss::Keep)]
    on_miss: OnMiss,
    /// Metadata written: `full` (source, settings, fidelity), `archive` (only
    /// what resume and a reader of the archive need: source.sha256,
    /// import.settings, the fidelity figures, import.gate) or `none`.
    #[arg(long, value_enum, default_value_t = MetadataProfile::Full)]
    metadata: MetadataProfile,
    /// Batch: record storage, `plain`, `deflate`, `f16` or `quantized` (the
    /// compact profile of spec §7.6); overrides --compress.
    #[arg(long, value_name = "STORAGE")]
    records: Option<String>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
enum OnMiss {
    #[default]
    Keep,
    Skip,
    Fail,
}

/// Which metadata entries a batch writes.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MetadataProfile {
    /// Everything the import records.
    #[default]
    Full,
    /// What an archive needs: resume keys and fidelity.
    Archive,
    /// No metadata (resume cannot recognise such outputs: they are redone).
    None,
}

/// Keys kept by [`MetadataProfile::Archive`].
const ARCHIVE_KEYS: &[&str] = &[
    SOURCE_SHA_KEY,
    SETTINGS_KEY,
    "units",
    "import.gate",
    "fidelity.cd_l2",
    "fidelity.f1",
    "fidelity.f1_tau",
    "fidelity.iou",
];

impl BatchArgs {
    /// True when an option that only a batch reads is set.
    fn any_set(&self) -> bool {
        self.list.is_some()
            || self.jobs.is_some()
            || self.shard.is_some()
            || self.summary.is_some()
            || self.force
            || self.min_f1.is_some()
            || self.max_cd.is_some()
            || self.min_iou.is_some()
            || self.metadata != MetadataProfile::Full
            || self.records.is_some()
    }
}

/// True when `prim import` runs as a batch: several inputs, a folder,
/// `--list`, or an output that is a folder (exists as one or ends in `/`).
/// One mesh file to one output file is the single import, unchanged.
pub fn is_batch(inputs: &[PathBuf], output: &Path, args: &BatchArgs) -> bool {
    let out_is_dir = output.is_dir() || output.as_os_str().to_string_lossy().ends_with(['/', '\\']);
    inputs.len() != 1 || inputs.iter().any(|p| p.is_dir()) || args.list.is_some() || out_is_dir
}

/// Refuses batch-only options on a single import.
pub fn check_single(args: &BatchArgs) -> anyhow::Result<()> {
    if args.any_set() {
        anyhow::bail!(
            "--list, --jobs, --shard, --summary, --force, --min-f1, --max-cd, --min-iou, --metadata and --records apply to \
             a batch: give several inputs, a folder, --list, or an output folder (-o OUTDIR/)"
        );
    }
    Ok(())
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
enum Status {
    /// Imported and written.
    Ok,
    /// The output was up to date.
    Skipped,
    /// Missed the gate; written anyway (`--on-miss keep`).
    Missed,
    /// Missed the gate; not written (`--on-miss skip`).
    Dropped,
    /// An error (or a miss with `--on-miss fail`); nothing written.
    Failed,
}

impl Status {
    fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Skipped => "skipped",
            Status::Missed => "missed",
            Status::Dropped => "dropped",
            Status::Failed => "failed",
        }
    }
}

/// One row of the summary.
#[derive(Debug, Clone, serde::Serialize)]
struct Row {
    input: String,
    output: String,
    status: Status,
    error: String,
    triangles: Option<u64>,
    primitives: Option<u64>,
    bytes_in: Option<u64>,
    bytes_out: Option<u64>,
    seconds: f64,
    tries: Option<u32>,
    cd_l2: Option<f64>,
    f1: Option<f64>,
    iou: Option<f64>,
}

impl Row {
    fn failed(input: String, output: String, error: String, seconds: f64) -> Row {
        Row {
            input,
            output,
            status: Status::Failed,
            error,
            triangles: None,
            primitives: None,
            bytes_in: None,
            bytes_out: None,
            seconds,
            tries: None,
            cd_l2: None,
            f1: None,
            iou: None,
        }
    }
}

/// Everything a worker needs to import one file.
struct Job {
    settings: ImportSettings,
    eval: EvalOptions,
    gate: Gate,
    max_tries: u32,
    on_miss: OnMiss,
    profile: MetadataProfile,
    force: bool,
    /// The `import.settings` value of this command.
    key: String,
}

/// Runs the batch.
pub fn run(
    mut inputs: Vec<PathBuf>,
    out_dir: &Path,
    mut settings: ImportSettings,
    args: &BatchArgs,
    json: bool,
) -> anyhow::Result<ExitCode> {
    if let Some(name) = &args.records {
        settings.storage = prim::model::RecordStorage::from_name(name)
            .ok_or_else(|| anyhow::anyhow!("--records {name}: expected plain, deflate, f16 or quantized"))?;
    }
    if let Some(list) = &args.list {
        inputs.extend(read_list(list, &prim::limits::Limits::DEFAULT)?);
    }
    if inputs.is_empty() {
        anyhow::bail!("no input: give mesh files, folders or --list FILE");
    }
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let gate = Gate::new(args.min_f1, args.max_cd, args.min_iou)?;
    if !(args.tau.is_finite() && args.tau > 0.0) {
        anyhow::bail!("--tau must be a positive number, got {}", args.tau);
    }
    if args.max_tries == 0 {
        anyhow::bail!("--max-tries must be at least 1");
    }
    if let Some(summary) = &args.summary {
        summary_format(summary)?;
    }
    let jobs = match args.jobs {
        Some(0) => anyhow::bail!("--jobs must be at least 1"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let eval = EvalOptions::DEFAULT.with_taus(vec![args.tau]);
    eval.validate()?;
    let found = discover(&inputs, out_dir, "prim");
    let mut items: Vec<BatchItem> = found.items;
    let mut rejected: Vec<Rejected> = found.rejected;
    if let Some(s) = shard {
        items.retain(|i| s.takes(&i.relative));
        rejected.retain(|r| s.takes(&r.relative));
    }
    let extra = vec![
        ("records".to_string(), settings.storage.name().to_string()),
        ("eval".to_string(), (settings.eval || gate.is_set()).to_string()),
        ("tau".to_string(), args.tau.to_string()),
        ("min_f1".to_string(), format!("{:?}", gate.min_f1)),
        ("max_cd".to_string(), format!("{:?}", gate.max_cd_l2)),
        ("min_iou".to_string(), format!("{:?}", gate.min_iou)),
        ("max_tries".to_string(), args.max_tries.to_string()),
        ("on_miss".to_string(), format!("{:?}", args.on_miss)),
        ("metadata".to_string(), format!("{:?}", args.metadata)),
    ];
    let key = hex(&sha2::Sha256::digest(
        settings_text(&settings.options, &extra).as_bytes(),
    ))[..16]
        .to_string();
    let job = Job {
        settings,
        eval,
        gate,
        max_tries: args.max_tries,
        on_miss: args.on_miss,
        profile: args.metadata,
        force: args.force,
        key,
    };

    let t0 = Instant::now();
    let mut rows: Vec<Option<Row>> = vec![None; items.len()];
    let interactive = !json && std::io::stderr().is_terminal();
    let bar = interactive.then(|| {
        let b = indicatif::ProgressBar::new(items.len() as u64);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} files  {per_sec}  eta {eta}  {wide_msg}")
        {
            b.set_style(style);
        }
        b
    });
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, Row)>();
    std::thread::scope(|scope| -> anyhow::Result<()> {
        for _ in 0..jobs.min(items.len().max(1)) {
            let tx = tx.clone();
            let (items, next, job) = (&items, &next, &job);
            // Each worker imports on a one-thread pool of its own: many files
            // at once keep the cores busy better than one file on all of them
            // (the TSDF's parallel loops run inline on it).
            let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else { break };
                let row = pool.install(|| import_one(item, job));
                if tx.send((i, row)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for (i, row) in rx {
            if row.status == Status::Failed {
                let line = format!("error: {}: {}", row.input, row.error);
                match &bar {
                    Some(b) => b.println(line),
                    None => eprintln!("{line}"),
                }
            }
            if let Some(b) = &bar {
                b.set_message(row.input.clone());
                b.inc(1);
            }
            rows[i] = Some(row);
        }
        Ok(())
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut rows: Vec<Row> = rows.into_iter().flatten().collect();
    for r in rejected {
        let line = format!("error: {}: {:#}", r.source.display(), r.error);
        eprintln!("{line}");
        rows.push(Row::failed(r.relative, String::new(), r.error.to_string(), 0.0));
    }
    let totals = Totals::of(&rows, t0.elapsed().as_secs_f64());
    if let Some(summary) = &args.summary {
        write_summary(summary, &rows, &totals)?;
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "files": rows, "totals": totals }))?
        );
    } else {
        println!("{}", totals.line());
    }
    Ok(ExitCode::from(if totals.failed > 0 {
        super::EXIT_CHECK_FAILED
    } else {
        super::EXIT_OK
    }))
}

/// Imports one file into a row; a panic in the import is an error row too,
/// so one bad file never ends the run.
fn import_one(item: &BatchItem, job: &Job) -> Row {
    let t0 = Instant::now();
    let input = item.relative.clone();
    let output = item.output.display().to_string();
    match std::panic::catch_unwind(AssertUnwindSafe(|| try_import(item, job, t0))) {
        Ok(Ok(row)) => row,
        Ok(Err(e)) => Row::failed(input, output, format!("{e:#}"), t0.elapsed().as_secs_f64()),
        Err(_) => Row::failed(
            input,
            output,
            "internal error: the import panicked (please file an issue)".to_string(),
            t0.elapsed().as_secs_f64(),
        ),
    }
}

fn figure(meta: &std::collections::BTreeMap<String, String>, key: &str) -> Option<f64> {
    meta.get(key).and_then(|v| v.parse().ok())
}

fn try_import(item: &BatchItem, job: &Job, t0: Instant) -> anyhow::Result<Row> {
    use anyhow::Context;
    let source = &item.source;
    // Bounded like every mesh read: a sparse file of a terabyte is refused, not allocated.
    let bytes = super::common::context(prim::io::read_input(source, &prim::Limits::DEFAULT), "reading", source)?;
    let sha = hex(&sha2::Sha256::digest(&bytes));
    let mut row = Row {
        input: item.relative.clone(),
        output: item.output.display().to_string(),
        status: Status::Ok,
        error: String::new(),
        triangles: None,
        primitives: None,
        bytes_in: Some(bytes.len() as u64),
        bytes_out: None,
        seconds: 0.0,
        tries: None,
        cd_l2: None,
        f1: None,
        iou: None,
    };
    if !job.force {
        // An output that cannot be read is not up to date: it is redone.
        if let Ok(existing) = read_model(&item.output) {
            let meta = existing.metadata();
            if is_up_to_date(meta, &sha, &job.key) {
                row.status = Status::Skipped;
                if meta.get("import.gate").is_some_and(|g| g == "missed") {
                    row.error = "up to date; missed the fidelity gate".to_string();
                }
                row.triangles = meta.get("source.triangles").and_then(|v| v.parse().ok());
                row.primitives = Some(existing.len() as u64);
                row.bytes_out = std::fs::metadata(&item.output).ok().map(|m| m.len());
                row.cd_l2 = figure(meta, "fidelity.cd_l2");
                row.f1 = figure(meta, "fidelity.f1");
                row.iou = figure(meta, "fidelity.iou");
                row.seconds = t0.elapsed().as_secs_f64();
                return Ok(row);
            }
        }
    }
    let read = job
        .settings
        .resources
        .read_mesh(source)
        .with_context(|| format!("reading {}", source.display()))?;
    let evaluate = job.settings.eval || job.gate.is_set();
    let no_progress = |_: prim::import::Stage, _: usize, _: usize| {};
    let mut model = if evaluate {
        let gated = import_gated_with_groups(
            &read.mesh,
            &read.groups,
            &job.settings.options,
            job.settings.storage,
            &job.eval,
            &job.gate,
            job.max_tries,
            &no_progress,
        )
        .with_context(|| format!("importing {}", source.display()))?;
        row.tries = Some(gated.tries);
        row.cd_l2 = Some(gated.report.cd_l2_x1e3);
        row.f1 = gated.report.f1.first().map(|f| f.f1);
        row.iou = gated.report.iou;
        if !gated.met {
            let miss = "missed the fidelity gate".to_string();
            match job.on_miss {
                OnMiss::Keep => {
                    row.status = Status::Missed;
                    row.error = miss;
                }
                OnMiss::Skip => {
                    row.status = Status::Dropped;
                    row.error = miss;
                }
                OnMiss::Fail => anyhow::bail!("{miss} after {} tries", gated.tries),
            }
        }
        gated.import.model
    } else {
        prim::import::import_mesh_with_groups(&read.mesh, &read.groups, &job.settings.options, &no_progress)
            .with_context(|| format!("importing {}", source.display()))?
            .model
    };
    row.triangles = Some(read.mesh.triangle_count() as u64);
    row.primitives = Some(model.len() as u64);
    stamp_source(&mut model, source, &bytes, read.mesh.triangle_count())?;
    model.set_metadata(SETTINGS_KEY, job.key.clone())?;
    match job.profile {
        MetadataProfile::Full => {}
        MetadataProfile::Archive | MetadataProfile::None => {
            let keys: Vec<String> = model.metadata().keys().cloned().collect();
            for k in keys {
                if job.profile == MetadataProfile::None || !ARCHIVE_KEYS.contains(&k.as_str()) {
                    model.remove_metadata(&k);
                }
            }
        }
    }
    model.set_storage(job.settings.storage);
    if row.status != Status::Dropped {
        if let Some(dir) = item.output.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        write_model(&item.output, &model, &WriteOptions::DEFAULT)
            .with_context(|| format!("writing {}", item.output.display()))?;
        row.bytes_out = std::fs::metadata(&item.output).ok().map(|m| m.len());
    } else {
        row.output = String::new();
    }
    row.seconds = t0.elapsed().as_secs_f64();
    Ok(row)
}

/// The closing line of the summary.
#[derive(Debug, serde::Serialize)]
struct Totals {
    files: usize,
    ok: usize,
    skipped: usize,
    missed: usize,
    dropped: usize,
    failed: usize,
    bytes_in: u64,
    bytes_out: u64,
    ratio: Option<f64>,
    seconds: f64,
    median_cd_l2: Option<f64>,
    median_f1: Option<f64>,
    median_iou: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

impl Totals {
    fn of(rows: &[Row], seconds: f64) -> Totals {
        let count = |s: Status| rows.iter().filter(|r| r.status == s).count();
        // Bytes in and out over the files that have an output.
        let kept: Vec<&Row> = rows.iter().filter(|r| r.bytes_out.is_some()).collect();
        let bytes_in: u64 = kept.iter().filter_map(|r| r.bytes_in).sum();
        let bytes_out: u64 = kept.iter().filter_map(|r| r.bytes_out).sum();
        Totals {
            files: rows.len(),
            ok: count(Status::Ok),
            skipped: count(Status::Skipped),
            missed: count(Status::Missed),
            dropped: count(Status::Dropped),
            failed: count(Status::Failed),
            bytes_in,
            bytes_out,
            ratio: (bytes_out > 0).then(|| bytes_in as f64 / bytes_out as f64),
            seconds,
            median_cd_l2: median(kept.iter().filter_map(|r| r.cd_l2).collect()),
            median_f1: median(kept.iter().filter_map(|r| r.f1).collect()),
            median_iou: median(kept.iter().filter_map(|r| r.iou).collect()),
        }
    }

    fn line(&self) -> String {
        let fig = |name: &str, v: Option<f64>| v.map(|x| format!(", median {name} {x:.4}")).unwrap_or_default();
        format!(
            "{} files: {} imported, {} up to date, {} missed the gate (kept), {} missed (not written), {} failed; \
             {} bytes -> {} bytes{}; {:.1} s{}{}{}",
            self.files,
            self.ok,
            self.skipped,
            self.missed,
            self.dropped,
            self.failed,
            self.bytes_in,
            self.bytes_out,
            self.ratio.map(|r| format!(" (ratio {r:.1})")).unwrap_or_default(),
            self.seconds,
            fig("CD-L2", self.median_cd_l2),
            fig("F1", self.median_f1),
            fig("IoU", self.median_iou),
        )
    }
}

#[derive(Clone, Copy)]
enum SummaryFormat {
    Csv,
    Jsonl,
}

fn summary_format(path: &Path) -> anyhow::Result<SummaryFormat> {
    let name = path.to_string_lossy().to_ascii_lowercase();
    if name.ends_with(".csv") {
        Ok(SummaryFormat::Csv)
    } else if name.ends_with(".jsonl") {
        Ok(SummaryFormat::Jsonl)
    } else {
        anyhow::bail!("--summary {}: the extension must be .csv or .jsonl", path.display())
    }
}

/// The CSV columns, in order; the totals row reuses them (see docs/archive.md).
const CSV_COLUMNS: &str =
    "input,output,status,error,triangles,primitives,bytes_in,bytes_out,ratio,seconds,tries,cd_l2,f1,iou";

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

fn csv_row(r: &Row) -> String {
    let ratio = match (r.bytes_in, r.bytes_out) {
        (Some(i), Some(o)) if o > 0 => format!("{:.3}", i as f64 / o as f64),
        _ => String::new(),
    };
    [
        csv_field(&r.input),
        csv_field(&r.output),
        r.status.name().to_string(),
        csv_field(&r.error),
        opt(r.triangles),
        opt(r.primitives),
        opt(r.bytes_in),
        opt(r.bytes_out),
        ratio,
        format!("{:.3}", r.seconds),
        opt(r.tries),
        opt(r.cd_l2),
        opt(r.f1),
        opt(r.iou),
    ]
    .join(",")
}

fn write_summary(path: &Path, rows: &[Row], totals: &Totals) -> anyhow::Result<()> {
    let mut text = String::new();
    match summary_format(path)? {
        SummaryFormat::Csv => {
            text.push_str(CSV_COLUMNS);
            text.push('\n');
            for r in rows {
                text.push_str(&csv_row(r));
                text.push('\n');
            }
            // The totals row: input = file count, status `total`, error =
            // the counts per status; sums of bytes and seconds; medians of
            // the figures.
            let t = totals;
            let counts = format!(
                "ok={} skipped={} missed={} dropped={} failed={}",
                t.ok, t.skipped, t.missed, t.dropped, t.failed
            );
            let total = [
                t.files.to_string(),
                String::new(),
                "total".to_string(),
                counts,
                String::new(),
                String::new(),
                t.bytes_in.to_string(),
                t.bytes_out.to_string(),
                opt(t.ratio.map(|r| format!("{r:.3}"))),
                format!("{:.3}", t.seconds),
                String::new(),
                opt(t.median_cd_l2),
                opt(t.median_f1),
                opt(t.median_iou),
            ]
            .join(",");
            text.push_str(&total);
            text.push('\n');
        }
        SummaryFormat::Jsonl => {
            for r in rows {
                text.push_str(&serde_json::to_string(r)?);
                text.push('\n');
            }
            text.push_str(&serde_json::to_string(&serde_json::json!({ "totals": totals }))?);
            text.push('\n');
        }
    }
    prim::io::atomic_write(path, |w| {
        w.write_all(text.as_bytes())
            .map_err(|e| prim::Error::io(Some(path.to_path_buf()), e))
    })?;
    Ok(())
}
