//! Stage 1, parts: split the input into the parts that get their own grid.
//!
//! # How
//! 1. **Weld**: vertices with bit-identical coordinates are one vertex (a
//!    glTF or STL seam duplicates its vertices exactly).
//! 2. **Components**: triangles sharing a welded vertex are one component
//!    (union-find). Triangles of zero area are kept with their component but
//!    a component of only such triangles is dropped: it has no surface.
//! 3. **Touching and interpenetrating components are one part**: two
//!    components whose bounding boxes come within the touch tolerance
//!    ([`ImportOptions::touch_tolerance`] of the model's diagonal) are joined
//!    when a vertex of either lies within that tolerance of the other's
//!    triangles or inside it (winding number ≥ ½). Up to
//!    [`PROBES`] vertices of each are tried, evenly spread. So a closed
//!    object is never split at a seam, and a leg pushed into a seat is
//!    fitted with the seat: parts do not overlap, which is what lets the
//!    grid stages run per part (`state.rs`).
//!
//!    **An open component that closes another's opening** joins it too:
//!    every one of its boundary vertices (the ends of edges one triangle
//!    alone uses, after welding; up to [`PROBES`], evenly spread) lies
//!    within [`ImportOptions::close_tolerance`] (2 %, about 1.5 voxels of
//!    the whole model's 100³ grid) of the other's triangles. A lid resting
//!    on a pot, or a cap on a bottle, closes the opening of the other at
//!    the resolution of any grid, so the solid is the two together: signed
//!    apart, each open surface would enclose only what its own opening's
//!    cap encloses. The two are one *piece* as well, measured together for
//!    the part's thickness (`build_part`), since 2·volume / area of an open
//!    surface alone is that cap's volume, not a thickness. The teapot (body,
//!    spout, lid 1.1 % of its diagonal above the rim) was two parts, its
//!    lid a 0.14-thick "part" of its own: 16 → 12 primitives, CD-L2 0.040 →
//!    0.023 ×10⁻³, precision@0.01 0.936 → 0.997 (docs/bench-import.md).
//! 4. **At most [`ImportOptions::max_parts`]**: while there are more, the
//!    smallest part (by bounding-box diagonal) joins the part whose box is
//!    nearest to its own, preferring a part of the same group (below). A
//!    mesh of more than [`MAX_COMPONENTS`] components (a triangle soup) is
//!    one part, unless its groups split it (below).
//!
//! With [`ImportOptions::split_parts`] off the whole mesh is one part. The
//! parts are ordered by their first triangle, so the result does not depend
//! on the thread count.
//!
//! # The file's groups as hints
//! The readers keep where each triangle came from ([`MeshGroup`]: an OBJ
//! object or group, a glTF node's mesh primitive), and
//! [`import_mesh_with_groups`](super::import_mesh_with_groups) passes them
//! here. A group is a hint, never a cut: a component whose triangles lie
//! in several groups stays whole (a closed box split into two OBJ groups at
//! a seam is one component once welded), and touching or interpenetrating
//! components are one part whatever their groups (step 3). A hint decides
//! only where the components alone cannot:
//! - **A triangle soup** (more than [`MAX_COMPONENTS`] components) is split
//!   by its groups instead of left whole: groups that share a component are
//!   one unit, and the units are joined where they touch (step 3, with a
//!   unit in place of a component) and capped (step 4). Fewer than two
//!   units, or more than [`MAX_COMPONENTS`], leave the soup one part.
//! - **The cap** (step 4) joins the smallest part into the nearest part of
//!   its own group when there is one, else into the nearest: a bolt goes to
//!   its wheel, not to the body beside it. A part's group is the group that
//!   holds most of its area (ties: the first group).
//!
//! A mesh of one group (an STL file, a glTF of one node) gives the parts it
//! gave before hints, and so does [`ImportOptions::hints`] off.

use std::collections::HashMap;

use super::options::ImportOptions;
use super::state::{Part, State};
use crate::error::{Error, Result};
use crate::io::MeshGroup;
use crate::model::disjoint::{find, union};
use crate::model::TriMesh;
use crate::sdf::WindingNumber;
use rayon::prelude::*;

/// Vertices of each component tried against the other in the touch test.
pub const PROBES: usize = 256;
/// More components than this are not split (the pairwise tests would cost
/// more than the parts save).
pub const MAX_COMPONENTS: usize = 4096;

/// The stage: sets [`State::parts`].
pub fn run(state: &mut State, opts: &ImportOptions) -> Result<()> {
    let mesh = state.mesh;
    if !(0..mesh.triangle_count()).any(|i| area(&mesh.corners(i)) > 0.0) {
        return Err(Error::parameter(
            "mesh",
            "has no triangle of positive area: there is no surface to import",
        ));
    }
    if opts.max_parts == 0 {
        return Err(Error::parameter("max_parts", "must be at least 1"));
    }
    if !(opts.touch_tolerance.is_finite() && opts.touch_tolerance >= 0.0) {
        return Err(Error::parameter("touch_tolerance", "must be finite and ≥ 0"));
    }
    if !(opts.close_tolerance.is_finite() && opts.close_tolerance >= 0.0) {
        return Err(Error::parameter("close_tolerance", "must be finite and ≥ 0"));
    }
    let welded = weld(mesh);
    let components = welded_components(mesh, &welded);
    let labels = if opts.hints {
        triangle_groups(mesh, state.groups)?
    } else {
        None
    };
    let soup = components.len() > MAX_COMPONENTS;
    // The soup's hinted units stand in for its components; `None` leaves it
    // one part, as before hints (module docs).
    let units = match (&labels, soup && opts.split_parts) {
        (Some(labels), true) => hinted_units(&components, labels),
        _ => None,
    };
    let (items, counts) = match units {
        Some((units, counts)) => (units, counts),
        None => {
            let counts = vec![1; components.len()];
            (components, counts)
        }
    };
    let diag = mesh.bounds().map_or(0.0, |b| diagonal(&b));
    let (groups, piece) = if items.len() > MAX_COMPONENTS {
        (vec![(0..items.len()).collect()], (0..items.len()).collect())
    } else {
        let tol = opts.touch_tolerance * diag;
        let joined = join(mesh, &welded, &items, tol, opts.close_tolerance * diag);
        // One part still measures a lid with its pot (the pieces).
        let groups = if opts.split_parts {
            cap_parts(mesh, &items, labels.as_deref(), joined.groups, opts.max_parts)
        } else {
            vec![(0..items.len()).collect()]
        };
        (groups, joined.piece)
    };
    state.parts = groups
        .into_iter()
        .map(|g| {
            let mut part = build_part(mesh, &items, &g, &piece)?;
            part.components = g.iter().map(|&i| counts[i]).sum();
            Ok(part)
        })
        .collect::<Result<_>>()?;
    Ok(())
}

/// The group of every triangle of `mesh` (its index in `groups`; a
/// triangle in no group gets `groups.len()`), or `None` when the groups
/// give no hint: fewer than two groups hold triangles. Groups that reach
/// past the mesh or overlap are a [`Parameter`](crate::ErrorKind::Parameter) error.
fn triangle_groups(mesh: &TriMesh, groups: &[MeshGroup]) -> Result<Option<Vec<u32>>> {
    let n = mesh.triangle_count();
    if groups.len() >= u32::MAX as usize {
        return Err(Error::parameter("groups", "more groups than a 32-bit index counts"));
    }
    let none = groups.len() as u32;
    let mut labels = vec![none; n];
    for (g, group) in groups.iter().enumerate() {
        let r = &group.triangles;
        if r.start > r.end || r.end > n {
            return Err(Error::parameter(
                "groups",
                format!("group {g} spans triangles {r:?} of a mesh of {n}"),
            ));
        }
        for l in &mut labels[r.clone()] {
            if *l != none {
                return Err(Error::parameter("groups", format!("group {g} overlaps group {l}")));
            }
            *l = g as u32;
        }
    }
    let first = labels.first().copied().unwrap_or(none);
    Ok(labels.iter().any(|&l| l != first).then_some(labels))
}

/// A soup's units (module docs): the groups that share a component are one
/// unit, and a unit is the triangles of its components, sorted. Returns the
/// units in order of their first triangle with the components each holds,
/// or `None` when there are fewer than two or more than [`MAX_COMPONENTS`].
fn hinted_units(comps: &[Vec<usize>], labels: &[u32]) -> Option<(Vec<Vec<usize>>, Vec<usize>)> {
    let n = labels.iter().copied().max().map_or(0, |m| m as usize + 1);
    let mut parent: Vec<usize> = (0..n).collect();
    for c in comps {
        let first = labels[c[0]] as usize;
        for &t in &c[1..] {
            union(&mut parent, first, labels[t] as usize);
        }
    }
    let mut index: HashMap<usize, usize> = HashMap::new();
    let mut units: Vec<(Vec<usize>, usize)> = Vec::new();
    for c in comps {
        let root = find(&mut parent, labels[c[0]] as usize);
        let next = units.len();
        let k = *index.entry(root).or_insert(next);
        if k == units.len() {
            units.push((Vec::new(), 0));
        }
        units[k].0.extend_from_slice(c);
        units[k].1 += 1;
    }
    if !(2..=MAX_COMPONENTS).contains(&units.len()) {
        return None;
    }
    for u in &mut units {
        u.0.sort_unstable();
    }
    units.sort_by_key(|u| u.0[0]);
    Some(units.into_iter().unzip())
}

/// The area of `tris` in each group (`labels`, sorted by group; one entry
/// for group 0 without labels).
fn label_areas(mesh: &TriMesh, tris: &[usize], labels: Option<&[u32]>) -> Vec<(u32, f64)> {
    let mut out: Vec<(u32, f64)> = Vec::new();
    for &t in tris {
        let l = labels.map_or(0, |ls| ls[t]);
        let a = area(&mesh.corners(t));
        match out.binary_search_by_key(&l, |e| e.0) {
            Ok(i) => out[i].1 += a,
            Err(i) => out.insert(i, (l, a)),
        }
    }
    out
}

/// The group holding most of the area (ties: the first group).
fn main_label(areas: &[(u32, f64)]) -> Option<u32> {
    areas
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|e| e.0)
}

/// `a` with `b`'s areas added (both sorted by group).
fn merge_areas(a: &mut Vec<(u32, f64)>, b: &[(u32, f64)]) {
    for &(l, x) in b {
        match a.binary_search_by_key(&l, |e| e.0) {
            Ok(i) => a[i].1 += x,
            Err(i) => a.insert(i, (l, x)),
        }
    }
}

/// The area of a triangle.
pub(super) fn area(t: &[[f64; 3]; 3]) -> f64 {
    let e1 = sub(t[1], t[0]);
    let e2 = sub(t[2], t[0]);
    0.5 * norm(cross(e1, e2))
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// The welded index of every vertex of `mesh`: vertices with bit-identical
/// coordinates (±0 alike) share one.
fn weld(mesh: &TriMesh) -> Vec<usize> {
    let key = |p: [f32; 3]| p.map(|c| if c == 0.0 { 0u32 } else { c.to_bits() });
    let mut ids: HashMap<[u32; 3], usize> = HashMap::new();
    mesh.positions()
        .iter()
        .map(|&p| {
            let next = ids.len();
            *ids.entry(key(p)).or_insert(next)
        })
        .collect()
}

/// The connected components of `mesh` after welding, as triangle lists in
/// order of their first triangle; components with no positive area are left out.
pub fn components(mesh: &TriMesh) -> Vec<Vec<usize>> {
    welded_components(mesh, &weld(mesh))
}

/// [`components`] with the welded indices ([`weld`]) already taken.
fn welded_components(mesh: &TriMesh, welded: &[usize]) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..welded.len()).collect();
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|v| welded[v as usize]);
        union(&mut parent, a, b);
        union(&mut parent, a, c);
    }
    let mut index: HashMap<usize, usize> = HashMap::new();
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (i, t) in mesh.triangles().iter().enumerate() {
        let root = find(&mut parent, welded[t[0] as usize]);
        let next = out.len();
        let k = *index.entry(root).or_insert(next);
        if k == out.len() {
            out.push(Vec::new());
        }
        out[k].push(i);
    }
    out.retain(|tris| tris.iter().any(|&i| area(&mesh.corners(i)) > 0.0));
    out
}

/// Up to [`PROBES`] vertices of the boundary of `tris` (the ends of its
/// edges that one triangle alone uses, after welding), evenly spread in
/// order of their welded index; empty when `tris` is closed.
fn boundary_probes(mesh: &TriMesh, welded: &[usize], tris: &[usize]) -> Vec<[f64; 3]> {
    let mut uses: HashMap<(usize, usize), u32> = HashMap::new();
    for &t in tris {
        let v = mesh.triangles()[t].map(|v| welded[v as usize]);
        for (a, b) in [(v[0], v[1]), (v[1], v[2]), (v[2], v[0])] {
            if a != b {
                *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
    }
    let mut ends: Vec<usize> = uses
        .into_iter()
        .filter(|&(_, n)| n == 1)
        .flat_map(|((a, b), _)| [a, b])
        .collect();
    // The map's order is not fixed; the probes must be.
    ends.sort_unstable();
    ends.dedup();
    if ends.is_empty() {
        return Vec::new();
    }
    let mut position: HashMap<usize, [f32; 3]> = HashMap::with_capacity(ends.len());
    for &t in tris {
        for v in mesh.triangles()[t] {
            position
                .entry(welded[v as usize])
                .or_insert(mesh.positions()[v as usize]);
        }
    }
    let step = ends.len().div_ceil(PROBES).max(1);
    ends.iter().step_by(step).map(|w| position[w].map(f64::from)).collect()
}

fn bounds_of(mesh: &TriMesh, tris: &[usize]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in tris {
        for p in mesh.corners(i) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    (lo, hi)
}

/// Gap between two boxes (0 when they overlap), input units.
fn box_gap(a: &([f64; 3], [f64; 3]), b: &([f64; 3], [f64; 3])) -> f64 {
    (0..3)
        .map(|k| (a.0[k] - b.1[k]).max(b.0[k] - a.1[k]).max(0.0).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn diagonal(b: &([f64; 3], [f64; 3])) -> f64 {
    norm(sub(b.1, b.0))
}

fn sub_mesh(mesh: &TriMesh, tris: &[usize]) -> Result<TriMesh> {
    let mut map: HashMap<u32, u32> = HashMap::new();
    let mut positions = Vec::new();
    let mut triangles = Vec::with_capacity(tris.len());
    for &i in tris {
        let t = mesh.triangles()[i].map(|v| {
            let next = positions.len() as u32;
            *map.entry(v).or_insert_with(|| {
                positions.push(mesh.positions()[v as usize]);
                next
            })
        });
        triangles.push(t);
    }
    TriMesh::new(positions, triangles)
}

/// Up to [`PROBES`] of the component's vertices, evenly spread.
fn probes(mesh: &TriMesh, tris: &[usize]) -> Vec<[f64; 3]> {
    let step = (3 * tris.len()).div_ceil(PROBES).max(1);
    (0..3 * tris.len())
        .step_by(step)
        .map(|k| mesh.corners(tris[k / 3])[k % 3])
        .collect()
}

/// What [`join`] finds of a list of items (components, or a soup's units).
struct Joined {
    /// The items that are one part: each sorted, in order of their first item.
    groups: Vec<Vec<usize>>,
    /// For every item, the least item of its piece: the items joined because
    /// one closes another's opening, whose thickness is measured together.
    piece: Vec<usize>,
}

/// Joins items that come within `tol` (input units) of each other or
/// interpenetrate, or of which one closes the other's opening (every
/// boundary probe of it within `close_tol` of the other's triangles: module
/// docs, step 3).
fn join(mesh: &TriMesh, welded: &[usize], items: &[Vec<usize>], tol: f64, close_tol: f64) -> Joined {
    let n = items.len();
    if n < 2 {
        return Joined {
            groups: vec![(0..n).collect()],
            piece: (0..n).collect(),
        };
    }
    let boxes: Vec<_> = items.iter().map(|c| bounds_of(mesh, c)).collect();
    let reach = tol.max(close_tol);
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .filter(|&(i, j)| box_gap(&boxes[i], &boxes[j]) <= reach)
        .collect();
    let mut involved = vec![false; n];
    for &(i, j) in &pairs {
        involved[i] = true;
        involved[j] = true;
    }
    // One winding-number hierarchy per item that has a candidate pair, its
    // probes and its boundary's probes.
    type Solid = (WindingNumber, Vec<[f64; 3]>, Vec<[f64; 3]>);
    let solids: Vec<Option<Solid>> = (0..n)
        .into_par_iter()
        .map(|i| {
            if !involved[i] {
                return Ok(None);
            }
            let m = sub_mesh(mesh, &items[i])?;
            let open = if close_tol > 0.0 {
                boundary_probes(mesh, welded, &items[i])
            } else {
                Vec::new()
            };
            Ok(Some((WindingNumber::new(&m), probes(mesh, &items[i]), open)))
        })
        .collect::<Result<_>>()
        .unwrap_or_else(|_: Error| vec![None; n]);
    let reaches = |from: usize, to: usize| -> bool {
        let (Some((_, pts, _)), Some((wn, _, _))) = (&solids[from], &solids[to]) else {
            return false;
        };
        pts.iter()
            .any(|&p| wn.distance_within(p, tol.max(f64::MIN_POSITIVE)) < tol || wn.winding(p).abs() >= 0.5)
    };
    let closes = |from: usize, to: usize| -> bool {
        let (Some((_, _, open)), Some((wn, _, _))) = (&solids[from], &solids[to]) else {
            return false;
        };
        !open.is_empty() && open.iter().all(|&p| wn.distance_within(p, close_tol) < close_tol)
    };
    let found: Vec<(bool, bool)> = pairs
        .par_iter()
        .map(|&(i, j)| {
            let closed = closes(i, j) || closes(j, i);
            let touch = closed || (box_gap(&boxes[i], &boxes[j]) <= tol && (reaches(i, j) || reaches(j, i)));
            (touch, closed)
        })
        .collect();
    let mut parent: Vec<usize> = (0..n).collect();
    let mut piece: Vec<usize> = (0..n).collect();
    for (&(i, j), &(touch, closed)) in pairs.iter().zip(&found) {
        if touch {
            union(&mut parent, i, j);
        }
        if closed {
            union(&mut piece, i, j);
        }
    }
    let piece = group_by_root(&mut piece).into_iter().fold(vec![0; n], |mut out, g| {
        for &i in &g {
            out[i] = g[0];
        }
        out
    });
    Joined {
        groups: group_by_root(&mut parent),
        piece,
    }
}

fn group_by_root(parent: &mut [usize]) -> Vec<Vec<usize>> {
    let n = parent.len();
    let mut index: HashMap<usize, usize> = HashMap::new();
    let mut out: Vec<Vec<usize>> = Vec::new();
    for i in 0..n {
        let r = find(parent, i);
        let next = out.len();
        let k = *index.entry(r).or_insert(next);
        if k == out.len() {
            out.push(Vec::new());
        }
        out[k].push(i);
    }
    out
}

/// Joins the smallest group into its nearest neighbour until at most `max`
/// remain, preferring a neighbour of the same main group (`labels`: each
/// triangle's group, module docs).
fn cap_parts(
    mesh: &TriMesh,
    comps: &[Vec<usize>],
    labels: Option<&[u32]>,
    mut groups: Vec<Vec<usize>>,
    max: usize,
) -> Vec<Vec<usize>> {
    let max = max.max(1);
    if groups.len() <= max {
        return groups;
    }
    let merge_box = |a: ([f64; 3], [f64; 3]), b: ([f64; 3], [f64; 3])| {
        (
            [0, 1, 2].map(|k| a.0[k].min(b.0[k])),
            [0, 1, 2].map(|k| a.1[k].max(b.1[k])),
        )
    };
    let mut boxes: Vec<_> = groups
        .iter()
        .map(|g| {
            let tris: Vec<usize> = g.iter().flat_map(|&c| comps[c].iter().copied()).collect();
            bounds_of(mesh, &tris)
        })
        .collect();
    let mut group_areas: Vec<Vec<(u32, f64)>> = groups
        .iter()
        .map(|g| {
            let tris: Vec<usize> = g.iter().flat_map(|&c| comps[c].iter().copied()).collect();
            label_areas(mesh, &tris, labels)
        })
        .collect();
    let mut main: Vec<Option<u32>> = group_areas.iter().map(|a| main_label(a)).collect();
    while groups.len() > max {
        let small = (0..groups.len())
            .min_by(|&a, &b| diagonal(&boxes[a]).total_cmp(&diagonal(&boxes[b])).then(b.cmp(&a)))
            .unwrap_or(0);
        // Another group's part first ranks after every part of the same group.
        let other = |j: usize| main[j] != main[small];
        let near = (0..groups.len())
            .filter(|&j| j != small)
            .min_by(|&a, &b| {
                other(a)
                    .cmp(&other(b))
                    .then(box_gap(&boxes[small], &boxes[a]).total_cmp(&box_gap(&boxes[small], &boxes[b])))
                    .then(a.cmp(&b))
            })
            .unwrap_or(0);
        let g = groups.remove(small);
        let b = boxes.remove(small);
        let a = group_areas.remove(small);
        main.remove(small);
        let near = if near > small { near - 1 } else { near };
        groups[near].extend(g);
        groups[near].sort_unstable();
        boxes[near] = merge_box(boxes[near], b);
        merge_areas(&mut group_areas[near], &a);
        main[near] = main_label(&group_areas[near]);
    }
    groups.sort_by_key(|g| g.first().copied().unwrap_or(usize::MAX));
    groups
}

/// Thickness estimate of a component: 2·|volume| / area, the volume taken
/// about the component's centroid by the divergence theorem. A plate of
/// thickness t gives t, a rod of radius r gives r, a ball of radius r 2r/3;
/// an open sheet gives a small, origin-free figure (it encloses little).
pub fn thickness(mesh: &TriMesh, tris: &[usize]) -> (f64, f64) {
    let mut c = [0.0; 3];
    let mut total = 0.0;
    for &i in tris {
        let t = mesh.corners(i);
        let a = area(&t);
        for k in 0..3 {
            c[k] += a * (t[0][k] + t[1][k] + t[2][k]) / 3.0;
        }
        total += a;
    }
    if total.is_nan() || total <= 0.0 {
        return (0.0, 0.0);
    }
    let c = c.map(|v| v / total);
    let volume: f64 = tris
        .iter()
        .map(|&i| {
            let [p, q, r] = mesh.corners(i).map(|p| sub(p, c));
            let x = cross(q, r);
            (p[0] * x[0] + p[1] * x[1] + p[2] * x[2]) / 6.0
        })
        .sum();
    (2.0 * volume.abs() / total, total)
}

/// Share of a thin part's area its thick components must carry for
/// [`split_thin`] to separate them.
pub const SPLIT_SHARE: f64 = 0.05;

/// The pieces of a thin part (`grid.rs`) with its thin and its thick
/// components apart: `thin(t)` says whether a component of thickness `t`
/// (input units) is thin. Each side is split again into touching groups
/// (tolerance `tol`, input units), since two doors may touch the carcass
/// between them and not each other. The pieces are ordered by their first
/// triangle. `None` when every component is of one kind, when the thick
/// ones carry less than [`SPLIT_SHARE`] of the area (a few stray knobs are
/// not worth a grid of their own), or when the part has more than
/// [`MAX_COMPONENTS`] components (a soup split by its groups).
///
/// Why: a part is as thin as its thinnest real piece (`grid.rs`), so one
/// thin panel put a whole cabinet, carcass and all, on a shell, and the
/// volume its panels enclose was lost (IoU 0.944 → 0.795, docs/bench-import.md).
pub(super) fn split_thin(
    part: &Part,
    thin: impl Fn(f64) -> bool,
    tol: f64,
    close_tol: f64,
) -> Result<Option<Vec<Part>>> {
    let mesh = &part.mesh;
    let welded = weld(mesh);
    let comps = welded_components(mesh, &welded);
    // A soup split by its groups (module docs) can reach here with more
    // components than the pairwise touch test is bounded for.
    if comps.len() > MAX_COMPONENTS {
        return Ok(None);
    }
    // The units are the pieces: a lid is thin or thick with the pot it closes.
    let piece = join(mesh, &welded, &comps, tol, close_tol).piece;
    let mut pieces = piece_triangles(&comps, 0..comps.len(), &piece);
    for tris in &mut pieces {
        tris.sort_unstable();
    }
    let measured: Vec<(f64, f64)> = pieces.iter().map(|c| thickness(mesh, c)).collect();
    let total: f64 = measured.iter().map(|m| m.1).sum();
    let (thin_side, thick_side): (Vec<usize>, Vec<usize>) = (0..pieces.len()).partition(|&i| thin(measured[i].0));
    let thick_area: f64 = thick_side.iter().map(|&i| measured[i].1).sum();
    if thin_side.is_empty() || thick_side.is_empty() || thick_area < SPLIT_SHARE * total {
        return Ok(None);
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut in_piece: Vec<usize> = (0..pieces.len()).collect();
    for side in [&thick_side, &thin_side] {
        let sub: Vec<Vec<usize>> = side.iter().map(|&i| pieces[i].clone()).collect();
        let joined = join(mesh, &welded, &sub, tol, close_tol);
        for (k, &p) in joined.piece.iter().enumerate() {
            in_piece[side[k]] = side[p];
        }
        groups.extend(
            joined
                .groups
                .into_iter()
                .map(|g| g.into_iter().map(|k| side[k]).collect::<Vec<usize>>()),
        );
    }
    groups.sort_by_key(|g| g.iter().map(|&c| pieces[c][0]).min().unwrap_or(usize::MAX));
    groups
        .iter()
        .map(|g| build_part(mesh, &pieces, g, &in_piece))
        .collect::<Result<Vec<_>>>()
        .map(Some)
}

/// The triangles of each piece among the items `members` (`piece`: each
/// item's piece, [`Joined::piece`]), in order of the pieces' first member,
/// each piece's items concatenated in member order.
fn piece_triangles(items: &[Vec<usize>], members: impl Iterator<Item = usize>, piece: &[usize]) -> Vec<Vec<usize>> {
    let mut slot: HashMap<usize, usize> = HashMap::new();
    let mut out: Vec<Vec<usize>> = Vec::new();
    for c in members {
        let next = out.len();
        let k = *slot.entry(piece[c]).or_insert(next);
        if k == out.len() {
            out.push(Vec::new());
        }
        out[k].extend_from_slice(&items[c]);
    }
    out
}

/// The part of the items `group`; its thickness is that of the thinnest of
/// its pieces (`piece`: each item's piece, [`Joined::piece`]) carrying at
/// least 5 % of its area.
fn build_part(mesh: &TriMesh, items: &[Vec<usize>], group: &[usize], piece: &[usize]) -> Result<Part> {
    let mut tris: Vec<usize> = group.iter().flat_map(|&c| items[c].iter().copied()).collect();
    tris.sort_unstable();
    // A part is as thin as its thinnest real piece, not its mean; a lid is
    // measured with the pot it closes, since 2·volume / area of an open
    // surface alone is the volume its opening's cap would enclose, not a
    // thickness (module docs).
    let pieces = piece_triangles(items, group.iter().copied(), piece);
    let measured: Vec<(f64, f64)> = pieces.iter().map(|tris| thickness(mesh, tris)).collect();
    let total: f64 = measured.iter().map(|m| m.1).sum();
    let thickness = measured
        .iter()
        .filter(|m| m.1 >= 0.05 * total)
        .map(|m| m.0)
        .fold(f64::INFINITY, f64::min);
    Ok(Part {
        mesh: sub_mesh(mesh, &tris)?,
        components: group.len(),
        bounds: bounds_of(mesh, &tris),
        thickness: if thickness.is_finite() { thickness } else { 0.0 },
        grid: None,
        shell: None,
        fit: None,
        fallback: false,
        copy: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An axis-aligned box as 8 vertices and 12 outward triangles.
    pub(crate) use crate::testing::cube;

    fn boxes(list: &[([f32; 3], [f32; 3])]) -> TriMesh {
        let mut m = TriMesh::default();
        for &(lo, hi) in list {
            let (v, t) = cube(lo, hi);
            m.append(&TriMesh::new(v, t).unwrap()).unwrap();
        }
        m
    }

    fn split(mesh: &TriMesh, opts: &ImportOptions) -> Vec<Part> {
        split_grouped(mesh, &[], opts).unwrap()
    }

    #[test]
    fn separate_boxes_are_parts_and_touching_ones_are_one() {
        let apart = boxes(&[([0.0; 3], [1.0; 3]), ([2.0, 0.0, 0.0], [3.0, 1.0, 1.0])]);
        assert_eq!(split(&apart, &ImportOptions::DEFAULT).len(), 2);
        // Face to face, and one pushed into the other: one part each time.
        let touching = boxes(&[([0.0; 3], [1.0; 3]), ([1.0, 0.0, 0.0], [2.0, 1.0, 1.0])]);
        assert_eq!(split(&touching, &ImportOptions::DEFAULT).len(), 1);
        let inside = boxes(&[([0.0; 3], [1.0; 3]), ([0.4, 0.4, 0.4], [0.6, 0.6, 1.5])]);
        assert_eq!(split(&inside, &ImportOptions::DEFAULT).len(), 1);
        let mut off = ImportOptions::DEFAULT;
        off.split_parts = false;
        assert_eq!(split(&apart, &off).len(), 1);
    }

    #[test]
    fn a_seam_with_duplicated_vertices_is_welded() {
        // A box whose every triangle has its own three vertices (an STL soup).
        let (v, t) = cube([0.0; 3], [1.0; 3]);
        let soup_v: Vec<[f32; 3]> = t.iter().flat_map(|tri| tri.map(|i| v[i as usize])).collect();
        let soup_t: Vec<[u32; 3]> = (0..t.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        let mesh = TriMesh::new(soup_v, soup_t).unwrap();
        assert_eq!(components(&mesh).len(), 1);
        assert_eq!(split(&mesh, &ImportOptions::DEFAULT).len(), 1);
    }

    #[test]
    fn the_part_cap_joins_the_smallest_into_the_nearest() {
        let mesh = boxes(&[
            ([0.0; 3], [1.0; 3]),
            ([3.0, 0.0, 0.0], [4.0, 1.0, 1.0]),
            ([1.5, 0.0, 0.0], [1.6, 0.1, 0.1]),
        ]);
        let mut opts = ImportOptions::DEFAULT;
        assert_eq!(split(&mesh, &opts).len(), 3);
        opts.max_parts = 2;
        let parts = split(&mesh, &opts);
        assert_eq!(parts.len(), 2);
        // The small box is nearer the first.
        assert_eq!(parts[0].components, 2);
        assert_eq!(parts[0].bounds.1[0], f64::from(1.6f32));
        // In the second box's group, it joins the second: the cap prefers
        // a part of the same group; with hints off, the nearest again.
        let groups = ranges(&[(0, 12), (12, 36)]);
        let parts = split_grouped(&mesh, &groups, &opts).unwrap();
        assert_eq!((parts.len(), parts[1].components), (2, 2));
        assert_eq!(parts[1].bounds.0[0], f64::from(1.5f32));
        opts.hints = false;
        assert_eq!(split_grouped(&mesh, &groups, &opts).unwrap()[0].components, 2);
    }

    #[test]
    fn thickness_of_a_plate_and_of_a_cube() {
        let plate = boxes(&[([0.0; 3], [1.0, 1.0, 0.01])]);
        let all: Vec<usize> = (0..12).collect();
        let (t, _) = thickness(&plate, &all);
        assert!((t - 0.01).abs() < 0.001, "{t}");
        let cube = boxes(&[([0.0; 3], [1.0; 3])]);
        let (t, a) = thickness(&cube, &all);
        assert!((t - 1.0 / 3.0).abs() < 1e-9 && (a - 6.0).abs() < 1e-9, "{t} {a}");
    }

    #[test]
    fn split_thin_separates_thin_from_thick_components() {
        // A block with a panel on it, and a second panel on its far side:
        // the panels touch the block, not each other.
        let mesh = boxes(&[
            ([0.0; 3], [1.0; 3]),
            ([0.1, 0.1, 1.0], [0.9, 0.9, 1.01]),
            ([0.1, 0.1, -0.01], [0.9, 0.9, 0.0]),
        ]);
        let mut parts = split(&mesh, &ImportOptions::DEFAULT);
        assert_eq!(parts.len(), 1);
        let part = parts.remove(0);
        let pieces = split_thin(&part, |t| t < 0.05, 1e-3, 0.0).unwrap().unwrap();
        assert_eq!(pieces.len(), 3, "block, and each panel on its own");
        let t: Vec<f64> = pieces.iter().map(|p| p.thickness).collect();
        assert!((t[0] - 1.0 / 3.0).abs() < 1e-6 && t[1] < 0.01 && t[2] < 0.01, "{t:?}");
        assert_eq!(pieces.iter().map(|p| p.mesh.triangle_count()).sum::<usize>(), 36);
        // Every component of one kind: nothing to split.
        assert!(split_thin(&part, |_| true, 1e-3, 0.0).unwrap().is_none());
        assert!(split_thin(&part, |_| false, 1e-3, 0.0).unwrap().is_none());
        // Thick pieces below the share are not worth a grid of their own.
        // (A plate 0.0098 thick by 2V/A, a cube of edge 0.06 on it: 0.02.)
        let plate = boxes(&[([0.0; 3], [1.0, 1.0, 0.01]), ([0.5, 0.5, 0.01], [0.56, 0.56, 0.07])]);
        let part = split(&plate, &ImportOptions::DEFAULT).remove(0);
        assert_eq!(part.components, 2);
        assert!(split_thin(&part, |t| t < 0.015, 1e-3, 0.0).unwrap().is_none());
    }

    /// A unit box open at the top (no z = 1 face) and the quad `sheet`.
    fn pot_with(sheet: [[f32; 3]; 4]) -> TriMesh {
        let (v, t) = cube([0.0; 3], [1.0; 3]);
        let top = |tri: &[u32; 3]| tri.iter().all(|&i| v[i as usize][2] == 1.0);
        let open: Vec<[u32; 3]> = t.iter().copied().filter(|tri| !top(tri)).collect();
        assert_eq!(open.len(), 10);
        let mut m = TriMesh::new(v, open).unwrap();
        m.append(&TriMesh::new(sheet.to_vec(), vec![[0, 1, 2], [0, 2, 3]]).unwrap())
            .unwrap();
        m
    }

    /// The box of [`pot_with`] with a lid just above its opening.
    fn pot_and_lid() -> TriMesh {
        let (lo, hi, z) = (0.01, 0.99, 1.01);
        pot_with([[lo, lo, z], [hi, lo, z], [hi, hi, z], [lo, hi, z]])
    }

    #[test]
    fn boundary_probes_are_the_ends_of_edges_one_triangle_uses() {
        let mesh = pot_and_lid();
        let welded = weld(&mesh);
        let comps = components(&mesh);
        assert_eq!(comps.len(), 2);
        let mut rim = boundary_probes(&mesh, &welded, &comps[0]);
        rim.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let expect: Vec<[f64; 3]> = [[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]]
            .iter()
            .map(|&[x, y]| [x, y, 1.0])
            .collect();
        assert_eq!(rim, expect, "the open box's rim");
        assert_eq!(
            boundary_probes(&mesh, &welded, &comps[1]).len(),
            4,
            "the sheet's corners"
        );
        let closed = boxes(&[([0.0; 3], [1.0; 3])]);
        let all: Vec<usize> = (0..12).collect();
        assert!(boundary_probes(&closed, &weld(&closed), &all).is_empty());
    }

    #[test]
    fn a_lid_that_closes_an_opening_joins_its_part_and_its_thickness() {
        // The sheet's rim is 0.017 from the box's, above the touch
        // tolerance (0.0035) and below the closing one (0.035).
        let mesh = pot_and_lid();
        let parts = split(&mesh, &ImportOptions::DEFAULT);
        assert_eq!(parts.len(), 1);
        // Measured together, a box's 2V/A (1/3), not the flat sheet's 0.
        assert!((parts[0].thickness - 1.0 / 3.0).abs() < 0.02, "{}", parts[0].thickness);
        let mut off = ImportOptions::DEFAULT;
        off.close_tolerance = 0.0;
        assert_eq!(split(&mesh, &off).len(), 2);
        // One part without the split still measures the pair as one piece.
        let mut whole = ImportOptions::DEFAULT;
        whole.split_parts = false;
        assert!((split(&mesh, &whole)[0].thickness - 1.0 / 3.0).abs() < 0.02);
        off.split_parts = false;
        assert!(split(&mesh, &off)[0].thickness < 0.01);
        // A flag beside the box, reaching 0.5 above it, closes nothing: its
        // top corners are far from the box and the box's rim is far from
        // it, so it is a part of its own.
        let (x, y0, y1) = (1.01, 0.2, 0.8);
        let flag = pot_with([[x, y0, 0.5], [x, y1, 0.5], [x, y1, 1.5], [x, y0, 1.5]]);
        assert_eq!(split(&flag, &ImportOptions::DEFAULT).len(), 2);
    }

    fn split_grouped(mesh: &TriMesh, groups: &[MeshGroup], opts: &ImportOptions) -> Result<Vec<Part>> {
        let progress = |_: super::super::Stage, _: usize, _: usize| {};
        let mut state = State::new(mesh, &progress);
        state.groups = groups;
        run(&mut state, opts)?;
        Ok(state.parts)
    }

    /// Unnamed groups of the triangles `start..end` of each pair.
    fn ranges(list: &[(usize, usize)]) -> Vec<MeshGroup> {
        list.iter()
            .map(|&(start, end)| MeshGroup {
                name: None,
                triangles: start..end,
            })
            .collect()
    }

    /// `n` disconnected triangles (no shared vertex) in a row from `x0`.
    fn soup(n: usize, x0: f32) -> TriMesh {
        let v: Vec<[f32; 3]> = (0..n)
            .flat_map(|i| {
                let x = x0 + 0.01 * i as f32;
                [[x, 0.0, 0.0], [x + 0.005, 0.0, 0.0], [x, 0.005, 0.0]]
            })
            .collect();
        let t = (0..n as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        TriMesh::new(v, t).unwrap()
    }

    #[test]
    fn a_soup_is_split_by_its_groups() {
        let mut mesh = soup(2500, 0.0);
        mesh.append(&soup(2500, 100.0)).unwrap();
        let two = ranges(&[(0, 2500), (2500, 5000)]);
        let parts = split_grouped(&mesh, &two, &ImportOptions::DEFAULT).unwrap();
        assert_eq!(parts.len(), 2);
        assert_eq!((parts[0].components, parts[1].components), (2500, 2500));
        assert!(parts[1].bounds.0[0] >= 100.0);
        // No hint: one part, as before hints; and so with hints off, or one group.
        assert_eq!(split_grouped(&mesh, &[], &ImportOptions::DEFAULT).unwrap().len(), 1);
        let mut off = ImportOptions::DEFAULT;
        off.hints = false;
        assert_eq!(split_grouped(&mesh, &two, &off).unwrap().len(), 1);
        assert_eq!(
            split_grouped(&mesh, &ranges(&[(0, 5000)]), &ImportOptions::DEFAULT)
                .unwrap()
                .len(),
            1
        );
        // Groups that touch are one part, as components are: the second
        // group's soup starts where the first ends.
        let mut touching = soup(2500, 0.0);
        touching.append(&soup(2500, 25.0)).unwrap();
        assert_eq!(
            split_grouped(&touching, &two, &ImportOptions::DEFAULT).unwrap().len(),
            1
        );
    }

    #[test]
    fn a_closed_box_split_into_two_groups_at_a_seam_stays_one_part() {
        // A soup far away (so the mesh is past MAX_COMPONENTS and the
        // groups decide), then a box whose triangles 0..6 and 6..12 are two
        // groups: its halves share welded vertices, one component.
        let mut mesh = soup(MAX_COMPONENTS + 10, 100.0);
        let n = mesh.triangle_count();
        mesh.append(&boxes(&[([0.0; 3], [1.0; 3])])).unwrap();
        let groups = ranges(&[(0, n), (n, n + 6), (n + 6, n + 12)]);
        let parts = split_grouped(&mesh, &groups, &ImportOptions::DEFAULT).unwrap();
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[1].mesh.triangle_count(), 12, "the box is whole");
        // Its halves apart (own vertices, one moved by 1e-6): not welded,
        // but touching, so still one part.
        let (v, t) = cube([0.0; 3], [1.0; 3]);
        let mut halves = soup(MAX_COMPONENTS + 10, 100.0);
        for (k, shift) in [(0..6, 0.0f32), (6..12, 1e-6)] {
            let vs: Vec<[f32; 3]> = v.iter().map(|p| p.map(|c| c + shift)).collect();
            halves.append(&TriMesh::new(vs, t[k].to_vec()).unwrap()).unwrap();
        }
        let parts = split_grouped(&halves, &groups, &ImportOptions::DEFAULT).unwrap();
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[1].mesh.triangle_count(), 12, "the box is whole");
    }

    #[test]
    fn split_thin_leaves_a_part_of_more_than_max_components_whole() {
        // A soup and a block: thin and thick components, the block carrying
        // most of the area, but too many components for the touch test.
        let mut mesh = soup(MAX_COMPONENTS + 10, 10.0);
        mesh.append(&boxes(&[([0.0; 3], [1.0; 3])])).unwrap();
        let mut one = ImportOptions::DEFAULT;
        one.split_parts = false;
        let part = split(&mesh, &one).remove(0);
        assert!(split_thin(&part, |t| t < 0.05, 1e-3, 0.0).unwrap().is_none());
    }

    #[test]
    fn groups_past_the_mesh_or_overlapping_are_an_error() {
        let mesh = boxes(&[([0.0; 3], [1.0; 3])]);
        for bad in [ranges(&[(0, 13)]), ranges(&[(0, 8), (6, 12)])] {
            let e = split_grouped(&mesh, &bad, &ImportOptions::DEFAULT).unwrap_err();
            assert_eq!(e.kind_name(), "parameter", "{e}");
        }
    }

    #[test]
    fn a_mesh_without_area_is_an_error() {
        let mesh = TriMesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], vec![[0, 1, 2]]).unwrap();
        let progress = |_: super::super::Stage, _: usize, _: usize| {};
        let mut state = State::new(&mesh, &progress);
        let e = run(&mut state, &ImportOptions::DEFAULT).unwrap_err();
        assert!(e.to_string().contains("positive area"), "{e}");
    }
}
