//! Export of primitives to mesh files: tessellate straight into the writer
//! of the format named by the path.
//!
//! # Bounded output
//! Before anything is written, a counting pass tessellates every primitive
//! without storing it and checks, primitive by primitive, the triangle and
//! vertex counts ([`Limits::max_triangles`], [`Limits::max_vertices`]) and
//! the bytes the format will take ([`Limits::max_output_bytes`]; exact for
//! binary STL and glTF / GLB, whose buffers are held in memory, and counted
//! while streaming for OBJ and ASCII STL), and that every vertex is finite in
//! f32 (a valid primitive with semi-axes near `f32::MAX` has surface points
//! that are not). A GLB whose length does not fit its 32-bit header fields is
//! refused. OBJ and STL are streamed to the temporary file; `.gltf` and its
//! `.bin` are written together ([`super::atomic_write_pair`]).

use super::gltf::GltfWriter;
use super::obj::ObjWriter;
use super::stl::StlWriter;
use super::{atomic_write, atomic_write_pair, FileFormat};
use crate::error::{Error, Position, Result};
use crate::limits::Limits;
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
    /// Output budget: [`Limits::max_triangles`], [`Limits::max_vertices`] and
    /// [`Limits::max_output_bytes`] (see the module docs). Default: [`Limits::DEFAULT`].
    pub limits: Limits,
}

impl ExportOptions {
    /// The default options.
    pub const DEFAULT: ExportOptions = ExportOptions {
        tess: TessOptions::DEFAULT,
        merge: false,
        ascii: false,
        limits: Limits::DEFAULT,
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
    /// Sets [`ExportOptions::limits`].
    pub const fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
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

/// Bytes a glTF / GLB buffer takes per vertex (position + normal, f32) and
/// per triangle (three u32 indices).
const GLTF_VERTEX_BYTES: u64 = 24;
const GLTF_TRIANGLE_BYTES: u64 = 12;

/// The counting pass: what an export will write, checked against the
/// limits as it grows, with nothing stored.
struct Plan<'a> {
    limits: &'a Limits,
    format: FileFormat,
    ascii: bool,
    /// Index of the primitive being counted.
    index: u64,
    name: String,
    vertices: u64,
    triangles: u64,
}

impl Plan<'_> {
    /// The bytes the format needs for the counts so far, when the counts
    /// decide them (binary STL, glTF buffers); 0 for streamed text.
    fn bytes(&self) -> u64 {
        match self.format {
            FileFormat::Stl if !self.ascii => 84 + 50 * self.triangles,
            FileFormat::Glb | FileFormat::Gltf => {
                GLTF_VERTEX_BYTES * self.vertices + GLTF_TRIANGLE_BYTES * self.triangles
            }
            _ => 0,
        }
    }
    fn check(&self) -> Result<()> {
        let at = || Position::record(self.index, None);
        Limits::check(at(), "output vertices", self.vertices, self.limits.max_vertices)?;
        Limits::check(at(), "output triangles", self.triangles, self.limits.max_triangles)?;
        Limits::check(at(), "output bytes", self.bytes(), self.limits.max_output_bytes)?;
        if self.format == FileFormat::Glb {
            // The GLB header and chunk lengths are u32 (glTF 2.0 §4.4.3).
            Limits::check(
                at(),
                "GLB length (32-bit header field)",
                28 + self.bytes(),
                u32::MAX as u64,
            )?;
        }
        Ok(())
    }
}

impl MeshSink for Plan<'_> {
    fn begin_primitive(&mut self, name: &str, _kind: PrimType) -> Result<()> {
        self.name = name.to_string();
        Ok(())
    }
    fn add_vertex(&mut self, position: [f32; 3], normal: [f32; 3]) -> Result<u32> {
        if !position.iter().chain(normal.iter()).all(|c| c.is_finite()) {
            return Err(Error::unsupported(
                Position::record(self.index, None),
                format!(
                    "primitive {}: tessellated vertex {position:?} (normal {normal:?}) is not finite in f32; \
                     its size is too large to export",
                    self.name
                ),
            ));
        }
        self.vertices += 1;
        self.check()?;
        Ok(0)
    }
    fn add_triangle(&mut self, _triangle: [u32; 3]) -> Result<()> {
        self.triangles += 1;
        self.check()
    }
    fn end_primitive(&mut self) -> Result<()> {
        Ok(())
    }
    fn abort(&mut self) {}
}

/// The counting pass over every primitive. The counts depend on the shape
/// (type, size, ε), not the pose, so each distinct shape is tessellated once;
/// a primitive whose conservative world extent comes near `f32::MAX` is
/// tessellated in full so that each of its vertices is checked for finiteness.
fn count_output(primitives: &[Primitive], tess: &TessOptions, plan: &mut Plan) -> Result<()> {
    let mut tessellator = Tessellator::new();
    // (type code, size bits, ε bits) → (vertices, triangles) of one shape.
    type ShapeKey = (u8, [u32; 3], [u32; 2]);
    let mut known: HashMap<ShapeKey, (u64, u64)> = HashMap::new();
    for (i, p) in primitives.iter().enumerate() {
        plan.index = i as u64;
        let reach = p.translation().iter().map(|c| (*c as f64).abs()).fold(0.0, f64::max)
            + p.size().iter().map(|c| (*c as f64).powi(2)).sum::<f64>().sqrt();
        // Half of f32::MAX leaves room for normals and rounding in the tessellator.
        if reach.is_nan() || reach >= f32::MAX as f64 / 2.0 {
            let name = crate::tess::primitive_name(i, p.kind());
            tessellator.tessellate(p, &name, tess, plan)?;
            continue;
        }
        let key = (p.kind().code(), p.size().map(f32::to_bits), p.eps().map(f32::to_bits));
        let (v, t) = match known.get(&key) {
            Some(&c) => c,
            None => {
                let c = tessellator.count(p, tess)?;
                known.insert(key, c);
                c
            }
        };
        plan.vertices += v;
        plan.triangles += t;
        plan.check()?;
    }
    Ok(())
}

/// A writer that refuses to pass more than `limit` bytes, and remembers it did.
struct Capped<'a> {
    inner: &'a mut dyn std::io::Write,
    written: u64,
    limit: u64,
    exceeded: &'a std::cell::Cell<bool>,
}

impl std::io::Write for Capped<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.written + buf.len() as u64 > self.limit {
            self.exceeded.set(true);
            return Err(std::io::Error::other("output byte limit reached"));
        }
        let n = self.inner.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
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
/// (`model.gltf` → `model.bin`), both or neither. A format that is not a mesh
/// format is [`crate::ErrorKind::Unsupported`]. The output's size is planned
/// first (a tessellation that only counts) and checked against
/// [`ExportOptions::limits`], so an export over budget fails before writing.
pub fn export_primitives_as(
    path: &Path,
    format: FileFormat,
    primitives: &[Primitive],
    options: &ExportOptions,
) -> Result<ExportSummary> {
    options.tess.validate()?;
    if !format.is_mesh() {
        return Err(Error::unsupported(
            Position::default().with_path(path),
            format!("{format:?} is not a mesh format; export writes .obj, .stl, .gltf or .glb"),
        ));
    }
    let plan = plan(primitives, options, format)?;
    write_as(path, format, options, primitives.len(), plan.triangles, &mut |sink| {
        run(primitives, options, sink)
    })
}

/// Writes `primitives` as one OBJ, STL or GLB stream into `w` (for stdout;
/// files go through [`export_primitives`], which writes atomically), under
/// the same output budget. `.gltf` needs a second file for its buffer and is
/// [`crate::ErrorKind::Unsupported`] here. The summary's `files` is empty.
pub fn export_primitives_to(
    w: &mut dyn std::io::Write,
    format: FileFormat,
    primitives: &[Primitive],
    options: &ExportOptions,
) -> Result<ExportSummary> {
    options.tess.validate()?;
    let plan = plan(primitives, options, format)?;
    let counts = write_stream(w, format, options, plan.triangles, &mut |sink| {
        run(primitives, options, sink)
    })?;
    Ok(ExportSummary {
        primitives: primitives.len(),
        vertices: counts.iter().map(|c| c.vertices).sum(),
        triangles: counts.iter().map(|c| c.triangles).sum(),
        files: Vec::new(),
        per_primitive: counts,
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
/// // The negative box takes 1 × 1 × 0.5 off the top of the 2 × 2 × 2 cube.
/// assert!((summary.per_primitive[0].mesh_volume - (8.0 - 0.5)).abs() < 1e-5);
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
    options.tess.validate()?;
    let mesh = solid_mesh(solid, &options.tess)?;
    let triangles = mesh.triangles.len() as u64;
    Limits::check(
        Position::default().with_path(path),
        "output triangles",
        triangles,
        options.limits.max_triangles,
    )?;
    Limits::check(
        Position::default().with_path(path),
        "output vertices",
        mesh.positions.len() as u64,
        options.limits.max_vertices,
    )?;
    let mut summary = write_as(
        path,
        format,
        options,
        solid.primitives().len(),
        triangles,
        &mut |sink| {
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
        },
    )?;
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

/// Counts what `primitives` tessellate to and checks it against the limits.
fn plan<'a>(primitives: &[Primitive], options: &'a ExportOptions, format: FileFormat) -> Result<Plan<'a>> {
    let mut plan = Plan {
        limits: &options.limits,
        format,
        ascii: options.ascii,
        index: 0,
        name: String::new(),
        vertices: 0,
        triangles: 0,
    };
    count_output(primitives, &options.tess, &mut plan)?;
    Ok(plan)
}

/// Opens the writer `format` names at `path`, lets `emit` fill it, and
/// finishes the file(s) atomically (`.gltf` and its `.bin` as a pair);
/// `primitives` is the count the summary reports, `triangles` the planned
/// total (binary STL writes it in its header before streaming).
fn write_as(
    path: &Path,
    format: FileFormat,
    options: &ExportOptions,
    primitives: usize,
    triangles: u64,
    emit: &mut dyn FnMut(&mut dyn MeshSink) -> Result<Vec<PrimitiveSummary>>,
) -> Result<ExportSummary> {
    let mut counts = Vec::new();
    let files = export_files(path, format)?;
    if format == FileFormat::Gltf {
        let mut sink = if options.merge {
            GltfWriter::merged()
        } else {
            GltfWriter::new()
        };
        counts = emit(&mut sink)?;
        let bin = &files[1];
        let uri = bin
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| Error::parameter("path", format!("{} has no usable file name", path.display())))?
            .to_string();
        // Both files or neither: a document must never point at a missing buffer.
        atomic_write_pair(path, bin, |json, data| sink.finish_gltf(json, data, &uri))?;
    } else {
        atomic_write(path, |w| {
            counts = write_stream(w, format, options, triangles, emit)?;
            Ok(())
        })
        .map_err(|e| e.with_path(path))?;
    }
    Ok(ExportSummary {
        primitives,
        vertices: counts.iter().map(|c| c.vertices).sum(),
        triangles: counts.iter().map(|c| c.triangles).sum(),
        files,
        per_primitive: counts,
    })
}

/// The single-stream formats' writer (OBJ, STL, GLB), shared by files and
/// streams: OBJ and STL are streamed as `emit` produces them, every byte
/// counted against [`Limits::max_output_bytes`].
fn write_stream(
    w: &mut dyn std::io::Write,
    format: FileFormat,
    options: &ExportOptions,
    triangles: u64,
    emit: &mut dyn FnMut(&mut dyn MeshSink) -> Result<Vec<PrimitiveSummary>>,
) -> Result<Vec<PrimitiveSummary>> {
    let exceeded = std::cell::Cell::new(false);
    let limit = options.limits.max_output_bytes;
    let mut capped = Capped {
        inner: w,
        written: 0,
        limit,
        exceeded: &exceeded,
    };
    let result = match format {
        FileFormat::Obj => {
            let mut sink = if options.merge {
                ObjWriter::merged(&mut capped)
            } else {
                ObjWriter::new(&mut capped)
            };
            emit(&mut sink).and_then(|c| sink.finish().map(|_| c))
        }
        FileFormat::Stl => {
            let sink = if options.ascii {
                Ok(StlWriter::ascii(&mut capped))
            } else {
                u32::try_from(triangles)
                    .map_err(|_| Error::limits(Position::default(), "STL triangles", triangles, u32::MAX as u64))
                    .and_then(|n| StlWriter::binary_streaming(&mut capped, n))
            };
            sink.and_then(|mut sink| emit(&mut sink).and_then(|c| sink.finish().map(|_| c)))
        }
        FileFormat::Glb => {
            let mut sink = if options.merge {
                GltfWriter::merged()
            } else {
                GltfWriter::new()
            };
            emit(&mut sink).and_then(|c| sink.finish_glb(&mut capped).map(|_| c))
        }
        other => Err(Error::unsupported(
            Position::default(),
            format!("{other:?}: a stream takes .obj, .stl or .glb (a .gltf needs a file for its buffer)"),
        )),
    };
    result.map_err(|e| {
        if exceeded.get() {
            Error::limits(Position::default(), "output bytes", limit.saturating_add(1), limit)
        } else {
            e
        }
    })
}

/// The files an export to `path` as `format` writes: the mesh file, and for
/// `.gltf` its buffer named like it with `.bin` (`model.gltf` → `model.bin`).
pub fn export_files(path: &Path, format: FileFormat) -> Result<Vec<PathBuf>> {
    let mut files = vec![path.to_path_buf()];
    if format == FileFormat::Gltf {
        let bin = path.with_extension("bin");
        if bin == path {
            return Err(Error::parameter(
                "output",
                format!(
                    "{}: the .gltf output and its .bin buffer would be the same file",
                    path.display()
                ),
            ));
        }
        files.push(bin);
    }
    Ok(files)
}
