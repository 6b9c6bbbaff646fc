//! The corpus harness: `corpus/valid/` and `corpus/invalid/` hold exactly the
//! files `tools/corpus/gen.rs` defines, every valid file decodes to its model
//! and round-trips byte-identically through JSON, and every invalid file fails
//! with the expected kind, section and byte offset.
//!
//! `PRIM_REGEN_CORPUS=1 cargo test --release --test format_corpus` rewrites the
//! files (`tools/regen-corpus.sh`); golden files must then be reviewed, since
//! they promise to decode identically forever.

#[path = "../tools/corpus/gen.rs"]
mod gen;

use prim::format::{self, json, ReadOptions, WriteOptions};
use std::path::{Path, PathBuf};

fn corpus(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus").join(sub)
}

fn regen() -> bool {
    std::env::var_os("PRIM_REGEN_CORPUS").is_some_and(|v| v == "1")
}

/// Compares `actual` with the committed file, or writes it when regenerating.
fn check_file(path: &Path, actual: &[u8]) {
    if regen() {
        std::fs::write(path, actual).unwrap();
        return;
    }
    let committed =
        std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e} (run tools/regen-corpus.sh)", path.display()));
    if committed != actual {
        let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/corpus-out");
        std::fs::create_dir_all(&out).unwrap();
        let dump = out.join(path.file_name().unwrap());
        std::fs::write(&dump, actual).unwrap();
        panic!(
            "{} differs from what the generator builds (actual bytes in {})",
            path.display(),
            dump.display()
        );
    }
}

/// Every file in a corpus folder except its README.
fn listed(sub: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(corpus(sub))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n != "README.md")
        .collect();
    v.sort();
    v
}

#[test]
fn valid_files_are_the_generated_ones_and_round_trip() {
    let defs = gen::valid();
    assert!(defs.len() >= 7, "too few golden files");
    let mut expected_names = Vec::new();
    for d in &defs {
        let bin = format::to_vec(&d.model, &WriteOptions::DEFAULT).unwrap();
        let text = json::to_string(&d.model);
        let bin_path = corpus("valid").join(format!("{}.prim", d.stem));
        let json_path = corpus("valid").join(format!("{}.prim.json", d.stem));
        check_file(&bin_path, &bin);
        check_file(&json_path, text.as_bytes());
        expected_names.push(format!("{}.prim", d.stem));
        expected_names.push(format!("{}.prim.json", d.stem));

        // Decode the committed bytes: the model, then binary -> JSON -> binary.
        let committed = std::fs::read(&bin_path).unwrap();
        let m = format::from_bytes(&committed, &ReadOptions::DEFAULT).unwrap();
        assert_eq!(m, d.model, "{}", d.stem);
        assert!(format::validate(&committed, &ReadOptions::DEFAULT).is_empty());
        let via_json = json::from_slice(json::to_string(&m).as_bytes(), &ReadOptions::DEFAULT).unwrap();
        let again = format::to_vec(&via_json, &WriteOptions::DEFAULT).unwrap();
        assert_eq!(again, committed, "{}: binary -> JSON -> binary differs", d.stem);
        let committed_json = std::fs::read(&json_path).unwrap();
        let from_json = json::from_slice(&committed_json, &ReadOptions::DEFAULT).unwrap();
        assert_eq!(format::to_vec(&from_json, &WriteOptions::DEFAULT).unwrap(), committed);
    }
    if !regen() {
        expected_names.sort();
        assert_eq!(
            listed("valid"),
            expected_names,
            "corpus/valid/ holds files the generator does not define"
        );
    }
}

#[test]
fn writer_matches_the_independent_builder() {
    // gen::build assembles the bytes from the spec's tables without the library's writer.
    let by_hand = gen::build(
        gen::Head::v1(2),
        &[gen::Chunk {
            tag: *b"RECS",
            flags: 1,
            data: gen::two_records(),
        }],
    );
    let written = format::to_vec(&gen::two_primitives(), &WriteOptions::DEFAULT).unwrap();
    assert_eq!(written, by_hand);
}

#[test]
fn invalid_files_fail_with_the_expected_error() {
    let defs = gen::invalid();
    let mut names = Vec::new();
    for d in &defs {
        let path = corpus("invalid").join(d.name);
        check_file(&path, &d.bytes);
        names.push(d.name.to_string());
        let bytes = std::fs::read(&path).unwrap();
        let err = format::from_bytes(&bytes, &ReadOptions::DEFAULT).expect_err(d.name);
        assert_eq!(err.kind_name(), d.kind, "{}: {err}", d.name);
        assert_eq!(
            err.position().and_then(|p| p.byte),
            Some(d.byte),
            "{}: wrong byte offset in {err}",
            d.name
        );
        let report = format::validate(&bytes, &ReadOptions::DEFAULT);
        let first = report
            .findings
            .first()
            .unwrap_or_else(|| panic!("{}: validate found nothing", d.name));
        assert_eq!(first.section, d.section, "{}: {err}", d.name);
        assert_eq!(first.position.byte, Some(d.byte), "{}", d.name);
        assert!(
            d.name
                .starts_with(&format!("s{}-", d.section.trim_start_matches('§').replace('.', "_"))),
            "{} is not named after its section {}",
            d.name,
            d.section
        );
    }
    // Every rule of §8 has at least one negative file.
    for rule in format::RULES {
        assert!(defs.iter().any(|d| d.section == rule), "no invalid file for {rule}");
    }
    if !regen() {
        names.sort();
        assert_eq!(
            listed("invalid"),
            names,
            "corpus/invalid/ holds files the generator does not define"
        );
    }
}

#[test]
fn invalid_json_files_fail_with_the_expected_error() {
    let mut names = Vec::new();
    for d in gen::invalid_json() {
        let path = corpus("invalid-json").join(d.name);
        check_file(&path, d.text.as_bytes());
        names.push(d.name.to_string());
        let bytes = std::fs::read(&path).unwrap();
        let err = json::from_slice(&bytes, &ReadOptions::DEFAULT).expect_err(d.name);
        assert_eq!(err.kind_name(), d.kind, "{}: {err}", d.name);
        assert_eq!(format::error_finding(&err).section, d.section, "{}: {err}", d.name);
        let pos = err.position().cloned().unwrap_or_default();
        assert_eq!((pos.line, pos.record), (d.line, d.record), "{}: {err}", d.name);
    }
    if !regen() {
        names.sort();
        assert_eq!(
            listed("invalid-json"),
            names,
            "corpus/invalid-json/ holds files the generator does not define"
        );
    }
}
