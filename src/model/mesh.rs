//! An indexed triangle mesh: the common currency of readers, tessellator,
//! SDF and metrics.

use crate::error::{Error, Position, Result};

/// An indexed triangle mesh whose indices are all in range and whose
/// coordinates are all finite (checked by [`TriMesh::new`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Builds a mesh, checking that every index is in range and every
    /// coordinate finite. The error names the first offending vertex or triangle.
    pub fn new(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>) -> Result<TriMesh> {
        if let Some(i) = positions.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(Error::format(
                Position::record(i as u64, None),
                None,
                format!("vertex {i} has a non-finite coordinate {:?}", positions[i]),
            ));
        }
        let n = positions.len() as u64;
        if let Some(i) = triangles.iter().position(|t| t.iter().any(|&v| v as u64 >= n)) {
            return Err(Error::format(
                Position::record(i as u64, None),
                None,
                format!("triangle {i} {:?} indexes past the {n} vertices", triangles[i]),
            ));
        }
        Ok(TriMesh { positions, triangles })
    }
    /// Vertex positions.
    pub fn positions(&self) -> &[[f32; 3]] {
        &self.positions
    }
    /// Triangles as vertex index triples, counter-clockwise seen from outside
    /// when the mesh is oriented.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }
    /// True when there is no triangle.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }
    /// The three corners of triangle `i`, in f64.
    pub fn corners(&self, i: usize) -> [[f64; 3]; 3] {
        let t = self.triangles[i];
        t.map(|v| self.positions[v as usize].map(|c| c as f64))
    }
    /// Axis-aligned bounding box (min, max) over the vertices used by triangles,
    /// or `None` for an empty mesh.
    pub fn bounds(&self) -> Option<([f64; 3], [f64; 3])> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in &self.triangles {
            for &v in t {
                let p = self.positions[v as usize];
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k] as f64);
                    hi[k] = hi[k].max(p[k] as f64);
                }
            }
        }
        if self.triangles.is_empty() {
            None
        } else {
            Some((lo, hi))
        }
    }
    /// Appends another mesh (indices shifted).
    pub fn append(&mut self, other: &TriMesh) -> Result<()> {
        let base = u32::try_from(self.positions.len()).map_err(|_| {
            Error::limits(
                Position::default(),
                "vertices",
                self.positions.len() as u64,
                u32::MAX as u64,
            )
        })?;
        let total = self.positions.len() as u64 + other.positions.len() as u64;
        crate::Limits::check(Position::default(), "vertices", total, u32::MAX as u64)?;
        self.positions.extend_from_slice(&other.positions);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + base)));
        Ok(())
    }
    /// Twice the area times the unit normal of triangle `i`: (b − a) × (c − a),
    /// in f64 over the f32 corners (zero for a degenerate triangle).
    pub fn area_normal(&self, i: usize) -> [f64; 3] {
        let [a, b, c] = self.corners(i);
        let (u, v) = ([0, 1, 2].map(|k| b[k] - a[k]), [0, 1, 2].map(|k| c[k] - a[k]));
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    }
    /// Signed volume by the divergence theorem (positive for an outward-oriented closed mesh).
    pub fn signed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|i| {
                let [a, b, c] = self.corners(i);
                (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0
            })
            .sum()
    }
    /// Applies `f` to every vertex position.
    pub fn map_positions(&mut self, f: impl Fn([f64; 3]) -> [f64; 3]) {
        for p in &mut self.positions {
            let q = f(p.map(|c| c as f64));
            *p = q.map(|c| c as f32);
        }
    }
}
