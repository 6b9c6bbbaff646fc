//! Every file in `corpus/meshes/broken/` gives a clean error that says
//! where, or — for the two control files and the merely odd ones — loads,
//! with a warning where something was repaired. The rule for each file is
//! in the table below; the test also checks that no file is left unlisted.

mod common;

use prim::io::{read_mesh, MeshReadOptions};

/// What a file must give.
enum Expect {
    /// An error of this kind whose position has a byte offset.
    ErrByte(&'static str),
    /// An error of this kind whose position has a line.
    ErrLine(&'static str),
    /// An error of this kind whose position names a record (triangle,
    /// accessor, buffer, mesh).
    ErrRecord(&'static str),
    /// Loads with this many triangles and at least this many warnings.
    Loads(usize, usize),
}
use Expect::*;

/// The rule per file. Errors are all `format` errors (the file's fault).
const TABLE: &[(&str, Expect)] = &[
    // Controls: not broken.
    ("control_valid_box.glb", Loads(12, 0)),
    ("control_valid_box.obj", Loads(12, 0)),
    // GLB container: every error names the byte of the bad field or chunk.
    ("glb_bad_magic.glb", ErrByte("format")),
    ("glb_header_length_too_large.glb", ErrByte("format")),
    ("glb_header_length_too_small.glb", ErrByte("format")),
    ("glb_json_chunk_length_overflow.glb", ErrByte("format")),
    ("glb_truncated_bin_chunk.glb", ErrByte("format")),
    // glTF: accessors, indices and buffers are checked by index (record).
    ("gltf_accessor_count_exceeds_buffer.gltf", ErrRecord("format")),
    ("gltf_index_out_of_range.gltf", ErrRecord("format")),
    ("gltf_missing_external_bin.gltf", ErrRecord("format")),
    ("gltf_truncated_json.gltf", ErrLine("format")),
    // OBJ: the line of the offending element; an empty file is byte 0.
    ("obj_empty.obj", ErrByte("format")),
    ("obj_face_index_out_of_range.obj", ErrLine("format")),
    ("obj_negative_index_out_of_range.obj", ErrLine("format")),
    ("obj_nan_inf_coordinates.obj", ErrLine("format")),
    ("obj_vertices_only_no_faces.obj", ErrLine("format")),
    // Every face has zero area: nothing to take a distance field of.
    ("obj_all_faces_zero_area.obj", ErrRecord("format")),
    // Degenerate but usable: zero-area faces are kept, with one warning.
    ("obj_zero_area_faces.obj", Loads(16, 1)),
    // Syntactically valid; topology and orientation are not the reader's
    // business (the winding number copes with both).
    ("obj_non_manifold_edge.obj", Loads(3, 0)),
    ("obj_inconsistent_winding.obj", Loads(12, 0)),
    // STL: binary errors by byte (and facet), ASCII by line.
    ("stl_ascii_truncated_no_endsolid.stl", ErrLine("format")),
    ("stl_binary_facet_count_exceeds_data.stl", ErrByte("format")),
    ("stl_binary_nan_inf_coordinates.stl", ErrByte("format")),
    ("stl_binary_truncated_mid_facet.stl", ErrByte("format")),
];

#[test]
fn broken_files_follow_their_rule() {
    let root = common::corpus();
    let dir = root.join("broken");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = TABLE.iter().map(|(n, _)| n.to_string()).collect();
    listed.sort();
    assert_eq!(
        on_disk, listed,
        "the table must list every file in broken/ exactly once"
    );

    let mut failures = Vec::new();
    for (name, expect) in TABLE {
        let path = dir.join(name);
        let got = read_mesh(&path, &MeshReadOptions::DEFAULT);
        let ok = match (expect, &got) {
            (Loads(n, w), Ok(r)) => r.mesh.triangle_count() == *n && r.warnings.len() >= *w,
            (ErrByte(k) | ErrLine(k) | ErrRecord(k), Err(e)) => {
                let pos = e.position().cloned().unwrap_or_default();
                let where_ok = match expect {
                    ErrByte(_) => pos.byte.is_some(),
                    ErrLine(_) => pos.line.is_some(),
                    _ => pos.record.is_some(),
                };
                // The message names the file, so a user knows which input failed.
                e.kind_name() == *k && where_ok && pos.path.as_deref() == Some(path.as_path())
            }
            _ => false,
        };
        if !ok {
            let shown = match &got {
                Ok(r) => format!(
                    "loaded {} triangles, warnings {:?}",
                    r.mesh.triangle_count(),
                    r.warnings
                ),
                Err(e) => format!("[{}] {e:#} at {:?}", e.kind_name(), e.position()),
            };
            failures.push(format!("{name}: {shown}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Every broken file, cut at every 7th byte, still gives a clean result
/// (an error or a mesh), never a panic.
#[test]
fn truncations_of_broken_and_control_files_never_panic() {
    let root = common::corpus();
    for (name, _) in TABLE {
        let bytes = std::fs::read(root.join("broken").join(name)).unwrap();
        let format = prim::io::FileFormat::from_path(std::path::Path::new(name)).unwrap();
        for cut in (0..bytes.len()).step_by(7) {
            let _ = prim::io::read_mesh_bytes(&bytes[..cut], format, None, &MeshReadOptions::DEFAULT);
        }
    }
}
