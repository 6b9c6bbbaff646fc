//! Files: mesh readers and writers (OBJ, STL, glTF / GLB), `.prim` files on
//! disk, and atomic output.
//!
//! Every writer goes through [`atomic_write`]: output is written to a
//! temporary file beside the target and renamed over it only when complete,
//! so a failed run never leaves a half-written file.

mod atomic;
mod export;
pub mod gltf;
mod mp;
pub mod npy;
pub mod obj;
mod prim;
pub(crate) mod read;
pub mod stl;
pub mod views;

pub use atomic::{atomic_write, atomic_write_pair, check_outputs_distinct, remove_pending_temp_files};
pub use mp::{
    mp_csv, mp_npy, mp_row, parse_mp_csv, parse_mp_npy, primitive_from_mp_row, read_mp_rows, write_mp_rows,
    MpRowFormat, MpRows, MP_ROW_LEN,
};
pub use prim::{read_model, read_model_with, validate_file, write_model};
pub use read::{
    guess_format, read_input, read_mesh, read_mesh_bytes, read_mesh_in, MeshGroup, MeshRead, MeshReadOptions,
    ReadWarning,
};

pub use crate::format::{ReadOptions, Storage, WriteOptions};
pub use export::{
    export_files, export_model, export_primitives, export_primitives_as, export_primitives_to, export_solid,
    ExportOptions, ExportSummary, PrimitiveSummary, SOLID_NAME,
};

use std::path::Path;

/// A file format `prim` reads or writes, named by its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FileFormat {
    /// `.prim`, the binary primitive format (spec/prim-format.md).
    Prim,
    /// `.prim.json`, its lossless JSON text form (spec §11).
    PrimJson,
    /// Wavefront `.obj`.
    Obj,
    /// `.stl`, binary or ASCII.
    Stl,
    /// `.gltf` (JSON with external or embedded buffers).
    Gltf,
    /// `.glb` (binary glTF).
    Glb,
    /// `.npy`, a float32 TSDF grid with its `.json` sidecar.
    Npy,
    /// `.csv`, Marching-Primitives grid or result rows.
    Csv,
}

impl FileFormat {
    /// The format named by a path's extension (case-insensitive); `.prim.json`
    /// is recognised before `.json`.
    pub fn from_path(path: &Path) -> Option<FileFormat> {
        let name = path.file_name()?.to_str()?.to_ascii_lowercase();
        if name.ends_with(".prim.json") {
            return Some(FileFormat::PrimJson);
        }
        let ext = name.rsplit_once('.')?.1;
        Some(match ext {
            "prim" => FileFormat::Prim,
            "obj" => FileFormat::Obj,
            "stl" => FileFormat::Stl,
            "gltf" => FileFormat::Gltf,
            "glb" => FileFormat::Glb,
            "npy" => FileFormat::Npy,
            "csv" => FileFormat::Csv,
            _ => return None,
        })
    }
    /// True for the mesh formats (OBJ, STL, glTF, GLB).
    pub fn is_mesh(self) -> bool {
        matches!(
            self,
            FileFormat::Obj | FileFormat::Stl | FileFormat::Gltf | FileFormat::Glb
        )
    }
    /// True for `.prim` and `.prim.json`.
    pub fn is_prim(self) -> bool {
        matches!(self, FileFormat::Prim | FileFormat::PrimJson)
    }
}
