//! The file's groups as hints for the split into parts (issue 15,
//! deliverable 1; docs/import.md, "Parts"), end to end through the `prim`
//! binary on files written here: a triangle soup of two objects far apart
//! is two parts with hints and one without, as OBJ `o` objects and as glTF
//! nodes, and a closed box split into two OBJ groups at a seam stays one part.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use prim::io::{read_mesh, read_model, MeshReadOptions};

/// The triangles of the surface of the box `lo`..`hi` as a soup: each face
/// cut into `k`×`k` cells of two triangles, every triangle with its own
/// three vertices, shrunk by 2 % about its centre so that no two share a
/// coordinate (nothing welds: 12·k² components).
fn soup_box(lo: [f32; 3], hi: [f32; 3], k: usize) -> Vec<[[f32; 3]; 3]> {
    let mut out = Vec::new();
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in [lo[axis], hi[axis]] {
            for i in 0..k {
                for j in 0..k {
                    let at = |a: usize, b: usize| {
                        let mut p = [0.0; 3];
                        p[axis] = side;
                        p[u] = lo[u] + (hi[u] - lo[u]) * a as f32 / k as f32;
                        p[v] = lo[v] + (hi[v] - lo[v]) * b as f32 / k as f32;
                        p
                    };
                    let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                    // Outward: counter-clockwise seen from outside.
                    let tris = if side == hi[axis] {
                        [[a, b, c], [a, c, d]]
                    } else {
                        [[a, c, b], [a, d, c]]
                    };
                    for t in tris {
                        let m = [0, 1, 2].map(|q| (t[0][q] + t[1][q] + t[2][q]) / 3.0);
                        out.push(t.map(|p| [0, 1, 2].map(|q| m[q] + 0.98 * (p[q] - m[q]))));
                    }
                }
            }
        }
    }
    out
}

/// Faces of triangle soup `tris` as OBJ lines, its vertices numbered from `base + 1`.
fn obj_soup(text: &mut String, tris: &[[[f32; 3]; 3]], base: &mut usize) {
    for t in tris {
        for p in t {
            writeln!(text, "v {} {} {}", p[0], p[1], p[2]).unwrap();
        }
        writeln!(text, "f {} {} {}", *base + 1, *base + 2, *base + 3).unwrap();
        *base += 3;
    }
}

/// Runs `prim import IN -o OUT --json [extra]` and returns its parts.
fn import(input: &Path, out: &Path, extra: &[&str]) -> Vec<serde_json::Value> {
    let run = Command::new(env!("CARGO_BIN_EXE_prim"))
        .arg("import")
        .arg(input)
        .arg("-o")
        .arg(out)
        .arg("--json")
        .args(extra)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let json: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let parts = json["parts"].as_array().unwrap().clone();
    assert!(
        parts.iter().all(|p| p["primitives"].as_u64().unwrap() >= 1),
        "a part without primitive: {parts:?}"
    );
    parts
}

/// 14×14 cells a face: 2352 components a box, two boxes past the 4096
/// components above which the components alone leave a mesh whole.
const CELLS: usize = 14;

#[test]
fn an_obj_soup_of_two_objects_is_two_parts_with_hints_and_one_without() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::new();
    let mut base = 0;
    text += "o left\n";
    obj_soup(&mut text, &soup_box([0.0; 3], [1.0; 3], CELLS), &mut base);
    text += "o right\n";
    obj_soup(&mut text, &soup_box([4.0, 0.0, 0.0], [5.0, 1.0, 1.0], CELLS), &mut base);
    // A closed box split into two groups at a seam: the vertices are
    // shared, the faces of x < 8.5 in one group and the rest in the other.
    text += "v 8 0 0\nv 9 0 0\nv 8 1 0\nv 9 1 0\nv 8 0 1\nv 9 0 1\nv 8 1 1\nv 9 1 1\n";
    let v = |i: usize| base + i;
    text += "g box_west\n";
    writeln!(text, "f {} {} {}\nf {} {} {}", v(1), v(5), v(7), v(1), v(7), v(3)).unwrap();
    writeln!(text, "f {} {} {}\nf {} {} {}", v(1), v(3), v(4), v(1), v(4), v(2)).unwrap();
    writeln!(text, "f {} {} {}\nf {} {} {}", v(5), v(6), v(8), v(5), v(8), v(7)).unwrap();
    text += "g box_east\n";
    writeln!(text, "f {} {} {}\nf {} {} {}", v(2), v(4), v(8), v(2), v(8), v(6)).unwrap();
    writeln!(text, "f {} {} {}\nf {} {} {}", v(1), v(2), v(6), v(1), v(6), v(5)).unwrap();
    writeln!(text, "f {} {} {}\nf {} {} {}", v(3), v(7), v(8), v(3), v(8), v(4)).unwrap();
    let path = dir.path().join("soup.obj");
    std::fs::write(&path, text).unwrap();

    let read = read_mesh(&path, &MeshReadOptions::DEFAULT).unwrap();
    let names: Vec<_> = read
        .groups
        .iter()
        .map(|g| (g.name.clone().unwrap(), g.triangles.len()))
        .collect();
    let n = 12 * CELLS * CELLS;
    let expected = [("left", n), ("right", n), ("box_west", 6), ("box_east", 6)];
    assert_eq!(names, expected.map(|(s, k)| (s.to_string(), k)));

    let out = dir.path().join("soup.prim");
    let parts = import(&path, &out, &[]);
    assert_eq!(parts.len(), 3, "{parts:?}");
    let tris: Vec<u64> = parts.iter().map(|p| p["triangles"].as_u64().unwrap()).collect();
    assert_eq!(tris, [n as u64, n as u64, 12], "the box split at its seam is one part");
    assert!(read_model(&out).unwrap().metadata().get("import.hints").is_none());

    let off = dir.path().join("off.prim");
    assert_eq!(import(&path, &off, &["--no-hints"]).len(), 1);
    assert_eq!(
        read_model(&off)
            .unwrap()
            .metadata()
            .get("import.hints")
            .map(String::as_str),
        Some("off")
    );
}

/// A GLB of one mesh, the soup `tris`, drawn by two nodes `dx` apart.
fn glb_two_nodes(tris: &[[[f32; 3]; 3]], dx: f32) -> Vec<u8> {
    let mut bin = Vec::new();
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in tris.iter().flatten() {
        for k in 0..3 {
            bin.extend_from_slice(&p[k].to_le_bytes());
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
        "nodes":[{{"name":"near","mesh":0}},{{"name":"far","mesh":0,"translation":[{dx},0,0]}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":{},"type":"VEC3","min":{lo:?},"max":{hi:?}}}],
        "bufferViews":[{{"buffer":0,"byteLength":{}}}],"buffers":[{{"byteLength":{}}}]}}"#,
        3 * tris.len(),
        bin.len(),
        bin.len()
    );
    let mut json = json.into_bytes();
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + 8 + json.len() + 8 + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

#[test]
fn a_gltf_soup_drawn_by_two_nodes_is_two_parts_with_hints_and_one_without() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("soup.glb");
    std::fs::write(&path, glb_two_nodes(&soup_box([0.0; 3], [1.0; 3], CELLS), 4.0)).unwrap();
    let read = read_mesh(&path, &MeshReadOptions::DEFAULT).unwrap();
    let n = 12 * CELLS * CELLS;
    let groups: Vec<_> = read
        .groups
        .iter()
        .map(|g| (g.name.as_deref(), g.triangles.clone()))
        .collect();
    assert_eq!(groups, [(Some("near"), 0..n), (Some("far"), n..2 * n)]);
    let parts = import(&path, &dir.path().join("on.prim"), &[]);
    assert_eq!(parts.len(), 2, "{parts:?}");
    assert!(parts[1]["bounds"][0][0].as_f64().unwrap() >= 3.9, "{parts:?}");
    assert_eq!(import(&path, &dir.path().join("off.prim"), &["--no-hints"]).len(), 1);
}

mod common;

#[test]
fn corpus_groups_cover_every_triangle_in_order() {
    let root = common::corpus();
    // (file, groups): glTF node × primitive, one OBJ object, one STL file.
    let expected = [
        ("gltf/polyhaven_tea_set_01/tea_set_01_1k.gltf", 10),
        (
            "gltf/polyhaven_painted_wooden_cabinet/painted_wooden_cabinet_1k.gltf",
            5,
        ),
        (
            "gltf/tri_homecart_bimanual_upper_structure/homecart_bimanual_upper_structure.gltf",
            3,
        ),
        ("gltf/SimpleMeshes/SimpleMeshes.gltf", 2),
        ("glb/CesiumMilkTruck.glb", 5),
        ("glb/Duck.glb", 1),
        ("obj/kaykit_chair_A/chair_A.obj", 1),
        ("obj/plane.obj", 1),
        ("stl/openscad_CSG_ascii.stl", 1),
        ("stl/openscad_candleStand_binary.stl", 1),
    ];
    for (file, groups) in expected {
        let read = read_mesh(&root.join(file), &MeshReadOptions::DEFAULT).unwrap();
        assert_eq!(read.groups.len(), groups, "{file}");
        let mut next = 0;
        for g in &read.groups {
            assert_eq!(g.triangles.start, next, "{file}");
            assert!(!g.triangles.is_empty(), "{file}");
            next = g.triangles.end;
        }
        assert_eq!(next, read.mesh.triangle_count(), "{file}");
    }
    let tea = read_mesh(&root.join(expected[0].0), &MeshReadOptions::DEFAULT).unwrap();
    assert_eq!(tea.groups[5].name.as_deref(), Some("tea_set_01_teapot_01"));
    let chair = read_mesh(&root.join(expected[6].0), &MeshReadOptions::DEFAULT).unwrap();
    assert_eq!(chair.groups[0].name.as_deref(), Some("chair_A_Cube.034"));
}
