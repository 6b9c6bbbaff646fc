//! spec §7.5: the `SUBT` chunk, which primitives are subtracted (version 1.1).
//!
//! ```text
//! primitive_count × u8 role     0 = positive (added), 1 = negative (subtracted)
//! ```
//!
//! The chunk is *required*, so a v1.0 reader refuses the file (§3.1, §8.9)
//! instead of drawing the negatives as solids; a file that has it declares
//! version 1.1 or later (§8.20).

use super::chunk::ChunkEntry;
use super::header::{Header, MINOR_SUBTRACTION, OFF_MINOR};
use crate::error::{Position, Report};

/// §7.5: the role byte of a positive primitive.
pub const ROLE_POSITIVE: u8 = 0;
/// §7.5: the role byte of a negative (subtracted) primitive.
pub const ROLE_NEGATIVE: u8 = 1;

/// Encodes the chunk's data: one role byte per primitive.
pub fn encode(negative: impl Iterator<Item = bool>) -> Vec<u8> {
    negative
        .map(|n| if n { ROLE_NEGATIVE } else { ROLE_POSITIVE })
        .collect()
}

/// Decodes the chunk's `data` (entry `e`), pushing a finding for every broken
/// rule in the order of spec §8: the version (§8.20), the size (§8.19), then
/// each role byte (§8.19). Returns one flag per primitive (`true` =
/// negative), or `None` when the chunk is broken.
pub fn decode(data: &[u8], e: &ChunkEntry, header: &Header, report: &mut Report) -> Option<Vec<bool>> {
    let before = report.findings.len();
    if header.minor < MINOR_SUBTRACTION {
        report.push(
            Position::byte(OFF_MINOR as u64),
            "§8.20",
            format!(
                "the file has a SUBT chunk but declares version {}.{}; subtraction needs 1.{MINOR_SUBTRACTION}",
                header.major, header.minor
            ),
        );
    }
    if e.length != header.primitive_count {
        report.push(
            Position::byte(e.entry_offset + 16),
            "§8.19",
            format!(
                "SUBT chunk has {} bytes, but the file has {} primitives (one role byte each)",
                e.length, header.primitive_count
            ),
        );
        return None;
    }
    for (i, &b) in data.iter().enumerate() {
        if b > ROLE_NEGATIVE {
            report.push(
                Position::record(i as u64, Some(e.offset + i as u64)),
                "§8.19",
                format!("role byte of primitive {i} is {b}; it must be 0 (positive) or 1 (negative)"),
            );
        }
    }
    (report.findings.len() == before).then(|| data.iter().map(|&b| b == ROLE_NEGATIVE).collect())
}
