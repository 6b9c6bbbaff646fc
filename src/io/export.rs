//! Export of primitives to mesh files: tessellate straight into the writer
//! of the format named by the path.

use super::gltf::GltfWriter;
use super::obj::ObjWriter;
use super::stl::StlWriter;
use super::{atomic_write, FileFormat};
use crate::error::{Error, Position, Result};
use crate::model::{PrimType, Primitive};
use crate::tess::{MeshSink, TessOptions, Tessellator};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Options of [`export_primitives`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct ExportOptions {
    /// Tessellation resolution. Default: [`TessOptions::DEFAULT`].
    pub tess: TessOptions,
    /// One object / node for all primitives instead of one per primitive
    /// (OBJ: a single `o prim`; glTF: one node and one mesh `prim` with one
    /// mesh primitive per primitive, keeping the type materials; STL has no
    /// objects either way). Default: `false`.
    pub merge: bool,
    /// ASCII instead of binary STL (ignored for other formats). Default: `false`.
    pub ascii: bool,
}

impl ExportOptions {
    /// The default options.
    pub const DEFAULT: ExportOptions = ExportOptions {
        tess: TessOptions::DEFAULT,
        merge: false,
        ascii: false,
    };
    /// Sets [`ExportOptions::tess`].
    pub const fn with_tess(mut self, tess: TessOptions) -> Self {
        self.tess = tess;
        self
    }
    /// Sets [`ExportOptions::merge`].
    pub const fn with_merge(mut self, merge: bool) -> Self {
        self.merge = merge;
        self
    }
    /// Sets [`ExportOptions::ascii`].
    pub const fn with_ascii(mut self, ascii: bool) -> Self {
        self.ascii = ascii;
        self
    }
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions::DEFAULT
    }
}

/// What [`export_primitives`] wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExportSummary {
    /// Primitives exported.
    pub primitives: usize,
    /// Vertices written (counting the copies that split normals at sharp edges).
    pub vertices: u64,
    /// Triangles written.
    pub triangles: u64,
    /// Files written: the mesh, and for `.gltf` its `.bin`.
    pub files: Vec<PathBuf>,
    /// One entry per primitive, in order.
    pub per_primitive: Vec<PrimitiveSummary>,
}

/// What [`export_primitives`] wrote for one primitive.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PrimitiveSummary {
    /// The object / node name, like `"0:cuboid"`.
    pub name: String,
    /// The type name.
    pub kind: &'static str,
    /// Vertices written.
    pub vertices: u64,
    /// Triangles written.
    pub triangles: u64,
    /// Signed volume of the written triangles (divergence theorem, f64 over
    /// the f32 positions).
    pub mesh_volume: f64,
    /// The primitive's closed-form volume ([`Primitive::volume`]).
    pub volume: f64,
}

/// Forwards to a sink and records, per primitive, counts and volume.
struct Counting<'a, S: MeshSink + ?Sized> {
    inner: &'a mut S,
    /// The current primitive's positions: `seq[id − first]` while the inner
    /// sink hands out consecutive ids (all our writers do), else `map`.
    first: u32,
    seq: Vec<[f32; 3]>,
    map: HashMap<u32, [f32; 3]>,
    done: Vec<PrimitiveSummary>,
    open: Option<PrimitiveSummary>,
}

impl<S: MeshSink + ?Sized> MeshSink for Counting<'_, S> {
    fn begin_primitive(&mut self, name: &str, kind: PrimType) -> Result<()> {
        self.seq.clear();
        self.map.clear();
        self.open = Some(PrimitiveSummary {
            name: name.to_string(),
            kind: kind.name(),
            vertices: 0,
            triangles: 0,
            mesh_volume: 0.0,
            volume: 0.0,
        });
        self.inner.begin_primitive(name, kind)
    }
    fn add_vertex(&mut self, position: [f32; 3], normal: [f32; 3]) -> Result<u32> {
        let id = self.inner.add_vertex(position, normal)?;
        if self.seq.is_empty() && self.map.is_empty() {
            self.first = id;
        }
        if self.map.is_empty() && id.checked_sub(self.first) == Some(self.seq.len() as u32) {
            self.seq.push(position);
        } else {
            self.map.insert(id, position);
        }
        if let Some(o) = self.open.as_mut() {
            o.vertices += 1;
        }
        Ok(id)
    }
    fn add_triangle(&mut self, triangle: [u32; 3]) -> Result<()> {
        let corner = |v: u32| {
            v.checked_sub(self.first)
                .and_then(|i| self.seq.get(i as usize))
                .or_else(|| self.map.get(&v))
                .map(|p| p.map(|c| c as f64))
                .ok_or_else(|| Error::internal(format!("export: triangle uses unknown vertex {v}")))
        };
        let (a, b, c) = (corner(triangle[0])?, corner(triangle[1])?, corner(triangle[2])?);
        if let Some(o) = self.open.as_mut() {
            o.triangles += 1;
            o.mesh_volume += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]))
                / 6.0;
        }
        self.inner.add_triangle(triangle)
    }
    fn end_primitive(&mut self) -> Result<()> {
        self.done.extend(self.open.take());
        self.inner.end_primitive()
    }
    fn abort(&mut self) {
        self.open = None;
        self.inner.abort()
    }
}

/// Tessellates `primitives` into `sink`, returning what was written per primitive.
fn run<S: MeshSink + ?Sized>(
    primitives: &[Primitive],
    options: &ExportOptions,
    sink: &mut S,
) -> Result<Vec<PrimitiveSummary>> {
    let mut counting = Counting {
        inner: sink,
        first: 0,
        seq: Vec::new(),
        map: HashMap::new(),
        done: Vec::new(),
        open: None,
    };
    Tessellator::new().tessellate_all(primitives, &options.tess, &mut counting)?;
    let mut done = counting.done;
    for (d, p) in done.iter_mut().zip(primitives) {
        d.volume = p.volume();
    }
    Ok(done)
}

/// Writes `primitives` as a mesh file whose format is named by `path`'s
/// extension (`.obj`, `.stl`, `.gltf`, `.glb`); see [`export_primitives_as`].
///
/// ```
/// use prim::io::{export_primitives, ExportOptions};
/// use prim::model::{PrimType, Primitive};
/// # fn main() -> Result<(), prim::Error> {
/// let cube = Primitive::new(PrimType::Cuboid, [1.0; 3], [0.1, 0.1], [0.0; 3], [0.0; 3])?;
/// let dir = tempfile::tempdir()?;
/// let summary = export_primitives(&dir.path().join("cube.glb"), &[cube], &ExportOptions::DEFAULT)?;
/// assert_eq!(summary.triangles, 12);
/// # Ok(())
/// # }
/// ```
pub fn export_primitives(path: &Path, primitives: &[Primitive], options: &ExportOptions) -> Result<ExportSummary> {
    let format = FileFormat::from_path(path).ok_or_else(|| {
        Error::unsupported(
            Position::default().with_path(path),
            "output extension: expected .obj, .stl, .gltf or .glb",
        )
    })?;
    export_primitives_as(path, format, primitives, options)
}

/// Writes `primitives` to `path` as `format`, tessellating straight into
/// the format's writer (a [`MeshSink`]), through [`atomic_write`].
///
/// `.gltf` also writes the buffer beside it, named like the file with `.bin`
/// (`model.gltf` → `model.bin`). A format that is not a mesh format is
/// [`crate::ErrorKind::Unsupported`].
pub fn export_primitives_as(
    path: &Path,
    format: FileFormat,
    primitives: &[Primitive],
    options: &ExportOptions,
) -> Result<ExportSummary> {
    options.tess.validate()?;
    let mut counts = Vec::new();
    let mut files = vec![path.to_path_buf()];
    match format {
        FileFormat::Obj | FileFormat::Stl | FileFormat::Glb => atomic_write(path, |w| {
            counts = write_counts(w, format, primitives, options)?;
            Ok(())
        })?,
        FileFormat::Gltf => {
            let mut sink = if options.merge {
                GltfWriter::merged()
            } else {
                GltfWriter::new()
            };
            counts = run(primitives, options, &mut sink)?;
            {
                let bin = path.with_extension("bin");
                let uri = bin
                    .file_name()
                    .and_then(|n| n.to_str())
                    .ok_or_else(|| Error::parameter("path", format!("{} has no usable file name", path.display())))?
                    .to_string();
                // The buffer first, so a document never points at a missing buffer.
                let mut json = Vec::new();
                let mut data = Vec::new();
                sink.finish_gltf(&mut json, &mut data, &uri)?;
                atomic_write(&bin, |w| Ok(w.write_all(&data)?))?;
                atomic_write(path, |w| Ok(w.write_all(&json)?))?;
                files.push(bin);
            }
        }
        other => {
            return Err(Error::unsupported(
                Position::default().with_path(path),
                format!("{other:?} is not a mesh format; export writes .obj, .stl, .gltf or .glb"),
            ))
        }
    }
    Ok(ExportSummary {
        primitives: primitives.len(),
        vertices: counts.iter().map(|c| c.vertices).sum(),
        triangles: counts.iter().map(|c| c.triangles).sum(),
        files,
        per_primitive: counts,
    })
}

/// Writes `primitives` as one OBJ, STL or GLB stream into `w` (for stdout;
/// files go through [`export_primitives`], which writes atomically). `.gltf`
/// needs a second file for its buffer and is
/// [`crate::ErrorKind::Unsupported`] here. The summary's `files` is empty.
pub fn export_primitives_to(
    w: &mut dyn std::io::Write,
    format: FileFormat,
    primitives: &[Primitive],
    options: &ExportOptions,
) -> Result<ExportSummary> {
    options.tess.validate()?;
    let counts = write_counts(w, format, primitives, options)?;
    Ok(ExportSummary {
        primitives: primitives.len(),
        vertices: counts.iter().map(|c| c.vertices).sum(),
        triangles: counts.iter().map(|c| c.triangles).sum(),
        files: Vec::new(),
        per_primitive: counts,
    })
}

/// The single-stream formats' writer, shared by files and streams.
fn write_counts(
    w: &mut dyn std::io::Write,
    format: FileFormat,
    primitives: &[Primitive],
    options: &ExportOptions,
) -> Result<Vec<PrimitiveSummary>> {
    match format {
        FileFormat::Obj => {
            let mut sink = if options.merge {
                ObjWriter::merged(w)
            } else {
                ObjWriter::new(w)
            };
            let counts = run(primitives, options, &mut sink)?;
            sink.finish()?;
            Ok(counts)
        }
        FileFormat::Stl => {
            let mut sink = if options.ascii {
                StlWriter::ascii(w)
            } else {
                StlWriter::binary(w)
            };
            let counts = run(primitives, options, &mut sink)?;
            sink.finish()?;
            Ok(counts)
        }
        FileFormat::Glb => {
            let mut sink = if options.merge {
                GltfWriter::merged()
            } else {
                GltfWriter::new()
            };
            let counts = run(primitives, options, &mut sink)?;
            sink.finish_glb(w)?;
            Ok(counts)
        }
        other => Err(Error::unsupported(
            Position::default(),
            format!("{other:?}: a stream takes .obj, .stl or .glb (a .gltf needs a file for its buffer)"),
        )),
    }
}
