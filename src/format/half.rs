//! spec §7.4: the `RECH` chunk, the half-precision archival profile.
//!
//! Each record is 23 bytes: the type code (u8), then the eleven values of
//! §4.1 in the same order as IEEE 754 binary16, little endian:
//!
//! ```text
//! offset size field
//!      0    1 type        u8
//!      1    6 a, b, c     f16 ×3
//!      7    4 ε1, ε2      f16 ×2
//!     11    6 tx, ty, tz  f16 ×3
//!     17    6 rx, ry, rz  f16 ×3
//! ```
//!
//! Every binary16 value converts exactly to f32, so a model read from a
//! `RECH` file writes back to the same bytes. Writing rounds each f32 to the
//! nearest binary16 (ties to even); a value that then breaks a rule of §8
//! (a size that underflows to 0, an exponent rounded across a class
//! boundary, a translation above 65504) makes the write fail.

use super::record;
use crate::error::{Error, Result};
use crate::model::{Field, Primitive, RawPrimitive};
use half::f16;

/// §7.4: size of one half-precision record in bytes.
pub const HALF_RECORD_LEN: usize = 23;

/// Byte offset of a field inside a half-precision record (§7.4).
pub fn field_offset(field: Field) -> u64 {
    match field {
        Field::Type => 0,
        // Each f32 field at 1 + 4k becomes an f16 field at 1 + 2k.
        f => 1 + (f.offset() - 1) / 2,
    }
}

/// Decodes one 23-byte record.
pub fn decode(b: &[u8; HALF_RECORD_LEN]) -> RawPrimitive {
    record::from_values(b[0], |i| f16::from_le_bytes([b[1 + 2 * i], b[2 + 2 * i]]).to_f32())
}

/// The primitive with every value rounded to the nearest binary16, or a
/// [`crate::ErrorKind::Parameter`] error when the rounded record breaks a
/// rule of §8.10–§8.14.
pub fn quantize(index: usize, p: &Primitive) -> Result<RawPrimitive> {
    let r = p.raw();
    let v: Vec<f32> = record::values(&r).collect();
    let raw = record::from_values(r.type_code, |i| f16::from_f32(v[i]).to_f32());
    if let Some(f) = raw.findings().first() {
        return Err(Error::parameter(
            "storage",
            format!(
                "primitive {index} cannot be stored in half precision (spec §7.4): after rounding, {} (spec {})",
                f.message, f.section
            ),
        ));
    }
    Ok(raw)
}

/// Appends the 23 bytes of a record whose values are already binary16-exact.
pub fn encode(p: &RawPrimitive, out: &mut Vec<u8>) {
    out.push(p.type_code);
    for v in record::values(p) {
        out.extend_from_slice(&f16::from_f32(v).to_le_bytes());
    }
}
