//! Subtractive primitives (spec §7.5, format 1.1): round trips of files with
//! negatives through the binary and JSON forms, the exact inside test of the
//! difference against the winding number of its exported boundary mesh, the
//! solid export through the real binary, and `prim eval` on a difference.

#[path = "../tools/corpus/gen.rs"]
mod gen;

use prim::format::{self, json, ReadOptions, WriteOptions};
use prim::io::{export_solid, ExportOptions};
use prim::metrics::{Inside, WindingInside};
use prim::model::{Model, PrimType, Primitive, TriMesh};
use prim::tess::{solid_boundary, solid_pieces, TessOptions};
use proptest::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn prim_bin() -> &'static str {
    env!("CARGO_BIN_EXE_prim")
}

/// Whether every edge of `mesh`, welded by position, has exactly one
/// opposite half-edge (closed and consistently oriented).
fn closed_and_oriented(mesh: &TriMesh) -> bool {
    let mut id: HashMap<[u32; 3], u32> = HashMap::new();
    let ids: Vec<u32> = mesh
        .positions()
        .iter()
        .map(|p| {
            let n = id.len() as u32;
            *id.entry(p.map(|c| if c == 0.0 { 0 } else { c.to_bits() })).or_insert(n)
        })
        .collect();
    let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
    for t in mesh.triangles() {
        let v = t.map(|i| ids[i as usize]);
        for k in 0..3 {
            *edges.entry((v[k], v[(k + 1) % 3])).or_default() += 1;
        }
    }
    !edges.is_empty()
        && edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
}

/// A primitive from proptest's draws: any of the nine types with exponents
/// inside its classes, moderate size, posed in [−0.6, 0.6]³.
fn primitive() -> impl Strategy<Value = Primitive> {
    (
        1u8..=9,
        prop::array::uniform2(0.0f32..1.0),
        prop::array::uniform3(0.25f32..0.8),
        prop::array::uniform3(-0.6f32..0.6),
        prop::array::uniform3(-3.2f32..3.2),
    )
        .prop_map(|(code, e, size, t, r)| {
            let kind = PrimType::from_code(code).unwrap();
            let (c1, c2) = kind.classes().unwrap();
            let pick = |class: prim::model::ExponentClass, u: f32| {
                use prim::model::ExponentClass::*;
                match class {
                    Low => 0.05 + 0.4 * u,
                    Mid => 0.5 + 1.5 * u,
                    High => 2.1 + 1.5 * u,
                }
            };
            Primitive::new(kind, size, [pick(c1, e[0]), pick(c2, e[1])], t, r).unwrap()
        })
}

/// A model of 1–4 positives and 1–3 negatives, in shuffled record order.
fn model_with_negatives() -> impl Strategy<Value = Model> {
    (
        prop::collection::vec(primitive(), 1..=4),
        prop::collection::vec(primitive(), 1..=3),
        any::<u64>(),
    )
        .prop_map(|(pos, neg, seed)| {
            let mut all: Vec<(Primitive, bool)> = pos
                .into_iter()
                .map(|p| (p, false))
                .chain(neg.into_iter().map(|p| (p, true)))
                .collect();
            // A deterministic shuffle: spec §7.5.1 says record order does not matter.
            let mut s = seed;
            for i in (1..all.len()).rev() {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                all.swap(i, (s >> 33) as usize % (i + 1));
            }
            let mut m = Model::default();
            for (p, negative) in all {
                if negative {
                    m.push_negative(p);
                } else {
                    m.push(p);
                }
            }
            m
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    // spec §7.5, §9.3, §11: a model with negatives survives binary, JSON and
    // binary → JSON → binary exactly, and is written as version 1.1.
    #[test]
    fn round_trip_with_negatives(m in model_with_negatives()) {
        let bytes = format::to_vec(&m, &WriteOptions::DEFAULT).unwrap();
        prop_assert_eq!(u16::from_le_bytes([bytes[10], bytes[11]]), 1);
        let back = format::from_bytes(&bytes, &ReadOptions::DEFAULT).unwrap();
        prop_assert_eq!(&back, &m);
        let text = json::to_string(&m);
        prop_assert!(text.contains("\"version\": \"1.1\""));
        prop_assert_eq!(text.matches("\"subtract\": true").count(), m.negatives().filter(|&n| n).count());
        let via_json = json::from_slice(text.as_bytes(), &ReadOptions::DEFAULT).unwrap();
        prop_assert_eq!(&via_json, &m);
        prop_assert_eq!(format::to_vec(&via_json, &WriteOptions::DEFAULT).unwrap(), bytes);
    }
}

/// Of 2000 points drawn in [−1.5, 1.5]³ from `seed`, those more than 0.02
/// from every primitive's surface (radial distance; nearer, the
/// tessellation's chordal error decides), and how many of them `inside`
/// puts where the exact inside test of the difference does.
fn agreement(m: &Model, seed: u64, inside: impl Fn([f64; 3]) -> bool) -> (usize, usize) {
    let mut s = seed;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 3.0 - 1.5
    };
    let (mut checked, mut agree) = (0, 0);
    for _ in 0..2000 {
        let p = [next(), next(), next()];
        if m.primitives().iter().any(|q| q.radial_distance_world(p).abs() < 0.02) {
            continue;
        }
        checked += 1;
        agree += usize::from(m.contains(p) == inside(p));
    }
    (checked, agree)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    // spec §7.5.1: the winding number of the exported boundary agrees with
    // the exact inside test of the difference, away from the surfaces (where
    // the tessellation's chordal error decides).
    #[test]
    fn exported_boundary_winding_agrees_with_exact_inside(m in model_with_negatives()) {
        let tess = TessOptions::DEFAULT.with_tolerance(Some(2e-3));
        let mesh = solid_boundary(m.solid(), &tess).unwrap();
        if !mesh.is_empty() {
            prop_assert!(closed_and_oriented(&mesh));
            prop_assert!(mesh.signed_volume() > 0.0);
        }
        let winding = (!mesh.is_empty()).then(|| WindingInside::new(&mesh));
        let (checked, agree) = agreement(&m, 0x9e3779b97f4a7c15, |p| winding.as_ref().is_some_and(|w| w.contains(p)));
        prop_assert_eq!(agree, checked, "{} of {} points disagree", checked - agree, checked);
    }

    // spec §7.5.1: the pieces `prim render` draws are closed and outward,
    // one per positive, and a point is inside one of them exactly when it
    // is inside the difference, away from the surfaces.
    #[test]
    fn solid_pieces_unite_to_the_exact_inside(m in model_with_negatives()) {
        let tess = TessOptions::DEFAULT.with_tolerance(Some(2e-3));
        let pieces = solid_pieces(m.solid(), &tess).unwrap();
        let positives = (0..m.primitives().len()).filter(|&i| !m.solid().is_negative(i)).count();
        prop_assert_eq!(pieces.len(), positives);
        let mut windings = Vec::new();
        for piece in &pieces {
            prop_assert!(!m.solid().is_negative(piece.positive));
            if !piece.mesh.is_empty() {
                prop_assert!(closed_and_oriented(&piece.mesh));
                prop_assert!(piece.mesh.signed_volume() > 0.0);
                windings.push(WindingInside::new(&piece.mesh));
            }
        }
        let (checked, agree) = agreement(&m, 0x51afd6ed4f2b3c1d, |p| windings.iter().any(|w| w.contains(p)));
        prop_assert_eq!(agree, checked, "{} of {} points disagree", checked - agree, checked);
    }
}

// spec §7.5.1: a point on a negative's surface is not inside; a negative that
// meets no positive removes nothing; all negatives is the empty solid.
#[test]
fn s7_5_1_semantics() {
    let bowl = gen::bowl();
    assert!(bowl.contains([0.0, 0.0, -0.95]));
    assert!(!bowl.contains([0.0, 0.0, -0.5])); // the cavity
    assert!(!bowl.contains([0.95, 0.0, 0.1])); // the cut-away upper half
    assert!(!bowl.contains([0.0, 0.0, -0.875])); // on the cavity's surface
    let mut far = gen::tube();
    let lonely = Primitive::new(PrimType::Cuboid, [0.1; 3], [0.1, 0.1], [5.0, 0.0, 0.0], [0.0; 3]).unwrap();
    far.push_negative(lonely);
    let a = solid_boundary(gen::tube().solid(), &TessOptions::DEFAULT).unwrap();
    let b = solid_boundary(far.solid(), &TessOptions::DEFAULT).unwrap();
    assert!((a.signed_volume() - b.signed_volume()).abs() < 1e-9);
    let mut none = Model::default();
    none.push_negative(lonely);
    assert!(solid_boundary(none.solid(), &TessOptions::DEFAULT).unwrap().is_empty());
    assert!(!none.contains([5.0, 0.0, 0.0]));
}

#[test]
fn tube_boundary_has_the_exact_volume() {
    let mesh = solid_boundary(gen::tube().solid(), &TessOptions::DEFAULT).unwrap();
    assert!(closed_and_oriented(&mesh));
    let exact = std::f64::consts::PI * (0.25 - 0.140625) * 2.0;
    let v = mesh.signed_volume();
    assert!((v - exact).abs() < 0.01 * exact, "{v} vs {exact}");
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn corpus_valid(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/valid").join(name)
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(prim_bin()).args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

// `prim export` of a file with negatives writes one solid mesh; `--solid`
// does so for any file; the default stays one node per primitive.
#[test]
fn cli_export_solid() {
    let dir = tmp();
    let bowl = corpus_valid("subtract-bowl.prim");
    let out = dir.path().join("bowl.glb");
    let (code, stdout, stderr) = run(&["export", bowl.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["per_primitive"].as_array().unwrap().len(), 1, "{stdout}");
    assert_eq!(v["per_primitive"][0]["name"], "solid");
    let read = prim::io::read_mesh(&out, &prim::io::MeshReadOptions::DEFAULT).unwrap();
    assert!(closed_and_oriented(&read.mesh));
    // Hemispherical shell: 2/3 π (1 − 0.875³).
    let exact = 2.0 / 3.0 * std::f64::consts::PI * (1.0 - 0.875f64.powi(3));
    let vol = read.mesh.signed_volume();
    assert!((vol - exact).abs() < 0.01 * exact, "{vol} vs {exact}");

    let two = corpus_valid("two-primitives.prim");
    for (extra, nodes) in [(None, 2), (Some("--solid"), 1)] {
        let out = dir.path().join("two.obj");
        let mut args = vec!["export", two.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"];
        args.extend(extra);
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, 0, "{stderr}");
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(v["per_primitive"].as_array().unwrap().len(), nodes, "{extra:?}");
    }
}

// `prim eval` of a difference against its own exported boundary: the
// inside test and the sampled surface are those of the difference.
#[test]
fn cli_eval_of_a_difference() {
    let dir = tmp();
    let bowl = corpus_valid("subtract-bowl.prim");
    let mesh = dir.path().join("bowl.stl");
    export_solid(&mesh, gen::bowl().solid(), &ExportOptions::DEFAULT).unwrap();
    let (code, stdout, stderr) = run(&[
        "eval",
        bowl.to_str().unwrap(),
        mesh.to_str().unwrap(),
        "--points",
        "20000",
        "--iou-points",
        "20000",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let iou = v["iou"].as_f64().unwrap();
    // At 20k samples the sampling floor is about 0.006: read F1 at τ = 0.02.
    let f1 = v["f1"][1]["f1"].as_f64().unwrap();
    let nc = v["normal_consistency_signed"].as_f64().unwrap();
    assert!(iou > 0.98, "{stdout}");
    assert!(f1 > 0.99, "{stdout}");
    assert!(v["cd_l2_x1e3"].as_f64().unwrap() < 0.1, "{stdout}");
    // Normals of the cavity's samples are flipped: signed NC stays high.
    assert!(nc > 0.95, "{stdout}");
    // The same file read as a union of all three would be a full ball.
    let mut union = gen::bowl();
    for i in 0..union.len() {
        union.set_negative(i, false).unwrap();
    }
    assert!(union.contains([0.0, 0.0, 0.0]) && !gen::bowl().contains([0.0, 0.0, 0.0]));
}

/// Writes `.prim` files with negatives for `tools/ci/20-export-check.sh`:
/// 30 posed primitives of which 10 are negative, the measured case of issue
/// #18. Run by that script with `PRIM_EXPORT_CHECK_DIR` set.
#[test]
#[ignore]
fn subtract_export_fixtures() {
    let dir = PathBuf::from(std::env::var("PRIM_EXPORT_CHECK_DIR").expect("set PRIM_EXPORT_CHECK_DIR"));
    std::fs::create_dir_all(&dir).unwrap();
    prim::io::write_model(
        &dir.join("negatives-30.prim"),
        &thirty(),
        &prim::io::WriteOptions::DEFAULT,
    )
    .unwrap();
}

/// 30 primitives in a 5 × 4 grid of positives, with 10 negatives carving
/// holes and pockets into them (deterministic).
pub fn thirty() -> Model {
    let mut m = Model::default();
    let mut s = 7u64;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f32 / (1u64 << 53) as f32
    };
    for i in 0..20 {
        let kind = PrimType::from_code(1 + (i % 9) as u8).unwrap();
        let (c1, c2) = kind.classes().unwrap();
        let pick = |c: prim::model::ExponentClass, u: f32| {
            use prim::model::ExponentClass::*;
            match c {
                Low => 0.1 + 0.3 * u,
                Mid => 0.6 + 1.2 * u,
                High => 2.2 + u,
            }
        };
        let e = [pick(c1, next()), pick(c2, next())];
        let t = [(i % 5) as f32 * 1.2, (i / 5) as f32 * 1.2, 0.0];
        let r = [next() * 0.5, next() * 0.5, next() * 3.0];
        m.push(Primitive::new(kind, [0.5, 0.45, 0.4], e, t, r).unwrap());
    }
    for i in 0..10 {
        let t = [(i % 5) as f32 * 1.2 + 0.3, (i / 5) as f32 * 2.4 + 0.2, 0.3];
        let kind = if i % 2 == 0 {
            PrimType::Superellipsoid
        } else {
            PrimType::SuperellipticCylinder
        };
        let e = if i % 2 == 0 { [1.0, 1.0] } else { [0.1, 1.0] };
        m.push_negative(Primitive::new(kind, [0.25, 0.2, 0.3], e, t, [0.3, 0.2, 0.1]).unwrap());
    }
    m
}

#[test]
fn thirty_with_ten_negatives_exports_closed() {
    let dir = tmp();
    let out = dir.path().join("thirty.glb");
    let t0 = std::time::Instant::now();
    let summary = export_solid(&out, thirty().solid(), &ExportOptions::DEFAULT).unwrap();
    let elapsed = t0.elapsed();
    assert!(summary.triangles > 0);
    let read = prim::io::read_mesh(&out, &prim::io::MeshReadOptions::DEFAULT).unwrap();
    eprintln!(
        "30 primitives, 10 negative: {} triangles in {elapsed:?}",
        summary.triangles
    );
    let direct = solid_boundary(thirty().solid(), &TessOptions::DEFAULT).unwrap();
    assert!(closed_and_oriented(&direct), "solid_boundary not closed");
    assert!(closed_and_oriented(&read.mesh), "GLB not closed");
}

// spec §7.5: a positive wholly inside a negative is carved away: no piece
// of it is left, and the boundary is empty, not an error.
#[test]
fn a_positive_inside_a_negative_leaves_nothing() {
    let ball =
        |r: f32, x: f32| Primitive::new(PrimType::Superellipsoid, [r; 3], [1.0, 1.0], [x, 0.0, 0.0], [0.0; 3]).unwrap();
    let mut m = Model::new(vec![ball(0.5, 0.0), ball(0.5, 3.0)]);
    m.push_negative(ball(1.0, 0.0));
    let boundary = solid_boundary(m.solid(), &TessOptions::DEFAULT).unwrap();
    assert!(closed_and_oriented(&boundary));
    assert!((boundary.signed_volume() - ball(0.5, 3.0).volume()).abs() < 0.02 * ball(0.5, 3.0).volume());
    let pieces = solid_pieces(m.solid(), &TessOptions::DEFAULT).unwrap();
    assert_eq!(pieces.iter().map(|p| p.positive).collect::<Vec<_>>(), vec![0, 1]);
    assert!(pieces[0].mesh.is_empty(), "{:?}", pieces[0].mesh.triangle_count());
    assert!(!pieces[1].mesh.is_empty());
    let alone = Model::new(vec![ball(0.5, 0.0)]);
    let mut gone = alone.clone();
    gone.push_negative(ball(1.0, 0.0));
    assert!(solid_boundary(gone.solid(), &TessOptions::DEFAULT).unwrap().is_empty());
}

// The solid's booleans run in parallel (groups of positives, the pairs of
// each level of a union) and the pieces in parallel; both give the same
// mesh for any thread count.
#[test]
fn solid_meshes_do_not_depend_on_the_thread_count() {
    let model = thirty();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let boundary = solid_boundary(model.solid(), &TessOptions::DEFAULT).unwrap();
            let pieces = solid_pieces(model.solid(), &TessOptions::DEFAULT).unwrap();
            (boundary, pieces)
        })
    };
    let (one, one_pieces) = run(1);
    let (four, four_pieces) = run(4);
    assert!(!one.is_empty());
    assert_eq!(one, four);
    assert_eq!(one_pieces, four_pieces);
}

// The import's `--eval` figures (`import::fidelity`) measure the difference,
// as `prim eval` does: a model against its own boundary mesh scores ~1, where
// the union of its positives would score 0.7 (the negative cuts away the top
// 30 % of the box).
#[test]
fn import_fidelity_measures_the_difference() {
    let mut m = Model::new(vec![Primitive::new(
        PrimType::Cuboid,
        [0.5; 3],
        [0.1, 0.1],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap()]);
    m.push_negative(Primitive::new(PrimType::Cuboid, [0.6, 0.6, 0.3], [0.1, 0.1], [0.0, 0.0, 0.5], [0.0; 3]).unwrap());
    let reference = solid_boundary(m.solid(), &TessOptions::DEFAULT).unwrap();
    let (report, entries) = prim::import::fidelity(&m, &reference, &prim::metrics::EvalOptions::DEFAULT).unwrap();
    let iou = report.iou.unwrap();
    assert!(iou > 0.97, "IoU {iou}");
    assert!(entries.iter().any(|(k, _)| k == "fidelity.iou"));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    // spec §7.5.1: the batched inside test the Python bindings call is the
    // solid's, point by point; the batched radial distance is negative exactly
    // inside, and without negatives it is the minimum of the primitives' own
    // (spec §5.6).
    #[test]
    fn s7_5_1_batched_inside_and_distance(
        m in model_with_negatives(),
        union in prop::collection::vec(primitive(), 1..=3),
        pts in prop::collection::vec(prop::array::uniform3(-1.5f64..1.5), 1..200),
    ) {
        let union = Model::new(union);
        for model in [&m, &union] {
            let inside = model.contains_points(&pts);
            let d = model.radial_distance_points(&pts);
            for ((p, inside), d) in pts.iter().zip(&inside).zip(&d) {
                prop_assert_eq!(*inside, model.contains(*p), "at {:?}", p);
                // A point within rounding of a surface may fall either way.
                if d.abs() > 1e-9 {
                    prop_assert_eq!(*d < 0.0, *inside, "at {:?}: {}", p, d);
                }
            }
        }
        for (p, d) in pts.iter().zip(union.radial_distance_points(&pts)) {
            let min = union.primitives().iter().map(|q| q.radial_distance_world(*p)).fold(f64::INFINITY, f64::min);
            prop_assert_eq!(d, min);
        }
    }
}

// spec §7.5.1: with no positive primitive the solid is empty everywhere.
#[test]
fn s7_5_1_batched_distance_of_no_positive_is_infinite() {
    let ball = Primitive::new(PrimType::Superellipsoid, [1.0; 3], [1.0, 1.0], [0.0; 3], [0.0; 3]).unwrap();
    let mut m = Model::default();
    m.push_negative(ball);
    let d = m.radial_distance_points(&[[0.0; 3], [3.0, 0.0, 0.0]]);
    assert!(d.iter().all(|d| *d == f64::INFINITY), "{d:?}");
    assert_eq!(m.contains_points(&[[0.0; 3]]), vec![false]);
}
