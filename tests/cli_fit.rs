//! `prim tsdf` → `prim fit` end to end through the real binary (issue 5 §3):
//! both grid formats, both modes, the report, and errors exiting 2.

use std::path::Path;
use std::process::Command;

fn prim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_prim")).args(args).output().unwrap()
}

#[test]
fn tsdf_then_fit_gives_a_valid_prim_for_both_grid_formats_and_modes() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let chair = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/samples/chair.obj");
    for grid in ["g.npy", "g.csv"] {
        let out = prim(&["tsdf", chair, "-o", &d(grid), "--resolution", "60"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        for mode in ["default", "mp"] {
            let target = d(&format!("{grid}-{mode}.prim"));
            let report = d(&format!("{grid}-{mode}.json"));
            let out = prim(&["fit", &d(grid), "-o", &target, "--mode", mode, "--report", &report]);
            assert!(
                out.status.success(),
                "{grid} {mode}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let model = prim::io::read_model(Path::new(&target)).unwrap();
            assert!(!model.is_empty(), "{grid} {mode}: no primitive");
            assert!(model
                .primitives()
                .iter()
                .all(|p| p.kind() == prim::model::PrimType::Superquadric));
            assert_eq!(model.get_metadata("fit.mode"), Some(mode));
            assert!(prim(&["validate", &target]).status.success());
            let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
            assert_eq!(r["primitives"].as_u64(), Some(model.len() as u64));
        }
    }
    // The same grid in both formats gives the same primitives. A Marching-
    // Primitives CSV grid carries no normalization, so its fit stays in grid
    // units: the same exponents, sizes scaled by the sidecar's scale.
    let a = prim::io::read_model(Path::new(&d("g.npy-default.prim"))).unwrap();
    let b = prim::io::read_model(Path::new(&d("g.csv-default.prim"))).unwrap();
    assert_eq!(a.len(), b.len());
    let sidecar: serde_json::Value = serde_json::from_slice(&std::fs::read(d("g.json")).unwrap()).unwrap();
    let scale = sidecar["normalization"]["scale"].as_f64().unwrap();
    for (p, q) in a.primitives().iter().zip(b.primitives()) {
        assert_eq!(p.eps(), q.eps());
        for k in 0..3 {
            let grid_units = p.size()[k] as f64 * scale;
            assert!(
                (grid_units - q.size()[k] as f64).abs() < 1e-4 * grid_units,
                "{p:?} vs {q:?}"
            );
        }
    }
}

#[test]
fn fit_errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.npy");
    let out = prim(&[
        "fit",
        missing.to_str().unwrap(),
        "-o",
        dir.path().join("x.prim").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!dir.path().join("x.prim").exists());
    let junk = dir.path().join("junk.npy");
    std::fs::write(&junk, b"\x93NUMPY\x01\x00garbage").unwrap();
    let out = prim(&[
        "fit",
        junk.to_str().unwrap(),
        "-o",
        dir.path().join("y.prim").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!dir.path().join("y.prim").exists());
}

/// `--set` reaches the fit (the report's `pruned` list and the settings in
/// the metadata follow it) and bad names or values exit 2 before any output.
#[test]
fn set_overrides_fit_settings() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let chair = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/samples/chair.obj");
    assert!(prim(&["tsdf", chair, "-o", &d("g.npy"), "--resolution", "60"])
        .status
        .success());
    let run = |name: &str, flags: &[&str]| {
        let mut args = vec!["fit", "g.npy", "-o", name, "--report", "r.json"];
        args.extend_from_slice(flags);
        let args: Vec<String> = args
            .iter()
            .map(|a| {
                if a.ends_with(".npy") || a.ends_with(".prim") || a.ends_with(".json") {
                    d(a)
                } else {
                    a.to_string()
                }
            })
            .collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        prim(&args)
    };
    let out = run(
        "none.prim",
        &[
            "--set",
            "prune_unique_volume=0",
            "--set",
            "prune_iou_tolerance=null",
            "--set",
            "prune_evidence = null",
        ],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(d("r.json")).unwrap()).unwrap();
    assert_eq!(r["pruned"].as_array().map(Vec::len), Some(0), "no prune ran");
    assert_eq!(r["accepted"], r["primitives"]);
    let model = prim::io::read_model(Path::new(&d("none.prim"))).unwrap();
    assert_eq!(model.get_metadata("fit.prune_unique_volume"), Some("0.0"));
    assert_eq!(model.get_metadata("fit.prune_evidence"), Some("null"));

    let out = run("ev.prim", &["--set", "prune_evidence=0.01", "--set", "distance=taubin"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let model = prim::io::read_model(Path::new(&d("ev.prim"))).unwrap();
    assert_eq!(model.get_metadata("fit.prune_evidence"), Some("0.01"));
    assert_eq!(model.get_metadata("fit.distance"), Some("taubin"));

    for bad in [
        ["--set", "prune_unique_volume=1.5"],
        ["--set", "prune_evidence=-1"],
        ["--set", "prune_evidence=lots"],
        ["--set", "no_such_setting=1"],
        ["--set", "mode=mp"],
        ["--set", "lm_iterations"],
    ] {
        let out = run("bad.prim", &bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        assert!(!dir.path().join("bad.prim").exists(), "{bad:?} left an output");
    }
}

/// `prim import --fit-set` takes the same overrides into the import's fit and
/// its metadata; a bad one exits 2.
#[test]
fn import_fit_set_reaches_the_fit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("chair.prim");
    let chair = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/samples/chair.obj");
    let run = |extra: &[&str]| {
        let mut args = vec!["import", chair, "-o", out.to_str().unwrap(), "--resolution", "48"];
        args.extend_from_slice(extra);
        prim(&args)
    };
    let r = run(&["--fit-set", "lm_iterations=3"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let model = prim::io::read_model(&out).unwrap();
    assert_eq!(model.get_metadata("fit.lm_iterations"), Some("3"));
    std::fs::remove_file(&out).unwrap();
    assert_eq!(run(&["--fit-set", "lm_iterations=0"]).status.code(), Some(2));
    assert!(!out.exists());
}
