//! The importer's subtraction stage (`src/import/subtract.rs`, issue #18
//! item 4): hollow and concave meshes made by exact booleans of primitives
//! (`tess::solid_boundary`), turned by rotations drawn uniformly over all
//! orientations (a fixed seed), import as a difference of a few
//! primitives when that is smaller at no worse voxel IoU; without the stage
//! (`subtract: None`, the default; `prim import --subtract` turns it on)
//! they stay a union.
//!
//! The tube (one pose), the box with a pocket and the thick ring (two poses
//! each) run in CI, with the switch's and the binary's tests about 24 s of
//! CPU in release, the bowl (one pose, about 14 s: its plain difference
//! is searched before the cut one), a mug (about 8 s), a ball bored along
//! three axes and the corpus's one (about 16 and 10 s), two multi-part
//! corpus models (about 30 s) and a ball in a bowl (about 20 s); the die is
//! ignored with the figure measured, its target not met yet. Run it with
//! `cargo test --release --test import_subtract -- --ignored --nocapture`.

mod common;

use prim::import::{import_mesh, ImportOptions, SubtractOptions};
use prim::metrics::{evaluate, tess_options_for, EvalOptions, EvalShape};
use prim::model::{Model, PrimType, Primitive, TriMesh};
use prim::tess::{solid_boundary, TessOptions};

fn p(kind: PrimType, size: [f32; 3], eps: [f32; 2], t: [f32; 3]) -> Primitive {
    Primitive::new(kind, size, eps, t, [0.0; 3]).unwrap()
}

/// `m` with every primitive turned by the XYZ Euler angles `r` about the
/// origin (a rigid motion of the whole solid).
fn posed(m: &Model, r: [f32; 3]) -> Model {
    let rot = prim::model::rotation_matrix(r);
    let mut out = Model::default();
    for (i, q) in m.primitives().iter().enumerate() {
        let t = q.translation().map(f64::from);
        let t2: [f32; 3] = [0, 1, 2].map(|k| (0..3).map(|j| rot[k][j] * t[j]).sum::<f64>() as f32);
        let own = prim::model::rotation_matrix(q.rotation());
        let mut both = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                both[a][b] = (0..3).map(|k| rot[a][k] * own[k][b]).sum();
            }
        }
        let e = prim::model::euler_from_matrix(&both).map(|v| v as f32);
        let moved = Primitive::new(q.kind(), q.size(), q.eps(), t2, e).unwrap();
        if m.is_negative(i) {
            out.push_negative(moved);
        } else {
            out.push(moved);
        }
    }
    out
}

fn mesh_of(m: &Model) -> TriMesh {
    solid_boundary(m.solid(), &TessOptions::DEFAULT.with_segments(96)).unwrap()
}

/// The import's figures: counts, IoU and F1@0.01 of the result against the
/// mesh (`prim eval`'s conventions), and what the stage recorded.
struct Outcome {
    positives: usize,
    negatives: usize,
    iou: f64,
    f1: f64,
    records: Vec<prim::import::SubtractRecord>,
}

fn import(mesh: &TriMesh, opts: &ImportOptions) -> Outcome {
    let out = import_mesh(mesh, opts, &|_, _, _| {}).unwrap();
    let m = &out.model;
    let candidate = EvalShape::from_solid(m.solid(), &tess_options_for(m.primitives())).unwrap();
    let reference = EvalShape::from_mesh(mesh).unwrap();
    let r = evaluate(&candidate, &reference, &EvalOptions::DEFAULT).unwrap();
    let negatives = m.negatives().filter(|&b| b).count();
    Outcome {
        positives: m.len() - negatives,
        negatives,
        iou: r.iou.unwrap(),
        f1: r.f1[0].f1,
        records: out.subtract.clone(),
    }
}

/// A rotation drawn uniformly over all orientations (Shoemake's unit
/// quaternion from three uniforms) from a splitmix64 stream, as XYZ Euler
/// angles.
fn random_pose(seed: u64) -> [f32; 3] {
    let mut state = seed;
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let (u1, u2, u3) = (next(), next(), next());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (x, y, z, w) = (
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    );
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    prim::model::euler_from_matrix(&r).map(|v| v as f32)
}

fn tube() -> Model {
    let mut m = Model::new(vec![p(
        PrimType::SuperellipticCylinder,
        [0.5, 0.5, 0.8],
        [0.1, 1.0],
        [0.0; 3],
    )]);
    m.push_negative(p(
        PrimType::SuperellipticCylinder,
        [0.38, 0.38, 1.0],
        [0.1, 1.0],
        [0.0; 3],
    ));
    m
}

fn pocket() -> Model {
    let mut m = Model::new(vec![p(PrimType::Cuboid, [0.8, 0.5, 0.4], [0.1, 0.1], [0.0; 3])]);
    m.push_negative(p(PrimType::Cuboid, [0.55, 0.3, 0.3], [0.1, 0.1], [0.0, 0.0, 0.2]));
    m
}

fn ring() -> Model {
    let mut m = Model::new(vec![p(
        PrimType::SuperellipticCylinder,
        [0.8, 0.8, 0.25],
        [0.1, 1.0],
        [0.0; 3],
    )]);
    m.push_negative(p(PrimType::Cuboid, [0.35, 0.35, 0.4], [0.1, 0.1], [0.0; 3]));
    m
}

fn bowl() -> Model {
    let mut m = Model::new(vec![p(PrimType::Superellipsoid, [0.8, 0.8, 0.8], [1.0, 1.0], [0.0; 3])]);
    m.push_negative(p(PrimType::Superellipsoid, [0.68, 0.68, 0.68], [1.0, 1.0], [0.0; 3]));
    m.push_negative(p(PrimType::Cuboid, [1.0, 1.0, 0.5], [0.1, 0.1], [0.0, 0.0, 0.5]));
    m
}

/// A mug: a cylinder with a bore, and a handle (a box with a box-shaped
/// hole) against its side: 4 primitives.
fn mug() -> Model {
    let mut m = Model::new(vec![
        p(PrimType::SuperellipticCylinder, [0.5, 0.5, 0.6], [0.1, 1.0], [0.0; 3]),
        p(PrimType::Cuboid, [0.25, 0.06, 0.4], [0.1, 0.1], [0.7, 0.0, 0.0]),
    ]);
    m.push_negative(p(
        PrimType::SuperellipticCylinder,
        [0.42, 0.42, 0.6],
        [0.1, 1.0],
        [0.0, 0.0, 0.1],
    ));
    m.push_negative(p(PrimType::Cuboid, [0.12, 0.2, 0.27], [0.1, 0.1], [0.72, 0.0, 0.0]));
    m
}

/// A die: a rounded cube less 21 spherical pips (1 to 6 on its faces).
fn die() -> Model {
    let mut m = Model::new(vec![p(PrimType::Superellipsoid, [0.8; 3], [0.5, 0.5], [0.0; 3])]);
    let o = 0.35f32;
    // Pip offsets on a face, for 1 to 6.
    let faces: [&[[f32; 2]]; 6] = [
        &[[0.0, 0.0]],
        &[[-o, -o], [o, o]],
        &[[-o, -o], [0.0, 0.0], [o, o]],
        &[[-o, -o], [-o, o], [o, -o], [o, o]],
        &[[-o, -o], [-o, o], [0.0, 0.0], [o, -o], [o, o]],
        &[[-o, -o], [-o, 0.0], [-o, o], [o, -o], [o, 0.0], [o, o]],
    ];
    for (f, pips) in faces.iter().enumerate() {
        let (axis, side) = (f % 3, if f < 3 { 1.0 } else { -1.0 });
        for q in pips.iter() {
            let mut c = [0.0f32; 3];
            c[axis] = side * 0.8;
            c[(axis + 1) % 3] = q[0];
            c[(axis + 2) % 3] = q[1];
            m.push_negative(p(PrimType::Superellipsoid, [0.12; 3], [1.0, 1.0], c));
        }
    }
    m
}

/// The import's defaults with the stage on.
fn stage_on() -> ImportOptions {
    let mut on = ImportOptions::DEFAULT;
    on.subtract = Some(SubtractOptions::DEFAULT);
    on
}

/// The import of `mesh` with the stage on, its figures printed under `name`.
fn with_stage(name: &str, mesh: &TriMesh) -> Outcome {
    let with = import(mesh, &stage_on());
    eprintln!(
        "{name}: {}+{}−, IoU {:.4}, F1 {:.3}; {:?}",
        with.positives, with.negatives, with.iou, with.f1, with.records
    );
    with
}

/// A mesh of the corpus (`corpus/meshes/`), `name` relative to it.
fn corpus_mesh(name: &str) -> TriMesh {
    prim::io::read_mesh(&common::corpus().join(name), &prim::io::MeshReadOptions::DEFAULT)
        .unwrap()
        .mesh
}

/// Imports `shape` turned by the random rotation of `seed` and checks the
/// targets: a difference of at most `max_total` primitives, fewer than the
/// union the import made of the same part, voxel IoU no worse than the
/// union's by the stage's tolerance, and IoU ≥ `min_iou`, F1@0.01 ≥ 0.95
/// against the mesh.
fn check(name: &str, shape: Model, seed: u64, max_total: usize, min_iou: f64) {
    let r = random_pose(seed);
    let with = with_stage(&format!("{name} at {r:?}"), &mesh_of(&posed(&shape, r)));
    let record = with.records.iter().find(|r| r.kept);
    assert!(
        record.is_some(),
        "{name} at {r:?}: no part kept as a difference: {:?}",
        with.records
    );
    assert!(with.negatives >= 1, "{name} at {r:?}: no negative");
    let total = with.positives + with.negatives;
    assert!(total <= max_total, "{name} at {r:?}: {total} primitives");
    assert!(
        total < record.map_or(0, |r| r.union_primitives),
        "{name}: not smaller than the union"
    );
    assert!(
        with.iou >= min_iou && with.f1 >= 0.95,
        "{name} at {r:?}: IoU {} F1 {}",
        with.iou,
        with.f1
    );
}

/// The seed of the poses.
const SEED: u64 = 18;

#[test]
fn a_tube_imports_as_two_primitives() {
    check("tube", tube(), SEED, 2, 0.95);
}

#[test]
fn without_the_stage_a_tube_stays_a_union() {
    let mesh = mesh_of(&posed(&tube(), random_pose(SEED)));
    let mut off = ImportOptions::DEFAULT;
    off.subtract = None;
    // A coarse grid: this test is about the switch, not the fit.
    off.max_resolution = None;
    off.tsdf = off.tsdf.with_resolution(48);
    let without = import(&mesh, &off);
    assert_eq!(without.negatives, 0);
    assert!(without.records.is_empty());
    assert!(without.positives > 2, "{}", without.positives);
}

/// A second pose for the shapes whose difference is exact in the family
/// (the pocket, the ring).
const SEED_2: u64 = 1;

#[test]
fn a_box_with_a_pocket_imports_as_two_primitives() {
    for seed in [SEED, SEED_2] {
        check("pocket", pocket(), seed, 2, 0.95);
    }
}

#[test]
fn a_thick_ring_with_a_square_hole_imports_as_two_primitives() {
    for seed in [SEED, SEED_2] {
        check("ring", ring(), seed, 2, 0.95);
    }
}

/// Measured 17 Dec 2026: 1 sphere − 1 sphere − 1 cut box (voxel IoU 0.996
/// against the union's 0.905 with 46, IoU 0.996, F1@0.01 1.000 at seed 18)
/// in about 14 s of CPU (docs/bench-subspeed.md).
#[test]
fn a_bowl_imports_as_at_most_four_primitives() {
    check("bowl", bowl(), SEED, 4, 0.95);
}

/// Measured 17 Dec 2026: two positives (the body, the handle) less two
/// negatives (the bore, the handle's hole) at voxel IoU 0.999 against the
/// union's 0.970 with 35 (seed 18; IoU 0.999 and F1@0.01 1.000 against the
/// mesh) in about 8 s; with one positive per part it was 1 + 12 at 0.922
/// and the union was kept.
#[test]
fn a_mug_with_a_handle_imports_as_at_most_five_primitives() {
    check("mug", mug(), SEED, 5, 0.95);
}

#[test]
#[ignore = "not met, measured 17 Dec 2026 (767727b): the union is 13 primitives (IoU 0.968, F1@0.01 0.897) and the stage leaves the part alone, its inside filling more than max_solidity 0.9 of its hull (the pips are about 2 % of its volume). With max_solidity 0.995 and negative_gain 0.0001 (each pip is about 0.1 % of the voxel IoU, below the default gain of 0.002) the difference is 1 + 21, the 21 pips, at voxel IoU 0.9987 against the union's 0.969, in 195 s of CPU, and is not kept: 22 primitives are not fewer than 13"]
fn a_rounded_die_imports_as_at_most_24_primitives() {
    check("die", die(), SEED, 24, 0.95);
}

/// A cube less a ball that pokes out of its six faces (the difference of
/// OpenSCAD's CSG example, `corpus/meshes/stl/openscad_CSG_ascii.stl`):
/// what is left is the cube's frame of edges and corners, thin and open on
/// every face. The ball's negative reaches past the cube's faces, where it
/// carves nothing.
fn frame() -> Model {
    let mut m = Model::new(vec![p(PrimType::Cuboid, [0.75; 3], [0.1, 0.1], [0.0; 3])]);
    m.push_negative(p(PrimType::Superellipsoid, [1.0; 3], [1.0, 1.0], [0.0; 3]));
    m
}

// Issue 18 §3: a negative is free outside the positive and the part (the
// carved region's field holds no evidence there), so the ball may reach past
// the cube's faces. The union is over 100 primitives. Measured 17 Dec 2026 at
// seeds 18 and 1–4: the plain difference's negative comes out a cube (the
// marching fit of the carved region, ε 0.01), not the ball, and the
// difference kept is the cut one (step 6 of `subtract.rs`: the frame
// mirrored in a face, less a box), 1 + 3 to 1 + 5 at IoU 0.976–0.988,
// F1@0.01 1.000; the exact description is 2 (at the corpus model's pose,
// axis-aligned, it is found: `openscad_CSG_ascii.stl`'s third part).
#[test]
fn a_cube_less_a_ball_imports_as_a_difference_of_at_most_six_primitives() {
    check("frame", frame(), SEED, 6, 0.95);
}

/// A ball bored through along three axes, each bore half its radius
/// (OpenSCAD's example001, `corpus/meshes/stl/openscad_example001_ascii.stl`):
/// 4 primitives. The box of what is left is smaller than the ball (the
/// bores take its poles), so the ellipsoid inscribed in that box held a
/// third of the part, and the cover took a cuboid whose corners the
/// negatives then had to cut away; the ellipsoid through the farthest
/// vertex is the ball. Measured 17 Dec 2026 (seed 18): 1 + 6 at voxel IoU
/// 0.995 against the union's 0.941 with 96 (IoU 0.993, F1@0.01 0.999
/// against the mesh), in about 16 s; at this pose the five starts before
/// that one found 1 + 5 too (the corpus model below needs it).
fn bored_ball() -> Model {
    let mut m = Model::new(vec![p(PrimType::Superellipsoid, [1.0; 3], [1.0, 1.0], [0.0; 3])]);
    for axis in 0..3 {
        // Local z along `axis`.
        let q = std::f32::consts::FRAC_PI_2;
        let r = [[0.0, q, 0.0], [-q, 0.0, 0.0], [0.0, 0.0, 0.0]][axis];
        let bore = Primitive::new(
            PrimType::SuperellipticCylinder,
            [0.5, 0.5, 1.25],
            [0.1, 1.0],
            [0.0; 3],
            r,
        )
        .unwrap();
        m.push_negative(bore);
    }
    m
}

#[test]
fn a_ball_bored_along_three_axes_imports_as_a_difference() {
    check("bored ball", bored_ball(), SEED, 8, 0.95);
}

/// The corpus's bored ball (OpenSCAD's example001) under the stage: its
/// union is 104 primitives (IoU 0.944, F1@0.01 0.961). Measured 17 Dec
/// 2026: 1 + 6 at IoU 0.979, F1@0.01 0.996, about 10 s; without the start
/// through the farthest vertex the positive was a cuboid, the difference
/// 1 + 33 at voxel IoU 0.915 against the union's 0.942, and the union was
/// kept.
#[test]
fn openscads_bored_ball_imports_as_a_difference() {
    let name = "stl/openscad_example001_ascii.stl";
    let with = with_stage(name, &corpus_mesh(name));
    assert!(with.negatives >= 3 && with.positives + with.negatives <= 8, "{name}");
    assert!(with.iou >= 0.95 && with.f1 >= 0.95, "{name}");
}

/// The file's solid is one difference, every positive less every negative
/// (spec §7.5), so a part's negatives must not reach into another part or
/// into a translated copy of its own (steps 7 and 8 of `subtract.rs`).
/// Before that rule, OpenSCAD's CSG example lost the faces of two parts to
/// the eight cuboids that cornered its cube ∩ ball (IoU 0.980 → 0.962,
/// F1@0.01 0.993 → 0.971, CD-L2 three times the union's). Measured 17 Dec
/// 2026 (session 16): CSG 158 → 13 primitives at IoU 0.985 and F1 0.998
/// (the union's 0.980, 0.993); example016 24 → 12 at IoU 0.998 against
/// 0.997, F1 1.000 both.
#[test]
fn negatives_carve_no_other_part_of_the_corpus_examples() {
    for (name, most) in [
        ("stl/openscad_CSG_ascii.stl", 20),
        ("stl/openscad_example016_shipped_binary_colorheader.stl", 20),
    ] {
        let mesh = corpus_mesh(name);
        let without = import(&mesh, &ImportOptions::DEFAULT);
        let with = with_stage(name, &mesh);
        eprintln!(
            "{name}: the union {} at IoU {:.4} F1 {:.3}",
            without.positives, without.iou, without.f1
        );
        assert!(with.positives + with.negatives <= most, "{name}");
        assert!(with.records.iter().all(|r| r.carves_part.is_none()), "{name}");
        // The stage's tolerance of voxel IoU (0.005) and the part grid's
        // disagreement with the mesh's IoU points.
        assert!(
            with.iou >= without.iou - 0.01 && with.f1 >= without.f1 - 0.005,
            "{name}: IoU {:.4} F1 {:.3} against the union's {:.4} {:.3}",
            with.iou,
            with.f1,
            without.iou,
            without.f1
        );
    }
}

/// Step 8 of `subtract.rs` on nested parts: a ball lying in a bowl's
/// cavity, apart from it. The bowl's best difference (a sphere less a
/// sphere less a cut box) would carve the ball with its inner sphere, so
/// the bowl keeps its union, and the ball stays whole. Without step 8 the
/// difference (2 + 2) is kept and the ball is gone, though the whole
/// model's IoU and F1@0.01 rise (0.912 → 0.923, 0.931 → 0.966: the bowl's
/// difference is that much closer than its union of 46), so the test reads
/// the ball's inside, not the metrics.
#[test]
fn a_ball_in_a_bowl_stays_whole_under_the_stage() {
    let r = random_pose(SEED);
    let mut mesh = mesh_of(&posed(&bowl(), r));
    let centre = [0.0f32, 0.0, -0.35];
    let ball = Model::new(vec![p(PrimType::Superellipsoid, [0.2; 3], [1.0, 1.0], centre)]);
    mesh.append(&mesh_of(&posed(&ball, r))).unwrap();
    let out = import_mesh(&mesh, &stage_on(), &|_, _, _| {}).unwrap();
    eprintln!(
        "bowl and ball at {r:?}: {} primitives; {:?}",
        out.model.len(),
        out.subtract
    );
    // The ball's centre and six points half-way out, turned as the mesh.
    let rot = prim::model::rotation_matrix(r);
    let turned = |x: [f64; 3]| -> [f64; 3] { [0, 1, 2].map(|k| (0..3).map(|j| rot[k][j] * x[j]).sum()) };
    let c = centre.map(f64::from);
    let mut inside = vec![c];
    for k in 0..3 {
        for s in [-0.1, 0.1] {
            let mut x = c;
            x[k] += s;
            inside.push(x);
        }
    }
    for x in inside {
        assert!(
            out.model.contains(turned(x)),
            "the ball is carved at {x:?}: {:?}",
            out.subtract
        );
    }
    assert!(
        out.subtract.iter().any(|r| r.carves_part.is_some()),
        "the bowl's difference was not refused: {:?}",
        out.subtract
    );
}

/// The NaN primitive the subtraction stage once met (its carved region's
/// field was shallower than the fit's threshold): a grid imported alone
/// whose inside the fit finds no region in has no mesh to take a bounding
/// box from. It is the `Parameter` error "no primitive", not a primitive
/// of NaN semi-axes (a §8.10 / §8.11 `Validation` error).
#[test]
fn a_grid_with_nothing_to_fit_is_a_parameter_error_not_a_nan_primitive() {
    use prim::sdf::{Normalization, Tsdf};
    let n = 40;
    let h = 2.0 / (n - 1) as f64;
    let mu = 1.2 * h;
    // A field 0.2 voxel deep at its deepest: inside, but shallower than the
    // marching loop's last threshold (0.3 truncation).
    let values: Vec<f32> = (0..n * n * n)
        .map(|i| {
            let p = [i / (n * n), (i / n) % n, i % n].map(|k| -1.0 + k as f64 * h);
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            (r - 0.5).clamp(-0.2 * h, mu) as f32
        })
        .collect();
    let grid = Tsdf::new(n, -1.0, 1.0, mu, Normalization::IDENTITY, values).unwrap();
    let err = prim::import::import_grid(grid, &ImportOptions::DEFAULT, &|_, _, _| {}).unwrap_err();
    assert!(matches!(err.kind(), prim::ErrorKind::Parameter { .. }), "{err:?}");
}

/// `prim import --subtract` through the binary: the golden tube (a cylinder
/// minus a cylinder, `corpus/valid/`) exported as one solid mesh comes back
/// with a negative primitive, and without the flag as a union only.
#[test]
fn the_binary_imports_a_tube_with_a_negative_under_subtract() {
    let bin = env!("CARGO_BIN_EXE_prim");
    let dir = tempfile::tempdir().unwrap();
    let golden =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/valid/subtract-tube-compressed.prim.json");
    let obj = dir.path().join("tube.obj");
    let run = |args: &[&std::ffi::OsStr]| {
        let out = std::process::Command::new(bin).args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    run(&[
        "export".as_ref(),
        golden.as_os_str(),
        "-o".as_ref(),
        obj.as_os_str(),
        "--solid".as_ref(),
    ]);
    let negatives = |flag: &str| -> usize {
        let prim = dir.path().join(format!("tube{flag}.prim.json"));
        let mut args: Vec<&std::ffi::OsStr> = vec!["import".as_ref(), obj.as_os_str(), "-o".as_ref(), prim.as_os_str()];
        if !flag.is_empty() {
            args.push(flag.as_ref());
        }
        run(&args);
        let text = std::fs::read_to_string(&prim).unwrap();
        text.matches("\"subtract\": true").count()
    };
    assert!(negatives("--subtract") >= 1);
    assert_eq!(negatives(""), 0);
    // `-q` prints nothing but errors, the stage's work included.
    let prim = dir.path().join("quiet.prim");
    let out = std::process::Command::new(bin)
        .args(["import".as_ref(), obj.as_os_str(), "-o".as_ref(), prim.as_os_str()])
        .args(["--subtract", "-q"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(
        out.stdout.is_empty() && out.stderr.is_empty(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
