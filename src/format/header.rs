//! spec §2: the 40-byte file header.
//!
//! ```text
//! offset size field
//!      0    8 magic            89 50 52 49 4D 0D 0A 1A ("\x89PRIM\r\n\x1a")
//!      8    2 major            u16, 1
//!     10    2 minor            u16, 0 or 1 (1 when the file needs 1.1, §9.1)
//!     12    4 flags            u32, 0 (no flag is defined)
//!     16    2 record_size      u16, bytes per primitive record, >= 45
//!     18    2 chunk_count      u16, entries in the chunk table, 1..=64
//!     20    4 reserved         u32, 0
//!     24    8 primitive_count  u64
//!     32    4 table_crc        u32, CRC-32 of the chunk table
//!     36    4 header_crc       u32, CRC-32 of bytes 0..36
//! ```

use super::{crc32, le_u16, le_u32, le_u64, Limits};
use crate::error::{Error, Position, Result};

/// §2.1: the eight magic bytes every `.prim` file starts with. The first
/// byte is non-ASCII and the `\r\n` / `\x1a` catch text-mode mangling.
pub const MAGIC: [u8; 8] = [0x89, b'P', b'R', b'I', b'M', b'\r', b'\n', 0x1a];
/// §2.2: the major version this crate reads and writes.
pub const VERSION_MAJOR: u16 = 1;
/// §2.2: the highest minor version this crate reads. It writes the lowest
/// minor that can express a model ([`minor_for`], §9.1).
pub const VERSION_MINOR: u16 = 1;
/// §7.5: the first minor version with the `SUBT` chunk.
pub const MINOR_SUBTRACTION: u16 = 1;
/// §7.6: the first minor version with the `RECQ` chunk.
pub const QUANTIZED_MINOR: u16 = 1;
/// §2: size of the header in bytes.
pub const HEADER_SIZE: usize = 40;
/// §4.1: size of a v1.0 primitive record in bytes.
pub const RECORD_SIZE: u16 = 45;
/// §10: largest `record_size` a file may declare.
pub const MAX_RECORD_SIZE: u16 = 1024;
/// §10: largest `chunk_count` a file may declare.
pub const MAX_CHUNKS: u16 = 64;

/// §2: byte offset of `major`.
pub const OFF_MAJOR: usize = 8;
/// §2: byte offset of `minor`.
pub const OFF_MINOR: usize = 10;
/// §2: byte offset of `flags`.
pub const OFF_FLAGS: usize = 12;
/// §2: byte offset of `record_size`.
pub const OFF_RECORD_SIZE: usize = 16;
/// §2: byte offset of `chunk_count`.
pub const OFF_CHUNK_COUNT: usize = 18;
/// §2: byte offset of `reserved`.
pub const OFF_RESERVED: usize = 20;
/// §2: byte offset of `primitive_count`.
pub const OFF_PRIMITIVE_COUNT: usize = 24;
/// §2: byte offset of `table_crc`.
pub const OFF_TABLE_CRC: usize = 32;
/// §2: byte offset of `header_crc`.
pub const OFF_HEADER_CRC: usize = 36;

/// §2: the header's fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// §2.2 `major`.
    pub major: u16,
    /// §2.2 `minor`.
    pub minor: u16,
    /// §2.3 `flags`.
    pub flags: u32,
    /// §2.4 `record_size`: stride of the record array in bytes.
    pub record_size: u16,
    /// §2.5 `chunk_count`.
    pub chunk_count: u16,
    /// §2.6 `primitive_count`.
    pub primitive_count: u64,
    /// §2.7 `table_crc`.
    pub table_crc: u32,
}

impl Header {
    /// Encodes the header, computing `header_crc` (reserved written as 0).
    pub fn encode(&self) -> [u8; HEADER_SIZE] {
        let mut b = [0u8; HEADER_SIZE];
        b[..8].copy_from_slice(&MAGIC);
        b[OFF_MAJOR..OFF_MAJOR + 2].copy_from_slice(&self.major.to_le_bytes());
        b[OFF_MINOR..OFF_MINOR + 2].copy_from_slice(&self.minor.to_le_bytes());
        b[OFF_FLAGS..OFF_FLAGS + 4].copy_from_slice(&self.flags.to_le_bytes());
        b[OFF_RECORD_SIZE..OFF_RECORD_SIZE + 2].copy_from_slice(&self.record_size.to_le_bytes());
        b[OFF_CHUNK_COUNT..OFF_CHUNK_COUNT + 2].copy_from_slice(&self.chunk_count.to_le_bytes());
        b[OFF_PRIMITIVE_COUNT..OFF_PRIMITIVE_COUNT + 8].copy_from_slice(&self.primitive_count.to_le_bytes());
        b[OFF_TABLE_CRC..OFF_TABLE_CRC + 4].copy_from_slice(&self.table_crc.to_le_bytes());
        let crc = crc32(&b[..OFF_HEADER_CRC]);
        b[OFF_HEADER_CRC..].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// Parses and checks the header in the order of spec §8: magic (§8.1),
    /// version (§8.4, read before anything else so that a later major may lay
    /// out the rest differently), length (§8.2), header CRC (§8.3), reserved
    /// fields (§8.5), limits (§8.6). Every failure is fatal.
    pub fn parse(bytes: &[u8], limits: &Limits) -> Result<Header> {
        let magic_len = bytes.len().min(MAGIC.len());
        if bytes[..magic_len] != MAGIC[..magic_len] {
            return Err(Error::format(
                Position::byte(0),
                Some("§8.1"),
                "not a .prim file: the first 8 bytes are not the magic 89 50 52 49 4D 0D 0A 1A",
            ));
        }
        if bytes.len() < OFF_FLAGS {
            return Err(truncated(0, HEADER_SIZE as u64, bytes.len(), "header"));
        }
        let major = le_u16(bytes, OFF_MAJOR);
        let minor = le_u16(bytes, OFF_MINOR);
        check_version(major, minor, Position::byte(OFF_MAJOR as u64))?;
        if bytes.len() < HEADER_SIZE {
            return Err(truncated(0, HEADER_SIZE as u64, bytes.len(), "header"));
        }
        let stored = le_u32(bytes, OFF_HEADER_CRC);
        let actual = crc32(&bytes[..OFF_HEADER_CRC]);
        if stored != actual {
            return Err(Error::format(
                Position::byte(OFF_HEADER_CRC as u64),
                Some("§8.3"),
                format!("header_crc is 0x{stored:08x} but CRC-32 of bytes 0..36 is 0x{actual:08x}"),
            ));
        }
        let h = Header {
            major,
            minor,
            flags: le_u32(bytes, OFF_FLAGS),
            record_size: le_u16(bytes, OFF_RECORD_SIZE),
            chunk_count: le_u16(bytes, OFF_CHUNK_COUNT),
            primitive_count: le_u64(bytes, OFF_PRIMITIVE_COUNT),
            table_crc: le_u32(bytes, OFF_TABLE_CRC),
        };
        if h.flags != 0 {
            return Err(Error::format(
                Position::byte(OFF_FLAGS as u64),
                Some("§8.5"),
                format!(
                    "flags is 0x{:08x}; no flag is defined in v1.0, so it must be 0",
                    h.flags
                ),
            ));
        }
        let reserved = le_u32(bytes, OFF_RESERVED);
        if reserved != 0 {
            return Err(Error::format(
                Position::byte(OFF_RESERVED as u64),
                Some("§8.5"),
                format!("reserved header field is 0x{reserved:08x}, must be 0"),
            ));
        }
        if h.record_size < RECORD_SIZE {
            return Err(Error::format(
                Position::byte(OFF_RECORD_SIZE as u64),
                Some("§8.5"),
                format!(
                    "record_size {} is smaller than the {RECORD_SIZE} bytes of a v1.0 record",
                    h.record_size
                ),
            ));
        }
        if h.record_size > MAX_RECORD_SIZE {
            return Err(Error::format(
                Position::byte(OFF_RECORD_SIZE as u64),
                Some("§8.6"),
                format!(
                    "record_size {} exceeds the spec limit {MAX_RECORD_SIZE} (§10)",
                    h.record_size
                ),
            ));
        }
        if h.chunk_count == 0 || h.chunk_count > MAX_CHUNKS {
            return Err(Error::format(
                Position::byte(OFF_CHUNK_COUNT as u64),
                Some("§8.6"),
                format!("chunk_count {} is not within 1..={MAX_CHUNKS} (§10)", h.chunk_count),
            ));
        }
        Limits::check(
            Position::byte(OFF_PRIMITIVE_COUNT as u64),
            "primitive_count (spec §8.6)",
            h.primitive_count,
            limits.max_primitives,
        )?;
        // The decoded records need count × 45 bytes of memory, the stored ones count × record_size.
        limits.check_alloc(
            Position::byte(OFF_PRIMITIVE_COUNT as u64),
            "bytes of primitive records (spec §8.6)",
            h.primitive_count,
            u64::from(h.record_size),
        )?;
        Ok(h)
    }
}

/// §8.4 / §9: accepts the same major with a minor no newer than this reader's.
/// The one place the versioning rule is enforced (binary and JSON).
pub fn check_version(major: u16, minor: u16, position: Position) -> Result<()> {
    if major != VERSION_MAJOR || minor > VERSION_MINOR {
        return Err(Error::unsupported(
            position,
            format!(
                "version {major}.{minor}; this reader supports {VERSION_MAJOR}.0 to {VERSION_MAJOR}.{VERSION_MINOR} (spec §8.4)"
            ),
        ));
    }
    Ok(())
}

/// §9.1: the lowest minor version that can express `model`: 1 when a
/// primitive is subtracted (the `SUBT` chunk, §7.5) or the records are
/// quantized (the `RECQ` chunk, §7.6), else 0.
pub fn minor_for(model: &crate::model::Model) -> u16 {
    let mut minor = 0;
    if model.has_negatives() {
        minor = minor.max(MINOR_SUBTRACTION);
    }
    if model.storage() == crate::model::RecordStorage::Quantized {
        minor = minor.max(QUANTIZED_MINOR);
    }
    minor
}

/// A §8.2 error: a structure at `start` needs `need` bytes but the file has `have`.
pub(crate) fn truncated(start: u64, need: u64, have: usize, what: &str) -> Error {
    Error::format(
        Position::byte(start),
        Some("§8.2"),
        format!(
            "file truncated: the {what} at byte {start} needs the file to be at least {need} bytes long, it has {have}"
        ),
    )
}
