//! Depth maps in: `prim render-depth` writes views of a mesh in the
//! `transforms.json` convention, `prim fuse` fuses them back into a TSDF, and
//! `prim import transforms.json` runs fuse → fit → match. The fused grid is
//! checked against `prim tsdf`'s grid of the same mesh on the same frame.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use prim::io::views::{read_views, write_views, DepthEncoding, DepthKind, View, ViewsOptions};
use prim::io::{read_mesh, MeshReadOptions};
use prim::model::TriMesh;
use prim::render::depth::{png_depth_scale, render_depth_views, DepthViewsOptions};
use prim::sdf::{bbox_normalization, compute_tsdf, fuse_views, FuseOptions, Tsdf, TsdfOptions};

const PRIM: &str = env!("CARGO_BIN_EXE_prim");

fn run(args: &[&str]) -> Output {
    Command::new(PRIM).args(args).output().expect("the prim binary runs")
}

fn mesh(rel: &str) -> TriMesh {
    read_mesh(&common::corpus().join(rel), &MeshReadOptions::DEFAULT)
        .unwrap()
        .mesh
}

fn views(mesh: &TriMesh, size: u32) -> Vec<View> {
    let mut o = DepthViewsOptions::DEFAULT;
    o.size = size;
    render_depth_views(mesh, &o).unwrap()
}

/// The fused grid of `views` on the mesh's own `prim tsdf` frame.
fn fused_on_mesh_frame(mesh: &TriMesh, views: &[View], n: usize) -> Tsdf {
    let norm = bbox_normalization(mesh, 1.6).unwrap();
    let opts = FuseOptions::DEFAULT.with_resolution(n).with_normalization(Some(norm));
    fuse_views(views, &opts, &|_, _| {}).unwrap().0
}

/// IoU of the inside voxels, and the share of voxels in both bands whose
/// values differ by at most one voxel spacing.
fn agreement(a: &Tsdf, b: &Tsdf) -> (f64, f64) {
    let (mut inter, mut union) = (0usize, 0usize);
    let (mut near, mut both) = (0usize, 0usize);
    let h = a.spacing() as f32;
    let mu = a.truncation() as f32 * 0.999;
    for (&x, &y) in a.values().iter().zip(b.values()) {
        inter += (x < 0.0 && y < 0.0) as usize;
        union += (x < 0.0 || y < 0.0) as usize;
        if x.abs() < mu && y.abs() < mu {
            both += 1;
            near += ((x - y).abs() <= h) as usize;
        }
    }
    (inter as f64 / union.max(1) as f64, near as f64 / both.max(1) as f64)
}

// Issue 22, item 5: fuse(render-depth(mesh)) against prim tsdf(mesh).
#[test]
fn fused_depth_agrees_with_the_mesh_tsdf_on_corpus_meshes() {
    for rel in [
        "obj/spot.obj",
        "obj/kaykit_table_medium/table_medium.obj",
        "glb/Duck.glb",
    ] {
        let m = mesh(rel);
        let v = views(&m, 384);
        assert_eq!(v.len(), 48);
        let fused = fused_on_mesh_frame(&m, &v, 100);
        let truth = compute_tsdf(&m, &TsdfOptions::DEFAULT).unwrap();
        let (iou, band) = agreement(&fused, &truth);
        eprintln!("{rel}: inside IoU {iou:.4}, band within a voxel {band:.4}");
        assert!(iou >= 0.95, "{rel}: inside IoU {iou}");
        assert!(band >= 0.95, "{rel}: only {band} of the band within a voxel");
    }
}

// The frame chosen from the depth alone is the mesh's (the box of the
// measured points is the mesh's box up to a pixel).
#[test]
fn default_frame_is_the_mesh_box() {
    let m = mesh("obj/spot.obj");
    let v = views(&m, 256);
    let (grid, report) = fuse_views(&v, &FuseOptions::DEFAULT, &|_, _| {}).unwrap();
    let want = bbox_normalization(&m, 1.6).unwrap();
    let got = grid.normalization();
    let h = grid.spacing() / want.scale;
    for k in 0..3 {
        assert!((got.centre[k] - want.centre[k]).abs() < h, "{got:?} vs {want:?}");
    }
    assert!((got.scale / want.scale - 1.0).abs() < 0.02, "{got:?} vs {want:?}");
    assert_eq!(report.views, 48);
    assert!(report.inside_voxels > 0 && report.measured_pixels > 0);
}

/// SplitMix64, so the perturbations are fixed.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.next().max(1e-300), self.next());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

// Issue 22, item 5: 1 % Gaussian depth noise, 10 % of the pixels missing,
// and one view with a wrong pose still give IoU ≥ 0.9.
#[test]
fn fusion_is_robust_to_noise_holes_and_a_wrong_pose() {
    let m = mesh("obj/spot.obj");
    let clean = views(&m, 256);
    let truth = compute_tsdf(&m, &TsdfOptions::DEFAULT).unwrap();
    let mut rng = Rng(7);
    let mut noisy = clean.clone();
    for v in &mut noisy {
        for d in &mut v.depth {
            *d *= (1.0 + 0.01 * rng.gauss()) as f32;
        }
    }
    let mut holes = clean.clone();
    for v in &mut holes {
        for d in &mut v.depth {
            if rng.next() < 0.1 {
                *d = f32::NAN;
            }
        }
    }
    let mut wrong = clean.clone();
    // View 5 rotated by 40° about the vertical axis through the world origin.
    let (s, c) = 40f64.to_radians().sin_cos();
    let r = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]];
    let m0 = wrong[5].camera_to_world;
    let mut m1 = m0;
    for i in 0..3 {
        for j in 0..4 {
            m1[i][j] = (0..3).map(|k| r[i][k] * m0[k][j]).sum();
        }
    }
    wrong[5].camera_to_world = m1;
    for (name, v) in [("noise", &noisy), ("holes", &holes), ("wrong pose", &wrong)] {
        let fused = fused_on_mesh_frame(&m, v, 100);
        let (iou, _) = agreement(&fused, &truth);
        eprintln!("{name}: inside IoU {iou:.4}");
        assert!(iou >= 0.9, "{name}: inside IoU {iou}");
    }
}

// Files: 16-bit PNG and float32 .npy depth, masks, z-depth and ray length.
#[test]
fn views_round_trip_through_files() {
    let m = mesh("obj/kaykit_ketchup/ketchup.obj");
    let v = {
        let mut o = DepthViewsOptions::DEFAULT;
        o.size = 64;
        o.views = 8;
        render_depth_views(&m, &o).unwrap()
    };
    let dir = tempfile::tempdir().unwrap();
    let scale = png_depth_scale(&v);
    for (sub, enc, tol) in [
        ("png", DepthEncoding::Png16 { scale }, scale),
        ("npy", DepthEncoding::Npy, 0.0),
    ] {
        let out = dir.path().join(sub);
        write_views(&out, &v, enc).unwrap();
        let back = read_views(&out.join("transforms.json"), &ViewsOptions::DEFAULT).unwrap();
        assert_eq!(back.len(), v.len());
        for (a, b) in v.iter().zip(&back) {
            assert_eq!(a.camera_to_world, b.camera_to_world);
            assert_eq!(a.intrinsics, b.intrinsics);
            assert_eq!(a.mask, b.mask);
            for (x, y) in a.depth.iter().zip(&b.depth) {
                assert_eq!(x.is_finite(), y.is_finite());
                if x.is_finite() {
                    assert!(
                        ((x - y).abs() as f64) <= tol * 0.5 + 1e-6 * x.abs() as f64,
                        "{x} vs {y}"
                    );
                }
            }
        }
    }
    // The same depth as ray lengths reads back as z-depth.
    let out = dir.path().join("npy");
    let mut opts = ViewsOptions::DEFAULT;
    opts.depth_kind = DepthKind::RayLength;
    let as_ray = read_views(&out.join("transforms.json"), &opts).unwrap();
    let k = as_ray[0].intrinsics;
    let corner = 0; // pixel (0, 0): the ray is the most oblique
    let (x, y) = ((0.5 - k.cx) / k.fl_x, -(0.5 - k.cy) / k.fl_y);
    if let (Some(z), Some(r)) = (
        v[0].depth.get(corner).filter(|d| d.is_finite()),
        as_ray[0].depth.get(corner).filter(|d| d.is_finite()),
    ) {
        let want = *z as f64 / (x * x + y * y + 1.0).sqrt();
        assert!((*r as f64 - want).abs() < 1e-5 * want);
    }
}

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
}

// Issue 22, item 5: malformed transforms.json gives exit 2 naming the frame
// and the field; nothing is written.
#[test]
fn malformed_transforms_name_the_frame_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A valid 4×4 depth map to point at.
    let good = View {
        name: "v".into(),
        camera_to_world: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 3.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
        intrinsics: prim::io::views::Intrinsics {
            fl_x: 4.0,
            fl_y: 4.0,
            cx: 2.0,
            cy: 2.0,
            w: 4,
            h: 4,
        },
        depth: vec![3.0; 16],
        mask: None,
    };
    write_views(&d.join("ok"), &[good], DepthEncoding::Png16 { scale: 1e-3 }).unwrap();
    let id = "[[1,0,0,0],[0,1,0,0],[0,0,1,3],[0,0,0,1]]";
    let cases = [
        (
            "no-intrinsics",
            format!(r#"{{"frames": [{{"transform_matrix": {id}, "depth_file_path": "ok/depth/0000.png"}}]}}"#),
            "frames[0].w",
        ),
        (
            "singular",
            r#"{"w": 4, "h": 4, "fl_x": 4, "frames": [{"transform_matrix": [[0,0,0,0],[0,1,0,0],[0,0,1,3],[0,0,0,1]], "depth_file_path": "ok/depth/0000.png"}]}"#.to_string(),
            "frames[0].transform_matrix",
        ),
        (
            "missing-depth",
            format!(r#"{{"w": 4, "h": 4, "fl_x": 4, "frames": [{{"transform_matrix": {id}, "depth_file_path": "ok/depth/0000.png"}}, {{"transform_matrix": {id}, "depth_file_path": "nope.png"}}]}}"#),
            "frames[1].depth_file_path",
        ),
        (
            "wrong-size",
            format!(r#"{{"w": 8, "h": 4, "fl_x": 4, "frames": [{{"transform_matrix": {id}, "depth_file_path": "ok/depth/0000.png"}}]}}"#),
            "frames[0].depth_file_path",
        ),
        ("not-json", "{\"frames\": [".to_string(), "line"),
    ];
    for (name, text, needle) in cases {
        let input = d.join(format!("{name}.json"));
        write(&input, &text);
        let grid = d.join(format!("{name}.npy"));
        let out = run(&["fuse", input.to_str().unwrap(), "-o", grid.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!grid.exists(), "{name}: output written");
        // The importer reads the same way.
        let prim_out = d.join(format!("{name}.prim"));
        let out = run(&["import", input.to_str().unwrap(), "-o", prim_out.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{name}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(needle), "{name}");
        assert!(!prim_out.exists());
    }
}

fn eval_cd(candidate: &Path, reference: &Path) -> f64 {
    let out = run(&[
        "eval",
        candidate.to_str().unwrap(),
        reference.to_str().unwrap(),
        "--json",
        "--points",
        "30000",
        "--iou-points",
        "30000",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["cd_l2_x1e3"].as_f64().unwrap()
}

// Issue 22, items 3–5 end to end through the binary: render-depth → import
// from the views, against the import from the mesh.
#[test]
fn import_from_depth_maps_matches_import_from_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mesh = common::corpus().join("obj/kaykit_table_medium/table_medium.obj");
    let views = d.join("views");
    let out = run(&[
        "render-depth",
        mesh.to_str().unwrap(),
        "-o",
        views.to_str().unwrap(),
        "--size",
        "384",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let tj = views.join("transforms.json");
    assert!(tj.is_file());
    let grid = d.join("grid.npy");
    let out = run(&["fuse", tj.to_str().unwrap(), "-o", grid.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(grid.is_file() && d.join("grid.json").is_file());
    let from_depth = d.join("depth.prim");
    let from_mesh = d.join("mesh.prim");
    for (input, output) in [(&tj, &from_depth), (&mesh, &from_mesh)] {
        let out = run(&["import", input.to_str().unwrap(), "-o", output.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let cd_depth = eval_cd(&from_depth, &mesh);
    let cd_mesh = eval_cd(&from_mesh, &mesh);
    eprintln!("CD-L2 ×10³: from depth {cd_depth:.4}, from the mesh {cd_mesh:.4}");
    assert!(
        cd_depth <= cd_mesh + 0.05,
        "from depth {cd_depth} vs from the mesh {cd_mesh}"
    );
}
