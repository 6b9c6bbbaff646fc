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
//! - Where each triangle came from is kept as [`MeshRead::groups`], ranges
//!   of the flattened triangles, without changing the triangles or their
//!   order: an OBJ object or group (each `o` / `g` run with faces, as
//!   `tobj` splits the file), a glTF node's mesh primitive (one per node
//!   instance), the whole file for STL. The import takes them as hints
//!   (`import/parts.rs`).
//!
//! # Untrusted input
//! - Only regular files are read ([`read_input`]): a FIFO, a device such as
//!   `/dev/zero` or a directory is refused before it is opened, and a file is
//!   read through a bound, so a length that lies cannot grow memory.
//! - One memory budget ([`crate::limits::Budget`], [`Limits::max_alloc`]) covers the
//!   whole read: the file's bytes, every glTF buffer, decoded accessor, the
//!   parser's own tables and the mesh, checked before each allocation.
//! - A `.gltf` file's external buffers are read only from inside its resource
//!   root (the file's folder, or the one given to [`read_mesh_in`]); absolute
//!   paths, `..` that leaves the root (also percent-encoded, also through a
//!   symbolic link), remote URIs and anything that is not a regular file are
//!   refused with the buffer's JSON path (`buffers[0].uri`), unless
//!   [`MeshReadOptions::allow_outside_resources`] is set.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::error::{Error, Position, Result};
use crate::io::FileFormat;
use crate::limits::{Budget, Limits};
use crate::model::TriMesh;

/// Options for [`read_mesh`] and the per-format readers.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct MeshReadOptions {
    /// Resource budget for everything the file asks for. Default: [`Limits::DEFAULT`].
    pub limits: Limits,
    /// Remove zero-area triangles instead of keeping them. Default: `false`.
    pub drop_degenerate: bool,
    /// Let a `.gltf` file read buffers outside its resource root, by absolute
    /// path, or from files that are not regular files (FIFOs, devices; still
    /// bounded by the memory budget). Only for trusted files. Default: `false`.
    pub allow_outside_resources: bool,
}

impl MeshReadOptions {
    /// The defaults.
    pub const DEFAULT: MeshReadOptions = MeshReadOptions {
        limits: Limits::DEFAULT,
        drop_degenerate: false,
        allow_outside_resources: false,
    };
    /// Sets [`MeshReadOptions::limits`].
    pub const fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }
    /// Sets [`MeshReadOptions::allow_outside_resources`].
    pub const fn with_allow_outside_resources(mut self, allow: bool) -> Self {
        self.allow_outside_resources = allow;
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

/// A run of a mesh file's triangles that the file itself delimits: an OBJ
/// object or group, one glTF node's mesh primitive, an STL file.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct MeshGroup {
    /// Its name in the file, when it has one: the OBJ `o` / `g` name, the
    /// glTF node's name (or its mesh's, for an unnamed node).
    pub name: Option<String>,
    /// Its triangles, a range of [`MeshRead::mesh`]'s triangle indices.
    pub triangles: Range<usize>,
}

/// A flattened mesh and what the reader had to say about it.
#[derive(Debug, Clone)]
pub struct MeshRead {
    /// Every triangle of the file (glTF: of the scene, node transforms applied).
    pub mesh: TriMesh,
    /// Where the triangles came from (module docs): non-empty ranges in
    /// triangle order that cover every triangle once.
    pub groups: Vec<MeshGroup>,
    /// Warnings, in file order.
    pub warnings: Vec<ReadWarning>,
    /// The format that was read.
    pub format: FileFormat,
    /// Other files the mesh was read from (a `.gltf` file's external buffers).
    pub resources: Vec<PathBuf>,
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
    let root = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    read_mesh_in(path, root, options)
}

/// Like [`read_mesh`], but a `.gltf` file's external buffers (still resolved
/// relative to the file) must stay inside `resource_root` instead of the
/// file's own folder.
pub fn read_mesh_in(path: &Path, resource_root: &Path, options: &MeshReadOptions) -> Result<MeshRead> {
    let bytes = read_input(path, &options.limits)?;
    let format = match FileFormat::from_path(path) {
        Some(f) if f.is_mesh() => f,
        _ => guess_format(&bytes).ok_or_else(|| {
            Error::unsupported(
                Position::default().with_path(path),
                "not a mesh format prim reads (OBJ, STL, glTF, GLB)",
            )
        })?,
    };
    let folder = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let read = match format {
        FileFormat::Gltf | FileFormat::Glb => {
            if format == FileFormat::Glb && !bytes.starts_with(b"glTF") {
                crate::io::gltf::read_glb(&bytes, Some(folder), options)
            } else {
                crate::io::gltf::read_gltf_rooted(&bytes, Some(folder), Some(resource_root), options)
            }
        }
        _ => read_mesh_bytes(&bytes, format, Some(folder), options),
    };
    read.map_err(|e| e.with_path(path))
}

/// Reads a mesh from memory. `base_dir` is where a `.gltf` file's external
/// buffers are looked up, and the folder they must stay inside (`None`:
/// external buffers are an error).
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

/// Reads a whole input file, after checking that it is a regular file (a
/// symbolic link is followed) whose size fits `limits.max_alloc`. A FIFO, a
/// device (`/dev/zero`), a socket or a directory is
/// [`crate::ErrorKind::Unsupported`], refused before it is opened; the read
/// itself stops at the limit, so a size that changes or lies cannot grow
/// memory.
pub fn read_input(path: &Path, limits: &Limits) -> Result<Vec<u8>> {
    read_path(path, limits.max_alloc, false, false)
}

/// The crate's former name for [`read_input`].
pub(crate) fn read_file_limited(path: &Path, limits: &Limits) -> Result<Vec<u8>> {
    read_input(path, limits)
}

/// Reads at most `max` bytes of `path`: a longer file is an error, or with
/// `prefix` only its first `max` bytes are read. Anything but a regular file
/// is refused unless `allow_special`.
pub(crate) fn read_path(path: &Path, max: u64, allow_special: bool, prefix: bool) -> Result<Vec<u8>> {
    use std::io::Read;
    let at = || Position::default().with_path(path);
    let meta = std::fs::metadata(path).map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    if !meta.is_file() && !allow_special {
        return Err(Error::unsupported(
            at(),
            format!("not a regular file ({}); only regular files are read", file_kind(&meta)),
        ));
    }
    if meta.is_file() && !prefix {
        Limits::check(at(), "file bytes", meta.len(), max)?;
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    let mut bytes = Vec::new();
    let room = if prefix { max } else { max.saturating_add(1) };
    file.take(room)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    Limits::check(at(), "file bytes", bytes.len() as u64, max)?;
    Ok(bytes)
}

/// Why [`confine`] refused a resource path; the caller words the error
/// with its own position (a JSON path).
#[derive(Debug)]
pub(crate) enum Refusal {
    /// An absolute path (`/x`, `\\x`, `C:x`).
    Absolute,
    /// `..` climbs out of the root (the canonical root).
    Leaves(PathBuf),
    /// The path resolves (through symbolic links) to a file outside the root.
    Outside {
        /// Where it resolves to.
        real: PathBuf,
        /// The canonical root.
        root: PathBuf,
    },
    /// Not a regular file (a FIFO, a device, a directory).
    NotRegular,
    /// The file system could not answer for this path.
    Io(PathBuf, std::io::Error),
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Absolute => f.write_str("an absolute path"),
            Refusal::Leaves(root) => write!(f, "`..` leaves the resource root {}", root.display()),
            Refusal::Outside { real, root } => write!(f, "resolves to {}, outside {}", real.display(), root.display()),
            Refusal::NotRegular => f.write_str("not a regular file"),
            Refusal::Io(path, e) => write!(f, "{}: {e}", path.display()),
        }
    }
}

/// The file `rel` (a relative path from a file: a glTF URI after
/// percent-decoding, a `transforms.json` depth path) names in `dir`, confined
/// to `root` (`dir` or a folder above it): absolute paths, `..` that leaves
/// the root (checked lexically before the file system is asked, so the file
/// need not exist), paths that resolve outside it through symbolic links and
/// anything but a regular file are refused. Returns the canonical path.
pub(crate) fn confine(dir: &Path, root: &Path, rel: &str) -> std::result::Result<PathBuf, Refusal> {
    let rel_path = Path::new(rel);
    // A leading `\` or a drive letter is absolute on Windows and must not
    // become relative on another system.
    if rel_path.is_absolute() || rel.starts_with('/') || rel.starts_with('\\') || rel.get(1..2) == Some(":") {
        return Err(Refusal::Absolute);
    }
    let root = root.canonicalize().map_err(|e| Refusal::Io(root.to_path_buf(), e))?;
    let mut lexical = dir.canonicalize().map_err(|e| Refusal::Io(dir.to_path_buf(), e))?;
    for c in rel_path.components() {
        match c {
            std::path::Component::ParentDir => {
                lexical.pop();
            }
            std::path::Component::Normal(n) => lexical.push(n),
            _ => {}
        }
        if !lexical.starts_with(&root) {
            return Err(Refusal::Leaves(root));
        }
    }
    let path = dir.join(rel_path);
    let real = path.canonicalize().map_err(|e| Refusal::Io(path, e))?;
    if !real.starts_with(&root) {
        return Err(Refusal::Outside { real, root });
    }
    let meta = std::fs::metadata(&real).map_err(|e| Refusal::Io(real.clone(), e))?;
    if !meta.is_file() {
        return Err(Refusal::NotRegular);
    }
    Ok(real)
}

/// What kind of file a non-regular file is, for messages.
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// Triangles as read, before the shared checks of [`finish`], with the
/// read's one memory budget.
pub(crate) struct Soup {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub warnings: Vec<ReadWarning>,
    /// Everything the read has allocated so far, starting with the input bytes.
    pub budget: Budget,
    /// External files read (glTF buffers).
    pub resources: Vec<PathBuf>,
    /// The groups closed so far ([`Soup::close_group`]).
    pub groups: Vec<MeshGroup>,
}

impl Soup {
    /// An empty soup whose budget already holds the `input_len` bytes of the file.
    pub fn new(limits: &Limits, input_len: usize) -> Result<Soup> {
        let mut budget = Budget::new(limits);
        budget.reserve(Position::default(), "read memory (input bytes)", input_len as u64, 1)?;
        Ok(Soup {
            positions: Vec::new(),
            triangles: Vec::new(),
            warnings: Vec::new(),
            budget,
            resources: Vec::new(),
            groups: Vec::new(),
        })
    }
    /// Ends a group: the triangles from `start` to the current count, named
    /// `name`; nothing when that run is empty. Its record comes out of the
    /// read's budget, so a file of many groups is bounded like any count
    /// (and there are at most as many groups as triangles).
    pub fn close_group(&mut self, position: &Position, start: usize, name: Option<&str>) -> Result<()> {
        let end = self.triangles.len();
        if end <= start {
            return Ok(());
        }
        let bytes = std::mem::size_of::<MeshGroup>() as u64 + name.map_or(0, |n| n.len() as u64);
        self.budget
            .reserve(position.clone(), "read memory (mesh groups)", bytes, 1)?;
        self.groups.push(MeshGroup {
            name: name.map(str::to_string),
            triangles: start..end,
        });
        Ok(())
    }
    pub fn warn(&mut self, position: Position, message: impl Into<String>) {
        self.warnings.push(ReadWarning {
            position,
            message: message.into(),
        });
    }
    /// Reserves room for `vertices` more positions and `triangles` more
    /// triangles, in the budget first, then in the vectors.
    pub fn reserve_mesh(&mut self, position: &Position, vertices: u64, triangles: u64) -> Result<()> {
        self.budget.reserve(
            position.clone(),
            "read memory (mesh vertices and triangles)",
            vertices.saturating_add(triangles),
            12,
        )?;
        self.positions.reserve(vertices as usize);
        self.triangles.reserve(triangles as usize);
        Ok(())
    }
}

/// The checks every reader shares (see the module docs): at least one
/// triangle, finite coordinates, zero-area triangles kept with a warning or
/// dropped.
pub(crate) fn finish(mut soup: Soup, format: FileFormat, options: &MeshReadOptions) -> Result<MeshRead> {
    if soup.triangles.is_empty() {
        return Err(Error::format(Position::default(), None, "the file holds no triangle"));
    }
    soup.budget.reserve(
        Position::default(),
        "read memory (degenerate-triangle flags)",
        soup.triangles.len() as u64,
        1,
    )?;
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
    // A reader that delimits nothing (STL) gives the file as one group.
    if soup.groups.is_empty() {
        soup.close_group(&Position::default(), 0, None)?;
    }
    let covered = soup.groups.iter().map(|g| g.triangles.len()).sum::<usize>();
    let ordered = soup
        .groups
        .windows(2)
        .all(|w| w[0].triangles.end == w[1].triangles.start);
    if covered != soup.triangles.len() || !ordered || soup.groups[0].triangles.start != 0 {
        return Err(Error::internal(format!(
            "the reader's groups cover {covered} of {} triangles, or not in order",
            soup.triangles.len()
        )));
    }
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
            soup.groups = drop_from_groups(&soup.groups, &degenerate);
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
        groups: soup.groups,
        warnings: soup.warnings,
        format,
        resources: soup.resources,
    })
}

/// `groups` once the triangles flagged in `dropped` are removed: each range
/// shrinks by the triangles dropped from it, and a range left empty goes.
fn drop_from_groups(groups: &[MeshGroup], dropped: &[bool]) -> Vec<MeshGroup> {
    let mut kept = 0;
    groups
        .iter()
        .filter_map(|g| {
            let start = kept;
            kept += dropped[g.triangles.clone()].iter().filter(|&&d| !d).count();
            (kept > start).then(|| MeshGroup {
                name: g.name.clone(),
                triangles: start..kept,
            })
        })
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    fn soup(triangles: usize, limits: &Limits) -> Soup {
        let mut s = Soup::new(limits, 0).unwrap();
        s.positions = vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        s.triangles = vec![[0, 1, 2]; triangles];
        s
    }

    #[test]
    fn group_records_come_out_of_the_budget() {
        let mut s = soup(2, &Limits::DEFAULT.with_max_alloc(1000));
        s.close_group(&Position::line(7), 0, Some("a")).unwrap();
        // An empty run makes no group.
        s.close_group(&Position::line(8), 2, Some("b")).unwrap();
        assert_eq!(s.groups.len(), 1);
        s.triangles.push([0, 1, 2]);
        let long = "n".repeat(2000);
        let e = s.close_group(&Position::line(9), 2, Some(&long)).unwrap_err();
        assert_eq!(e.kind_name(), "limits", "{e}");
        assert_eq!(e.position().and_then(|p| p.line), Some(9));
    }

    #[test]
    fn finish_gives_one_group_when_the_reader_has_none_and_drops_with_the_triangles() {
        let read = finish(soup(3, &Limits::DEFAULT), FileFormat::Stl, &MeshReadOptions::DEFAULT).unwrap();
        assert_eq!(
            read.groups,
            vec![MeshGroup {
                name: None,
                triangles: 0..3
            }]
        );
        // Three groups over five triangles, the second and fourth of zero area:
        // dropping them shrinks the ranges, and the group left empty goes.
        let mut s = soup(0, &Limits::DEFAULT);
        s.positions.push([2.0, 0.0, 0.0]);
        let all = [[0, 1, 2], [0, 1, 3], [0, 1, 3], [0, 1, 2], [0, 1, 2]];
        for (start, end, name) in [(0, 1, "a"), (1, 3, "b"), (3, 5, "c")] {
            s.triangles.extend_from_slice(&all[start..end]);
            s.close_group(&Position::default(), start, Some(name)).unwrap();
        }
        let opts = MeshReadOptions::DEFAULT.with_drop_degenerate(true);
        let read = finish(s, FileFormat::Obj, &opts).unwrap();
        let names: Vec<_> = read
            .groups
            .iter()
            .map(|g| (g.name.clone().unwrap(), g.triangles.clone()))
            .collect();
        assert_eq!(names, vec![("a".to_string(), 0..1), ("c".to_string(), 1..3)]);
    }

    #[test]
    fn groups_that_do_not_cover_the_triangles_are_an_internal_error() {
        let mut s = soup(3, &Limits::DEFAULT);
        s.groups.push(MeshGroup {
            name: None,
            triangles: 0..2,
        });
        let e = finish(s, FileFormat::Obj, &MeshReadOptions::DEFAULT).unwrap_err();
        assert_eq!(e.kind_name(), "internal", "{e}");
    }
}
