//! Mesh readers against the shared corpus (`corpus/meshes/MANIFEST.md`
//! gives each file's triangle count after node transforms) and against small
//! files written here for the features the corpus lacks.

mod common;

use std::path::Path;

use prim::io::{read_mesh, MeshReadOptions};

/// (path, triangles) for every model row of the MANIFEST's main table.
fn manifest(root: &Path) -> Vec<(String, usize)> {
    let text = std::fs::read_to_string(root.join("MANIFEST.md")).unwrap();
    let mut rows = Vec::new();
    for line in text.lines() {
        if line.starts_with("## broken") {
            break;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 7 && cells[1].starts_with('`') {
            if let Ok(n) = cells[6].parse::<usize>() {
                rows.push((cells[1].trim_matches('`').to_string(), n));
            }
        }
    }
    rows
}

#[test]
fn corpus_triangle_counts_match_manifest() {
    let root = common::corpus();
    let rows = manifest(&root);
    assert!(rows.len() >= 28, "only {} MANIFEST rows parsed", rows.len());
    let mut failures = Vec::new();
    for (path, expected) in &rows {
        match read_mesh(&root.join(path), &MeshReadOptions::DEFAULT) {
            Ok(r) if r.mesh.triangle_count() == *expected => {}
            Ok(r) => failures.push(format!(
                "{path}: {} triangles, MANIFEST says {expected}",
                r.mesh.triangle_count()
            )),
            Err(e) => failures.push(format!("{path}: {e:#}")),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------
// Features the corpus lacks, in small files written here.

use prim::io::{read_mesh_bytes, FileFormat};

fn b64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let v = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(v >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// The 80-byte buffer described in `gltf_json`.
fn gltf_buffer() -> Vec<u8> {
    let mut b = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]] {
        for c in p {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 3, 0, 1, 3, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b.extend_from_slice(&[2, 0, 0, 0]); // sparse index (u8) + padding
    for c in [0.0f32, 2.0, 0.0] {
        b.extend_from_slice(&c.to_le_bytes());
    }
    b
}

/// A glTF with a strip, a fan and a points primitive in mesh 0 (instanced by
/// a matrix node and its mirrored TRS child), and a non-indexed triangle over
/// a sparse accessor in mesh 1. `uri` is the buffer's URI (None: GLB BIN).
fn gltf_json(uri: Option<&str>) -> String {
    let buffer = match uri {
        Some(u) => format!(r#"{{"byteLength": 80, "uri": "{u}"}}"#),
        None => r#"{"byteLength": 80}"#.to_string(),
    };
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0, 2]}}],
  "nodes": [
    {{"matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 10,0,0,1], "mesh": 0, "children": [1]}},
    {{"translation": [0, 0, 5], "scale": [-1, 1, 1], "mesh": 0}},
    {{"mesh": 1}}
  ],
  "meshes": [
    {{"primitives": [
      {{"attributes": {{"POSITION": 0}}, "indices": 1, "mode": 5}},
      {{"attributes": {{"POSITION": 0}}, "indices": 2, "mode": 6}},
      {{"attributes": {{"POSITION": 0}}, "mode": 0}}
    ]}},
    {{"primitives": [{{"attributes": {{"POSITION": 3}}}}]}}
  ],
  "buffers": [{buffer}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 48, "byteLength": 16}},
    {{"buffer": 0, "byteOffset": 64, "byteLength": 1}},
    {{"buffer": 0, "byteOffset": 68, "byteLength": 12}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]}},
    {{"bufferView": 1, "byteOffset": 0, "componentType": 5123, "count": 4, "type": "SCALAR"}},
    {{"bufferView": 1, "byteOffset": 8, "componentType": 5123, "count": 4, "type": "SCALAR"}},
    {{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,2,0],
      "sparse": {{"count": 1, "indices": {{"bufferView": 2, "componentType": 5121}}, "values": {{"bufferView": 3}}}}}}
  ]
}}"#
    )
}

fn check_gltf_scene(r: &prim::io::MeshRead) {
    let m = &r.mesh;
    // 4 triangles (strip 2 + fan 2) per instance of mesh 0, twice, plus 1.
    assert_eq!(m.triangle_count(), 9);
    assert_eq!(r.warnings.len(), 2, "{:?}", r.warnings); // two POINTS primitives skipped
    let (lo, hi) = m.bounds().unwrap();
    assert_eq!(lo, [0.0, 0.0, 0.0]);
    assert_eq!(hi, [11.0, 2.0, 5.0]); // matrix x + 10; sparse vertex y = 2; child z + 5
                                      // Every triangle faces +z: the mirrored instance has its order reversed.
    for i in 0..m.triangle_count() {
        let [a, b, c] = m.corners(i);
        let nz = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        assert!(nz > 0.0, "triangle {i} faces −z");
    }
    // The mirrored child lies at x ∈ [9, 10], z = 5 (4 vertices for each of 2 primitives).
    let mirrored: Vec<_> = m.positions().iter().filter(|p| p[2] == 5.0).collect();
    assert!(mirrored.iter().all(|p| (9.0..=10.0).contains(&p[0])) && mirrored.len() == 8);
}

#[test]
fn gltf_data_uri_strips_fans_sparse_instancing_mirror() {
    let uri = format!("data:application/octet-stream;base64,{}", b64(&gltf_buffer()));
    let json = gltf_json(Some(&uri));
    let r = read_mesh_bytes(json.as_bytes(), FileFormat::Gltf, None, &MeshReadOptions::DEFAULT).unwrap();
    check_gltf_scene(&r);
}

#[test]
fn gltf_external_bin_with_percent_encoded_name() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("my buf.bin"), gltf_buffer()).unwrap();
    let path = dir.path().join("scene.gltf");
    std::fs::write(&path, gltf_json(Some("my%20buf.bin"))).unwrap();
    check_gltf_scene(&read_mesh(&path, &MeshReadOptions::DEFAULT).unwrap());
    // A buffer shorter than its byteLength is an error naming the buffer.
    std::fs::write(dir.path().join("my buf.bin"), &gltf_buffer()[..70]).unwrap();
    let e = read_mesh(&path, &MeshReadOptions::DEFAULT).unwrap_err();
    assert!(e.to_string().contains("buffers[0]"), "{e}");
}

fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(bin);
    out
}

#[test]
fn glb_bin_chunk_and_container_errors() {
    let bytes = glb(&gltf_json(None), &gltf_buffer());
    let r = read_mesh_bytes(&bytes, FileFormat::Glb, None, &MeshReadOptions::DEFAULT).unwrap();
    check_gltf_scene(&r);
    assert_eq!(r.format, FileFormat::Glb);
    // Version 1 is unsupported, at byte 4.
    let mut v1 = bytes.clone();
    v1[4] = 1;
    let e = read_mesh_bytes(&v1, FileFormat::Glb, None, &MeshReadOptions::DEFAULT).unwrap_err();
    assert_eq!((e.kind_name(), e.position().unwrap().byte), ("unsupported", Some(4)));
    // Every truncation is a clean error.
    for cut in 0..bytes.len() {
        assert!(read_mesh_bytes(&bytes[..cut], FileFormat::Glb, None, &MeshReadOptions::DEFAULT).is_err());
    }
}

#[test]
fn gltf_cyclic_nodes_are_an_error() {
    let uri = format!("data:application/octet-stream;base64,{}", b64(&gltf_buffer()));
    let json = gltf_json(Some(&uri)).replace(r#""mesh": 0}"#, r#""mesh": 0, "children": [0]}"#);
    let e = read_mesh_bytes(json.as_bytes(), FileFormat::Gltf, None, &MeshReadOptions::DEFAULT).unwrap_err();
    assert!(e.to_string().contains("cyclic"), "{e}");
}

#[test]
fn gltf_compressed_geometry_is_unsupported() {
    let uri = format!("data:application/octet-stream;base64,{}", b64(&gltf_buffer()));
    let json = gltf_json(Some(&uri)).replacen(
        r#""asset""#,
        r#""extensionsUsed": ["KHR_draco_mesh_compression"],
  "extensionsRequired": ["KHR_draco_mesh_compression"],
  "asset""#,
        1,
    );
    let e = read_mesh_bytes(json.as_bytes(), FileFormat::Gltf, None, &MeshReadOptions::DEFAULT).unwrap_err();
    assert!(e.to_string().contains("KHR_draco_mesh_compression"), "{e}");
}

#[test]
fn gltf_limits_refuse_before_allocation() {
    let uri = format!("data:application/octet-stream;base64,{}", b64(&gltf_buffer()));
    let json = gltf_json(Some(&uri));
    let tight = MeshReadOptions::DEFAULT.with_limits(prim::Limits::DEFAULT.with_max_triangles(5));
    let e = read_mesh_bytes(json.as_bytes(), FileFormat::Gltf, None, &tight).unwrap_err();
    assert_eq!(e.kind_name(), "limits");
}

#[test]
fn obj_objects_groups_polygons_negative_indices() {
    let text = "# two objects\no first\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0.5 1.5 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
                f 1/1/1 2/1/1 3/1/1 4/1/1 5/1/1\ng second\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf -3 -2 -1\nl 1 2\nf 1 2\n";
    let r = read_mesh_bytes(text.as_bytes(), FileFormat::Obj, None, &MeshReadOptions::DEFAULT).unwrap();
    // Pentagon → 3 triangles, plus one triangle by relative indices.
    assert_eq!(r.mesh.triangle_count(), 4);
    let (lo, hi) = r.mesh.bounds().unwrap();
    assert_eq!((lo, hi), ([0.0, 0.0, 0.0], [1.0, 1.5, 1.0]));
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings); // `f 1 2` skipped
    assert_eq!(r.warnings[0].position.line, Some(17));
    // A bad texture index is caught with its line, too.
    let bad = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n";
    let e = read_mesh_bytes(bad.as_bytes(), FileFormat::Obj, None, &MeshReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.position().unwrap().line, Some(5));
    let e = read_mesh_bytes(b"v 0 0\n", FileFormat::Obj, None, &MeshReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.position().unwrap().line, Some(1));
    // What tobj would refuse without a line is refused here with one.
    for (text, line) in [
        ("v 0 0 0\nv 1 0 0 1 2\nv 0 1 0\nf 1 2 3\n", 2),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0 0\nf 1 2 3\n", 3),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0\nf 1 2 3\n", 4),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0 0.5 0.5 0.5\nf 1 2 3\n", 3),
    ] {
        let e = read_mesh_bytes(text.as_bytes(), FileFormat::Obj, None, &MeshReadOptions::DEFAULT).unwrap_err();
        assert_eq!(e.position().unwrap().line, Some(line), "{text:?}: {e}");
    }
    // A homogeneous w divides x, y, z.
    let text = "v 0 0 0 2\nv 4 0 0 2\nv 0 1 0 1\nf 1 2 3\n";
    let r = read_mesh_bytes(text.as_bytes(), FileFormat::Obj, None, &MeshReadOptions::DEFAULT).unwrap();
    assert_eq!(r.mesh.bounds().unwrap().1, [2.0, 1.0, 0.0]);
}

fn binary_stl(header: &[u8], tris: &[[[f32; 3]; 3]], extra: usize) -> Vec<u8> {
    let mut b = header.to_vec();
    b.resize(80, b' ');
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend_from_slice(&[0u8; 12]);
        for v in t {
            for c in v {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b.extend(std::iter::repeat_n(0u8, extra));
    b
}

#[test]
fn stl_binary_with_solid_header_and_trailing_byte() {
    let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    // "solid" header, facet and endsolid words in it: still binary by the size rule.
    let bytes = binary_stl(b"solid facet endsolid", &[tri, tri], 0);
    let r = read_mesh_bytes(&bytes, FileFormat::Stl, None, &MeshReadOptions::DEFAULT).unwrap();
    assert_eq!(r.mesh.triangle_count(), 2);
    assert!(r.warnings.is_empty());
    let bytes = binary_stl(b"solid x", &[tri], 1);
    let r = read_mesh_bytes(&bytes, FileFormat::Stl, None, &MeshReadOptions::DEFAULT).unwrap();
    assert_eq!((r.mesh.triangle_count(), r.warnings.len()), (1, 1));
    assert_eq!(r.warnings[0].position.byte, Some(134));
}

#[test]
fn stl_ascii_bare_solid_several_solids_and_errors() {
    let facet = "facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\n";
    let text = format!("solid\n{facet}{facet}endsolid\nsolid second\n{facet}endsolid second\n");
    let r = read_mesh_bytes(text.as_bytes(), FileFormat::Stl, None, &MeshReadOptions::DEFAULT).unwrap();
    assert_eq!(r.mesh.triangle_count(), 3);
    let bad = text.replacen("vertex 1 0 0", "vertex 1 x 0", 1);
    let e = read_mesh_bytes(bad.as_bytes(), FileFormat::Stl, None, &MeshReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.position().unwrap().line, Some(5));
    let nan = text.replacen("vertex 1 0 0", "vertex 1 nan 0", 1);
    let e = read_mesh_bytes(nan.as_bytes(), FileFormat::Stl, None, &MeshReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.position().unwrap().line, Some(5));
}

#[test]
fn degenerate_triangles_kept_or_dropped() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n";
    let keep = read_mesh_bytes(text.as_bytes(), FileFormat::Obj, None, &MeshReadOptions::DEFAULT).unwrap();
    assert_eq!((keep.mesh.triangle_count(), keep.warnings.len()), (3, 1));
    let opts = MeshReadOptions::DEFAULT.with_drop_degenerate(true);
    let drop = read_mesh_bytes(text.as_bytes(), FileFormat::Obj, None, &opts).unwrap();
    assert_eq!((drop.mesh.triangle_count(), drop.warnings.len()), (1, 1));
}

/// Every corpus file, cut at 40 places, gives a clean result and never
/// panics; binary STL and GLB cuts are always errors (their headers state
/// the length).
#[test]
fn corpus_truncations_are_clean() {
    let root = common::corpus();
    for (path, _) in manifest(&root) {
        let full = root.join(&path);
        let bytes = std::fs::read(&full).unwrap();
        if bytes.len() > 600_000 {
            continue; // the large ones add time, not coverage
        }
        let format = FileFormat::from_path(&full).unwrap();
        let binary = format == FileFormat::Glb || (format == FileFormat::Stl && path.contains("binary"));
        for k in 0..40 {
            let cut = bytes.len() * k / 40;
            let r = read_mesh_bytes(&bytes[..cut], format, full.parent(), &MeshReadOptions::DEFAULT);
            if binary {
                assert!(r.is_err(), "{path} cut at {cut} of {} bytes was accepted", bytes.len());
            }
        }
    }
}

mod obj_fuzz {
    use super::*;
    use proptest::prelude::*;

    /// Mostly well-formed lines, with a few bad ones mixed in, so that both
    /// outcomes occur (about 15 % of the cases load).
    fn line() -> impl Strategy<Value = String> {
        let good = prop_oneof![Just("0"), Just("1.5"), Just("-2"), Just("3e-1")].prop_map(String::from);
        let any = prop_oneof![4 => good.clone(), 1 => Just("x".to_string()), 1 => Just("nan".to_string())];
        let idx = prop_oneof![
            40 => (1i32..6).prop_map(|i| i.to_string()),
            10 => (-8i32..0).prop_map(|i| i.to_string()),
            1 => Just("0".to_string()),
            1 => Just("99".to_string()),
            1 => Just("1/1".to_string()),
            1 => Just("2//1".to_string()),
            1 => Just("1/2/3".to_string())
        ];
        prop_oneof![
            12 => prop::collection::vec(good.clone(), 3..4).prop_map(|v| format!("v {}", v.join(" "))),
            2 => prop::collection::vec(good.clone(), 2..3).prop_map(|v| format!("vt {}", v.join(" "))),
            2 => prop::collection::vec(good.clone(), 3..4).prop_map(|v| format!("vn {}", v.join(" "))),
            1 => prop::collection::vec(any.clone(), 0..8).prop_map(|v| format!("v {}", v.join(" "))),
            1 => prop::collection::vec(any.clone(), 0..4).prop_map(|v| format!("vt {}", v.join(" "))),
            1 => prop::collection::vec(any, 0..4).prop_map(|v| format!("vn {}", v.join(" "))),
            10 => prop::collection::vec(idx, 2..6).prop_map(|v| format!("f {}", v.join(" "))),
            1 => Just("o thing".to_string()),
            1 => Just("g".to_string()),
            1 => Just("l 1 2".to_string()),
            1 => Just("# comment".to_string()),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        /// Whatever the lines, the reader either loads or says which line is
        /// wrong; it never falls back to a position-less tobj error.
        #[test]
        fn obj_errors_always_have_a_position(lines in prop::collection::vec(line(), 0..14)) {
            // Six good vertices first, so most faces can be valid.
            let text = format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 0\nv 1 0 1\n{}", lines.join("\n"));
            match read_mesh_bytes(text.as_bytes(), FileFormat::Obj, None, &MeshReadOptions::DEFAULT) {
                Ok(r) => prop_assert!(r.mesh.triangle_count() > 0),
                Err(e) => {
                    let p = e.position().cloned().unwrap_or_default();
                    prop_assert!(
                        p.line.is_some() || p.byte.is_some() || p.record.is_some(),
                        "{text:?}: {e}"
                    );
                    prop_assert_eq!(e.kind_name(), "format");
                }
            }
        }
    }
}
