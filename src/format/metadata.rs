//! spec §7.2: the `META` chunk, metadata key/values.
//!
//! ```text
//! u32 entry_count
//! entry_count × { u16 key_len; key_len bytes key; u32 value_len; value_len bytes value }
//! ```
//!
//! Keys are ASCII `[A-Za-z0-9._-]`, 1–255 bytes, in strictly ascending
//! byte order (so unique); values are UTF-8, at most 65,535 bytes (§8.16).
//! Well-known keys are listed in §7.2.1 and checked by §8.18.

use super::Cursor;
use crate::error::{Position, Report};
use crate::model::{metadata_entry_problem, MAX_METADATA_ENTRIES};
use std::collections::BTreeMap;

/// Encodes the metadata chunk's data (keys already in canonical order).
pub fn encode(map: &BTreeMap<String, String>) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&(map.len() as u32).to_le_bytes());
    for (k, v) in map {
        out.extend_from_slice(&(k.len() as u16).to_le_bytes());
        out.extend_from_slice(k.as_bytes());
        out.extend_from_slice(&(v.len() as u32).to_le_bytes());
        out.extend_from_slice(v.as_bytes());
    }
    out
}

/// Decodes the chunk's `data`, which starts at file offset `base`, pushing a
/// finding for every broken rule (§8.16, §8.18). Returns the entries that
/// passed; a structural problem ends the decoding of the chunk.
pub fn decode(data: &[u8], base: u64, report: &mut Report) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    let mut c = Cursor::new(data, base);
    let fail = |report: &mut Report, at: u64, msg: String| report.push(Position::byte(at), "§8.16", msg);
    let Some(count) = c.u32() else {
        fail(
            report,
            base,
            "metadata chunk is shorter than its 4-byte entry_count".into(),
        );
        return map;
    };
    if count as usize > MAX_METADATA_ENTRIES {
        fail(
            report,
            base,
            format!("entry_count {count} exceeds the limit of {MAX_METADATA_ENTRIES} entries (§10)"),
        );
        return map;
    }
    let mut previous: Option<String> = None;
    for i in 0..count {
        let entry_at = c.position();
        let Some(key) = c.u16().and_then(|n| c.take(n as usize)) else {
            fail(
                report,
                entry_at,
                format!("metadata entry {i}: key runs past the end of the chunk"),
            );
            return map;
        };
        let value_at = c.position();
        let Some(value) = c.u32().and_then(|n| c.take(n as usize)) else {
            fail(
                report,
                value_at,
                format!("metadata entry {i}: value runs past the end of the chunk"),
            );
            return map;
        };
        let Ok(key) = std::str::from_utf8(key) else {
            fail(report, entry_at, format!("metadata entry {i}: key is not ASCII"));
            continue;
        };
        let Ok(value) = std::str::from_utf8(value) else {
            fail(
                report,
                value_at,
                format!("metadata entry {i} ({key:?}): value is not valid UTF-8"),
            );
            continue;
        };
        if let Some(prev) = &previous {
            if key.as_bytes() <= prev.as_bytes() {
                fail(
                    report,
                    entry_at,
                    format!("metadata key {key:?} does not come after {prev:?}: keys must be unique and ascending"),
                );
                continue;
            }
        }
        previous = Some(key.to_string());
        if let Some((section, msg)) = metadata_entry_problem(key, value) {
            let at = if section == "§8.16" { entry_at } else { value_at };
            report.push(Position::byte(at), section, msg);
            continue;
        }
        map.insert(key.to_string(), value.to_string());
    }
    if c.remaining() != 0 {
        fail(
            report,
            c.position(),
            format!(
                "{} bytes follow the last metadata entry inside the chunk",
                c.remaining()
            ),
        );
    }
    map
}
