//! `prim info FILE [--json]`: what a `.prim` / `.prim.json` file holds.

use super::EXIT_OK;
use anyhow::Context;
use prim::io::{read_model, FileFormat};
use prim::model::{Model, PrimType, RecordStorage};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `prim info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The file (`.prim` or `.prim.json`).
    file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// The JSON summary of a model (the schema `tools/read_prim.py` reproduces).
pub fn summary(model: &Model, bytes: u64) -> serde_json::Value {
    let counts: serde_json::Map<String, serde_json::Value> = PrimType::ALL
        .iter()
        .zip(model.count_by_type())
        .map(|(t, n)| (t.name().to_string(), n.into()))
        .collect();
    let bbox = model
        .bounding_box()
        .map(|(lo, hi)| serde_json::json!({ "min": lo, "max": hi }));
    serde_json::json!({
        "bytes": bytes,
        "version": format!("{}.{}", prim::format::VERSION_MAJOR, prim::format::minor_for(model.storage())),
        "records": model.storage().name(),
        "primitive_count": model.len(),
        "counts": counts,
        "bounding_box": bbox,
        "named": model.names().filter(Option::is_some).count(),
        "metadata": model.metadata(),
    })
}

/// Runs `prim info`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let model = read_model(&args.file)?;
    let bytes = std::fs::metadata(&args.file)
        .with_context(|| format!("reading {}", args.file.display()))?
        .len();
    if args.json {
        let mut v = summary(&model, bytes);
        v["path"] = args.file.display().to_string().into();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::from(EXIT_OK));
    }
    let kind = match FileFormat::from_path(&args.file) {
        Some(FileFormat::PrimJson) => ".prim.json",
        _ => ".prim",
    };
    println!(
        "{}: {bytes} bytes, {kind} {}.{}, records {}",
        args.file.display(),
        prim::format::VERSION_MAJOR,
        prim::format::minor_for(model.storage()),
        match model.storage() {
            RecordStorage::Plain => "plain (RECS)",
            RecordStorage::Deflate => "deflate-compressed (RECZ)",
            RecordStorage::Quantized => "quantized (RECQ)",
            _ => "half precision (RECH)",
        }
    );
    println!("primitives: {}", model.len());
    for (t, n) in PrimType::ALL.iter().zip(model.count_by_type()) {
        if n > 0 {
            println!("  {n:>6}  {t}");
        }
    }
    match model.bounding_box() {
        Some((lo, hi)) => println!("bounding box (conservative, spec §5.5): min {lo:?} max {hi:?}"),
        None => println!("bounding box: none (no primitive)"),
    }
    println!("named primitives: {}", model.names().filter(Option::is_some).count());
    if model.metadata().is_empty() {
        println!("metadata: none");
    } else {
        println!("metadata:");
        for (k, v) in model.metadata() {
            println!("  {k} = {v}");
        }
    }
    Ok(ExitCode::from(EXIT_OK))
}
