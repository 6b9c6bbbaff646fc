//! End-to-end tests, through the real binary, of the CLI conventions of
//! issue 20: outputs checked before the work, flags that would do nothing
//! refused, `-` for stdin / stdout, `-q`, completions, `-o` everywhere, and
//! the small reporting bugs (bytes, stage order, units, digits, one path per
//! error, temporary files on SIGINT).

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(bin).args(args).output().unwrap()
}

fn prim(args: &[&str]) -> Output {
    run(env!("CARGO_BIN_EXE_prim"), args)
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn chair() -> PathBuf {
    repo("corpus/samples/chair.obj")
}

/// Exit 2 with `says` on stderr, quickly, and nothing written.
fn refused(out: &Output, says: &str, started: Instant) {
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(says), "expected `{says}` in: {err}");
    assert!(!err.contains(".prim-tmp"), "names the internal temp file: {err}");
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "refused only after the work"
    );
}

#[test]
fn import_checks_its_output_before_reading_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let t = Instant::now();
    // A mesh that does not exist: the output is checked first, so the error
    // is about the output.
    let missing = dir.path().join("missing.obj");
    let glb = dir.path().join("t.glb");
    refused(&prim(&["import", s(&missing), "-o", s(&glb)]), ".prim or .prim.json", t);
    let nested = dir.path().join("no/folder/t.prim");
    refused(&prim(&["import", s(&missing), "-o", s(&nested)]), "does not exist", t);
    // An existing folder as the output makes a batch (docs/archive.md): the
    // missing file is an error row and the run exits 1, not a refusal.
    let batch = prim(&["import", s(&missing), "-o", s(dir.path())]);
    assert_eq!(batch.status.code(), Some(1), "{}", text(&batch.stderr));
    assert!(text(&batch.stderr).contains("missing.obj"), "{}", text(&batch.stderr));
    assert!(!glb.exists() && !nested.exists());
}

#[test]
fn flags_that_would_do_nothing_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out_prim = dir.path().join("o.prim");
    let chair = chair();
    let t = Instant::now();
    for flag in [
        &["--prune-after-match", "0.1"][..],
        &["--no-union-refit"],
        &["--prune-in-fit"],
        &["--no-evidence-prune"],
        &["--evidence-tolerance", "0.1"],
    ] {
        let mut args = vec!["import", s(&chair), "-o", s(&out_prim), "--raw"];
        args.extend(flag);
        refused(&prim(&args), "cannot be used with", t);
    }
    let model = repo("corpus/valid/two-primitives.prim");
    let obj = dir.path().join("o.obj");
    refused(
        &prim(&["export", s(&model), "-o", s(&obj), "--ascii"]),
        "--ascii is only for STL",
        t,
    );
    refused(
        &prim(&["export", s(&model), "-o", s(&obj), "--to", "obj"]),
        "--to is only for -o -",
        t,
    );
    refused(&prim(&["export", s(&model), "-o", "-"]), "needs --to", t);
    refused(
        &prim(&["convert", s(&model), s(&obj), "--records", "f16"]),
        "--records",
        t,
    );
    refused(
        &run(env!("CARGO_BIN_EXE_prim2gltf"), &[s(&model), s(&obj)]),
        "writes .glb or .gltf",
        t,
    );
    assert!(!obj.exists());
    // The same flags where they do something still work.
    let stl = dir.path().join("o.stl");
    let out = prim(&["export", s(&model), "-o", s(&stl), "--ascii"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(std::fs::read(&stl).unwrap().starts_with(b"solid"));
}

#[test]
fn outputs_take_dash_o_and_positional_alike() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo("corpus/valid/two-primitives.prim");
    let a = dir.path().join("a.prim.json");
    let b = dir.path().join("b.prim.json");
    assert_eq!(prim(&["convert", s(&model), s(&a)]).status.code(), Some(0));
    assert_eq!(prim(&["convert", s(&model), "-o", s(&b)]).status.code(), Some(0));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let out = prim(&["convert", s(&model), s(&a), "-o", s(&b)]);
    assert_eq!(out.status.code(), Some(2));
    let g1 = dir.path().join("g1.glb");
    let g2 = dir.path().join("g2.glb");
    let p2g = env!("CARGO_BIN_EXE_prim2gltf");
    assert_eq!(run(p2g, &[s(&model), s(&g1)]).status.code(), Some(0));
    assert_eq!(run(p2g, &[s(&model), "-o", s(&g2)]).status.code(), Some(0));
    assert_eq!(std::fs::read(&g1).unwrap(), std::fs::read(&g2).unwrap());
}

#[test]
fn dash_reads_stdin_and_writes_stdout() {
    let model = std::fs::read(repo("corpus/valid/two-primitives.prim")).unwrap();
    let pipe = |args: &[&str], input: &[u8]| {
        let mut child = Command::new(env!("CARGO_BIN_EXE_prim"))
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        child.stdin.take().unwrap().write_all(input).unwrap();
        child.wait_with_output().unwrap()
    };
    for (to, head) in [("obj", &b"# prim"[..]), ("stl", &[][..]), ("glb", &b"glTF"[..])] {
        let out = pipe(&["export", "-", "-o", "-", "--to", to], &model);
        assert_eq!(out.status.code(), Some(0), "{to}: {}", text(&out.stderr));
        assert!(out.stdout.starts_with(head) && out.stdout.len() > 84, "{to}");
        if to == "obj" {
            assert!(!text(&out.stdout).contains("http"), "no placeholder URL in OBJ");
        }
    }
    // A mesh on stdin, a binary .prim on stdout, the summary on stderr.
    let mesh = std::fs::read(chair()).unwrap();
    let out = pipe(&["import", "-", "-o", "-"], &mesh);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(out.stdout.starts_with(b"\x89PRIM"));
    assert!(
        text(&out.stderr).contains("6 primitive(s): 6 cuboid"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn quiet_completions_and_help() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo("corpus/valid/two-primitives.prim");
    let glb = dir.path().join("q.glb");
    let out = prim(&["-q", "export", s(&model), "-o", s(&glb)]);
    assert_eq!(out.status.code(), Some(0));
    assert!(out.stdout.is_empty(), "{}", text(&out.stdout));
    assert!(glb.is_file());
    for shell in ["bash", "zsh", "fish"] {
        let out = prim(&["completions", shell]);
        assert_eq!(out.status.code(), Some(0), "{shell}");
        assert!(text(&out.stdout).contains("render"), "{shell}: completes the commands");
    }
    assert_eq!(prim(&["completions", "tcsh"]).status.code(), Some(2));
    let help = text(&prim(&["eval", "--help"]).stdout);
    assert!(help.contains("comma-separated [default: 0.01,0.02,0.05]"), "{help}");
    let help = text(&run(env!("CARGO_BIN_EXE_prim2gltf"), &["--help"]).stdout);
    assert!(help.contains(".glb") && help.contains("prim export"), "{help}");
}

#[test]
fn import_summary_order_units_and_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let out_prim = dir.path().join("chair.prim");
    let out = prim(&["import", s(&chair()), "-o", s(&out_prim), "--eval"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let summary = text(&out.stdout);
    let size = std::fs::metadata(&out_prim).unwrap().len();
    assert!(summary.contains(&format!("; {size} bytes")), "{summary}");
    let secs = summary.lines().find(|l| l.starts_with("seconds:")).unwrap();
    let stages: Vec<&str> = secs["seconds: ".len()..]
        .split(", ")
        .map(|p| p.split(' ').next().unwrap())
        .collect();
    assert_eq!(stages, ["read", "tsdf", "fit", "match", "eval", "total"], "{secs}");
    let fid = summary.lines().find(|l| l.starts_with("fidelity:")).unwrap();
    assert!(fid.contains("×10⁻³"), "CD-L2 shows its scale: {fid}");

    // mesh -> mesh: the bytes are the written file's, and no eval stage.
    let glb = dir.path().join("chair.glb");
    let out = prim(&["convert", s(&chair()), s(&glb)]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let summary = text(&out.stdout);
    let size = std::fs::metadata(&glb).unwrap().len();
    assert!(size > 0 && summary.contains(&format!("; {size} bytes")), "{summary}");
    assert!(!summary.contains("eval"), "{summary}");
}

#[test]
fn import_without_primitives_is_the_same_with_and_without_eval() {
    // Two coplanar triangles: no interior, so (today) no primitive.
    let mesh = common::corpus().join("gltf/SimpleMeshes/SimpleMeshes.gltf");
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.prim");
    let b = dir.path().join("b.prim");
    let plain = prim(&["import", s(&mesh), "-o", s(&a)]);
    let eval = prim(&["import", s(&mesh), "-o", s(&b), "--eval"]);
    assert_eq!(plain.status.code(), eval.status.code(), "{}", text(&eval.stderr));
    let info = prim(&["info", s(&a), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    if v["primitive_count"] == 0 {
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert!(text(&eval.stderr).contains("no primitive"), "{}", text(&eval.stderr));
    }
}

#[test]
fn errors_name_the_file_once_and_boxes_print_short() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.prim");
    let out = prim(&["info", s(&missing)]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(err.matches("missing.prim").count(), 1, "{err}");
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nf 1 2 x\n").unwrap();
    let out = prim(&["import", s(&bad), "-o", s(&dir.path().join("b.prim"))]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(err.matches("bad.obj").count(), 1, "{err}");
    assert!(err.contains("line 2"), "{err}");

    let out = prim(&["info", s(&repo("corpus/valid/all-types.prim"))]);
    let line = text(&out.stdout)
        .lines()
        .find(|l| l.starts_with("bounding box"))
        .unwrap()
        .to_string();
    for number in line.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-')) {
        let digits = number
            .split('e')
            .next()
            .unwrap()
            .chars()
            .filter(char::is_ascii_digit)
            .count();
        assert!(digits <= 8, "{number} in {line}");
    }
}

#[cfg(unix)]
#[test]
fn interrupted_export_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo("corpus/valid/all-types.prim");
    let stl = dir.path().join("big.stl");
    // About 27 M triangles (1.3 GB): seconds of work, so the signal lands mid-write.
    let mut child = Command::new(env!("CARGO_BIN_EXE_prim"))
        .args([
            "export",
            s(&model),
            "-o",
            s(&stl),
            // 2048 would exceed the default output limits (2 GiB, 5·10⁷
            // triangles and vertices), which refuse an export before writing.
            "--segments",
            "1536",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let temp = || {
        std::fs::read_dir(dir.path())
            .unwrap()
            .any(|e| e.unwrap().file_name().to_string_lossy().starts_with(".prim-tmp"))
    };
    let t = Instant::now();
    while !temp() {
        assert!(t.elapsed() < Duration::from_secs(60), "no temporary file appeared");
        assert!(child.try_wait().unwrap().is_none(), "export ended before the signal");
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    assert!(!temp(), "the temporary file is removed");
    assert!(!stl.exists(), "no partial output");
}
