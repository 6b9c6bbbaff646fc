//! Exact integer winding numbers of the closed components of a mesh on a
//! grid, by signed ray crossings.
//!
//! The generalized winding number is a sum over triangles, so it splits into
//! the part of the *closed* components and the part of the rest. A closed
//! component (after welding bit-identical vertices, every directed edge is
//! matched by as many reversed ones: the triangles form a 2-cycle) has an
//! integer winding number, constant between its sheets: at a point `p` it
//! is the signed count of the component's triangles a ray from `p` towards
//! +z passes through, +1 where the triangle faces +z and −1 where it faces
//! −z. That count costs one 2D point-in-triangle test per grid row a
//! triangle's shadow covers, instead of a hierarchical sum per voxel, so the
//! TSDF's sign of a closed mesh is nearly free (`tsdf.rs`).
//!
//! # How the count stays exact
//! The grid's rows run along z through the points `(x_i, y_j)`; a row meets
//! a triangle where `(x_i, y_j)` lies in the triangle's projection on the
//! xy plane. A row through an edge or a vertex of the projection is where a
//! naive test counts a crossing twice or not at all. Here each side test is
//! the exact sign of `orient2d` (Shewchuk's adaptive predicate, the `robust`
//! crate), taken with the edge's endpoints in a canonical order so that two
//! triangles sharing an edge see exactly opposite signs, and a zero is
//! resolved as if the row were moved by `(ε, ε²)` (simulation of
//! simplicity): the sign of `−Δy`, or of `Δx` when the edge is parallel to
//! x. The moved row is in general position, so it crosses every sheet of a
//! closed component exactly once, and the count is the exact winding number
//! of the moved row. Triangles whose projection is a segment or a point
//! never count (they are crossed by no moved row). The crossing's height
//! comes from the triangle's plane in floating point; it only decides the
//! side of voxels within rounding of the surface, whose distance is ~0. A
//! crossing at exactly a voxel's height counts as below it, so with the row's
//! move the voxel is taken as moved by `(ε, ε², ε³)`: a voxel exactly on the
//! surface is inside where the surface faces −x, −y or −z.
//!
//! A row whose crossings do not sum to zero would betray an error; the
//! caller then falls back to the winding number for every voxel, as it does
//! when the rows would cost more than [`WORK_PER_VOXEL`] tests per voxel, or
//! one x slab more than [`SLAB_WORK_PER_VOXEL`] per voxel of the slab (the
//! memory of its crossings).

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use robust::{orient2d, Coord};

use crate::model::disjoint::{find, union};

/// Budget of 2D tests for the crossings, per grid voxel: beyond it (a mesh
/// of many large overlapping triangles) the winding number is cheaper.
pub const WORK_PER_VOXEL: u64 = 4;

/// A triangle's corners.
pub type Tri = [[f64; 3]; 3];

/// Budget of 2D tests in one x slab of the grid, per voxel of the slab: it
/// bounds the slab's list of crossings (16 bytes each) while it is sorted.
pub const SLAB_WORK_PER_VOXEL: u64 = 16;

/// Splits the winding number of `tris` into an exactly countable part and
/// a rest: returns `(closed, rest)` with `closed` a closed surface (a
/// 2-cycle) and `w(tris) = w(closed) + w(rest)` everywhere.
///
/// A component (triangles sharing welded vertices, bit-identical
/// coordinates) is closed when every directed edge `u → v` occurs as often as
/// `v → u`; it goes to `closed` as it is. An open component's boundary (its
/// edges that do not cancel) is closed by a cone: the triangles `[O, u, v]`
/// over its boundary edges `u → v`, `O` the mean of their starts, whose own
/// boundary is the component's. The component and the cone reversed are a
/// closed surface (`closed`), and the cone goes to `rest`. A component with
/// more boundary edges than triangles (a soup) goes to `rest` whole
/// instead, as its cone would be larger. Deterministic: the cone's
/// triangles follow the vertices' first use.
pub fn split_closed(tris: &[Tri]) -> (Vec<Tri>, Vec<Tri>) {
    let mut ids: HashMap<[u64; 3], u32> = HashMap::with_capacity(tris.len());
    let mut pos: Vec<[f64; 3]> = Vec::new();
    let vert: Vec<[u32; 3]> = tris
        .iter()
        .map(|t| {
            t.map(|p| {
                let next = ids.len() as u32;
                let id = *ids.entry(p.map(f64::to_bits)).or_insert(next);
                if id == next {
                    pos.push(p);
                }
                id
            })
        })
        .collect();
    let mut parent: Vec<usize> = (0..pos.len()).collect();
    for v in &vert {
        union(&mut parent, v[0] as usize, v[1] as usize);
        union(&mut parent, v[0] as usize, v[2] as usize);
    }
    // Net count of each undirected edge, + for u → v with u < v.
    let mut net: HashMap<(u32, u32), i64> = HashMap::with_capacity(tris.len() * 2);
    for v in &vert {
        for (a, b) in [(v[0], v[1]), (v[1], v[2]), (v[2], v[0])] {
            if a != b {
                *net.entry((a.min(b), a.max(b))).or_insert(0) += if a < b { 1 } else { -1 };
            }
        }
    }
    // The boundary edges, by component, in a fixed order.
    let mut boundary: Vec<(u32, u32, u32)> = Vec::new();
    for (&(a, b), &c) in &net {
        let (u, v) = if c > 0 { (a, b) } else { (b, a) };
        let root = find(&mut parent, a as usize) as u32;
        for _ in 0..c.unsigned_abs() {
            boundary.push((root, u, v));
        }
    }
    boundary.sort_unstable();
    let mut size = vec![0usize; pos.len()];
    for v in &vert {
        size[find(&mut parent, v[0] as usize)] += 1;
    }
    // Per root: 0 closed, 1 closed by its cone, 2 to the rest whole.
    let mut fate = vec![0u8; pos.len()];
    let (mut closed, mut rest) = (Vec::with_capacity(tris.len()), Vec::new());
    for edges in boundary.chunk_by(|x, y| x.0 == y.0) {
        let root = edges[0].0 as usize;
        if edges.len() > size[root] {
            fate[root] = 2;
            continue;
        }
        fate[root] = 1;
        let mut o = [0.0; 3];
        for &(_, u, _) in edges {
            for k in 0..3 {
                o[k] += pos[u as usize][k];
            }
        }
        let o = o.map(|c| c / edges.len() as f64);
        for &(_, u, v) in edges {
            let (pu, pv) = (pos[u as usize], pos[v as usize]);
            rest.push([o, pu, pv]);
            closed.push([o, pv, pu]);
        }
    }
    for (t, v) in tris.iter().zip(&vert) {
        if fate[find(&mut parent, v[0] as usize)] == 2 {
            rest.push(*t);
        } else {
            closed.push(*t);
        }
    }
    (closed, rest)
}

/// The integer winding number of the closed triangles `tris` at every voxel
/// `(ix, iy, iz)` of the `n³` grid with coordinates `coord(i)` on every axis
/// (index `(ix·n + iy)·n + iz`), saturated to `i16`. `None` when the rows
/// would cost more than [`WORK_PER_VOXEL`] tests a voxel, or when a row's
/// crossings do not cancel (module docs); the caller then uses the winding
/// number instead.
pub fn grid_winding(tris: &[[[f64; 3]; 3]], n: usize, coord: &(dyn Fn(usize) -> f64 + Sync)) -> Option<Vec<i16>> {
    let lo = coord(0);
    let h = coord(1) - lo;
    let last = (n - 1) as f64;
    // Index range of grid lines inside [a, b] on one axis.
    let range = |a: f64, b: f64| -> Option<(usize, usize)> {
        let i = ((a - lo) / h).ceil().max(0.0);
        let j = ((b - lo) / h).floor().min(last);
        // Rounding in the division may drop a line on the boundary; the
        // exact test below decides, so widen by one line each way.
        let (i, j) = ((i - 1.0).max(0.0), (j + 1.0).min(last));
        (i <= j).then_some((i as usize, j as usize))
    };
    let mut boxes: Vec<(u32, [usize; 4])> = Vec::new();
    let mut work = 0u64;
    for (k, t) in tris.iter().enumerate() {
        let [a, b, c] = t.map(xy);
        if orient2d(a, b, c) == 0.0 {
            continue;
        }
        let (Some((x0, x1)), Some((y0, y1))) = (
            range(a.x.min(b.x).min(c.x), a.x.max(b.x).max(c.x)),
            range(a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y)),
        ) else {
            continue;
        };
        work += ((x1 - x0 + 1) * (y1 - y0 + 1)) as u64;
        boxes.push((k as u32, [x0, x1, y0, y1]));
    }
    let voxels = (n as u64).pow(3);
    if work > WORK_PER_VOXEL.saturating_mul(voxels) {
        return None;
    }
    // The triangles over each x line (CSR), at most half an entry a voxel,
    // and the tests of each x slab, which bound its crossings' memory.
    let mut start = vec![0usize; n + 1];
    let mut slab_work = vec![0u64; n];
    for (_, r) in &boxes {
        for ix in r[0]..=r[1] {
            start[ix + 1] += 1;
            slab_work[ix] += (r[3] - r[2] + 1) as u64;
        }
    }
    let per_slab = SLAB_WORK_PER_VOXEL * (n as u64).pow(2);
    if start.iter().map(|&c| c as u64).sum::<u64>() > voxels / 2 || slab_work.iter().any(|&w| w > per_slab) {
        return None;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut slab = vec![0u32; start[n]];
    for (bi, (_, r)) in boxes.iter().enumerate() {
        for ix in r[0]..=r[1] {
            slab[fill[ix]] = bi as u32;
            fill[ix] += 1;
        }
    }
    let broken = AtomicBool::new(false);
    let mut w = vec![0i16; n * n * n];
    w.par_chunks_mut(n * n).enumerate().for_each(|(ix, out)| {
        let x = coord(ix);
        let mut hits: Vec<(u32, f64, i8)> = Vec::new();
        for &bi in &slab[start[ix]..start[ix + 1]] {
            let (k, r) = boxes[bi as usize];
            let t = &tris[k as usize];
            for iy in r[2]..=r[3] {
                let p = Coord { x, y: coord(iy) };
                if let Some((s, z)) = crossing(t, p) {
                    hits.push((iy as u32, z, s));
                }
            }
        }
        hits.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let mut rows = hits.chunk_by(|a, b| a.0 == b.0).peekable();
        for iy in 0..n {
            let row = match rows.peek() {
                Some(r) if r[0].0 as usize == iy => rows.next().unwrap_or(&[]),
                _ => &[],
            };
            if row.iter().map(|c| c.2 as i64).sum::<i64>() != 0 {
                broken.store(true, Ordering::Relaxed);
                return;
            }
            // w(z) = Σ s over the crossings above z = −Σ s over those at or below.
            let mut next = 0;
            let mut below = 0i64;
            for (iz, v) in out[iy * n..(iy + 1) * n].iter_mut().enumerate() {
                let z = coord(iz);
                while next < row.len() && row[next].1 <= z {
                    below += row[next].2 as i64;
                    next += 1;
                }
                *v = (-below).clamp(i16::MIN as i64, i16::MAX as i64) as i16;
            }
        }
    });
    (!broken.into_inner()).then_some(w)
}

fn xy(p: [f64; 3]) -> Coord<f64> {
    Coord { x: p[0], y: p[1] }
}

/// Where the row through `p` (along z) crosses triangle `t`: the triangle's
/// facing (+1 towards +z) and the height, or `None` (module docs).
fn crossing(t: &[[f64; 3]; 3], p: Coord<f64>) -> Option<(i8, f64)> {
    let [a, b, c] = t.map(xy);
    let s = side(a, b, p);
    if s == 0 || side(b, c, p) != s || side(c, a, p) != s {
        return None;
    }
    // Barycentric weights from the (floating) areas: the height only needs
    // to be close.
    let (wa, wb, wc) = (orient2d(b, c, p), orient2d(c, a, p), orient2d(a, b, p));
    let sum = wa + wb + wc;
    let z = if sum != 0.0 {
        (wa * t[0][2] + wb * t[1][2] + wc * t[2][2]) / sum
    } else {
        (t[0][2] + t[1][2] + t[2][2]) / 3.0
    };
    Some((s, z))
}

/// The side of `p` from the directed edge `a → b` (+1 left, −1 right), exact,
/// with `p` moved by `(ε, ε²)` when it lies on the edge's line; 0 only for a
/// degenerate edge. The edge is evaluated in a canonical order so the two
/// triangles on it see opposite signs.
fn side(a: Coord<f64>, b: Coord<f64>, p: Coord<f64>) -> i8 {
    let (u, v, flip) = if (a.x, a.y) < (b.x, b.y) { (a, b, 1) } else { (b, a, -1) };
    let e = orient2d(u, v, p);
    let s = if e > 0.0 {
        1
    } else if e < 0.0 {
        -1
    } else {
        // d orient / d p = (−(v.y − u.y), v.x − u.x).
        let dy = v.y - u.y;
        if dy != 0.0 {
            if dy < 0.0 {
                1
            } else {
                -1
            }
        } else if v.x != u.x {
            if v.x > u.x {
                1
            } else {
                -1
            }
        } else {
            0
        }
    };
    s * flip
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::TriMesh;
    use crate::sdf::winding_exact;

    /// An axis-aligned box [lo, hi]³, outward, as 12 triangles.
    fn cube(lo: f64, hi: f64) -> Vec<[[f64; 3]; 3]> {
        let (v, t) = crate::testing::cube([lo as f32; 3], [hi as f32; 3]);
        t.iter().map(|t| t.map(|i| v[i as usize].map(f64::from))).collect()
    }

    fn mesh_of(tris: &[[[f64; 3]; 3]]) -> TriMesh {
        let p: Vec<[f32; 3]> = tris.iter().flatten().map(|q| q.map(|c| c as f32)).collect();
        let t = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        TriMesh::new(p, t).unwrap()
    }

    #[test]
    fn a_cube_is_closed_and_a_missing_face_is_capped_by_a_cone() {
        let c = cube(-0.5, 0.5);
        assert_eq!(split_closed(&c), (c.clone(), vec![]));
        // Without one triangle: the cone over its three edges is the
        // triangle itself, split at its centroid.
        let (closed, rest) = split_closed(&c[..11]);
        assert_eq!(closed.len(), 11 + 3);
        assert_eq!(rest.len(), 3);
        let area = |t: &[[f64; 3]; 3]| {
            let (e1, e2) = (
                [0, 1, 2].map(|k| t[1][k] - t[0][k]),
                [0, 1, 2].map(|k| t[2][k] - t[0][k]),
            );
            let c = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
        };
        let cone: f64 = rest.iter().map(area).sum();
        assert!((cone - area(&c[11])).abs() < 1e-12);
        // The closed part is closed: every row's crossings cancel.
        let coord = |i: usize| -1.0 + i as f64 * 2.0 / 16.0;
        assert!(grid_winding(&closed, 17, &coord).is_some());
        // A lone triangle (more boundary edges than triangles) goes to the rest whole.
        let (closed, rest) = split_closed(&c[..1]);
        assert!(closed.is_empty());
        assert_eq!(rest, c[..1].to_vec());
    }

    /// An open box (five faces, finely split) and a closed one: the counts of
    /// the closed part plus the cone's exact winding number are the mesh's.
    #[test]
    fn closed_part_plus_cone_is_the_winding_number_of_an_open_box() {
        let mut tris: Vec<[[f64; 3]; 3]> = cube(-0.6, 0.2);
        // Drop the bottom (z = lo) face of the first cube: triangles with all z at lo.
        tris.retain(|t| !t.iter().all(|p| p[2] == -0.6f32 as f64));
        assert_eq!(tris.len(), 10);
        tris.extend(cube(0.3, 0.7));
        let (closed, rest) = split_closed(&tris);
        assert_eq!(rest.len(), 4);
        let n = 20;
        let coord = |i: usize| -1.0 + i as f64 * 2.0 / (n - 1) as f64;
        let w = grid_winding(&closed, n, &coord).expect("closed");
        let (mesh, cone) = (mesh_of(&tris), mesh_of(&rest));
        for (g, &wg) in w.iter().enumerate() {
            let p = [g / (n * n), (g / n) % n, g % n].map(coord);
            let want = winding_exact(&mesh, p);
            let got = f64::from(wg) + winding_exact(&cone, p);
            assert!((want - got).abs() < 1e-6, "at {p:?}: {want} vs {got}");
        }
    }

    /// Rows through the cube's edges and vertices (grid lines at ±0.5) count
    /// each sheet exactly once, and the counts equal the exact winding number.
    #[test]
    fn rows_through_edges_and_vertices_count_once() {
        let n = 9;
        let coord = |i: usize| -1.0 + i as f64 * 0.25;
        // Vertices exactly on grid lines: coord(2) = -0.5, coord(6) = 0.5.
        let (a, b) = (coord(2), coord(6));
        let tris = cube(a, b);
        assert_eq!(tris[0][0][0], a);
        let w = grid_winding(&tris, n, &coord).expect("closed");
        let mesh = mesh_of(&tris);
        for ix in 0..n {
            for iy in 0..n {
                for iz in 0..n {
                    let p = [coord(ix), coord(iy), coord(iz)];
                    let g = (ix * n + iy) * n + iz;
                    let on_surface = p.iter().any(|&c| c == a || c == b) && p.iter().all(|&c| c >= a && c <= b);
                    if on_surface {
                        continue;
                    }
                    let exact = winding_exact(&mesh, p).round() as i16;
                    assert_eq!(w[g], exact, "at {p:?}");
                }
            }
        }
    }

    /// A rotated, finely tessellated closed surface (two nested cubes, the
    /// inner one reversed: a hollow box) against the exact winding number.
    #[test]
    fn a_hollow_box_at_an_angle_matches_the_exact_winding_number() {
        let (s, c) = (0.3f64.sin(), 0.3f64.cos());
        let rot = |p: [f64; 3]| [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2] * 0.9 + 0.1 * p[0]];
        let mut tris: Vec<[[f64; 3]; 3]> = cube(-0.6, 0.6).iter().map(|t| t.map(rot)).collect();
        tris.extend(cube(-0.3, 0.3).iter().map(|t| [t[0], t[2], t[1]].map(rot)));
        let n = 24;
        let coord = |i: usize| -1.0 + i as f64 * 2.0 / (n - 1) as f64;
        let w = grid_winding(&tris, n, &coord).expect("closed");
        let mesh = mesh_of(&tris);
        let mut inside = 0;
        for (g, &wg) in w.iter().enumerate() {
            let p = [g / (n * n), (g / n) % n, g % n].map(coord);
            let exact = winding_exact(&mesh, p);
            // Far from ½ away from the surface; the f32 mesh copy is close.
            if (exact - exact.round()).abs() < 1e-3 {
                assert_eq!(wg, exact.round() as i16, "at {p:?}");
                inside += (wg != 0) as usize;
            }
        }
        assert!(inside > 100, "{inside}");
    }

    #[test]
    fn too_much_work_or_an_open_mesh_gives_none() {
        let coord = |i: usize| -1.0 + i as f64 * 0.5;
        // 10 000 copies of one big triangle pair over a 5³ grid.
        let big = [[[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [0.0, 2.0, 0.0]]; 10_000];
        assert!(grid_winding(&big, 5, &coord).is_none());
        // One triangle is not closed: its rows do not cancel.
        assert!(grid_winding(&big[..1], 5, &coord).is_none());
    }
}
