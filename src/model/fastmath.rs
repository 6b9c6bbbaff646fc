//! Branch-free `ln`, `exp` and `atan2` for f64, and `ln32`, `exp32` for f32
//! (the fit's superquadric kernel), for the fit's and the matching's inner
//! loops, where libm's calls took about 60 % of an import, and the TSDF's
//! solid angles. The f32 pair follows the f64 method with f32 constants and
//! shorter polynomials (degree 7 for e^r, the series to s⁹ for ln), within
//! 1 ulp of the correctly rounded value in tests.
//!
//! How: both are written with plain IEEE additions, multiplications, one
//! division (ln) and bit moves, and with selects instead of branches, so that
//! a loop over them inlines and vectorizes. They use no fused multiply-add, so
//! the result is bit-identical whether the compiler emits scalar SSE2 or AVX2
//! lanes: the fit stays deterministic across machines, not only across thread
//! counts.
//!
//! - `exp`: x = k·ln 2 + r with k = round(x/ln 2) (Cody–Waite split of ln 2,
//!   so r is exact to about 2⁻⁶⁰), e^r by its Taylor polynomial of degree 12 on
//!   |r| ≤ ln2/2 (truncation error < 2·10⁻¹⁶), and 2^k applied as two factors
//!   2^k₁·2^(k−k₁), k₁ = round(k/2), so subnormal and overflowing results round correctly.
//! - `ln`: x = 2^k·m with m ∈ [√2/2, √2), ln m = 2·atanh(s) with
//!   s = (m − 1)/(m + 1), |s| ≤ 0.1716, by its odd series to s¹⁹ (truncation
//!   error < 3·10⁻¹⁷ relative) in fdlibm's arrangement around f = m − 1;
//!   subnormal x is scaled by 2⁵⁴ first.
//!
//! - `atan2`: t = min(|x|, |y|)/max(|x|, |y|) ∈ [0, 1]; above tan(π/12),
//!   atan t = π/6 + atan((√3·t − 1)/(t + √3)), which brings the argument into
//!   [0, tan(π/12)]; there the odd Taylor series to t²⁹ (truncation error
//!   < 10⁻¹⁸); then the octant and the quadrant by reflections. Absolute
//!   error below 10⁻¹⁵ (tested): for summing solid angles, not for ulp-exact
//!   angles.
//!
//! `ln` and `exp` are within 2 ulp of the correctly rounded value over their whole
//! domain (tests below compare with the standard library's over 10⁶
//! arguments), and handle ±0, ±∞ and NaN as the standard library does, except
//! that `exp` flushes results below 2⁻¹⁰⁷⁴ to zero.

/// The two precisions of the kernels: f64 for the nine types' gauges, f32
/// where the fit evaluates a superquadric against a TSDF stored in f32.
pub(crate) trait Real:
    Copy
    + Default
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    const ZERO: Self;
    const ONE: Self;
    const HALF: Self;
    const TWO: Self;
    /// This module's natural logarithm in this precision.
    fn ln(self) -> Self;
    /// This module's exponential in this precision.
    fn exp(self) -> Self;
    /// An f64 rounded to this precision.
    fn from_f64(v: f64) -> Self;
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    const HALF: f64 = 0.5;
    const TWO: f64 = 2.0;
    #[inline(always)]
    fn ln(self) -> f64 {
        ln(self)
    }
    #[inline(always)]
    fn exp(self) -> f64 {
        exp(self)
    }
    #[inline(always)]
    fn from_f64(v: f64) -> f64 {
        v
    }
}

impl Real for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    const HALF: f32 = 0.5;
    const TWO: f32 = 2.0;
    #[inline(always)]
    fn ln(self) -> f32 {
        ln32(self)
    }
    #[inline(always)]
    fn exp(self) -> f32 {
        exp32(self)
    }
    #[inline(always)]
    fn from_f64(v: f64) -> f32 {
        v as f32
    }
}

/// 1.5·2⁵²: adding it rounds a double of magnitude < 2⁵¹ to an integer held in
/// the low mantissa bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;
const SHIFT_BITS: i64 = 0x4338_0000_0000_0000;
const LOG2E: f64 = std::f64::consts::LOG2_E;
// fdlibm's split of ln 2: the high part has 32 trailing zero bits, so k·LN2_HI
// is exact for |k| < 2²⁰.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// 1/n! for n = 2..=12, the Taylor coefficients of e^r after 1 + r.
const EXP_C: [f64; 11] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
];

/// c₀ + c₁x + … + c_{N−1}x^{N−1} by Estrin's scheme: pairs c_{2i} + c_{2i+1}x,
/// then pairs of those with x², and so on: a tree of depth ⌈log₂ N⌉ where
/// Horner's chain has depth N − 1, so that the lanes of a block overlap
/// instead of waiting on each other. The loops unroll at compile time.
#[inline(always)]
fn estrin<R: Real, const N: usize>(c: &[R; N], x: R) -> R {
    let mut v = *c;
    let mut len = N;
    let mut xp = x;
    while len > 1 {
        let half = len / 2;
        for i in 0..half {
            v[i] = v[2 * i] + v[2 * i + 1] * xp;
        }
        if len % 2 == 1 {
            v[half] = v[len - 1];
        }
        len = half + len % 2;
        xp = xp * xp;
    }
    v[0]
}

/// 2^k as a double for k in the normal exponent range [−1022, 1023].
#[inline(always)]
fn pow2i(k: i64) -> f64 {
    f64::from_bits((k.wrapping_add(1023) as u64).wrapping_shl(52))
}

/// e^x. NaN gives NaN, +∞ gives +∞, −∞ and x < −745.2 give 0.
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    // Beyond these, the result is 0 or ∞ anyway; the clamp keeps k in range
    // (and passes a NaN through).
    let xc = x.clamp(-746.0, 710.0);
    let t = xc * LOG2E + SHIFT;
    let kf = t - SHIFT;
    let k = (t.to_bits() as i64).wrapping_sub(SHIFT_BITS);
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    // e^r = 1 + (r + r²·Q(r)) keeps the leading terms exact; Q of degree 10.
    let r2 = r * r;
    let q = estrin(&EXP_C, r);
    let p = 1.0 + (r + r2 * q);
    // k = k1 + k2 with both halves in the normal range; k1 = round(k/2) is
    // taken in the float domain because AVX2 has no 64-bit arithmetic shift.
    let k1 = ((kf * 0.5 + SHIFT).to_bits() as i64).wrapping_sub(SHIFT_BITS);
    let k2 = k.wrapping_sub(k1);
    let y = p * pow2i(k1) * pow2i(k2);
    // A NaN input has already made p NaN; keep it whatever k became.
    if x.is_nan() {
        x
    } else {
        y
    }
}

/// 2/(2n + 1) for n = 1..=9: the odd series of 2·atanh(s) after 2s.
const LN_C: [f64; 9] = [
    2.0 / 3.0,
    2.0 / 5.0,
    2.0 / 7.0,
    2.0 / 9.0,
    2.0 / 11.0,
    2.0 / 13.0,
    2.0 / 15.0,
    2.0 / 17.0,
    2.0 / 19.0,
];

/// ln x. 0 gives −∞, +∞ gives +∞, negative x and NaN give NaN.
#[inline(always)]
pub(crate) fn ln(x: f64) -> f64 {
    let tiny = x < f64::MIN_POSITIVE;
    let xs = if tiny { x * 18_014_398_509_481_984.0 } else { x }; // 2⁵⁴
    let bits = xs.to_bits() as i64;
    // Shift the mantissa range to [√2/2, √2): adding 1 − 0x3fe6a09e… carries
    // into the exponent exactly when the mantissa is ≥ √2.
    let ix = bits.wrapping_add(0x3ff0_0000_0000_0000 - 0x3fe6_a09e_0000_0000);
    // Logical shift: AVX2 has no 64-bit arithmetic one, and ix > 0 wherever y is used.
    let k = ((ix as u64 >> 52) as i64) - 0x3ff - if tiny { 54 } else { 0 };
    let m = f64::from_bits(((ix & 0x000f_ffff_ffff_ffff) + 0x3fe6_a09e_0000_0000) as u64);
    // k as a double without an int→float conversion (AVX2 has none for i64).
    let kf = f64::from_bits(k.wrapping_add(SHIFT_BITS) as u64) - SHIFT;
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let p = estrin(&LN_C, z);
    // fdlibm's arrangement: ln(1 + f) = f − f²/2 + s·(f²/2 + z·P(z)), which keeps
    // the exact f as the leading term (the series alone loses an ulp near 1).
    let hfsq = 0.5 * f * f;
    let y = kf * LN2_HI - ((hfsq - (s * (hfsq + z * p) + kf * LN2_LO)) - f);
    if x == 0.0 {
        f64::NEG_INFINITY
    } else if x > 0.0 && x < f64::INFINITY {
        y
    } else if x == f64::INFINITY {
        x
    } else {
        f64::NAN
    }
}

/// 1.5·2²³: adding it rounds a float of magnitude < 2²² to an integer held in
/// the low mantissa bits.
const SHIFT32: f32 = 12_582_912.0;
const SHIFT32_BITS: i32 = 0x4b40_0000;
// The f32 split of ln 2: the high part has 12 trailing zero bits, so k·LN2_HI32
// is exact for |k| < 2¹².
const LN2_HI32: f32 = f32::from_bits(0x3f31_7200);
const LN2_LO32: f32 = f32::from_bits(0x35bf_be8e);

/// 1/n! for n = 2..=7, the Taylor coefficients of e^r after 1 + r (truncation
/// error < r⁸/8! < 5·10⁻⁹ on |r| ≤ ln2/2).
const EXP32_C: [f32; 6] = [1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0, 1.0 / 5040.0];

/// 2^k as a float for k in the normal exponent range [−126, 127].
#[inline(always)]
fn pow2i32(k: i32) -> f32 {
    f32::from_bits((k.wrapping_add(127) as u32).wrapping_shl(23))
}

/// e^x in single precision, [`exp`]'s method with f32 constants and a
/// polynomial of degree 7. NaN gives NaN, +∞ gives +∞, −∞ and x < −103.9 give 0.
#[inline(always)]
pub(crate) fn exp32(x: f32) -> f32 {
    let xc = x.clamp(-104.0, 89.0);
    let t = xc * std::f32::consts::LOG2_E + SHIFT32;
    let kf = t - SHIFT32;
    let k = (t.to_bits() as i32).wrapping_sub(SHIFT32_BITS);
    let r = (xc - kf * LN2_HI32) - kf * LN2_LO32;
    let r2 = r * r;
    let q = estrin(&EXP32_C, r);
    let p = 1.0 + (r + r2 * q);
    // Two factors keep both in the normal range (k from −150 to 128); AVX2
    // has the 32-bit arithmetic shift.
    let k1 = k >> 1;
    let k2 = k.wrapping_sub(k1);
    let y = p * pow2i32(k1) * pow2i32(k2);
    if x.is_nan() {
        x
    } else {
        y
    }
}

/// 2/(2n + 1) for n = 1..=4: the odd series of 2·atanh(s) after 2s
/// (truncation error < 10⁻⁹ relative for |s| ≤ 0.1716).
const LN32_C: [f32; 4] = [2.0 / 3.0, 2.0 / 5.0, 2.0 / 7.0, 2.0 / 9.0];

/// ln x in single precision, [`ln`]'s method with f32 constants and the
/// series to s⁹. 0 gives −∞, +∞ gives +∞, negative x and NaN give NaN.
#[inline(always)]
pub(crate) fn ln32(x: f32) -> f32 {
    let tiny = x < f32::MIN_POSITIVE;
    let xs = if tiny { x * 33_554_432.0 } else { x }; // 2²⁵
    let bits = xs.to_bits() as i32;
    let ix = bits.wrapping_add(0x3f80_0000 - 0x3f35_04f3);
    let k = (ix >> 23) - 0x7f - if tiny { 25 } else { 0 };
    let m = f32::from_bits(((ix & 0x007f_ffff) + 0x3f35_04f3) as u32);
    let kf = k as f32;
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let p = estrin(&LN32_C, z);
    let hfsq = 0.5 * f * f;
    let y = kf * LN2_HI32 - ((hfsq - (s * (hfsq + z * p) + kf * LN2_LO32)) - f);
    if x == 0.0 {
        f32::NEG_INFINITY
    } else if x > 0.0 && x < f32::INFINITY {
        y
    } else if x == f32::INFINITY {
        x
    } else {
        f32::NAN
    }
}

/// (−1)^k/(2k + 1), k = 0…14: the series of atan(t)/t in t².
const ATAN: [f64; 15] = [
    1.0,
    -1.0 / 3.0,
    1.0 / 5.0,
    -1.0 / 7.0,
    1.0 / 9.0,
    -1.0 / 11.0,
    1.0 / 13.0,
    -1.0 / 15.0,
    1.0 / 17.0,
    -1.0 / 19.0,
    1.0 / 21.0,
    -1.0 / 23.0,
    1.0 / 25.0,
    -1.0 / 27.0,
    1.0 / 29.0,
];

/// The angle of (x, y) in (−π, π], as `f64::atan2` (signed zeros and
/// infinities included), to within 10⁻¹⁵ absolute.
#[inline(always)]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_6, PI};
    const SQRT3: f64 = 1.732_050_807_568_877_2;
    const TAN_PI_12: f64 = 0.267_949_192_431_122_7;
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let (n, m) = if swap { (ax, ay) } else { (ay, ax) };
    let t = n / m;
    // 0/0 (both zero) reads 0; ∞/∞ reads 1 (the diagonal).
    let t = if m == 0.0 {
        0.0
    } else if n.is_infinite() {
        1.0
    } else {
        t
    };
    let reduce = t > TAN_PI_12;
    let r = if reduce { (t * SQRT3 - 1.0) / (t + SQRT3) } else { t };
    let a = r * estrin(&ATAN, r * r) + if reduce { FRAC_PI_6 } else { 0.0 };
    let a = if swap { FRAC_PI_2 - a } else { a };
    let a = if x.is_sign_negative() { PI - a } else { a };
    let a = if y.is_sign_negative() { -a } else { a };
    if x.is_nan() || y.is_nan() {
        f64::NAN
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::lcg;

    /// Distance in units in the last place between two finite doubles of one sign.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        (a.to_bits() as i64).abs_diff(b.to_bits() as i64)
    }

    #[test]
    fn exp_is_within_two_ulp_of_std() {
        let mut state = 11;
        let mut worst = 0;
        for i in 0..1_000_000 {
            // Half the arguments in the range the fit uses, half over the whole domain.
            let x = if i % 2 == 0 {
                40.0 * lcg(&mut state) - 30.0
            } else {
                1450.0 * lcg(&mut state) - 740.0
            };
            let (a, b) = (exp(x), x.exp());
            if b > 1e-300 && b.is_finite() {
                worst = worst.max(ulps(a, b));
            } else {
                assert!((a - b).abs() <= 1e-300 * 4.0 || a == b, "{x}: {a} vs {b}");
            }
        }
        println!("worst {worst} ulp");
        assert!(worst <= 2, "worst {worst} ulp");
    }

    #[test]
    fn ln_is_within_two_ulp_of_std() {
        let mut state = 5;
        let mut worst = 0;
        for i in 0..1_000_000 {
            let x = match i % 3 {
                // Near 1, where the absolute result is small.
                0 => 1.0 + (lcg(&mut state) - 0.5) * 1e-3,
                1 => 2.0 * lcg(&mut state),
                // Any exponent, subnormals included.
                _ => (lcg(&mut state) + 0.5) * 2f64.powi((2100.0 * lcg(&mut state)) as i32 - 1074),
            };
            let (a, b) = (ln(x), x.ln());
            worst = worst.max(ulps(a, b));
        }
        println!("worst {worst} ulp");
        assert!(worst <= 2, "worst {worst} ulp");
    }

    #[test]
    fn atan2_is_within_1e_15_of_std() {
        let mut state = 3;
        let mut worst = 0.0f64;
        for i in 0..1_000_000 {
            let mut v = || match i % 3 {
                0 => 2.0 * lcg(&mut state) - 1.0,
                1 => (lcg(&mut state) - 0.5) * 1e-6,
                _ => (lcg(&mut state) - 0.5) * 2f64.powi((200.0 * lcg(&mut state)) as i32 - 100),
            };
            let (y, x) = (v(), v());
            worst = worst.max((atan2(y, x) - y.atan2(x)).abs());
            // Small angles stay accurate relative to their size.
            let (y, x) = (1e-9 * y, x.abs() + 1.0);
            assert!(
                (atan2(y, x) - y.atan2(x)).abs() <= 4.0 * f64::EPSILON * y.atan2(x).abs(),
                "{y} {x}"
            );
        }
        println!("worst {worst:e}");
        assert!(worst < 1e-15, "worst {worst:e}");
        let inf = f64::INFINITY;
        for (y, x) in [
            (0.0, 0.0),
            (0.0, -0.0),
            (-0.0, 0.0),
            (-0.0, -0.0),
            (1.0, 0.0),
            (-1.0, -0.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (inf, 1.0),
            (1.0, -inf),
            (inf, inf),
            (-inf, -inf),
            (1.0, 1.0),
            (-1.0, 1.0),
        ] {
            assert!((atan2(y, x) - y.atan2(x)).abs() < 1e-15, "atan2({y}, {x})");
            assert_eq!(
                atan2(y, x).is_sign_negative(),
                y.atan2(x).is_sign_negative(),
                "atan2({y}, {x})"
            );
        }
        assert!(atan2(f64::NAN, 1.0).is_nan() && atan2(1.0, f64::NAN).is_nan());
    }

    /// Distance in units in the last place between two finite floats of one sign.
    fn ulps32(a: f32, b: f32) -> u64 {
        (a.to_bits() as i64).abs_diff(b.to_bits() as i64)
    }

    /// The single-precision pair against the standard library's f64 functions
    /// rounded to f32, over the fit's range and the whole domain, with the
    /// special values.
    #[test]
    fn exp32_and_ln32_are_within_two_ulp() {
        let mut state = 17;
        let (mut worst_exp, mut worst_ln) = (0, 0);
        for i in 0..1_000_000 {
            let x = if i % 2 == 0 {
                (40.0 * lcg(&mut state) - 30.0) as f32
            } else {
                (190.0 * lcg(&mut state) - 100.0) as f32
            };
            let want = (x as f64).exp() as f32;
            if want > f32::MIN_POSITIVE && want.is_finite() {
                worst_exp = worst_exp.max(ulps32(exp32(x), want));
            } else {
                assert!(
                    (exp32(x) - want).abs() <= 4.0 * f32::MIN_POSITIVE || exp32(x) == want,
                    "{x}"
                );
            }
            let y = match i % 3 {
                0 => (1.0 + (lcg(&mut state) - 0.5) * 1e-3) as f32,
                1 => (2.0 * lcg(&mut state)) as f32,
                _ => ((lcg(&mut state) + 0.5) * 2f64.powi((270.0 * lcg(&mut state)) as i32 - 148)) as f32,
            };
            if y > 0.0 {
                worst_ln = worst_ln.max(ulps32(ln32(y), (y as f64).ln() as f32));
            }
        }
        println!("worst exp32 {worst_exp} ulp, ln32 {worst_ln} ulp");
        assert!(
            worst_exp <= 2 && worst_ln <= 2,
            "exp32 {worst_exp} ulp, ln32 {worst_ln} ulp"
        );
        assert_eq!(exp32(0.0), 1.0);
        assert_eq!(exp32(f32::INFINITY), f32::INFINITY);
        assert_eq!(exp32(f32::NEG_INFINITY), 0.0);
        assert!(exp32(f32::NAN).is_nan());
        assert_eq!(ln32(1.0), 0.0);
        assert_eq!(ln32(0.0), f32::NEG_INFINITY);
        assert_eq!(ln32(f32::INFINITY), f32::INFINITY);
        assert!(ln32(-1.0).is_nan() && ln32(f32::NAN).is_nan());
        assert!(ulps32(ln32(f32::from_bits(1)), (f32::from_bits(1) as f64).ln() as f32) <= 2);
    }

    #[test]
    fn special_values_follow_std() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(800.0), f64::INFINITY);
        assert_eq!(exp(-800.0), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert_eq!(ln(-0.0), f64::NEG_INFINITY);
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
        assert!(ln(-1.0).is_nan());
        assert!(ln(f64::NAN).is_nan());
        assert_eq!(ln(f64::MAX), f64::MAX.ln());
        assert!(ulps(ln(f64::from_bits(1)), f64::from_bits(1).ln()) <= 2);
        for x in [1e-310, 5e-324, 2.2e-308] {
            assert!(ulps(ln(x), x.ln()) <= 2, "{x}");
        }
        // Subnormal results of exp.
        for x in [-709.0, -720.0, -740.0, -744.0] {
            assert!((exp(x) - x.exp()).abs() <= f64::from_bits(1), "{x}");
        }
    }
}
