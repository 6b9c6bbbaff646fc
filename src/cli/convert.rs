//! `prim convert IN OUT`: between file formats, chosen by extension. For now
//! `.prim` ↔ `.prim.json`; mesh branches join the one `match` in [`run`].

use super::EXIT_ERROR;
use prim::io::{read_model, write_model, Compression, FileFormat, WriteOptions};
use std::path::PathBuf;
use std::process::ExitCode;

/// Record storage for a written `.prim` file.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Storage {
    /// As the input was stored (plain or compressed).
    Keep,
    /// Plain records (`RECS`).
    Plain,
    /// Deflate-compressed records (`RECZ`).
    Deflate,
}

/// Arguments of `prim convert`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input file; its format comes from the extension.
    input: PathBuf,
    /// Output file; its format comes from the extension.
    output: PathBuf,
    /// Record storage of a `.prim` / `.prim.json` output.
    #[arg(long, value_enum, default_value_t = Storage::Keep)]
    records: Storage,
}

/// Runs `prim convert`; an unsupported pair of formats exits 2.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let from = FileFormat::from_path(&args.input);
    let to = FileFormat::from_path(&args.output);
    let compression = match args.records {
        Storage::Keep => Compression::AsModel,
        Storage::Plain => Compression::Plain,
        Storage::Deflate => Compression::Deflate,
    };
    match (from, to) {
        (Some(FileFormat::Prim | FileFormat::PrimJson), Some(FileFormat::Prim | FileFormat::PrimJson)) => {
            let model = read_model(&args.input)?;
            write_model(
                &args.output,
                &model,
                &WriteOptions::DEFAULT.with_compression(compression),
            )?;
            Ok(ExitCode::SUCCESS)
        }
        (from, to) => {
            let name = |f: Option<FileFormat>| f.map_or("unknown".to_string(), |f| format!("{f:?}"));
            eprintln!(
                "error: converting {} ({}) to {} ({}) is not supported; supported: .prim <-> .prim.json",
                args.input.display(),
                name(from),
                args.output.display(),
                name(to)
            );
            Ok(ExitCode::from(EXIT_ERROR))
        }
    }
}
