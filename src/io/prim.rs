//! `.prim` and `.prim.json` files on disk (spec/prim-format.md).

use super::{atomic_write, FileFormat};
use crate::error::{Error, Position, Result};
use crate::format::{self, json, ReadOptions, WriteOptions};
use crate::model::Model;
use std::path::Path;

/// Reads a `.prim` or `.prim.json` file (chosen by extension) with the
/// default [`ReadOptions`]. Errors carry the path.
///
/// # Example
/// ```
/// # fn main() -> Result<(), prim::Error> {
/// let dir = tempfile::tempdir().map_err(|e| prim::Error::io(None, e))?;
/// let path = dir.path().join("empty.prim");
/// let model = prim::model::Model::new(Vec::new());
/// prim::io::write_model(&path, &model, &prim::io::WriteOptions::DEFAULT)?;
/// assert_eq!(prim::io::read_model(&path)?, model);
/// # Ok(())
/// # }
/// ```
pub fn read_model(path: &Path) -> Result<Model> {
    read_model_with(path, &ReadOptions::DEFAULT)
}

/// Reads a `.prim` or `.prim.json` file (chosen by extension) with `opts`.
pub fn read_model_with(path: &Path, opts: &ReadOptions) -> Result<Model> {
    let format = prim_format(path)?;
    // Regular files only, through the size limit (a link to /dev/zero is refused).
    let bytes = super::read_input(path, &opts.limits)?;
    let result = match format {
        FileFormat::Prim => format::from_bytes(&bytes, opts),
        _ => json::from_slice(&bytes, opts),
    };
    result.map_err(|e| e.with_path(path))
}

/// Writes `model` to a `.prim` or `.prim.json` file (chosen by extension),
/// atomically ([`atomic_write`]).
pub fn write_model(path: &Path, model: &Model, opts: &WriteOptions) -> Result<()> {
    let format = prim_format(path)?;
    let bytes = match format {
        FileFormat::Prim => format::to_vec(model, opts)?,
        _ => {
            // The JSON form records the storage choice (§11) so it converts back identically.
            let mut m = model.clone();
            m.set_storage(opts.storage_for(model));
            json::to_string(&m).into_bytes()
        }
    };
    atomic_write(path, |w| Ok(w.write_all(&bytes)?))
}

/// The format of a path that must be `.prim` or `.prim.json`.
fn prim_format(path: &Path) -> Result<FileFormat> {
    match FileFormat::from_path(path) {
        Some(f @ (FileFormat::Prim | FileFormat::PrimJson)) => Ok(f),
        _ => Err(Error::unsupported(
            Position::default().with_path(path),
            "not a .prim or .prim.json file name",
        )),
    }
}

/// Checks a `.prim` or `.prim.json` file (chosen by extension) against every
/// rule of spec §8, as `prim validate` does: `Ok` with every finding (empty
/// means valid; at most `opts.limits.max_findings` listed, the rest counted
/// in [`crate::Report::dropped`]), `Err` when the file cannot be read
/// (regular files only, through the size limit) or is not named `.prim` /
/// `.prim.json`.
pub fn validate_file(path: &Path, opts: &ReadOptions) -> Result<crate::Report> {
    let format = prim_format(path)?;
    let bytes = super::read_input(path, &opts.limits)?;
    Ok(if format == FileFormat::Prim {
        format::validate(&bytes, opts)
    } else {
        match json::from_slice(&bytes, opts) {
            Ok(_) => crate::Report::default(),
            Err(e) => match e.into_kind() {
                crate::ErrorKind::Validation(r) => r,
                kind => {
                    let mut r = crate::Report::default();
                    r.add(format::error_finding(&Error::new(kind)));
                    r
                }
            },
        }
    })
}
