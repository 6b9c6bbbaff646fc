//! Where tessellated triangles go: the [`MeshSink`] trait and [`MeshBuffers`].

use crate::error::{Error, Position, Result};
use crate::model::{PrimType, TriMesh};
use std::collections::HashMap;

/// A consumer of tessellated primitives.
///
/// The tessellator calls, for each primitive, [`MeshSink::begin_primitive`],
/// then [`MeshSink::add_vertex`] and [`MeshSink::add_triangle`] in any
/// interleaving (a triangle only uses ids returned before it), then
/// [`MeshSink::end_primitive`]. If anything fails it calls
/// [`MeshSink::abort`] and returns the error. Vertex ids are chosen by the
/// sink; the tessellator only hands them back in triangles.
///
/// Triangles are counter-clockwise seen from outside. Vertices that share a
/// position across a sharp edge are emitted once per side with that side's
/// normal, so a sink that needs topology must weld by position.
pub trait MeshSink {
    /// Starts a primitive named `name` (for example `"0:cuboid"`) of type `kind`.
    fn begin_primitive(&mut self, name: &str, kind: PrimType) -> Result<()>;
    /// Adds a vertex (world position, unit outward normal) and returns its id.
    fn add_vertex(&mut self, position: [f32; 3], normal: [f32; 3]) -> Result<u32>;
    /// Adds a triangle of ids returned by [`MeshSink::add_vertex`] during the
    /// current primitive.
    fn add_triangle(&mut self, triangle: [u32; 3]) -> Result<()>;
    /// Ends the current primitive.
    fn end_primitive(&mut self) -> Result<()>;
    /// Called instead of [`MeshSink::end_primitive`] when tessellation fails;
    /// the sink should drop the partial primitive.
    fn abort(&mut self);
}

/// The name of primitive `index` in exports: `"{index}:{type name}"`, e.g. `"0:cuboid"`.
pub fn primitive_name(index: usize, kind: PrimType) -> String {
    format!("{index}:{}", kind.name())
}

/// One primitive's slice of a [`MeshBuffers`].
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveRange {
    /// The name given to [`MeshSink::begin_primitive`].
    pub name: String,
    /// The primitive's type.
    pub kind: PrimType,
    /// Its vertices: `first_vertex..first_vertex + vertex_count`.
    pub first_vertex: u32,
    /// Number of vertices.
    pub vertex_count: u32,
    /// Its triangles: `first_triangle..first_triangle + triangle_count`.
    pub first_triangle: usize,
    /// Number of triangles.
    pub triangle_count: usize,
}

/// A [`MeshSink`] that collects everything into vectors, with global
/// vertex indices and one [`PrimitiveRange`] per primitive.
#[derive(Debug, Clone, Default)]
pub struct MeshBuffers {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<[f32; 3]>,
    /// Triangles (global vertex indices).
    pub triangles: Vec<[u32; 3]>,
    /// One entry per completed primitive.
    pub primitives: Vec<PrimitiveRange>,
    open: Option<PrimitiveRange>,
}

impl MeshBuffers {
    /// An empty collector.
    pub fn new() -> Self {
        Self::default()
    }
    /// Empties the buffers, keeping their allocations.
    pub fn clear(&mut self) {
        self.positions.clear();
        self.normals.clear();
        self.triangles.clear();
        self.primitives.clear();
        self.open = None;
    }
    /// The collected triangles as a [`TriMesh`] (vertices not welded).
    pub fn to_tri_mesh(&self) -> Result<TriMesh> {
        TriMesh::new(self.positions.clone(), self.triangles.clone())
    }
}

/// The u32 id of the vertex stored at `len`, or a limits error past u32.
pub(crate) fn vertex_id(len: usize) -> Result<u32> {
    u32::try_from(len).map_err(|_| Error::limits(Position::default(), "vertices", len as u64, u32::MAX as u64))
}

fn no_primitive() -> Error {
    Error::internal("mesh sink: vertex or triangle outside begin_primitive/end_primitive")
}

impl MeshSink for MeshBuffers {
    fn begin_primitive(&mut self, name: &str, kind: PrimType) -> Result<()> {
        let first_vertex = vertex_id(self.positions.len())?;
        self.open = Some(PrimitiveRange {
            name: name.to_string(),
            kind,
            first_vertex,
            vertex_count: 0,
            first_triangle: self.triangles.len(),
            triangle_count: 0,
        });
        Ok(())
    }
    fn add_vertex(&mut self, position: [f32; 3], normal: [f32; 3]) -> Result<u32> {
        let open = self.open.as_mut().ok_or_else(no_primitive)?;
        let id = open
            .first_vertex
            .checked_add(open.vertex_count)
            .ok_or_else(|| Error::limits(Position::default(), "vertices", u32::MAX as u64 + 1, u32::MAX as u64))?;
        open.vertex_count += 1;
        self.positions.push(position);
        self.normals.push(normal);
        Ok(id)
    }
    fn add_triangle(&mut self, triangle: [u32; 3]) -> Result<()> {
        let open = self.open.as_mut().ok_or_else(no_primitive)?;
        open.triangle_count += 1;
        self.triangles.push(triangle);
        Ok(())
    }
    fn end_primitive(&mut self) -> Result<()> {
        let open = self.open.take().ok_or_else(no_primitive)?;
        self.primitives.push(open);
        Ok(())
    }
    fn abort(&mut self) {
        if let Some(open) = self.open.take() {
            self.positions.truncate(open.first_vertex as usize);
            self.normals.truncate(open.first_vertex as usize);
            self.triangles.truncate(open.first_triangle);
        }
    }
}

/// A sink that welds vertices with bit-identical positions (the copies the
/// tessellator makes for split normals) and drops normals, for [`TriMesh`].
#[derive(Debug, Default)]
pub(crate) struct WeldSink {
    pub(crate) positions: Vec<[f32; 3]>,
    pub(crate) triangles: Vec<[u32; 3]>,
    index: HashMap<[u32; 3], u32>,
    mark: (usize, usize),
}

impl MeshSink for WeldSink {
    fn begin_primitive(&mut self, _name: &str, _kind: PrimType) -> Result<()> {
        self.mark = (self.positions.len(), self.triangles.len());
        Ok(())
    }
    fn add_vertex(&mut self, position: [f32; 3], _normal: [f32; 3]) -> Result<u32> {
        // +0.0 and −0.0 are the same point: normalise the sign of zero first.
        let key = position.map(|c| if c == 0.0 { 0u32 } else { c.to_bits() });
        if let Some(&id) = self.index.get(&key) {
            return Ok(id);
        }
        let id = vertex_id(self.positions.len())?;
        self.positions.push(position);
        self.index.insert(key, id);
        Ok(id)
    }
    fn add_triangle(&mut self, triangle: [u32; 3]) -> Result<()> {
        self.triangles.push(triangle);
        Ok(())
    }
    fn end_primitive(&mut self) -> Result<()> {
        // Welding is per primitive: two primitives that touch stay separate.
        self.index.clear();
        Ok(())
    }
    fn abort(&mut self) {
        self.positions.truncate(self.mark.0);
        self.triangles.truncate(self.mark.1);
        self.index.clear();
    }
}
