//! Wavefront OBJ writer: a [`MeshSink`] that streams `v`/`vn`/`f` lines.

use crate::error::{Error, Result};
use crate::model::PrimType;
use crate::tess::MeshSink;
use std::io::Write;

/// Streams tessellated primitives as Wavefront OBJ text: one `o` object per
/// primitive (named like `0:cuboid`), `v` and `vn` lines for every vertex and
/// `f v//vn` faces, counter-clockwise seen from outside. With
/// [`ObjWriter::merged`] all primitives go into one object `prim`.
///
/// Nothing is buffered beyond the writer you give it; on
/// [`MeshSink::abort`] the lines already written stay, so write through
/// [`crate::io::atomic_write`] (as [`crate::io::export_primitives`] does) to
/// drop a failed file.
pub struct ObjWriter<W: Write> {
    out: W,
    merge: bool,
    started: bool,
    /// 1-based OBJ index of the current primitive's first vertex.
    base: u64,
    /// Vertices written in the current primitive.
    count: u32,
}

impl<W: Write> ObjWriter<W> {
    /// A writer with one object per primitive.
    pub fn new(out: W) -> Self {
        ObjWriter {
            out,
            merge: false,
            started: false,
            base: 1,
            count: 0,
        }
    }
    /// A writer that puts every primitive into one object named `prim`.
    pub fn merged(out: W) -> Self {
        ObjWriter {
            merge: true,
            ..ObjWriter::new(out)
        }
    }
    fn header(&mut self) -> Result<()> {
        if !self.started {
            self.started = true;
            writeln!(self.out, "# prim {}: tessellated primitives", env!("CARGO_PKG_VERSION"))?;
            if self.merge {
                writeln!(self.out, "o prim")?;
            }
        }
        Ok(())
    }
    /// Flushes and returns the inner writer. Call after the last primitive.
    pub fn finish(mut self) -> Result<W> {
        self.header()?;
        self.out.flush()?;
        Ok(self.out)
    }
}

impl<W: Write> MeshSink for ObjWriter<W> {
    fn begin_primitive(&mut self, name: &str, _kind: PrimType) -> Result<()> {
        self.header()?;
        if !self.merge {
            writeln!(self.out, "o {name}")?;
        }
        self.count = 0;
        Ok(())
    }
    fn add_vertex(&mut self, p: [f32; 3], n: [f32; 3]) -> Result<u32> {
        writeln!(self.out, "v {} {} {}\nvn {} {} {}", p[0], p[1], p[2], n[0], n[1], n[2])?;
        let id = self.count;
        self.count = self
            .count
            .checked_add(1)
            .ok_or_else(|| Error::internal("more than 2^32 vertices in one primitive"))?;
        Ok(id)
    }
    fn add_triangle(&mut self, t: [u32; 3]) -> Result<()> {
        let [a, b, c] = t.map(|v| self.base + v as u64);
        writeln!(self.out, "f {a}//{a} {b}//{b} {c}//{c}")?;
        Ok(())
    }
    fn end_primitive(&mut self) -> Result<()> {
        self.base += self.count as u64;
        self.count = 0;
        Ok(())
    }
    fn abort(&mut self) {
        // The partial lines cannot be taken back; the caller's atomic write
        // discards the file.
        self.count = 0;
    }
}
