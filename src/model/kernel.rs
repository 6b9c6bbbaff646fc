//! The superellipse S(p, q; e) = (p^(2/e) + q^(2/e))^(e/2) with its
//! derivatives, one point at a time or [`LANES`] at a time: the kernel of the
//! fit's superquadric (`fit::sq`) and of the nine types' gauges
//! ([`Combine`](super::Combine)), written once so both levels of every gauge
//! give the same bits alone or in a block.

use super::fastmath::Real;

/// One superellipse S(p, q; e) with its partial derivatives.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Se<R = f64> {
    pub s: R,
    pub dp: R,
    pub dq: R,
    pub de: R,
}

/// S(p, q; e) for p, q ≥ 0, evaluated as m·(1 + (n/m)^(2/e))^(e/2) with
/// m = max, n = min so that small e cannot overflow, with its derivatives
/// when `DERIVS`.
///
/// Every logarithm is derived from ln(n/m) and ρ = (n/m)^(2/e): the weights are
/// α_m = (m/S)^(2/e) = 1/(1 + ρ) and α_n = ρ/(1 + ρ), ∂S/∂m = α_m·S/m,
/// ∂S/∂n = α_n·S/n, and ln α_m = −ln(1 + ρ), ln α_n = ln ρ − ln(1 + ρ); so one
/// evaluation costs two exp and two ln.
///
/// Branch-free (every `if` is a select on values already computed) and
/// built on [`crate::model::fastmath`], so the loops of [`se_block`] vectorize;
/// the scalar callers use this same function, so a point gives the same bits
/// alone or in a block. `dn0` is ∂S/∂n where n = 0 (a choice at ε ≥ 2, where
/// the limit is 1 or infinite: the fit takes [`dn_at_zero`], the nine types'
/// gauges the symmetric subgradient 0).
#[inline(always)]
pub(crate) fn superellipse<R: Real, const DERIVS: bool>(p: R, q: R, e: R, dn0: R) -> Se<R> {
    let swap = q > p;
    let m = if swap { q } else { p };
    let n = if swap { p } else { q };
    let k = R::TWO / e;
    // n = 0 gives ln 0 = −∞ and ρ = 0; m = 0 gives NaN here, replaced below.
    let ln_rho = k * (n / m).ln();
    let rho = ln_rho.exp();
    // ln(1 + ρ) rather than ln_1p: ρ ≤ 1 and only the absolute error of the
    // logarithm reaches S (as a factor exp(e/2 · error)).
    let l1p = (R::ONE + rho).ln();
    let s = se_value(m, e, l1p);
    if !DERIVS {
        return Se { s, ..Se::default() };
    }
    se_derivatives(swap, m, n, ln_rho, rho, l1p, s, dn0)
}

/// The last exp of [`superellipse`]: S = m·(1 + ρ)^(e/2) from L = ln(1 + ρ),
/// 0 where m = 0.
#[inline(always)]
fn se_value<R: Real>(m: R, e: R, l1p: R) -> R {
    let s = m * (R::HALF * e * l1p).exp();
    if m == R::ZERO {
        R::ZERO
    } else {
        s
    }
}

/// The derivatives of [`superellipse`] from its intermediate values (no
/// transcendental function; all zero where m = 0). `dn_at_zero` is ∂S/∂n
/// where n = 0.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn se_derivatives<R: Real>(swap: bool, m: R, n: R, ln_rho: R, rho: R, l1p: R, s: R, dn_at_zero: R) -> Se<R> {
    let am = R::ONE / (R::ONE + rho);
    let an = rho * am;
    let dm = am * s / m;
    let dn = if n > R::ZERO { an * s / n } else { dn_at_zero };
    let ent = -am * l1p + if rho > R::ZERO { an * (ln_rho - l1p) } else { R::ZERO };
    let de = -R::HALF * s * ent;
    let dp = if swap { dn } else { dm };
    let dq = if swap { dm } else { dn };
    if m == R::ZERO {
        Se::default()
    } else {
        Se { s, dp, dq, de }
    }
}

/// ∂S/∂n at n = 0 for k = 2/e: the limit of (n/S)^(k−1) (10¹² for ∞).
#[inline(always)]
pub(crate) fn dn_at_zero(k: f64) -> f64 {
    if k > 1.0 {
        0.0
    } else if k == 1.0 {
        1.0
    } else {
        1e12
    }
}

/// Points per block of the batch evaluations.
pub const LANES: usize = 32;

/// The superellipse levels of one block, structure of arrays.
pub(crate) struct SeBlock<R = f64> {
    pub s: [R; LANES],
    pub dp: [R; LANES],
    pub dq: [R; LANES],
    pub de: [R; LANES],
}

impl<R: Real> SeBlock<R> {
    pub fn new() -> SeBlock<R> {
        SeBlock {
            s: [R::ZERO; LANES],
            dp: [R::ZERO; LANES],
            dq: [R::ZERO; LANES],
            de: [R::ZERO; LANES],
        }
    }
    #[inline(always)]
    pub fn get(&self, i: usize) -> Se<R> {
        Se {
            s: self.s[i],
            dp: self.dp[i],
            dq: self.dq[i],
            de: self.de[i],
        }
    }
}

impl SeBlock<f32> {
    /// Writes the block widened to f64 into `out`: the value, and the
    /// derivatives too when `derivs` (else `out`'s stay as they were).
    pub fn widen_into(&self, out: &mut SeBlock, derivs: bool) {
        let w = |a: &[f32; LANES], o: &mut [f64; LANES]| {
            for (o, a) in o.iter_mut().zip(a) {
                *o = f64::from(*a);
            }
        };
        w(&self.s, &mut out.s);
        if derivs {
            w(&self.dp, &mut out.dp);
            w(&self.dq, &mut out.dq);
            w(&self.de, &mut out.de);
        }
    }
}

/// [`superellipse`] over a block: the one loop of the fit and the matching
/// that runs e^x and ln x, compiled for AVX2 as well as the baseline and chosen at run time. The
/// kernel uses no fused multiply-add, so both versions give the same bits.
///
/// Why in stages: each of ln → exp → ln → exp depends on the one before, a
/// chain of some 100 dependent operations per lane. One loop per stage gives
/// the processor independent lanes to overlap; the fused loop was bound by that
/// latency (3× slower on the 2-core EPYC the benchmarks run on). The
/// arithmetic is [`superellipse`]'s, operation for operation, so a lane gives
/// the same bits as the scalar call (a test checks it).
#[multiversion::multiversion(targets("x86_64+avx2"))]
pub(crate) fn se_block<R: Real>(p: &[R; LANES], q: &[R; LANES], e: R, derivs: bool, dn0: R, out: &mut SeBlock<R>) {
    let k = R::TWO / e;
    let mut m = [R::ZERO; LANES];
    let mut n = [R::ZERO; LANES];
    let mut ln_rho = [R::ZERO; LANES];
    for i in 0..LANES {
        let swap = q[i] > p[i];
        m[i] = if swap { q[i] } else { p[i] };
        n[i] = if swap { p[i] } else { q[i] };
        ln_rho[i] = k * (n[i] / m[i]).ln();
    }
    let mut rho = [R::ZERO; LANES];
    for i in 0..LANES {
        rho[i] = ln_rho[i].exp();
    }
    let mut l1p = [R::ZERO; LANES];
    for i in 0..LANES {
        l1p[i] = (R::ONE + rho[i]).ln();
    }
    for i in 0..LANES {
        out.s[i] = se_value(m[i], e, l1p[i]);
    }
    if !derivs {
        return;
    }
    for i in 0..LANES {
        let swap = q[i] > p[i];
        let se = se_derivatives(swap, m[i], n[i], ln_rho[i], rho[i], l1p[i], out.s[i], dn0);
        out.dp[i] = se.dp;
        out.dq[i] = se.dq;
        out.de[i] = se.de;
    }
}
