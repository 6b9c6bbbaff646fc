//! End-to-end tests of `prim validate`, `prim info` and `prim convert`
//! through the real binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn prim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prim")).args(args).output().unwrap()
}

fn corpus(sub: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus").join(sub);
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.ends_with("README.md"))
        .collect();
    v.sort();
    v
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn validate_accepts_every_valid_file() {
    let files = corpus("valid");
    let mut args = vec!["validate"];
    args.extend(files.iter().map(|p| s(p)));
    let out = prim(&args);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn validate_rejects_each_invalid_file_naming_offset_and_section() {
    for f in corpus("invalid") {
        let out = prim(&["validate", s(&f)]);
        assert_eq!(out.status.code(), Some(1), "{}", f.display());
        let text = String::from_utf8(out.stdout).unwrap();
        let name = f.file_name().unwrap().to_str().unwrap();
        // s8_11-negative-size.prim -> §8.11
        let section = format!("§{}", name[1..name.find('-').unwrap()].replace('_', "."));
        assert!(text.contains(&format!("({section})")), "{name}: {text}");
        assert!(text.contains("byte "), "{name}: no byte offset in {text}");
    }
}

#[test]
fn validate_rejects_each_invalid_json_file_naming_section_and_place() {
    for f in corpus("invalid-json") {
        let out = prim(&["validate", s(&f)]);
        assert_eq!(out.status.code(), Some(1), "{}", f.display());
        let text = String::from_utf8(out.stdout).unwrap();
        let name = f.file_name().unwrap().to_str().unwrap();
        let section = format!("§{}", name[1..name.find('-').unwrap()].replace('_', "."));
        assert!(
            text.contains(&format!("{section})")) || text.contains(&format!("{section}:")),
            "{name}: {text}"
        );
    }
}

#[test]
fn validate_json_lists_every_finding_and_exit_codes() {
    let invalid = corpus("invalid");
    let bad = invalid.iter().find(|p| s(p).contains("s8_11-negative")).unwrap();
    let good = &corpus("valid")[0];
    let out = prim(&["validate", "--json", s(good), s(bad)]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let files = v["files"].as_array().unwrap();
    assert_eq!(files[0]["status"], "valid");
    assert_eq!(files[1]["status"], "invalid");
    let f = &files[1]["findings"][0];
    assert_eq!(f["section"], "§8.11");
    assert_eq!(f["position"]["byte"], 73);
    assert_eq!(f["position"]["record"], 0);
    // A missing file is an I/O error: exit 2, even next to an invalid file.
    let out = prim(&["validate", s(bad), "/nonexistent/x.prim"]);
    assert_eq!(out.status.code(), Some(2));
    // Usage error: exit 2.
    assert_eq!(prim(&["validate"]).status.code(), Some(2));
}

#[test]
fn validate_collects_every_finding_in_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("many.prim.json");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/valid/two-primitives.prim.json"))
            .unwrap()
            .replace("\"size\": [1.0, 0.5, 0.25]", "\"size\": [-1.0, 0.0, 0.25]")
            .replace("\"eps\": [1.0, 1.0]", "\"eps\": [9.0, 1.0]");
    std::fs::write(&f, text).unwrap();
    let out = prim(&["validate", "--json", s(&f)]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let sections: Vec<&str> = v["files"][0]["findings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["section"].as_str().unwrap())
        .collect();
    assert_eq!(sections, ["§8.11", "§8.11", "§8.12"]);
}

#[test]
fn info_reports_counts_bbox_bytes_metadata() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/valid/metadata.prim");
    let out = prim(&["info", "--json", s(&f)]);
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["bytes"], std::fs::metadata(&f).unwrap().len());
    assert_eq!(v["primitive_count"], 2);
    assert_eq!(v["counts"]["cuboid"], 1);
    assert_eq!(v["counts"]["superellipsoid"], 1);
    assert_eq!(v["counts"]["star"], 0);
    assert_eq!(v["metadata"]["units"], "m");
    // Cuboid [-1,1]x[-0.5,0.5]x[-0.25,0.25] and a sphere of radius 0.5 at z = 1
    // turned 45° about z (its box: ±0.5·√2 in x and y).
    let h = 0.5 * std::f64::consts::SQRT_2;
    let bmin: Vec<f64> = v["bounding_box"]["min"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let bmax: Vec<f64> = v["bounding_box"]["max"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (a, b) in bmin.iter().zip([-1.0, -h, -0.25]).chain(bmax.iter().zip([1.0, h, 1.5])) {
        assert!((a - b).abs() < 1e-6, "{bmin:?} {bmax:?}");
    }
    let text = prim(&["info", s(&f)]);
    assert_eq!(text.status.code(), Some(0));
    assert!(String::from_utf8(text.stdout).unwrap().contains("units = m"));
    // An invalid file is an error (exit 2), printed with its position.
    let bad = corpus("invalid")
        .into_iter()
        .find(|p| s(p).contains("s8_3-header"))
        .unwrap();
    let out = prim(&["info", s(&bad)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("§8.3"));
}

#[test]
fn convert_round_trips_byte_identically() {
    let dir = tempfile::tempdir().unwrap();
    for f in corpus("valid").into_iter().filter(|p| s(p).ends_with(".prim")) {
        let j = dir.path().join("x.prim.json");
        let b = dir.path().join("x.prim");
        assert_eq!(prim(&["convert", s(&f), s(&j)]).status.code(), Some(0));
        assert_eq!(prim(&["convert", s(&j), s(&b)]).status.code(), Some(0));
        assert_eq!(
            std::fs::read(&b).unwrap(),
            std::fs::read(&f).unwrap(),
            "{}",
            f.display()
        );
        let committed_json = f.with_extension("prim.json");
        assert_eq!(std::fs::read(&j).unwrap(), std::fs::read(committed_json).unwrap());
    }
    // Storage can be forced.
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/valid/all-types.prim");
    let z = dir.path().join("z.prim");
    assert_eq!(
        prim(&["convert", "--records", "deflate", s(&src), s(&z)]).status.code(),
        Some(0)
    );
    let zc = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/valid/all-types-compressed.prim");
    assert_eq!(std::fs::read(&z).unwrap(), std::fs::read(zc).unwrap());
    let h = dir.path().join("h.prim");
    assert_eq!(
        prim(&["convert", "--records", "f16", s(&src), s(&h)]).status.code(),
        Some(0)
    );
    let hc = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/valid/all-types-f16.prim");
    assert_eq!(std::fs::read(&h).unwrap(), std::fs::read(hc).unwrap());
    // Unsupported pair (an unknown extension): exit 2 with a clear message,
    // nothing written. (`.csv` is supported since: Marching-Primitives rows.)
    let out = prim(&["convert", s(&src), s(&dir.path().join("x.xyz"))]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("not supported"));
    assert!(!dir.path().join("x.xyz").exists());
}
