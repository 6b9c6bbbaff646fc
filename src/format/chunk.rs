//! spec §3: the chunk table and the chunk set.
//!
//! The table follows the header at byte 40: `chunk_count` entries of 28 bytes.
//!
//! ```text
//! offset size field
//!      0    4 tag      four bytes, e.g. "RECS"
//!      4    4 flags    u32; bit 0 = required, other bits 0
//!      8    8 offset   u64, byte offset of the chunk's data from the start of the file
//!     16    8 length   u64, bytes of stored data
//!     24    4 crc      u32, CRC-32 of the stored data
//! ```

use super::header::{truncated, Header, HEADER_SIZE, OFF_TABLE_CRC};
use super::{crc32, le_u32, le_u64};
use crate::error::{Error, Position, Result};

/// §3: size of one chunk table entry in bytes.
pub const ENTRY_SIZE: usize = 28;
/// §3.1: the `required` bit of an entry's flags.
pub const FLAG_REQUIRED: u32 = 1;

/// §3.2: tag of the plain record chunk (required).
pub const TAG_RECS: [u8; 4] = *b"RECS";
/// §7.1: tag of the deflate-compressed record chunk (required).
pub const TAG_RECZ: [u8; 4] = *b"RECZ";
/// §7.4: tag of the half-precision record chunk (required).
pub const TAG_RECH: [u8; 4] = *b"RECH";
/// §7.6: tag of the quantized record chunk (required).
pub const TAG_RECQ: [u8; 4] = *b"RECQ";
/// §7.2: tag of the metadata chunk (optional).
pub const TAG_META: [u8; 4] = *b"META";
/// §7.3: tag of the per-primitive names chunk (optional).
pub const TAG_NAME: [u8; 4] = *b"NAME";

/// §7.5: tag of the subtraction chunk (required; version 1.1).
pub const TAG_SUBT: [u8; 4] = *b"SUBT";

/// §3.2: the chunk kinds this reader knows, and `Unknown` for any other tag.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkKind {
    /// `RECS`: the primitive records, plain (§3.2, §4).
    Records,
    /// `RECZ`: the primitive records, zlib/deflate-compressed (§7.1).
    CompressedRecords,
    /// `RECH`: the primitive records in half precision (§7.4).
    HalfRecords,
    /// `RECQ`: the primitive records quantized and entropy-coded (§7.6).
    QuantizedRecords,
    /// `META`: metadata key/values (§7.2).
    Metadata,
    /// `NAME`: per-primitive names (§7.3).
    Names,
    /// `SUBT`: which primitives are subtracted (§7.5, version 1.1).
    Subtraction,
    /// Any other tag.
    Unknown([u8; 4]),
}

impl ChunkKind {
    /// The kind of a tag.
    pub fn from_tag(tag: [u8; 4]) -> ChunkKind {
        match &tag {
            b"RECS" => ChunkKind::Records,
            b"RECZ" => ChunkKind::CompressedRecords,
            b"RECH" => ChunkKind::HalfRecords,
            b"RECQ" => ChunkKind::QuantizedRecords,
            b"META" => ChunkKind::Metadata,
            b"NAME" => ChunkKind::Names,
            b"SUBT" => ChunkKind::Subtraction,
            _ => ChunkKind::Unknown(tag),
        }
    }
    /// The tag of a kind.
    pub fn tag(self) -> [u8; 4] {
        match self {
            ChunkKind::Records => TAG_RECS,
            ChunkKind::CompressedRecords => TAG_RECZ,
            ChunkKind::HalfRecords => TAG_RECH,
            ChunkKind::QuantizedRecords => TAG_RECQ,
            ChunkKind::Metadata => TAG_META,
            ChunkKind::Names => TAG_NAME,
            ChunkKind::Subtraction => TAG_SUBT,
            ChunkKind::Unknown(t) => t,
        }
    }
    /// Whether it is one of the record chunks (`RECS`, `RECZ`, `RECH`, `RECQ`).
    pub fn is_records(self) -> bool {
        matches!(
            self,
            ChunkKind::Records | ChunkKind::CompressedRecords | ChunkKind::HalfRecords | ChunkKind::QuantizedRecords
        )
    }
    /// Whether spec §3.2 defines the kind as required; `None` for unknown tags.
    pub fn defined_required(self) -> Option<bool> {
        match self {
            ChunkKind::Records
            | ChunkKind::CompressedRecords
            | ChunkKind::HalfRecords
            | ChunkKind::QuantizedRecords
            | ChunkKind::Subtraction => Some(true),
            ChunkKind::Metadata | ChunkKind::Names => Some(false),
            ChunkKind::Unknown(_) => None,
        }
    }
}

/// Shows a tag as text, escaping non-printable bytes.
pub fn tag_text(tag: [u8; 4]) -> String {
    tag.iter()
        .flat_map(|b| std::ascii::escape_default(*b))
        .map(char::from)
        .collect()
}

/// §3: one chunk table entry, with where it was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkEntry {
    /// `tag`.
    pub tag: [u8; 4],
    /// `flags`.
    pub flags: u32,
    /// `offset` of the data from the start of the file.
    pub offset: u64,
    /// `length` of the stored data.
    pub length: u64,
    /// `crc`: CRC-32 of the stored data.
    pub crc: u32,
    /// Byte offset of this entry in the file.
    pub entry_offset: u64,
}

impl ChunkEntry {
    /// The entry's kind.
    pub fn kind(&self) -> ChunkKind {
        ChunkKind::from_tag(self.tag)
    }
    /// Whether the entry's `required` bit is set.
    pub fn required(&self) -> bool {
        self.flags & FLAG_REQUIRED != 0
    }
    /// Encodes the entry (its `entry_offset` is not stored).
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.tag);
        out.extend_from_slice(&self.flags.to_le_bytes());
        out.extend_from_slice(&self.offset.to_le_bytes());
        out.extend_from_slice(&self.length.to_le_bytes());
        out.extend_from_slice(&self.crc.to_le_bytes());
    }
    /// The entry for `data` of `kind` placed at `offset`.
    pub fn for_data(kind: ChunkKind, offset: u64, data: &[u8]) -> ChunkEntry {
        let required = kind.defined_required().unwrap_or(false);
        ChunkEntry {
            tag: kind.tag(),
            flags: if required { FLAG_REQUIRED } else { 0 },
            offset,
            length: data.len() as u64,
            crc: crc32(data),
            entry_offset: 0,
        }
    }
}

/// Byte offset of the first chunk's data for a table of `chunk_count` entries.
pub fn data_start(chunk_count: usize) -> u64 {
    (HEADER_SIZE + ENTRY_SIZE * chunk_count) as u64
}

/// Reads the chunk table and checks the fatal rules on it, in order:
/// table length (§8.2), `table_crc` (§8.3), reserved flag bits (§8.5),
/// contiguous layout up to the end of the file (§8.7, §8.2), and the chunk set
/// (§8.9). Returns the entries in table order.
pub fn parse_table(bytes: &[u8], header: &Header) -> Result<Vec<ChunkEntry>> {
    let n = header.chunk_count as usize; // <= 64 (checked by Header::parse)
    let table_end = data_start(n);
    if (bytes.len() as u64) < table_end {
        return Err(truncated(HEADER_SIZE as u64, table_end, bytes.len(), "chunk table"));
    }
    let table = &bytes[HEADER_SIZE..table_end as usize];
    let actual = crc32(table);
    if actual != header.table_crc {
        return Err(Error::format(
            Position::byte(OFF_TABLE_CRC as u64),
            Some("§8.3"),
            format!(
                "table_crc is 0x{:08x} but CRC-32 of the chunk table (bytes 40..{table_end}) is 0x{actual:08x}",
                header.table_crc
            ),
        ));
    }
    let mut entries = Vec::new();
    let mut expected_offset = table_end;
    for i in 0..n {
        let at = HEADER_SIZE + i * ENTRY_SIZE;
        let mut tag = [0u8; 4];
        tag.copy_from_slice(&bytes[at..at + 4]);
        let e = ChunkEntry {
            tag,
            flags: le_u32(bytes, at + 4),
            offset: le_u64(bytes, at + 8),
            length: le_u64(bytes, at + 16),
            crc: le_u32(bytes, at + 24),
            entry_offset: at as u64,
        };
        if e.flags & !FLAG_REQUIRED != 0 {
            return Err(Error::format(
                Position::byte(at as u64 + 4),
                Some("§8.5"),
                format!(
                    "chunk {i} ({}) has flags 0x{:08x}; only bit 0 (required) is defined",
                    tag_text(tag),
                    e.flags
                ),
            ));
        }
        if e.offset != expected_offset {
            return Err(Error::format(
                Position::byte(at as u64 + 8),
                Some("§8.7"),
                format!(
                    "chunk {i} ({}) starts at byte {}, but chunks must be contiguous in table order, so it must start at {expected_offset}",
                    tag_text(tag),
                    e.offset
                ),
            ));
        }
        let end = e.offset.checked_add(e.length).filter(|&end| end <= bytes.len() as u64);
        let Some(end) = end else {
            return Err(truncated(
                e.offset,
                e.offset.saturating_add(e.length),
                bytes.len(),
                &format!("chunk {i} ({})", tag_text(tag)),
            ));
        };
        expected_offset = end;
        entries.push(e);
    }
    if expected_offset != bytes.len() as u64 {
        return Err(Error::format(
            Position::byte(expected_offset),
            Some("§8.7"),
            format!(
                "{} bytes follow the last chunk; the file must end where its last chunk ends",
                bytes.len() as u64 - expected_offset
            ),
        ));
    }
    check_chunk_set(&entries)?;
    Ok(entries)
}

/// §8.9: exactly one record chunk (`RECS`, `RECZ` or `RECH`); each known tag at most
/// once and with the `required` bit §3.2 defines for it; no unknown chunk
/// marked required.
fn check_chunk_set(entries: &[ChunkEntry]) -> Result<()> {
    let mut seen: Vec<ChunkKind> = Vec::new();
    for (i, e) in entries.iter().enumerate() {
        let kind = e.kind();
        match kind.defined_required() {
            None if e.required() => {
                return Err(Error::unsupported(
                    Position::byte(e.entry_offset),
                    format!(
                        "chunk {i} has the unknown tag {:?} and is marked required (spec §8.9)",
                        tag_text(e.tag)
                    ),
                ));
            }
            None => continue,
            Some(req) if req != e.required() => {
                return Err(Error::format(
                    Position::byte(e.entry_offset + 4),
                    Some("§8.9"),
                    format!(
                        "chunk {i} ({}) must be marked {} (§3.2)",
                        tag_text(e.tag),
                        if req { "required" } else { "optional" }
                    ),
                ));
            }
            Some(_) => {}
        }
        if seen.contains(&kind) || (kind.is_records() && seen.iter().any(|k| k.is_records())) {
            return Err(Error::format(
                Position::byte(e.entry_offset),
                Some("§8.9"),
                format!(
                    "chunk {i} ({}) repeats a chunk kind; a file has one record chunk and each other known chunk at most once",
                    tag_text(e.tag)
                ),
            ));
        }
        seen.push(kind);
    }
    if !seen.iter().any(|k| k.is_records()) {
        return Err(Error::format(
            Position::byte(HEADER_SIZE as u64),
            Some("§8.9"),
            "the file has no record chunk (RECS, RECZ or RECH)",
        ));
    }
    Ok(())
}
