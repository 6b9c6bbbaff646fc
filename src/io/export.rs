//! Export of primitives to mesh files: tessellate straight into the writer
//! of the format named by the path.

use super::gltf::GltfWriter;
use super::obj::ObjWriter;
use super::stl::StlWriter;
use super::{atomic_write, FileFormat};
use crate::error::{Error, Position, Result};
use crate::model::{Model, PrimType, Primitive, Solid};
use crate::tess::{solid_mesh, MeshSink, TessOptions, Tessellator};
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

impl<'a, S: MeshSink + ?Sized> Counting<'a, S> {
    fn new(inner: &'a mut S) -> Self {
        Counting {
            inner,
            first: 0,
            seq: Vec::new(),
            map: HashMap::new(),
            done: Vec::new(),
            open: None,
        }
    }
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
    let mut counting = Counting::new(sink);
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
    write_as(path, format, options, primitives.len(), &mut |sink| {
        run(primitives, options, sink)
    })
}

/// Writes the boundary of `solid` (spec §7.5: the positives united, the
/// negatives subtracted, [`crate::tess::solid_mesh`]) to `path` as one
/// watertight, outward mesh named `solid`, in the format its extension names.
/// [`ExportOptions::merge`] does not apply: there is one object either way.
/// The summary has one [`PrimitiveSummary`] (kind `solid`) whose `volume` is
/// its mesh's, since a difference has no closed form.
///
/// ```
/// use prim::io::{export_solid, ExportOptions};
/// use prim::model::{Model, PrimType, Primitive};
/// # fn main() -> Result<(), prim::Error> {
/// let cube = |s: f32, z: f32| Primitive::new(PrimType::Cuboid, [s; 3], [0.1, 0.1], [0.0, 0.0, z], [0.0; 3]);
/// let mut pocket = Model::new(vec![cube(1.0, 0.0)?]);
/// pocket.push_negative(cube(0.5, 1.0)?);
/// let dir = tempfile::tempdir()?;
/// let summary = export_solid(&dir.path().join("pocket.stl"), pocket.solid(), &ExportOptions::DEFAULT)?;
/// assert_eq!(summary.per_primitive.len(), 1);
/// assert!((summary.per_primitive[0].mesh_volume - (8.0 - 0.25)).abs() < 1e-5);
/// # Ok(())
/// # }
/// ```
pub fn export_solid(path: &Path, solid: Solid<'_>, options: &ExportOptions) -> Result<ExportSummary> {
    let format = FileFormat::from_path(path).ok_or_else(|| {
        Error::unsupported(
            Position::default().with_path(path),
            "output extension: expected .obj, .stl, .gltf or .glb",
        )
    })?;
    let mesh = solid_mesh(solid, &options.tess)?;
    let mut summary = write_as(path, format, options, solid.primitives().len(), &mut |sink| {
        let mut counting = Counting::new(sink);
        counting.begin_primitive(SOLID_NAME, PrimType::Superquadric)?;
        let mut ids = Vec::new();
        for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
            ids.push(counting.add_vertex(*p, *n)?);
        }
        for t in &mesh.triangles {
            counting.add_triangle(t.map(|v| ids[v as usize]))?;
        }
        counting.end_primitive()?;
        Ok(counting.done)
    })?;
    // No closed form for a difference: the one entry's `volume` is its mesh's.
    for d in &mut summary.per_primitive {
        d.kind = SOLID_NAME;
        d.volume = d.mesh_volume;
    }
    Ok(summary)
}

/// Writes a model as a mesh file: [`export_solid`] when `solid` is set or the
/// model has a negative primitive (one node per primitive would draw the
/// negatives as solids, spec §7.5), else [`export_primitives`].
pub fn export_model(path: &Path, model: &Model, options: &ExportOptions, solid: bool) -> Result<ExportSummary> {
    if solid || model.has_negatives() {
        export_solid(path, model.solid(), options)
    } else {
        export_primitives(path, model.primitives(), options)
    }
}

/// The object / node name of [`export_solid`]'s one mesh.
pub const SOLID_NAME: &str = "solid";

/// Opens the writer `format` names at `path`, lets `emit` fill it, and
/// finishes the file(s) through [`atomic_write`]; `primitives` is the count
/// the summary reports.
fn write_as(
    path: &Path,
    format: FileFormat,
    options: &ExportOptions,
    primitives: usize,
    emit: &mut dyn FnMut(&mut dyn MeshSink) -> Result<Vec<PrimitiveSummary>>,
) -> Result<ExportSummary> {
    let mut counts = Vec::new();
    let mut files = vec![path.to_path_buf()];
    match format {
        FileFormat::Obj => atomic_write(path, |w| {
            let mut sink = if options.merge {
                ObjWriter::merged(w)
            } else {
                ObjWriter::new(w)
            };
            counts = emit(&mut sink)?;
            sink.finish().map(|_| ())
        })?,
        FileFormat::Stl => atomic_write(path, |w| {
            let mut sink = if options.ascii {
                StlWriter::ascii(w)
            } else {
                StlWriter::binary(w)
            };
            counts = emit(&mut sink)?;
            sink.finish().map(|_| ())
        })?,
        FileFormat::Glb | FileFormat::Gltf => {
            let mut sink = if options.merge {
                GltfWriter::merged()
            } else {
                GltfWriter::new()
            };
            counts = emit(&mut sink)?;
            if format == FileFormat::Glb {
                atomic_write(path, |w| sink.finish_glb(w))?;
            } else {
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
        primitives,
        vertices: counts.iter().map(|c| c.vertices).sum(),
        triangles: counts.iter().map(|c| c.triangles).sum(),
        files,
        per_primitive: counts,
    })
}
