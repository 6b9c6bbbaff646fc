//! Helpers shared by the integration tests.

use std::path::PathBuf;

/// The third-party mesh corpus shipped in the repository (`corpus/meshes/`,
/// see its README). A missing corpus is a test failure, never a skip: every
/// fresh clone has it.
#[allow(dead_code)] // each test crate uses a subset of these helpers
pub fn corpus() -> PathBuf {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/meshes"));
    assert!(
        root.join("MANIFEST.md").is_file(),
        "the mesh corpus is missing at {}: it is part of the repository (corpus/meshes/)",
        root.display()
    );
    root
}
