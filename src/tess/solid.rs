//! The boundary of a solid as one mesh (spec §7.5): every primitive is
//! tessellated, then the positives are united and the negatives subtracted
//! with mesh booleans.
//!
//! The booleans are those of the `boolmesh` crate, a pure-Rust
//! implementation of the Manifold library's algorithm (symbolic perturbation,
//! so coplanar and touching inputs give a manifold result). An exact
//! construction of our own (intersection curves of two gauges, trimmed polar
//! grids) would keep the surfaces analytic, but every pair of the nine types
//! meets along a different curve; the tessellations are already closed
//! 2-manifolds within a chordal tolerance, which is what a boolean on meshes
//! needs, and the result is within the same tolerance of the exact solid.
//!
//! For drawing, [`solid_pieces`] gives the solid as closed pieces that may
//! overlap (each positive less the negatives that reach it), which needs no
//! boolean between positives.
//!
//! The booleans of separate groups, and the pairs of each level of a union
//! tree, run in parallel (rayon); the tree is fixed by the primitives'
//! order, so the result does not depend on the thread count.
//!
//! No `boolmesh` type appears in the API: the input is a [`Solid`], the output
//! a [`TriMesh`] (welded, closed, outward) or a [`SolidMesh`] with normals.

use super::{tessellate, TessOptions};
use crate::error::{Error, Result};
use crate::model::disjoint;
use crate::model::{Solid, TriMesh};
use boolmesh::prelude::{compute_boolean, Manifold, OpType};
use rayon::prelude::*;

/// Normals of faces that meet at a vertex at more than this angle are not
/// averaged: the vertex is split there (a sharp edge of the solid, such as a
/// bowl's rim or where a bore meets a face).
pub const CREASE_ANGLE_DEGREES: f64 = 40.0;

/// A solid's boundary with per-vertex normals, ready for a [`super::MeshSink`]:
/// vertices are shared where the surface is smooth and split along creases.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolidMesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit normals, one per position.
    pub normals: Vec<[f32; 3]>,
    /// Counter-clockwise (outward) triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// The boundary of `solid`, (∪ positives) − (∪ negatives), as one welded,
/// closed, outward-oriented mesh. Each primitive is tessellated with
/// `options`; an empty solid gives an empty mesh. Fails with
/// [`crate::ErrorKind::Internal`] when the boolean fails.
///
/// ```
/// use prim::model::{Model, PrimType, Primitive};
/// use prim::tess::{solid_boundary, TessOptions};
/// # fn main() -> Result<(), prim::Error> {
/// let cyl = |r: f32, h: f32| Primitive::new(PrimType::SuperellipticCylinder, [r, r, h], [0.1, 1.0], [0.0; 3], [0.0; 3]);
/// let mut tube = Model::new(vec![cyl(1.0, 1.0)?]);
/// tube.push_negative(cyl(0.5, 2.0)?);
/// let mesh = solid_boundary(tube.solid(), &TessOptions::DEFAULT)?;
/// let exact = std::f64::consts::PI * (1.0 - 0.25) * 2.0;
/// assert!((mesh.signed_volume() - exact).abs() < 0.01 * exact);
/// # Ok(())
/// # }
/// ```
pub fn solid_boundary(solid: Solid<'_>, options: &TessOptions) -> Result<TriMesh> {
    options.validate()?;
    let mut positives = Vec::new();
    let mut negatives = Vec::new();
    for (i, m) in tessellations(solid, options)?.into_iter().enumerate() {
        let Some((mesh, bounds)) = m else { continue };
        let part = (manifold(&mesh)?, bounds);
        if solid.is_negative(i) {
            negatives.push(part);
        } else {
            positives.push(part);
        }
    }
    // Booleans cost in proportion to the meshes they see, and disjoint solids
    // need none: positives are grouped by overlapping boxes, each group gets
    // only the negatives that reach it, and the groups are concatenated.
    // The groups in parallel, concatenated in order: the same mesh for any
    // thread count.
    let pieces: Vec<Option<TriMesh>> = groups(&positives)
        .par_iter()
        .map(|group| {
            let bounds = group
                .iter()
                .map(|&i| positives[i].1)
                .reduce(merge)
                .ok_or_else(|| Error::internal("empty group of positives"))?;
            let Some(mut result) = union(group.iter().map(|&i| &positives[i].0).collect())? else {
                return Ok(None);
            };
            let cuts: Vec<&Manifold> = negatives
                .iter()
                .filter(|(_, b)| overlap(*b, bounds))
                .map(|(m, _)| m)
                .collect();
            if let Some(cut) = union(cuts)? {
                // The negatives may take the whole group.
                let Some(rest) = difference(&result, &cut)? else {
                    return Ok(None);
                };
                result = rest;
            }
            to_trimesh(&result).map(Some)
        })
        .collect::<Result<_>>()?;
    let mut out = TriMesh::new(Vec::new(), Vec::new())?;
    for piece in pieces.iter().flatten() {
        out.append(piece)?;
    }
    Ok(out)
}

/// One positive primitive less the negatives that reach it: a closed piece
/// of a solid ([`solid_pieces`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SolidPiece {
    /// The positive's index in the solid.
    pub positive: usize,
    /// The indices of the negatives subtracted from it (those whose box
    /// meets its box), in order.
    pub negatives: Vec<usize>,
    /// Its boundary: welded, closed, outward.
    pub mesh: TriMesh,
}

/// The solid as closed pieces whose union it is: each positive primitive
/// (in order; those that tessellate to nothing left out) less the union of
/// the negatives whose tessellation's box meets its own, with an empty mesh
/// when they take all of it. Pieces may overlap
/// one another, so this is not one boundary ([`solid_boundary`] is); it is
/// what a z-buffer needs to draw the solid, since the visible surface of
/// overlapping closed pieces is that of their union, and it needs no
/// boolean between positives: `(∪ Pᵢ) − N = ∪ (Pᵢ − N)`, and a negative
/// whose box misses `Pᵢ`'s takes nothing from it. The positives are
/// processed in parallel; the result does not depend on the thread count.
pub fn solid_pieces(solid: Solid<'_>, options: &TessOptions) -> Result<Vec<SolidPiece>> {
    options.validate()?;
    let prims = solid.primitives();
    let meshes = tessellations(solid, options)?;
    let negatives: Vec<usize> = (0..prims.len()).filter(|&i| solid.is_negative(i)).collect();
    let cut_of: Vec<Option<Manifold>> = meshes
        .par_iter()
        .enumerate()
        .map(|(i, m)| match m {
            Some((mesh, _)) if solid.is_negative(i) => manifold(mesh).map(Some),
            _ => Ok(None),
        })
        .collect::<Result<_>>()?;
    let pieces: Vec<Option<SolidPiece>> = meshes
        .par_iter()
        .enumerate()
        .map(|(i, m)| {
            let Some((mesh, bounds)) = m.as_ref().filter(|_| !solid.is_negative(i)) else {
                return Ok(None);
            };
            let reach: Vec<usize> = negatives
                .iter()
                .copied()
                .filter(|&j| meshes[j].as_ref().is_some_and(|(_, b)| overlap(*b, *bounds)))
                .collect();
            let cuts: Vec<&Manifold> = reach.iter().filter_map(|&j| cut_of[j].as_ref()).collect();
            let mesh = match union(cuts)? {
                Some(cut) => match difference(&manifold(mesh)?, &cut)? {
                    Some(rest) => to_trimesh(&rest)?,
                    None => TriMesh::new(Vec::new(), Vec::new())?,
                },
                None => mesh.clone(),
            };
            Ok(Some(SolidPiece {
                positive: i,
                negatives: reach,
                mesh,
            }))
        })
        .collect::<Result<_>>()?;
    Ok(pieces.into_iter().flatten().collect())
}

type Bounds = ([f64; 3], [f64; 3]);

/// Every primitive of `solid` tessellated with `options`, with its box;
/// `None` for one that tessellates to nothing. In parallel, in order.
fn tessellations(solid: Solid<'_>, options: &TessOptions) -> Result<Vec<Option<(TriMesh, Bounds)>>> {
    solid
        .primitives()
        .par_iter()
        .map(|p| {
            let mesh = tessellate(p, options)?;
            Ok(mesh.bounds().map(|b| (mesh, b)))
        })
        .collect()
}

fn overlap(a: Bounds, b: Bounds) -> bool {
    (0..3).all(|k| a.0[k] <= b.1[k] && b.0[k] <= a.1[k])
}

fn merge(a: Bounds, b: Bounds) -> Bounds {
    (
        [0, 1, 2].map(|k| a.0[k].min(b.0[k])),
        [0, 1, 2].map(|k| a.1[k].max(b.1[k])),
    )
}

/// The connected groups of parts whose boxes overlap (indices, each group
/// in order of its first member).
fn groups(parts: &[(Manifold, Bounds)]) -> Vec<Vec<usize>> {
    let mut root: Vec<usize> = (0..parts.len()).collect();
    for i in 0..parts.len() {
        for j in i + 1..parts.len() {
            if overlap(parts[i].1, parts[j].1) {
                disjoint::union(&mut root, i, j);
            }
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    let mut slot = vec![usize::MAX; parts.len()];
    for i in 0..parts.len() {
        let r = disjoint::find(&mut root, i);
        if slot[r] == usize::MAX {
            slot[r] = out.len();
            out.push(Vec::new());
        }
        out[slot[r]].push(i);
    }
    out
}

/// [`solid_boundary`] with normals: the area-weighted average of the faces
/// around each vertex, split where faces meet at more than
/// [`CREASE_ANGLE_DEGREES`].
pub fn solid_mesh(solid: Solid<'_>, options: &TessOptions) -> Result<SolidMesh> {
    Ok(with_normals(&solid_boundary(solid, options)?))
}

/// The boolmesh form of a welded, closed tessellation.
fn manifold(mesh: &TriMesh) -> Result<Manifold> {
    let pos: Vec<f64> = mesh.positions().iter().flat_map(|p| p.map(f64::from)).collect();
    let idx: Vec<usize> = mesh.triangles().iter().flat_map(|t| t.map(|v| v as usize)).collect();
    guarded(|| Manifold::new(&pos, &idx))
}

/// `a op b`, with a panic inside the library turned into an error.
fn boolean(a: &Manifold, b: &Manifold, op: OpType) -> Result<Manifold> {
    guarded(|| compute_boolean(a, b, op))
}

/// What boolmesh reports for a boolean whose result has no vertex (its own
/// tests read it as zero volume), rather than an empty manifold.
const EMPTY_RESULT: &str = "empty pos matrix";

/// `a − b`; `None` when `b` takes all of `a` (a positive inside a negative).
fn difference(a: &Manifold, b: &Manifold) -> Result<Option<Manifold>> {
    guarded(|| match compute_boolean(a, b, OpType::Subtract) {
        Ok(m) => Ok(Some(m)),
        Err(e) if e == EMPTY_RESULT => Ok(None),
        Err(e) => Err(e),
    })
}

/// Runs a boolmesh call; its `Err` and any panic become an internal error.
fn guarded<T>(f: impl FnOnce() -> std::result::Result<T, String>) -> Result<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(Error::internal(format!("mesh boolean failed: {e}"))),
        Err(_) => Err(Error::internal("mesh boolean panicked")),
    }
}

/// Unites meshes pairwise (a balanced tree, so each boolean sees meshes of
/// similar size; the pairs of a level in parallel, the tree the same for
/// any thread count); `None` for none.
fn union(meshes: Vec<&Manifold>) -> Result<Option<Manifold>> {
    let mut level: Vec<Manifold> = meshes
        .par_chunks(2)
        .map(|pair| match pair {
            [a, b] => boolean(a, b, OpType::Add),
            [a] => Ok((*a).clone()),
            _ => Err(Error::internal("empty pair in a union")),
        })
        .collect::<Result<_>>()?;
    while level.len() > 1 {
        level = level
            .into_par_iter()
            .chunks(2)
            .map(|mut pair| match (pair.pop(), pair.pop()) {
                (Some(b), Some(a)) => boolean(&a, &b, OpType::Add),
                (Some(a), None) => Ok(a),
                _ => Err(Error::internal("empty pair in a union")),
            })
            .collect::<Result<_>>()?;
    }
    Ok(level.pop())
}

/// The result as a [`TriMesh`]: positions rounded to f32 and welded again
/// (vertices closer than f32 resolution become one), triangles that this
/// collapses dropped.
fn to_trimesh(m: &Manifold) -> Result<TriMesh> {
    let mut id: std::collections::HashMap<[u32; 3], u32> = std::collections::HashMap::new();
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let map: Vec<u32> =
        m.ps.iter()
            .map(|p| {
                let q = [p.x as f32, p.y as f32, p.z as f32];
                *id.entry(q.map(|c| if c == 0.0 { 0 } else { c.to_bits() }))
                    .or_insert_with(|| {
                        positions.push(q);
                        positions.len() as u32 - 1
                    })
            })
            .collect();
    let mut triangles = Vec::new();
    for h in m.hs.chunks_exact(3) {
        let t = [h[0].tail, h[1].tail, h[2].tail];
        let Some(t) = t.iter().map(|&v| map.get(v).copied()).collect::<Option<Vec<u32>>>() else {
            return Err(Error::internal("mesh boolean returned a face with an unknown vertex"));
        };
        if t[0] != t[1] && t[1] != t[2] && t[2] != t[0] {
            triangles.push([t[0], t[1], t[2]]);
        }
    }
    TriMesh::new(positions, triangles)
}

fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (n > 0.0 && n.is_finite()).then(|| v.map(|c| c / n))
}

/// Faces around a vertex that share one normal: the first face's unit
/// normal, the area-weighted sum, and the (triangle, corner) pairs.
struct Group {
    seed: [f64; 3],
    sum: [f64; 3],
    corners: Vec<(usize, usize)>,
}

/// Splits each vertex into one copy per group of incident faces whose unit
/// normals lie within the crease angle of the group's first face, each copy
/// with the area-weighted normal of its group.
fn with_normals(mesh: &TriMesh) -> SolidMesh {
    let cos_crease = CREASE_ANGLE_DEGREES.to_radians().cos();
    let tris = mesh.triangles();
    // Area-weighted (unnormalized) and unit normal of each face.
    let face: Vec<([f64; 3], [f64; 3])> = (0..tris.len())
        .map(|t| {
            let n = mesh.area_normal(t);
            (n, unit(n).unwrap_or([0.0, 0.0, 1.0]))
        })
        .collect();
    let mut incident: Vec<Vec<(usize, usize)>> = vec![Vec::new(); mesh.positions().len()];
    for (t, tri) in tris.iter().enumerate() {
        for (k, &v) in tri.iter().enumerate() {
            incident[v as usize].push((t, k));
        }
    }
    let mut out = SolidMesh {
        triangles: tris.to_vec(),
        ..SolidMesh::default()
    };
    for (v, faces) in incident.iter().enumerate() {
        let mut groups: Vec<Group> = Vec::new();
        for &(t, k) in faces {
            let (area_n, n) = face[t];
            let dot = |a: [f64; 3]| a[0] * n[0] + a[1] * n[1] + a[2] * n[2];
            match groups.iter_mut().find(|g| dot(g.seed) >= cos_crease) {
                Some(g) => {
                    g.sum = [0, 1, 2].map(|i| g.sum[i] + area_n[i]);
                    g.corners.push((t, k));
                }
                None => groups.push(Group {
                    seed: n,
                    sum: area_n,
                    corners: vec![(t, k)],
                }),
            }
        }
        for Group { seed, sum, corners } in groups {
            let id = out.positions.len() as u32;
            out.positions.push(mesh.positions()[v]);
            out.normals.push(unit(sum).unwrap_or(seed).map(|c| c as f32));
            for (t, k) in corners {
                out.triangles[t][k] = id;
            }
        }
    }
    out
}
