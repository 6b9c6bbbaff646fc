//! The import as an ordered list of stages over one [`State`] (STYLE §16):
//! read → parts → grid per part → fit → match → prunes and union refit →
//! [`Model`] in the input's coordinates.

use std::time::Instant;

use super::options::{Import, ImportOptions, MatchRecord, StageSeconds};
use super::report::{parts_metadata, settings_metadata};
use super::state::State;
use super::{fit, grid, matching, merge, parts, prune, refine, subtract, Stage};
use crate::error::{Error, Result};
use crate::io::MeshGroup;
use crate::model::Model;

/// A stage: reads what earlier stages left in the state, writes its own part.
type Run = fn(&mut State, &ImportOptions) -> Result<()>;

/// The stages in order, each with its name (for [`Import::stages`]) and
/// whether it runs under `opts`. A stage that is switched off is left out
/// here, not tested for inside another stage.
fn stages(opts: &ImportOptions) -> Vec<(&'static str, Run)> {
    let matched = !opts.raw;
    let all: [(&'static str, Run, bool); 13] = [
        ("parts", parts::run, true),
        ("grid", grid::run, true),
        ("fit", fit::run, true),
        ("match", matching::run, matched),
        (
            "prune_redundant",
            prune::redundant,
            matched && opts.prune_after_match > 0.0,
        ),
        ("refine_union", refine::run, matched && opts.refine_union),
        ("merge", merge::run, matched && opts.merge_tolerance.is_some()),
        ("strays", prune::strays, matched && opts.strays.is_some()),
        (
            "prune_evidence",
            prune::by_evidence,
            matched && opts.prune_by_evidence.is_some(),
        ),
        ("subtract", subtract::run, matched && opts.subtract.is_some()),
        ("copies", fit::place_copies, opts.copies),
        ("erode_shells", fit::erode_shells, true),
        ("max_primitives", prune::keep_largest, opts.max_primitives.is_some()),
    ];
    all.into_iter().filter(|s| s.2).map(|s| (s.0, s.1)).collect()
}

/// Imports a mesh: parts, a TSDF grid per part, superquadric fit, nine-type
/// matching, the union refit and prunes, mapped back to the mesh's
/// coordinates. `progress(stage, done, total)` is called as stages advance
/// (from several threads).
///
/// The result depends only on the mesh and the options (not on the thread
/// count or the time), so importing the same file twice gives the same bytes.
/// A mesh with no triangle of positive area is a
/// [`Parameter`](crate::ErrorKind::Parameter) error; any other gives at least
/// one primitive.
pub fn import_mesh(
    mesh: &crate::model::TriMesh,
    opts: &ImportOptions,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<Import> {
    import_mesh_with_groups(mesh, &[], opts, progress)
}

/// [`import_mesh`] with the groups of the mesh's file
/// ([`MeshRead::groups`](crate::io::MeshRead::groups): OBJ objects and
/// groups, glTF nodes' mesh primitives) as hints for the split into parts
/// (docs/import.md, "Parts"; off with [`ImportOptions::hints`]). A hint
/// never splits a component nor parts that touch; it splits a triangle soup
/// by its groups, and the part cap prefers to join parts of one group. No
/// groups, or one, give what [`import_mesh`] gives. Groups that reach past
/// the mesh or overlap are a [`Parameter`](crate::ErrorKind::Parameter) error.
///
/// # Example
/// ```no_run
/// use prim::import::{import_mesh_with_groups, ImportOptions};
/// use prim::io::{read_mesh, MeshReadOptions};
/// let read = read_mesh("scene.obj".as_ref(), &MeshReadOptions::DEFAULT)?;
/// let import = import_mesh_with_groups(&read.mesh, &read.groups, &ImportOptions::DEFAULT, &|_, _, _| {})?;
/// println!("{} parts", import.parts.len());
/// # Ok::<(), prim::Error>(())
/// ```
pub fn import_mesh_with_groups(
    mesh: &crate::model::TriMesh,
    groups: &[MeshGroup],
    opts: &ImportOptions,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<Import> {
    if opts.max_primitives == Some(0) {
        return Err(Error::parameter("max_primitives", "must be at least 1"));
    }
    let mut state = State::new(mesh, progress);
    state.groups = groups;
    for (name, run) in stages(opts) {
        let t = Instant::now();
        run(&mut state, opts)?;
        state.timings.push((name, t.elapsed().as_secs_f64()));
    }
    if state.primitives.is_empty() {
        return Err(Error::internal("the import kept no primitive of a mesh with surface"));
    }
    finish(state, opts)
}

/// [`import_mesh`] from a TSDF already made, such as one fused from depth
/// maps by [`crate::sdf::fuse_views`]: the grid is the one part (no parts
/// split, no grid stage; no shell either, since there is no mesh to make one
/// from), then fit, match and the prunes as for a mesh, mapped back to the
/// grid's input coordinates.
pub fn import_grid(
    grid: crate::sdf::Tsdf,
    opts: &ImportOptions,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<Import> {
    if opts.max_primitives == Some(0) {
        return Err(Error::parameter("max_primitives", "must be at least 1"));
    }
    let empty = crate::model::TriMesh::new(Vec::new(), Vec::new())?;
    let norm = grid.normalization();
    let lo = norm.inverse([grid.lo(); 3]);
    let hi = norm.inverse([grid.hi(); 3]);
    let mut state = State::new(&empty, progress);
    state.parts.push(super::state::Part {
        mesh: empty.clone(),
        components: 1,
        bounds: (lo, hi),
        // No mesh, no thickness estimate.
        thickness: 0.0,
        grid: Some(grid),
        // Marks the part as not to be re-fitted on a shell (fit.rs).
        shell: Some(0.0),
        fit: None,
        fallback: false,
        copy: None,
    });
    for (name, run) in stages(opts) {
        if name == "parts" || name == "grid" {
            continue;
        }
        let t = Instant::now();
        run(&mut state, opts)?;
        state.timings.push((name, t.elapsed().as_secs_f64()));
    }
    if state.primitives.is_empty() {
        return Err(Error::parameter("grid", "the fit found no primitive in the grid"));
    }
    finish(state, opts)
}

/// The [`Import`] of a finished state.
fn finish(mut state: State, opts: &ImportOptions) -> Result<Import> {
    let secs = |names: &[&str]| -> f64 {
        state
            .timings
            .iter()
            .filter(|(n, _)| names.contains(n))
            .map(|(_, s)| s)
            .sum()
    };
    let seconds = StageSeconds {
        tsdf: secs(&["parts", "grid"]),
        fit: secs(&["fit"]),
        matching: state
            .timings
            .iter()
            .skip_while(|(n, _)| *n != "match")
            .map(|(_, s)| s)
            .sum(),
    };
    let parts = state.part_reports();
    let part_of = state.primitives.iter().map(|p| p.part).collect();
    let mut model = Model::new(state.primitives.iter().map(|p| p.primitive).collect());
    for (i, p) in state.primitives.iter().enumerate() {
        if p.negative {
            model.set_negative(i, true)?;
        }
    }
    for (k, v) in settings_metadata(opts).into_iter().chain(parts_metadata(&state)) {
        model.set_metadata(k, v)?;
    }
    for (k, v) in std::mem::take(&mut state.metadata) {
        model.set_metadata(k, v)?;
    }
    let matching = if opts.raw {
        Vec::new()
    } else {
        state
            .primitives
            .iter()
            .enumerate()
            .map(|(index, p)| MatchRecord {
                index,
                chosen: p.primitive.kind().name().to_string(),
                source_cost: p.source_cost,
                candidates: p.candidates.clone(),
            })
            .collect()
    };
    // The largest part stands for "the grid" of a one-grid import.
    let largest = (0..state.parts.len())
        .max_by(|&a, &b| {
            state.parts[a]
                .diagonal()
                .total_cmp(&state.parts[b].diagonal())
                .then(b.cmp(&a))
        })
        .ok_or_else(|| Error::internal("an import with no part"))?;
    let part = state.parts.swap_remove(largest);
    let grid = part.grid.ok_or_else(|| Error::internal("a part without grid"))?;
    let fit = part.fit.ok_or_else(|| Error::internal("a part without fit"))?;
    let merge = std::mem::take(&mut state.merge);
    let strays = std::mem::take(&mut state.strays);
    let subtract = std::mem::take(&mut state.subtract);
    Ok(Import {
        model,
        grid,
        fit,
        matching,
        seconds,
        parts,
        part_of,
        stages: state.timings,
        merge,
        strays,
        subtract,
    })
}
