//! `prim convert IN OUT`: between file formats, chosen by extension, in one
//! `match` in [`run`]: `.prim` ↔ `.prim.json` re-encodes; `.prim` → mesh runs
//! the export (default tessellation); mesh → `.prim` runs the import (default
//! settings); mesh → mesh runs both; Marching-Primitives result rows (`.csv`,
//! `.npy`, K×11) ↔ `.prim` (type 0).

use super::common;
use super::import::{import_file, report, ImportSettings};
use super::EXIT_ERROR;
use prim::io::{export_model, read_model, write_model, ExportOptions, FileFormat, Storage, WriteOptions};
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
    /// Quantized, entropy-coded records (`RECQ`, lossy within the bound of spec §7.6).
    Quantized,
}

/// Arguments of `prim convert`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Input file; its format comes from the extension.
    input: PathBuf,
    /// Output file; its format comes from the extension.
    #[arg(value_name = "OUT")]
    output_positional: Option<PathBuf>,
    /// The output, as the positional OUT.
    #[arg(short, long, value_name = "OUT", conflicts_with = "output_positional")]
    output: Option<PathBuf>,
    /// Record storage of a `.prim` / `.prim.json` output [default: keep].
    #[arg(long, value_enum)]
    records: Option<Records>,
    /// Where a .gltf input's buffers may come from.
    #[command(flatten)]
    resources: super::args::ResourceArgs,
}

/// Runs `prim convert`; an unsupported pair of formats exits 2.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let output = common::one_output(args.output, args.output_positional)?;
    let from = FileFormat::from_path(&args.input);
    let to = FileFormat::from_path(&output);
    if args.records.is_some() && !to.is_some_and(FileFormat::is_prim) {
        anyhow::bail!(
            "--records sets the storage of a .prim / .prim.json output, not of {}",
            output.display()
        );
    }
    common::check_output("OUT", &output, common::OutputKind::Any, false)?;
    let storage = match args.records.unwrap_or(Records::Keep) {
        Records::Keep => Storage::AsModel,
        Records::Plain => Storage::Use(RecordStorage::Plain),
        Records::Deflate => Storage::Use(RecordStorage::Deflate),
        Records::F16 => Storage::Use(RecordStorage::Half),
        Records::Quantized => Storage::Use(RecordStorage::Quantized),
    };
    match (from, to) {
        (Some(FileFormat::Prim | FileFormat::PrimJson), Some(FileFormat::Prim | FileFormat::PrimJson)) => {
            let model = read_model(&args.input)?;
            write_model(&output, &model, &WriteOptions::DEFAULT.with_storage(storage))?;
            Ok(ExitCode::SUCCESS)
        }
        (Some(FileFormat::Csv | FileFormat::Npy), Some(FileFormat::Prim | FileFormat::PrimJson)) => {
            // Marching-Primitives / EMS result rows (K×11) → type-0 primitives.
            let rows = prim::io::read_mp_rows(&args.input, &prim::Limits::DEFAULT)?;
            for w in &rows.warnings {
                eprintln!("warning: {}: {w}", args.input.display());
            }
            let model = prim::model::Model::new(rows.primitives);
            write_model(&output, &model, &WriteOptions::DEFAULT.with_storage(storage))?;
            Ok(ExitCode::SUCCESS)
        }
        (Some(FileFormat::Prim | FileFormat::PrimJson), Some(f @ (FileFormat::Csv | FileFormat::Npy))) => {
            let model = read_model(&args.input)?;
            let format = if f == FileFormat::Csv {
                prim::io::MpRowFormat::Csv
            } else {
                prim::io::MpRowFormat::Npy
            };
            prim::io::write_mp_rows(&output, model.primitives(), format)?;
            Ok(ExitCode::SUCCESS)
        }
        (Some(FileFormat::Prim | FileFormat::PrimJson), Some(t)) if t.is_mesh() => {
            let model = read_model(&args.input)?;
            common::context(
                export_model(&output, &model, &ExportOptions::DEFAULT, false),
                "writing",
                &output,
            )?;
            Ok(ExitCode::SUCCESS)
        }
        (Some(f), Some(t)) if f.is_mesh() && (t.is_prim() || t.is_mesh()) => {
            let mut settings = ImportSettings::defaults();
            settings.resources = args.resources;
            if let Storage::Use(s) = storage {
                settings.storage = s;
            }
            let to_prim = t.is_prim();
            let (model, mut summary) = import_file(&args.input, to_prim.then_some(output.as_path()), &settings, true)?;
            if !to_prim {
                common::context(
                    export_model(&output, &model, &ExportOptions::DEFAULT, false),
                    "writing",
                    &output,
                )?;
                summary.output = output.display().to_string();
                summary.bytes = common::file_size(&output);
            }
            report(&summary, false)?;
            Ok(ExitCode::SUCCESS)
        }
        (from, to) => {
            let name = |f: Option<FileFormat>| f.map_or("unknown".to_string(), |f| format!("{f:?}"));
            eprintln!(
                "error: converting {} ({}) to {} ({}) is not supported; supported: .prim/.prim.json <-> .prim/.prim.json, .obj, .stl, .gltf, .glb, mesh -> mesh, and MP rows (.csv/.npy) <-> .prim",
                args.input.display(),
                name(from),
                output.display(),
                name(to)
            );
            Ok(ExitCode::from(EXIT_ERROR))
        }
    }
}
