//! Marching-Primitives / EMS result rows: K×11 `[ε1, ε2, a, b, c, rz, ry, rx,
//! tx, ty, tz]` with R = Rz(rz)·Ry(ry)·Rx(rx) (MATLAB `eul2rotm` ZYX order), as
//! CSV text or a `.npy` array, read into type-0 primitives and written back.
//!
//! The rotation convention is the same as ours (spec §6); only the order of the
//! three angles differs: MP stores (rz, ry, rx), a [`Primitive`] (rx, ry, rz).
//!
//! Leniency beyond the plain K×11 layout:
//! - CSV: a first line that does not parse as numbers is a header and skipped
//!   (`np.savetxt(..., header='eps1,eps2,...')`); blank lines and lines starting
//!   with `#` are skipped; commas, semicolons, tabs or spaces separate values.
//! - `.npy`: little-endian `f4` or `f8`, C or Fortran order, shape `(K, 11)` or `(11,)`.
//! - ε outside the spec bound [0.001, 8] (MP may write exactly 0) is clamped,
//!   with a warning naming the row.

use crate::error::{Error, Position, Result};
use crate::limits::Limits;
use crate::model::{PrimType, Primitive, EPS_MAX, EPS_MIN};
use std::path::Path;

/// Values per row.
pub const MP_ROW_LEN: usize = 11;

/// Primitives read from MP rows, with what had to be adjusted.
#[derive(Debug, Clone, PartialEq)]
pub struct MpRows {
    /// One type-0 primitive per row, in row order.
    pub primitives: Vec<Primitive>,
    /// Adjustments made (clamped exponents), one line each.
    pub warnings: Vec<String>,
}

/// The on-disk form of MP rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum MpRowFormat {
    /// Comma-separated text, one row per line, no header.
    Csv,
    /// A float64 `.npy` array of shape (K, 11), C order.
    Npy,
}

impl MpRowFormat {
    /// `.npy` → [`MpRowFormat::Npy`], anything else CSV.
    pub fn from_path(path: &Path) -> MpRowFormat {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("npy") => MpRowFormat::Npy,
            _ => MpRowFormat::Csv,
        }
    }
}

/// One MP row for a primitive: `[ε1, ε2, a, b, c, rz, ry, rx, tx, ty, tz]`.
pub fn mp_row(p: &Primitive) -> [f64; MP_ROW_LEN] {
    let s = p.size();
    let e = p.eps();
    let r = p.rotation();
    let t = p.translation();
    [
        e[0] as f64,
        e[1] as f64,
        s[0] as f64,
        s[1] as f64,
        s[2] as f64,
        r[2] as f64,
        r[1] as f64,
        r[0] as f64,
        t[0] as f64,
        t[1] as f64,
        t[2] as f64,
    ]
}

/// The type-0 primitive of one MP row; ε outside [0.001, 8] is clamped and a
/// warning pushed. `record` is the row index used in errors and warnings.
pub fn primitive_from_mp_row(row: &[f64; MP_ROW_LEN], record: u64, warnings: &mut Vec<String>) -> Result<Primitive> {
    let pos = || Position::record(record, None);
    if let Some(i) = row.iter().position(|v| !v.is_finite()) {
        return Err(Error::format(
            pos(),
            None,
            format!("value {} of the row is not finite", i + 1),
        ));
    }
    let mut eps = [row[0] as f32, row[1] as f32];
    for (i, e) in eps.iter_mut().enumerate() {
        let c = e.clamp(EPS_MIN, EPS_MAX);
        if c != *e {
            warnings.push(format!(
                "row {record}: ε{} = {} clamped to {c} (spec §8.12)",
                i + 1,
                row[i]
            ));
            *e = c;
        }
    }
    let size = [row[2] as f32, row[3] as f32, row[4] as f32];
    if size.iter().any(|s| *s <= 0.0) {
        return Err(Error::format(
            pos(),
            Some("§8.11"),
            format!("semi-axes {size:?} must be positive"),
        ));
    }
    let rotation = [row[7] as f32, row[6] as f32, row[5] as f32];
    let translation = [row[8] as f32, row[9] as f32, row[10] as f32];
    Primitive::new(PrimType::Superquadric, size, eps, translation, rotation)
        .map_err(|e| Error::format(pos(), None, format!("row does not make a valid primitive: {e}")))
}

fn rows_to_primitives(rows: &[[f64; MP_ROW_LEN]]) -> Result<MpRows> {
    let mut warnings = Vec::new();
    let primitives = rows
        .iter()
        .enumerate()
        .map(|(i, r)| primitive_from_mp_row(r, i as u64, &mut warnings))
        .collect::<Result<Vec<_>>>()?;
    Ok(MpRows { primitives, warnings })
}

/// Parses CSV rows (see the module docs for what is accepted).
pub fn parse_mp_csv(text: &str, limits: &Limits) -> Result<MpRows> {
    let mut primitives = Vec::new();
    let mut warnings = Vec::new();
    let mut first = true;
    for (i, line) in text.lines().enumerate() {
        let line_no = i as u64 + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = t
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        let parsed: std::result::Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let values = match parsed {
            Ok(v) => v,
            Err(_) if first => {
                first = false;
                continue;
            }
            Err(e) => {
                return Err(Error::format(
                    Position::line(line_no),
                    None,
                    format!("not a number: {e}"),
                ))
            }
        };
        first = false;
        if values.len() != MP_ROW_LEN {
            return Err(Error::format(
                Position::line(line_no),
                None,
                format!("{} values on the line, expected {MP_ROW_LEN}", values.len()),
            ));
        }
        let record = primitives.len() as u64;
        Limits::check(Position::line(line_no), "primitives", record + 1, limits.max_primitives)?;
        let mut row = [0.0; MP_ROW_LEN];
        row.copy_from_slice(&values);
        // Rows skip headers, blanks and comments, so report the line as well.
        let p = primitive_from_mp_row(&row, record, &mut warnings).map_err(|e| {
            let mut at = Position::record(record, None);
            at.line = Some(line_no);
            Error::format(at, e.section(), e.to_string())
        })?;
        primitives.push(p);
    }
    Ok(MpRows { primitives, warnings })
}

/// Parses a `.npy` array of MP rows.
pub fn parse_mp_npy(bytes: &[u8], limits: &Limits) -> Result<MpRows> {
    let bad = |at: usize, msg: String| Error::format(Position::byte(at as u64), Some("npy"), msg);
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad(0, "not a .npy file (magic \\x93NUMPY missing)".into()));
    }
    let major = bytes[6];
    let (hlen, hstart): (usize, usize) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(bad(8, "truncated header length".into()));
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(bad(6, format!("unsupported .npy version {v}"))),
    };
    let hend = hstart.checked_add(hlen).filter(|e| *e <= bytes.len());
    let Some(hend) = hend else {
        return Err(bad(8, format!("header of {hlen} bytes runs past the end of the file")));
    };
    let header = std::str::from_utf8(&bytes[hstart..hend]).map_err(|_| bad(hstart, "header is not text".into()))?;
    let field = |key: &str| -> Option<String> {
        let at = header.find(&format!("'{key}'"))?;
        let rest = &header[at + key.len() + 2..];
        let colon = rest.find(':')?;
        Some(rest[colon + 1..].trim_start().to_string())
    };
    let descr = field("descr").ok_or_else(|| bad(hstart, "header has no 'descr'".into()))?;
    let width = if descr.starts_with("'<f8'") || descr.starts_with("'float64'") {
        8
    } else if descr.starts_with("'<f4'") {
        4
    } else {
        return Err(bad(hstart, format!("unsupported dtype {descr} (want '<f8' or '<f4')")));
    };
    let fortran = field("fortran_order").is_some_and(|v| v.starts_with("True"));
    let shape_text = field("shape").ok_or_else(|| bad(hstart, "header has no 'shape'".into()))?;
    let inner = shape_text
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad(hstart, format!("malformed shape {shape_text}")))?;
    let dims: Vec<u64> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<u64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad(hstart, format!("malformed shape {shape_text}")))?;
    let k = match dims.as_slice() {
        [11] => 1,
        [k, 11] => *k,
        [0] | [0, _] => 0,
        _ => return Err(bad(hstart, format!("shape {dims:?}, expected (K, 11)"))),
    };
    Limits::check(Position::byte(hstart as u64), "primitives", k, limits.max_primitives)?;
    limits.check_alloc(Position::byte(hstart as u64), "MP rows", k, (MP_ROW_LEN * 8) as u64)?;
    let need = (k as usize)
        .checked_mul(MP_ROW_LEN * width)
        .and_then(|n| n.checked_add(hend))
        .ok_or_else(|| bad(hstart, "array size overflows".into()))?;
    if bytes.len() < need {
        return Err(bad(
            bytes.len(),
            format!("data ends after {} bytes, {} needed", bytes.len() - hend, need - hend),
        ));
    }
    let k = k as usize;
    let value = |flat: usize| -> f64 {
        let at = hend + flat * width;
        if width == 8 {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            f64::from_le_bytes(b)
        } else {
            let mut b = [0u8; 4];
            b.copy_from_slice(&bytes[at..at + 4]);
            f32::from_le_bytes(b) as f64
        }
    };
    let rows: Vec<[f64; MP_ROW_LEN]> = (0..k)
        .map(|r| std::array::from_fn(|c| value(if fortran { c * k + r } else { r * MP_ROW_LEN + c })))
        .collect();
    rows_to_primitives(&rows)
}

/// Reads MP rows from a `.csv` or `.npy` file (by extension).
pub fn read_mp_rows(path: &Path, limits: &Limits) -> Result<MpRows> {
    let bytes = crate::io::read::read_file_limited(path, limits)?;
    let out = match MpRowFormat::from_path(path) {
        MpRowFormat::Npy => parse_mp_npy(&bytes, limits),
        MpRowFormat::Csv => {
            let text = std::str::from_utf8(&bytes)
                .map_err(|e| Error::format(Position::byte(e.valid_up_to() as u64), None, "CSV is not UTF-8"))?;
            parse_mp_csv(text, limits)
        }
    };
    out.map_err(|e| e.with_path(path))
}

/// The CSV text of MP rows for `primitives`, one row per line, shortest
/// round-trip formatting.
pub fn mp_csv(primitives: &[Primitive]) -> String {
    let mut out = String::new();
    for p in primitives {
        let row = mp_row(p);
        let cells: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// The `.npy` bytes (float64, C order, shape (K, 11)) of MP rows for `primitives`.
pub fn mp_npy(primitives: &[Primitive]) -> Vec<u8> {
    let mut header = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {MP_ROW_LEN}), }}",
        primitives.len()
    );
    // Pad so that magic + version + length + header is a multiple of 64, ending in '\n'.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::new();
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for p in primitives {
        for v in mp_row(p) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Writes MP rows for `primitives` (atomically) as CSV or `.npy`.
pub fn write_mp_rows(path: &Path, primitives: &[Primitive], format: MpRowFormat) -> Result<()> {
    let bytes = match format {
        MpRowFormat::Csv => mp_csv(primitives).into_bytes(),
        MpRowFormat::Npy => mp_npy(primitives),
    };
    crate::io::atomic_write(path, |w| w.write_all(&bytes).map_err(Error::from))
}
