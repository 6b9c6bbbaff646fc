//! The importer's subtraction stage (`src/import/subtract.rs`, issue #18
//! item 4): hollow and concave meshes made by exact booleans of primitives
//! (`tess::solid_boundary`), posed at random rotations, import as a
//! difference of a few primitives; `no subtract` keeps a union.

use prim::import::{import_mesh, ImportOptions};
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

struct Outcome {
    positives: usize,
    negatives: usize,
    iou: f64,
    f1: f64,
}

fn import(mesh: &TriMesh, opts: &ImportOptions) -> Outcome {
    let out = import_mesh(mesh, opts, &|_, _, _| {}).unwrap();
    for r in &out.subtract {
        eprintln!("  subtract: {r:?}");
    }
    eprintln!("  grids: {:?}", out.parts.iter().map(|p| p.grid).collect::<Vec<_>>());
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
    }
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

const POSES: [[f32; 3]; 2] = [[-0.2, 0.8, 0.1], [1.2, 0.3, -0.7]];

fn check(name: &str, shape: Model, max_total: usize) {
    for r in POSES {
        let mesh = mesh_of(&posed(&shape, r));
        let with = import(&mesh, &ImportOptions::DEFAULT);
        let mut off = ImportOptions::DEFAULT;
        off.subtract = None;
        let without = import(&mesh, &off);
        eprintln!(
            "{name} at {r:?}: difference {}+{}−, IoU {:.3}, F1 {:.3}; union {} IoU {:.3} F1 {:.3}",
            with.positives, with.negatives, with.iou, with.f1, without.positives, without.iou, without.f1
        );
        assert_eq!(without.negatives, 0, "{name}: no negative without subtraction");
        assert!(with.negatives >= 1, "{name} at {r:?}: no negative fitted");
        assert!(
            with.positives + with.negatives <= max_total,
            "{name} at {r:?}: {} + {} primitives",
            with.positives,
            with.negatives
        );
        assert!(
            with.positives + with.negatives < without.positives,
            "{name}: not smaller than the union"
        );
        assert!(
            with.iou >= 0.95 && with.f1 >= 0.95,
            "{name} at {r:?}: IoU {} F1 {}",
            with.iou,
            with.f1
        );
    }
}

#[test]
fn probe_tube_at_64() {
    let mesh = mesh_of(&posed(&tube(), POSES[0]));
    let mut o = ImportOptions::DEFAULT;
    o.max_resolution = None;
    o.tsdf = o.tsdf.with_resolution(64);
    let a = import(&mesh, &o);
    eprintln!("64: {}+{} IoU {:.3} F1 {:.3}", a.positives, a.negatives, a.iou, a.f1);
}

#[test]
fn a_tube_imports_as_two_primitives() {
    check("tube", tube(), 2);
}

#[test]
fn a_box_with_a_pocket_imports_as_two_primitives() {
    check("pocket", pocket(), 2);
}

#[test]
fn a_ring_with_a_square_hole_imports_as_two_primitives() {
    check("ring", ring(), 2);
}

#[test]
fn a_bowl_imports_as_at_most_four_primitives() {
    check("bowl", bowl(), 4);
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
