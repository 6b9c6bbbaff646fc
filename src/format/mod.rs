//! The `.prim` codec: bytes ↔ [`Model`], exactly as `spec/prim-format.md`
//! defines them. One file per spec section: [`header`] (§2), [`chunk`] (§3),
//! [`record`] (§4), [`compressed`] (§7.1), [`metadata`] (§7.2), [`names`]
//! (§7.3), [`half`] (§7.4), [`subtract`] (§7.5), [`json`] (§11).
//!
//! Reading: [`from_bytes`] and [`from_reader`] share one code path
//! (`from_reader` reads the input, bounded by [`Limits::max_alloc`], and
//! decodes the bytes). [`validate`] runs the same decoder and returns a
//! [`Report`] with every finding, each with its byte offset and spec §.
//! Writing: [`to_vec`] and [`to_writer`] give the canonical encoding (§9.3).
//!
//! # What a reader accepts
//! The reader is strict: everything spec §8 forbids is refused. Beyond the
//! canonical form that the writer produces, it accepts only what the spec
//! allows: chunks in any order, `record_size` larger than 45 (the extra
//! bytes of each record are skipped, §9.2), and unknown optional chunks
//! (skipped, and so lost on re-encoding).
//!
//! # Example
//! ```
//! use prim::format::{from_bytes, to_vec, ReadOptions, WriteOptions};
//! use prim::model::{Model, PrimType, Primitive};
//! # fn main() -> Result<(), prim::Error> {
//! let cube = Primitive::new(PrimType::Cuboid, [1.0, 2.0, 3.0], [0.1, 0.1], [0.0; 3], [0.0; 3])?;
//! let model = Model::new(vec![cube]);
//! let bytes = to_vec(&model, &WriteOptions::DEFAULT)?;
//! assert_eq!(bytes.len(), 40 + 28 + 45);
//! assert_eq!(from_bytes(&bytes, &ReadOptions::DEFAULT)?, model);
//! # Ok(())
//! # }
//! ```

pub mod chunk;
pub mod compressed;
pub mod half;
pub mod header;
pub mod json;
pub mod metadata;
pub mod names;
pub mod quantized;
pub mod record;
pub mod subtract;

use crate::error::{Error, ErrorKind, Finding, Position, Report, Result};
use crate::limits::Limits;
use crate::model::{Model, RecordStorage};
use chunk::{ChunkEntry, ChunkKind};
use header::{Header, RECORD_SIZE};
use record::RECORD_LEN;
use std::io::{Read, Write};

pub use header::{minor_for, MAGIC, MINOR_SUBTRACTION, QUANTIZED_MINOR, VERSION_MAJOR, VERSION_MINOR};

/// Every rule of spec §8, in order (used to name the section of a finding).
pub const RULES: [&str; 22] = [
    "§8.1", "§8.2", "§8.3", "§8.4", "§8.5", "§8.6", "§8.7", "§8.8", "§8.9", "§8.10", "§8.11", "§8.12", "§8.13",
    "§8.14", "§8.15", "§8.16", "§8.17", "§8.18", "§8.19", "§8.20", "§8.25", "§8.26",
];

/// How to read a `.prim` file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct ReadOptions {
    /// Budgets for counts and allocations (spec §10). Default: [`Limits::DEFAULT`].
    pub limits: Limits,
}

impl ReadOptions {
    /// The default options.
    pub const DEFAULT: ReadOptions = ReadOptions {
        limits: Limits::DEFAULT,
    };
    /// Sets [`ReadOptions::limits`].
    pub const fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions::DEFAULT
    }
}

/// How to store the records (spec §3.2, §7.1, §7.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Storage {
    /// As the model records it ([`Model::storage`]): what it was read
    /// with, so that a file read and written again is byte-identical.
    AsModel,
    /// Exactly this storage.
    Use(RecordStorage),
}

/// How to write a `.prim` file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct WriteOptions {
    /// Record storage. Default: [`Storage::AsModel`].
    pub storage: Storage,
}

impl WriteOptions {
    /// The default options.
    pub const DEFAULT: WriteOptions = WriteOptions {
        storage: Storage::AsModel,
    };
    /// Sets [`WriteOptions::storage`].
    pub const fn with_storage(mut self, storage: Storage) -> Self {
        self.storage = storage;
        self
    }
    /// The record storage `model` is written with under these options.
    pub fn storage_for(&self, model: &Model) -> RecordStorage {
        match self.storage {
            Storage::AsModel => model.storage(),
            Storage::Use(s) => s,
        }
    }
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions::DEFAULT
    }
}

/// Decodes a `.prim` file held in memory. Fatal problems (header, chunk
/// table: §8.1–§8.7, §8.9) give a [`ErrorKind::Format`], [`ErrorKind::Limits`]
/// or [`ErrorKind::Unsupported`] error at the offending byte; problems inside
/// chunks (§8.8, §8.10–§8.20) are all collected into one
/// [`ErrorKind::Validation`] report.
pub fn from_bytes(bytes: &[u8], opts: &ReadOptions) -> Result<Model> {
    let (model, report) = decode(bytes, opts)?;
    match model {
        Some(m) if report.is_empty() => Ok(m),
        _ => Err(report.into()),
    }
}

/// Decodes a `.prim` file from a reader: reads it to the end (at most
/// [`Limits::max_alloc`] bytes) and decodes it with [`from_bytes`].
pub fn from_reader(mut reader: impl Read, opts: &ReadOptions) -> Result<Model> {
    let bytes = read_bounded(&mut reader, &opts.limits)?;
    from_bytes(&bytes, opts)
}

/// Reads all of `reader`, refusing more than `limits.max_alloc` bytes.
pub(crate) fn read_bounded(reader: &mut dyn Read, limits: &Limits) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    reader
        .take(limits.max_alloc.saturating_add(1))
        .read_to_end(&mut bytes)?;
    Limits::check(Position::default(), "input bytes", bytes.len() as u64, limits.max_alloc)?;
    Ok(bytes)
}

/// Validates a `.prim` file held in memory, returning every finding (empty
/// when the file is valid). A fatal problem is the report's last finding.
pub fn validate(bytes: &[u8], opts: &ReadOptions) -> Report {
    match decode(bytes, opts) {
        Ok((_, report)) => report,
        Err(e) => {
            let mut r = Report::default();
            r.add(error_finding(&e));
            r
        }
    }
}

/// Turns a reader error into a [`Finding`] (position, § and message).
pub fn error_finding(e: &Error) -> Finding {
    let message = match e.kind() {
        ErrorKind::Format { message, .. } => message.clone(),
        ErrorKind::Limits {
            what, requested, limit, ..
        } => format!("{what} = {requested} exceeds the limit {limit}"),
        ErrorKind::Unsupported { what, .. } => what.clone(),
        _ => e.to_string(),
    };
    let section = e
        .section()
        .or_else(|| cited_section(&message))
        .unwrap_or(match e.kind() {
            ErrorKind::Limits { .. } => "§8.6",
            _ => "§8",
        });
    Finding {
        position: e.position().cloned().unwrap_or_default(),
        section,
        message,
    }
}

/// The §8 rule a message cites, if any.
fn cited_section(message: &str) -> Option<&'static str> {
    // Longest first, so "§8.10" is not read as "§8.1".
    RULES.iter().rev().copied().find(|r| {
        message.match_indices(r).any(|(i, _)| {
            !message[i + r.len()..]
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_digit())
        })
    })
}

/// The shared decoder: fatal errors as `Err`, collected findings in the
/// report; the model only when the report is empty.
fn decode(bytes: &[u8], opts: &ReadOptions) -> Result<(Option<Model>, Report)> {
    let header = Header::parse(bytes, &opts.limits)?;
    let entries = chunk::parse_table(bytes, &header)?;
    let mut report = Report::capped(opts.limits.max_findings);
    for (i, e) in entries.iter().enumerate() {
        let actual = crc32(chunk_data(bytes, e));
        if actual != e.crc {
            report.push(
                Position::byte(e.offset),
                "§8.8",
                format!(
                    "chunk {i} ({}) has crc 0x{:08x} but its {} bytes have CRC-32 0x{actual:08x}",
                    chunk::tag_text(e.tag),
                    e.crc,
                    e.length
                ),
            );
        }
    }
    let mut primitives = Vec::new();
    let mut storage = RecordStorage::Plain;
    let mut metadata = Default::default();
    let mut names = None;
    let mut negative = None;
    for e in &entries {
        let data = chunk_data(bytes, e);
        match e.kind() {
            ChunkKind::Records | ChunkKind::CompressedRecords | ChunkKind::HalfRecords => {
                storage = match e.kind() {
                    ChunkKind::CompressedRecords => RecordStorage::Deflate,
                    ChunkKind::HalfRecords => RecordStorage::Half,
                    _ => RecordStorage::Plain,
                };
                primitives = decode_records(data, e, &header, &mut report);
            }
            ChunkKind::QuantizedRecords => {
                storage = RecordStorage::Quantized;
                primitives = decode_quantized(data, e, &header, &mut report);
            }
            ChunkKind::Metadata => metadata = metadata::decode(data, e.offset, &mut report),
            ChunkKind::Names => names = names::decode(data, e.offset, header.primitive_count, &mut report),
            ChunkKind::Subtraction => negative = subtract::decode(data, e, &header, &mut report),
            // §3.2: unknown optional chunks are skipped.
            ChunkKind::Unknown(_) => {}
        }
    }
    if !report.is_empty() {
        return Ok((None, report));
    }
    let names = names.unwrap_or_else(|| vec![None; primitives.len()]);
    let mut model = Model::from_parts(primitives, names, metadata, storage)?;
    if let Some(negative) = negative {
        model = model.with_negatives(negative)?;
    }
    Ok((Some(model), report))
}

/// The stored bytes of a chunk (bounds checked by [`chunk::parse_table`]).
fn chunk_data<'a>(bytes: &'a [u8], e: &ChunkEntry) -> &'a [u8] {
    // parse_table guarantees offset + length <= bytes.len().
    &bytes[e.offset as usize..(e.offset + e.length) as usize]
}

/// Decodes and validates the records of a `RECS`, `RECZ` or `RECH` chunk
/// (§8.15, §8.10–§8.14), pushing a finding per broken rule.
fn decode_records(data: &[u8], e: &ChunkEntry, header: &Header, report: &mut Report) -> Vec<crate::model::Primitive> {
    let half = e.kind() == ChunkKind::HalfRecords;
    // §7.4: half records have their own fixed size; record_size is for RECS / RECZ.
    let stride = if half {
        half::HALF_RECORD_LEN
    } else {
        header.record_size as usize
    };
    // Header::parse checked primitive_count × record_size (>= stride) against max_alloc.
    let expected = header.primitive_count.saturating_mul(stride as u64);
    let compressed = e.kind() == ChunkKind::CompressedRecords;
    let inflated;
    let raw: &[u8] = if compressed {
        match compressed::decompress(data, expected) {
            Ok(v) => {
                inflated = v;
                &inflated
            }
            Err(msg) => {
                report.push(Position::byte(e.offset), "§8.15", msg);
                return Vec::new();
            }
        }
    } else if e.length != expected {
        report.push(
            Position::byte(e.entry_offset + 16),
            "§8.15",
            format!(
                "{} chunk has {} bytes, but primitive_count × {} = {} × {stride} = {expected}",
                chunk::tag_text(e.tag),
                e.length,
                if half { "23" } else { "record_size" },
                header.primitive_count
            ),
        );
        return Vec::new();
    } else {
        data
    };
    let mut out = Vec::new();
    for (i, rec) in raw.chunks_exact(stride).enumerate() {
        let p = if half {
            let mut fixed = [0u8; half::HALF_RECORD_LEN];
            fixed.copy_from_slice(rec);
            half::decode(&fixed)
        } else {
            let mut fixed = [0u8; RECORD_LEN];
            fixed.copy_from_slice(&rec[..RECORD_LEN]);
            record::decode(&fixed)
        };
        let findings = accept(&p, &mut out, report);
        let rec_start = (i * stride) as u64;
        for f in findings {
            let (byte, suffix) = if compressed {
                (
                    e.offset,
                    format!(" (byte {} of the inflated records)", rec_start + f.field.offset()),
                )
            } else if half {
                (e.offset + rec_start + half::field_offset(f.field), String::new())
            } else {
                (e.offset + rec_start + f.field.offset(), String::new())
            };
            report.push(
                Position::record(i as u64, Some(byte)),
                f.section,
                format!("{}{suffix}", f.message),
            );
        }
    }
    out
}

/// Checks one decoded record (§8.10–§8.14): a valid one is pushed to `out`
/// and no finding is returned; otherwise its field findings are returned for
/// the caller to place.
fn accept(
    p: &crate::model::RawPrimitive,
    out: &mut Vec<crate::model::Primitive>,
    report: &mut Report,
) -> Vec<crate::model::FieldFinding> {
    let findings = p.findings();
    if findings.is_empty() {
        match p.validate() {
            Ok(v) => out.push(v),
            Err(err) => report.findings.push(error_finding(&err)),
        }
    }
    findings
}

/// Decodes and validates the records of a `RECQ` chunk (§7.6: rules §8.25,
/// §8.26, then §8.10–§8.14 on the decoded values, reported at the chunk's
/// data with the record's index).
fn decode_quantized(data: &[u8], e: &ChunkEntry, header: &Header, report: &mut Report) -> Vec<crate::model::Primitive> {
    if header.minor < header::QUANTIZED_MINOR {
        // spec §8.25: RECQ is a 1.1 chunk.
        report.push(
            Position::byte(header::OFF_MINOR as u64),
            "§8.25",
            format!(
                "a RECQ chunk needs version 1.1 or later, the file says 1.{}",
                header.minor
            ),
        );
        return Vec::new();
    }
    let raws = match quantized::decode(data, header.primitive_count) {
        Ok(r) => r,
        Err((at, section, msg)) => {
            report.push(Position::byte(e.offset + at), section, msg);
            return Vec::new();
        }
    };
    let mut out = Vec::new();
    for (i, p) in raws.iter().enumerate() {
        for f in accept(p, &mut out, report) {
            report.push(Position::record(i as u64, Some(e.offset)), f.section, f.message);
        }
    }
    out
}

/// The primitives as a file with record storage `storage` holds them: the
/// same for `RECS` and `RECZ`, rounded to binary16 for `RECH` (§7.4), on the
/// quantization grid for `RECQ` (§7.6). Writing them with that storage gives
/// these values back on reading; measuring them measures what is stored.
pub fn stored_primitives(
    primitives: &[crate::model::Primitive],
    storage: RecordStorage,
) -> Result<Vec<crate::model::Primitive>> {
    match storage {
        RecordStorage::Half => primitives
            .iter()
            .enumerate()
            .map(|(i, p)| half::quantize(i, p)?.validate())
            .collect(),
        RecordStorage::Quantized => quantized::round_trip(primitives, quantized::Bits::DEFAULT)?
            .iter()
            .map(|r| r.validate())
            .collect(),
        _ => Ok(primitives.to_vec()),
    }
}

/// Encodes `model` canonically (spec §9.3) into a new buffer.
pub fn to_vec(model: &Model, opts: &WriteOptions) -> Result<Vec<u8>> {
    let storage = opts.storage_for(model);
    let mut records = Vec::new();
    for (i, p) in model.primitives().iter().enumerate() {
        match storage {
            RecordStorage::Half => half::encode(&half::quantize(i, p)?, &mut records),
            RecordStorage::Quantized => {}
            _ => record::encode(&p.raw(), &mut records),
        }
    }
    let mut chunks: Vec<(ChunkKind, Vec<u8>)> = Vec::new();
    chunks.push(match storage {
        RecordStorage::Deflate => (ChunkKind::CompressedRecords, compressed::compress(&records)?),
        RecordStorage::Half => (ChunkKind::HalfRecords, records),
        RecordStorage::Quantized => (
            ChunkKind::QuantizedRecords,
            quantized::encode(model.primitives(), quantized::Bits::DEFAULT)?,
        ),
        _ => (ChunkKind::Records, records),
    });
    if !model.metadata().is_empty() {
        chunks.push((ChunkKind::Metadata, metadata::encode(model.metadata())));
    }
    if model.has_names() {
        chunks.push((ChunkKind::Names, names::encode(model.names())));
    }
    // spec §7.5, §9.3: only a model with a negative carries SUBT (and is 1.1).
    if model.has_negatives() {
        chunks.push((ChunkKind::Subtraction, subtract::encode(model.negatives())));
    }
    let mut table = Vec::new();
    let mut offset = chunk::data_start(chunks.len());
    for (kind, data) in &chunks {
        ChunkEntry::for_data(*kind, offset, data).encode(&mut table);
        offset += data.len() as u64;
    }
    let header = Header {
        major: VERSION_MAJOR,
        // spec §9.1: the lowest minor that expresses the model as written.
        minor: minor_for(model).max(if storage == RecordStorage::Quantized {
            QUANTIZED_MINOR
        } else {
            0
        }),
        flags: 0,
        record_size: RECORD_SIZE,
        chunk_count: chunks.len() as u16,
        primitive_count: model.len() as u64,
        table_crc: crc32(&table),
    };
    let mut out = Vec::new();
    out.extend_from_slice(&header.encode());
    out.extend_from_slice(&table);
    for (_, data) in &chunks {
        out.extend_from_slice(data);
    }
    Ok(out)
}

/// Encodes `model` canonically (spec §9.3) into a writer.
pub fn to_writer(mut writer: impl Write, model: &Model, opts: &WriteOptions) -> Result<()> {
    writer.write_all(&to_vec(model, opts)?)?;
    Ok(())
}

/// CRC-32 (ISO-HDLC, as zlib's `crc32`) of `data` (spec §1.3).
pub fn crc32(data: &[u8]) -> u32 {
    crc32fast::hash(data)
}

fn le_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}
fn le_u64(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// A bounds-checked little-endian reader over a chunk's data, tracking file offsets.
struct Cursor<'a> {
    data: &'a [u8],
    at: usize,
    base: u64,
}

impl<'a> Cursor<'a> {
    fn new(data: &'a [u8], base: u64) -> Self {
        Cursor { data, at: 0, base }
    }
    /// File offset of the next byte.
    fn position(&self) -> u64 {
        self.base + self.at as u64
    }
    fn remaining(&self) -> usize {
        self.data.len() - self.at
    }
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.data.len())?;
        let s = &self.data[self.at..end];
        self.at = end;
        Some(s)
    }
    fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|b| u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}
