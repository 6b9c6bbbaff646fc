//! `prim validate FILE...`: check `.prim` / `.prim.json` files against every
//! rule of spec §8 and report each finding with its byte offset and §.

use super::info::printable;
use super::{EXIT_CHECK_FAILED, EXIT_ERROR, EXIT_OK};
use prim::format::ReadOptions;
use prim::io::FileFormat;
use prim::{Finding, Report};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `prim validate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Files to check (`.prim` or `.prim.json`).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Print a machine-readable JSON report of every finding.
    #[arg(long)]
    json: bool,
    /// Keep at most N findings per file; the rest are counted as dropped.
    #[arg(long, value_name = "N", default_value_t = prim::Limits::DEFAULT.max_findings)]
    max_findings: u64,
}

#[derive(serde::Serialize)]
struct FileReport {
    path: PathBuf,
    /// `valid`, `invalid`, or `error` (could not be read).
    status: &'static str,
    findings: Vec<Finding>,
    /// Findings past `--max-findings`, counted but not listed.
    #[serde(skip_serializing_if = "is_zero")]
    dropped: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// Validates one file: `Ok(report)` (empty = valid) or an I/O / usage error.
fn check(path: &Path, max_findings: u64) -> Result<Report, String> {
    let opts = ReadOptions::DEFAULT.with_limits(prim::Limits::DEFAULT.with_max_findings(max_findings));
    if !FileFormat::from_path(path).is_some_and(FileFormat::is_prim) {
        return Err("not a .prim or .prim.json file name".into());
    }
    prim::io::validate_file(path, &opts).map_err(|e| format!("{e}"))
}

/// Runs `prim validate`: exit 0 when every file is valid, 1 when any is
/// invalid, 2 when a file cannot be read.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut reports = Vec::new();
    for path in &args.files {
        let r = match check(path, args.max_findings) {
            Ok(mut report) => {
                for f in &mut report.findings {
                    f.position.path = None;
                }
                FileReport {
                    path: path.clone(),
                    status: if report.is_empty() { "valid" } else { "invalid" },
                    findings: report.findings,
                    dropped: report.dropped,
                    error: None,
                }
            }
            Err(e) => FileReport {
                path: path.clone(),
                status: "error",
                findings: Vec::new(),
                dropped: 0,
                error: Some(e),
            },
        };
        if !args.json {
            print_text(&r);
        }
        reports.push(r);
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "files": reports }))?
        );
    }
    let code = if reports.iter().any(|r| r.status == "error") {
        EXIT_ERROR
    } else if reports.iter().any(|r| r.status == "invalid") {
        EXIT_CHECK_FAILED
    } else {
        EXIT_OK
    };
    Ok(ExitCode::from(code))
}

fn print_text(r: &FileReport) {
    let name = printable(&r.path.display().to_string());
    match r.status {
        "valid" => println!("{name}: valid"),
        "error" => eprintln!("{name}: error: {}", printable(r.error.as_deref().unwrap_or(""))),
        _ => {
            println!("{name}: invalid, {} finding(s)", r.findings.len() as u64 + r.dropped);
            for f in &r.findings {
                println!("  {}", printable(&describe(f)));
            }
            if r.dropped > 0 {
                println!(
                    "  … {} more finding(s) not shown (--max-findings {})",
                    r.dropped,
                    r.findings.len()
                );
            }
        }
    }
}

/// `byte 73 (0x49), record 0 (§8.11): semi-axis -0.5 is not positive`.
fn describe(f: &Finding) -> String {
    let mut where_ = Vec::new();
    if let Some(b) = f.position.byte {
        where_.push(format!("byte {b} (0x{b:x})"));
    }
    if let Some(r) = f.position.record {
        where_.push(format!("record {r}"));
    }
    if let Some(l) = f.position.line {
        where_.push(format!("line {l}"));
    }
    if where_.is_empty() {
        return format!("{}: {}", f.section, f.message);
    }
    format!("{} ({}): {}", where_.join(", "), f.section, f.message)
}
