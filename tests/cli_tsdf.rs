//! `prim tsdf` end to end through the built binary.

use std::path::PathBuf;
use std::process::Command;

fn prim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_prim"))
}

const CUBE: &str = "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

#[test]
fn tsdf_writes_npy_and_sidecar_with_json_report() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("cube.obj");
    std::fs::write(&mesh, CUBE).unwrap();
    let out = dir.path().join("GRID.npy");
    let o = prim()
        .args([
            "tsdf",
            mesh.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--resolution",
            "16",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["triangles"], 12);
    assert_eq!(report["grid"]["n"], 16);
    assert!(report["inside_voxels"].as_u64().unwrap() > 100);
    let tsdf = prim::sdf::read_grid(&out, &prim::Limits::DEFAULT).unwrap();
    assert_eq!(tsdf.n(), 16);
    assert!(tsdf.get(8, 8, 8) < 0.0 && tsdf.get(0, 0, 0) > 0.0);
    assert!((tsdf.truncation() - 1.2 * 2.0 / 15.0).abs() < 1e-12);
    assert!(dir.path().join("GRID.json").exists());
}

#[test]
fn tsdf_writes_mp_csv_with_truncation_option() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("cube.obj");
    std::fs::write(&mesh, CUBE).unwrap();
    let out = dir.path().join("grid.csv");
    let o = prim()
        .args(["tsdf", mesh.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .args(["--resolution", "10", "--truncation", "0.5", "--format", "mp-csv"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().count(), 7 + 1000);
    let t = 0.5 * 2.0 / 9.0;
    let max = text
        .lines()
        .skip(7)
        .map(|l| l.parse::<f64>().unwrap())
        .fold(0.0, f64::max);
    assert!((max - t).abs() < 1e-6, "max {max}, truncation {t}");
}

#[test]
fn tsdf_errors_exit_2_and_say_where() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("bad.obj");
    std::fs::write(&mesh, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    let out: PathBuf = dir.path().join("g.npy");
    let o = prim()
        .args(["tsdf", mesh.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("line 4"), "{err}");
    assert!(!out.exists());
    let o = prim()
        .args([
            "tsdf",
            mesh.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--resolution",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
