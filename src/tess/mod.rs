//! Tessellation of primitives into triangle meshes (spec §5.5, the polar forms).
//!
//! A primitive's surface is the product of two plane curves: the x-y profile
//! h(u, v) = 1 and the meridian g(r, w) = 1, where the point at profile
//! point P and meridian point (r, w) is (a·r·P_u, b·r·P_v, c·w). The
//! [`Tessellator`] samples both curves by arc length in model units, with
//! vertices on every sharp feature (rectangle corners at u = ±1, v = ±1,
//! prism rims, apexes, the tips of stars), and emits a grid of quads between
//! them:
//!
//! - **Watertight and 2-manifold by position.** Vertices are duplicated only
//!   where a sharp edge splits the normal, and duplicates have bit-identical
//!   positions, so welding by position (as `trimesh` does with
//!   `merge_vertices`) gives a closed 2-manifold. [`tessellate`] returns the
//!   welded mesh.
//! - **Outward-oriented**: triangles are counter-clockwise seen from outside.
//! - **Analytic normals**: the normalized gradient of the gauge, with one-sided
//!   limits on each side of a sharp edge.
//! - **Flat parts stay flat**: rectangle sides and prism walls get one
//!   segment, caps are fans; a cuboid is exactly 8 corners and 12 triangles
//!   (24 vertices with split normals).
//!
//! Resolution is [`TessOptions::segments`] or a chordal
//! [`TessOptions::tolerance`] (the largest distance between surface and
//! triangles, in model units).
//!
//! Output goes through a [`MeshSink`]: [`MeshBuffers`] collects vectors, and
//! the OBJ / STL / glTF writers in [`crate::io`] are sinks too, so exporting
//! needs no intermediate mesh.

mod curve;
mod options;
mod sink;
mod solid;
mod tessellator;

pub use options::TessOptions;
pub(crate) use sink::vertex_id;
pub use sink::{primitive_name, MeshBuffers, MeshSink, PrimitiveRange};
pub use solid::{solid_boundary, solid_mesh, solid_pieces, SolidMesh, SolidPiece, CREASE_ANGLE_DEGREES};
pub use tessellator::Tessellator;

use crate::error::Result;
use crate::model::{Primitive, TriMesh};

/// Tessellates one primitive into a [`TriMesh`] whose vertices are welded by
/// position: a closed, outward-oriented 2-manifold by index.
///
/// ```
/// use prim::model::{PrimType, Primitive};
/// use prim::tess::{tessellate, TessOptions};
/// # fn main() -> Result<(), prim::Error> {
/// let ball = Primitive::new(PrimType::Superellipsoid, [1.0; 3], [1.0, 1.0], [0.0; 3], [0.0; 3])?;
/// let mesh = tessellate(&ball, &TessOptions::DEFAULT)?;
/// let exact = 4.0 / 3.0 * std::f64::consts::PI;
/// assert!((mesh.signed_volume() - exact).abs() < 0.01 * exact);
/// # Ok(())
/// # }
/// ```
pub fn tessellate(primitive: &Primitive, options: &TessOptions) -> Result<TriMesh> {
    let mut sink = sink::WeldSink::default();
    Tessellator::new().tessellate(primitive, &primitive_name(0, primitive.kind()), options, &mut sink)?;
    TriMesh::new(sink.positions, sink.triangles)
}

/// Tessellates several primitives into one [`TriMesh`] (each welded on its own,
/// then concatenated).
pub fn tessellate_all(primitives: &[Primitive], options: &TessOptions) -> Result<TriMesh> {
    let mut sink = sink::WeldSink::default();
    Tessellator::new().tessellate_all(primitives, options, &mut sink)?;
    TriMesh::new(sink.positions, sink.triangles)
}

/// Several primitives tessellated into one mesh, with the primitive each
/// triangle belongs to ([`tessellate_labelled`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LabelledMesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit outward vertex normals, one per position; empty when welded
    /// (a welded vertex on a sharp edge has no single normal).
    pub normals: Vec<[f32; 3]>,
    /// Triangles, counter-clockwise seen from outside (indices into `positions`).
    pub triangles: Vec<[u32; 3]>,
    /// For each triangle, the index of its primitive in the input slice.
    pub primitive_ids: Vec<u32>,
}

/// Tessellates `primitives` into one [`LabelledMesh`]. With `weld`, vertices
/// of one primitive with bit-identical positions are merged (each primitive
/// is then a closed 2-manifold by index, as [`tessellate`] gives, and normals
/// are dropped); without, vertices are split where normals are, as the
/// exporters write them.
pub fn tessellate_labelled(primitives: &[Primitive], options: &TessOptions, weld: bool) -> Result<LabelledMesh> {
    let mut tess = Tessellator::new();
    let mut mesh = LabelledMesh::default();
    let mut welded = sink::WeldSink::default();
    let mut split = MeshBuffers::new();
    for (i, p) in primitives.iter().enumerate() {
        let id = vertex_id(i)?;
        let name = primitive_name(i, p.kind());
        let end = if weld {
            tess.tessellate(p, &name, options, &mut welded)?;
            welded.triangles.len()
        } else {
            tess.tessellate(p, &name, options, &mut split)?;
            split.triangles.len()
        };
        mesh.primitive_ids.resize(end, id);
    }
    if weld {
        mesh.positions = welded.positions;
        mesh.triangles = welded.triangles;
    } else {
        mesh.positions = split.positions;
        mesh.normals = split.normals;
        mesh.triangles = split.triangles;
    }
    Ok(mesh)
}
