//! `prim eval` end to end: files in, figures, gates and exit codes out; and
//! `tools/eval-folder` on a small folder.

mod common;
use std::path::Path;
use std::process::{Command, Output};

const PRIM: &str = env!("CARGO_BIN_EXE_prim");

/// Writes the box [lo, hi] as an OBJ of 12 outward triangles.
fn write_box(path: &Path, lo: [f64; 3], hi: [f64; 3]) {
    let mut s = String::new();
    for i in 0..8 {
        let v = [0, 1, 2].map(|k| if (i >> k) & 1 == 1 { hi[k] } else { lo[k] });
        s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    for t in [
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
    ] {
        s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    std::fs::write(path, s).unwrap();
}

fn eval(args: &[&str]) -> Output {
    Command::new(PRIM).arg("eval").args(args).output().unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}): {}\nstderr: {}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn two_boxes(dir: &Path) -> (String, String) {
    let (a, b) = (dir.join("cand.obj"), dir.join("ref.obj"));
    write_box(&a, [0.1, 0.0, 0.0], [1.1, 1.0, 1.0]);
    write_box(&b, [0.0; 3], [1.0; 3]);
    (a.display().to_string(), b.display().to_string())
}

#[test]
fn boxes_from_obj_files_give_the_closed_form_iou() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = two_boxes(dir.path());
    let out = eval(&["--json", "--points", "20000", "--iou-points", "50000", &a, &b]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    // In the frame the candidate spans x ∈ [−0.4, 0.6], clipped by the IoU cube to
    // [−0.4, 0.55]: overlap 0.9, union 1 + 0.95 − 0.9 = 1.05.
    let iou = r["iou"].as_f64().unwrap();
    assert!((iou - 0.9 / 1.05).abs() < 0.02 * 0.9 / 1.05, "IoU {iou}");
    assert_eq!(r["conventions"]["surface_points"], 20000);
    assert_eq!(r["conventions"]["frame_transform"]["scale"], 1.0);
    assert!(r["conventions"]["reference_occupancy"]
        .as_str()
        .unwrap()
        .contains("winding"));
    assert_eq!(r["samples"]["candidate"], 20000);
    assert_eq!(r["f1"].as_array().unwrap().len(), 3);
    assert_eq!(r["checks"].as_array().unwrap().len(), 0);
    assert_eq!(r["candidate"].as_str().unwrap(), a);
    // The same run again: the same bytes.
    let again = eval(&["--json", "--points", "20000", "--iou-points", "50000", &a, &b]);
    assert_eq!(out.stdout, again.stdout);
}

#[test]
fn text_report_prints_figures_and_conventions() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = two_boxes(dir.path());
    let out = eval(&["--points", "5000", "--iou-points", "5000", "--tau", "0.01,0.1", &a, &b]);
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "CD-L1",
        "CD-L2 (x1e3)",
        "F1@0.01",
        "F1@0.1",
        "IoU",
        "conventions:",
        "winding number",
    ] {
        assert!(text.contains(needle), "missing {needle} in\n{text}");
    }
}

#[test]
fn gates_exit_1_and_name_the_figure() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = two_boxes(dir.path());
    let base = ["--json", "--points", "5000", "--iou-points", "5000"];
    let out = eval(&[&base[..], &["--min-iou", "0.99", &a, &b]].concat());
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("below --min-iou"));
    let r = json(&out);
    assert_eq!(r["checks"][0]["name"], "min_iou");
    assert_eq!(r["checks"][0]["passed"], false);

    let out = eval(&[&base[..], &["--max-cd", "1e-9", &a, &b]].concat());
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("CD-L2 x1e3"));
    assert_eq!(json(&out)["checks"][0]["figure"], "cd_l2_x1e3");

    let out = eval(&[&base[..], &["--min-iou", "0.5", "--max-cd", "100", &a, &b]].concat());
    assert_eq!(out.status.code(), Some(0));
    let r = json(&out);
    assert!(r["checks"].as_array().unwrap().iter().all(|c| c["passed"] == true));
}

#[test]
fn errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = two_boxes(dir.path());
    let missing = dir.path().join("missing.obj").display().to_string();
    for args in [
        vec![a.as_str(), missing.as_str()],
        vec!["--tau", "-0.1", &a, &b],
        vec!["--points", "0", &a, &b],
    ] {
        let out = eval(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.starts_with("error: "), "{err}");
    }
    let garbage = dir.path().join("garbage.stl");
    std::fs::write(&garbage, b"not an stl at all").unwrap();
    let out = eval(&[garbage.to_str().unwrap(), &b]);
    assert_eq!(out.status.code(), Some(2));
    // A .prim without primitives has nothing to sample.
    let empty = dir.path().join("empty.prim");
    write_prim(&empty, vec![]);
    let out = eval(&[empty.to_str().unwrap(), &b]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no primitive"));
}

#[test]
fn a_corpus_mesh_against_itself() {
    let corpus = common::corpus();
    let torus = corpus.join("obj/torus.obj").display().to_string();
    let out = eval(&["--json", &torus, &torus]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    assert_eq!(r["iou"], 1.0);
    assert!(r["f1"][0]["f1"].as_f64().unwrap() > 0.95, "{}", r["f1"]);
    assert!(r["normal_consistency"].as_f64().unwrap() > 0.95);
}

#[test]
fn eval_folder_writes_category_means() {
    if Command::new("python3").arg("--version").output().is_err() {
        eprintln!("notice: no python3, test skipped");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (res, refs, out_dir) = (dir.path().join("res"), dir.path().join("ref"), dir.path().join("out"));
    // Category "a" has two shapes, "b" one: the overall mean weighs the categories equally.
    for (cat, name, shift) in [("a", "one", 0.1), ("a", "two", 0.3), ("b", "three", 0.0)] {
        std::fs::create_dir_all(res.join(cat)).unwrap();
        std::fs::create_dir_all(refs.join(cat)).unwrap();
        write_box(
            &res.join(cat).join(format!("{name}.obj")),
            [shift, 0.0, 0.0],
            [1.0 + shift, 1.0, 1.0],
        );
        write_box(&refs.join(cat).join(format!("{name}.obj")), [0.0; 3], [1.0; 3]);
    }
    let tool = concat!(env!("CARGO_MANIFEST_DIR"), "/tools/eval-folder");
    let out = Command::new("python3")
        .args([tool, res.to_str().unwrap(), refs.to_str().unwrap()])
        .args(["--out", out_dir.to_str().unwrap(), "--prim", PRIM])
        .args(["--", "--points", "5000", "--iou-points", "20000"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(out_dir.join("eval-categories.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    let col = rows[0].iter().position(|&h| h == "iou").unwrap();
    let get = |cat: &str| -> f64 { rows.iter().find(|r| r[0] == cat).unwrap()[col].parse().unwrap() };
    let (a, b, overall) = (get("a"), get("b"), get("overall"));
    assert!((overall - 0.5 * (a + b)).abs() < 1e-5, "{a} {b} {overall}");
    assert_eq!(b, 1.0);
    // Category a: IoU 0.9/1.05 and 0.7/1.05 (the candidates clipped at x = 0.55).
    assert!((a - 0.5 * (0.9 / 1.05 + 0.7 / 1.05)).abs() < 0.02, "{a}");
    assert_eq!(rows.iter().find(|r| r[0] == "a").unwrap()[1], "2");
    let md = std::fs::read_to_string(out_dir.join("eval-summary.md")).unwrap();
    assert!(
        md.contains("| **overall** | 3 |") && md.contains("## Conventions"),
        "{md}"
    );
    let shapes = std::fs::read_to_string(out_dir.join("eval-shapes.csv")).unwrap();
    assert_eq!(shapes.lines().count(), 4);

    // A result without a reference is reported and makes the exit status 2.
    write_box(&res.join("b").join("orphan.obj"), [0.0; 3], [1.0; 3]);
    let out = Command::new("python3")
        .args([tool, res.to_str().unwrap(), refs.to_str().unwrap()])
        .args(["--out", out_dir.to_str().unwrap(), "--prim", PRIM])
        .args(["--", "--points", "2000", "--iou-points", "2000"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("orphan"));
}

fn write_prim(path: &Path, prims: Vec<prim::model::Primitive>) {
    prim::io::write_model(path, &prim::model::Model::new(prims), &prim::io::WriteOptions::DEFAULT).unwrap();
}

fn ball(r: f32, t: [f32; 3]) -> prim::model::Primitive {
    use prim::model::{PrimType, Primitive};
    Primitive::new(PrimType::Superellipsoid, [r; 3], [1.0, 1.0], t, [0.0; 3]).unwrap()
}

/// Writes a UV sphere of radius r about the origin as an OBJ (outward).
fn write_sphere(path: &Path, r: f64, nu: usize, nv: usize) {
    use std::f64::consts::PI;
    let mut s = format!("v 0 0 {}\n", -r);
    for j in 1..nv {
        let th = -PI / 2.0 + PI * j as f64 / nv as f64;
        for i in 0..nu {
            let ph = 2.0 * PI * i as f64 / nu as f64;
            s += &format!(
                "v {} {} {}\n",
                r * th.cos() * ph.cos(),
                r * th.cos() * ph.sin(),
                r * th.sin()
            );
        }
    }
    s += &format!("v 0 0 {r}\n");
    let top = 1 + (nv - 1) * nu + 1; // 1-based
    let ring = |j: usize, i: usize| 2 + (j - 1) * nu + i % nu;
    for i in 0..nu {
        s += &format!("f 1 {} {}\n", ring(1, i + 1), ring(1, i));
        s += &format!("f {top} {} {}\n", ring(nv - 1, i), ring(nv - 1, i + 1));
    }
    for j in 1..nv - 1 {
        for i in 0..nu {
            let (a, b, c, d) = (ring(j, i), ring(j, i + 1), ring(j + 1, i), ring(j + 1, i + 1));
            s += &format!("f {a} {b} {d}\nf {a} {d} {c}\n");
        }
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_prim_ball_against_a_larger_mesh_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let (cand, reference) = (dir.path().join("ball.prim"), dir.path().join("sphere.obj"));
    write_prim(&cand, vec![ball(1.0, [0.0; 3])]);
    write_sphere(&reference, 1.1, 256, 128);
    let out = eval(&["--json", cand.to_str().unwrap(), reference.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    // Frame scale 1 / 2.2: the gap 0.1 becomes 0.04545; IoU = (1 / 1.1)³.
    let gap = 0.1 / 2.2;
    let cd = r["cd_l1"].as_f64().unwrap();
    assert!((cd - gap).abs() < 0.02 * gap, "CD-L1 {cd} vs {gap}");
    let iou = r["iou"].as_f64().unwrap();
    let want = (1.0f64 / 1.1).powi(3);
    assert!((iou - want).abs() < 0.02 * want, "IoU {iou} vs {want}");
    let occ = r["conventions"]["candidate_occupancy"].as_str().unwrap();
    assert!(occ.contains("gauge") && occ.contains("tessellated"), "{occ}");
    assert!(r["conventions"]["reference_occupancy"]
        .as_str()
        .unwrap()
        .contains("winding"));
}

#[test]
fn a_prim_union_has_its_outer_surface_sampled() {
    use prim::model::{PrimType, Primitive};
    let dir = tempfile::tempdir().unwrap();
    let (cand, reference) = (dir.path().join("two.prim.json"), dir.path().join("box.obj"));
    // Two cuboids [0, 1]³ and [0.5, 1.5] × [0, 1]² make the box [0, 1.5] × [0, 1]².
    let cuboid = |x: f32| Primitive::new(PrimType::Cuboid, [0.5; 3], [0.1, 0.1], [x, 0.5, 0.5], [0.0; 3]).unwrap();
    write_prim(&cand, vec![cuboid(0.5), cuboid(1.0)]);
    write_box(&reference, [0.0; 3], [1.5, 1.0, 1.0]);
    let (c, r) = (cand.to_str().unwrap(), reference.to_str().unwrap());
    let outer = json(&eval(&["--json", "--min-iou", "0.99", c, r]));
    assert_eq!(outer["checks"][0]["passed"], true);
    assert!(outer["f1"][0]["precision"].as_f64().unwrap() > 0.99, "{}", outer["f1"]);
    let drawn = outer["samples"]["candidate_drawn"].as_f64().unwrap() / 100_000.0;
    assert!((drawn - 1.2).abs() < 0.03, "draw ratio {drawn}");
    let concat = json(&eval(&["--json", "--concatenated", c, r]));
    let p = concat["f1"][0]["precision"].as_f64().unwrap();
    assert!((0.83..0.86).contains(&p), "precision {p}");
    // The .prim against itself: IoU exactly 1.
    let same = json(&eval(&["--json", "--points", "5000", c, c]));
    assert_eq!(same["iou"], 1.0);
}

#[test]
fn the_json_is_byte_identical_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let (cand, reference) = (dir.path().join("balls.prim"), dir.path().join("box.obj"));
    // Overlapping balls: the outer-surface rejection path runs too.
    write_prim(
        &cand,
        vec![
            ball(0.6, [0.0; 3]),
            ball(0.5, [0.6, 0.1, 0.0]),
            ball(0.4, [0.3, 0.5, 0.2]),
        ],
    );
    write_box(&reference, [-0.6; 3], [1.0, 0.9, 0.6]);
    let run = |threads: &str| {
        let out = Command::new(PRIM)
            .env("RAYON_NUM_THREADS", threads)
            .args(["eval", "--json", "--points", "20000", "--iou-points", "20000"])
            .args([&cand, &reference])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        out.stdout
    };
    let one = run("1");
    assert_eq!(one, run("2"));
    assert_eq!(one, run("3"));
}
