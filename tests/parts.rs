//! Import that loses no part (issue 15): generated meshes of thin, flat,
//! slender and many-part shapes each import with recall@0.02 of the visible
//! surface ≥ 0.95, and every primitive stays within its part's bounding box
//! enlarged by 10 % (no bloated stand-ins).

use prim::import::{import_mesh, Import, ImportOptions};
use prim::metrics::{evaluate, tess_options_for, EvalOptions, EvalShape};
use prim::model::{PrimType, Primitive, TriMesh};
use prim::tess::{tessellate, TessOptions};
use std::f32::consts::FRAC_PI_2;

fn prim(kind: PrimType, size: [f32; 3], t: [f32; 3], r: [f32; 3]) -> Primitive {
    let eps = match kind {
        PrimType::Cuboid => [0.1, 0.1],
        PrimType::SuperellipticCylinder => [0.1, 1.0],
        _ => [1.0, 1.0],
    };
    Primitive::new(kind, size, eps, t, r).unwrap()
}

fn cuboid(half: [f32; 3], t: [f32; 3]) -> Primitive {
    prim(PrimType::Cuboid, half, t, [0.0; 3])
}

/// A closed mesh of the union of `prims`, each tessellated on its own.
fn mesh_of(prims: &[Primitive]) -> TriMesh {
    let mut m = TriMesh::default();
    for p in prims {
        m.append(&tessellate(p, &TessOptions::DEFAULT).unwrap()).unwrap();
    }
    m
}

/// A closed solid of revolution about z: the polygon `profile` of (r, z)
/// points (counter-clockwise in the r-z half plane, ends on the axis or
/// not) turned through `segments` steps.
fn revolve(profile: &[(f32, f32)], segments: usize) -> TriMesh {
    let mut v = Vec::new();
    let ring = profile.len();
    for s in 0..segments {
        let a = s as f32 / segments as f32 * std::f32::consts::TAU;
        for &(r, z) in profile {
            v.push([r * a.cos(), r * a.sin(), z]);
        }
    }
    let mut t = Vec::new();
    for s in 0..segments {
        let s2 = (s + 1) % segments;
        for k in 0..ring {
            let k2 = (k + 1) % ring;
            let (a, b, c, d) = (s * ring + k, s * ring + k2, s2 * ring + k, s2 * ring + k2);
            t.push([a as u32, c as u32, b as u32]);
            t.push([b as u32, c as u32, d as u32]);
        }
    }
    TriMesh::new(v, t).unwrap()
}

struct Outcome {
    import: Import,
    recall: f64,
    precision: f64,
    iou: f64,
}

fn run(mesh: &TriMesh) -> Outcome {
    run_with(mesh, &ImportOptions::DEFAULT)
}

fn run_with(mesh: &TriMesh, opts: &ImportOptions) -> Outcome {
    let import = import_mesh(mesh, opts, &|_, _, _| {}).unwrap();
    let prims = import.model.primitives();
    assert!(!prims.is_empty());
    let candidate = EvalShape::from_primitives(prims, &tess_options_for(prims)).unwrap();
    let reference = EvalShape::from_mesh(mesh).unwrap();
    let opts = EvalOptions::DEFAULT.with_points(20_000).with_iou_points(20_000);
    let report = evaluate(&candidate, &reference, &opts).unwrap();
    Outcome {
        recall: report.coverage.recall,
        precision: report.coverage.precision,
        iou: report.iou.unwrap_or(0.0),
        import,
    }
}

/// The axis-aligned box of a primitive: its local box ±(a, b, c) turned,
/// or for a cylinder with an elliptic profile (ε2 ≥ 0.5) the turned
/// ellipse's extent √((r₀a)² + (r₁b)²), times 2^((1 − ε2)/2) when ε2 < 1
/// (that superellipse lies within the ellipse so scaled: the ratio is
/// largest on the diagonal), plus the turned height (a disc's box does not
/// depend on its turn about its axis).
fn aabb(p: &Primitive) -> ([f64; 3], [f64; 3]) {
    let r = p.pose().r;
    let s = p.size().map(|v| v as f64);
    let t = p.translation().map(|v| v as f64);
    let e2 = f64::from(p.eps()[1]);
    let round = p.kind() == PrimType::SuperellipticCylinder && e2 >= 0.5;
    let grow = 2f64.powf(((1.0 - e2) / 2.0).max(0.0));
    let e: [f64; 3] = [0, 1, 2].map(|k| {
        if round {
            grow * ((r[k][0] * s[0]).powi(2) + (r[k][1] * s[1]).powi(2)).sqrt() + (r[k][2] * s[2]).abs()
        } else {
            (0..3).map(|j| (r[k][j] * s[j]).abs()).sum()
        }
    });
    ([0, 1, 2].map(|k| t[k] - e[k]), [0, 1, 2].map(|k| t[k] + e[k]))
}

/// Every primitive inside its part's box enlarged by 10 % of the part's diagonal.
fn assert_within_parts(out: &Outcome, name: &str) {
    let import = &out.import;
    for (i, p) in import.model.primitives().iter().enumerate() {
        let part = &import.parts[import.part_of[i]];
        let (lo, hi) = part.bounds;
        let diag = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
        let m = 0.1 * diag;
        let (plo, phi) = aabb(p);
        for k in 0..3 {
            assert!(
                plo[k] >= lo[k] - m && phi[k] <= hi[k] + m,
                "{name}: primitive {i} {p:?} leaves its part's box {lo:?}..{hi:?} on axis {k}"
            );
        }
    }
}

fn check(name: &str, mesh: &TriMesh) -> Outcome {
    let out = run(mesh);
    eprintln!(
        "{name}: {} primitives, {} parts (grids {:?}), recall@0.02 {:.4}, precision@0.01 {:.4}",
        out.import.model.len(),
        out.import.parts.len(),
        out.import.parts.iter().map(|p| p.grid).collect::<Vec<_>>(),
        out.recall,
        out.precision
    );
    assert!(out.recall >= 0.95, "{name}: recall@0.02 {}", out.recall);
    assert_within_parts(&out, name);
    out
}

#[test]
fn quadrotor_frame_of_thin_rods_keeps_every_part() {
    // A body, four rods 2 % of the extent thick and four rotor discs.
    let mut prims = vec![cuboid([0.12, 0.12, 0.05], [0.0; 3])];
    for k in 0..4 {
        let a = FRAC_PI_2 * k as f32 + FRAC_PI_2 / 2.0;
        let (c, s) = (a.cos(), a.sin());
        // Rod along its local z, turned to lie in the xy plane at angle a.
        prims.push(prim(
            PrimType::SuperellipticCylinder,
            [0.02, 0.02, 0.3],
            [0.3 * c, 0.3 * s, 0.0],
            [0.0, FRAC_PI_2, a],
        ));
        prims.push(prim(
            PrimType::SuperellipticCylinder,
            [0.2, 0.2, 0.015],
            [0.6 * c, 0.6 * s, 0.0],
            [0.0; 3],
        ));
    }
    check("quadrotor", &mesh_of(&prims));
}

#[test]
fn lattice_of_forty_slender_rods() {
    let mut prims = Vec::new();
    for i in 0..20 {
        let y = -0.95 + 0.1 * i as f32;
        prims.push(cuboid([1.0, 0.01, 0.01], [0.0, y, 0.0]));
        prims.push(cuboid([0.01, 1.0, 0.01], [y, 0.0, 0.0]));
    }
    check("lattice", &mesh_of(&prims));
}

#[test]
fn a_flat_quad_is_one_thin_cuboid() {
    let mesh = TriMesh::new(
        vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2], [0, 2, 3]],
    )
    .unwrap();
    let out = check("quad", &mesh);
    let prims = out.import.model.primitives();
    assert_eq!(prims.len(), 1, "{prims:?}");
    assert_eq!(prims[0].kind(), PrimType::Cuboid);
    // A flat part is its bounding box at once (import/fit.rs), no shell fit.
    assert!(out.import.parts[0].bounding_box, "the quad must be its bounding box");
    let md = out.import.model.metadata();
    assert!(md.contains_key("import.bounding_box"), "{md:?}");
}

#[test]
fn a_flat_disc_is_one_thin_cylinder() {
    let n = 64;
    let mut v = vec![[0.0f32; 3]];
    let mut t = Vec::new();
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        v.push([a.cos(), a.sin(), 0.0]);
        t.push([0, 1 + i as u32, 1 + ((i + 1) % n) as u32]);
    }
    let out = check("disc", &TriMesh::new(v, t).unwrap());
    let prims = out.import.model.primitives();
    assert_eq!(prims.len(), 1, "{prims:?}");
    assert_eq!(prims[0].kind(), PrimType::SuperellipticCylinder, "{prims:?}");
}

#[test]
fn l_bracket_of_two_one_percent_plates() {
    let prims = [
        cuboid([0.5, 0.3, 0.005], [0.5, 0.0, 0.005]),
        cuboid([0.005, 0.3, 0.5], [0.005, 0.0, 0.5]),
    ];
    check("bracket", &mesh_of(&prims));
}

#[test]
fn thin_walled_cup() {
    // Outer radius 0.5, height 1, wall and bottom 1 % of the height.
    let w = 0.01;
    let profile = [
        (0.0, 0.0),
        (0.5, 0.0),
        (0.5, 1.0),
        (0.5 - w, 1.0),
        (0.5 - w, w),
        (0.0, w),
    ];
    check("cup", &revolve(&profile, 96));
}

#[test]
fn a_solid_block_with_a_thin_panel_on_it_stays_solid() {
    // A block and a 1 % panel lying on it: one part, as thin as the panel
    // (1.6 voxels at the cap). Before the thin and thick components were
    // split, the whole part went on a shell and the block came back hollow
    // (grid.rs module docs).
    let prims = [
        cuboid([0.4, 0.4, 0.4], [0.0; 3]),
        cuboid([0.35, 0.35, 0.005], [0.0, 0.0, 0.405]),
    ];
    let out = check("block and panel", &mesh_of(&prims));
    assert_eq!(out.import.parts.len(), 2, "the block and the panel apart");
    assert!(out.iou >= 0.95, "IoU {}", out.iou);
    eprintln!("together: IoU {:.4}", out.iou);
    assert!(out.import.model.len() <= 3, "{} primitives", out.import.model.len());
}

#[test]
fn a_thick_hub_with_a_thin_flange_gets_a_finer_grid() {
    // One closed surface: a cylinder (radius 0.5, height 1) with a flange
    // 0.025 thick out to radius 0.8 round its middle. By 2·volume / area
    // it is 0.22 thick (N₀ = 100, where the flange is 1.2 voxels and
    // mostly has no inside voxel half a voxel deep); a third of its area is
    // flange, so the grid is made again at the cap (grid.rs module docs).
    // Measured 17 Dec 2026: 1 primitive at N₀, recall@0.02 0.68; 2 at the
    // cap, 1.000.
    let h = 0.0125;
    let profile = [
        (0.0, -0.5),
        (0.5, -0.5),
        (0.5, -h),
        (0.8, -h),
        (0.8, h),
        (0.5, h),
        (0.5, 0.5),
        (0.0, 0.5),
    ];
    let mesh = revolve(&profile, 96);
    let out = check("hub and flange", &mesh);
    assert_eq!(out.import.parts.len(), 1);
    assert_eq!(out.import.parts[0].grid, 160, "refined to the cap");
    // Without the rule: N₀, and the flange is lost.
    let mut opts = ImportOptions::DEFAULT;
    opts.regrid_uncovered = None;
    let coarse = run_with(&mesh, &opts);
    eprintln!(
        "without the regrid: {} primitives, grid {}, recall@0.02 {:.4}",
        coarse.import.model.len(),
        coarse.import.parts[0].grid,
        coarse.recall
    );
    assert_eq!(coarse.import.parts[0].grid, 100);
    assert!(coarse.recall < 0.95, "{}", coarse.recall);
    let md = coarse.import.model.metadata();
    assert_eq!(md.get("import.regrid_uncovered").map(String::as_str), Some("off"));
}

#[test]
fn a_large_box_with_thirty_small_boxes_on_it() {
    let mut prims = vec![cuboid([1.0, 0.6, 0.2], [0.0; 3])];
    for i in 0..30 {
        let (ix, iy) = (i % 6, i / 6);
        let x = -0.8 + 0.32 * ix as f32;
        let y = -0.45 + 0.225 * iy as f32;
        prims.push(cuboid([0.04, 0.04, 0.04], [x, y, 0.24]));
    }
    check("assembly", &mesh_of(&prims));
}

#[test]
fn separate_parts_get_their_own_grids() {
    // Two boxes far apart, one 1 % of the other: two parts, and the small
    // one is not lost.
    let prims = [cuboid([1.0; 3], [0.0; 3]), cuboid([0.02; 3], [3.0, 0.0, 0.0])];
    let out = check("two boxes", &mesh_of(&prims));
    assert_eq!(out.import.parts.len(), 2);
    let md = out.import.model.metadata();
    assert_eq!(md.get("import.grids").map(|v| v.split(',').count()), Some(2), "{md:?}");
}

#[test]
fn import_is_deterministic_over_parts() {
    let prims = [cuboid([1.0; 3], [0.0; 3]), cuboid([0.2; 3], [3.0, 0.0, 0.0])];
    let mesh = mesh_of(&prims);
    let a = import_mesh(&mesh, &ImportOptions::DEFAULT, &|_, _, _| {}).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let b = pool.install(|| import_mesh(&mesh, &ImportOptions::DEFAULT, &|_, _, _| {}).unwrap());
    assert_eq!(a.model.primitives(), b.model.primitives());
}

/// A mushroom (a stem and a cap that interpenetrate: one part) at `t`,
/// turned by `r`.
fn mushroom(t: [f32; 3], r: [f32; 3]) -> Vec<Primitive> {
    let turn = |p: [f32; 3]| {
        let pose = Primitive::new(PrimType::Cuboid, [1.0; 3], [0.1, 0.1], [0.0; 3], r)
            .unwrap()
            .pose();
        let w = pose.to_world(p.map(f64::from));
        [0, 1, 2].map(|k| w[k] as f32 + t[k])
    };
    vec![
        prim(
            PrimType::SuperellipticCylinder,
            [0.08, 0.08, 0.25],
            turn([0.0, 0.0, -0.1]),
            r,
        ),
        prim(PrimType::Superellipsoid, [0.3, 0.3, 0.12], turn([0.0, 0.0, 0.15]), r),
    ]
}

#[test]
fn translated_copies_take_their_first_parts_fit() {
    // Four mushrooms moved (copies of the first) and one lying on its side
    // (no copy).
    let offsets = [[0.0, 0.0, 0.0], [2.5, 0.0, 0.0], [0.0, 2.5, 0.5], [-2.5, 1.3, 0.0]];
    let mut prims: Vec<Primitive> = offsets.iter().flat_map(|&t| mushroom(t, [0.0; 3])).collect();
    prims.extend(mushroom([2.5, 2.5, 0.0], [FRAC_PI_2, 0.0, 0.0]));
    let mesh = mesh_of(&prims);
    let out = check("mushrooms", &mesh);
    let import = &out.import;
    let copy_of: Vec<Option<usize>> = import.parts.iter().map(|p| p.copy_of).collect();
    assert_eq!(copy_of, vec![None, Some(0), Some(0), Some(0), None]);
    let md = import.model.metadata();
    assert_eq!(md.get("import.copy_of").map(String::as_str), Some("1=0,2=0,3=0"));
    // Each copy holds its source's primitives, moved: the same type, size,
    // exponents and rotation bit for bit, the translation to f32 rounding.
    let of_part = |part: usize| -> Vec<&Primitive> {
        (import.model.primitives().iter().zip(&import.part_of))
            .filter(|(_, &q)| q == part)
            .map(|(p, _)| p)
            .collect()
    };
    let first = of_part(0);
    assert!(!first.is_empty());
    for (part, off) in offsets.iter().enumerate().skip(1) {
        let copy = of_part(part);
        assert_eq!(copy.len(), first.len(), "part {part}");
        for (a, b) in first.iter().zip(&copy) {
            assert_eq!(
                (a.kind(), a.size(), a.eps(), a.rotation()),
                (b.kind(), b.size(), b.eps(), b.rotation())
            );
            for (k, o) in off.iter().enumerate() {
                let d = b.translation()[k] - a.translation()[k] - o;
                assert!(d.abs() < 1e-5, "part {part}: {a:?} vs {b:?}");
            }
        }
    }
    // Off, every part is fitted; the fidelity is that of the copies.
    let mut opts = ImportOptions::DEFAULT;
    opts.copies = false;
    let own = run_with(&mesh, &opts);
    assert!(own.import.parts.iter().all(|p| p.copy_of.is_none()));
    assert_eq!(
        own.import.model.metadata().get("import.copies").map(String::as_str),
        Some("off")
    );
    eprintln!(
        "mushrooms without copies: {} primitives, recall@0.02 {:.4}, IoU {:.4}; with: {}, {:.4}, {:.4}",
        own.import.model.len(),
        own.recall,
        own.iou,
        import.model.len(),
        out.recall,
        out.iou
    );
    assert!(
        own.recall >= 0.95 && (own.iou - out.iou).abs() < 0.01,
        "{} {}",
        own.iou,
        out.iou
    );
}

/// An open surface of revolution about z: the polyline `profile` of (r, z)
/// points turned through `segments` steps, not closed from its last point
/// to its first (points on the axis give triangles of no area).
fn revolve_open(profile: &[(f32, f32)], segments: usize) -> TriMesh {
    let ring = profile.len();
    let v = (0..segments)
        .flat_map(|s| {
            let a = s as f32 / segments as f32 * std::f32::consts::TAU;
            profile.iter().map(move |&(r, z)| [r * a.cos(), r * a.sin(), z])
        })
        .collect();
    let mut t = Vec::new();
    for s in 0..segments {
        let s2 = (s + 1) % segments;
        for k in 0..ring - 1 {
            let (a, b, c, d) = (s * ring + k, s * ring + k + 1, s2 * ring + k, s2 * ring + k + 1);
            t.push([a as u32, c as u32, b as u32]);
            t.push([b as u32, c as u32, d as u32]);
        }
    }
    TriMesh::new(v, t).unwrap()
}

#[test]
fn a_lid_on_an_open_pot_is_fitted_with_it() {
    // A pot of one surface, open at the top, and a domed lid of one
    // surface 0.014 above its rim (0.8 % of the diagonal): the solid is
    // the closed pot. Apart, each open surface would be signed alone.
    let mut mesh = revolve_open(&[(0.0, 0.0), (0.5, 0.0), (0.5, 0.8)], 64);
    mesh.append(&revolve_open(&[(0.49, 0.81), (0.3, 0.92), (0.0, 0.95)], 64))
        .unwrap();
    let out = check("pot and lid", &mesh);
    assert_eq!(out.import.parts.len(), 1, "the lid joins the pot's part");
    assert!(out.iou >= 0.95, "IoU {}", out.iou);
    eprintln!("together: IoU {:.4}", out.iou);
    let mut apart = ImportOptions::DEFAULT;
    apart.close_tolerance = 0.0;
    let out = run_with(&mesh, &apart);
    eprintln!(
        "apart: {} parts, {} primitives, IoU {:.4}, recall {:.4}, precision {:.4}",
        out.import.parts.len(),
        out.import.model.len(),
        out.iou,
        out.recall,
        out.precision
    );
    assert_eq!(out.import.parts.len(), 2);
}

// The corpus's teapot: body with handle, spout, and a lid whose rim lies
// 1.1 % of the diagonal above the body's. The lid closes the body's
// opening, so the three are one part, measured as one for its grid (the
// lid alone, 2·V/A 0.14, had put it at 100³ on a part of its own).
#[test]
fn the_teapots_lid_joins_its_body() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/meshes/obj/teapot.obj");
    let read = prim::io::read_mesh(std::path::Path::new(path), &prim::io::MeshReadOptions::DEFAULT).unwrap();
    let run = |opts: &ImportOptions| {
        prim::import::import_mesh_with_groups(&read.mesh, &read.groups, opts, &|_, _, _| {}).unwrap()
    };
    let out = run(&ImportOptions::DEFAULT);
    assert_eq!(out.parts.len(), 1, "{:?}", out.parts);
    assert_eq!(out.parts[0].components, 3);
    // The spout is the thinnest piece; the lid no longer counts alone.
    assert!(out.parts[0].thickness > 0.2, "{}", out.parts[0].thickness);
    let mut off = ImportOptions::DEFAULT;
    off.close_tolerance = 0.0;
    assert_eq!(run(&off).parts.len(), 2);
}
