//! spec §7.6: the `RECQ` chunk, the quantized archival profile.
//!
//! The chunk's data is a 28-byte header followed by the payload:
//!
//! ```text
//! offset size field
//!      0    1 coding         u8: 0 stored, 1 zlib (RFC 1950) stream
//!      1    1 size_bits      u8, 1–24 (s)
//!      2    1 eps_bits       u8, 1–24 (e)
//!      3    1 position_bits  u8, 1–24 (p)
//!      4    1 angle_bits     u8, 1–24 (r)
//!      5    3 reserved       0
//!      8    4 size_max       f32, finite, > 0 (S)
//!     12   12 origin         f32 ×3, finite
//!     24    4 span           f32, finite, ≥ 0 (R)
//!     28    … payload        the packed codes, or a zlib stream of them
//! ```
//!
//! The packed codes are twelve columns of `primitive_count` unsigned codes,
//! column after column — type (4 bits), a, b, c (s bits), ε1, ε2 (e bits),
//! tx, ty, tz (p bits), rx, ry, rz (r bits) — written least significant bit
//! first into a bit stream whose bit k is bit k mod 8 of byte k / 8, padded
//! with 0 bits to a whole byte. Columns put alike values together, which is
//! what deflate finds.
//!
//! Decoding (f64 arithmetic, left to right, then rounded to the nearest f32):
//! size = q·S/(2^s − 1); ε = 0.001 + q·7.999/(2^e − 1);
//! t_i = origin_i + q·R/(2^p − 1); angle = −π + q·2π/2^r.
//!
//! The writer (spec §7.6.3) takes S = the largest semi-axis, origin = the
//! per-axis minimum of the centres and R = the smallest f32 whose top position
//! code decodes to at least the largest centre on every axis (a grid the
//! decoded values give again), rounds each value to the nearest code (sizes
//! to at least code 1; exponents to the nearest code inside the type's class;
//! angles after wrapping into [−π, π)), and rounds the decoded values again
//! until the codes stand, so that a file it wrote reads and writes back to
//! the same bytes (spec §9.3).

use super::compressed;
use crate::error::{Error, Result};
use crate::model::{ExponentClass, Primitive, RawPrimitive};

/// §7.6: bytes of the chunk header before the payload.
pub const HEADER_LEN: usize = 28;
/// §7.6: bits of the type code.
pub const TYPE_BITS: u32 = 4;
/// §7.6: the widest code of any field.
pub const MAX_BITS: u8 = 24;
/// §7.6: the lowest exponent, the start of the exponent codes.
pub const EPS_LO: f64 = 0.001;
/// §7.6: the span of the exponent codes (8 − 0.001).
pub const EPS_SPAN: f64 = 7.999;

/// §7.6: the code widths of a `RECQ` chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bits {
    /// `size_bits`.
    pub size: u8,
    /// `eps_bits`.
    pub eps: u8,
    /// `position_bits`.
    pub position: u8,
    /// `angle_bits`.
    pub angle: u8,
}

impl Bits {
    /// The reference writer's widths: 12-bit sizes, positions and angles,
    /// 8-bit exponents (16 bytes a primitive before deflate). The errors they
    /// allow are far below a fit's: a position within R/8190 (R the spread
    /// of the centres), an angle within π/4096.
    pub const DEFAULT: Bits = Bits {
        size: 12,
        eps: 8,
        position: 12,
        angle: 12,
    };

    fn column_bits(&self) -> [u32; 12] {
        let (s, e, p, r) = (
            u32::from(self.size),
            u32::from(self.eps),
            u32::from(self.position),
            u32::from(self.angle),
        );
        [TYPE_BITS, s, s, s, e, e, p, p, p, r, r, r]
    }

    /// Bits of one primitive's codes.
    pub fn per_primitive(&self) -> u64 {
        self.column_bits().iter().map(|&b| u64::from(b)).sum()
    }
}

/// §7.6: the decoded chunk header.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// The code widths.
    pub bits: Bits,
    /// `size_max` (S).
    pub size_max: f32,
    /// `origin`.
    pub origin: [f32; 3],
    /// `span` (R).
    pub span: f32,
}

fn top(bits: u8) -> f64 {
    ((1u64 << bits) - 1) as f64
}

impl Grid {
    fn size(&self, q: u32) -> f32 {
        (f64::from(q) * f64::from(self.size_max) / top(self.bits.size)) as f32
    }
    fn eps(&self, q: u32) -> f32 {
        (EPS_LO + f64::from(q) * EPS_SPAN / top(self.bits.eps)) as f32
    }
    fn position(&self, axis: usize, q: u32) -> f32 {
        (f64::from(self.origin[axis]) + f64::from(q) * f64::from(self.span) / top(self.bits.position)) as f32
    }
    fn angle(&self, q: u32) -> f32 {
        let pi = std::f64::consts::PI;
        (-pi + f64::from(q) * (2.0 * pi) / (1u64 << self.bits.angle) as f64) as f32
    }

    /// The record of one primitive's twelve codes (column order).
    fn record(&self, c: &[u32; 12]) -> RawPrimitive {
        RawPrimitive {
            // A 4-bit code fits a u8.
            type_code: c[0] as u8,
            size: [self.size(c[1]), self.size(c[2]), self.size(c[3])],
            eps: [self.eps(c[4]), self.eps(c[5])],
            translation: [self.position(0, c[6]), self.position(1, c[7]), self.position(2, c[8])],
            rotation: [self.angle(c[9]), self.angle(c[10]), self.angle(c[11])],
        }
    }

    fn encode_header(&self, coding: u8, out: &mut Vec<u8>) {
        out.extend_from_slice(&[
            coding,
            self.bits.size,
            self.bits.eps,
            self.bits.position,
            self.bits.angle,
            0,
            0,
            0,
        ]);
        out.extend_from_slice(&self.size_max.to_le_bytes());
        for o in self.origin {
            out.extend_from_slice(&o.to_le_bytes());
        }
        out.extend_from_slice(&self.span.to_le_bytes());
    }
}

/// A problem in a `RECQ` chunk: offset inside the chunk's data, rule, message.
pub type Problem = (u64, &'static str, String);

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Reads the chunk header (rule §8.25).
pub fn parse_header(data: &[u8]) -> std::result::Result<(u8, Grid), Problem> {
    if data.len() < HEADER_LEN {
        return Err((
            0,
            "§8.25",
            format!(
                "RECQ chunk has {} bytes, less than its {HEADER_LEN}-byte header",
                data.len()
            ),
        ));
    }
    let coding = data[0];
    if coding > 1 {
        return Err((
            0,
            "§8.25",
            format!("coding is {coding}; 0 (stored) and 1 (zlib) are defined"),
        ));
    }
    for (i, name) in ["size_bits", "eps_bits", "position_bits", "angle_bits"]
        .iter()
        .enumerate()
    {
        let b = data[1 + i];
        if !(1..=MAX_BITS).contains(&b) {
            return Err(((1 + i) as u64, "§8.25", format!("{name} is {b}, not 1–{MAX_BITS}")));
        }
    }
    if let Some(i) = (5..8).find(|&i| data[i] != 0) {
        return Err((i as u64, "§8.25", format!("reserved byte {i} is {}, not 0", data[i])));
    }
    let grid = Grid {
        bits: Bits {
            size: data[1],
            eps: data[2],
            position: data[3],
            angle: data[4],
        },
        size_max: f32_at(data, 8),
        origin: [f32_at(data, 12), f32_at(data, 16), f32_at(data, 20)],
        span: f32_at(data, 24),
    };
    if !(grid.size_max.is_finite() && grid.size_max > 0.0) {
        return Err((
            8,
            "§8.25",
            format!("size_max is {}, not a finite number > 0", grid.size_max),
        ));
    }
    if let Some(i) = (0..3).find(|&i| !grid.origin[i].is_finite()) {
        return Err((
            12 + 4 * i as u64,
            "§8.25",
            format!("origin[{i}] is {}, not finite", grid.origin[i]),
        ));
    }
    if !(grid.span.is_finite() && grid.span >= 0.0) {
        return Err((24, "§8.25", format!("span is {}, not a finite number ≥ 0", grid.span)));
    }
    Ok((coding, grid))
}

/// Bytes of the packed codes of `count` primitives.
pub fn packed_len(count: u64, bits: &Bits) -> u64 {
    count.saturating_mul(bits.per_primitive()).div_ceil(8)
}

/// Decodes a `RECQ` chunk's data into `count` records (rules §8.25, §8.26;
/// the records' own rules §8.10–§8.14 are the caller's). `count` has been
/// checked against the reader's limits, and the packed codes take fewer
/// bytes than the records they decode to.
pub fn decode(data: &[u8], count: u64) -> std::result::Result<Vec<RawPrimitive>, Problem> {
    let (coding, grid) = parse_header(data)?;
    let expected = packed_len(count, &grid.bits);
    let payload = &data[HEADER_LEN..];
    let inflated;
    let packed: &[u8] = if coding == 1 {
        inflated = compressed::decompress(payload, expected).map_err(|m| (HEADER_LEN as u64, "§8.26", m))?;
        &inflated
    } else {
        if payload.len() as u64 != expected {
            return Err((
                HEADER_LEN as u64,
                "§8.26",
                format!(
                    "the stored payload has {} bytes, but primitive_count × {} bits needs {expected}",
                    payload.len(),
                    grid.bits.per_primitive()
                ),
            ));
        }
        payload
    };
    let n = count as usize; // ≤ the reader's primitive limit
    let used = count * grid.bits.per_primitive();
    if !used.is_multiple_of(8) && packed.last().is_some_and(|b| b >> (used % 8) != 0) {
        return Err((
            HEADER_LEN as u64,
            "§8.26",
            "the padding bits after the last code are not 0".to_string(),
        ));
    }
    let mut reader = BitReader { bytes: packed, at: 0 };
    let mut codes = vec![[0u32; 12]; n];
    for (col, &bits) in grid.bits.column_bits().iter().enumerate() {
        for c in codes.iter_mut() {
            c[col] = reader.read(bits);
        }
    }
    Ok(codes.iter().map(|c| grid.record(c)).collect())
}

struct BitReader<'a> {
    bytes: &'a [u8],
    at: u64,
}

impl BitReader<'_> {
    /// The next `bits` bits, least significant first (the length was checked).
    fn read(&mut self, bits: u32) -> u32 {
        let mut v = 0u32;
        for k in 0..bits {
            let byte = self.bytes.get((self.at / 8) as usize).copied().unwrap_or(0);
            v |= u32::from((byte >> (self.at % 8)) & 1) << k;
            self.at += 1;
        }
        v
    }
}

struct BitWriter {
    bytes: Vec<u8>,
    at: u64,
}

impl BitWriter {
    fn write(&mut self, v: u32, bits: u32) {
        for k in 0..bits {
            if self.at.is_multiple_of(8) {
                self.bytes.push(0);
            }
            if (v >> k) & 1 == 1 {
                if let Some(last) = self.bytes.last_mut() {
                    *last |= 1 << (self.at % 8);
                }
            }
            self.at += 1;
        }
    }
}

/// The grid the writer derives from a model's values (spec §7.6.3).
///
/// S is the largest semi-axis and `origin` the per-axis minimum of the
/// centres; both decode to themselves (code M·S/M is S, code 0 is `origin`),
/// and no code decodes outside them. R is the smallest f32 whose top position
/// code decodes (§7.6.2, f32 rounding included) to at least the largest
/// centre coordinate on every axis, found by bisection on the bit patterns of
/// the non-negative f32s (their order is their bits' order). So R is a fixed
/// point by construction: the decoded centre on the binding axis is that top
/// value, no decoded centre lies above the top code's value, and any smaller R
/// still falls short of it. (R = the smallest f32 not below the extent, the
/// rule before, is not: when the top value `origin + R` rounds up to an f32,
/// the decoded extent exceeds R and R grows by an ulp every round.)
fn grid_for(records: &[RawPrimitive], bits: Bits) -> Result<Grid> {
    let mut size_max = 0f32;
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for r in records {
        for s in r.size {
            size_max = size_max.max(s);
        }
        for i in 0..3 {
            lo[i] = lo[i].min(r.translation[i]);
            hi[i] = hi[i].max(r.translation[i]);
        }
    }
    if records.is_empty() {
        return Ok(Grid {
            bits,
            size_max: 1.0,
            origin: [0.0; 3],
            span: 0.0,
        });
    }
    let mut grid = Grid {
        bits,
        size_max,
        origin: lo,
        span: 0.0,
    };
    let top_code = (1u32 << bits.position) - 1;
    let reaches = |g: &Grid| (0..3).all(|i| g.position(i, top_code) >= hi[i]);
    // An upper end that reaches: the smallest f32 not below the extent, an
    // ulp more at a time where the f64 difference itself was rounded down.
    let extent = (0..3).map(|i| f64::from(hi[i]) - f64::from(lo[i])).fold(0.0, f64::max);
    grid.span = extent as f32;
    if f64::from(grid.span) < extent {
        grid.span = f32::from_bits(grid.span.to_bits() + 1);
    }
    for _ in 0..4 {
        if !grid.span.is_finite() || reaches(&grid) {
            break;
        }
        grid.span = f32::from_bits(grid.span.to_bits() + 1);
    }
    if !grid.span.is_finite() || !reaches(&grid) {
        return Err(Error::parameter(
            "storage",
            format!(
                "the centres' extent {extent:e} has no f32 span (spec §7.6.3): the model cannot be stored quantized"
            ),
        ));
    }
    let (mut below, mut at) = (0u32, grid.span.to_bits());
    while below < at {
        let mid = below + (at - below) / 2;
        grid.span = f32::from_bits(mid);
        if reaches(&grid) {
            at = mid;
        } else {
            below = mid + 1;
        }
    }
    grid.span = f32::from_bits(at);
    Ok(grid)
}

fn nearest(x: f64, top: u32) -> u32 {
    // NaN cannot occur: records are validated, and the grid is finite.
    x.round().clamp(0.0, f64::from(top)) as u32
}

/// The twelve codes of a record on `grid`.
fn codes_for(r: &RawPrimitive, grid: &Grid) -> [u32; 12] {
    let b = grid.bits;
    let (ts, te, tp) = (top(b.size), top(b.eps), top(b.position));
    let mut c = [0u32; 12];
    c[0] = u32::from(r.type_code);
    for i in 0..3 {
        c[1 + i] = nearest(f64::from(r.size[i]) * ts / f64::from(grid.size_max), ts as u32).max(1);
    }
    let classes = crate::model::PrimType::from_code(r.type_code).and_then(|t| t.classes());
    for i in 0..2 {
        let mut q = nearest((f64::from(r.eps[i]) - EPS_LO) * te / EPS_SPAN, te as u32);
        // spec §7.6: the nearest code inside the type's class (ε1 is the z
        // combination's, ε2 the profile's, §4.2).
        if let Some((z, profile)) = classes {
            let want: ExponentClass = if i == 0 { z } else { profile };
            let up = f64::from(r.eps[i]) > f64::from(grid.eps(q));
            let mut steps = 0;
            while ExponentClass::of(grid.eps(q)) != want && steps < 4 {
                q = if up {
                    (q + 1).min(te as u32)
                } else {
                    q.saturating_sub(1)
                };
                steps += 1;
            }
        }
        c[4 + i] = q;
    }
    for i in 0..3 {
        let x = if grid.span > 0.0 {
            (f64::from(r.translation[i]) - f64::from(grid.origin[i])) * tp / f64::from(grid.span)
        } else {
            0.0
        };
        c[6 + i] = nearest(x, tp as u32);
    }
    let turn = 2.0 * std::f64::consts::PI;
    let m = (1u64 << b.angle) as f64;
    for i in 0..3 {
        let w = f64::from(r.rotation[i]) + std::f64::consts::PI;
        let w = w - turn * (w / turn).floor();
        c[9 + i] = ((w * m / turn).round() as u64 % (1u64 << b.angle)) as u32;
    }
    c
}

/// Quantizes `primitives` as the reference writer does (§7.6.3): the grid and
/// codes of a fixed point, whose decoded values give themselves again. Fails
/// with [`crate::ErrorKind::Parameter`] when a decoded record breaks a rule
/// of §8.10–§8.14 or the centres span more than an f32 can.
pub fn quantize(primitives: &[Primitive], bits: Bits) -> Result<(Grid, Vec<[u32; 12]>)> {
    let values: Vec<RawPrimitive> = primitives.iter().map(Primitive::raw).collect();
    // The grid is a fixed point by construction (`grid_for`); the codes may
    // need a second round, where the f32 rounding of a decoded value moves it
    // nearer another code (a grid step finer than the values' ulp), and then
    // stand: a value decoded from the nearest code to an f32 is that f32.
    let grid = grid_for(&values, bits)?;
    let mut codes: Vec<[u32; 12]> = values.iter().map(|r| codes_for(r, &grid)).collect();
    for _ in 0..8 {
        let decoded: Vec<RawPrimitive> = codes.iter().map(|c| grid.record(c)).collect();
        if let Some((i, f)) = decoded
            .iter()
            .enumerate()
            .find_map(|(i, r)| r.findings().into_iter().next().map(|f| (i, f)))
        {
            return Err(Error::parameter(
                "storage",
                format!(
                    "primitive {i} cannot be stored quantized (spec §7.6): after rounding, {} (spec {})",
                    f.message, f.section
                ),
            ));
        }
        let again: Vec<[u32; 12]> = decoded.iter().map(|r| codes_for(r, &grid)).collect();
        if again == codes {
            if grid_for(&decoded, bits)? != grid {
                return Err(Error::internal(
                    "the quantization grid of the decoded records differs from the writer's (spec §7.6.3)",
                ));
            }
            return Ok((grid, codes));
        }
        codes = again;
    }
    Err(Error::internal(
        "the quantized codes reach no fixed point (spec §7.6.3)",
    ))
}

/// Encodes the chunk's data: the header and the packed codes, zlib-coded
/// when that is shorter (coding 1), stored otherwise (coding 0).
pub fn encode(primitives: &[Primitive], bits: Bits) -> Result<Vec<u8>> {
    let (grid, codes) = quantize(primitives, bits)?;
    let mut w = BitWriter {
        bytes: Vec::new(),
        at: 0,
    };
    for (col, &b) in grid.bits.column_bits().iter().enumerate() {
        for c in &codes {
            w.write(c[col], b);
        }
    }
    let packed = w.bytes;
    let zipped = compressed::compress(&packed)?;
    let mut out = Vec::new();
    if zipped.len() < packed.len() {
        grid.encode_header(1, &mut out);
        out.extend_from_slice(&zipped);
    } else {
        grid.encode_header(0, &mut out);
        out.extend_from_slice(&packed);
    }
    Ok(out)
}

/// The decoded records of a model written quantized: what a reader gets.
pub fn round_trip(primitives: &[Primitive], bits: Bits) -> Result<Vec<RawPrimitive>> {
    let (grid, codes) = quantize(primitives, bits)?;
    Ok(codes.iter().map(|c| grid.record(c)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::PrimType;
    use proptest::prelude::*;

    /// Exponents inside the class `c` (any where the type has none), `u` in [0, 1).
    fn in_class(c: Option<ExponentClass>, u: f32) -> f32 {
        match c {
            Some(ExponentClass::Low) => 0.001 + u * 0.49,
            Some(ExponentClass::Mid) => 0.5 + u * 1.5,
            Some(ExponentClass::High) => 2.01 + u * 5.99,
            None => 0.001 + u * 7.999,
        }
    }

    /// Models of any types at any scale: sizes from 10⁻⁶ to 10⁶, centres spread
    /// over 10⁻⁶ to 10⁶ around an offset up to 10⁶ (so the grid step falls
    /// below the centres' ulp), an axis or all of them degenerate (one
    /// coordinate), any rotation.
    fn model() -> impl Strategy<Value = Vec<Primitive>> {
        let one = (
            0u8..10,
            prop::array::uniform3(0.001f32..1.0),
            prop::array::uniform2(0.0f32..1.0),
            prop::array::uniform3(-1.0f32..1.0),
            prop::array::uniform3(-10.0f32..10.0),
        );
        (
            -6i32..=6,
            -6i32..=6,
            prop::array::uniform3(prop_oneof![Just(0.0f32), -1.0f32..1.0]),
            -3i32..=6,
            prop::array::uniform3(any::<bool>()),
            prop::collection::vec(one, 0..12),
        )
            .prop_map(|(size_exp, spread_exp, offset, offset_exp, flat, items)| {
                let (scale, spread) = (10f32.powi(size_exp), 10f32.powi(spread_exp));
                let offset = offset.map(|o| o * 10f32.powi(offset_exp));
                items
                    .into_iter()
                    .map(|(code, size, u, t, r)| {
                        let kind = PrimType::from_code(code).unwrap_or(PrimType::Superquadric);
                        let (z, xy) = kind.classes().map_or((None, None), |(z, xy)| (Some(z), Some(xy)));
                        let centre: [f32; 3] =
                            std::array::from_fn(|i| offset[i] + if flat[i] { 0.0 } else { t[i] * spread });
                        Primitive::new(
                            kind,
                            size.map(|x| x * scale),
                            [in_class(z, u[0]), in_class(xy, u[1])],
                            centre,
                            r,
                        )
                        .unwrap()
                    })
                    .collect()
            })
    }

    fn wrapped(d: f64) -> f64 {
        let turn = 2.0 * std::f64::consts::PI;
        (d + std::f64::consts::PI).rem_euclid(turn) - std::f64::consts::PI
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, ..ProptestConfig::default() })]

        // spec §7.6.3: the writer's output is a fixed point (read and written
        // again it gives the same bytes), and every decoded value is within
        // one grid step of the value given. No model of valid primitives is
        // refused for want of a fixed point.
        #[test]
        fn s7_6_3_fixed_point_within_one_step(ps in model()) {
            let encoded = encode(&ps, Bits::DEFAULT);
            prop_assert!(encoded.is_ok(), "refused: {}", encoded.as_ref().err().map(|e| e.to_string()).unwrap_or_default());
            let data = encoded.unwrap();
            let raws = decode(&data, ps.len() as u64).unwrap();
            let decoded: Vec<Primitive> = raws.iter().map(|r| r.validate().unwrap()).collect();
            prop_assert_eq!(encode(&decoded, Bits::DEFAULT).unwrap(), data.clone());
            let (_, g) = parse_header(&data).unwrap();
            let b = g.bits;
            let size_step = f64::from(g.size_max) / top(b.size);
            let pos_step = f64::from(g.span) / top(b.position);
            let eps_step = EPS_SPAN / top(b.eps);
            let angle_step = 2.0 * std::f64::consts::PI / (1u64 << b.angle) as f64;
            for (p, q) in ps.iter().zip(&decoded) {
                prop_assert_eq!(p.kind(), q.kind());
                for i in 0..3 {
                    let ds = (f64::from(p.size()[i]) - f64::from(q.size()[i])).abs();
                    prop_assert!(ds <= size_step * 1.0001, "size {} vs {}", p.size()[i], q.size()[i]);
                    let dt = (f64::from(p.translation()[i]) - f64::from(q.translation()[i])).abs();
                    // f32 rounding of a decoded centre adds at most half an ulp of it.
                    let ulp = f64::from(p.translation()[i].abs().max(1e-30)) * f64::from(f32::EPSILON);
                    prop_assert!(dt <= pos_step * 1.0001 + ulp, "centre {} vs {}", p.translation()[i], q.translation()[i]);
                    let da = wrapped(f64::from(p.rotation()[i]) - f64::from(q.rotation()[i])).abs();
                    prop_assert!(da <= angle_step + 1e-5, "angle {} vs {}", p.rotation()[i], q.rotation()[i]);
                }
                for i in 0..2 {
                    let de = (f64::from(p.eps()[i]) - f64::from(q.eps()[i])).abs();
                    prop_assert!(de <= eps_step * 1.0001, "eps {} vs {}", p.eps()[i], q.eps()[i]);
                }
            }
        }

        // spec §8.25 / §8.26: any bytes decode to records or a problem, never a panic.
        #[test]
        fn arbitrary_bytes_never_panic(data in prop::collection::vec(any::<u8>(), 0..80), count in 0u64..6) {
            let _ = decode(&data, count);
        }
    }

    #[test]
    fn one_primitive_and_none() {
        for ps in [
            vec![],
            vec![Primitive::new(PrimType::Cuboid, [1.0, 2.0, 3.0], [0.1, 0.1], [5.0; 3], [0.0; 3]).unwrap()],
        ] {
            let data = encode(&ps, Bits::DEFAULT).unwrap();
            let raws = decode(&data, ps.len() as u64).unwrap();
            assert_eq!(raws.len(), ps.len());
            if let Some(r) = raws.first() {
                // One centre: span 0, the centre is the origin exactly.
                assert_eq!(r.translation, [5.0; 3]);
                assert_eq!(r.size[2], 3.0);
            }
        }
    }
}
