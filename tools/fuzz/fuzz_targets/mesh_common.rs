//! Shared by the mesh-reader fuzz targets: small limits, so an input that
//! makes a reader allocate in proportion to a count it has not checked fails
//! the run instead of passing slowly.

use prim::io::{read_mesh_bytes, FileFormat, MeshReadOptions};

/// Inputs larger than this are skipped: the readers are linear, and small
/// inputs keep the executions per second high.
pub const MAX_INPUT: usize = 256 * 1024;

/// Reads `data` as `format`, with no base directory (external URIs are refused)
/// and a 64 MiB budget; a panic, hang or abort is the bug being looked for.
pub fn read(data: &[u8], format: FileFormat) {
    if data.len() > MAX_INPUT {
        return;
    }
    let limits = prim::Limits::DEFAULT
        .with_max_alloc(64 << 20)
        .with_max_triangles(2_000_000)
        .with_max_instances(100_000);
    let options = MeshReadOptions::DEFAULT.with_limits(limits);
    if let Ok(read) = read_mesh_bytes(data, format, None, &options) {
        // What a reader accepts is a mesh every later stage can use.
        assert!(read.mesh.triangle_count() > 0, "an accepted mesh has triangles");
        assert!(
            read.mesh.positions().iter().flatten().all(|c| c.is_finite()),
            "an accepted mesh has finite positions"
        );
        let n = read.mesh.positions().len();
        assert!(
            read.mesh.triangles().iter().flatten().all(|&i| (i as usize) < n),
            "every index is in range"
        );
    }
}
