//! `prim convert IN OUT`: between file formats, chosen by extension. For now
//! `.prim` ↔ `.prim.json`; mesh branches join the one `match` in [`run`].

use super::EXIT_ERROR;
use prim::io::{read_model, write_model, FileFormat, Storage, WriteOptions};
use prim::model::RecordStorage;
use std::path::PathBuf;
use std::process::ExitCode;

/// Record storage for a written `.prim` file.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Records {
    /// As the input was stored.
    Keep,
    /// Plain f32 records (`RECS`).
    Plain,
    /// Deflate-compressed records (`RECZ`).
    Deflate,
    /// Half-precision records (`RECH`, lossy: rounds to binary16).
    F16,
}

/// Arguments of `prim convert`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input file; its format comes from the extension.
    input: PathBuf,
    /// Output file; its format comes from the extension.
    output: PathBuf,
    /// Record storage of a `.prim` / `.prim.json` output.
    #[arg(long, value_enum, default_value_t = Records::Keep)]
    records: Records,
}

/// Runs `prim convert`; an unsupported pair of formats exits 2.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let from = FileFormat::from_path(&args.input);
    let to = FileFormat::from_path(&args.output);
    let storage = match args.records {
        Records::Keep => Storage::AsModel,
        Records::Plain => Storage::Use(RecordStorage::Plain),
        Records::Deflate => Storage::Use(RecordStorage::Deflate),
        Records::F16 => Storage::Use(RecordStorage::Half),
    };
    match (from, to) {
        (Some(FileFormat::Prim | FileFormat::PrimJson), Some(FileFormat::Prim | FileFormat::PrimJson)) => {
            let model = read_model(&args.input)?;
            write_model(&args.output, &model, &WriteOptions::DEFAULT.with_storage(storage))?;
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
