//! spec §7.3: the `NAME` chunk, one name per primitive.
//!
//! ```text
//! u32 name_count            (= primitive_count)
//! name_count × { u16 len; len bytes UTF-8 name }   (len 0 = no name)
//! ```

use super::Cursor;
use crate::error::{Position, Report};
use crate::model::name_problem;

/// Encodes the names chunk's data; `None` is stored as an empty name.
pub fn encode<'a>(names: impl ExactSizeIterator<Item = Option<&'a str>>) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&(names.len() as u32).to_le_bytes());
    for n in names {
        let n = n.unwrap_or("");
        out.extend_from_slice(&(n.len() as u16).to_le_bytes());
        out.extend_from_slice(n.as_bytes());
    }
    out
}

/// Decodes the chunk's `data` (at file offset `base`) for `primitive_count`
/// primitives, pushing a finding for every broken rule (§8.17). Returns one
/// entry per primitive (`None` = unnamed or broken), or `None` when the chunk
/// is structurally broken.
pub fn decode(data: &[u8], base: u64, primitive_count: u64, report: &mut Report) -> Option<Vec<Option<String>>> {
    let fail = |report: &mut Report, at: u64, msg: String| report.push(Position::byte(at), "§8.17", msg);
    let mut c = Cursor::new(data, base);
    let Some(count) = c.u32() else {
        fail(report, base, "names chunk is shorter than its 4-byte name_count".into());
        return None;
    };
    if u64::from(count) != primitive_count {
        fail(
            report,
            base,
            format!("name_count is {count} but the file has {primitive_count} primitives"),
        );
        return None;
    }
    let mut names = Vec::new();
    for i in 0..count {
        let at = c.position();
        let Some(bytes) = c.u16().and_then(|n| c.take(n as usize)) else {
            fail(report, at, format!("name {i} runs past the end of the chunk"));
            return None;
        };
        let name = match std::str::from_utf8(bytes) {
            Ok(s) => s,
            Err(_) => {
                fail(report, at, format!("name {i} is not valid UTF-8"));
                names.push(None);
                continue;
            }
        };
        if let Some(msg) = name_problem(name) {
            fail(report, at, format!("name {i}: {msg}"));
            names.push(None);
            continue;
        }
        names.push((!name.is_empty()).then(|| name.to_string()));
    }
    if c.remaining() != 0 {
        fail(
            report,
            c.position(),
            format!("{} bytes follow the last name inside the chunk", c.remaining()),
        );
    }
    Some(names)
}
