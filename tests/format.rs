//! Robustness and round-trip properties of the `.prim` codec: truncation,
//! bit flips, allocation bounds, `read(write(m)) == m`, and
//! `from_bytes == from_reader` on every input.

#[path = "../tools/corpus/gen.rs"]
mod gen;

use prim::format::{self, json, ReadOptions, Storage, WriteOptions};
use prim::model::{ExponentClass, Model, PrimType, Primitive, RecordStorage, EPS_MAX, EPS_MIN};
use proptest::prelude::*;

/// Both entry points on the same bytes; their results must agree exactly.
fn read_both(bytes: &[u8]) -> Result<Model, String> {
    let a = format::from_bytes(bytes, &ReadOptions::DEFAULT);
    let b = format::from_reader(bytes, &ReadOptions::DEFAULT);
    match (&a, &b) {
        (Ok(x), Ok(y)) => assert_eq!(x, y),
        (Err(x), Err(y)) => assert_eq!(format!("{x}"), format!("{y}")),
        _ => panic!("from_bytes and from_reader disagree: {a:?} vs {b:?}"),
    }
    a.map_err(|e| e.to_string())
}

#[test]
fn every_prefix_of_every_valid_file_is_rejected() {
    let mut checked = 0;
    for d in gen::valid() {
        let bytes = format::to_vec(&d.model, &WriteOptions::DEFAULT).unwrap();
        assert!(read_both(&bytes).is_ok());
        for len in 0..bytes.len() {
            let r = read_both(&bytes[..len]);
            assert!(r.is_err(), "{}: prefix of {len} bytes accepted", d.stem);
            assert!(!format::validate(&bytes[..len], &ReadOptions::DEFAULT).is_empty());
            checked += 1;
        }
    }
    assert!(checked > 1000);
}

#[test]
fn huge_primitive_count_fails_at_once_without_allocating() {
    // 100 bytes whose header claims 2^32 primitives; even with no limits on the
    // count, the missing bytes are noticed before anything is allocated for them.
    let d = gen::invalid()
        .into_iter()
        .find(|d| d.name == "s8_6-huge-count.prim")
        .unwrap();
    assert_eq!(d.bytes.len(), 100);
    let e = format::from_bytes(&d.bytes, &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!((e.kind_name(), e.position().unwrap().byte), ("limits", Some(24)));
    let unlimited = ReadOptions::DEFAULT.with_limits(prim::Limits::UNLIMITED);
    let e = format::from_bytes(&d.bytes, &unlimited).unwrap_err();
    assert_eq!(e.section(), Some("§8.15"), "{e}");
    // Same claim with compressed records: the inflater stops at the real data.
    let mut h = gen::Head::v1(1 << 32);
    h.record_size = 45;
    let z = flate2_compress(&[0u8; 45]);
    let b = gen::build(
        h,
        &[gen::Chunk {
            tag: *b"RECZ",
            flags: 1,
            data: z,
        }],
    );
    let e = format::from_bytes(&b, &unlimited).unwrap_err();
    assert_eq!(e.section(), Some("§8.15"), "{e}");
}

fn flate2_compress(data: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(9));
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

#[test]
fn a_flipped_byte_anywhere_in_a_record_chunk_is_caught_by_its_crc() {
    for stem in ["all-types", "all-types-compressed", "all-types-f16"] {
        let d = gen::valid().into_iter().find(|d| d.stem == stem).unwrap();
        let bytes = format::to_vec(&d.model, &WriteOptions::DEFAULT).unwrap();
        let n = u16::from_le_bytes([bytes[18], bytes[19]]) as usize;
        let start = 40 + 28 * n;
        let len = u64::from_le_bytes(bytes[56..64].try_into().unwrap()) as usize;
        for i in start..start + len {
            for bit in [0x01, 0x80] {
                let mut b = bytes.clone();
                b[i] ^= bit;
                let report = format::validate(&b, &ReadOptions::DEFAULT);
                assert!(
                    report
                        .findings
                        .iter()
                        .any(|f| f.section == "§8.8" && f.position.byte == Some(start as u64)),
                    "{stem}: flip at byte {i} not caught by the chunk CRC: {report:?}"
                );
                assert!(read_both(&b).is_err());
            }
        }
    }
}

#[test]
fn every_single_byte_change_anywhere_is_rejected() {
    // Not only record chunks: header, table, metadata and names too.
    for d in gen::valid() {
        let bytes = format::to_vec(&d.model, &WriteOptions::DEFAULT).unwrap();
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] = b[i].wrapping_add(1);
            assert!(read_both(&b).is_err(), "{}: change at byte {i} accepted", d.stem);
        }
    }
}

#[test]
fn regression_files_never_panic() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/regression");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            continue;
        }
        let bytes = std::fs::read(&path).unwrap();
        assert!(read_both(&bytes).is_err(), "{} was accepted", path.display());
        let _ = format::validate(&bytes, &ReadOptions::DEFAULT);
        let _ = json::from_slice(&bytes, &ReadOptions::DEFAULT);
    }
}

/// Any finite f32, from its bits (subnormals, -0.0 and extremes included).
fn finite_f32() -> impl Strategy<Value = f32> {
    any::<u32>()
        .prop_map(f32::from_bits)
        .prop_filter("finite", |v| v.is_finite())
}

fn eps_in(class: Option<ExponentClass>) -> BoxedStrategy<f32> {
    match class {
        None => (EPS_MIN..=EPS_MAX).boxed(),
        Some(ExponentClass::Low) => (EPS_MIN..0.4999f32).boxed(),
        Some(ExponentClass::Mid) => prop_oneof![Just(0.5f32), Just(2.0f32), 0.5f32..=2.0].boxed(),
        Some(ExponentClass::High) => (2.0001f32..=EPS_MAX).boxed(),
    }
}

fn primitive() -> impl Strategy<Value = Primitive> {
    (0u8..10).prop_flat_map(|code| {
        let t = PrimType::from_code(code).unwrap();
        let (c1, c2) = match t.classes() {
            Some((a, b)) => (Some(a), Some(b)),
            None => (None, None),
        };
        let size = prop_oneof![
            1e-6f32..1e6,
            any::<u32>().prop_map(|b| f32::from_bits(b & 0x7f7f_ffff).max(1e-30))
        ];
        (
            [size.clone(), size.clone(), size],
            eps_in(c1),
            eps_in(c2),
            [finite_f32(), finite_f32(), finite_f32()],
            [finite_f32().boxed(), (-10f32..10.0).boxed(), finite_f32().boxed()],
        )
            .prop_map(move |(s, e1, e2, tr, r)| Primitive::new(t, s, [e1, e2], tr, r).unwrap())
    })
}

fn model() -> impl Strategy<Value = Model> {
    (
        proptest::collection::vec((primitive(), proptest::option::of("[^\\x00]{0,12}")), 0..12),
        proptest::collection::btree_map("[a-z][a-z0-9._-]{0,10}", "\\PC{0,20}", 0..5),
        prop_oneof![Just(RecordStorage::Plain), Just(RecordStorage::Deflate)],
    )
        .prop_map(|(prims, meta, storage)| {
            let mut m = Model::new(prims.iter().map(|(p, _)| *p).collect());
            for (i, (_, name)) in prims.iter().enumerate() {
                if let Some(n) = name {
                    m.set_name(i, n.as_str()).unwrap();
                }
            }
            for (k, v) in meta {
                if !k.starts_with("fidelity.") && k != "source.sha256" {
                    m.set_metadata(k, v).unwrap();
                }
            }
            m.set_storage(storage);
            m
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn read_write_round_trip(m in model()) {
        let bytes = format::to_vec(&m, &WriteOptions::DEFAULT).unwrap();
        let back = read_both(&bytes).unwrap();
        prop_assert_eq!(&back, &m);
        // JSON is lossless and returns the same bytes.
        let text = json::to_string(&m);
        let from_json = json::from_slice(text.as_bytes(), &ReadOptions::DEFAULT).unwrap();
        prop_assert_eq!(&from_json, &m);
        prop_assert_eq!(format::to_vec(&from_json, &WriteOptions::DEFAULT).unwrap(), bytes.clone());
        // Forcing the storage changes only the record chunk, never the model.
        for s in [RecordStorage::Plain, RecordStorage::Deflate] {
            let b = format::to_vec(&m, &WriteOptions::DEFAULT.with_storage(Storage::Use(s))).unwrap();
            let mut expect = m.clone();
            expect.set_storage(s);
            prop_assert_eq!(read_both(&b).unwrap(), expect);
        }
    }

    #[test]
    fn from_bytes_equals_from_reader_on_garbage(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = read_both(&bytes);
    }

    #[test]
    fn from_bytes_equals_from_reader_on_mutated_files(i in 0usize..800, v in any::<u8>(), cut in 0usize..800) {
        let d = gen::valid().into_iter().find(|d| d.stem == "all-types-metadata-compressed").unwrap();
        let mut b = format::to_vec(&d.model, &WriteOptions::DEFAULT).unwrap();
        let n = b.len();
        b[i % n] = v;
        b.truncate(n - cut % 4);
        let _ = read_both(&b);
        let _ = format::validate(&b, &ReadOptions::DEFAULT);
    }

    #[test]
    fn json_numbers_are_lossless(v in finite_f32()) {
        let p = Primitive::new(PrimType::Superquadric, [1.0; 3], [1.0, 1.0], [v, -v, v], [0.0; 3]).unwrap();
        let m = Model::new(vec![p]);
        let back = json::from_slice(json::to_string(&m).as_bytes(), &ReadOptions::DEFAULT).unwrap();
        prop_assert_eq!(back.primitives()[0].translation().map(f32::to_bits), [v, -v, v].map(f32::to_bits));
    }
}

#[test]
fn half_precision_records_round_trip_and_refuse_what_they_cannot_hold() {
    // Quantized once, a model is stable: write -> read -> write is byte-identical.
    let m = gen::halved(gen::all_types());
    let b = format::to_vec(&m, &WriteOptions::DEFAULT).unwrap();
    assert_eq!((&b[40..44], &b[56..64]), (&b"RECH"[..], &230u64.to_le_bytes()[..]));
    let back = read_both(&b).unwrap();
    assert_eq!(back, m);
    assert_eq!(format::to_vec(&back, &WriteOptions::DEFAULT).unwrap(), b);
    // Writing an f32 model as f16 rounds every value to the nearest binary16.
    let f32_model = gen::all_types();
    let opts = WriteOptions::DEFAULT.with_storage(Storage::Use(RecordStorage::Half));
    assert_eq!(format::to_vec(&f32_model, &opts).unwrap(), b);
    // Values that do not survive rounding make the write fail with a parameter error.
    for (size, eps, t) in [
        ([1e-9f32, 1.0, 1.0], [1.0, 1.0], [0.0; 3]),
        ([1.0; 3], [1.0, 1.0], [70000.0, 0.0, 0.0]),
        ([1.0; 3], [0.49995, 1.0], [0.0; 3]),
    ] {
        let kind = PrimType::classify(eps[0], eps[1]);
        let p = Primitive::new(kind, size, eps, t, [0.0; 3]).unwrap();
        let e = format::to_vec(&Model::new(vec![p]), &opts).unwrap_err();
        assert_eq!(e.kind_name(), "parameter", "{e}");
    }
}

#[test]
fn json_rejects_unknown_members_and_repeated_keys() {
    let ok = json::to_string(&gen::two_primitives());
    assert!(json::from_slice(ok.as_bytes(), &ReadOptions::DEFAULT).is_ok());
    let bad = ok.replace("\"records\": \"plain\",", "\"records\": \"plain\", \"extra\": 1,");
    let e = json::from_slice(bad.as_bytes(), &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!((e.kind_name(), e.section()), ("format", Some("§11")));
    let dup = ok.replace(
        "\"records\": \"plain\",",
        "\"records\": \"plain\", \"metadata\": {\"units\": \"m\", \"units\": \"mm\"},",
    );
    assert!(json::from_slice(dup.as_bytes(), &ReadOptions::DEFAULT).is_err());
    let v2 = ok.replace("\"1.0\"", "\"2.0\"");
    assert_eq!(
        json::from_slice(v2.as_bytes(), &ReadOptions::DEFAULT)
            .unwrap_err()
            .kind_name(),
        "unsupported"
    );
    let neg = ok.replace("\"size\": [1.0,", "\"size\": [-1.0,");
    let e = json::from_slice(neg.as_bytes(), &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!((e.kind_name(), e.section()), ("validation", Some("§8.11")));
    assert_eq!(e.position().unwrap().record, Some(0));
}

#[test]
fn io_read_write_model_by_extension() {
    let dir = tempfile::tempdir().unwrap();
    let m = gen::all_types();
    for name in ["m.prim", "m.prim.json", "M.PRIM"] {
        let p = dir.path().join(name);
        prim::io::write_model(&p, &m, &WriteOptions::DEFAULT).unwrap();
        assert_eq!(prim::io::read_model(&p).unwrap(), m);
    }
    let e = prim::io::read_model(&dir.path().join("m.obj")).unwrap_err();
    assert_eq!(e.kind_name(), "unsupported");
    let e = prim::io::read_model(&dir.path().join("missing.prim")).unwrap_err();
    assert_eq!(e.kind_name(), "io");
    let bad = dir.path().join("bad.prim");
    std::fs::write(&bad, b"\x89PRIM\r\n\x1a").unwrap();
    let e = prim::io::read_model(&bad).unwrap_err();
    assert_eq!(e.position().unwrap().path.as_deref(), Some(bad.as_path()));
}
