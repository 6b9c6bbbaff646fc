//! The whole-array entry points the Python bindings call (`Model::from_raw`,
//! `tess::tessellate_labelled`, `io::validate_file`), each against the
//! function it batches or the CLI command it serves. The batched inside test
//! and radial distance are tested beside the solid they batch, in
//! `tests/subtract.rs`.

mod common;

use prim::format::ReadOptions;
use prim::model::{Model, RawPrimitive};
use prim::tess::{tessellate, tessellate_labelled, TessOptions};
use std::path::{Path, PathBuf};

fn corpus_file(dir: &str, name: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("corpus")
        .join(dir)
        .join(name);
    assert!(
        path.is_file(),
        "{} is missing: it is part of the repository",
        path.display()
    );
    path
}

// spec §8.11: every bad record is reported, each at its index.
#[test]
fn s8_11_from_raw_reports_every_record() {
    let good = RawPrimitive {
        type_code: 1,
        size: [1.0; 3],
        eps: [0.1, 0.1],
        translation: [0.0; 3],
        rotation: [0.0; 3],
    };
    let bad = RawPrimitive {
        size: [-1.0, 1.0, 1.0],
        ..good
    };
    let err = Model::from_raw(&[good, bad, good, bad]).unwrap_err();
    let prim::ErrorKind::Validation(report) = err.kind() else {
        panic!("expected a validation error, got {err}");
    };
    let records: Vec<_> = report.findings.iter().map(|f| f.position.record).collect();
    assert_eq!(records, vec![Some(1), Some(3)]);
    assert!(report.findings.iter().all(|f| f.section == "§8.11"));
    assert_eq!(Model::from_raw(&[good, good]).unwrap().len(), 2);
}

#[test]
fn tessellate_labelled_is_each_primitive_in_order() {
    let model = prim::io::read_model(&corpus_file("valid", "all-types.prim")).unwrap();
    let opts = TessOptions::DEFAULT;
    let welded = tessellate_labelled(model.primitives(), &opts, true).unwrap();
    let split = tessellate_labelled(model.primitives(), &opts, false).unwrap();
    assert_eq!(welded.triangles.len(), welded.primitive_ids.len());
    assert!(welded.normals.is_empty() && split.normals.len() == split.positions.len());
    let mut at = 0;
    for (i, p) in model.primitives().iter().enumerate() {
        let alone = tessellate(p, &opts).unwrap();
        let n = alone.triangle_count();
        assert!(welded.primitive_ids[at..at + n].iter().all(|&id| id as usize == i));
        assert!(split.primitive_ids[at..at + n].iter().all(|&id| id as usize == i));
        at += n;
    }
    assert_eq!(at, welded.triangles.len());
    assert_eq!(split.primitive_ids, welded.primitive_ids);
}

// spec §8.11 and §8.16: `validate_file` finds what `prim validate` finds, at
// the same byte, and keeps at most `max_findings`.
#[test]
fn s8_validate_file_reports_findings_and_refuses_other_names() {
    let opts = ReadOptions::DEFAULT;
    let bad = prim::io::validate_file(&corpus_file("invalid", "s8_11-negative-size.prim"), &opts).unwrap();
    assert_eq!(bad.findings.len(), 1);
    assert_eq!(bad.findings[0].section, "§8.11");
    assert_eq!(bad.findings[0].position.byte, Some(73));
    let json = prim::io::validate_file(&corpus_file("valid", "subtract-bowl.prim.json"), &opts).unwrap();
    assert!(json.is_empty());
    let err = prim::io::validate_file(&common::corpus().join("MANIFEST.md"), &opts).unwrap_err();
    assert!(matches!(err.kind(), prim::ErrorKind::Unsupported { .. }), "{err}");
    let missing = prim::io::validate_file(Path::new("no/such/file.prim"), &opts).unwrap_err();
    assert!(matches!(missing.kind(), prim::ErrorKind::Io { .. }), "{missing}");
    let two = corpus_file("invalid", "s8_16-keys-not-ascending.prim");
    let one = ReadOptions::DEFAULT.with_limits(prim::Limits::DEFAULT.with_max_findings(0));
    let r = prim::io::validate_file(&two, &one).unwrap();
    assert!(r.findings.is_empty() && r.dropped >= 1, "{r:?}");
}
