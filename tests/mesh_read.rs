//! Mesh readers against the shared corpus (`../shared/corpus/MANIFEST.md`
//! gives each file's triangle count after node transforms) and against small
//! files written here for the features the corpus lacks.

use std::path::{Path, PathBuf};

use prim::io::{read_mesh, MeshReadOptions};

/// `../shared/corpus` beside the checkout (CI), or two levels up (a worktree
/// under `wt/`).
fn corpus() -> Option<PathBuf> {
    let candidates = [
        concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/corpus"),
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/corpus"),
    ];
    let found = candidates
        .iter()
        .map(PathBuf::from)
        .find(|p| p.join("MANIFEST.md").exists());
    if found.is_none() {
        eprintln!("notice: shared corpus not found at {candidates:?}; corpus tests skipped");
    }
    found
}

/// (path, triangles) for every model row of the MANIFEST's main table.
fn manifest(root: &Path) -> Vec<(String, usize)> {
    let text = std::fs::read_to_string(root.join("MANIFEST.md")).unwrap();
    let mut rows = Vec::new();
    for line in text.lines() {
        if line.starts_with("## broken") {
            break;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 7 && cells[1].starts_with('`') {
            if let Ok(n) = cells[6].parse::<usize>() {
                rows.push((cells[1].trim_matches('`').to_string(), n));
            }
        }
    }
    rows
}

#[test]
fn corpus_triangle_counts_match_manifest() {
    let Some(root) = corpus() else { return };
    let rows = manifest(&root);
    assert!(rows.len() >= 28, "only {} MANIFEST rows parsed", rows.len());
    let mut failures = Vec::new();
    for (path, expected) in &rows {
        match read_mesh(&root.join(path), &MeshReadOptions::DEFAULT) {
            Ok(r) if r.mesh.triangle_count() == *expected => {}
            Ok(r) => failures.push(format!(
                "{path}: {} triangles, MANIFEST says {expected}",
                r.mesh.triangle_count()
            )),
            Err(e) => failures.push(format!("{path}: {e:#}")),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
