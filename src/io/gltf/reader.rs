//! glTF 2.0 and GLB reading: the scene flattened into one triangle mesh.
//!
//! # What is read
//! - The default scene (`scene`); without one, the first scene; without any
//!   scene, every root node (a node that is nobody's child).
//! - Node transforms, nested, as `matrix` or translation/rotation/scale; a
//!   mesh instanced by several nodes appears once per node. Each node's
//!   mesh primitive is one [`MeshGroup`](crate::io::MeshGroup), named by the
//!   node (or, for an unnamed node, by its mesh). A transform with
//!   a negative determinant reverses the triangles' order, as the glTF spec
//!   asks, so orientation (and the winding number) stays right.
//! - Primitives of mode TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN, indexed or
//!   not; POINTS and LINE* primitives are skipped with a warning.
//! - Accessors of any component type (normalized integers per spec §3.11),
//!   with byte strides and sparse substitution; buffers from the GLB `BIN`
//!   chunk, `data:` URIs (base64) or files next to the `.gltf` (percent-
//!   decoded relative URIs).
//!
//! - Required extensions that compress geometry (Draco, meshopt) are refused
//!   as unsupported; other extensions do not change positions and are ignored.
//!
//! # What is checked before it is trusted
//! The GLB container (magic, version, header length, chunk lengths against the
//! file) is parsed here, with byte offsets; the JSON by `gltf-json` (line and
//! column) and `gltf`'s validation (JSON paths). Then, independently of the
//! `gltf` crate's readers: every buffer's size against its `byteLength` and
//! the limits, every accessor's extent against its buffer view and the view's
//! against its buffer, every sparse index, and every vertex index against the
//! POSITION count.

use std::path::Path;

use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;

use crate::error::{Error, Position, Result};
use crate::io::read::{check_counts, finish, MeshRead, MeshReadOptions, Refusal, Soup};
use crate::io::FileFormat;
use crate::limits::{Budget, Limits};

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;
/// Required extensions that replace the accessor data this reader reads.
const COMPRESSION_EXTENSIONS: &[&str] = &[
    "KHR_draco_mesh_compression",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
];
/// Deepest node hierarchy followed; deeper (or cyclic) hierarchies are an error.
const MAX_DEPTH: usize = 256;

/// Reads a `.glb` file from memory: like [`read_gltf`], but a file without
/// the GLB magic is an error at byte 0 instead of being tried as JSON.
pub fn read_glb(bytes: &[u8], base_dir: Option<&Path>, options: &MeshReadOptions) -> Result<MeshRead> {
    if !bytes.starts_with(GLB_MAGIC) {
        let head = &bytes[..bytes.len().min(4)];
        return Err(Error::format(
            Position::byte(0),
            Some("glTF 2.0 §4.4.2"),
            format!("GLB magic must be `glTF` (67 6c 54 46), found {head:02x?}"),
        ));
    }
    read_gltf_rooted(bytes, base_dir, base_dir, options)
}

/// Reads a `.gltf` (JSON) or `.glb` (binary) file from memory; which one is
/// decided by the GLB magic. `base_dir` resolves external buffer URIs.
pub fn read_gltf(bytes: &[u8], base_dir: Option<&Path>, options: &MeshReadOptions) -> Result<MeshRead> {
    read_gltf_rooted(bytes, base_dir, base_dir, options)
}

/// [`read_gltf`] (or [`read_glb`], by the magic) with URIs resolved in
/// `base_dir` (the file's folder) and confined to `root`.
pub(crate) fn read_gltf_rooted(
    bytes: &[u8],
    base_dir: Option<&Path>,
    resource_root: Option<&Path>,
    options: &MeshReadOptions,
) -> Result<MeshRead> {
    let limits = &options.limits;
    let (json, bin, json_at, format) = if bytes.starts_with(GLB_MAGIC) {
        let g = parse_glb(bytes)?;
        (g.json, g.bin, g.json_at, FileFormat::Glb)
    } else {
        (bytes, None, 0u64, FileFormat::Gltf)
    };
    let root = gltf::json::Root::from_slice(json).map_err(|e| {
        let mut pos = Position::line(e.line() as u64);
        if json_at > 0 {
            pos.byte = Some(json_at);
        }
        Error::format(
            pos,
            Some("glTF 2.0 §3"),
            format!("invalid glTF JSON (column {}): {e}", e.column()),
        )
    })?;
    check_position_indices(&root, json_at)?;
    let doc = gltf::Document::from_json(root).map_err(|e| match e {
        gltf::Error::Validation(list) => {
            let shown: Vec<String> = list.iter().take(5).map(|(p, err)| format!("{p}: {err}")).collect();
            Error::format(
                Position::default(),
                Some("glTF 2.0"),
                format!("{} validation error(s): {}", list.len(), shown.join("; ")),
            )
        }
        other => Error::format(Position::default(), Some("glTF 2.0"), other.to_string()),
    })?;
    // Compressed geometry would read as zero-filled accessors: refuse it.
    if let Some(ext) = doc.extensions_required().find(|e| COMPRESSION_EXTENSIONS.contains(e)) {
        return Err(Error::unsupported(
            Position::default(),
            format!("glTF extension {ext} (compressed geometry) is required but not supported"),
        ));
    }
    let mut soup = Soup::new(limits, bytes.len())?;
    let source = BufferSource {
        bin,
        glb: format == FileFormat::Glb,
        base_dir,
        root: resource_root.or(base_dir),
        allow_outside: options.allow_outside_resources,
    };
    let buffers = load_buffers(&doc, &source, &mut soup.budget, &mut soup.resources)?;

    let roots: Vec<gltf::Node> = if let Some(s) = doc.default_scene().or_else(|| doc.scenes().next()) {
        s.nodes().collect()
    } else {
        let mut is_child = vec![false; doc.nodes().len()];
        for n in doc.nodes() {
            for c in n.children() {
                is_child[c.index()] = true;
            }
        }
        doc.nodes().filter(|n| !is_child[n.index()]).collect()
    };
    check_expansion(&doc, &roots, limits)?;
    let mut stack: Vec<usize> = Vec::new();
    for node in roots {
        visit(&node, IDENTITY, &buffers, limits, &mut soup, &mut stack)?;
    }
    finish(soup, format, options)
}

type Mat4 = [[f64; 4]; 4];
const IDENTITY: Mat4 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// Counts, before anything is expanded, how many node instances and
/// triangles the scene becomes once every node is instanced under each
/// parent that lists it (a DAG that lists a child twice per level doubles per
/// level), and checks both against the limits. Cycles and hierarchies deeper
/// than [`MAX_DEPTH`] are left to [`visit`], which reports them.
fn check_expansion(doc: &gltf::Document, roots: &[gltf::Node], limits: &Limits) -> Result<()> {
    // Per node: (instances, triangles) of its subtree, counted once (memo).
    let mut memo: Vec<Option<(u64, u64)>> = vec![None; doc.nodes().len()];
    let mesh_tris: Vec<u64> = doc.meshes().map(|m| mesh_triangles(&m)).collect();
    let (mut instances, mut triangles) = (0u64, 0u64);
    for r in roots {
        let (i, t) = subtree(r, &mut memo, &mesh_tris, 0);
        instances = instances.saturating_add(i);
        triangles = triangles.saturating_add(t);
    }
    let at = || Position::json("nodes");
    Limits::check(
        at(),
        "glTF node instances after expansion",
        instances,
        limits.max_instances,
    )?;
    Limits::check(at(), "glTF triangles after instancing", triangles, limits.max_triangles)
}

/// (instances, triangles) of the subtree at `node`, saturating; a cycle or a
/// too deep hierarchy counts as nothing here ([`visit`] refuses it).
fn subtree(node: &gltf::Node, memo: &mut [Option<(u64, u64)>], mesh_tris: &[u64], depth: usize) -> (u64, u64) {
    if let Some(v) = memo[node.index()] {
        return v;
    }
    if depth >= MAX_DEPTH {
        return (0, 0);
    }
    let mut v = (1u64, node.mesh().map_or(0, |m| mesh_tris[m.index()]));
    // Marks the node while it is open, so a cycle ends the recursion.
    memo[node.index()] = Some((0, 0));
    for c in node.children() {
        let (i, t) = subtree(&c, memo, mesh_tris, depth + 1);
        v = (v.0.saturating_add(i), v.1.saturating_add(t));
    }
    memo[node.index()] = Some(v);
    v
}

/// Triangles one instance of a mesh gives, from its accessors' counts.
fn mesh_triangles(mesh: &gltf::Mesh) -> u64 {
    mesh.primitives()
        .map(|p| {
            let n = match (p.indices(), p.get(&gltf::Semantic::Positions)) {
                (Some(i), _) => i.count() as u64,
                (None, Some(a)) => a.count() as u64,
                (None, None) => 0,
            };
            match p.mode() {
                Mode::Triangles => n / 3,
                Mode::TriangleStrip | Mode::TriangleFan => n.saturating_sub(2),
                _ => 0,
            }
        })
        .fold(0u64, u64::saturating_add)
}

/// Column-major product a·b.
fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut m = [[0.0; 4]; 4];
    for (c, col) in m.iter_mut().enumerate() {
        for (r, e) in col.iter_mut().enumerate() {
            *e = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    m
}

fn det3(m: &Mat4) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[2][1] * m[1][2]) - m[1][0] * (m[0][1] * m[2][2] - m[2][1] * m[0][2])
        + m[2][0] * (m[0][1] * m[1][2] - m[1][1] * m[0][2])
}

fn visit(
    node: &gltf::Node,
    parent: Mat4,
    buffers: &[Vec<u8>],
    limits: &Limits,
    soup: &mut Soup,
    stack: &mut Vec<usize>,
) -> Result<()> {
    let at = || Position::record(node.index() as u64, None);
    if stack.contains(&node.index()) || stack.len() >= MAX_DEPTH {
        return Err(Error::format(
            at(),
            Some("glTF 2.0 §3.5.1"),
            format!(
                "nodes[{}]: the node hierarchy is cyclic or deeper than {MAX_DEPTH}",
                node.index()
            ),
        ));
    }
    let local = node.transform().matrix().map(|c| c.map(f64::from));
    let world = mul(&parent, &local);
    if let Some(mesh) = node.mesh() {
        let name = node.name().or(mesh.name());
        for prim in mesh.primitives() {
            let start = soup.triangles.len();
            add_primitive(&prim, mesh.index(), &world, buffers, limits, soup)?;
            soup.close_group(
                &json_record(format!("nodes[{}]", node.index()), node.index()),
                start,
                name,
            )?;
        }
    }
    stack.push(node.index());
    for child in node.children() {
        visit(&child, world, buffers, limits, soup, stack)?;
    }
    stack.pop();
    Ok(())
}

fn add_primitive(
    prim: &gltf::Primitive,
    mesh: usize,
    world: &Mat4,
    buffers: &[Vec<u8>],
    limits: &Limits,
    soup: &mut Soup,
) -> Result<()> {
    let name = format!("meshes[{mesh}].primitives[{}]", prim.index());
    let at = || Position::record(mesh as u64, None);
    let mode = prim.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
        soup.warn(at(), format!("{name}: skipped, mode {mode:?} has no triangles"));
        return Ok(());
    }
    let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
        soup.warn(at(), format!("{name}: skipped, no POSITION attribute"));
        return Ok(());
    };
    if pos_acc.dimensions() != Dimensions::Vec3 {
        return Err(Error::format(
            at(),
            Some("glTF 2.0 §3.7.2.1"),
            format!("{name}: POSITION accessor {} is not VEC3", pos_acc.index()),
        ));
    }
    let nv = pos_acc.count() as u64;
    let base = soup.positions.len() as u64;
    check_counts(limits, &at(), base + nv, soup.triangles.len() as u64)?;
    // The mesh's room first: it outlives the decoded values.
    soup.reserve_mesh(&at(), nv, 0)?;
    let flat = read_accessor(&pos_acc, buffers, &mut soup.budget)?;
    for (i, p) in flat.chunks_exact(3).enumerate() {
        let q = [0, 1, 2].map(|r| world[0][r] * p[0] + world[1][r] * p[1] + world[2][r] * p[2] + world[3][r]);
        let q = q.map(|c| c as f32);
        if !q.iter().all(|c| c.is_finite()) {
            return Err(Error::format(
                Position::record(i as u64, None),
                Some("glTF 2.0"),
                format!(
                    "{name}: vertex {i} of accessor {} is not finite after its node transform",
                    pos_acc.index()
                ),
            ));
        }
        soup.positions.push(q);
    }
    soup.budget.release(8 * flat.len() as u64);
    drop(flat);
    let indices: Vec<u32> = match prim.indices() {
        Some(acc) => {
            if acc.dimensions() != Dimensions::Scalar
                || !matches!(acc.data_type(), DataType::U8 | DataType::U16 | DataType::U32)
            {
                return Err(Error::format(
                    at(),
                    Some("glTF 2.0 §3.7.2.1"),
                    format!("{name}: index accessor {} is not an unsigned SCALAR", acc.index()),
                ));
            }
            let raw = read_accessor(&acc, buffers, &mut soup.budget)?;
            soup.budget
                .reserve(at(), "read memory (glTF indices)", raw.len() as u64, 4)?;
            let mut out = Vec::with_capacity(raw.len());
            for (k, &v) in raw.iter().enumerate() {
                if v >= nv as f64 {
                    return Err(Error::format(
                        Position::record(k as u64, None),
                        Some("glTF 2.0 §3.7.2.1"),
                        format!(
                            "{name}: index {k} of accessor {} is {v}, but POSITION has {nv} vertices",
                            acc.index()
                        ),
                    ));
                }
                out.push(v as u32);
            }
            soup.budget.release(8 * raw.len() as u64);
            out
        }
        None => {
            soup.budget.reserve(at(), "read memory (glTF indices)", nv, 4)?;
            (0..nv as u32).collect()
        }
    };
    let n = indices.len();
    let tri_count = match mode {
        Mode::Triangles => n / 3,
        _ => n.saturating_sub(2),
    };
    soup.budget
        .reserve(at(), "read memory (glTF triangles)", tri_count as u64, 12)?;
    let tris: Vec<[u32; 3]> = match mode {
        Mode::Triangles => {
            if !n.is_multiple_of(3) {
                soup.warn(
                    at(),
                    format!("{name}: {n} indices is not a multiple of 3; the last {} ignored", n % 3),
                );
            }
            indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect()
        }
        Mode::TriangleStrip => (0..n.saturating_sub(2))
            .map(|i| {
                // glTF 2.0 §3.7.2.1: p_i, p_{i+1+i%2}, p_{i+2−i%2}.
                let o = i % 2;
                [indices[i], indices[i + 1 + o], indices[i + 2 - o]]
            })
            .collect(),
        _ => (0..n.saturating_sub(2))
            .map(|i| [indices[i + 1], indices[i + 2], indices[0]])
            .collect(),
    };
    check_counts(limits, &at(), base + nv, (soup.triangles.len() + tris.len()) as u64)?;
    soup.reserve_mesh(&at(), 0, tris.len() as u64)?;
    soup.budget.release(4 * indices.len() as u64 + 12 * tri_count as u64);
    let flip = det3(world) < 0.0;
    for t in tris {
        let t = t.map(|i| (base + i as u64) as u32);
        soup.triangles.push(if flip { [t[0], t[2], t[1]] } else { t });
    }
    Ok(())
}

/// The chunks of a GLB container.
struct GlbChunks<'a> {
    json: &'a [u8],
    bin: Option<&'a [u8]>,
    /// Byte offset of the JSON chunk's data.
    json_at: u64,
}

/// Parses the GLB container (glTF 2.0 §4.4): returns the JSON chunk, the BIN
/// chunk if present, and the JSON chunk's byte offset.
fn parse_glb(bytes: &[u8]) -> Result<GlbChunks<'_>> {
    const SEC: Option<&str> = Some("glTF 2.0 §4.4");
    let u32_at = |o: usize| -> Option<u32> {
        let b = bytes.get(o..o + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let file_len = bytes.len() as u64;
    let (Some(version), Some(length)) = (u32_at(4), u32_at(8)) else {
        return Err(Error::format(
            Position::byte(file_len),
            SEC,
            "GLB file shorter than its 12-byte header",
        ));
    };
    if version != 2 {
        return Err(Error::unsupported(
            Position::byte(4),
            format!("GLB version {version} (only 2 is read)"),
        ));
    }
    let mut json = None;
    let mut bin = None;
    let mut off = 12u64;
    let mut index = 0;
    while off < file_len {
        let (Some(clen), Some(ctype)) = (u32_at(off as usize), u32_at(off as usize + 4)) else {
            return Err(Error::format(
                Position::byte(off),
                SEC,
                format!("chunk {index} header is cut off by the end of the file"),
            ));
        };
        let data = off + 8;
        let end = data + clen as u64;
        if end > file_len {
            return Err(Error::format(
                Position::byte(off),
                SEC,
                format!(
                    "chunk {index} declares {clen} bytes at byte {data}, but the file ends {} bytes short",
                    end - file_len
                ),
            ));
        }
        let slice = &bytes[data as usize..end as usize];
        match (index, ctype) {
            (0, CHUNK_JSON) => json = Some((slice, data)),
            (0, _) => {
                return Err(Error::format(
                    Position::byte(off + 4),
                    SEC,
                    format!("the first chunk must be JSON (type 0x{CHUNK_JSON:08x}), found 0x{ctype:08x}"),
                ))
            }
            (1, CHUNK_BIN) => bin = Some(slice),
            _ => {} // Unknown chunks are skipped (§4.4.3.1).
        }
        off = end;
        index += 1;
    }
    if length as u64 != file_len {
        return Err(Error::format(
            Position::byte(8),
            SEC,
            format!("GLB header length is {length} bytes, but the file has {file_len}"),
        ));
    }
    let Some((json, at)) = json else {
        return Err(Error::format(Position::byte(12), SEC, "GLB has no JSON chunk"));
    };
    Ok(GlbChunks { json, bin, json_at: at })
}

/// Refuses a primitive whose `POSITION` names no accessor. gltf-json 1.4
/// indexes `accessors` with it before its own index check (a panic; found by
/// fuzzing, `corpus/regression/gltf-position-index-out-of-range.gltf`), so
/// this runs before [`gltf::Document::from_json`].
fn check_position_indices(root: &gltf::json::Root, json_at: u64) -> Result<()> {
    use gltf::json::validation::Checked;
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let position = primitive
                .attributes
                .get(&Checked::Valid(gltf::json::mesh::Semantic::Positions));
            if let Some(index) = position.filter(|i| i.value() >= root.accessors.len()) {
                let path = format!("meshes[{m}].primitives[{p}].attributes.POSITION");
                let mut at = Position::json(path.clone());
                if json_at > 0 {
                    at.byte = Some(json_at);
                }
                return Err(Error::format(
                    at,
                    Some("glTF 2.0 §5.24"),
                    format!(
                        "{path}: accessor {} does not exist (the file has {})",
                        index.value(),
                        root.accessors.len()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Where a document's buffers come from.
struct BufferSource<'a> {
    /// The GLB `BIN` chunk.
    bin: Option<&'a [u8]>,
    /// True for a GLB container (only its buffer 0 may be the `BIN` chunk).
    glb: bool,
    /// The folder external URIs resolve in (the file's); `None`: none allowed.
    base_dir: Option<&'a Path>,
    /// The folder every resource must stay inside.
    root: Option<&'a Path>,
    /// [`MeshReadOptions::allow_outside_resources`].
    allow_outside: bool,
}

fn load_buffers(
    doc: &gltf::Document,
    source: &BufferSource,
    budget: &mut Budget,
    resources: &mut Vec<std::path::PathBuf>,
) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for buf in doc.buffers() {
        let i = buf.index();
        let at = || json_record(format!("buffers[{i}]"), i);
        let at_uri = || json_record(format!("buffers[{i}].uri"), i);
        let need = buf.length() as u64;
        // byteLength is what the buffer will hold: reserved before it is read.
        budget.reserve(at(), "read memory (glTF buffers)", need, 1)?;
        let data: Vec<u8> = match buf.source() {
            // glTF 2.0 §4.4.3.3 (binary buffer): only the first buffer of a GLB
            // may leave `uri` undefined to mean the BIN chunk.
            gltf::buffer::Source::Bin if !source.glb || i != 0 => {
                return Err(Error::format(
                    at(),
                    Some("glTF 2.0 §4.4.3.3"),
                    format!("buffers[{i}] has no uri; only buffers[0] of a GLB file may refer to its BIN chunk"),
                ))
            }
            gltf::buffer::Source::Bin => match source.bin {
                Some(b) => b.get(..need as usize).unwrap_or(b).to_vec(),
                None => {
                    return Err(Error::format(
                        at(),
                        Some("glTF 2.0 §4.4.3.3"),
                        format!("buffers[{i}] refers to the GLB BIN chunk, which is missing"),
                    ))
                }
            },
            gltf::buffer::Source::Uri(uri) => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let Some((_, payload)) = rest.split_once(";base64,") else {
                        return Err(Error::unsupported(
                            at_uri(),
                            format!("buffers[{i}].uri: data URI is not base64"),
                        ));
                    };
                    decode_base64(payload).map_err(|why| {
                        Error::format(
                            at_uri(),
                            Some("glTF 2.0 §3.6.1"),
                            format!("buffers[{i}].uri: invalid base64 data URI: {why}"),
                        )
                    })?
                } else {
                    let path = resolve_resource(uri, &format!("buffers[{i}].uri"), i, source)?;
                    let data = crate::io::read::read_path(&path, need, source.allow_outside, true).map_err(|e| {
                        Error::format(
                            at_uri(),
                            Some("glTF 2.0 §3.6.1"),
                            format!("buffers[{i}].uri (`{uri}`): {e}"),
                        )
                    })?;
                    resources.push(path);
                    data
                }
            }
        };
        if (data.len() as u64) < need {
            return Err(Error::format(
                at(),
                Some("glTF 2.0 §3.6.1"),
                format!(
                    "buffers[{i}] has byteLength {need} but only {} bytes of data",
                    data.len()
                ),
            ));
        }
        out.push(data);
    }
    Ok(out)
}

/// The file an external URI names, confined to the resource root: no
/// remote scheme, no absolute path, nothing (after percent-decoding, `..`
/// and symbolic links) outside the root, and only regular files, unless
/// `allow_outside`. `json_path` names the URI in errors.
fn resolve_resource(uri: &str, json_path: &str, index: usize, source: &BufferSource) -> Result<std::path::PathBuf> {
    let at = || json_record(json_path.to_string(), index);
    let refuse = |why: String| {
        Error::unsupported(
            at(),
            format!(
                "{json_path} `{uri}`: {why} (prim reads resources only inside the model's folder or the \
                 resource root; --allow-outside-resources / MeshReadOptions::allow_outside_resources lifts this)"
            ),
        )
    };
    let Some(dir) = source.base_dir else {
        return Err(Error::unsupported(
            at(),
            format!("{json_path}: external URI `{uri}` but no base directory"),
        ));
    };
    let rel = percent_decode(uri);
    if rel.contains("://") || rel.contains('\0') {
        return Err(Error::unsupported(
            at(),
            format!("{json_path}: remote or invalid URI `{uri}`"),
        ));
    }
    if source.allow_outside {
        return Ok(dir.join(rel));
    }
    crate::io::read::confine(dir, source.root.unwrap_or(dir), &rel).map_err(|why| match why {
        Refusal::Io(p, e) => Error::format(
            at(),
            Some("glTF 2.0 §3.6.1"),
            format!("{json_path} (`{uri}`): {}: {e}", p.display()),
        ),
        why => refuse(why.to_string()),
    })
}

/// A position at a JSON path that is also element `index` of its array.
fn json_record(path: String, index: usize) -> Position {
    Position {
        record: Some(index as u64),
        ..Position::json(path)
    }
}

/// `a + b`, or a format error naming what overflowed.
fn add(a: u64, b: u64, what: &str) -> std::result::Result<u64, String> {
    a.checked_add(b).ok_or_else(|| format!("{what} overflows 64 bits"))
}

/// `a × b`, or a format error naming what overflowed.
fn mul_u64(a: u64, b: u64, what: &str) -> std::result::Result<u64, String> {
    a.checked_mul(b).ok_or_else(|| format!("{what} overflows 64 bits"))
}

/// One accessor's components as f64, `count × dimensions` values, after
/// checking every byte it reads lies inside its view and buffer (all offset
/// arithmetic checked). The values are reserved in `budget`; the caller
/// releases `8 × len` bytes when it drops them.
fn read_accessor(acc: &gltf::Accessor, buffers: &[Vec<u8>], budget: &mut Budget) -> Result<Vec<f64>> {
    let i = acc.index();
    let at = || json_record(format!("accessors[{i}]"), i);
    let bad = |what: String| Error::format(at(), Some("glTF 2.0 §3.6.2"), format!("accessors[{i}]: {what}"));
    let dims = acc.dimensions().multiplicity() as u64;
    let comp = acc.data_type().size() as u64;
    let count = acc.count() as u64;
    let elem = dims * comp;
    let values = mul_u64(count, dims, "count × components").map_err(bad)?;
    budget.reserve(at(), "read memory (glTF accessor values)", values, 8)?;
    let mut out = vec![0.0f64; values as usize];
    let offset = acc.offset() as u64;
    if let Some(view) = acc.view() {
        let stride = view.stride().map(|s| s as u64).unwrap_or(elem);
        if stride < elem {
            return Err(bad(format!(
                "byteStride {stride} is smaller than the element size {elem}"
            )));
        }
        let data = view_bytes(&view, buffers).map_err(bad)?;
        let span = if count == 0 {
            0
        } else {
            let last = mul_u64(stride, count - 1, "byteStride × (count − 1)").map_err(bad)?;
            add(
                add(offset, last, "byteOffset + extent").map_err(bad)?,
                elem,
                "accessor extent",
            )
            .map_err(bad)?
        };
        if span > data.len() as u64 {
            return Err(bad(format!(
                "{count} elements from byteOffset {offset} need {span} bytes of bufferViews[{}], which has {}",
                view.index(),
                data.len()
            )));
        }
        // Every index below is < span <= data.len(), so usize arithmetic is safe.
        let (offset, stride, dims, comp) = (offset as usize, stride as usize, dims as usize, comp as usize);
        for e in 0..count as usize {
            let start = offset + e * stride;
            for d in 0..dims {
                out[e * dims + d] = component(data, start + d * comp, acc);
            }
        }
    }
    if let Some(sparse) = acc.sparse() {
        let n = sparse.count() as u64;
        if n > count {
            return Err(bad(format!("sparse count {n} exceeds count {count}")));
        }
        let iv = sparse.indices();
        let it = match iv.index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let idata = view_bytes(&iv.view(), buffers).map_err(bad)?;
        let isz = it.size() as u64;
        let ioff = iv.offset() as u64;
        let iend = add(ioff, n * isz, "sparse indices byteOffset + length").map_err(bad)?;
        if iend > idata.len() as u64 {
            return Err(bad(format!("{n} sparse indices overrun their bufferView")));
        }
        let vv = sparse.values();
        let vdata = view_bytes(&vv.view(), buffers).map_err(bad)?;
        let voff = vv.offset() as u64;
        let vend = add(voff, n * elem, "sparse values byteOffset + length").map_err(bad)?;
        if vend > vdata.len() as u64 {
            return Err(bad(format!("{n} sparse values overrun their bufferView")));
        }
        let (ioff, voff, isz, elem) = (ioff as usize, voff as usize, isz as usize, elem as usize);
        let mut previous: Option<u64> = None;
        for k in 0..n as usize {
            let target = raw_uint(idata, ioff + k * isz, it);
            if target >= count {
                return Err(bad(format!("sparse index {k} is {target}, past count {count}")));
            }
            // glTF 2.0 §3.6.2.3: sparse indices strictly increase (no duplicates).
            if previous.is_some_and(|p| target <= p) {
                return Err(bad(format!(
                    "sparse index {k} is {target}, not greater than the one before ({}); indices must strictly increase",
                    previous.unwrap_or(0)
                )));
            }
            previous = Some(target);
            for d in 0..dims as usize {
                out[target as usize * dims as usize + d] = component(vdata, voff + k * elem + d * comp as usize, acc);
            }
        }
    }
    Ok(out)
}

fn view_bytes<'a>(view: &gltf::buffer::View, buffers: &'a [Vec<u8>]) -> std::result::Result<&'a [u8], String> {
    let b = buffers
        .get(view.buffer().index())
        .ok_or_else(|| format!("bufferViews[{}] names a missing buffer", view.index()))?;
    let (o, l) = (view.offset() as u64, view.length() as u64);
    let end = add(o, l, &format!("bufferViews[{}] byteOffset + byteLength", view.index()))?;
    if end > b.len() as u64 {
        return Err(format!(
            "bufferViews[{}] spans bytes {o}..{end} of buffers[{}], which has {}",
            view.index(),
            view.buffer().index(),
            b.len()
        ));
    }
    Ok(&b[o as usize..end as usize])
}

/// Reads one component at `at` (bounds already checked by the caller).
fn component(data: &[u8], at: usize, acc: &gltf::Accessor) -> f64 {
    let t = acc.data_type();
    let norm = acc.normalized();
    let b = &data[at..at + t.size()];
    match t {
        DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        DataType::I8 => {
            let v = b[0] as i8 as f64;
            if norm {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U8 => b[0] as f64 / if norm { 255.0 } else { 1.0 },
        DataType::I16 => {
            let v = i16::from_le_bytes([b[0], b[1]]) as f64;
            if norm {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as f64 / if norm { 65535.0 } else { 1.0 },
        DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
    }
}

fn raw_uint(data: &[u8], at: usize, t: DataType) -> u64 {
    let b = &data[at..at + t.size()];
    match t {
        DataType::U8 => b[0] as u64,
        DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as u64,
        _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64,
    }
}

/// Strict base64 (RFC 4648 §4, the standard alphabet): no whitespace, `=`
/// padding only at the end and only as much as the length needs, no
/// leftover bits set.
fn decode_base64(s: &str) -> std::result::Result<Vec<u8>, String> {
    let body = s.trim_end_matches('=');
    let pad = s.len() - body.len();
    if pad > 2 || (pad > 0 && !s.len().is_multiple_of(4)) {
        return Err(format!(
            "{pad} padding character(s) at the end of {} characters",
            s.len()
        ));
    }
    if body.len() % 4 == 1 {
        return Err(format!("{} characters cannot encode whole bytes", body.len()));
    }
    let mut out = Vec::with_capacity(body.len() / 4 * 3 + 2);
    let mut acc = 0u32;
    let mut bits = 0;
    for (k, c) in body.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' => return Err(format!("padding `=` at character {k}, before the end")),
            _ => return Err(format!("character {k} ({:?}) is not base64", c as char)),
        };
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    if acc != 0 {
        return Err("the last character has bits set past the data".into());
    }
    Ok(out)
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16);
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::MeshGroup;

    /// A GLB of one triangle mesh (`tris` triangles of 3 own vertices each,
    /// one primitive per entry of `prims`, each of that many triangles)
    /// and the given `nodes` JSON.
    fn glb(prims: &[usize], nodes: &str, scene: &str) -> Vec<u8> {
        let total: usize = prims.iter().sum();
        let mut bin = Vec::new();
        for t in 0..total {
            for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
                for c in p {
                    bin.extend_from_slice(&(c + t as f32).to_le_bytes());
                }
            }
        }
        let (mut accessors, mut views, mut primitives) = (Vec::new(), Vec::new(), Vec::new());
        let mut first = 0;
        for (i, &n) in prims.iter().enumerate() {
            views.push(format!(
                r#"{{"buffer":0,"byteOffset":{},"byteLength":{}}}"#,
                36 * first,
                36 * n
            ));
            accessors.push(format!(
                r#"{{"bufferView":{i},"componentType":5126,"count":{},"type":"VEC3","min":[0,0,0],"max":[{m},{m},0]}}"#,
                3 * n,
                m = total
            ));
            primitives.push(format!(r#"{{"attributes":{{"POSITION":{i}}}}}"#));
            first += n;
        }
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":{scene}}}],"nodes":{nodes},
            "meshes":[{{"name":"thing","primitives":[{}]}}],"accessors":[{}],"bufferViews":[{}],
            "buffers":[{{"byteLength":{}}}]}}"#,
            primitives.join(","),
            accessors.join(","),
            views.join(","),
            bin.len()
        );
        let mut json = json.into_bytes();
        while json.len() % 4 != 0 {
            json.push(b' ');
        }
        let mut out = Vec::new();
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&((12 + 8 + json.len() + 8 + bin.len()) as u32).to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
        out.extend_from_slice(&json);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(&bin);
        out
    }

    fn group(name: Option<&str>, triangles: std::ops::Range<usize>) -> MeshGroup {
        MeshGroup {
            name: name.map(str::to_string),
            triangles,
        }
    }

    #[test]
    fn every_node_primitive_is_a_group_named_by_its_node() {
        // Two primitives (2 and 3 triangles), instanced by a named node and
        // by an unnamed child of another named node: four groups in scene
        // order, the unnamed one named by its mesh.
        let nodes = r#"[{"name":"left","mesh":0},{"name":"holder","children":[2]},
            {"mesh":0,"translation":[10,0,0]}]"#;
        let bytes = glb(&[2, 3], nodes, "[0,1]");
        let read = read_glb(&bytes, None, &MeshReadOptions::DEFAULT).unwrap();
        assert_eq!(read.mesh.triangle_count(), 10);
        assert_eq!(
            read.groups,
            vec![
                group(Some("left"), 0..2),
                group(Some("left"), 2..5),
                group(Some("thing"), 5..7),
                group(Some("thing"), 7..10),
            ]
        );
    }

    /// Nodes of a DAG of `levels` levels, each listing the next 16 times,
    /// the last holding the mesh: 16^levels instances.
    fn dag(levels: usize) -> String {
        let mut nodes: Vec<String> = (0..levels)
            .map(|l| format!(r#"{{"children":[{}]}}"#, vec![(l + 1).to_string(); 16].join(",")))
            .collect();
        nodes.push(r#"{"mesh":0}"#.to_string());
        format!("[{}]", nodes.join(","))
    }

    #[test]
    fn the_groups_of_a_hostile_scene_are_bounded() {
        // 16⁵ instances, each a group: refused before any is expanded.
        let e = read_glb(&glb(&[1], &dag(5), "[0]"), None, &MeshReadOptions::DEFAULT).unwrap_err();
        assert_eq!(e.kind_name(), "limits", "{e}");
        // 16³ are read, one group each (their records are budgeted like
        // the triangles: `read.rs`).
        let read = read_glb(&glb(&[1], &dag(3), "[0]"), None, &MeshReadOptions::DEFAULT).unwrap();
        assert_eq!(read.groups.len(), 4096);
        assert!(read.groups.iter().enumerate().all(|(i, g)| g.triangles == (i..i + 1)));
    }
}
