//! End-to-end import tests (issue 6): mesh → TSDF → fit → nine-type match.

mod common;
use prim::import::{import_mesh, ImportOptions};
use prim::model::{PrimType, Primitive};
use prim::tess::{tessellate, TessOptions};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

/// Monte Carlo volumetric IoU of two primitives with their exact gauge tests,
/// on a deterministic point set in the union of their bounding boxes.
fn iou(a: &Primitive, b: &Primitive) -> f64 {
    let bb = |p: &Primitive| {
        let r = p.pose().r;
        let s = p.size().map(|v| v as f64);
        let t = p.translation().map(|v| v as f64);
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for k in 0..3 {
            let e: f64 = (0..3).map(|j| (r[k][j] * s[j]).abs()).sum();
            lo[k] = t[k] - e;
            hi[k] = t[k] + e;
        }
        (lo, hi)
    };
    let (la, ha) = bb(a);
    let (lb, hb) = bb(b);
    let lo: Vec<f64> = (0..3).map(|k| la[k].min(lb[k])).collect();
    let hi: Vec<f64> = (0..3).map(|k| ha[k].max(hb[k])).collect();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut inter, mut union) = (0u64, 0u64);
    for _ in 0..200_000 {
        let p = [0, 1, 2].map(|k| lo[k] + next() * (hi[k] - lo[k]));
        let (ia, ib) = (a.contains(p), b.contains(p));
        inter += (ia && ib) as u64;
        union += (ia || ib) as u64;
    }
    inter as f64 / union.max(1) as f64
}

fn shape(kind: PrimType) -> [f32; 2] {
    match kind {
        PrimType::Cuboid => [0.1, 0.1],
        PrimType::SuperellipticCylinder => [0.1, 1.0],
        PrimType::RectangularDome => [1.0, 0.1],
        _ => [1.0, 1.0],
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, failure_persistence: None, ..ProptestConfig::default() })]

    // Issue 6: a mesh of a single primitive of each type the fit can reach
    // imports as one primitive of that type with IoU ≥ 0.95.
    // Random sizes, rotations and centres; the moment start of the fit
    // (`Init::Moments`) and the post-match prune are what make this hold.
    #[test]
    fn single_primitives_import_as_their_type(
        which in 0usize..4,
        a in 0.5f32..1.0, b in 0.3f32..0.9, c in 0.3f32..0.9,
        rx in -0.6f32..0.6, ry in -0.6f32..0.6, rz in -0.6f32..0.6,
        tx in -2.0f32..2.0, ty in -2.0f32..2.0, tz in -2.0f32..2.0,
    ) {
        let kind = [PrimType::Cuboid, PrimType::SuperellipticCylinder, PrimType::RectangularDome, PrimType::Superellipsoid][which];
        let truth = Primitive::new(kind, [a, b, c], shape(kind), [tx, ty, tz], [rx, ry, rz]).unwrap();
        let mesh = tessellate(&truth, &TessOptions::DEFAULT).unwrap();
        let out = import_mesh(&mesh, &ImportOptions::DEFAULT, &|_, _, _| {}).unwrap();
        let prims = out.model.primitives();
        prop_assert_eq!(prims.len(), 1, "{:?}", prims);
        prop_assert_eq!(prims[0].kind(), kind, "{:?}", prims[0]);
        let score = iou(&prims[0], &truth);
        prop_assert!(score >= 0.95, "IoU {} for {:?} vs {:?}", score, prims[0], truth);
    }
}

/// Every mesh file of the corpus (`corpus/meshes/`) (not `broken/`).
fn corpus_meshes(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                if p.file_name().is_some_and(|n| n != "broken" && n != "licenses") {
                    stack.push(p);
                }
            } else if prim::io::FileFormat::from_path(&p).is_some_and(|f| f.is_mesh()) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

// Issue 6: every valid mesh in the corpus imports without error.
#[test]
fn every_corpus_mesh_imports() {
    let root = common::corpus();
    let files = corpus_meshes(&root);
    assert!(files.len() >= 25, "only {} corpus meshes found", files.len());
    let total = files.len();
    let mut with_primitives = 0;
    for f in files {
        let read = prim::io::read_mesh(&f, &prim::io::MeshReadOptions::DEFAULT)
            .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let out = import_mesh(&read.mesh, &ImportOptions::DEFAULT, &|_, _, _| {})
            .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        with_primitives += !out.model.is_empty() as usize;
    }
    // Flat or thin-walled scenes (SimpleMeshes' two coplanar triangles, the
    // tea set's open cups) have next to no interior to fit: no primitive is a
    // correct answer there, but it must stay the exception.
    assert!(
        with_primitives * 10 >= total * 8,
        "only {with_primitives} of {total} corpus meshes gave a primitive"
    );
}

// Issue 6: importing the same file twice gives byte-identical output.
#[test]
fn importing_twice_is_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let sample = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/samples/chair.obj"));
    let mut outputs = Vec::new();
    for i in 0..2 {
        let out = dir.path().join(format!("chair{i}.prim"));
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_prim"))
            .args(["import", sample.to_str().unwrap(), "-o", out.to_str().unwrap()])
            .status()
            .unwrap();
        assert!(status.success());
        outputs.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(outputs[0], outputs[1]);
}

// Issue 5/6: the six-box chair imports as six cuboids.
#[test]
fn the_sample_chair_is_six_cuboids() {
    let sample = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/samples/chair.obj"));
    let read = prim::io::read_mesh(sample, &prim::io::MeshReadOptions::DEFAULT).unwrap();
    let out = import_mesh(&read.mesh, &ImportOptions::DEFAULT, &|_, _, _| {}).unwrap();
    let kinds: Vec<PrimType> = out.model.primitives().iter().map(|p| p.kind()).collect();
    assert_eq!(kinds, vec![PrimType::Cuboid; 6], "{:?}", out.model.primitives());
}

// Issue 6 §3 / issue 5 §4: `prim convert` works for any pair of formats:
// mesh → .prim (import), .prim → mesh (export), mesh → mesh (both), and
// Marching-Primitives rows ↔ .prim.
#[test]
fn convert_covers_every_pair() {
    let dir = tempfile::tempdir().unwrap();
    let sample = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/samples/chair.obj");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_prim"))
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    run(&["convert", sample, &p("chair.prim")]);
    run(&["convert", sample, &p("chair.stl")]);
    run(&["convert", &p("chair.prim"), &p("chair.glb")]);
    run(&["convert", &p("chair.prim"), &p("rows.csv")]);
    run(&["convert", &p("rows.csv"), &p("rows.prim")]);
    let model = prim::io::read_model(Path::new(&p("chair.prim"))).unwrap();
    let rows = prim::io::read_model(Path::new(&p("rows.prim"))).unwrap();
    assert_eq!(model.len(), 6);
    assert_eq!(rows.len(), 6);
    assert!(rows.primitives().iter().all(|q| q.kind() == PrimType::Superquadric));
    for (a, b) in model.primitives().iter().zip(rows.primitives()) {
        for k in 0..3 {
            assert!((a.size()[k] - b.size()[k]).abs() < 1e-6);
            assert!((a.translation()[k] - b.translation()[k]).abs() < 1e-6);
        }
    }
    let stl = prim::io::read_mesh(Path::new(&p("chair.stl")), &prim::io::MeshReadOptions::DEFAULT).unwrap();
    assert_eq!(stl.mesh.triangle_count(), 72, "six cuboids of 12 triangles");
    let glb = std::fs::read(p("chair.glb")).unwrap();
    assert_eq!(&glb[..4], b"glTF");
}

// Issue 6: cases of the property above that once failed, kept as fixed
// tests. Rectangular domes came back with two flat domes on their poles that
// stuck out of the surface (5–10 % of their volume their own, so the
// unique-volume prune kept them); the evidence prune removes them.
#[test]
fn single_primitive_regressions() {
    // (type, size, rotation, translation)
    type Case = (PrimType, [f32; 3], [f32; 3], [f32; 3]);
    let cases: [Case; 2] = [
        (
            PrimType::RectangularDome,
            [0.689_772_6, 0.444_545_75, 0.896_761_2],
            [-0.525_048_7, -0.401_842, -0.254_358_53],
            [1.931_877_1, 1.189_124_1, -1.070_410_3],
        ),
        (
            PrimType::RectangularDome,
            [0.687_771_4, 0.455_327_5, 0.794_729_95],
            [0.528_862_4, 0.513_162_4, -0.551_405_97],
            [-1.661_933_9, 0.577_004_9, -1.062_270_4],
        ),
    ];
    for (kind, size, rot, t) in cases {
        let truth = Primitive::new(kind, size, shape(kind), t, rot).unwrap();
        let mesh = tessellate(&truth, &TessOptions::DEFAULT).unwrap();
        let out = import_mesh(&mesh, &ImportOptions::DEFAULT, &|_, _, _| {}).unwrap();
        let prims = out.model.primitives();
        assert_eq!(prims.len(), 1, "{prims:?}");
        assert_eq!(prims[0].kind(), kind, "{:?}", prims[0]);
        let score = iou(&prims[0], &truth);
        assert!(score >= 0.95, "IoU {score} for {:?}", prims[0]);
    }
}

// Issue 6: the prune flags of `prim import` reach the options and the
// metadata; a bad value is an error (exit 2) that writes nothing.
#[test]
fn import_prune_flags() {
    let dir = tempfile::tempdir().unwrap();
    let sample = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/samples/chair.obj");
    let out = dir.path().join("chair.prim");
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_prim"))
            .args(["import", sample, "-o", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let r = run(&["--evidence-tolerance", "-1"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(!out.exists());
    let r = run(&["--no-evidence-prune"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let model = prim::io::read_model(&out).unwrap();
    assert_eq!(model.get_metadata("import.prune_by_evidence"), Some("off"));
    let r = run(&["--evidence-tolerance", "0.01"]);
    assert!(r.status.success());
    let model = prim::io::read_model(&out).unwrap();
    assert_eq!(model.get_metadata("import.prune_by_evidence"), Some("0.01"));
    assert!(run(&[]).status.success());
    let model = prim::io::read_model(&out).unwrap();
    assert_eq!(
        model.get_metadata("import.prune_by_evidence"),
        None,
        "the default is not written"
    );
    // By default the fit runs unpruned before matching, and the metadata
    // says so; --prune-in-fit (and --raw) keep the mode's preset.
    // (The default preset prunes by evidence only, so that is the one entry
    // that differs.)
    assert_eq!(model.get_metadata("fit.prune_evidence"), Some("null"));
    assert_eq!(model.get_metadata("fit.prune_unique_volume"), None);
    assert_eq!(model.get_metadata("fit.prune_iou_tolerance"), None);
    for flag in ["--prune-in-fit", "--raw"] {
        assert!(run(&[flag]).status.success());
        let model = prim::io::read_model(&out).unwrap();
        assert_eq!(model.get_metadata("fit.prune_evidence"), None, "{flag}");
    }
}

// Issue 6: no refit may shrink a semi-axis to a value that rounds to 0 in
// the f32 record (spec §8.11). Matching the cabinet with fewer samples and
// iterations than the defaults, then the union refit at its defaults, once
// drove a semi-axis there, and the import failed with a validation error.
#[test]
fn refits_never_reach_a_zero_semi_axis() {
    use prim::import::matching::{match_primitives, MatchOptions};
    let root = common::corpus();
    let path = root.join("gltf/polyhaven_painted_wooden_cabinet/painted_wooden_cabinet_1k.gltf");
    let read = prim::io::read_mesh(&path, &prim::io::MeshReadOptions::DEFAULT).unwrap();
    let opts = ImportOptions::DEFAULT;
    let grid = prim::sdf::compute_tsdf(&read.mesh, &opts.tsdf).unwrap();
    let fitted = prim::fit::fit(&grid, &opts.effective_fit()).unwrap();
    // The fit's primitives in the grid's frame.
    let norm = grid.normalization();
    let in_grid: Vec<Primitive> = fitted
        .primitives
        .iter()
        .map(|p| {
            let size = p.size().map(|v| (v as f64 * norm.scale) as f32);
            let t = norm.forward(p.translation().map(|v| v as f64)).map(|v| v as f32);
            Primitive::new(p.kind(), size, p.eps(), t, p.rotation()).unwrap()
        })
        .collect();
    let mut coarse = MatchOptions::DEFAULT;
    coarse.max_samples = 1000;
    coarse.max_iterations = 8;
    let matched = match_primitives(&in_grid, &grid, &coarse).unwrap();
    let chosen: Vec<Primitive> = matched.iter().map(|m| m.primitive).collect();
    let refined = prim::import::refine_union(&chosen, &grid, &MatchOptions::DEFAULT).unwrap();
    assert_eq!(refined.len(), chosen.len());
    assert!(refined.iter().all(|p| p.size().iter().all(|s| *s > 0.0)));
}
