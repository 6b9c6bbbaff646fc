//! The `source.*` metadata of an imported file (spec §7.2.1), shared by
//! `prim import`, its batch mode and the Python bindings so that all three
//! write the same bytes.

use crate::error::Result;
use crate::model::Model;
use sha2::Digest;
use std::path::Path;

/// Records where `model` came from, as `prim import` does: `source.file`
/// (the file name of `source`), `source.sha256` (lower-case hex SHA-256 of
/// `bytes`, the file as read) and `source.triangles` (spec §7.2.1).
///
/// ```
/// # fn main() -> Result<(), prim::Error> {
/// let mut model = prim::model::Model::new(Vec::new());
/// prim::import::stamp_source(&mut model, "dir/cube.obj".as_ref(), b"", 12)?;
/// assert_eq!(model.get_metadata("source.file"), Some("cube.obj"));
/// assert_eq!(
///     model.get_metadata("source.sha256"),
///     Some("e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855")
/// );
/// assert_eq!(model.get_metadata("source.triangles"), Some("12"));
/// # Ok(())
/// # }
/// ```
pub fn stamp_source(model: &mut Model, source: &Path, bytes: &[u8], triangles: usize) -> Result<()> {
    let name = source
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let digest: String = sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect();
    model.set_metadata("source.file", name)?;
    model.set_metadata("source.sha256", digest)?;
    model.set_metadata("source.triangles", triangles.to_string())
}
