//! One entry point for every mesh format: [`read_mesh`] sniffs the format,
//! runs the matching reader and flattens the scene into one [`TriMesh`].
//!
//! # Rules shared by every reader
//! - Errors are typed ([`crate::ErrorKind::Format`], `Limits`, `Io`,
//!   `Unsupported`) and say where: a line for OBJ and ASCII STL, a byte offset
//!   for binary STL and GLB, a JSON path or line/column for glTF.
//! - Counts read from a file are checked against [`Limits`] before anything is
//!   allocated for them.
//! - A non-finite coordinate (NaN, ±Inf, or a value that overflows `f32`) is an
//!   error: no sensible distance field or metric exists. OBJ and STL check every
//!   vertex of the file; glTF every POSITION value a drawn primitive reads,
//!   after its node transform.
//! - A file with no triangle at all (empty file, point cloud, only lines) is
//!   an error, and so is one whose triangles all have zero area.
//! - Zero-area triangles among good ones are kept (they change no distance and
//!   no winding number, and keep triangle counts comparable with other tools)
//!   and reported in one warning; [`MeshReadOptions::with_drop_degenerate`]
//!   removes them instead.
//! - Things skipped on purpose (glTF points and lines, OBJ lines, trailing
//!   bytes after a binary STL) are reported as warnings.

use std::fmt;
use std::path::Path;

use crate::error::{Error, Position, Result};
use crate::io::FileFormat;
use crate::limits::Limits;
use crate::model::TriMesh;

/// Options for [`read_mesh`] and the per-format readers.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct MeshReadOptions {
    /// Resource budget for everything the file asks for. Default: [`Limits::DEFAULT`].
    pub limits: Limits,
    /// Remove zero-area triangles instead of keeping them. Default: `false`.
    pub drop_degenerate: bool,
}

impl MeshReadOptions {
    /// The defaults.
    pub const DEFAULT: MeshReadOptions = MeshReadOptions {
        limits: Limits::DEFAULT,
        drop_degenerate: false,
    };
    /// Sets [`MeshReadOptions::limits`].
    pub const fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }
    /// Sets [`MeshReadOptions::drop_degenerate`].
    pub const fn with_drop_degenerate(mut self, drop: bool) -> Self {
        self.drop_degenerate = drop;
        self
    }
}

impl Default for MeshReadOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Something a reader skipped or repaired, with where it was found.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ReadWarning {
    /// Where (line, byte, record), when known.
    pub position: Position,
    /// What happened.
    pub message: String,
}

impl fmt::Display for ReadWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.position.is_empty() {
            f.write_str(&self.message)
        } else {
            write!(f, "{}: {}", self.position, self.message)
        }
    }
}

/// A flattened mesh and what the reader had to say about it.
#[derive(Debug, Clone)]
pub struct MeshRead {
    /// Every triangle of the file (glTF: of the scene, node transforms applied).
    pub mesh: TriMesh,
    /// Warnings, in file order.
    pub warnings: Vec<ReadWarning>,
    /// The format that was read.
    pub format: FileFormat,
}

/// Reads the mesh file at `path`. The format comes from the extension, and
/// when that is missing or unknown, from the content (GLB magic, `solid`,
/// JSON, OBJ keywords).
///
/// # Example
/// ```no_run
/// use prim::io::{read_mesh, MeshReadOptions};
/// let read = read_mesh("model.obj".as_ref(), &MeshReadOptions::DEFAULT)?;
/// println!("{} triangles", read.mesh.triangle_count());
/// for w in &read.warnings {
///     eprintln!("warning: {w}");
/// }
/// # Ok::<(), prim::Error>(())
/// ```
pub fn read_mesh(path: &Path, options: &MeshReadOptions) -> Result<MeshRead> {
    let bytes = read_file_limited(path, &options.limits)?;
    let format = match FileFormat::from_path(path) {
        Some(f) if f.is_mesh() => f,
        _ => guess_format(&bytes).ok_or_else(|| {
            Error::unsupported(
                Position::default().with_path(path),
                "not a mesh format prim reads (OBJ, STL, glTF, GLB)",
            )
        })?,
    };
    read_mesh_bytes(&bytes, format, path.parent(), options).map_err(|e| e.with_path(path))
}

/// Reads a mesh from memory. `base_dir` is where a `.gltf` file's external
/// buffers are looked up (`None`: external buffers are an error).
pub fn read_mesh_bytes(
    bytes: &[u8],
    format: FileFormat,
    base_dir: Option<&Path>,
    options: &MeshReadOptions,
) -> Result<MeshRead> {
    match format {
        FileFormat::Obj => crate::io::obj::read_obj(bytes, options),
        FileFormat::Stl => crate::io::stl::read_stl(bytes, options),
        FileFormat::Gltf => crate::io::gltf::read_gltf(bytes, base_dir, options),
        FileFormat::Glb => crate::io::gltf::read_glb(bytes, base_dir, options),
        other => Err(Error::unsupported(
            Position::default(),
            format!("{other:?} is not a mesh format"),
        )),
    }
}

/// Guesses a mesh format from the first bytes: GLB magic, a JSON object,
/// an STL (`solid` text or the binary size rule), or OBJ keywords.
pub fn guess_format(bytes: &[u8]) -> Option<FileFormat> {
    if bytes.starts_with(b"glTF") {
        return Some(FileFormat::Glb);
    }
    let head = &bytes[..bytes.len().min(512)];
    let text = String::from_utf8_lossy(head);
    let t = text.trim_start();
    if t.starts_with('{') {
        return Some(FileFormat::Gltf);
    }
    if crate::io::stl::looks_like_stl(bytes) {
        return Some(FileFormat::Stl);
    }
    let obj_kw = ["v ", "vn ", "vt ", "f ", "o ", "g ", "mtllib", "usemtl", "#"];
    if t.lines().any(|l| obj_kw.iter().any(|k| l.trim_start().starts_with(k))) {
        return Some(FileFormat::Obj);
    }
    None
}

/// Reads a whole file after checking its size against `limits.max_alloc`.
pub(crate) fn read_file_limited(path: &Path, limits: &Limits) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    limits.check_alloc(Position::default().with_path(path), "file bytes", meta.len(), 1)?;
    std::fs::read(path).map_err(|e| Error::io(Some(path.to_path_buf()), e))
}

/// Triangles as read, before the shared checks of [`finish`].
pub(crate) struct Soup {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub warnings: Vec<ReadWarning>,
}

impl Soup {
    pub fn new() -> Soup {
        Soup {
            positions: Vec::new(),
            triangles: Vec::new(),
            warnings: Vec::new(),
        }
    }
    pub fn warn(&mut self, position: Position, message: impl Into<String>) {
        self.warnings.push(ReadWarning {
            position,
            message: message.into(),
        });
    }
}

/// The checks every reader shares (see the module docs): at least one
/// triangle, finite coordinates, zero-area triangles kept with a warning or
/// dropped.
pub(crate) fn finish(mut soup: Soup, format: FileFormat, options: &MeshReadOptions) -> Result<MeshRead> {
    if soup.triangles.is_empty() {
        return Err(Error::format(Position::default(), None, "the file holds no triangle"));
    }
    let degenerate: Vec<bool> = soup
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| soup.positions[i as usize].map(f64::from));
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            n == [0.0; 3]
        })
        .collect();
    let bad = degenerate.iter().filter(|&&d| d).count();
    if bad == soup.triangles.len() {
        return Err(Error::format(
            Position::record(0, None),
            None,
            format!("all {bad} triangles have zero area"),
        ));
    }
    if bad > 0 {
        let first = degenerate.iter().position(|&d| d).unwrap_or(0) as u64;
        if options.drop_degenerate {
            let mut keep = degenerate.iter().map(|d| !d);
            soup.triangles.retain(|_| keep.next().unwrap_or(true));
            soup.warn(
                Position::record(first, None),
                format!("dropped {bad} zero-area triangle(s); the first is triangle {first}"),
            );
        } else {
            soup.warn(
                Position::record(first, None),
                format!("{bad} zero-area triangle(s) kept; the first is triangle {first}"),
            );
        }
    }
    let mesh = TriMesh::new(soup.positions, soup.triangles)?;
    Ok(MeshRead {
        mesh,
        warnings: soup.warnings,
        format,
    })
}

/// Checks a running triangle count against the limits.
pub(crate) fn check_counts(limits: &Limits, position: &Position, vertices: u64, triangles: u64) -> Result<()> {
    Limits::check(
        position.clone(),
        "vertices",
        vertices,
        limits.max_vertices.min(u32::MAX as u64),
    )?;
    Limits::check(position.clone(), "triangles", triangles, limits.max_triangles)?;
    limits.check_alloc(
        position.clone(),
        "mesh bytes",
        vertices.saturating_mul(12).saturating_add(triangles.saturating_mul(12)),
        1,
    )
}
