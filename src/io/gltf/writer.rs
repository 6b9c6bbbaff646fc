//! glTF 2.0 / GLB writer: a [`MeshSink`] that fills the binary buffer
//! directly and builds the JSON document with `gltf-json`.

use crate::error::{Error, Position, Result};
use crate::limits::Limits;
use crate::model::PrimType;
use crate::tess::MeshSink;
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use std::collections::BTreeMap;
use std::io::Write;

/// The base colour (linear RGBA) of each type's material, so a viewer shows
/// the types at a glance:
///
/// | code | type | colour |
/// |---|---|---|
/// | 0 | superquadric | grey `(0.60, 0.60, 0.60)` |
/// | 1 | cuboid | red `(0.80, 0.22, 0.18)` |
/// | 2 | superelliptic cylinder | orange `(0.92, 0.52, 0.12)` |
/// | 3 | star prism | yellow `(0.90, 0.80, 0.15)` |
/// | 4 | rectangular dome | green `(0.30, 0.68, 0.25)` |
/// | 5 | superellipsoid | blue `(0.20, 0.45, 0.85)` |
/// | 6 | round star | violet `(0.55, 0.35, 0.85)` |
/// | 7 | pinched rectangle | magenta `(0.85, 0.30, 0.60)` |
/// | 8 | pinched ellipse | teal `(0.15, 0.65, 0.65)` |
/// | 9 | star | brown `(0.55, 0.35, 0.20)` |
pub fn base_color(kind: PrimType) -> [f32; 4] {
    let rgb = match kind {
        PrimType::Superquadric => [0.60, 0.60, 0.60],
        PrimType::Cuboid => [0.80, 0.22, 0.18],
        PrimType::SuperellipticCylinder => [0.92, 0.52, 0.12],
        PrimType::StarPrism => [0.90, 0.80, 0.15],
        PrimType::RectangularDome => [0.30, 0.68, 0.25],
        PrimType::Superellipsoid => [0.20, 0.45, 0.85],
        PrimType::RoundStar => [0.55, 0.35, 0.85],
        PrimType::PinchedRectangle => [0.85, 0.30, 0.60],
        PrimType::PinchedEllipse => [0.15, 0.65, 0.65],
        PrimType::Star => [0.55, 0.35, 0.20],
    };
    [rgb[0], rgb[1], rgb[2], 1.0]
}

/// Bytes per vertex: position and normal, 3 × f32 each, interleaved.
const STRIDE: usize = 24;

/// One finished primitive's slice of the buffer.
#[derive(Debug)]
struct Entry {
    name: String,
    kind: PrimType,
    first_vertex: usize,
    vertex_count: usize,
    first_index: usize,
    index_count: usize,
    min: [f32; 3],
    max: [f32; 3],
}

/// Collects tessellated primitives into a glTF 2.0 binary buffer and writes
/// `.glb` ([`GltfWriter::finish_glb`]) or `.gltf` + `.bin`
/// ([`GltfWriter::finish_gltf`]).
///
/// Layout: one buffer with two views, the interleaved vertices (POSITION,
/// NORMAL; stride 24, 4-byte aligned) and the u32 indices. Each primitive is
/// one mesh primitive with its own accessors (POSITION with min/max), and
/// the material of its type ([`base_color`]). By default each primitive is
/// its own node and mesh named like `"0:cuboid"`; with
/// [`GltfWriter::merged`] there is one node and one mesh `"prim"` holding all
/// of them. The buffers are the output itself: nothing is copied into an
/// intermediate mesh.
#[derive(Debug, Default)]
pub struct GltfWriter {
    merge: bool,
    vertices: Vec<u8>,
    indices: Vec<u8>,
    entries: Vec<Entry>,
    open: Option<Entry>,
}

impl GltfWriter {
    /// A writer with one node per primitive.
    pub fn new() -> Self {
        Self::default()
    }
    /// A writer with one node and one mesh for all primitives.
    pub fn merged() -> Self {
        GltfWriter {
            merge: true,
            ..Self::default()
        }
    }

    /// The JSON document for the collected primitives; `uri` names the
    /// external buffer (`.gltf`) or is `None` for the GLB's BIN chunk.
    fn document(&self, uri: Option<String>) -> Result<Vec<u8>> {
        let mut root = json::Root {
            asset: json::Asset {
                version: "2.0".into(),
                generator: Some(format!("prim {}", env!("CARGO_PKG_VERSION"))),
                ..Default::default()
            },
            ..Default::default()
        };
        let total = self.vertices.len() + self.indices.len();
        let mut materials: BTreeMap<PrimType, json::Index<json::Material>> = BTreeMap::new();
        let mut mesh_primitives = Vec::new();
        if total > 0 {
            let buffer = root.push(json::Buffer {
                byte_length: USize64::from(total),
                name: None,
                uri,
                extensions: None,
                extras: Default::default(),
            });
            let vertex_view = root.push(json::buffer::View {
                buffer,
                byte_length: USize64::from(self.vertices.len()),
                byte_offset: None,
                byte_stride: Some(json::buffer::Stride(STRIDE)),
                name: None,
                target: Some(Valid(json::buffer::Target::ArrayBuffer)),
                extensions: None,
                extras: Default::default(),
            });
            let index_view = root.push(json::buffer::View {
                buffer,
                byte_length: USize64::from(self.indices.len()),
                byte_offset: Some(USize64::from(self.vertices.len())),
                byte_stride: None,
                name: None,
                target: Some(Valid(json::buffer::Target::ElementArrayBuffer)),
                extensions: None,
                extras: Default::default(),
            });
            for e in &self.entries {
                let material = *materials.entry(e.kind).or_insert_with(|| {
                    root.push(json::Material {
                        name: Some(e.kind.name().to_string()),
                        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                            base_color_factor: json::material::PbrBaseColorFactor(base_color(e.kind)),
                            metallic_factor: json::material::StrengthFactor(0.0),
                            roughness_factor: json::material::StrengthFactor(0.7),
                            ..Default::default()
                        },
                        ..Default::default()
                    })
                });
                let accessor = |offset: usize, count: usize, ty, component, min_max: Option<([f32; 3], [f32; 3])>| {
                    json::Accessor {
                        buffer_view: Some(if ty == json::accessor::Type::Scalar {
                            index_view
                        } else {
                            vertex_view
                        }),
                        byte_offset: Some(USize64::from(offset)),
                        count: USize64::from(count),
                        component_type: Valid(json::accessor::GenericComponentType(component)),
                        extensions: None,
                        extras: Default::default(),
                        type_: Valid(ty),
                        min: min_max.map(|m| json::Value::from(m.0.to_vec())),
                        max: min_max.map(|m| json::Value::from(m.1.to_vec())),
                        name: None,
                        normalized: false,
                        sparse: None,
                    }
                };
                use json::accessor::{ComponentType, Type};
                let base = e.first_vertex * STRIDE;
                let position = root.push(accessor(
                    base,
                    e.vertex_count,
                    Type::Vec3,
                    ComponentType::F32,
                    Some((e.min, e.max)),
                ));
                let normal = root.push(accessor(
                    base + 12,
                    e.vertex_count,
                    Type::Vec3,
                    ComponentType::F32,
                    None,
                ));
                let indices = root.push(accessor(
                    e.first_index * 4,
                    e.index_count,
                    Type::Scalar,
                    ComponentType::U32,
                    None,
                ));
                let mut attributes = BTreeMap::new();
                attributes.insert(Valid(json::mesh::Semantic::Positions), position);
                attributes.insert(Valid(json::mesh::Semantic::Normals), normal);
                mesh_primitives.push(json::mesh::Primitive {
                    attributes,
                    extensions: None,
                    extras: Default::default(),
                    indices: Some(indices),
                    material: Some(material),
                    mode: Valid(json::mesh::Mode::Triangles),
                    targets: None,
                });
            }
        }
        let mut nodes = Vec::new();
        let names: Vec<&str> = self.entries.iter().map(|e| e.name.as_str()).collect();
        let groups: Vec<(String, Vec<json::mesh::Primitive>)> = if self.merge {
            if mesh_primitives.is_empty() {
                Vec::new()
            } else {
                vec![("prim".to_string(), mesh_primitives)]
            }
        } else {
            names
                .iter()
                .zip(mesh_primitives)
                .map(|(n, p)| (n.to_string(), vec![p]))
                .collect()
        };
        for (name, primitives) in groups {
            let mesh = root.push(json::Mesh {
                extensions: None,
                extras: Default::default(),
                name: Some(name.clone()),
                primitives,
                weights: None,
            });
            nodes.push(root.push(json::Node {
                mesh: Some(mesh),
                name: Some(name),
                ..Default::default()
            }));
        }
        // An empty model has no scene at all: a scene's `nodes` may not be
        // an empty array.
        if !nodes.is_empty() {
            let scene = root.push(json::Scene {
                extensions: None,
                extras: Default::default(),
                name: None,
                nodes,
            });
            root.scene = Some(scene);
        }
        root.to_vec()
            .map_err(|e| Error::internal(format!("glTF JSON serialisation failed: {e}")))
    }

    /// Writes a GLB (JSON chunk padded with spaces, BIN chunk with zeros, both
    /// to 4 bytes) with `gltf::binary::Glb`.
    pub fn finish_glb(mut self, out: &mut dyn Write) -> Result<()> {
        let doc = self.document(None)?;
        // glTF 2.0 §4.4.3: the header's length and each chunk's are u32; a
        // longer file would wrap them, so it is refused (chunks pad to 4).
        let pad4 = |n: usize| (n as u64).div_ceil(4) * 4;
        let bin_len = (self.vertices.len() + self.indices.len()) as u64;
        let total = 12 + 8 + pad4(doc.len()) + if bin_len > 0 { 8 + pad4(bin_len as usize) } else { 0 };
        Limits::check(
            Position::default(),
            "GLB length (32-bit header field)",
            total,
            u32::MAX as u64,
        )?;
        let mut bin = std::mem::take(&mut self.vertices);
        bin.append(&mut self.indices);
        let glb = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                // Recomputed by `to_writer`.
                length: 0,
            },
            json: std::borrow::Cow::Owned(doc),
            bin: if bin.is_empty() {
                None
            } else {
                Some(std::borrow::Cow::Owned(bin))
            },
        };
        glb.to_writer(&mut *out).map_err(|e| match e {
            gltf::Error::Io(e) => Error::io(None, e),
            e => Error::internal(format!("GLB write failed: {e}")),
        })?;
        out.flush()?;
        Ok(())
    }

    /// Writes a `.gltf` document to `json_out` referring to the buffer by
    /// `bin_uri` (a relative file name), and the buffer to `bin_out`.
    pub fn finish_gltf(self, json_out: &mut dyn Write, bin_out: &mut dyn Write, bin_uri: &str) -> Result<()> {
        let doc = self.document(Some(bin_uri.to_string()))?;
        json_out.write_all(&doc)?;
        json_out.flush()?;
        bin_out.write_all(&self.vertices)?;
        bin_out.write_all(&self.indices)?;
        bin_out.flush()?;
        Ok(())
    }
}

fn no_primitive() -> Error {
    Error::internal("glTF writer: vertex or triangle outside a primitive")
}

impl MeshSink for GltfWriter {
    fn begin_primitive(&mut self, name: &str, kind: PrimType) -> Result<()> {
        self.open = Some(Entry {
            name: name.to_string(),
            kind,
            first_vertex: self.vertices.len() / STRIDE,
            vertex_count: 0,
            first_index: self.indices.len() / 4,
            index_count: 0,
            min: [f32::INFINITY; 3],
            max: [f32::NEG_INFINITY; 3],
        });
        Ok(())
    }
    fn add_vertex(&mut self, p: [f32; 3], n: [f32; 3]) -> Result<u32> {
        let e = self.open.as_mut().ok_or_else(no_primitive)?;
        let id = crate::tess::vertex_id(e.vertex_count)?;
        for (k, &c) in p.iter().enumerate() {
            e.min[k] = e.min[k].min(c);
            e.max[k] = e.max[k].max(c);
        }
        for c in p.iter().chain(n.iter()) {
            self.vertices.extend_from_slice(&c.to_le_bytes());
        }
        e.vertex_count += 1;
        Ok(id)
    }
    fn add_triangle(&mut self, t: [u32; 3]) -> Result<()> {
        let e = self.open.as_mut().ok_or_else(no_primitive)?;
        for v in t {
            self.indices.extend_from_slice(&v.to_le_bytes());
        }
        e.index_count += 3;
        Ok(())
    }
    fn end_primitive(&mut self) -> Result<()> {
        let e = self.open.take().ok_or_else(no_primitive)?;
        // An empty primitive would make an accessor of count 0, which glTF forbids.
        if e.vertex_count > 0 && e.index_count > 0 {
            self.entries.push(e);
        }
        Ok(())
    }
    fn abort(&mut self) {
        if let Some(e) = self.open.take() {
            self.vertices.truncate(e.first_vertex * STRIDE);
            self.indices.truncate(e.first_index * 4);
        }
    }
}
