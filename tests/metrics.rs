//! Tests of `prim::metrics` (docs/design.md §7) on generated shapes with exact inside tests
//! and closed-form answers.

use prim::metrics::{
    compare_samples, evaluate, sample_surface, EvalOptions, EvalPart, EvalReport, EvalShape, Frame, NearestTree,
    SurfaceSamples,
};
use prim::model::TriMesh;
use prim::ErrorKind;
use proptest::prelude::*;
use std::f64::consts::PI;

/// An axis-aligned box [lo, hi] as 12 outward triangles.
fn box_mesh(lo: [f64; 3], hi: [f64; 3]) -> TriMesh {
    let v: Vec<[f32; 3]> = (0..8)
        .map(|i| [0, 1, 2].map(|k| if (i >> k) & 1 == 1 { hi[k] as f32 } else { lo[k] as f32 }))
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    let m = TriMesh::new(v, t).unwrap();
    assert!(m.signed_volume() > 0.0, "box must be outward");
    m
}

fn in_box(lo: [f64; 3], hi: [f64; 3]) -> impl Fn([f64; 3]) -> bool + Sync {
    move |p| (0..3).all(|k| p[k] > lo[k] && p[k] < hi[k])
}

fn box_shape(lo: [f64; 3], hi: [f64; 3]) -> EvalShape<'static> {
    EvalShape::new(vec![EvalPart::new(box_mesh(lo, hi), in_box(lo, hi))], "exact box test").unwrap()
}

/// A UV sphere of radius r about c: `nu` longitudes, `nv` latitude bands, outward.
fn sphere_mesh(c: [f64; 3], r: f64, nu: u32, nv: u32) -> TriMesh {
    let mut v = vec![[c[0] as f32, c[1] as f32, (c[2] - r) as f32]];
    for j in 1..nv {
        let theta = -PI / 2.0 + PI * j as f64 / nv as f64;
        for i in 0..nu {
            let phi = 2.0 * PI * i as f64 / nu as f64;
            v.push([
                (c[0] + r * theta.cos() * phi.cos()) as f32,
                (c[1] + r * theta.cos() * phi.sin()) as f32,
                (c[2] + r * theta.sin()) as f32,
            ]);
        }
    }
    v.push([c[0] as f32, c[1] as f32, (c[2] + r) as f32]);
    let top = v.len() as u32 - 1;
    let ring = |j: u32, i: u32| 1 + (j - 1) * nu + i % nu;
    let mut t = Vec::new();
    for i in 0..nu {
        t.push([0, ring(1, i + 1), ring(1, i)]);
        t.push([top, ring(nv - 1, i), ring(nv - 1, i + 1)]);
    }
    for j in 1..nv - 1 {
        for i in 0..nu {
            let (a, b, c2, d) = (ring(j, i), ring(j, i + 1), ring(j + 1, i), ring(j + 1, i + 1));
            t.push([a, b, d]);
            t.push([a, d, c2]);
        }
    }
    let m = TriMesh::new(v, t).unwrap();
    assert!(m.signed_volume() > 0.0, "sphere must be outward");
    m
}

fn sphere_shape(c: [f64; 3], r: f64) -> EvalShape<'static> {
    let inside = move |p: [f64; 3]| (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>() < r * r;
    EvalShape::new(
        vec![EvalPart::new(sphere_mesh(c, r, 192, 96), inside)],
        "exact sphere test",
    )
    .unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn identity_gives_iou_one_and_cd_at_the_sampling_floor() {
    let s = box_shape([0.0, 0.0, 0.0], [1.0, 0.8, 0.6]);
    let r = evaluate(&s, &s, &EvalOptions::DEFAULT).unwrap();
    assert_eq!(r.iou, Some(1.0));
    // Two independent uniform samplings of density λ = N / A: the mean nearest-
    // neighbour distance of a planar Poisson process is 1 / (2 √λ), the mean
    // squared one 1 / (π λ). The box's area in frame units is 3.76.
    let lambda: f64 = 100_000.0 / 3.76;
    let floor_l1 = 0.5 / lambda.sqrt();
    let floor_l2 = 1.0 / (PI * lambda);
    assert!(rel(r.cd_l1, floor_l1) < 0.05, "CD-L1 {} vs floor {floor_l1}", r.cd_l1);
    assert!(rel(r.cd_l2, floor_l2) < 0.08, "CD-L2 {} vs floor {floor_l2}", r.cd_l2);
    assert!((r.cd_l2_x1e3 - r.cd_l2 * 1e3).abs() < 1e-15);
    // P(d < 0.01) = 1 − exp(−λπτ²) ≈ 0.9998.
    assert!(r.f1[0].precision > 0.999 && r.f1[0].recall > 0.999, "{:?}", r.f1[0]);
    assert!(r.normal_consistency > 0.99 && r.normal_consistency_signed > 0.99);
    assert_eq!(r.samples.candidate, 100_000);
    assert_eq!(r.samples.reference, 100_000);
    assert_eq!(r.samples.iou_points, 100_000);
}

#[test]
fn concentric_spheres_cd_l1_is_the_gap() {
    // Reference radius 1, candidate 0.9: the frame scale is 1/2, so the gap is 0.05.
    let reference = sphere_shape([0.3, -0.2, 0.1], 1.0);
    let candidate = sphere_shape([0.3, -0.2, 0.1], 0.9);
    let r = evaluate(&candidate, &reference, &EvalOptions::DEFAULT).unwrap();
    let delta = 0.05;
    assert!(rel(r.cd_l1, delta) < 0.02, "CD-L1 {} vs {delta}", r.cd_l1);
    assert!(
        rel(r.cd_l2, delta * delta) < 0.02,
        "CD-L2 {} vs {}",
        r.cd_l2,
        delta * delta
    );
    assert!(rel(r.candidate_to_reference.mean_distance, delta) < 0.02);
    assert!(rel(r.reference_to_candidate.mean_distance, delta) < 0.02);
    // Nothing is within τ = 0.01 of a surface 0.05 away.
    assert_eq!(r.f1[0].f1, 0.0);
    // IoU of nested balls = (r/R)³.
    let iou = r.iou.unwrap();
    assert!(rel(iou, 0.9f64.powi(3)) < 0.02, "IoU {iou}");
    assert!(r.normal_consistency > 0.99 && r.normal_consistency_signed > 0.99);
}

/// Length of [a, b] ∩ [−h, h].
fn clipped(a: f64, b: f64, h: f64) -> f64 {
    (b.min(h) - a.max(-h)).max(0.0)
}

#[test]
fn shifted_box_iou_in_closed_form() {
    let (lo, hi) = ([0.0, 0.0, 0.0], [1.0, 0.8, 0.6]);
    let shift = [0.25, 0.1, -0.05];
    let reference = box_shape(lo, hi);
    let candidate = box_shape([0, 1, 2].map(|k| lo[k] + shift[k]), [0, 1, 2].map(|k| hi[k] + shift[k]));
    let r = evaluate(&candidate, &reference, &EvalOptions::DEFAULT).unwrap();
    // In the frame the reference is [−.5, .5] × [−.4, .4] × [−.3, .3]; IoU counts only
    // what lies in the cube [−0.55, 0.55]³, so clip the candidate to it.
    let h = 0.55;
    let half = [0.5, 0.4, 0.3];
    let mut inter = 1.0;
    let mut cand = 1.0;
    for k in 0..3 {
        let (a, b) = (-half[k] + shift[k], half[k] + shift[k]);
        inter *= clipped(a.max(-half[k]), b.min(half[k]), h);
        cand *= clipped(a, b, h);
    }
    let vol_ref = 1.0 * 0.8 * 0.6;
    let expected = inter / (vol_ref + cand - inter);
    let iou = r.iou.unwrap();
    assert!(rel(iou, expected) < 0.02, "IoU {iou} vs {expected}");
    // The count behind it: inside-both over the cube's volume is the overlap volume.
    let frac = r.samples.iou_inside_both as f64 / r.samples.iou_points as f64;
    assert!(rel(frac * 1.1f64.powi(3), inter) < 0.02);
}

fn samples_of(shape: &EvalShape, frame: &Frame, n: usize, stream: u64) -> SurfaceSamples {
    sample_surface(shape, frame, n, 11, stream, true).unwrap()
}

#[test]
fn swapped_sample_sets_give_the_same_chamfer_and_swapped_precision_recall() {
    let a = box_shape([0.0; 3], [1.0, 0.8, 0.6]);
    let b = sphere_shape([0.5, 0.4, 0.3], 0.45);
    let frame = Frame::of(&a).unwrap();
    let p = samples_of(&a, &frame, 20_000, 1);
    let q = samples_of(&b, &frame, 30_000, 2);
    let taus = [0.01, 0.02, 0.05, 0.2];
    let pq = compare_samples(&p, &q, &taus).unwrap();
    let qp = compare_samples(&q, &p, &taus).unwrap();
    assert_eq!(pq.cd_l1, qp.cd_l1);
    assert_eq!(pq.cd_l2, qp.cd_l2);
    assert_eq!(pq.normal_consistency, qp.normal_consistency);
    assert_eq!(pq.normal_consistency_signed, qp.normal_consistency_signed);
    assert_eq!(pq.candidate_to_reference, qp.reference_to_candidate);
    for (x, y) in pq.f1.iter().zip(&qp.f1) {
        assert_eq!((x.precision, x.recall, x.f1), (y.recall, y.precision, y.f1));
    }
    // A sample set against itself: all zero, all one.
    let pp = compare_samples(&p, &p, &taus).unwrap();
    assert_eq!((pp.cd_l1, pp.cd_l2), (0.0, 0.0));
    assert!(pp.f1.iter().all(|s| s.f1 == 1.0));
    assert!((pp.normal_consistency - 1.0).abs() < 1e-12);
}

#[test]
fn swapped_roles_with_a_shared_frame_are_symmetric() {
    // A cube and its inscribed sphere have the same bounding box, so the same frame.
    let cube = box_shape([-1.0; 3], [1.0; 3]);
    let ball = sphere_shape([0.0; 3], 1.0);
    let opts = EvalOptions::DEFAULT;
    let ab = evaluate(&cube, &ball, &opts).unwrap();
    let ba = evaluate(&ball, &cube, &opts).unwrap();
    // The same IoU points and inside tests: exactly equal, and π/6 in closed form.
    assert_eq!(ab.iou, ba.iou);
    assert!(rel(ab.iou.unwrap(), PI / 6.0) < 0.02);
    assert!(rel(ab.cd_l1, ba.cd_l1) < 0.02, "{} {}", ab.cd_l1, ba.cd_l1);
    assert!(rel(ab.cd_l2, ba.cd_l2) < 0.02);
    for (x, y) in ab.f1.iter().zip(&ba.f1) {
        assert!((x.precision - y.recall).abs() < 0.01 && (x.recall - y.precision).abs() < 0.01);
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let a = box_shape([0.0; 3], [1.0, 0.8, 0.6]);
    let b = EvalShape::new(
        vec![
            EvalPart::new(box_mesh([0.0; 3], [0.6, 0.8, 0.6]), in_box([0.0; 3], [0.6, 0.8, 0.6])),
            EvalPart::new(
                box_mesh([0.4, 0.0, 0.0], [1.1, 0.7, 0.5]),
                in_box([0.4, 0.0, 0.0], [1.1, 0.7, 0.5]),
            ),
        ],
        "two boxes",
    )
    .unwrap();
    let opts = EvalOptions::DEFAULT
        .with_points(30_000)
        .with_iou_points(30_000)
        .with_seed(3);
    let run = |threads: usize| -> EvalReport {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| evaluate(&b, &a, &opts).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    // A different seed gives different samples.
    let other = evaluate(&b, &a, &opts.clone().with_seed(4)).unwrap();
    assert_ne!(one.cd_l1, other.cd_l1);
}

#[test]
fn outer_surface_of_the_union_drops_inner_faces() {
    // Two unit cubes overlapping by half make the box [0, 1.5] × [0, 1]². Of their
    // area 12, the two unit faces strictly inside the other cube are dropped; the
    // coplanar strips where both cubes' side faces coincide are on the boundary, not
    // inside, so both keep them (kept area 10).
    let parts = || {
        vec![
            EvalPart::new(box_mesh([0.0; 3], [1.0; 3]), in_box([0.0; 3], [1.0; 3])),
            EvalPart::new(
                box_mesh([0.5, 0.0, 0.0], [1.5, 1.0, 1.0]),
                in_box([0.5, 0.0, 0.0], [1.5, 1.0, 1.0]),
            ),
        ]
    };
    let candidate = EvalShape::new(parts(), "union of two boxes").unwrap();
    let reference = box_shape([0.0; 3], [1.5, 1.0, 1.0]);
    let outer = evaluate(&candidate, &reference, &EvalOptions::DEFAULT).unwrap();
    let concat = evaluate(&candidate, &reference, &EvalOptions::DEFAULT.with_concatenated(true)).unwrap();
    assert_eq!(outer.iou, Some(1.0));
    assert_eq!(concat.iou, Some(1.0));
    assert!(outer.f1[0].precision > 0.999, "{:?}", outer.f1[0]);
    // The candidate drew 12/10 of its samples to keep 100k on the outer surface.
    let ratio = outer.samples.candidate_drawn as f64 / outer.samples.candidate as f64;
    assert!(rel(ratio, 12.0 / 10.0) < 0.02, "draw ratio {ratio}");
    // Concatenated: a sixth of the samples lie on the two inner faces, and only the
    // strips within τ = 0.01 (0.015 model units) of their four edges are near the
    // reference: precision ≈ (10 + 2 · 4 · 0.015) / 12 = 0.843.
    let p = concat.f1[0].precision;
    assert!((0.83..0.86).contains(&p), "precision {p}");
    assert_eq!(concat.samples.candidate_drawn, concat.samples.candidate);
    assert!(concat.conventions.candidate_surface.starts_with("concatenated"));
    assert!(outer.conventions.candidate_surface.starts_with("outer surface"));
}

#[test]
fn the_report_states_its_conventions() {
    let s = box_shape([0.0; 3], [2.0, 1.0, 1.0]);
    let opts = EvalOptions::DEFAULT
        .with_points(2_000)
        .with_iou_points(2_000)
        .with_seed(9);
    let r = evaluate(&s, &s, &opts).unwrap();
    let c = &r.conventions;
    assert_eq!(c.frame_transform.centre, [1.0, 0.5, 0.5]);
    assert_eq!(c.frame_transform.scale, 0.5);
    assert_eq!((c.surface_points, c.seed, c.iou_half_extent), (2_000, 9, 0.55));
    assert_eq!(c.taus, vec![0.01, 0.02, 0.05]);
    assert_eq!(c.candidate_occupancy, "exact box test");
    let json = serde_json::to_value(&r).unwrap();
    for key in [
        "cd_l1",
        "cd_l2",
        "cd_l2_x1e3",
        "f1",
        "normal_consistency",
        "iou",
        "conventions",
    ] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    assert_eq!(json["conventions"]["seed"], 9);
    let text = r.to_string();
    for needle in [
        "CD-L2 (x1e3)",
        "F1@0.01",
        "conventions:",
        "SplitMix64",
        "[-0.55, 0.55]^3",
        "seed 9",
    ] {
        assert!(text.contains(needle), "text report lacks {needle}:\n{text}");
    }
}

#[test]
fn bad_options_and_shapes_are_parameter_errors() {
    let s = box_shape([0.0; 3], [1.0; 3]);
    let bad = [
        EvalOptions::DEFAULT.with_points(0),
        EvalOptions::DEFAULT.with_iou_points(EvalOptions::MAX_POINTS + 1),
        EvalOptions::DEFAULT.with_taus(vec![]),
        EvalOptions::DEFAULT.with_taus(vec![0.01, -0.02]),
        EvalOptions::DEFAULT.with_taus(vec![f64::NAN]),
    ];
    for o in bad {
        let e = evaluate(&s, &s, &o).unwrap_err();
        assert!(matches!(e.kind(), ErrorKind::Parameter { .. }), "{e}");
    }
    assert!(EvalShape::new(vec![], "nothing").is_err());
    let flat = TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 2]]).unwrap();
    let point = EvalShape::new(vec![EvalPart::new(flat, |_: [f64; 3]| false)], "none").unwrap();
    let e = evaluate(&s, &point, &EvalOptions::DEFAULT).unwrap_err();
    assert!(matches!(e.kind(), ErrorKind::Parameter { .. }), "{e}");
    let e = evaluate(&point, &s, &EvalOptions::DEFAULT).unwrap_err();
    assert!(matches!(e.kind(), ErrorKind::Parameter { .. }), "{e}");
}

#[test]
fn an_open_inside_test_gives_undefined_iou() {
    // A surface whose inside test is always false (an open sheet): IoU has no union.
    let sheet = TriMesh::new(
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]],
        vec![[0, 1, 2], [1, 3, 2]],
    )
    .unwrap();
    let s = EvalShape::new(vec![EvalPart::new(sheet, |_: [f64; 3]| false)], "never inside").unwrap();
    let opts = EvalOptions::DEFAULT.with_points(5_000).with_iou_points(5_000);
    let r = evaluate(&s, &s, &opts).unwrap();
    assert_eq!(r.iou, None);
    assert_eq!(serde_json::to_value(&r).unwrap()["iou"], serde_json::Value::Null);
    assert!(r.f1[2].f1 > 0.99);
}

/// A shape moved by x ↦ s·x + t, with its inside test moved to match.
fn moved_box(lo: [f64; 3], hi: [f64; 3], s: f64, t: [f64; 3]) -> EvalShape<'static> {
    let m = |p: [f64; 3]| [0, 1, 2].map(|k| s * p[k] + t[k]);
    let mut mesh = box_mesh(lo, hi);
    mesh.map_positions(m);
    let inside = in_box(lo, hi);
    let back = move |p: [f64; 3]| inside([0, 1, 2].map(|k| (p[k] - t[k]) / s));
    EvalShape::new(vec![EvalPart::new(mesh, back)], "moved box").unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    // The tree's answer is the brute-force nearest distance, also for queries far
    // outside the point cloud and for clouds with repeated points.
    #[test]
    fn nearest_tree_matches_brute_force(
        pts in prop::collection::vec(prop::array::uniform3(-1.0f64..1.0), 1..400),
        queries in prop::collection::vec(prop::array::uniform3(-5.0f64..5.0), 1..50),
        flat in any::<bool>(),
    ) {
        let mut pts = pts;
        if flat {
            // A flat, partly duplicated cloud: the degenerate case for split choices.
            for p in &mut pts { p[2] = 0.0; }
            let copy = pts.clone();
            pts.extend(copy);
        }
        let tree = NearestTree::new(&pts).unwrap();
        for q in &queries {
            let (d2, i) = tree.nearest(q).unwrap();
            let brute = pts.iter().map(|p| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>()).fold(f64::INFINITY, f64::min);
            prop_assert_eq!(d2, brute);
            let p = pts[i];
            prop_assert_eq!((0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>(), d2);
        }
    }

    // In the reference frame, moving and scaling both shapes together changes nothing.
    #[test]
    fn translation_and_scale_invariance(
        s in 0.1f64..10.0,
        t in prop::array::uniform3(-5.0f64..5.0),
        dx in 0.05f64..0.4,
    ) {
        let (lo, hi) = ([0.0; 3], [1.0, 0.7, 0.5]);
        let shifted = |s, t| moved_box([dx, 0.0, 0.02], [1.0 + dx, 0.7, 0.52], s, t);
        let opts = EvalOptions::DEFAULT.with_points(4_000).with_iou_points(8_000);
        let base = evaluate(&shifted(1.0, [0.0; 3]), &moved_box(lo, hi, 1.0, [0.0; 3]), &opts).unwrap();
        let moved = evaluate(&shifted(s, t), &moved_box(lo, hi, s, t), &opts).unwrap();
        prop_assert!(rel(moved.cd_l1, base.cd_l1) < 1e-3, "{} {}", moved.cd_l1, base.cd_l1);
        prop_assert!(rel(moved.cd_l2, base.cd_l2) < 2e-3);
        prop_assert!((moved.iou.unwrap() - base.iou.unwrap()).abs() < 2e-3);
        for (a, b) in moved.f1.iter().zip(&base.f1) {
            prop_assert!((a.f1 - b.f1).abs() < 3e-3);
        }
        prop_assert!((moved.normal_consistency - base.normal_consistency).abs() < 1e-3);
    }

    // A shape against itself: IoU exactly 1, F1 at the largest τ 1, NC ≈ 1.
    // Aspect ratios up to 7.5: a box 13× longer than thick (2.62 × 0.2 × 0.2
    // once failed NC > 0.95) has, at 4k samples, too many samples whose
    // neighbour lies across an edge for NC to say anything.
    #[test]
    fn zero_on_identity(ext in prop::array::uniform3(0.4f64..3.0), t in prop::array::uniform3(-3.0f64..3.0)) {
        let s = moved_box([0.0; 3], ext, 1.0, t);
        let opts = EvalOptions::DEFAULT.with_points(4_000).with_iou_points(8_000);
        let r = evaluate(&s, &s, &opts).unwrap();
        prop_assert_eq!(r.iou, Some(1.0));
        prop_assert!(r.f1[2].f1 > 0.99, "{:?}", r.f1[2]);
        prop_assert!(r.cd_l1 < 0.02);
        prop_assert!(r.normal_consistency > 0.95);
    }
}

/// Timing of the 100k × 100k case (run with `--ignored --nocapture`; no time is asserted).
#[test]
#[ignore]
fn bench_100k() {
    use std::time::Instant;
    let a = sphere_shape([0.0; 3], 1.0);
    let b = box_shape([-0.8; 3], [0.8; 3]);
    let frame = Frame::of(&a).unwrap();
    let t = Instant::now();
    let p = sample_surface(&b, &frame, 100_000, 0, 1, true).unwrap();
    let q = sample_surface(&a, &frame, 100_000, 0, 2, true).unwrap();
    let sampling = t.elapsed();
    let t = Instant::now();
    let m = compare_samples(&p, &q, &[0.01, 0.02, 0.05]).unwrap();
    let nn = t.elapsed();
    let t = Instant::now();
    let r = evaluate(&b, &a, &EvalOptions::DEFAULT).unwrap();
    let total = t.elapsed();
    println!(
        "threads {}: sampling 2 x 100k {sampling:?}, NN both ways + metrics {nn:?}, evaluate() {total:?} (cd_l1 {} = {})",
        rayon::current_num_threads(),
        m.cd_l1,
        r.cd_l1
    );
}

fn write_obj(path: &std::path::Path, m: &TriMesh) {
    use std::fmt::Write;
    let mut s = String::new();
    for p in m.positions() {
        writeln!(s, "v {} {} {}", p[0], p[1], p[2]).unwrap();
    }
    for t in m.triangles() {
        writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
    }
    std::fs::write(path, s).unwrap();
}

/// Writes a box, a sphere and the report of one against the other for
/// `tools/crosscheck_metrics.py --report` (run with `--ignored`; it prints the command).
#[test]
#[ignore]
fn dump_crosscheck_fixture() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("metrics-crosscheck");
    std::fs::create_dir_all(&dir).unwrap();
    let (c, r) = ([0.1, 0.0, 0.05], 0.55);
    let ball = sphere_shape(c, r);
    let cube = box_shape([-0.5, -0.45, -0.4], [0.5, 0.45, 0.4]);
    let report = evaluate(&ball, &cube, &EvalOptions::DEFAULT).unwrap();
    write_obj(&dir.join("candidate.obj"), ball.parts()[0].surface());
    write_obj(&dir.join("reference.obj"), cube.parts()[0].surface());
    std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(&report).unwrap()).unwrap();
    println!(
        "tools/crosscheck_metrics.py --report {0}/report.json --pair {0}/candidate.obj {0}/reference.obj",
        dir.display()
    );
}
