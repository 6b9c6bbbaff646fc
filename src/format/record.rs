//! spec §4: the 45-byte primitive record.
//!
//! ```text
//! offset size field
//!      0    1 type        u8, type code (§4.2)
//!      1   12 a, b, c     f32 ×3, semi-axes (§4.3)
//!     13    8 ε1, ε2      f32 ×2, shape exponents (§4.4)
//!     21   12 tx, ty, tz  f32 ×3, translation (§4.5)
//!     33   12 rx, ry, rz  f32 ×3, Euler angles in radians (§4.6, §6)
//! ```
//!
//! Records are stored back to back with stride `record_size` (§2.4); a v1.0
//! reader decodes the first 45 bytes of each and skips the rest (§9).

use super::header::RECORD_SIZE;
use crate::model::RawPrimitive;

/// §4.1: size of a v1.0 record (same as [`RECORD_SIZE`]), as `usize`.
pub const RECORD_LEN: usize = RECORD_SIZE as usize;

fn f32_at(b: &[u8], at: usize) -> f32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[at..at + 4]);
    f32::from_le_bytes(a)
}

/// A record from its type code and its eleven values `f(0)..f(10)` in
/// record order (a, b, c, ε1, ε2, tx, ty, tz, rx, ry, rz; §4.1, §7.4).
pub fn from_values(type_code: u8, f: impl Fn(usize) -> f32) -> RawPrimitive {
    RawPrimitive {
        type_code,
        size: [f(0), f(1), f(2)],
        eps: [f(3), f(4)],
        translation: [f(5), f(6), f(7)],
        rotation: [f(8), f(9), f(10)],
    }
}

/// The eleven values of a record in record order (§4.1).
pub fn values(p: &RawPrimitive) -> impl Iterator<Item = f32> + '_ {
    p.size
        .iter()
        .chain(&p.eps)
        .chain(&p.translation)
        .chain(&p.rotation)
        .copied()
}

/// Decodes the v1.0 fields of one record from its first 45 bytes.
pub fn decode(b: &[u8; RECORD_LEN]) -> RawPrimitive {
    from_values(b[0], |i| f32_at(b, 1 + 4 * i))
}

/// Appends the 45 bytes of a v1.0 record.
pub fn encode(p: &RawPrimitive, out: &mut Vec<u8>) {
    out.push(p.type_code);
    for v in values(p) {
        out.extend_from_slice(&v.to_le_bytes());
    }
}
