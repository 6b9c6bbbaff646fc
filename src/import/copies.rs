//! Parts that are translated copies of an earlier part, found at the start
//! of the fit stage (`fit.rs`), which gives each copy its source's final
//! primitives, moved, instead of fitting it again.
//!
//! Assemblies repeat parts: the two cups and two saucers of a tea set, the
//! wheels of a cart, the bolts of a frame. A copy's own grid is its
//! source's up to the rounding of the translation, so its fit would cost as
//! much and come out the same up to that rounding, which is enough to flip
//! a prune's decision (the tea set's saucers came out as 41 and 43
//! primitives). Taking the source's result, equal parts get equal
//! parameters, which is what a person editing the file expects.
//!
//! # The test
//! Part `b` is a copy of part `a` when, with each part's positions taken
//! relative to the minimum corner of its bounding box, every vertex of `b`
//! lies within the tolerance of a vertex of `a` (max norm) and the
//! triangles of `b`, mapped through those vertices, are the triangles of `a`
//! (the same count of each, corners in the same cyclic order: a mirrored
//! copy is no copy). Vertices of `a` at bit-identical positions are one
//! vertex (an unwelded seam). The tolerance is [`RELATIVE_TOLERANCE`] of the
//! part's bounding-box diagonal: well below any grid's voxel (1/256 of the
//! longest edge at the finest), well above the f32 rounding of a node's
//! translation. Triangle order and vertex order do not matter. The test
//! only finds copies it is sure of: near-duplicate vertices within the
//! tolerance of each other can make it miss one, never accept a non-copy.
//!
//! Rotated copies are not found (a rotated grid is not a moved grid, so
//! the fit would differ by more than rounding).

use std::collections::HashMap;

use super::state::Part;

/// The tolerance of the copy test, as a share of the part's bounding-box
/// diagonal (module docs).
pub const RELATIVE_TOLERANCE: f64 = 1e-6;

/// A part that is a copy of an earlier one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopyOf {
    /// Index of the part it copies, which is no copy itself.
    pub source: usize,
    /// Its position minus the source's, input units.
    pub offset: [f64; 3],
}

/// For every part, the earlier part it is a translated copy of (module
/// docs), or `None`. A copy's source is the first part it copies, and a
/// source is never itself a copy.
pub fn find_copies(parts: &[Part]) -> Vec<Option<CopyOf>> {
    let mut out: Vec<Option<CopyOf>> = vec![None; parts.len()];
    // Candidates share a triangle count and a vertex count; parts are few
    // (at most `max_parts`), so pairs within a bucket are tried in order.
    let mut buckets: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (i, p) in parts.iter().enumerate() {
        if p.mesh.triangle_count() > 0 && eligible(p) {
            buckets
                .entry((p.mesh.triangle_count(), p.mesh.positions().len()))
                .or_default()
                .push(i);
        }
    }
    let mut keys: Vec<_> = buckets.keys().copied().collect();
    keys.sort_unstable();
    for key in keys {
        let members = &buckets[&key];
        let mut sources: Vec<(usize, Index)> = Vec::new();
        for &b in members {
            let found = sources
                .iter()
                .find_map(|(a, index)| index.offset_of(&parts[*a], &parts[b]).map(|offset| (*a, offset)));
            match found {
                Some((source, offset)) => out[b] = Some(CopyOf { source, offset }),
                None => sources.push((b, Index::new(&parts[b]))),
            }
        }
    }
    out
}

/// The vertices of a source part in a hash grid of the tolerance's cells,
/// and its triangles as a multiset of welded, rotated index triples.
struct Index {
    tol: f64,
    cells: HashMap<[i64; 3], Vec<u32>>,
    /// Each vertex's representative: the first vertex at its exact position.
    weld: Vec<u32>,
    triangles: HashMap<[u32; 3], u32>,
}

impl Index {
    fn new(part: &Part) -> Index {
        let tol = tolerance(part);
        let lo = part.bounds.0;
        let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        let mut exact: HashMap<[u32; 3], u32> = HashMap::new();
        let mut weld = Vec::with_capacity(part.mesh.positions().len());
        for (i, p) in part.mesh.positions().iter().enumerate() {
            let rep = *exact.entry(p.map(f32::to_bits)).or_insert(i as u32);
            weld.push(rep);
            if rep == i as u32 {
                cells.entry(cell(relative(*p, lo), tol)).or_default().push(i as u32);
            }
        }
        let mut triangles: HashMap<[u32; 3], u32> = HashMap::new();
        for t in part.mesh.triangles() {
            *triangles.entry(rotated(t.map(|v| weld[v as usize]))).or_default() += 1;
        }
        Index {
            tol,
            cells,
            weld,
            triangles,
        }
    }

    /// The offset of `b` from `source` (this index's part) when `b` is a
    /// translated copy of it, else `None`.
    fn offset_of(&self, source: &Part, b: &Part) -> Option<[f64; 3]> {
        let tol = self.tol.min(tolerance(b));
        let (alo, ahi) = source.bounds;
        let (blo, bhi) = b.bounds;
        if (0..3).any(|k| ((bhi[k] - blo[k]) - (ahi[k] - alo[k])).abs() > tol) {
            return None;
        }
        let positions = source.mesh.positions();
        let mut map = Vec::with_capacity(b.mesh.positions().len());
        for p in b.mesh.positions() {
            let q = relative(*p, blo);
            let c = cell(q, self.tol);
            let mut hit = None;
            'search: for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(list) = self.cells.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                            continue;
                        };
                        for &v in list {
                            let r = relative(positions[v as usize], alo);
                            if (0..3).all(|k| (r[k] - q[k]).abs() <= tol) {
                                hit = Some(v);
                                break 'search;
                            }
                        }
                    }
                }
            }
            map.push(self.weld[hit? as usize]);
        }
        let mut left = self.triangles.clone();
        for t in b.mesh.triangles() {
            let key = rotated(t.map(|v| map[v as usize]));
            match left.get_mut(&key) {
                Some(n) if *n > 0 => *n -= 1,
                _ => return None,
            }
        }
        Some([blo[0] - alo[0], blo[1] - alo[1], blo[2] - alo[2]])
    }
}

/// The copy test's tolerance for `part`: [`RELATIVE_TOLERANCE`] of its
/// diagonal, plus the f32 rounding of its coordinates (four units in the
/// last place of its largest), which a part far from the origin needs.
fn tolerance(part: &Part) -> f64 {
    let (lo, hi) = part.bounds;
    let far = (0..3).map(|k| lo[k].abs().max(hi[k].abs())).fold(0.0, f64::max);
    RELATIVE_TOLERANCE * part.diagonal() + 4.0 * f64::from(f32::EPSILON) * far
}

/// True when the tolerance is small against the part: 10⁻⁴ of its diagonal
/// at most, a hundredth of a voxel of a 100³ grid (a part more than some
/// 200 diagonals from the origin rounds by more, and is not tested).
fn eligible(part: &Part) -> bool {
    tolerance(part) <= 1e-4 * part.diagonal()
}

fn relative(p: [f32; 3], lo: [f64; 3]) -> [f64; 3] {
    [
        f64::from(p[0]) - lo[0],
        f64::from(p[1]) - lo[1],
        f64::from(p[2]) - lo[2],
    ]
}

fn cell(q: [f64; 3], tol: f64) -> [i64; 3] {
    // A cell of twice the tolerance: a match within it lies in one of the
    // 27 cells around the query's. (`as` saturates; a NaN position, which
    // the readers refuse, would land in cell 0 and match nothing wrongly.)
    let size = (2.0 * tol).max(f64::MIN_POSITIVE);
    q.map(|c| (c / size).floor() as i64)
}

/// The triangle's corners rotated so the smallest index comes first (the
/// cyclic order, hence the orientation, is kept).
fn rotated(t: [u32; 3]) -> [u32; 3] {
    let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::TriMesh;
    use proptest::prelude::*;

    fn part(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>) -> Part {
        crate::testing::part_of(TriMesh::new(positions, triangles).unwrap())
    }

    /// A tetrahedron-with-a-tail: no symmetry that maps it to itself, so a
    /// wrong vertex map cannot pass.
    fn shape() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let v = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.7, 0.0],
            [0.0, 0.0, 0.4],
            [1.3, 0.9, 0.2],
        ];
        let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [1, 4, 2]];
        (v, t)
    }

    fn moved(v: &[[f32; 3]], d: [f32; 3]) -> Vec<[f32; 3]> {
        v.iter().map(|p| [p[0] + d[0], p[1] + d[1], p[2] + d[2]]).collect()
    }

    #[test]
    fn a_moved_shuffled_copy_is_found_with_its_offset() {
        let (v, t) = shape();
        // Vertices in another order, triangles in another order and each
        // triangle's corners rotated: the same surface.
        let order = [3usize, 0, 4, 2, 1];
        let mut inv = [0u32; 5];
        for (new, &old) in order.iter().enumerate() {
            inv[old] = new as u32;
        }
        let v2: Vec<[f32; 3]> = order.iter().map(|&o| v[o]).collect();
        let mut t2: Vec<[u32; 3]> = t.iter().rev().map(|tri| tri.map(|i| inv[i as usize])).collect();
        t2[0] = [t2[0][1], t2[0][2], t2[0][0]];
        let parts = [part(v.clone(), t.clone()), part(moved(&v2, [5.0, -2.0, 0.25]), t2)];
        let c = find_copies(&parts);
        assert_eq!(c[0], None);
        let c1 = c[1].unwrap();
        assert_eq!(c1.source, 0);
        for (k, d) in [5.0, -2.0, 0.25].iter().enumerate() {
            assert!((c1.offset[k] - d).abs() < 1e-6, "{:?}", c1.offset);
        }
    }

    #[test]
    fn a_mirrored_or_changed_part_is_no_copy() {
        let (v, t) = shape();
        let flipped: Vec<[u32; 3]> = t.iter().map(|tri| [tri[0], tri[2], tri[1]]).collect();
        let mut bent = moved(&v, [3.0, 0.0, 0.0]);
        bent[3][2] += 1e-3;
        // The same bounding box, one interior vertex moved.
        let mut shifted = moved(&v, [3.0, 0.0, 0.0]);
        shifted[0] = [3.0 + 0.1, 0.0, 0.0];
        let parts = [
            part(v.clone(), t.clone()),
            part(moved(&v, [3.0, 0.0, 0.0]), flipped),
            part(bent, t.clone()),
            part(shifted, t.clone()),
        ];
        assert_eq!(find_copies(&parts), vec![None; 4]);
    }

    #[test]
    fn copies_of_copies_point_at_the_first_and_unwelded_seams_match() {
        let (v, t) = shape();
        // The source has a seam: vertex 1 duplicated at the same position,
        // used by two of its triangles; the copy is welded.
        let mut vs = v.clone();
        vs.push(v[1]);
        let mut ts = t.clone();
        ts[3] = [5, 2, 3];
        ts[4] = [5, 4, 2];
        let parts = [
            part(vs.clone(), ts.clone()),
            part(moved(&v, [0.0, 9.0, 0.0]), t.clone()),
            part(moved(&vs, [0.0, 0.0, 4.0]), ts.clone()),
            part(moved(&vs, [7.0, 0.0, 4.0]), ts),
        ];
        let c = find_copies(&parts);
        // Part 1 has one vertex fewer: another bucket, so not compared.
        assert_eq!(c[1], None);
        assert_eq!(c[2].map(|c| c.source), Some(0));
        assert_eq!(c[3].map(|c| c.source), Some(0));
    }

    proptest! {
        // Within the tolerance a copy is found; a vertex moved by ten
        // tolerances is never accepted.
        #[test]
        fn tolerance_decides(d in prop::array::uniform3(-50.0f32..50.0), k in 0usize..5, j in 0usize..3) {
            let (v, t) = shape();
            let a = part(v.clone(), t.clone());
            let near = part(moved(&v, d), t.clone());
            prop_assert!(find_copies(&[a.clone(), near.clone()])[1].is_some());
            let mut far = moved(&v, d);
            let step = 10.0 * tolerance(&a).max(tolerance(&near));
            // Move inward so the bounding box stays the same where it can.
            let c = f64::from(far[k][j] - d[j]);
            far[k][j] += if c > 0.5 { -step as f32 } else { step as f32 };
            prop_assert!(find_copies(&[a, part(far, t)])[1].is_none());
        }
    }
}
