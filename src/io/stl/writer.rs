//! STL writer, binary and ASCII: a [`MeshSink`].

use crate::error::{Error, Position, Result};
use crate::model::PrimType;
use crate::tess::MeshSink;
use crate::Limits;
use std::io::Write;

/// The 80-byte header of binary files we write. It does not start with
/// `solid`, so no reader mistakes the file for ASCII.
const BINARY_HEADER: &[u8] = b"prim binary STL (tessellated primitives)";

/// Writes tessellated primitives as STL, binary (the default) or ASCII.
///
/// STL has no objects, normals per vertex or colours: every triangle is a
/// facet whose normal is computed from its corners. Binary STL needs the
/// triangle count before the records, so the binary writer keeps the 50-byte
/// records (the output bytes themselves) until [`StlWriter::finish`], unless
/// you give it the count up front ([`StlWriter::binary_streaming`]); the
/// ASCII writer (`solid prim` … `endsolid prim`, which `stl_io` cannot write)
/// streams facets as they come. Either way it keeps the current primitive's
/// vertex positions to resolve triangle ids.
pub struct StlWriter<W: Write> {
    out: W,
    ascii: bool,
    started: bool,
    positions: Vec<[f32; 3]>,
    records: Vec<u8>,
    triangles: u64,
    /// (records length, triangle count) at the current primitive's start.
    mark: (usize, u64),
    /// The facet count already written in the header ([`StlWriter::binary_streaming`]).
    declared: Option<u32>,
}

/// The unit normal of a triangle (zero if degenerate), in f64 then f32.
fn facet_normal(p: [[f32; 3]; 3]) -> [f32; 3] {
    let q = p.map(|v| v.map(|c| c as f64));
    let u = [q[1][0] - q[0][0], q[1][1] - q[0][1], q[1][2] - q[0][2]];
    let v = [q[2][0] - q[0][0], q[2][1] - q[0][1], q[2][2] - q[0][2]];
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if l > 0.0 {
        n.map(|c| (c / l) as f32)
    } else {
        [0.0; 3]
    }
}

impl<W: Write> StlWriter<W> {
    /// A binary STL writer.
    pub fn binary(out: W) -> Self {
        StlWriter {
            out,
            ascii: false,
            started: false,
            positions: Vec::new(),
            records: Vec::new(),
            triangles: 0,
            mark: (0, 0),
            declared: None,
        }
    }
    /// A binary STL writer that streams: it writes the header with `triangles`
    /// facets now and each record as it comes; [`StlWriter::finish`] fails if
    /// a different number of triangles arrived. A failed primitive's records
    /// cannot be taken back, so write through [`crate::io::atomic_write`].
    pub fn binary_streaming(out: W, triangles: u32) -> Result<Self> {
        let mut w = StlWriter::binary(out);
        w.write_header(triangles)?;
        w.declared = Some(triangles);
        Ok(w)
    }
    fn write_header(&mut self, count: u32) -> Result<()> {
        let mut header = [b' '; 80];
        header[..BINARY_HEADER.len()].copy_from_slice(BINARY_HEADER);
        self.out.write_all(&header)?;
        self.out.write_all(&count.to_le_bytes())?;
        Ok(())
    }
    /// An ASCII STL writer.
    pub fn ascii(out: W) -> Self {
        StlWriter {
            ascii: true,
            ..StlWriter::binary(out)
        }
    }
    /// Writes what is pending (the binary header, count and records, or the
    /// ASCII `endsolid`), flushes and returns the inner writer.
    pub fn finish(mut self) -> Result<W> {
        if self.ascii {
            if !self.started {
                writeln!(self.out, "solid prim")?;
            }
            writeln!(self.out, "endsolid prim")?;
        } else if let Some(declared) = self.declared {
            if declared as u64 != self.triangles {
                return Err(Error::internal(format!(
                    "STL writer: header says {declared} facets, {} were written",
                    self.triangles
                )));
            }
        } else {
            let count = u32::try_from(self.triangles)
                .map_err(|_| Error::limits(Position::default(), "STL triangles", self.triangles, u32::MAX as u64))?;
            self.write_header(count)?;
            self.out.write_all(&self.records)?;
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

impl<W: Write> MeshSink for StlWriter<W> {
    fn begin_primitive(&mut self, _name: &str, _kind: PrimType) -> Result<()> {
        if self.ascii && !self.started {
            writeln!(self.out, "solid prim")?;
        }
        self.started = true;
        self.positions.clear();
        self.mark = (self.records.len(), self.triangles);
        Ok(())
    }
    fn add_vertex(&mut self, position: [f32; 3], _normal: [f32; 3]) -> Result<u32> {
        let id = crate::tess::vertex_id(self.positions.len())?;
        self.positions.push(position);
        Ok(id)
    }
    fn add_triangle(&mut self, t: [u32; 3]) -> Result<()> {
        let mut p = [[0.0f32; 3]; 3];
        for (k, &v) in t.iter().enumerate() {
            p[k] = *self
                .positions
                .get(v as usize)
                .ok_or_else(|| Error::internal(format!("STL writer: triangle uses unknown vertex {v}")))?;
        }
        let n = facet_normal(p);
        self.triangles += 1;
        if self.ascii {
            writeln!(self.out, "  facet normal {} {} {}\n    outer loop", n[0], n[1], n[2])?;
            for v in p {
                writeln!(self.out, "      vertex {} {} {}", v[0], v[1], v[2])?;
            }
            writeln!(self.out, "    endloop\n  endfacet")?;
        } else {
            Limits::check(Position::default(), "STL triangles", self.triangles, u32::MAX as u64)?;
            let mut rec = [0u8; 50];
            for (k, c) in n.iter().chain(p.iter().flatten()).enumerate() {
                rec[4 * k..4 * k + 4].copy_from_slice(&c.to_le_bytes());
            }
            if self.declared.is_some() {
                self.out.write_all(&rec)?;
            } else {
                self.records.extend_from_slice(&rec);
            }
        }
        Ok(())
    }
    fn end_primitive(&mut self) -> Result<()> {
        self.positions.clear();
        Ok(())
    }
    fn abort(&mut self) {
        // Binary records of the failed primitive are dropped; ASCII lines
        // already written cannot be, and the caller's atomic write discards them.
        self.positions.clear();
        if !self.ascii {
            self.records.truncate(self.mark.0);
            self.triangles = self.mark.1;
        }
    }
}
