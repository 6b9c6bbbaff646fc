//! Batch import through the real binary (issue 19): folders and lists, error
//! rows, resume, shards, the summary and the fidelity gate. The meshes are
//! small generated boxes on a coarse grid, plus two corpus files, so the
//! whole file stays a few seconds of CPU.

mod common;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const PRIM: &str = env!("CARGO_BIN_EXE_prim");

/// An OBJ of the axis-aligned boxes `(centre, half sizes)`.
fn boxes_obj(boxes: &[([f64; 3], [f64; 3])]) -> String {
    let mut s = String::new();
    let mut base = 0;
    for (c, h) in boxes {
        for i in 0..8 {
            let sx = if i & 1 == 0 { -1.0 } else { 1.0 };
            let sy = if i & 2 == 0 { -1.0 } else { 1.0 };
            let sz = if i & 4 == 0 { -1.0 } else { 1.0 };
            s += &format!("v {} {} {}\n", c[0] + sx * h[0], c[1] + sy * h[1], c[2] + sz * h[2]);
        }
        // Outward quads of the cube with vertex bits (x, y, z).
        for q in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            let v = q.map(|k| k + base + 1);
            s += &format!("f {} {} {}\nf {} {} {}\n", v[0], v[1], v[2], v[0], v[2], v[3]);
        }
        base += 8;
    }
    s
}

/// A folder of generated meshes: `n` boxes (some in `sub/`) and, with
/// `broken`, one OBJ that is not a mesh.
fn make_folder(dir: &Path, n: usize, broken: bool) -> Vec<String> {
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let mut names = Vec::new();
    for i in 0..n {
        let rel = if i % 2 == 0 {
            format!("box{i}.obj")
        } else {
            format!("sub/box{i}.obj")
        };
        let w = 0.3 + 0.1 * i as f64;
        let mut b = vec![([0.0, 0.0, 0.0], [w, 0.4, 0.25])];
        if i % 3 == 1 {
            b.push(([0.0, 0.0, 0.6], [0.2, 0.2, 0.35]));
        }
        std::fs::write(dir.join(&rel), boxes_obj(&b)).unwrap();
        names.push(rel);
    }
    if broken {
        std::fs::write(dir.join("sub/broken.obj"), "v 1 2\nf 1 2 9\n").unwrap();
        names.push("sub/broken.obj".to_string());
    }
    // Not a mesh extension: never taken from a folder.
    std::fs::write(dir.join("notes.txt"), "not a mesh").unwrap();
    names.sort();
    names
}

fn prim(args: &[&str]) -> Output {
    Command::new(PRIM).args(args).output().expect("run prim")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every `.prim` under `dir`, relative, `/`-separated.
fn outputs(dir: &Path) -> BTreeSet<String> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeSet<String>) {
        let Ok(entries) = std::fs::read_dir(d) else { return };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else if p.extension().is_some_and(|x| x == "prim") {
                out.insert(p.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/"));
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(dir, dir, &mut out);
    out
}

fn prim_name(rel: &str) -> String {
    format!("{}.prim", rel.rsplit_once('.').unwrap().0)
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "input,output,status,error,triangles,primitives,bytes_in,bytes_out,ratio,seconds,tries,cd_l2,f1,iou"
    );
    // The generated names and errors here hold no commas or quotes except
    // inside quoted error fields, which come last but two: split simply and
    // keep the status column, which never moves.
    lines.map(split_csv).collect()
}

fn split_csv(line: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                out.last_mut().unwrap().push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(String::new()),
            (c, _) => out.last_mut().unwrap().push(c),
        }
    }
    out
}

const FAST: &[&str] = &["--resolution", "20"];

#[test]
fn folder_batch_error_row_resume_force_and_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    let names = make_folder(&input, 4, true);
    let summary = tmp.path().join("s.csv");
    let mut args = vec![
        "import",
        s(&input),
        "-o",
        s(&out),
        "--summary",
        s(&summary),
        "--jobs",
        "2",
    ];
    args.extend(FAST);
    let first = prim(&args);
    // One bad file: an error row and exit 1 at the end, never the end of the run.
    assert_eq!(
        first.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let stderr = String::from_utf8_lossy(&first.stderr);
    assert!(stderr.contains("sub/broken.obj"), "{stderr}");
    let expected: BTreeSet<String> = names
        .iter()
        .filter(|n| !n.contains("broken"))
        .map(|n| prim_name(n))
        .collect();
    assert_eq!(outputs(&out), expected, "the output tree mirrors the input tree");
    let rows = csv_rows(&summary);
    assert_eq!(rows.len(), names.len() + 1, "a row per input and the totals row");
    for (row, name) in rows.iter().zip(&names) {
        assert_eq!(&row[0], name);
        let status = if name.contains("broken") { "failed" } else { "ok" };
        assert_eq!(row[2], status, "{row:?}");
        if status == "failed" {
            assert!(!row[3].is_empty(), "an error row says why: {row:?}");
        } else {
            assert!(row[5].parse::<u64>().unwrap() >= 1, "primitives: {row:?}");
            assert!(row[7].parse::<u64>().unwrap() > 40, "bytes out: {row:?}");
        }
    }
    let total = rows.last().unwrap();
    assert_eq!(total[2], "total");
    assert_eq!(total[0], names.len().to_string());
    assert!(total[3].contains("failed=1"), "{total:?}");
    let bytes: Vec<Vec<u8>> = expected.iter().map(|n| std::fs::read(out.join(n)).unwrap()).collect();

    // Second run: everything up to date is skipped, quickly.
    let t = std::time::Instant::now();
    let second = prim(&args);
    assert!(t.elapsed().as_secs_f64() < 2.0, "the second run took {:?}", t.elapsed());
    assert_eq!(second.status.code(), Some(1));
    let rows = csv_rows(&summary);
    for (row, name) in rows.iter().zip(&names) {
        let status = if name.contains("broken") { "failed" } else { "skipped" };
        assert_eq!(row[2], status, "{row:?}");
    }
    let stdout = String::from_utf8_lossy(&second.stdout);
    assert!(stdout.contains("0 imported, 4 up to date"), "{stdout}");

    // --force redoes them, and the same input and options give the same bytes.
    let mut forced = args.clone();
    forced.push("--force");
    assert_eq!(prim(&forced).status.code(), Some(1));
    let again: Vec<Vec<u8>> = expected.iter().map(|n| std::fs::read(out.join(n)).unwrap()).collect();
    assert_eq!(bytes, again);
    assert!(csv_rows(&summary)[..names.len()]
        .iter()
        .all(|r| r[2] == if r[0].contains("broken") { "failed" } else { "ok" }));

    // Other settings are not up to date: the outputs are redone.
    let mut other = args.clone();
    other.extend(["--max-primitives", "1"]);
    let third = prim(&other);
    let stdout = String::from_utf8_lossy(&third.stdout);
    assert!(stdout.contains("4 imported, 0 up to date"), "{stdout}");
}

#[test]
fn shards_cover_every_file_exactly_once() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let names = make_folder(&input, 7, false);
    let mut seen: Vec<String> = Vec::new();
    for i in 0..3 {
        let out = tmp.path().join(format!("out{i}"));
        let shard = format!("{i}/3");
        let summary = tmp.path().join(format!("s{i}.jsonl"));
        let mut args = vec![
            "import",
            s(&input),
            "-o",
            s(&out),
            "--shard",
            &shard,
            "--summary",
            s(&summary),
        ];
        args.extend(FAST);
        let o = prim(&args);
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
        let files = outputs(&out);
        // The JSONL summary: one object per file, then {"totals": ...}.
        let text = std::fs::read_to_string(&summary).unwrap();
        let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        let (totals, rows) = lines.split_last().unwrap();
        assert_eq!(totals["totals"]["files"].as_u64(), Some(files.len() as u64));
        assert_eq!(rows.len(), files.len());
        seen.extend(files);
    }
    seen.sort();
    let expected: Vec<String> = names.iter().map(|n| prim_name(n)).collect();
    assert_eq!(seen, expected, "the three shards together take every file once");
}

#[test]
fn list_file_and_corpus_files() {
    let tmp = tempfile::tempdir().unwrap();
    let corpus = common::corpus();
    let good = corpus.join("broken/control_valid_box.obj");
    let bad = corpus.join("broken/obj_face_index_out_of_range.obj");
    let missing = tmp.path().join("missing.obj");
    let list = tmp.path().join("list.txt");
    std::fs::write(
        &list,
        format!("# comment\n{}\n\n{}\r\n{}\n", s(&good), s(&bad), s(&missing)),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let o = prim(&[
        "import",
        "--list",
        s(&list),
        "-o",
        s(&out),
        "--json",
        "--resolution",
        "24",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let files = report["files"].as_array().unwrap();
    let status = |name: &str| {
        files
            .iter()
            .find(|f| f["input"].as_str().unwrap().ends_with(name))
            .map(|f| f["status"].as_str().unwrap().to_string())
    };
    assert_eq!(status("control_valid_box.obj").as_deref(), Some("ok"));
    assert_eq!(status("obj_face_index_out_of_range.obj").as_deref(), Some("failed"));
    assert_eq!(status("missing.obj").as_deref(), Some("failed"));
    assert_eq!(report["totals"]["failed"].as_u64(), Some(2));
    let model = prim::io::read_model(&out.join("control_valid_box.prim")).unwrap();
    assert_eq!(model.len(), 1, "a box is one primitive");
}

#[test]
fn gate_retries_then_keep_skip_or_fail() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    // An L of two boxes on a very coarse grid: an F1 of 1 at τ = 0.001 is out of reach.
    std::fs::write(
        input.join("l.obj"),
        boxes_obj(&[([0.0, 0.0, 0.0], [0.5, 0.1, 0.1]), ([0.4, 0.3, 0.0], [0.1, 0.3, 0.1])]),
    )
    .unwrap();
    let run = |on_miss: &str, out: &Path| {
        prim(&[
            "import",
            s(&input),
            "-o",
            s(out),
            "--resolution",
            "16",
            "--min-f1",
            "1",
            "--tau",
            "0.001",
            "--max-tries",
            "2",
            "--on-miss",
            on_miss,
            "--json",
        ])
    };
    let keep = tmp.path().join("keep");
    let o = run("keep", &keep);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["files"][0]["status"], "missed");
    assert_eq!(report["files"][0]["tries"], 2);
    let model = prim::io::read_model(&keep.join("l.prim")).unwrap();
    assert_eq!(model.get_metadata("import.gate"), Some("missed"));
    assert!(
        model.get_metadata("fidelity.f1").is_some(),
        "the achieved figures are in the metadata"
    );

    let skip = tmp.path().join("skip");
    let o = run("skip", &skip);
    assert_eq!(o.status.code(), Some(0));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["files"][0]["status"], "dropped");
    assert!(outputs(&skip).is_empty());

    let fail = tmp.path().join("fail");
    let o = run("fail", &fail);
    assert_eq!(o.status.code(), Some(1));
    assert!(outputs(&fail).is_empty());

    // A gate that is met takes one try and says so.
    let met = tmp.path().join("met");
    let o = prim(&[
        "import",
        s(&input),
        "-o",
        s(&met),
        "--resolution",
        "16",
        "--min-f1",
        "0.1",
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["files"][0]["status"], "ok");
    assert_eq!(report["files"][0]["tries"], 1);
    let model = prim::io::read_model(&met.join("l.prim")).unwrap();
    assert_eq!(model.get_metadata("import.gate"), Some("met"));
}

#[test]
fn archive_metadata_keeps_only_what_an_archive_needs() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    make_folder(&input, 1, false);
    let out = tmp.path().join("out");
    let o = prim(&[
        "import",
        s(&input),
        "-o",
        s(&out),
        "--resolution",
        "20",
        "--eval",
        "--metadata",
        "archive",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let model = prim::io::read_model(&out.join("box0.prim")).unwrap();
    let keys: Vec<&str> = model.metadata().keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "fidelity.cd_l2",
            "fidelity.f1",
            "fidelity.f1_tau",
            "fidelity.iou",
            "import.settings",
            "source.sha256"
        ]
    );
    // It is still recognised as up to date.
    let o = prim(&[
        "import",
        s(&input),
        "-o",
        s(&out),
        "--resolution",
        "20",
        "--eval",
        "--metadata",
        "archive",
    ]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("1 up to date"));
}

#[test]
fn killed_run_leaves_only_complete_outputs_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let names = make_folder(&input, 6, false);
    let out = tmp.path().join("out");
    let args = ["import", s(&input), "-o", s(&out), "--resolution", "28", "--jobs", "1"];
    let mut child = Command::new(PRIM).args(args).spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(400));
    child.kill().unwrap();
    child.wait().unwrap();
    // Whatever was written is whole: every .prim reads and validates.
    for f in outputs(&out) {
        prim::io::read_model(&out.join(&f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    let o = prim(&args);
    assert_eq!(o.status.code(), Some(0));
    let expected: BTreeSet<String> = names.iter().map(|n| prim_name(n)).collect();
    assert_eq!(outputs(&out), expected);
}

#[test]
fn bad_batch_options_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let input: PathBuf = tmp.path().join("in");
    make_folder(&input, 1, false);
    let out = tmp.path().join("out");
    for extra in [
        &["--shard", "3/3"][..],
        &["--summary", "s.txt"],
        &["--jobs", "0"],
        &["--min-f1", "2"],
        &["--max-tries", "0"],
    ] {
        let mut args = vec!["import", s(&input), "-o", s(&out)];
        args.extend(extra);
        assert_eq!(prim(&args).status.code(), Some(2), "{extra:?}");
    }
    // A single import refuses batch-only options instead of ignoring them.
    let one = input.join("box0.obj");
    let o = prim(&[
        "import",
        s(&one),
        "-o",
        s(&tmp.path().join("x.prim")),
        "--min-f1",
        "0.5",
    ]);
    assert_eq!(o.status.code(), Some(2));
}
