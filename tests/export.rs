//! Export to OBJ / STL / glTF / GLB, read back with independent readers
//! (`gltf`, `tobj`, `stl_io`), and the `prim export` / `prim2gltf` CLIs.

use prim::io::gltf::base_color;
use prim::io::{export_primitives, ExportOptions, ExportSummary};
use prim::model::{Model, PrimType, Primitive};
use prim::tess::TessOptions;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Some primitives of every type, deterministic (a small LCG), posed.
fn fixtures(per_type: usize, seed: u64) -> Vec<Primitive> {
    let mut state = seed;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut out = Vec::new();
    for kind in PrimType::ALL {
        for _ in 0..per_type {
            let pick = |class: Option<prim::model::ExponentClass>, t: f64| -> f32 {
                use prim::model::ExponentClass::*;
                (match class {
                    None => 0.05 + 3.9 * t,
                    Some(Low) => 0.01 + 0.48 * t,
                    Some(Mid) => 0.5 + 1.5 * t,
                    Some(High) => 2.01 + 3.9 * t,
                }) as f32
            };
            let (c1, c2) = match kind.classes() {
                Some((a, b)) => (Some(a), Some(b)),
                None => (None, None),
            };
            let e = [pick(c1, next()), pick(c2, next())];
            let size = [0.2 + next(), 0.2 + next(), 0.2 + next()].map(|v| v as f32);
            let t = [next(), next(), next()].map(|v| (4.0 * v - 2.0) as f32);
            let r = [next(), next(), next()].map(|v| (6.0 * v - 3.0) as f32);
            out.push(Primitive::new(kind, size, e, t, r).unwrap());
        }
    }
    out
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// Welds a triangle soup by exact position and returns its signed volume and
/// whether every edge has exactly one opposite (closed, consistently oriented).
fn welded_volume(triangles: &[[[f32; 3]; 3]]) -> (f64, bool) {
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let mut id = |p: [f32; 3]| {
        let n = ids.len() as u32;
        *ids.entry(p.map(|c| if c == 0.0 { 0 } else { c.to_bits() }))
            .or_insert(n)
    };
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    let mut vol = 0.0;
    for t in triangles {
        let v = t.map(&mut id);
        for e in [(v[0], v[1]), (v[1], v[2]), (v[2], v[0])] {
            *edges.entry(e).or_default() += 1;
        }
        let [a, b, c] = t.map(|p| p.map(|x| x as f64));
        vol += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))
            / 6.0;
    }
    let closed = edges
        .iter()
        .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1));
    (vol, closed)
}

fn check_piece(name: &str, triangles: &[[[f32; 3]; 3]], p: &Primitive) {
    let (vol, closed) = welded_volume(triangles);
    assert!(closed, "{name}: not a closed, consistently oriented surface");
    let exact = p.volume();
    assert!(
        (vol - exact).abs() < 0.01 * exact,
        "{name}: volume {vol} vs closed form {exact}"
    );
}

fn gltf_pieces(doc: &gltf::Document, buffers: &[gltf::buffer::Data]) -> Vec<(String, Vec<[[f32; 3]; 3]>)> {
    let mut out = Vec::new();
    for node in doc.nodes() {
        let mesh = node.mesh().unwrap();
        for prim in mesh.primitives() {
            let reader = prim.reader(|b| Some(&buffers[b.index()]));
            let pos: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
            let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
            for n in &normals {
                let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                assert!((l - 1.0).abs() < 1e-5, "normal {n:?} not unit");
            }
            let idx: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
            let tris = idx
                .chunks(3)
                .map(|c| [pos[c[0] as usize], pos[c[1] as usize], pos[c[2] as usize]]);
            // Accessor bounds are exact.
            let bb = prim.bounding_box();
            for k in 0..3 {
                assert_eq!(bb.min[k], pos.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min));
                assert_eq!(bb.max[k], pos.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max));
            }
            out.push((node.name().unwrap_or("").to_string(), tris.collect()));
        }
    }
    out
}

#[test]
fn glb_and_gltf_read_back() {
    let prims = fixtures(2, 1);
    let dir = tmp();
    for ext in ["glb", "gltf"] {
        let path = dir.path().join(format!("m.{ext}"));
        let s = export_primitives(&path, &prims, &ExportOptions::DEFAULT).unwrap();
        let (doc, buffers, _) = gltf::import(&path).unwrap();
        assert_eq!(doc.nodes().count(), prims.len());
        let pieces = gltf_pieces(&doc, &buffers);
        for (i, ((name, tris), p)) in pieces.iter().zip(&prims).enumerate() {
            assert_eq!(name, &format!("{i}:{}", p.kind().name()));
            assert_eq!(tris.len() as u64, s.per_primitive[i].triangles);
            check_piece(name, tris, p);
        }
        // One material per type used, with the documented colour.
        for node in doc.nodes() {
            let m = node.mesh().unwrap().primitives().next().unwrap().material();
            let kind = PrimType::from_name(m.name().unwrap()).unwrap();
            assert!(node.name().unwrap().ends_with(kind.name()));
            assert_eq!(m.pbr_metallic_roughness().base_color_factor(), base_color(kind));
        }
        assert_eq!(doc.materials().count(), PrimType::ALL.len());
        if ext == "gltf" {
            assert!(dir.path().join("m.bin").exists());
            assert_eq!(s.files.len(), 2);
        }
    }
}

#[test]
fn glb_merged_is_one_node() {
    let prims = fixtures(1, 2);
    let dir = tmp();
    let path = dir.path().join("m.glb");
    export_primitives(&path, &prims, &ExportOptions::DEFAULT.with_merge(true)).unwrap();
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    assert_eq!(doc.nodes().count(), 1);
    let pieces = gltf_pieces(&doc, &buffers);
    assert_eq!(pieces.len(), prims.len());
    for ((_, tris), p) in pieces.iter().zip(&prims) {
        check_piece("merged", tris, p);
    }
}

#[test]
fn glb_byte_layout() {
    let dir = tmp();
    let path = dir.path().join("c.glb");
    let cube = Primitive::new(PrimType::Cuboid, [1.0, 2.0, 3.0], [0.1, 0.1], [0.0; 3], [0.0; 3]).unwrap();
    export_primitives(&path, &[cube], &ExportOptions::DEFAULT).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
        bytes.len()
    );
    assert_eq!(bytes.len() % 4, 0);
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    assert_eq!(json_len % 4, 0);
    let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    assert_eq!(json["asset"]["version"], "2.0");
    assert_eq!(json["accessors"][0]["min"], serde_json::json!([-1.0, -2.0, -3.0]));
    assert_eq!(json["accessors"][0]["max"], serde_json::json!([1.0, 2.0, 3.0]));
    // 24 vertices × 24 bytes + 36 indices × 4 bytes.
    assert_eq!(json["buffers"][0]["byteLength"], 24 * 24 + 36 * 4);
    assert_eq!(json["nodes"][0]["name"], "0:cuboid");
}

#[test]
fn obj_read_back_with_tobj() {
    let prims = fixtures(2, 3);
    let dir = tmp();
    let path = dir.path().join("m.obj");
    let s = export_primitives(&path, &prims, &ExportOptions::DEFAULT).unwrap();
    let (models, _) = tobj::load_obj(
        &path,
        &tobj::LoadOptions {
            triangulate: false,
            single_index: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(models.len(), prims.len());
    for (i, (m, p)) in models.iter().zip(&prims).enumerate() {
        assert_eq!(m.name, format!("{i}:{}", p.kind().name()));
        let pos = &m.mesh.positions;
        let at = |v: u32| [pos[3 * v as usize], pos[3 * v as usize + 1], pos[3 * v as usize + 2]];
        let tris: Vec<[[f32; 3]; 3]> = m
            .mesh
            .indices
            .chunks(3)
            .map(|c| [at(c[0]), at(c[1]), at(c[2])])
            .collect();
        assert_eq!(tris.len() as u64, s.per_primitive[i].triangles);
        assert_eq!(m.mesh.normals.len(), pos.len(), "one normal per vertex");
        check_piece(&m.name, &tris, p);
    }
}

fn stl_pieces(path: &Path, summary: &ExportSummary) -> Vec<Vec<[[f32; 3]; 3]>> {
    let mut f = std::fs::File::open(path).unwrap();
    let mesh = stl_io::read_stl(&mut f).unwrap();
    assert_eq!(mesh.faces.len() as u64, summary.triangles);
    let all: Vec<[[f32; 3]; 3]> = mesh
        .faces
        .iter()
        .map(|f| f.vertices.map(|v| <[f32; 3]>::from(mesh.vertices[v])))
        .collect();
    let mut out = Vec::new();
    let mut start = 0;
    for p in &summary.per_primitive {
        out.push(all[start..start + p.triangles as usize].to_vec());
        start += p.triangles as usize;
    }
    out
}

#[test]
fn stl_binary_and_ascii_read_back_with_stl_io() {
    let prims = fixtures(2, 4);
    let dir = tmp();
    let bin = dir.path().join("b.stl");
    let asc = dir.path().join("a.stl");
    let sb = export_primitives(&bin, &prims, &ExportOptions::DEFAULT).unwrap();
    let sa = export_primitives(&asc, &prims, &ExportOptions::DEFAULT.with_ascii(true)).unwrap();
    let bytes = std::fs::read(&bin).unwrap();
    assert_eq!(bytes.len() as u64, 84 + 50 * sb.triangles);
    assert!(!bytes.starts_with(b"solid"));
    let text = std::fs::read_to_string(&asc).unwrap();
    assert!(text.starts_with("solid prim\n") && text.trim_end().ends_with("endsolid prim"));
    let (pb, pa) = (stl_pieces(&bin, &sb), stl_pieces(&asc, &sa));
    assert_eq!(pb, pa, "ASCII and binary STL hold the same triangles");
    for (i, (tris, p)) in pb.iter().zip(&prims).enumerate() {
        check_piece(&format!("stl {i}"), tris, p);
    }
}

#[test]
fn our_readers_read_our_exports() {
    let prims = fixtures(1, 5);
    let dir = tmp();
    for ext in ["obj", "stl", "gltf", "glb"] {
        let path = dir.path().join(format!("m.{ext}"));
        let s = export_primitives(&path, &prims, &ExportOptions::DEFAULT).unwrap();
        let read = prim::io::read_mesh(&path, &prim::io::MeshReadOptions::DEFAULT).unwrap();
        assert_eq!(read.mesh.triangle_count() as u64, s.triangles, "{ext}");
    }
}

#[test]
fn export_errors() {
    let prims = fixtures(1, 6);
    let dir = tmp();
    let e = export_primitives(&dir.path().join("m.xyz"), &prims, &ExportOptions::DEFAULT).unwrap_err();
    assert_eq!(e.kind_name(), "unsupported");
    let e = export_primitives(&dir.path().join("m.prim"), &prims, &ExportOptions::DEFAULT).unwrap_err();
    assert_eq!(e.kind_name(), "unsupported");
    let bad = ExportOptions::DEFAULT.with_tess(TessOptions::DEFAULT.with_segments(2));
    let e = export_primitives(&dir.path().join("m.glb"), &prims, &bad).unwrap_err();
    assert_eq!(e.kind_name(), "parameter");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "nothing left behind");
    // No primitives: a valid, empty file.
    let s = export_primitives(&dir.path().join("e.glb"), &[], &ExportOptions::DEFAULT).unwrap();
    assert_eq!(s.triangles, 0);
    gltf::Gltf::open(dir.path().join("e.glb")).unwrap();
}

fn corpus(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/valid").join(name)
}

#[test]
fn cli_export_and_prim2gltf() {
    let dir = tmp();
    let input = dir.path().join("all.prim");
    std::fs::copy(corpus("all-types.prim"), &input).unwrap();
    let prim = env!("CARGO_BIN_EXE_prim");
    for (out, extra) in [
        ("a.obj", vec![]),
        ("a.stl", vec!["--ascii"]),
        ("a.gltf", vec!["--merge"]),
        ("a.glb", vec!["--segments", "32"]),
    ] {
        let path = dir.path().join(out);
        let st = Command::new(prim)
            .args([
                "export",
                input.to_str().unwrap(),
                "-o",
                path.to_str().unwrap(),
                "--json",
            ])
            .args(&extra)
            .output()
            .unwrap();
        assert!(st.status.success(), "{out}: {}", String::from_utf8_lossy(&st.stderr));
        let summary: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
        assert_eq!(summary["primitives"], 10);
        assert!(path.exists());
    }
    // --segments and --tolerance exclude each other; a bad value or file is exit 2.
    for args in [
        vec!["--segments", "16", "--tolerance", "0.01"],
        vec!["--tolerance", "-1"],
    ] {
        let st = Command::new(prim)
            .args([
                "export",
                input.to_str().unwrap(),
                "-o",
                dir.path().join("x.glb").to_str().unwrap(),
            ])
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(st.status.code(), Some(2), "{args:?}");
    }
    let st = Command::new(prim)
        .args([
            "export",
            "/nonexistent.prim",
            "-o",
            dir.path().join("x.glb").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));

    // prim2gltf: default output next to the input.
    let p2g = env!("CARGO_BIN_EXE_prim2gltf");
    let st = Command::new(p2g).arg(&input).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let glb = dir.path().join("all.glb");
    let (doc, _, _) = gltf::import(&glb).unwrap();
    assert_eq!(doc.nodes().count(), 10);
    let out = dir.path().join("named.glb");
    let st = Command::new(p2g)
        .arg(&input)
        .arg(&out)
        .args(["--tolerance", "0.01"])
        .output()
        .unwrap();
    assert!(st.status.success() && out.exists());
    let json_input = dir.path().join("j.prim.json");
    std::fs::copy(corpus("all-types.prim.json"), &json_input).unwrap();
    assert!(Command::new(p2g).arg(&json_input).status().unwrap().success());
    assert!(dir.path().join("j.glb").exists());
}

/// Writes `.prim` fixtures for `tools/ci/20-export-check.sh`: several posed
/// primitives of every type. Run by that script with
/// `PRIM_EXPORT_CHECK_DIR` set; it fails without it.
#[test]
#[ignore]
fn export_check_fixtures() {
    let dir = PathBuf::from(std::env::var("PRIM_EXPORT_CHECK_DIR").expect("set PRIM_EXPORT_CHECK_DIR"));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, seed) in [11u64, 12, 13].iter().enumerate() {
        let model = Model::new(fixtures(3, *seed));
        prim::io::write_model(
            &dir.join(format!("fixture-{i}.prim")),
            &model,
            &prim::io::WriteOptions::DEFAULT,
        )
        .unwrap();
    }
    for kind in PrimType::ALL {
        let model = Model::new(
            fixtures(1, kind.code() as u64 + 100)
                .into_iter()
                .filter(|p| p.kind() == kind)
                .collect(),
        );
        prim::io::write_model(
            &dir.join(format!("type-{}.prim", kind.code())),
            &model,
            &prim::io::WriteOptions::DEFAULT,
        )
        .unwrap();
    }
}
