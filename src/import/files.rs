//! File-level steps the CLI and the bindings share: the `source.*` metadata
//! of an imported file (spec §7.2) and loading either kind of file for
//! evaluation.

use crate::error::Result;
use crate::io::{read_mesh, read_model, FileFormat, MeshReadOptions, ReadWarning};
use crate::metrics::{tess_options_for, EvalShape};
use std::path::Path;

/// The `source.file`, `source.sha256` and `source.triangles` entries
/// `prim import` records: the input's file name, the SHA-256 of its bytes
/// (lowercase hex) and its triangle count.
pub fn source_metadata(file_name: &str, bytes: &[u8], triangles: usize) -> Vec<(String, String)> {
    use sha2::Digest;
    let digest: String = sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect();
    vec![
        ("source.file".to_string(), file_name.to_string()),
        ("source.sha256".to_string(), digest),
        ("source.triangles".to_string(), triangles.to_string()),
    ]
}

/// Loads a file for [`crate::metrics::evaluate`] as `prim eval` does: a
/// `.prim` / `.prim.json` (by extension) as its primitives, anything else as
/// a mesh (with the reader's warnings). Errors carry the path.
pub fn eval_shape_from_file(path: &Path) -> Result<(EvalShape<'static>, Vec<ReadWarning>)> {
    match FileFormat::from_path(path) {
        Some(f) if f.is_prim() => {
            let model = read_model(path)?;
            let shape = EvalShape::from_primitives(model.primitives(), &tess_options_for(model.primitives()))
                .map_err(|e| e.with_path(path))?;
            Ok((shape, Vec::new()))
        }
        _ => {
            let read = read_mesh(path, &MeshReadOptions::DEFAULT)?;
            let shape = EvalShape::from_mesh(read.mesh).map_err(|e| e.with_path(path))?;
            Ok((shape, read.warnings))
        }
    }
}
