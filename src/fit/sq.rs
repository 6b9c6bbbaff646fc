//! The superquadric being fitted, its radial distance and the analytic
//! derivatives of that distance (docs/design.md §3).
//!
//! In the local frame X = Rᵀ(p − t), with u = |X₀|/a, v = |X₁|/b, w = |X₂|/c,
//! the gauge is g = S(S(u, v; ε2), w; ε1) where S(p, q; e) = (p^(2/e) + q^(2/e))^(e/2),
//! and the radial distance is d = |X|·(1 − 1/g) (negative inside).
//!
//! Derivatives (all in closed form, checked against central differences in tests):
//! - ∂S/∂p = (p/S)^(2/e − 1), ∂S/∂q = (q/S)^(2/e − 1);
//! - ∂S/∂e = −(S/2)·(α ln α + β ln β) with α = (p/S)^(2/e), β = (q/S)^(2/e), α + β = 1
//!   (an entropy, so it stays finite at α → 0 where the naive ln p blows up);
//! - ∂d/∂g = |X|/g², ∂d/∂X = (X/|X|)(1 − 1/g) + (|X|/g²)·∇g;
//! - rotation is parametrised by a local increment ω, R ← R·exp([ω]×), so
//!   ∂X/∂ω = [X]× and ∂d/∂ω = ∇ₓd × X; ∂d/∂t = −R·∇ₓd.
//!
//! The local increment replaces MP's Euler angles inside the solver: it has no
//! gimbal lock and needs no bounds; Euler angles are recovered only on output.

use crate::model::fastmath::Real;
pub(crate) use crate::model::kernel::LANES;
use crate::model::kernel::{dn_at_zero, se_block, superellipse as se_with, Se, SeBlock};

/// ∂S/∂n at n = 0 in the fit: the limit ([`dn_at_zero`]).
#[inline(always)]
fn fit_dn0(e: f64) -> f64 {
    dn_at_zero(2.0 / e)
}

/// The kernel's superellipse with the fit's ∂S/∂n at n = 0 (double
/// precision: the one-point forms).
#[inline(always)]
fn superellipse<const DERIVS: bool>(p: f64, q: f64, e: f64) -> Se {
    se_with::<f64, DERIVS>(p, q, e, fit_dn0(e))
}
use crate::model::sign;

/// Number of parameters: ε1, ε2, a, b, c, ω (3), t (3).
pub(crate) const NPARAM: usize = 11;

/// A superquadric in the grid's normalized frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sq {
    /// (ε1, ε2).
    pub eps: [f64; 2],
    /// Semi-axes (a, b, c).
    pub size: [f64; 3],
    /// Rotation, row-major; columns are the local axes in world coordinates.
    pub r: [[f64; 3]; 3],
    /// Centre.
    pub t: [f64; 3],
}

/// Sets the shape part of `grad` (ε1, ε2, a, b, c) to `f` times ∂g/∂θ, from
/// the two superellipse levels h = S(u, v; ε2) and g = S(h, w; ε1) at the
/// normalized |coordinates| `u`, with `dg_du` = ∂g/∂uᵢ.
#[inline]
fn shape_gradient(grad: &mut [f64; NPARAM], f: f64, g: &Se, h: &Se, dg_du: [f64; 3], u: [f64; 3], s: [f64; 3]) {
    grad[0] = f * g.de;
    grad[1] = f * g.dp * h.de;
    for i in 0..3 {
        grad[2 + i] = -f * dg_du[i] * u[i] / s[i];
    }
}

/// Scratch for [`Sq::eval_block`]: the two superellipse levels of a block.
pub(crate) struct Levels {
    h: SeBlock,
    g: SeBlock,
    /// The single-precision levels before they are widened.
    h32: SeBlock<f32>,
    g32: SeBlock<f32>,
}

impl Levels {
    pub fn new() -> Levels {
        Levels {
            h: SeBlock::new(),
            g: SeBlock::new(),
            h32: SeBlock::new(),
            g32: SeBlock::new(),
        }
    }
}

/// What [`Sq::gauge_bounds`] needs of a superquadric, from [`Sq::bound_factors`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct BoundFactors {
    /// [2^(ε2/2−1), 2^(ε2/2), 2^(ε1/2−1), 2^(ε1/2)].
    pub k: [f64; 4],
    /// 1/a, 1/b, 1/c.
    pub inv_size: [f64; 3],
}

/// The radial distance at one point and, optionally, its gradient w.r.t. the
/// 11 parameters (ε1, ε2, a, b, c, ω, t).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Eval {
    pub d: f64,
    pub grad: [f64; NPARAM],
}

/// An [`Eval`] filled in by `fill`.
#[inline(always)]
fn eval_with(fill: impl FnOnce(&mut Eval)) -> Eval {
    let mut o = Eval {
        d: 0.0,
        grad: [0.0; NPARAM],
    };
    fill(&mut o);
    o
}

impl Sq {
    /// The world AABB of the oriented box (semi-axes `size`) dilated by
    /// `margin`: (lower, upper corner).
    pub fn dilated_box(&self, margin: f64) -> ([f64; 3], [f64; 3]) {
        let ext = [0, 1, 2].map(|j| (0..3).map(|i| self.r[j][i].abs() * self.size[i]).sum::<f64>() + margin);
        (
            [0, 1, 2].map(|j| self.t[j] - ext[j]),
            [0, 1, 2].map(|j| self.t[j] + ext[j]),
        )
    }

    /// Local coordinates Rᵀ(p − t).
    #[inline]
    pub fn to_local(self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.t[0], p[1] - self.t[1], p[2] - self.t[2]];
        let r = &self.r;
        [
            r[0][0] * d[0] + r[1][0] * d[1] + r[2][0] * d[2],
            r[0][1] * d[0] + r[1][1] * d[1] + r[2][1] * d[2],
            r[0][2] * d[0] + r[1][2] * d[1] + r[2][2] * d[2],
        ]
    }

    /// Column `i` of R: local axis `i` in world coordinates.
    #[inline]
    pub fn axis(&self, i: usize) -> [f64; 3] {
        [self.r[0][i], self.r[1][i], self.r[2][i]]
    }

    /// The gauge g at a local point.
    #[inline]
    pub fn gauge_local(&self, x: [f64; 3]) -> f64 {
        let u = x[0].abs() / self.size[0];
        let v = x[1].abs() / self.size[1];
        let w = x[2].abs() / self.size[2];
        let h = superellipse::<false>(u, v, self.eps[1]).s;
        superellipse::<false>(h, w, self.eps[0]).s
    }

    /// Cheap bounds lo ≤ g ≤ hi on the gauge at a local point, valid when
    /// ε1, ε2 ≤ 2 (`None` otherwise). Each level S(p, q; e) is the
    /// L_{2/e} norm of (p, q), and for 2/e ≥ 1 that norm lies between
    /// max(‖·‖∞, 2^(e/2−1)‖·‖₁) and min(‖·‖₁, 2^(e/2)‖·‖∞); S is monotone
    /// in both arguments, so the bounds nest. `f` holds the factors of
    /// [`Sq::bound_factors`]; the normalized coordinates are products with
    /// the semi-axes' reciprocals, not quotients (within an ulp of them,
    /// far inside the 10⁻⁵ the callers widen the bounds by).
    #[inline]
    pub fn gauge_bounds(&self, x: [f64; 3], f: &BoundFactors) -> (f64, f64) {
        let u = x[0].abs() * f.inv_size[0];
        let v = x[1].abs() * f.inv_size[1];
        let w = x[2].abs() * f.inv_size[2];
        let k = &f.k;
        let lo = |p: f64, q: f64, a: f64| p.max(q).max(a * (p + q));
        let hi = |p: f64, q: f64, b: f64| (p + q).min(b * p.max(q));
        let (hl, hh) = (lo(u, v, k[0]), hi(u, v, k[1]));
        (lo(hl, w, k[2]), hi(hh, w, k[3]))
    }

    /// The factors [`Sq::gauge_bounds`] needs, or `None` when ε1 or ε2 > 2.
    pub fn bound_factors(&self) -> Option<BoundFactors> {
        let [e1, e2] = self.eps;
        (e1 <= 2.0 && e2 <= 2.0).then(|| BoundFactors {
            k: [
                (e2 / 2.0 - 1.0).exp2(),
                (e2 / 2.0).exp2(),
                (e1 / 2.0 - 1.0).exp2(),
                (e1 / 2.0).exp2(),
            ],
            inv_size: self.size.map(|s| 1.0 / s),
        })
    }

    /// Radial distance d = |X|(1 − 1/g) at a world point (no gradient).
    #[inline]
    #[cfg(test)] // the solver and the gather use the block forms; tests check they agree
    pub fn distance(&self, p: [f64; 3]) -> f64 {
        self.distance_local(self.to_local(p))
    }

    /// Radial distance at a local point `x` = [`Sq::to_local`] of a world point.
    #[inline]
    #[cfg(test)] // the solver and the gather use the block forms; tests check they agree
    pub fn distance_local(&self, x: [f64; 3]) -> f64 {
        self.radial_from_gauge(x, self.gauge_local(x))
    }

    /// d = |X|(1 − 1/g) from the gauge at local `x`.
    #[inline]
    fn radial_from_gauge(&self, x: [f64; 3], g: f64) -> f64 {
        let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        if r == 0.0 || g <= 0.0 {
            return -self.size[0].min(self.size[1]).min(self.size[2]);
        }
        r * (1.0 - 1.0 / g)
    }

    /// Normalized |coordinates| (|x|/a, |y|/b, |z|/c) of a local point.
    #[inline]
    fn normalized(&self, x: [f64; 3]) -> [f64; 3] {
        let s = self.size;
        [x[0].abs() / s[0], x[1].abs() / s[1], x[2].abs() / s[2]]
    }

    /// [`Sq::distance_local`] at every point of `local` (at most [`LANES`]),
    /// with the two superellipse levels evaluated as one vector block each.
    /// `levels` is scratch, as in [`Sq::eval_block`].
    pub fn distance_local_block(&self, local: &[[f64; 3]], single: bool, levels: &mut Levels, out: &mut [f64]) {
        self.levels_block(local, false, single, levels);
        for (i, (x, o)) in local.iter().zip(out.iter_mut()).enumerate() {
            *o = self.radial_from_gauge(*x, levels.g.s[i]);
        }
    }

    /// The distance (radial, or first-order when `taubin`) at every world point
    /// of `points` (at most [`LANES`]); the same values as the one-point calls.
    /// `levels` is scratch, as in [`Sq::eval_block`].
    pub fn distance_block(
        &self,
        points: &[[f64; 3]],
        taubin: bool,
        single: bool,
        levels: &mut Levels,
        out: &mut [f64],
    ) {
        let local = self.locals_of(points);
        let local = &local[..points.len()];
        if taubin {
            self.levels_block(local, true, single, levels);
            let Levels { h, g, .. } = levels;
            for (i, (x, o)) in local.iter().zip(out.iter_mut()).enumerate() {
                *o = eval_with(|e| self.taubin_into(*x, &h.get(i), &g.get(i), 0.0, e)).d;
            }
        } else {
            self.distance_local_block(local, single, levels, out);
        }
    }

    /// [`Sq::eval`] or [`Sq::eval_taubin`] at every world point of `points`
    /// (at most [`LANES`]), with the gradient only where |d| < `clip` (zero
    /// elsewhere): the solver clips residuals at the truncation, and most of
    /// the active band lies beyond it, where the Jacobian row is zero anyway.
    ///
    /// `levels` is scratch, kept by the caller across blocks: zeroing fresh
    /// blocks for every 32 points was 3–4 % of an import (`memset`).
    pub fn eval_block(
        &self,
        points: &[[f64; 3]],
        taubin: bool,
        clip: f64,
        single: bool,
        levels: &mut Levels,
        out: &mut [Eval],
    ) {
        let local = self.locals_of(points);
        let local = &local[..points.len()];
        self.levels_block(local, true, single, levels);
        let Levels { h, g, .. } = levels;
        // In place: an `Eval` built on the stack and copied out was read back
        // with wider loads than its stores (a store-forwarding stall that
        // took two fifths of this function's time).
        for (i, (x, o)) in local.iter().zip(out.iter_mut()).enumerate() {
            let (h, g) = (h.get(i), g.get(i));
            if taubin {
                self.taubin_into(*x, &h, &g, clip, o);
            } else {
                self.radial_into(*x, &h, &g, clip, o);
            }
        }
    }

    /// [`Sq::to_local`] of each of `points` (at most [`LANES`]).
    fn locals_of(&self, points: &[[f64; 3]]) -> [[f64; 3]; LANES] {
        let mut local = [[0.0; 3]; LANES];
        for (l, p) in local.iter_mut().zip(points) {
            *l = self.to_local(*p);
        }
        local
    }

    /// Both superellipse levels h = S(u, v; ε2), g = S(h, w; ε1) over a block
    /// of local points; lanes past `local.len()` hold the unit point's values
    /// and are never read.
    ///
    /// With `single` ([`FitOptions::single_precision`](super::FitOptions)) the
    /// levels are taken in f32 and widened: eight lanes to an AVX2 vector
    /// instead of four, and shorter polynomials. The data they meet are f32
    /// (the TSDF), and the gauge's relative error of about 10⁻⁷ moves a
    /// distance by well under a thousandth of the truncation; the sums over
    /// the residuals stay f64.
    ///
    /// Written into `levels.h` and `levels.g`, their derivatives only when
    /// `derivs` (else those keep what they held): returned by value, the
    /// blocks were copied twice more.
    fn levels_block(&self, local: &[[f64; 3]], derivs: bool, single: bool, levels: &mut Levels) {
        let Levels { h, g, h32, g32 } = levels;
        if single {
            self.levels_in::<f32>(local, derivs, h32, g32);
            h32.widen_into(h, derivs);
            g32.widen_into(g, derivs);
        } else {
            self.levels_in::<f64>(local, derivs, h, g);
        }
    }

    /// [`Sq::levels_block`] in precision `R`.
    #[inline(always)]
    fn levels_in<R: Real>(&self, local: &[[f64; 3]], derivs: bool, h: &mut SeBlock<R>, g: &mut SeBlock<R>) {
        debug_assert!(local.len() <= LANES);
        let mut u = [[R::ONE; LANES]; 3];
        for (i, x) in local.iter().enumerate() {
            let n = self.normalized(*x);
            for k in 0..3 {
                u[k][i] = R::from_f64(n[k]);
            }
        }
        let [e1, e2] = self.eps;
        se_block(&u[0], &u[1], R::from_f64(e2), derivs, R::from_f64(fit_dn0(e2)), h);
        se_block(&h.s, &u[2], R::from_f64(e1), derivs, R::from_f64(fit_dn0(e1)), g);
    }

    /// Radial distance and its gradient at a world point.
    #[cfg(test)] // the solver and the gather use the block forms; tests check they agree
    pub fn eval(&self, p: [f64; 3]) -> Eval {
        let x = self.to_local(p);
        let u = self.normalized(x);
        let h = superellipse::<true>(u[0], u[1], self.eps[1]);
        let g = superellipse::<true>(h.s, u[2], self.eps[0]);
        eval_with(|o| self.radial_into(x, &h, &g, f64::INFINITY, o))
    }

    /// The radial distance at local `x` from its two levels, written into
    /// `o`, and its gradient where |d| < `clip` (zero elsewhere).
    #[inline(always)]
    fn radial_into(&self, x: [f64; 3], h: &Se, g: &Se, clip: f64, o: &mut Eval) {
        let s = self.size;
        let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
        o.grad = [0.0; NPARAM];
        if r == 0.0 || g.s <= 0.0 {
            o.d = -s[0].min(s[1]).min(s[2]);
            return;
        }
        let gs = g.s;
        let d = r * (1.0 - 1.0 / gs);
        o.d = d;
        // (NaN distances get no gradient either.)
        if d.is_nan() || d.abs() >= clip {
            return;
        }
        let u = self.normalized(x);
        let dd_dg = r / (gs * gs);
        // ∂g/∂u_i
        let dg_du = [g.dp * h.dp, g.dp * h.dq, g.dq];
        shape_gradient(&mut o.grad, dd_dg, g, h, dg_du, u, s);
        // ∇ₓd
        let gx: [f64; 3] = std::array::from_fn(|i| x[i] / r * (1.0 - 1.0 / gs) + dd_dg * dg_du[i] * sign(x[i]) / s[i]);
        self.pose_gradient(&mut o.grad, gx, x);
    }

    /// Sets the pose part of `grad` from ∇ₓd at local `x`: ∂d/∂ω = ∇ₓd × X
    /// (rotation increment) and ∂d/∂t = −R ∇ₓd.
    #[inline]
    fn pose_gradient(&self, grad: &mut [f64; NPARAM], gx: [f64; 3], x: [f64; 3]) {
        grad[5] = gx[1] * x[2] - gx[2] * x[1];
        grad[6] = gx[2] * x[0] - gx[0] * x[2];
        grad[7] = gx[0] * x[1] - gx[1] * x[0];
        for i in 0..3 {
            grad[8 + i] = -(self.r[i][0] * gx[0] + self.r[i][1] * gx[1] + self.r[i][2] * gx[2]);
        }
    }

    /// First-order (Taubin) distance d ≈ (g − 1)/|∇ₓg| and its Gauss–Newton
    /// Jacobian ∂g/∂θ / |∇ₓg|. Because g is homogeneous of degree 1, this is exact
    /// for a sphere and beside every flat face, where the radial distance
    /// overestimates by |X|/|X·n| (thin, long parts come out fat under it). The
    /// Jacobian drops the term (g − 1)·∂(1/|∇ₓg|)/∂θ, which vanishes on the
    /// surface; the solver accepts steps only on the true cost, so the
    /// approximation changes the path, not the minimum.
    #[cfg(test)] // the solver and the gather use the block forms; tests check they agree
    pub fn eval_taubin(&self, p: [f64; 3], want_grad: bool) -> Eval {
        let x = self.to_local(p);
        let u = self.normalized(x);
        let h = superellipse::<true>(u[0], u[1], self.eps[1]);
        let g = superellipse::<true>(h.s, u[2], self.eps[0]);
        let clip = if want_grad { f64::INFINITY } else { 0.0 };
        eval_with(|o| self.taubin_into(x, &h, &g, clip, o))
    }

    /// The first-order distance at local `x` from its two levels, written
    /// into `o`, and its Jacobian row where |d| < `clip` (zero elsewhere).
    #[inline(always)]
    fn taubin_into(&self, x: [f64; 3], h: &Se, g: &Se, clip: f64, o: &mut Eval) {
        let s = self.size;
        o.grad = [0.0; NPARAM];
        let dg_du = [g.dp * h.dp, g.dp * h.dq, g.dq];
        let gx: [f64; 3] = std::array::from_fn(|i| dg_du[i] * sign(x[i]) / s[i]);
        let norm = (gx[0] * gx[0] + gx[1] * gx[1] + gx[2] * gx[2]).sqrt();
        if norm.is_nan() || norm <= 0.0 || !norm.is_finite() {
            o.d = -s[0].min(s[1]).min(s[2]);
            return;
        }
        let d = (g.s - 1.0) / norm;
        o.d = d;
        // (NaN distances get no gradient either.)
        if d.is_nan() || d.abs() >= clip {
            return;
        }
        let u = self.normalized(x);
        let k = 1.0 / norm;
        shape_gradient(&mut o.grad, k, g, h, dg_du, u, s);
        self.pose_gradient(&mut o.grad, [k * gx[0], k * gx[1], k * gx[2]], x);
    }

    /// The superquadric moved by a step in the 11 parameters (rotation as a
    /// local increment R·exp([ω]×)).
    pub fn step(&self, delta: &[f64; NPARAM]) -> Sq {
        let e = rodrigues([delta[5], delta[6], delta[7]]);
        Sq {
            eps: [self.eps[0] + delta[0], self.eps[1] + delta[1]],
            size: [
                self.size[0] + delta[2],
                self.size[1] + delta[3],
                self.size[2] + delta[4],
            ],
            r: matmul(&self.r, &e),
            t: [self.t[0] + delta[8], self.t[1] + delta[9], self.t[2] + delta[10]],
        }
    }

    /// The 8 bounded coordinates (ε1, ε2, a, b, c, tx, ty, tz) as parameter slots.
    pub fn bounded(&self) -> [(usize, f64); 8] {
        [
            (0, self.eps[0]),
            (1, self.eps[1]),
            (2, self.size[0]),
            (3, self.size[1]),
            (4, self.size[2]),
            (8, self.t[0]),
            (9, self.t[1]),
            (10, self.t[2]),
        ]
    }

    /// Sets bounded parameter slot `k` (one of [`Sq::bounded`]'s) to `v`.
    pub fn set_bounded(&mut self, k: usize, v: f64) {
        match k {
            0 | 1 => self.eps[k] = v,
            2..=4 => self.size[k - 2] = v,
            8..=10 => self.t[k - 8] = v,
            _ => {}
        }
    }
}

/// exp([ω]×) by Rodrigues' formula (series near zero).
pub(crate) fn rodrigues(w: [f64; 3]) -> [[f64; 3]; 3] {
    let th2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    let th = th2.sqrt();
    let (a, b) = if th < 1e-8 {
        (1.0 - th2 / 6.0, 0.5 - th2 / 24.0)
    } else {
        (th.sin() / th, (1.0 - th.cos()) / th2)
    };
    let k = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
    let k2 = matmul(&k, &k);
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = if i == j { 1.0 } else { 0.0 } + a * k[i][j] + b * k2[i][j];
        }
    }
    out
}

/// 3×3 product.
pub(crate) fn matmul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    out
}

/// Rotation by `deg` degrees about z.
pub(crate) fn rot_z(deg: f64) -> [[f64; 3]; 3] {
    let (s, c) = deg.to_radians().sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// R with its columns cyclically shifted by `k` (MATLAB `circshift(R, [0, k])`):
/// new column (j + k) mod 3 = old column j.
pub(crate) fn circshift_cols(r: &[[f64; 3]; 3], k: usize) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for row in 0..3 {
        for j in 0..3 {
            out[row][(j + k) % 3] = r[row][j];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_sq() -> Sq {
        Sq {
            eps: [0.7, 1.3],
            size: [0.3, 0.2, 0.4],
            r: crate::model::rotation_matrix([0.3, -0.5, 1.1]),
            t: [0.05, -0.1, 0.2],
        }
    }

    #[test]
    fn analytic_gradient_matches_central_differences() {
        let mut rng = 0x1234_5678_u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..40 {
            let mut sq = sample_sq();
            sq.eps = [0.2 + 1.7 * next(), 0.2 + 1.7 * next()];
            let p = [next() - 0.5, next() - 0.5, next() - 0.5];
            let e = sq.eval(p);
            assert!((e.d - sq.distance(p)).abs() < 1e-12);
            for k in 0..NPARAM {
                let h = 1e-6;
                let mut dp = [0.0; NPARAM];
                dp[k] = h;
                let mut dm = [0.0; NPARAM];
                dm[k] = -h;
                let fd = (sq.step(&dp).distance(p) - sq.step(&dm).distance(p)) / (2.0 * h);
                let tol = 1e-5 * (1.0 + fd.abs());
                assert!(
                    (fd - e.grad[k]).abs() < tol,
                    "case {case} param {k}: analytic {} vs fd {fd}",
                    e.grad[k]
                );
            }
        }
    }

    /// A lane of [`se_block`] gives the scalar kernel's bits, in both
    /// precisions, for values and derivatives, zeros and ties included; so do
    /// the block evaluations of [`Sq`] against the one-point calls; and a
    /// clipped block gives the same distances, with the gradient only inside
    /// the clip.
    #[test]
    fn blocks_give_the_scalar_bits() {
        fn lanes_agree<R: crate::model::fastmath::Real + std::fmt::Debug>(
            p: &[R; LANES],
            q: &[R; LANES],
            e: R,
            dn0: R,
            bits: impl Fn(R) -> u64,
            round: usize,
        ) {
            for derivs in [false, true] {
                let mut out = SeBlock::<R>::new();
                se_block(p, q, e, derivs, dn0, &mut out);
                for i in 0..LANES {
                    let b = out.get(i);
                    let s = if derivs {
                        se_with::<R, true>(p[i], q[i], e, dn0)
                    } else {
                        se_with::<R, false>(p[i], q[i], e, dn0)
                    };
                    let n = if derivs { 4 } else { 1 };
                    let v = |x: Se<R>| [x.s, x.dp, x.dq, x.de].map(&bits)[..n].to_vec();
                    assert_eq!(v(b), v(s), "round {round} lane {i}: {b:?} vs {s:?}");
                }
            }
        }
        let mut state = 3u64;
        let mut next = || crate::testing::lcg(&mut state);
        // Scratch kept across every block, as the solver's cost pass keeps
        // it: blocks of other sizes and the other distance leave stale lanes.
        let mut kept = Levels::new();
        for round in 0..200 {
            let e = 0.05 + 3.0 * next();
            let mut p = [0.0; LANES];
            let mut q = [0.0; LANES];
            for i in 0..LANES {
                p[i] = if i % 7 == 0 { 0.0 } else { 3.0 * next() };
                q[i] = match i % 5 {
                    0 => 0.0,
                    1 => p[i],
                    _ => 3.0 * next(),
                };
            }
            lanes_agree(&p, &q, e, fit_dn0(e), f64::to_bits, round);
            lanes_agree(
                &p.map(|v| v as f32),
                &q.map(|v| v as f32),
                e as f32,
                fit_dn0(e) as f32,
                |v| f32::to_bits(v) as u64,
                round,
            );
            let mut sq = sample_sq();
            sq.eps = [0.1 + 1.9 * next(), 0.1 + 1.9 * next()];
            let pts: Vec<[f64; 3]> = (0..LANES - round % 3)
                .map(|_| [next() - 0.5, next() - 0.5, next() - 0.5])
                .collect();
            for taubin in [false, true] {
                let mut d = [0.0; LANES];
                sq.distance_block(&pts, taubin, false, &mut kept, &mut d);
                let mut ev = [Eval {
                    d: 0.0,
                    grad: [0.0; NPARAM],
                }; LANES];
                sq.eval_block(&pts, taubin, f64::INFINITY, false, &mut Levels::new(), &mut ev);
                // The single-precision levels: the same formulas, within f32's
                // rounding of the double-precision values.
                let mut d32 = [0.0; LANES];
                sq.distance_block(&pts, taubin, true, &mut kept, &mut d32);
                let mut ev32 = ev;
                sq.eval_block(&pts, taubin, f64::INFINITY, true, &mut Levels::new(), &mut ev32);
                for (i, p) in pts.iter().enumerate() {
                    let one = if taubin { sq.eval_taubin(*p, true) } else { sq.eval(*p) };
                    let d1 = if taubin {
                        sq.eval_taubin(*p, false).d
                    } else {
                        sq.distance(*p)
                    };
                    assert_eq!(d[i].to_bits(), d1.to_bits());
                    assert_eq!(ev[i].d.to_bits(), one.d.to_bits());
                    assert_eq!(ev[i].grad.map(f64::to_bits), one.grad.map(f64::to_bits));
                    let near = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (1.0 + b.abs());
                    assert!(near(d32[i], d[i]) && near(ev32[i].d, d[i]), "{} vs {}", d32[i], d[i]);
                    for k in 0..NPARAM {
                        assert!(
                            near(ev32[i].grad[k], ev[i].grad[k]),
                            "param {k}: {} vs {}",
                            ev32[i].grad[k],
                            ev[i].grad[k]
                        );
                    }
                }
                let clip = 0.1;
                let mut clipped = ev;
                sq.eval_block(&pts, taubin, clip, false, &mut Levels::new(), &mut clipped);
                let mut inside = 0;
                for i in 0..pts.len() {
                    assert_eq!(clipped[i].d.to_bits(), ev[i].d.to_bits());
                    if ev[i].d.abs() < clip {
                        inside += 1;
                        assert_eq!(clipped[i].grad.map(f64::to_bits), ev[i].grad.map(f64::to_bits));
                    } else {
                        assert!(clipped[i].grad.iter().all(|&g| g == 0.0));
                    }
                }
                assert!(round > 2 || inside > 0, "no lane inside the clip");
            }
        }
    }

    #[test]
    fn gauge_bounds_enclose_the_gauge() {
        let mut state = 7u64;
        let mut next = || crate::testing::lcg(&mut state);
        for _ in 0..2000 {
            let sq = Sq {
                eps: [0.01 + 1.99 * next(), 0.01 + 1.99 * next()],
                size: [0.1 + next(), 0.1 + next(), 0.1 + next()],
                r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                t: [0.0; 3],
            };
            let k = sq.bound_factors().unwrap();
            let x = [4.0 * next() - 2.0, 4.0 * next() - 2.0, 4.0 * next() - 2.0];
            let g = sq.gauge_local(x);
            let (lo, hi) = sq.gauge_bounds(x, &k);
            // The gather's skip allows 10⁻⁵ (for the single-precision levels).
            assert!(
                lo <= g * (1.0 + 1e-12) && g <= hi * (1.0 + 1e-12),
                "{lo} {g} {hi} {sq:?} {x:?}"
            );
        }
        let star = Sq {
            eps: [1.0, 2.5],
            ..sample_sq()
        };
        assert!(star.bound_factors().is_none());
    }

    #[test]
    fn radial_distance_is_zero_on_surface_and_matches_primitive() {
        let sq = sample_sq();
        // A point on the local x axis at distance a is on the surface.
        let p = sq.axis(0);
        let on = [sq.t[0] + 0.3 * p[0], sq.t[1] + 0.3 * p[1], sq.t[2] + 0.3 * p[2]];
        assert!(sq.distance(on).abs() < 1e-12);
        let rot = crate::model::euler_from_matrix(&sq.r);
        let prim = crate::model::Primitive::new(
            crate::model::PrimType::Superquadric,
            [0.3, 0.2, 0.4],
            [0.7, 1.3],
            [0.05, -0.1, 0.2],
            [rot[0] as f32, rot[1] as f32, rot[2] as f32],
        )
        .unwrap();
        let q = [0.2, 0.1, -0.15];
        assert!((prim.radial_distance_world(q) - sq.distance(q)).abs() < 1e-5);
    }
}
