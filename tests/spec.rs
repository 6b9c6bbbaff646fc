//! One test per normative rule of `spec/prim-format.md`, named after its
//! section, each quoting the rule. Negative cases are the files of
//! `corpus/invalid/` (built by `tools/corpus/gen.rs`); each test asserts the
//! exact error kind, section and byte offset.

#[path = "../tools/corpus/gen.rs"]
mod gen;

use prim::format::{self, ReadOptions, WriteOptions};
use prim::model::{Model, PrimType, Primitive};

const SPEC: &str = include_str!("../spec/prim-format.md");

/// Asserts that every corpus file for `section` fails as expected, and that
/// there is at least one.
fn rule(section: &str) {
    let files: Vec<_> = gen::invalid().into_iter().filter(|d| d.section == section).collect();
    assert!(!files.is_empty(), "no negative file for {section}");
    for d in files {
        let err = format::from_bytes(&d.bytes, &ReadOptions::DEFAULT).expect_err(d.name);
        assert_eq!(err.kind_name(), d.kind, "{}: {err}", d.name);
        assert_eq!(err.position().and_then(|p| p.byte), Some(d.byte), "{}: {err}", d.name);
        let report = format::validate(&d.bytes, &ReadOptions::DEFAULT);
        assert_eq!(report.findings[0].section, section, "{}", d.name);
        assert_eq!(report.findings[0].position.byte, Some(d.byte), "{}", d.name);
    }
    // The rule is stated in the spec under its number.
    assert!(
        SPEC.contains(&format!("**{section} ")),
        "{section} missing from the spec"
    );
}

fn valid_bytes() -> Vec<u8> {
    format::to_vec(&gen::two_primitives(), &WriteOptions::DEFAULT).unwrap()
}

// spec §8.1: "The first 8 bytes MUST be the magic `89 50 52 49 4D 0D 0A 1A`."
#[test]
fn s8_1_magic() {
    rule("§8.1");
    assert_eq!(&valid_bytes()[..8], &[0x89, 0x50, 0x52, 0x49, 0x4D, 0x0D, 0x0A, 0x1A]);
}

// spec §8.2: "Every structure the file declares ... MUST lie inside the file."
#[test]
fn s8_2_truncation() {
    rule("§8.2");
    let b = valid_bytes();
    for (len, at) in [(30, 0), (50, 40)] {
        let e = format::from_bytes(&b[..len], &ReadOptions::DEFAULT).unwrap_err();
        assert_eq!((e.section(), e.position().unwrap().byte), (Some("§8.2"), Some(at)));
    }
}

// spec §8.3: "`header_crc` MUST equal the CRC-32 of bytes 0..36, and `table_crc` the CRC-32 of the chunk table."
#[test]
fn s8_3_header_and_table_crc() {
    rule("§8.3");
    let b = valid_bytes();
    // Any single flipped bit in bytes 12..40 (after the version) or in the table is caught.
    for i in (12..68).filter(|i| !(32..36).contains(i)) {
        let mut c = b.clone();
        c[i] ^= 0x10;
        let e = format::from_bytes(&c, &ReadOptions::DEFAULT).unwrap_err();
        assert_eq!(e.section(), Some("§8.3"), "byte {i}: {e}");
    }
}

// spec §8.4: "`major` MUST be 1 and `minor` MUST NOT exceed the highest minor the reader knows."
#[test]
fn s8_4_version() {
    rule("§8.4");
}

// spec §8.5: "`flags` and `reserved` in the header MUST be 0, bits 1–31 of every chunk's `flags` MUST be 0, and `record_size` MUST be at least 45."
#[test]
fn s8_5_reserved_fields() {
    rule("§8.5");
    let mut h = gen::Head::v1(2);
    h.reserved = 7;
    let b = gen::build(
        h,
        &[gen::Chunk {
            tag: *b"RECS",
            flags: 1,
            data: gen::two_records(),
        }],
    );
    let e = format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!((e.section(), e.position().unwrap().byte), (Some("§8.5"), Some(20)));
}

// spec §8.6: "`record_size` MUST NOT exceed 1024, `chunk_count` MUST be 1–64, and `primitive_count` MUST NOT exceed the reader's limit (§10)."
#[test]
fn s8_6_limits() {
    rule("§8.6");
    let mut h = gen::Head::v1(2);
    h.record_size = 1025;
    let b = gen::build(h, &[]);
    let e = format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.position().unwrap().byte, Some(16), "{e}");
    let e = format::from_bytes(&gen::build(gen::Head::v1(0), &[]), &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.position().unwrap().byte, Some(18), "{e}");
    // A lower reader limit applies too.
    let opts = ReadOptions::DEFAULT.with_limits(prim::Limits::DEFAULT.with_max_primitives(1));
    let e = format::from_bytes(&valid_bytes(), &opts).unwrap_err();
    assert_eq!((e.kind_name(), e.position().unwrap().byte), ("limits", Some(24)));
}

// spec §8.7: "Chunks MUST be contiguous and in table order, the first starting right after the table, and the file MUST end where the last chunk ends."
#[test]
fn s8_7_layout() {
    rule("§8.7");
}

// spec §8.8: "Each chunk's `crc` MUST equal the CRC-32 of its stored data."
#[test]
fn s8_8_chunk_crc() {
    rule("§8.8");
}

// spec §8.9: "A file MUST have exactly one record chunk ..., MUST NOT repeat a known chunk, MUST mark each known chunk required or optional as §3.2 says, and MUST NOT contain a required chunk the reader does not know."
#[test]
fn s8_9_chunk_set() {
    rule("§8.9");
    // An unknown *optional* chunk is skipped (§3.1).
    let b = gen::build(
        gen::Head::v1(2),
        &[
            gen::Chunk {
                tag: *b"RECS",
                flags: 1,
                data: gen::two_records(),
            },
            gen::Chunk {
                tag: *b"qzzz",
                flags: 0,
                data: vec![9; 5],
            },
        ],
    );
    assert_eq!(
        format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap(),
        gen::two_primitives()
    );
}

// spec §8.10: "Every real field of a record (f32, or f16 in `RECH`) MUST be finite (not NaN, not ±∞)."
#[test]
fn s8_10_finite() {
    rule("§8.10");
}

// spec §8.11: "`a`, `b` and `c` MUST be greater than 0."
#[test]
fn s8_11_size_positive() {
    rule("§8.11");
}

// spec §8.12: "`ε1` and `ε2` MUST lie within [0.001, 8]."
#[test]
fn s8_12_eps_bounds() {
    rule("§8.12");
}

// spec §8.13: "For types 1–9, `ε1` MUST lie in the interval of the type's z combination class and `ε2` in that of its profile class."
#[test]
fn s8_13_eps_in_type_class() {
    rule("§8.13");
}

// spec §8.14: "`type` MUST be 0–9; 10 is reserved for the supertoroid, 11–255 are undefined."
#[test]
fn s8_14_type_code() {
    rule("§8.14");
}

// spec §8.15: "`RECS` MUST hold exactly `primitive_count` · `record_size` bytes; `RECZ` MUST be a complete zlib stream that inflates to exactly that many bytes and ends at the end of the chunk; `RECH` MUST hold exactly `primitive_count` · 23 bytes."
#[test]
fn s8_15_record_data_size() {
    rule("§8.15");
    // Trailing bytes after a complete zlib stream are refused too.
    let mut m = gen::two_primitives();
    m.set_storage(prim::model::RecordStorage::Deflate);
    let b = format::to_vec(&m, &WriteOptions::DEFAULT).unwrap();
    let mut z = b[68..].to_vec();
    z.push(0);
    let bad = gen::build(
        gen::Head::v1(2),
        &[gen::Chunk {
            tag: *b"RECZ",
            flags: 1,
            data: z,
        }],
    );
    let e = format::from_bytes(&bad, &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.section(), Some("§8.15"), "{e}");
}

// spec §8.16: "The `META` chunk MUST follow §7.2: ... keys ... in strictly ascending byte order, values valid UTF-8 ..."
#[test]
fn s8_16_metadata() {
    rule("§8.16");
}

// spec §8.17: "The `NAME` chunk MUST follow §7.3: `name_count` equal to `primitive_count`, ... each name valid UTF-8 of at most 255 bytes."
#[test]
fn s8_17_names() {
    rule("§8.17");
}

// spec §8.18: "`source.sha256` MUST be 64 lower-case hexadecimal digits, and every `fidelity.*` value MUST be a finite number in JSON number syntax."
#[test]
fn s8_18_well_known_values() {
    rule("§8.18");
    let mut m = Model::new(Vec::new());
    assert!(m.set_metadata("fidelity.iou", "0.9").is_ok());
    assert!(m.set_metadata("fidelity.iou", "1e-3").is_ok());
    for bad in ["", ".9", "1.", "NaN", "inf", "1e999", "0x10", "+1", "01"] {
        assert!(m.set_metadata("fidelity.iou", bad).is_err(), "{bad:?} accepted");
    }
}

// spec §8.19: "The `SUBT` chunk MUST hold exactly `primitive_count` bytes, and each byte MUST be 0 (positive) or 1 (negative)."
#[test]
fn s8_19_subtraction_roles() {
    rule("§8.19");
}

// spec §8.20: "A file with a `SUBT` chunk MUST declare version 1.1 or later (`minor` ≥ 1); in the JSON form, a primitive with `"subtract": true` likewise needs `"version"` 1.1 or later."
#[test]
fn s8_20_subtraction_version() {
    rule("§8.20");
    let d = gen::invalid_json()
        .into_iter()
        .find(|d| d.section == "§8.20")
        .expect("a JSON file for §8.20");
    let e = format::json::from_slice(d.text.as_bytes(), &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.kind_name(), "validation", "{e}");
    assert!(e.to_string().contains("§8.20"), "{e}");
}

// spec §7.5: "The chunk holds `primitive_count` bytes, one *role* byte per record"; §7.5.2:
// "`SUBT` is *required*" and "The reference writer writes the chunk only when some primitive
// is negative, and then version 1.1".
#[test]
fn s7_5_subtraction_chunk() {
    let bowl = gen::bowl();
    let b = format::to_vec(&bowl, &WriteOptions::DEFAULT).unwrap();
    assert_eq!(u16::from_le_bytes([b[10], b[11]]), 1, "a file with negatives is 1.1");
    let n = u16::from_le_bytes([b[18], b[19]]) as usize;
    let last = 40 + 28 * (n - 1);
    assert_eq!(&b[last..last + 4], b"SUBT");
    assert_eq!(
        u32::from_le_bytes(b[last + 4..last + 8].try_into().unwrap()),
        1,
        "required"
    );
    assert_eq!(&b[b.len() - 3..], &[0, 1, 1], "one role byte per record, last chunk");
    // What a v1.0 reader sees: a newer minor (§8.4) and, past that, a required
    // chunk it does not know (§8.9). Both refuse the file.
    let mut as_unknown = b.clone();
    as_unknown[last..last + 4].copy_from_slice(b"QZZZ");
    gen::fix_crcs(&mut as_unknown);
    let e = format::from_bytes(&as_unknown, &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!(
        (e.kind_name(), e.position().unwrap().byte),
        ("unsupported", Some(last as u64))
    );
    // The same primitives, all positive: no SUBT, version 1.0.
    let mut all_positive = bowl.clone();
    for i in 0..all_positive.len() {
        all_positive.set_negative(i, false).unwrap();
    }
    let b0 = format::to_vec(&all_positive, &WriteOptions::DEFAULT).unwrap();
    assert_eq!(u16::from_le_bytes([b0[10], b0[11]]), 0);
    assert_eq!(b0.len(), b.len() - 28 - 3);
    // Every storage carries it alike (§7.5.2).
    for storage in prim::model::RecordStorage::ALL {
        let mut m = bowl.clone();
        m.set_storage(storage);
        let bytes = format::to_vec(&m, &WriteOptions::DEFAULT).unwrap();
        let back = format::from_bytes(&bytes, &ReadOptions::DEFAULT).unwrap();
        assert_eq!(
            back.negatives().collect::<Vec<_>>(),
            vec![false, true, true],
            "{storage:?}"
        );
    }
}

// spec §9.1: "A writer writes the lowest version that can express its content; the reference
// writer writes 1.0, or 1.1 when a primitive is negative (§7.5) or the records are
// quantized (§7.6)."
#[test]
fn s9_1_lowest_version() {
    for d in gen::valid() {
        let b = format::to_vec(&d.model, &WriteOptions::DEFAULT).unwrap();
        let minor = u16::from_le_bytes([b[10], b[11]]);
        let quantized = d.model.storage() == prim::model::RecordStorage::Quantized;
        assert_eq!(minor, u16::from(d.model.has_negatives() || quantized), "{}", d.stem);
        let text = format::json::to_string(&d.model);
        assert!(text.contains(&format!("\"version\": \"1.{minor}\"")), "{}", d.stem);
    }
    // A 1.1 reader reads a 1.0 file with the 1.1 minor's chunk absent unchanged.
    let b = format::to_vec(&gen::two_primitives(), &WriteOptions::DEFAULT).unwrap();
    assert_eq!(&b[10..12], &[0, 0]);
    assert!(!format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap().has_negatives());
}

// spec §9.2: "A v1.0 file MAY have `record_size` > 45; a v1.0 reader ignores the extra bytes."
#[test]
fn s9_2_longer_records_are_skipped() {
    let mut data = Vec::new();
    let recs = gen::two_records();
    for r in recs.chunks(45) {
        data.extend_from_slice(r);
        data.extend_from_slice(&[0xAB; 7]);
    }
    let mut h = gen::Head::v1(2);
    h.record_size = 52;
    let b = gen::build(
        h,
        &[gen::Chunk {
            tag: *b"RECS",
            flags: 1,
            data,
        }],
    );
    assert_eq!(
        format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap(),
        gen::two_primitives()
    );
}

// spec §3.3: "Chunks MAY come in any order in the table."
#[test]
fn s3_3_chunk_order_is_free() {
    let names = {
        let mut d = 2u32.to_le_bytes().to_vec();
        for n in ["box", ""] {
            d.extend_from_slice(&(n.len() as u16).to_le_bytes());
            d.extend_from_slice(n.as_bytes());
        }
        d
    };
    let b = gen::build(
        gen::Head::v1(2),
        &[
            gen::Chunk {
                tag: *b"NAME",
                flags: 0,
                data: names,
            },
            gen::Chunk {
                tag: *b"RECS",
                flags: 1,
                data: gen::two_records(),
            },
        ],
    );
    let m = format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap();
    assert_eq!((m.name(0), m.name(1)), (Some("box"), None));
}

// spec §7.4: "each binary16 value converts exactly to an f32 ... writing it again gives the same bytes."
#[test]
fn s7_4_half_precision_profile() {
    let b = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/valid/metadata-f16.prim")).unwrap();
    assert_eq!(&b[40..44], b"RECH");
    // Record 0 starts at 40 + 2·28 = 96: type 1, then a = 1.0 as binary16 (00 3C).
    assert_eq!(&b[96..99], &[1, 0x00, 0x3C]);
    let m = format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap();
    // ε = 0.1 is stored as the nearest binary16, 0.0999755859375.
    assert_eq!(m.primitives()[0].eps(), [0.099_975_586, 0.099_975_586]);
    assert_eq!(format::to_vec(&m, &WriteOptions::DEFAULT).unwrap(), b);
}

// spec §1.3: "The CRC of the ASCII bytes `123456789` is 0xCBF43926."
#[test]
fn s1_3_crc32_check_value() {
    assert_eq!(format::crc32(b"123456789"), 0xCBF4_3926);
}

// spec §5.5: "every primitive lies inside its local box [−a, a] × [−b, b] × [−c, c] and touches each of its six faces."
#[test]
fn s5_5_extent_is_the_local_box() {
    for (i, t) in PrimType::ALL.iter().enumerate() {
        let m = gen::all_types();
        let p = m.primitives()[i];
        assert_eq!(p.kind(), *t);
        let s = p.size().map(f64::from);
        // Touches the six faces: the axis points are on the surface (g = 1).
        for axis in 0..3 {
            let mut q = [0.0; 3];
            q[axis] = s[axis];
            assert!((p.gauge_local(q) - 1.0).abs() < 1e-9, "{t}");
        }
        // Inside the box: a grid of points in the box's shell is never inside.
        for k in 0..1000 {
            let f = |j: u32| ((k * 7919 + j * 104_729) % 1000) as f64 / 999.0 * 2.0 - 1.0;
            let mut q = [f(1) * s[0], f(2) * s[1], f(3) * s[2]];
            q[k as usize % 3] = s[k as usize % 3] * 1.000_001;
            assert!(p.gauge_local(q) >= 1.0, "{t} has a point outside its box");
        }
        let (lo, hi) = p.world_aabb();
        let c = p.translation().map(f64::from);
        for j in 0..3 {
            assert!(lo[j] <= c[j] && c[j] <= hi[j]);
        }
    }
    // Axis-aligned: exact.
    let p = Primitive::new(PrimType::Cuboid, [1.0, 2.0, 3.0], [0.1, 0.1], [1.0, 0.0, 0.0], [0.0; 3]).unwrap();
    assert_eq!(p.world_aabb(), ([0.0, -2.0, -3.0], [2.0, 2.0, 3.0]));
}

/// `xxd`-like dump: offset, 16 bytes in hex.
fn hexdump(b: &[u8]) -> String {
    b.chunks(16)
        .enumerate()
        .map(|(i, row)| {
            let hex: Vec<String> = row.iter().map(|x| format!("{x:02x}")).collect();
            format!("{:08x}  {}\n", i * 16, hex.join(" "))
        })
        .collect()
}

// spec §12: the worked hex dump is exactly what the encoder writes.
#[test]
fn s12_worked_example_hexdump() {
    let b = valid_bytes();
    assert_eq!(b.len(), 158);
    let dump = hexdump(&b);
    let marker = "<!-- hexdump:two-primitives -->\n```text\n";
    let start = SPEC.find(marker).expect("marker") + marker.len();
    let end = start + SPEC[start..].find("```").unwrap();
    assert_eq!(
        &SPEC[start..end],
        dump,
        "spec §12 hex dump is stale; the encoder writes:\n{dump}"
    );
    let committed = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/valid/two-primitives.prim")).unwrap();
    assert_eq!(committed, b);
}

// Spec coverage: every rule of §8 has a test here named after it, and the
// spec lists exactly the rules the library knows.
#[test]
fn every_rule_has_a_test_named_after_it() {
    let me = include_str!("spec.rs");
    for r in format::RULES {
        let n = r.trim_start_matches('§').replace('.', "_");
        assert!(me.contains(&format!("fn s{n}_")), "no test named s{n}_… for {r}");
        assert!(me.contains(&format!("// spec {r}: \"")), "no quoted rule for {r}");
    }
    assert_eq!(SPEC.matches("\n- **§8.").count(), format::RULES.len());
}

// spec §7.6: "Every value of a record is stored as an unsigned integer code on a uniform grid
// that spans the model ... a file it wrote reads and writes back to the same bytes."
#[test]
fn s7_6_quantized_profile() {
    let b = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/corpus/valid/metadata-quantized.prim"
    ))
    .unwrap();
    assert_eq!(&b[40..44], b"RECQ");
    // §7.6: version 1.1; the chunk is required.
    assert_eq!(u16::from_le_bytes([b[10], b[11]]), 1);
    assert_eq!(u32::from_le_bytes([b[44], b[45], b[46], b[47]]), 1);
    let m = format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap();
    assert_eq!(m.storage(), prim::model::RecordStorage::Quantized);
    assert_eq!(format::to_vec(&m, &WriteOptions::DEFAULT).unwrap(), b);
    // The two primitives of §12 come back within one grid step (§7.6.3).
    let orig = gen::two_primitives();
    let data = &b[96..]; // after the header and two table entries
    assert_eq!(&data[1..5], &[12, 8, 12, 12], "the reference widths");
    let size_max = f32::from_le_bytes(data[8..12].try_into().unwrap());
    let span = f32::from_le_bytes(data[24..28].try_into().unwrap());
    assert_eq!((size_max, span), (1.0, 1.0));
    for (p, q) in orig.primitives().iter().zip(m.primitives()) {
        assert_eq!(p.kind(), q.kind());
        for i in 0..3 {
            assert!((p.size()[i] - q.size()[i]).abs() <= size_max / 4095.0);
            assert!((p.translation()[i] - q.translation()[i]).abs() <= span / 4095.0);
            let d = (p.rotation()[i] - q.rotation()[i]).abs();
            assert!(d <= std::f32::consts::TAU / 4096.0 + 1e-6, "angle off by {d}");
        }
        for i in 0..2 {
            assert!((p.eps()[i] - q.eps()[i]).abs() <= 7.999 / 255.0);
        }
    }
}

// spec §7.6.1: "The codes form twelve columns of primitive_count codes each, one column after
// the other in record order ... each code least significant bit first."
#[test]
fn s7_6_1_packed_columns() {
    let q = gen::two_quantized();
    // 2 primitives × (4 + 3·12 + 2·8 + 3·12 + 3·12) bits = 256 bits = 32 bytes after the header.
    assert_eq!(q.len(), 28 + 32);
    // The type column: codes 1 and 5 in the low and high nibble of the first byte.
    assert_eq!(q[28], 0x51);
    // Then the `a` column from bit 8: the cuboid's a = 1.0 = size_max is the top code 4095.
    assert_eq!(u16::from_le_bytes([q[29], q[30]]) & 0x0FFF, 4095);
}

// spec §7.6.2: decoding is binary64 arithmetic "evaluated left to right as written", rounded
// to the nearest f32: the ellipsoid's rz = π/4 decodes to −π + 2560·2π/4096 exactly.
#[test]
fn s7_6_2_decoding_formulas() {
    let m = format::from_bytes(
        &std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/corpus/valid/metadata-quantized.prim"
        ))
        .unwrap(),
        &ReadOptions::DEFAULT,
    )
    .unwrap();
    let pi = std::f64::consts::PI;
    let rz = (-pi + 2560.0 * (2.0 * pi) / 4096.0) as f32;
    assert_eq!(m.primitives()[1].rotation()[2], rz);
    // ε = 0.1 is the nearest code inside the Low class: code 3, 0.001 + 3·7.999/255.
    let e = (0.001 + 3.0 * 7.999 / 255.0) as f32;
    assert_eq!(m.primitives()[0].eps(), [e, e]);
}

// spec §8.25: "A RECQ chunk MUST appear only in a file of version 1.1 or later, MUST hold at
// least its 28-byte header, coding MUST be 0 or 1, each of the four bit widths MUST be 1–24 ..."
#[test]
fn s8_25_quantized_chunk_header() {
    rule("§8.25");
}

// spec §8.26: "With coding 0 the payload MUST hold exactly the packed codes' bytes ...; the
// padding bits after the last code MUST be 0."
#[test]
fn s8_26_quantized_payload() {
    rule("§8.26");
    // A coding-1 payload must inflate to exactly the packed bytes.
    let mut q = gen::two_quantized();
    let packed = q.split_off(28);
    let mut zipped = prim::format::compressed::compress(&packed[..31]).unwrap();
    q[0] = 1;
    q.append(&mut zipped);
    let b = gen::build(
        gen::Head {
            minor: 1,
            ..gen::Head::v1(2)
        },
        &[gen::Chunk {
            tag: *b"RECQ",
            flags: 1,
            data: q,
        }],
    );
    let r = format::validate(&b, &ReadOptions::DEFAULT);
    assert_eq!(
        (r.findings[0].section, r.findings[0].position.byte),
        ("§8.26", Some(gen::REC0 + 28))
    );
}

// spec §3.1 / §8.9: a reader that does not know RECQ must refuse it as an unknown required
// chunk; a v1.0 reader meets the version first (§8.4). Checked by reading a RECQ file
// relabelled with an unknown tag, as a 1.0 reader sees it.
#[test]
fn s7_6_unknown_to_a_1_0_reader() {
    let mut b = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/corpus/valid/all-types-quantized.prim"
    ))
    .unwrap();
    b[40..44].copy_from_slice(b"RECX");
    gen::fix_crcs(&mut b);
    let e = format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap_err();
    assert_eq!(e.kind_name(), "unsupported", "{e}");
    assert!(e.to_string().contains("§8.9"), "{e}");
}

/// The model the reference writer refused before §7.6.3 defined R as a fixed point: two
/// centres whose top value `origin + R` rounded up to the next f32, so R grew by an ulp a round.
fn ulp_drift_model() -> Model {
    let sq = |x: f32| Primitive::new(PrimType::Superquadric, [0.01; 3], [0.001; 2], [x, 0.0, 0.0], [0.0; 3]).unwrap();
    let mut m = Model::new(vec![sq(-6.023351e-5), sq(9.805507e-5)]);
    m.set_storage(prim::model::RecordStorage::Quantized);
    m
}

// spec §7.6.3: "R = the smallest non-negative f32 for which the top position code M_p decodes
// (§7.6.2, its rounding to f32 included) to at least the largest centre coordinate on every
// axis ... The grid is a fixed point by construction".
#[test]
fn s7_6_3_span_is_a_fixed_point() {
    let m = ulp_drift_model();
    let b = format::to_vec(&m, &WriteOptions::DEFAULT).unwrap();
    let read = format::from_bytes(&b, &ReadOptions::DEFAULT).unwrap();
    assert_eq!(format::to_vec(&read, &WriteOptions::DEFAULT).unwrap(), b);
    assert_eq!(&b[40..44], b"RECQ");
    let at = u64::from_le_bytes(b[48..56].try_into().unwrap()) as usize; // §3: the chunk's offset
    let data = &b[at..];
    let origin = f32::from_le_bytes(data[12..16].try_into().unwrap());
    let span = f32::from_le_bytes(data[24..28].try_into().unwrap());
    let top = |r: f32| (f64::from(origin) + 4095.0 * f64::from(r) / 4095.0) as f32;
    assert_eq!(origin, -6.023351e-5);
    assert!(top(span) >= 9.805507e-5, "the top code reaches the largest centre");
    assert!(
        top(f32::from_bits(span.to_bits() - 1)) < 9.805507e-5,
        "and no smaller R does"
    );
    // The largest centre is stored as the top code's value.
    assert_eq!(read.primitives()[1].translation()[0], top(span));
}

// spec §7.6.3: "The writer refuses a model ... whose centres are further apart than a finite
// f32 R reaches": a parameter error, not a file with an infinite span (§8.25).
#[test]
fn s7_6_3_refuses_an_extent_beyond_f32() {
    let c = |x: f32| Primitive::new(PrimType::Cuboid, [1.0; 3], [0.1; 2], [x, 0.0, 0.0], [0.0; 3]).unwrap();
    let mut m = Model::new(vec![c(-3e38), c(3e38)]);
    m.set_storage(prim::model::RecordStorage::Quantized);
    let e = format::to_vec(&m, &WriteOptions::DEFAULT).unwrap_err();
    assert_eq!(e.kind_name(), "parameter", "{e}");
    assert!(e.to_string().contains("§7.6.3"), "{e}");
}
