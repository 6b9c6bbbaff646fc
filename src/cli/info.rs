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
        "version": format!("{}.{}", prim::format::VERSION_MAJOR, prim::format::minor_for(model)),
        "records": model.storage().name(),
        "primitive_count": model.len(),
        "counts": counts,
        "bounding_box": bbox,
        "named": model.names().filter(Option::is_some).count(),
        "negative": model.negatives().filter(|&n| n).count(),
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
        printable(&args.file.display().to_string()),
        prim::format::VERSION_MAJOR,
        prim::format::minor_for(&model),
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
        // Seven significant digits: what the f32 records hold.
        Some((lo, hi)) => println!(
            "bounding box (conservative, spec §5.5): min {} max {}",
            short(lo),
            short(hi)
        ),
        None => println!("bounding box: none (no primitive)"),
    }
    println!("named primitives: {}", model.names().filter(Option::is_some).count());
    if model.has_negatives() {
        let n = model.negatives().filter(|&n| n).count();
        println!("subtracted primitives (spec §7.5): {n} of {}", model.len());
    }
    if model.metadata().is_empty() {
        println!("metadata: none");
    } else {
        println!("metadata:");
        for (k, v) in model.metadata() {
            println!("  {} = {}", printable(k), printable(v));
        }
    }
    Ok(ExitCode::from(EXIT_OK))
}

/// A point with seven significant digits, `[x, y, z]`.
fn short(p: [f64; 3]) -> String {
    let f = |v: f64| {
        let s = format!("{:.6e}", v);
        s.parse::<f64>().map_or(s, |r| r.to_string())
    };
    format!("[{}, {}, {}]", f(p[0]), f(p[1]), f(p[2]))
}

/// `text` safe to print on a terminal: control characters (ESC, CR, NUL, DEL,
/// the C1 range) and the bidirectional overrides that reorder a line are
/// written as escapes (`\u{1b}`), so a file's metadata cannot move the cursor,
/// rewrite the line or hide text.
pub(super) fn printable(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        let bidi = matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}');
        if c.is_control() || bidi {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn printable_escapes_terminal_controls() {
        assert_eq!(super::printable("a\u{1b}[2Jb\r\0"), "a\\u{1b}[2Jb\\r\\u{0}");
        assert_eq!(super::printable("x\u{202e}y"), "x\\u{202e}y");
        assert_eq!(super::printable("plain é"), "plain é");
    }
}
