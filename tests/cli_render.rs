//! End-to-end tests of `prim render` through the real binary: PNG out,
//! colour by primitive type, `--size`, `--view`, `--compare`, stdin/stdout.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn prim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prim")).args(args).output().unwrap()
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Width, height and RGBA bytes of a PNG.
fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn opaque(rgba: &[u8]) -> impl Iterator<Item = &[u8]> {
    rgba.chunks_exact(4).filter(|p| p[3] == 255)
}

#[test]
fn render_prim_colours_each_primitive_by_type() {
    let dir = tempfile::tempdir().unwrap();
    // One cuboid, whose glTF colour is red (0.80, 0.22, 0.18).
    let cube = dir.path().join("cube.prim.json");
    let text = std::fs::read_to_string(repo("corpus/valid/two-primitives.prim.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["primitives"][0]["type"], "cuboid", "fixture changed");
    let mut one = json.clone();
    one["primitives"] = serde_json::Value::Array(vec![json["primitives"][0].clone()]);
    std::fs::write(&cube, serde_json::to_string(&one).unwrap()).unwrap();
    let png = dir.path().join("cube.png");
    let out = prim(&["render", s(&cube), "-o", s(&png), "--size", "80x60"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let (w, h, rgba) = decode(&std::fs::read(&png).unwrap());
    assert_eq!((w, h), (80, 60));
    let px: Vec<&[u8]> = opaque(&rgba).collect();
    assert!(px.len() > 80 * 60 / 20, "the cuboid fills part of the frame");
    assert!(
        px.iter().all(|p| p[0] > p[1] && p[0] > p[2]),
        "every lit pixel is red-dominant"
    );
    // Corners are transparent background.
    assert_eq!(rgba[3], 0);
}

// spec §7.5: a file with negatives is drawn as its solid. The golden tube
// (a cylinder less a longer, thinner one, along z) seen from the front
// shows its bore: the centre pixel is background, where the shells of its
// two primitives drew the negative's cap; the ring is lit.
#[test]
fn render_of_a_file_with_negatives_shows_the_difference() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("tube.png");
    let tube = repo("corpus/valid/subtract-tube-compressed.prim");
    let out = prim(&["render", s(&tube), "-o", s(&png), "--size", "64", "--view", "front"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let (w, h, rgba) = decode(&std::fs::read(&png).unwrap());
    assert_eq!((w, h), (64, 64));
    let centre = 4 * (32 * 64 + 32) as usize;
    assert_eq!(rgba[centre + 3], 0, "the bore is background");
    let ring = 4 * (32 * 64 + 32 + 14) as usize;
    assert_eq!(rgba[ring + 3], 255, "the wall is drawn");
    assert!(opaque(&rgba).count() > 64 * 64 / 4);
}

#[test]
fn render_mesh_in_grey_and_compare_side_by_side() {
    let dir = tempfile::tempdir().unwrap();
    let chair = repo("corpus/samples/chair.obj");
    let png = dir.path().join("chair.png");
    let out = prim(&[
        "render",
        s(&chair),
        "-o",
        s(&png),
        "--size",
        "64",
        "--view",
        "front",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["triangles"], 72);
    assert_eq!(report["primitives"], false);
    let (_, _, rgba) = decode(&std::fs::read(&png).unwrap());
    assert!(opaque(&rgba).all(|p| p[0] == p[1] && p[1] == p[2]), "a mesh is grey");

    // The chair beside two primitives of about its size: two pictures, one
    // camera; the left grey, the right in colour.
    let both = dir.path().join("both.png");
    let two = repo("corpus/valid/two-primitives.prim");
    let out = prim(&[
        "render",
        s(&two),
        "--compare",
        s(&chair),
        "-o",
        s(&both),
        "--size",
        "64",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let (w, h, rgba) = decode(&std::fs::read(&both).unwrap());
    assert_eq!((w, h), (64 + 2 + 64, 64));
    let column = |x0: usize, x1: usize| {
        (0..h as usize)
            .flat_map(|y| (x0..x1).map(move |x| 4 * (y * w as usize + x)))
            .filter(|&i| rgba[i + 3] == 255)
            .map(|i| [rgba[i], rgba[i + 1], rgba[i + 2]])
            .collect::<Vec<_>>()
    };
    let left = column(0, 64);
    let right = column(66, 130);
    assert!(!left.is_empty() && !right.is_empty());
    assert!(left.iter().all(|p| p[0] == p[1] && p[1] == p[2]));
    assert!(
        right.iter().any(|p| p[0] != p[1] || p[1] != p[2]),
        "primitives in colour"
    );
}

#[test]
fn render_views_differ_and_bad_arguments_fail_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let chair = repo("corpus/samples/chair.obj");
    let mut pictures = Vec::new();
    for view in ["iso", "top", "left", "30,-20"] {
        let png = dir.path().join(format!("{}.png", view.replace(',', "_")));
        let out = prim(&["render", s(&chair), "-o", s(&png), "--size", "48", "--view", view]);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{view}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        pictures.push(decode(&std::fs::read(&png).unwrap()).2);
    }
    for i in 1..pictures.len() {
        assert_ne!(pictures[0], pictures[i], "view {i} looks like the first");
    }
    // Usage errors exit 2 and write nothing; the input is never read, so a
    // missing input is not what they report.
    let missing = dir.path().join("missing.prim");
    let out_png = dir.path().join("x.png");
    for (args, says) in [
        (vec!["-o", s(&out_png), "--view", "sideways"], "sideways"),
        (vec!["-o", s(&out_png), "--size", "0"], "width 0"),
        (vec!["-o", s(&out_png), "--size", "big"], "--size big"),
        (vec!["-o", "x.jpg"], ".png"),
        (vec!["-o", "no/such/folder/x.png"], "does not exist"),
    ] {
        let mut all = vec!["render", s(&missing)];
        all.extend(args);
        let out = prim(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{all:?}: {err}");
        assert!(err.contains(says), "{all:?}: {err}");
        assert!(!out_png.exists());
    }
}

#[test]
fn render_reads_stdin_and_writes_stdout() {
    let bytes = std::fs::read(repo("corpus/valid/all-types.prim")).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_prim"))
        .args(["render", "-", "-o", "-", "--size", "32"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(&bytes).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let (w, h, rgba) = decode(&out.stdout);
    assert_eq!((w, h), (32, 32));
    assert!(opaque(&rgba).count() > 0);
}
