//! The definition of every file in `corpus/valid/` and `corpus/invalid/`.
//!
//! Included by `tests/format_corpus.rs` (`#[path]`), which checks that the
//! committed files equal what this module builds, and rewrites them when
//! `PRIM_REGEN_CORPUS=1` is set (`tools/regen-corpus.sh`). Valid files are
//! encoded by the real writer; invalid files are a valid file with exactly one
//! rule broken, every CRC that is not under test recomputed.
#![allow(dead_code)]

use prim::format::crc32;
use prim::model::{Model, PrimType, Primitive, RecordStorage};

/// A golden file: a model and its file name (without extension).
pub struct Valid {
    /// File stem; the corpus holds `<stem>.prim` and `<stem>.prim.json`.
    pub stem: &'static str,
    /// The model; its `storage()` decides the record chunk.
    pub model: Model,
}

/// A file that must fail: its bytes and the expected error.
pub struct Invalid {
    /// File name, starting with the rule's section (`s8_11-…`).
    pub name: &'static str,
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// Expected [`prim::Error::kind_name`].
    pub kind: &'static str,
    /// Expected section of the (first) finding.
    pub section: &'static str,
    /// Expected byte offset of the (first) finding.
    pub byte: u64,
}

fn p(kind: PrimType, size: [f32; 3], eps: [f32; 2], t: [f32; 3], r: [f32; 3]) -> Primitive {
    Primitive::new(kind, size, eps, t, r).unwrap()
}

/// The two-primitive model of spec §12 (a cuboid and an ellipsoid).
pub fn two_primitives() -> Model {
    Model::new(vec![
        p(
            PrimType::Cuboid,
            [1.0, 0.5, 0.25],
            [0.1, 0.1],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ),
        p(
            PrimType::Superellipsoid,
            [0.5, 0.5, 0.5],
            [1.0, 1.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, std::f32::consts::FRAC_PI_4],
        ),
    ])
}

/// One primitive of every type code 0–9, each at its own place and rotation.
pub fn all_types() -> Model {
    let eps = [
        [0.3, 2.5],  // 0 raw superquadric: any ε
        [0.1, 0.1],  // 1 cuboid
        [0.1, 1.0],  // 2 superelliptic cylinder
        [0.2, 3.0],  // 3 star prism
        [2.0, 0.2],  // 4 rectangular dome (bipyramid at ε1 = 2)
        [1.0, 1.0],  // 5 superellipsoid (ellipsoid)
        [1.5, 2.5],  // 6 round star
        [2.5, 0.3],  // 7 pinched rectangle
        [3.0, 0.75], // 8 pinched ellipse
        [4.0, 4.0],  // 9 star
    ];
    let mut m = Model::new(
        PrimType::ALL
            .iter()
            .zip(eps)
            .enumerate()
            .map(|(i, (&t, e))| {
                let f = i as f32;
                p(
                    t,
                    [0.5 + 0.1 * f, 0.25 + 0.05 * f, 0.125 + 0.2 * f],
                    e,
                    [f - 4.5, 0.5 * f, -0.25 * f],
                    [0.1 * f, -0.2 * f, 0.3 * f],
                )
            })
            .collect(),
    );
    for (i, t) in PrimType::ALL.iter().enumerate() {
        m.set_name(i, t.name()).unwrap();
    }
    m
}

/// A hemispherical bowl in three primitives (spec §7.5): a ball minus a
/// smaller ball minus a box that cuts away the upper half.
pub fn bowl() -> Model {
    let mut m = Model::new(vec![p(
        PrimType::Superellipsoid,
        [1.0, 1.0, 1.0],
        [1.0, 1.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    )]);
    m.push_negative(p(
        PrimType::Superellipsoid,
        [0.875, 0.875, 0.875],
        [1.0, 1.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    ));
    m.push_negative(p(
        PrimType::Cuboid,
        [1.25, 1.25, 0.625],
        [0.1, 0.1],
        [0.0, 0.0, 0.625],
        [0.0, 0.0, 0.0],
    ));
    for (i, n) in ["shell", "cavity", "cut"].into_iter().enumerate() {
        m.set_name(i, n).unwrap();
    }
    m
}

/// A tube (spec §7.5): a cylinder minus a longer, thinner one, the negative
/// first to show that record order does not matter.
pub fn tube() -> Model {
    let mut m = Model::default();
    m.push_negative(p(
        PrimType::SuperellipticCylinder,
        [0.375, 0.375, 1.5],
        [0.1, 1.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    ));
    m.push(p(
        PrimType::SuperellipticCylinder,
        [0.5, 0.5, 1.0],
        [0.1, 1.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    ));
    m
}

fn with_metadata(mut m: Model) -> Model {
    m.set_metadata("units", "m").unwrap();
    m.set_metadata("source.file", "chair.obj").unwrap();
    m.set_metadata(
        "source.sha256",
        "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08",
    )
    .unwrap();
    m.set_metadata("fit.grid", "100").unwrap();
    m.set_metadata("fit.eps_max", "2").unwrap();
    m.set_metadata("fidelity.iou", "0.912").unwrap();
    m.set_metadata("fidelity.cd_l2", "0.143").unwrap();
    m.set_metadata("note", "légende: ∅ 3 — UTF-8 is fine in values")
        .unwrap();
    m
}

fn compressed(mut m: Model) -> Model {
    m.set_storage(RecordStorage::Deflate);
    m
}

/// `m` with every value rounded to the nearest binary16 and `RECH` storage.
pub fn halved(m: Model) -> Model {
    let h = |v: f32| half::f16::from_f32(v).to_f32();
    let mut out = Model::new(
        m.primitives()
            .iter()
            .map(|p| {
                Primitive::new(
                    p.kind(),
                    p.size().map(h),
                    p.eps().map(h),
                    p.translation().map(h),
                    p.rotation().map(h),
                )
                .unwrap()
            })
            .collect(),
    );
    for (i, n) in m.names().enumerate() {
        out.set_name(i, n.unwrap_or("")).unwrap();
    }
    for (i, neg) in m.negatives().enumerate() {
        out.set_negative(i, neg).unwrap();
    }
    for (k, v) in m.metadata() {
        out.set_metadata(k.as_str(), v.as_str()).unwrap();
    }
    out.set_storage(RecordStorage::Half);
    out
}

/// `m` with the values a `RECQ` file stores for it (spec §7.6) and `RECQ` storage.
pub fn quantized(m: Model) -> Model {
    let decoded = prim::format::quantized::round_trip(m.primitives(), prim::format::quantized::Bits::DEFAULT).unwrap();
    let mut out = Model::new(decoded.into_iter().map(|r| r.validate().unwrap()).collect());
    for (i, n) in m.names().enumerate() {
        out.set_name(i, n.unwrap_or("")).unwrap();
    }
    for (k, v) in m.metadata() {
        out.set_metadata(k.as_str(), v.as_str()).unwrap();
    }
    out.set_storage(RecordStorage::Quantized);
    out
}

/// Every golden file.
pub fn valid() -> Vec<Valid> {
    vec![
        Valid {
            stem: "two-primitives",
            model: two_primitives(),
        },
        Valid {
            stem: "empty",
            model: Model::new(Vec::new()),
        },
        Valid {
            stem: "all-types",
            model: all_types(),
        },
        Valid {
            stem: "all-types-compressed",
            model: compressed(all_types()),
        },
        Valid {
            stem: "metadata",
            model: with_metadata(two_primitives()),
        },
        Valid {
            stem: "all-types-metadata-compressed",
            model: compressed(with_metadata(all_types())),
        },
        Valid {
            stem: "empty-compressed",
            model: compressed(Model::new(Vec::new())),
        },
        Valid {
            stem: "all-types-f16",
            model: halved(all_types()),
        },
        Valid {
            stem: "metadata-f16",
            model: halved(with_metadata(two_primitives())),
        },
        Valid {
            stem: "subtract-bowl",
            model: bowl(),
        },
        Valid {
            stem: "subtract-tube-compressed",
            model: compressed(tube()),
        },
        Valid {
            stem: "subtract-bowl-metadata-f16",
            model: halved(with_metadata(bowl())),
        },
        Valid {
            stem: "all-types-quantized",
            model: quantized(all_types()),
        },
        Valid {
            stem: "metadata-quantized",
            model: quantized(with_metadata(two_primitives())),
        },
    ]
}

/// A chunk for [`build`]: tag, flags, data.
pub struct Chunk {
    /// Tag.
    pub tag: [u8; 4],
    /// Flags (bit 0 required).
    pub flags: u32,
    /// Stored data.
    pub data: Vec<u8>,
}

/// Header fields for [`build`].
#[derive(Clone, Copy)]
pub struct Head {
    /// major.
    pub major: u16,
    /// minor.
    pub minor: u16,
    /// flags.
    pub flags: u32,
    /// record_size.
    pub record_size: u16,
    /// reserved.
    pub reserved: u32,
    /// primitive_count.
    pub primitive_count: u64,
}

impl Head {
    /// A v1.0 header for `n` primitives.
    pub fn v1(n: u64) -> Head {
        Head {
            major: 1,
            minor: 0,
            flags: 0,
            record_size: 45,
            reserved: 0,
            primitive_count: n,
        }
    }
}

/// Assembles a file from parts with contiguous chunks and correct CRCs,
/// independently of the library's writer (so the writer is checked too).
pub fn build(h: Head, chunks: &[Chunk]) -> Vec<u8> {
    let mut table = Vec::new();
    let mut offset = 40 + 28 * chunks.len() as u64;
    for c in chunks {
        table.extend_from_slice(&c.tag);
        table.extend_from_slice(&c.flags.to_le_bytes());
        table.extend_from_slice(&offset.to_le_bytes());
        table.extend_from_slice(&(c.data.len() as u64).to_le_bytes());
        table.extend_from_slice(&crc32(&c.data).to_le_bytes());
        offset += c.data.len() as u64;
    }
    let mut out = Vec::new();
    out.extend_from_slice(&[0x89, b'P', b'R', b'I', b'M', b'\r', b'\n', 0x1a]);
    out.extend_from_slice(&h.major.to_le_bytes());
    out.extend_from_slice(&h.minor.to_le_bytes());
    out.extend_from_slice(&h.flags.to_le_bytes());
    out.extend_from_slice(&h.record_size.to_le_bytes());
    out.extend_from_slice(&(chunks.len() as u16).to_le_bytes());
    out.extend_from_slice(&h.reserved.to_le_bytes());
    out.extend_from_slice(&h.primitive_count.to_le_bytes());
    out.extend_from_slice(&crc32(&table).to_le_bytes());
    let hc = crc32(&out);
    out.extend_from_slice(&hc.to_le_bytes());
    out.extend_from_slice(&table);
    for c in chunks {
        out.extend_from_slice(&c.data);
    }
    out
}

/// Recomputes the header and table CRCs of a file after an edit.
pub fn fix_crcs(b: &mut [u8]) {
    let n = u16::from_le_bytes([b[18], b[19]]) as usize;
    let t = crc32(&b[40..40 + 28 * n]);
    b[32..36].copy_from_slice(&t.to_le_bytes());
    let h = crc32(&b[..36]);
    b[36..40].copy_from_slice(&h.to_le_bytes());
}

/// One 45-byte record from raw values.
pub fn record(type_code: u8, v: [f32; 11]) -> Vec<u8> {
    let mut r = vec![type_code];
    for x in v {
        r.extend_from_slice(&x.to_le_bytes());
    }
    r
}

/// The two records of [`two_primitives`], each encoded by `enc`.
fn two_with(enc: fn(u8, [f32; 11]) -> Vec<u8>) -> Vec<u8> {
    let pi4 = std::f32::consts::FRAC_PI_4;
    let mut r = enc(1, [1.0, 0.5, 0.25, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    r.extend(enc(5, [0.5, 0.5, 0.5, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, pi4]));
    r
}

/// The two records of [`two_primitives`], encoded by hand.
pub fn two_records() -> Vec<u8> {
    two_with(record)
}

/// One 23-byte half-precision record (§7.4) from raw values.
pub fn half_record(type_code: u8, v: [f32; 11]) -> Vec<u8> {
    let mut r = vec![type_code];
    for x in v {
        r.extend_from_slice(&half::f16::from_f32(x).to_le_bytes());
    }
    r
}

/// The two records of [`two_primitives`] in half precision.
pub fn two_half_records() -> Vec<u8> {
    two_with(half_record)
}

fn rech(data: Vec<u8>) -> Chunk {
    Chunk {
        tag: *b"RECH",
        flags: 1,
        data,
    }
}

fn recs(data: Vec<u8>) -> Chunk {
    Chunk {
        tag: *b"RECS",
        flags: 1,
        data,
    }
}

fn optional(tag: &[u8; 4], data: Vec<u8>) -> Chunk {
    Chunk {
        tag: *tag,
        flags: 0,
        data,
    }
}

fn meta(entries: &[(&str, &str)]) -> Vec<u8> {
    let mut d = (entries.len() as u32).to_le_bytes().to_vec();
    for (k, v) in entries {
        d.extend_from_slice(&(k.len() as u16).to_le_bytes());
        d.extend_from_slice(k.as_bytes());
        d.extend_from_slice(&(v.len() as u32).to_le_bytes());
        d.extend_from_slice(v.as_bytes());
    }
    d
}

/// One record with its bytes at `field_offset` replaced by `value`.
fn bad_record(field_offset: usize, value: f32) -> Vec<u8> {
    let mut r = two_records();
    r[field_offset..field_offset + 4].copy_from_slice(&value.to_le_bytes());
    r
}

fn two(chunks: Vec<Chunk>) -> Vec<u8> {
    build(Head::v1(2), &chunks)
}

/// Byte offset of the first record in a one-chunk file.
pub const REC0: u64 = 40 + 28;

/// Every file that must fail, with its expected error.
pub fn invalid() -> Vec<Invalid> {
    let base = two(vec![recs(two_records())]);
    let mut v = Vec::new();
    let mut push = |name, bytes, kind, section, byte| {
        v.push(Invalid {
            name,
            bytes,
            kind,
            section,
            byte,
        })
    };

    let mut b = base.clone();
    b[1] = b'Q';
    push("s8_1-bad-magic.prim", b, "format", "§8.1", 0);

    let mut b = base.clone();
    b.truncate(base.len() - 10);
    push("s8_2-truncated-records.prim", b, "format", "§8.2", REC0);

    let mut b = base.clone();
    b[36] ^= 0x01;
    push("s8_3-header-crc.prim", b, "format", "§8.3", 36);

    let mut b = base.clone();
    b[40] = b'X'; // tag RECS -> XECS, table CRC not fixed
    let h = crc32(&b[..36]);
    b[36..40].copy_from_slice(&h.to_le_bytes());
    push("s8_3-table-crc.prim", b, "format", "§8.3", 32);

    let mut h = Head::v1(2);
    h.major = 2;
    push(
        "s8_4-major-2.prim",
        build(h, &[recs(two_records())]),
        "unsupported",
        "§8.4",
        8,
    );
    let mut h = Head::v1(2);
    // 1.1 adds SUBT and RECQ (spec §7.5, §7.6): 1.2 is the first minor this reader does not know.
    h.minor = 2;
    push(
        "s8_4-minor-newer.prim",
        build(h, &[recs(two_records())]),
        "unsupported",
        "§8.4",
        8,
    );

    let mut h = Head::v1(2);
    h.flags = 1;
    push(
        "s8_5-header-flag.prim",
        build(h, &[recs(two_records())]),
        "format",
        "§8.5",
        12,
    );
    let mut h = Head::v1(2);
    h.record_size = 44;
    push(
        "s8_5-record-size-small.prim",
        build(h, &[recs(two_records())]),
        "format",
        "§8.5",
        16,
    );
    push(
        "s8_5-chunk-flag.prim",
        two(vec![Chunk {
            tag: *b"RECS",
            flags: 3,
            data: two_records(),
        }]),
        "format",
        "§8.5",
        44,
    );

    // 100 bytes claiming 2^32 primitives: refused before any allocation.
    let mut h = Head::v1(1 << 32);
    h.record_size = 45;
    push(
        "s8_6-huge-count.prim",
        build(h, &[recs(vec![0u8; 32])]),
        "limits",
        "§8.6",
        24,
    );

    let mut b = base.clone();
    b[48..56].copy_from_slice(&(REC0 + 4).to_le_bytes());
    fix_crcs(&mut b);
    push("s8_7-chunk-gap.prim", b, "format", "§8.7", 48);
    let mut b = base.clone();
    b.extend_from_slice(b"junk");
    push("s8_7-trailing-bytes.prim", b, "format", "§8.7", base.len() as u64);

    let mut b = base.clone();
    b[REC0 as usize + 10] ^= 0x40;
    push("s8_8-record-crc.prim", b, "validation", "§8.8", REC0);

    push(
        "s8_9-no-record-chunk.prim",
        two(vec![optional(b"META", meta(&[("units", "m")]))]),
        "format",
        "§8.9",
        40,
    );
    push(
        "s8_9-unknown-required.prim",
        two(vec![
            recs(two_records()),
            Chunk {
                tag: *b"QUAT",
                flags: 1,
                data: vec![1, 2, 3],
            },
        ]),
        "unsupported",
        "§8.9",
        68,
    );
    push(
        "s8_9-two-record-chunks.prim",
        two(vec![
            recs(two_records()),
            Chunk {
                tag: *b"RECZ",
                flags: 1,
                data: vec![],
            },
        ]),
        "format",
        "§8.9",
        68,
    );
    push(
        "s8_9-optional-records.prim",
        two(vec![Chunk {
            tag: *b"RECS",
            flags: 0,
            data: two_records(),
        }]),
        "format",
        "§8.9",
        44,
    );

    push(
        "s8_10-nan-translation.prim",
        two(vec![recs(bad_record(45 + 21, f32::NAN))]),
        "validation",
        "§8.10",
        REC0 + 45 + 21,
    );
    push(
        "s8_10-infinite-rotation.prim",
        two(vec![recs(bad_record(41, f32::INFINITY))]),
        "validation",
        "§8.10",
        REC0 + 41,
    );
    push(
        "s8_11-negative-size.prim",
        two(vec![recs(bad_record(5, -0.5))]),
        "validation",
        "§8.11",
        REC0 + 5,
    );
    push(
        "s8_11-zero-size.prim",
        two(vec![recs(bad_record(45 + 9, 0.0))]),
        "validation",
        "§8.11",
        REC0 + 45 + 9,
    );
    push(
        "s8_12-eps-too-large.prim",
        two(vec![recs(bad_record(45 + 13, 9.0))]),
        "validation",
        "§8.12",
        REC0 + 45 + 13,
    );
    push(
        "s8_12-eps-too-small.prim",
        two(vec![recs(bad_record(17, 0.0005))]),
        "validation",
        "§8.12",
        REC0 + 17,
    );
    push(
        "s8_13-eps-outside-type-class.prim",
        two(vec![recs(bad_record(17, 1.0))]),
        "validation",
        "§8.13",
        REC0 + 17,
    );
    let mut r = two_records();
    r[45] = 10;
    push(
        "s8_14-reserved-type-10.prim",
        two(vec![recs(r)]),
        "validation",
        "§8.14",
        REC0 + 45,
    );
    let mut r = two_records();
    r[0] = 200;
    push(
        "s8_14-unknown-type.prim",
        two(vec![recs(r)]),
        "validation",
        "§8.14",
        REC0,
    );

    push(
        "s8_15-records-short.prim",
        build(Head::v1(3), &[recs(two_records())]),
        "validation",
        "§8.15",
        40 + 16,
    );
    let z = {
        use std::io::Write;
        let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(9));
        e.write_all(&two_records()[..45]).unwrap();
        e.finish().unwrap()
    };
    push(
        "s8_15-recz-short.prim",
        two(vec![Chunk {
            tag: *b"RECZ",
            flags: 1,
            data: z,
        }]),
        "validation",
        "§8.15",
        REC0,
    );
    push(
        "s8_15-recz-not-zlib.prim",
        two(vec![Chunk {
            tag: *b"RECZ",
            flags: 1,
            data: two_records(),
        }]),
        "validation",
        "§8.15",
        REC0,
    );

    push(
        "s8_15-rech-short.prim",
        two(vec![rech(two_half_records()[..23].to_vec())]),
        "validation",
        "§8.15",
        40 + 16,
    );
    let mut r = two_half_records();
    r[11..13].copy_from_slice(&half::f16::INFINITY.to_le_bytes());
    push(
        "s8_10-rech-infinite-translation.prim",
        two(vec![rech(r)]),
        "validation",
        "§8.10",
        REC0 + 11,
    );
    let mut r = two_half_records();
    r[23 + 5..23 + 7].copy_from_slice(&half::f16::ZERO.to_le_bytes());
    push(
        "s8_11-rech-zero-size.prim",
        two(vec![rech(r)]),
        "validation",
        "§8.11",
        REC0 + 23 + 5,
    );

    let meta_at = REC0 + 28 + 90; // data of chunk 1 in a two-chunk file
    push(
        "s8_16-keys-not-ascending.prim",
        two(vec![
            recs(two_records()),
            optional(b"META", meta(&[("units", "m"), ("fit.grid", "100")])),
        ]),
        "validation",
        "§8.16",
        meta_at + 4 + 2 + 5 + 4 + 1,
    );
    push(
        "s8_16-bad-key.prim",
        two(vec![recs(two_records()), optional(b"META", meta(&[("my key", "x")]))]),
        "validation",
        "§8.16",
        meta_at + 4,
    );
    let mut d = meta(&[("units", "m")]);
    d.truncate(d.len() - 1);
    push(
        "s8_16-value-past-end.prim",
        two(vec![recs(two_records()), optional(b"META", d)]),
        "validation",
        "§8.16",
        meta_at + 4 + 2 + 5,
    );

    let mut names = 3u32.to_le_bytes().to_vec();
    for n in ["a", "b", "c"] {
        names.extend_from_slice(&(n.len() as u16).to_le_bytes());
        names.extend_from_slice(n.as_bytes());
    }
    push(
        "s8_17-name-count.prim",
        two(vec![recs(two_records()), optional(b"NAME", names)]),
        "validation",
        "§8.17",
        meta_at,
    );
    let mut names = 2u32.to_le_bytes().to_vec();
    names.extend_from_slice(&2u16.to_le_bytes());
    names.extend_from_slice(&[0xff, 0xfe]);
    names.extend_from_slice(&0u16.to_le_bytes());
    push(
        "s8_17-name-not-utf8.prim",
        two(vec![recs(two_records()), optional(b"NAME", names)]),
        "validation",
        "§8.17",
        meta_at + 4,
    );

    push(
        "s8_18-sha256-uppercase.prim",
        two(vec![
            recs(two_records()),
            optional(
                b"META",
                meta(&[(
                    "source.sha256",
                    "9F86D081884C7D659A2FEAA0C55AD015A3BF4F1B2B0B822CD15D6C15B0F00A08",
                )]),
            ),
        ]),
        "validation",
        "§8.18",
        meta_at + 4 + 2 + 13,
    );
    push(
        "s8_18-fidelity-not-number.prim",
        two(vec![
            recs(two_records()),
            optional(b"META", meta(&[("fidelity.iou", "high")])),
        ]),
        "validation",
        "§8.18",
        meta_at + 4 + 2 + 12,
    );
    // spec §7.5: the SUBT chunk after the records of a 1.1 file.
    let v11 = Head {
        minor: 1,
        ..Head::v1(2)
    };
    let subt = |data: Vec<u8>| Chunk {
        tag: *b"SUBT",
        flags: 1,
        data,
    };
    let subt_at = REC0 + 28 + 90;
    push(
        "s8_19-subt-short.prim",
        build(v11, &[recs(two_records()), subt(vec![0])]),
        "validation",
        "§8.19",
        40 + 28 + 16,
    );
    push(
        "s8_19-subt-role-2.prim",
        build(v11, &[recs(two_records()), subt(vec![0, 2])]),
        "validation",
        "§8.19",
        subt_at + 1,
    );
    push(
        "s8_20-subt-in-1-0.prim",
        build(Head::v1(2), &[recs(two_records()), subt(vec![0, 1])]),
        "validation",
        "§8.20",
        10,
    );
    push(
        "s8_9-subt-optional.prim",
        build(
            v11,
            &[
                recs(two_records()),
                Chunk {
                    tag: *b"SUBT",
                    flags: 0,
                    data: vec![0, 1],
                },
            ],
        ),
        "format",
        "§8.9",
        40 + 28 + 4,
    );

    // spec §7.6: RECQ files are version 1.1; the chunk's data starts at REC0.
    let recq_file = |minor: u16, data: Vec<u8>| {
        build(
            Head { minor, ..Head::v1(2) },
            &[Chunk {
                tag: *b"RECQ",
                flags: 1,
                data,
            }],
        )
    };
    let q = two_quantized();
    push(
        "s8_25-recq-in-version-1_0.prim",
        recq_file(0, q.clone()),
        "validation",
        "§8.25",
        10,
    );
    let mut r = q.clone();
    r[0] = 2;
    push(
        "s8_25-recq-bad-coding.prim",
        recq_file(1, r),
        "validation",
        "§8.25",
        REC0,
    );
    let mut r = q.clone();
    r[3] = 0;
    push(
        "s8_25-recq-zero-bits.prim",
        recq_file(1, r),
        "validation",
        "§8.25",
        REC0 + 3,
    );
    let mut r = q.clone();
    r[8..12].copy_from_slice(&0f32.to_le_bytes());
    push(
        "s8_25-recq-zero-size-max.prim",
        recq_file(1, r),
        "validation",
        "§8.25",
        REC0 + 8,
    );
    push(
        "s8_25-recq-short-header.prim",
        recq_file(1, q[..20].to_vec()),
        "validation",
        "§8.25",
        REC0,
    );
    push(
        "s8_26-recq-short-payload.prim",
        recq_file(1, q[..q.len() - 1].to_vec()),
        "validation",
        "§8.26",
        REC0 + 28,
    );
    let mut r = q.clone();
    // 2 × 128 bits fill 32 bytes exactly: one more byte is a payload too long.
    r.push(0);
    push(
        "s8_26-recq-long-payload.prim",
        recq_file(1, r),
        "validation",
        "§8.26",
        REC0 + 28,
    );
    let mut r = q.clone();
    // Type code column first: record 0's code 1 becomes 13.
    r[28] |= 0x0C;
    push(
        "s8_14-recq-type-code.prim",
        recq_file(1, r),
        "validation",
        "§8.14",
        REC0,
    );
    v
}

/// The `RECQ` chunk data of [`two_primitives`] with its codes stored
/// (coding 0), so that invalid files can edit them in place: the reference
/// writer deflates these 32 bytes, and a stored payload is as valid (§7.6.1).
pub fn two_quantized() -> Vec<u8> {
    let mut q =
        prim::format::quantized::encode(two_primitives().primitives(), prim::format::quantized::Bits::DEFAULT).unwrap();
    if q[0] == 1 {
        let packed = prim::format::compressed::decompress(&q[28..], 32).unwrap();
        q.truncate(28);
        q[0] = 0;
        q.extend(packed);
    }
    q
}

/// A `.prim.json` file that must fail, and where.
pub struct InvalidJson {
    /// File name, starting with the rule's section.
    pub name: &'static str,
    /// The text.
    pub text: String,
    /// Expected [`prim::Error::kind_name`].
    pub kind: &'static str,
    /// Expected section of the (first) finding.
    pub section: &'static str,
    /// Expected line (syntax errors).
    pub line: Option<u64>,
    /// Expected record (value rules).
    pub record: Option<u64>,
}

/// Every `.prim.json` file that must fail: the JSON form of
/// [`two_primitives`] with one rule broken.
pub fn invalid_json() -> Vec<InvalidJson> {
    let base = prim::format::json::to_string(&two_primitives());
    let edit = |from: &str, to: &str| {
        assert!(base.contains(from), "{from}");
        base.replacen(from, to, 1)
    };
    let j = |name, text, kind, section, line, record| InvalidJson {
        name,
        text,
        kind,
        section,
        line,
        record,
    };
    vec![
        j(
            "s11-unknown-member.prim.json",
            edit(
                "\"records\": \"plain\",",
                "\"records\": \"plain\",\n  \"colour\": \"red\",",
            ),
            "format",
            "§11",
            Some(5),
            None,
        ),
        j(
            "s11-trailing-comma.prim.json",
            edit("]}\n  ]", "]},\n  ]"),
            "format",
            "§11",
            Some(8),
            None,
        ),
        j(
            "s11-not-prim.prim.json",
            edit("\"format\": \"prim\"", "\"format\": \"gltf\""),
            "format",
            "§11",
            None,
            None,
        ),
        j(
            "s8_4-version-2.prim.json",
            edit("\"version\": \"1.0\"", "\"version\": \"2.0\""),
            "unsupported",
            "§8.4",
            None,
            None,
        ),
        j(
            "s8_20-subtract-in-1-0.prim.json",
            edit(
                "\"rotation\": [0.0, 0.0, 0.0]}",
                "\"rotation\": [0.0, 0.0, 0.0], \"subtract\": true}",
            ),
            "validation",
            "§8.20",
            None,
            Some(0),
        ),
        j(
            "s8_11-negative-size.prim.json",
            edit("\"size\": [1.0, 0.5, 0.25]", "\"size\": [1.0, -0.5, 0.25]"),
            "validation",
            "§8.11",
            None,
            Some(0),
        ),
        j(
            "s8_13-eps-outside-type-class.prim.json",
            edit("\"eps\": [1.0, 1.0]", "\"eps\": [1.0, 0.25]"),
            "validation",
            "§8.13",
            None,
            Some(1),
        ),
        j(
            "s8_14-unknown-type.prim.json",
            edit("\"type\": \"superellipsoid\"", "\"type\": \"supertoroid\""),
            "validation",
            "§8.14",
            None,
            Some(1),
        ),
        j(
            "s8_18-sha256-short.prim.json",
            edit(
                "\"records\": \"plain\",",
                "\"records\": \"plain\",\n  \"metadata\": {\"source.sha256\": \"abc\"},",
            ),
            "validation",
            "§8.18",
            None,
            None,
        ),
    ]
}
