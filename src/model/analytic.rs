//! Closed forms of the shapes (spec §5): gradients of the gauge and of the
//! signed radial distance, the polar (parametric) forms, profile areas and
//! volumes through the Gamma and Beta functions.
//!
//! Everything here is f64 and exact up to rounding, so tests can compare a
//! tessellation or a Monte Carlo estimate against it.

use super::kernel::{se_block, superellipse, SeBlock, LANES};
use super::primitive::Primitive;
use super::shape::{Combine, Gauge};

/// Γ(x) (`libm::tgamma`).
fn gamma(x: f64) -> f64 {
    libm::tgamma(x)
}

/// The Beta function B(x, y) = Γ(x)Γ(y)/Γ(x+y), computed through `lgamma` so
/// that large arguments cannot overflow (all arguments here are positive).
pub fn beta(x: f64, y: f64) -> f64 {
    (libm::lgamma(x) + libm::lgamma(y) - libm::lgamma(x + y)).exp()
}

/// Area of the unit superellipse |x|^(2/ε) + |y|^(2/ε) ≤ 1:
/// 4·Γ(1+ε/2)²/Γ(1+ε) (π at ε = 1, 2 at ε = 2, → 4 as ε → 0).
pub fn superellipse_area(eps: f64) -> f64 {
    let g = gamma(1.0 + eps / 2.0);
    4.0 * g * g / gamma(1.0 + eps)
}

/// ∫₋₁¹ (1 − |w|^(2/ε))^ε dw = ε·B(ε/2, ε + 1): the height integral of a
/// Round or Star combination (4/3 at ε = 1, → 2 as ε → 0).
pub fn meridian_integral(eps: f64) -> f64 {
    eps * beta(eps / 2.0, eps + 1.0)
}

impl Combine {
    /// Area of the unit set {combine(x, y) ≤ 1}: 4 for [`Combine::Max`], the
    /// superellipse area otherwise.
    pub fn unit_area(self) -> f64 {
        match self {
            Combine::Max => 4.0,
            Combine::Super(e) => superellipse_area(e),
        }
    }
    /// ∫₋₁¹ r(w)² dw where r(w) is the largest r with combine(r, w) ≤ 1: the
    /// factor a gauge's z combination contributes to the volume (2 for
    /// [`Combine::Max`], ε·B(ε/2, ε+1) otherwise).
    pub fn height_integral(self) -> f64 {
        match self {
            Combine::Max => 2.0,
            Combine::Super(e) => meridian_integral(e),
        }
    }
    /// The gradient (∂/∂x, ∂/∂y) of the 2-argument gauge at (x, y).
    ///
    /// For [`Combine::Max`] it is the unit vector of the larger coordinate
    /// (ties pick x: a subgradient). For the superellipse it is
    /// sign(x)·(|x|/f)^(2/ε − 1) (and the same in y), written as a ratio to
    /// f so that it cannot overflow; on an axis where the exponent 2/ε − 1 is
    /// negative (ε > 2, a cusp) the component is infinite in the limit and 0
    /// is returned, the symmetric subgradient.
    pub fn gradient(self, x: f64, y: f64) -> [f64; 2] {
        match self {
            Combine::Max => {
                if x.abs() >= y.abs() {
                    [sign(x), 0.0]
                } else {
                    [0.0, sign(y)]
                }
            }
            Combine::Super(eps) => {
                let f = self.eval(x, y);
                if f == 0.0 {
                    return [0.0, 0.0];
                }
                let k = 2.0 / eps - 1.0;
                let part = |t: f64| {
                    if t == 0.0 {
                        0.0
                    } else {
                        sign(t) * (t.abs() / f).powf(k)
                    }
                };
                [part(x), part(y)]
            }
        }
    }
    /// The value and the gradient at once: `(f, [∂f/∂x, ∂f/∂y])`, equal to
    /// [`Combine::eval`] and [`Combine::gradient`] up to rounding.
    #[inline]
    pub fn eval_gradient(self, x: f64, y: f64) -> (f64, [f64; 2]) {
        let (f, g, _) = self.eval_gradient_eps(x, y);
        (f, g)
    }

    /// [`Combine::eval_gradient`] with ∂f/∂ε as well (0 for the exact max).
    ///
    /// How: the superellipse kernel (`model::kernel`, branch-free ln and exp
    /// of our own): with m = max, n = min of |x|, |y|, ρ = (n/m)^(2/ε) and
    /// L = ln(1 + ρ): f = m·e^(εL/2), ∂f/∂m = f/(m(1 + ρ)), ∂f/∂n = ρf/(n(1 + ρ))
    /// and ∂f/∂ε from the entropy form, finite as ρ → 0; two logarithms and two
    /// exponentials where the separate calls take eight powers. On an axis
    /// (n = 0) ∂f/∂n is 0, the symmetric subgradient where ε ≥ 2 makes a
    /// corner or a cusp. The crate's block form (`Gauge::levels_block`) gives
    /// the same bits for a block of points.
    #[inline]
    pub fn eval_gradient_eps(self, x: f64, y: f64) -> (f64, [f64; 2], f64) {
        match self {
            Combine::Max => {
                let (f, [dx, dy]) = max_level(x.abs(), y.abs());
                (f, [sign(x) * dx, sign(y) * dy], 0.0)
            }
            Combine::Super(eps) => {
                let se = superellipse::<f64, true>(x.abs(), y.abs(), eps, 0.0);
                (se.s, [sign(x) * se.dp, sign(y) * se.dq], se.de)
            }
        }
    }
    /// ρ(ω) = 1 / combine(cos ω, sin ω): the polar radius of the unit curve.
    pub fn polar_radius(self, omega: f64) -> f64 {
        1.0 / self.eval(omega.cos(), omega.sin())
    }
}

/// max(p, q) for p, q ≥ 0 and its gradient: the unit vector of the larger
/// (ties pick p, a subgradient).
#[inline(always)]
fn max_level(p: f64, q: f64) -> (f64, [f64; 2]) {
    if p >= q {
        (p, [1.0, 0.0])
    } else {
        (q, [0.0, 1.0])
    }
}

/// One combination over a block of non-negative arguments, its derivatives
/// only when `derivs`.
fn combine_block(c: Combine, p: &[f64; LANES], q: &[f64; LANES], derivs: bool, out: &mut SeBlock) {
    match c {
        Combine::Max => {
            for i in 0..LANES {
                let (f, [dp, dq]) = max_level(p[i], q[i]);
                (out.s[i], out.dp[i], out.dq[i], out.de[i]) = (f, dp, dq, 0.0);
            }
        }
        Combine::Super(e) => se_block(p, q, e, derivs, 0.0, out),
    }
}

/// The absolute values of a block of points, one array per coordinate;
/// unused lanes hold the unit point (never read).
fn abs_block(u: &[[f64; 3]]) -> [[f64; LANES]; 3] {
    let mut abs = [[1.0; LANES]; 3];
    for (i, p) in u.iter().enumerate() {
        for k in 0..3 {
            abs[k][i] = p[k].abs();
        }
    }
    abs
}

/// The profile's level at a point: (h, [∂h/∂u, ∂h/∂v], ∂h/∂ε2).
pub(crate) type ProfileLevel = (f64, [f64; 2], f64);
/// The gauge's level at a point: (g, ∇ᵤg, [∂g/∂ε1, ∂g/∂ε2]).
pub(crate) type GaugeLevel = (f64, [f64; 3], [f64; 2]);

/// The two gauge levels over a block ([`Gauge::levels_block`]).
pub(crate) struct LevelsBlock {
    h: SeBlock,
    g: SeBlock,
    /// sign(u), sign(v), sign(w) per lane.
    signs: [[f64; LANES]; 3],
}

impl LevelsBlock {
    /// (h, [∂h/∂u, ∂h/∂v], ∂h/∂ε2) of lane `i`, as
    /// [`Combine::eval_gradient_eps`] of the profile.
    #[inline]
    pub fn profile_level(&self, i: usize) -> ProfileLevel {
        let h = self.h.get(i);
        (h.s, [self.signs[0][i] * h.dp, self.signs[1][i] * h.dq], h.de)
    }
    /// [`Gauge::eval_gradient_eps`] of lane `i`.
    #[inline]
    pub fn level(&self, i: usize) -> GaugeLevel {
        let (h, [hu, hv], he) = self.profile_level(i);
        let g = self.g.get(i);
        let (gh, gw) = (sign(h) * g.dp, self.signs[2][i] * g.dq);
        (g.s, [gh * hu, gh * hv, gw], [g.de, gh * he])
    }
}

/// sign(t) with sign(0) = 0: the symmetric subgradient of |t|
/// (`f64::signum` gives 1 at +0).
#[inline]
pub(crate) fn sign(t: f64) -> f64 {
    if t > 0.0 {
        1.0
    } else if t < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl Gauge {
    /// ∇g at normalized coordinates (u, v, w), by the chain rule
    /// ∇g = (g_h·∇h, g_w).
    pub fn gradient(&self, u: [f64; 3]) -> [f64; 3] {
        let h = self.profile.eval(u[0], u[1]);
        let [hu, hv] = self.profile.gradient(u[0], u[1]);
        let [gh, gw] = self.meridian.gradient(h, u[2]);
        [gh * hu, gh * hv, gw]
    }
    /// g and ∇g at once ([`Combine::eval_gradient`] for both levels).
    #[inline]
    pub fn eval_gradient(&self, u: [f64; 3]) -> (f64, [f64; 3]) {
        let (g, gu, _) = self.eval_gradient_eps(u);
        (g, gu)
    }
    /// [`Gauge::eval_gradient`] with (∂g/∂ε1, ∂g/∂ε2) as well
    /// ([`Combine::eval_gradient_eps`] for both levels; 0 for an exact max).
    #[inline]
    pub fn eval_gradient_eps(&self, u: [f64; 3]) -> (f64, [f64; 3], [f64; 2]) {
        self.levels(u).1
    }
    /// The profile's level (h, [∂h/∂u, ∂h/∂v], ∂h/∂ε2) and
    /// [`Gauge::eval_gradient_eps`] at once.
    #[inline]
    pub(crate) fn levels(&self, u: [f64; 3]) -> (ProfileLevel, GaugeLevel) {
        let profile = self.profile.eval_gradient_eps(u[0], u[1]);
        let (h, [hu, hv], he) = profile;
        let (g, [gh, gw], ge) = self.meridian.eval_gradient_eps(h, u[2]);
        (profile, (g, [gh * hu, gh * hv, gw], [ge, gh * he]))
    }
    /// Both levels of the gauge with their derivatives over a block of at
    /// most [`LANES`] normalized points `u`: lane i holds, with signs,
    /// `profile_level(i)` = (h, [∂h/∂u, ∂h/∂v], ∂h/∂ε2) and `level(i)` =
    /// [`Gauge::eval_gradient_eps`] at `u[i]`, bit for bit.
    pub(crate) fn levels_block(&self, u: &[[f64; 3]]) -> LevelsBlock {
        debug_assert!(u.len() <= LANES);
        let abs = abs_block(u);
        let mut signs = [[0.0; LANES]; 3];
        for (i, p) in u.iter().enumerate() {
            for k in 0..3 {
                signs[k][i] = sign(p[k]);
            }
        }
        let mut h = SeBlock::new();
        combine_block(self.profile, &abs[0], &abs[1], true, &mut h);
        let mut g = SeBlock::new();
        combine_block(self.meridian, &h.s, &abs[2], true, &mut g);
        LevelsBlock { h, g, signs }
    }
    /// g over a block of at most [`LANES`] normalized points `u`, by the
    /// superellipse kernel (its ln and exp, no derivatives): lane i is
    /// [`Gauge::eval`]`(u[i])` (which takes `powf`) to within a relative
    /// 10⁻¹² or so, a few ulp per level, not bit for bit. For tests that
    /// only need to know on which side of a level a point lies, away from
    /// it ([`crate::fit::prune`]'s screened inside test).
    pub(crate) fn values_block(&self, u: &[[f64; 3]]) -> [f64; LANES] {
        debug_assert!(u.len() <= LANES);
        let abs = abs_block(u);
        let mut h = SeBlock::new();
        combine_block(self.profile, &abs[0], &abs[1], false, &mut h);
        let mut g = SeBlock::new();
        combine_block(self.meridian, &h.s, &abs[2], false, &mut g);
        g.s
    }
    /// ρ(ω) = 1 / h(cos ω, sin ω), the polar radius of the x-y profile (spec §5.5).
    pub fn profile_radius(&self, omega: f64) -> f64 {
        self.profile.polar_radius(omega)
    }
    /// τ(η) = 1 / g(|cos η|, sin η), the polar radius of the meridian,
    /// η ∈ [−π/2, π/2] (spec §5.5).
    pub fn meridian_radius(&self, eta: f64) -> f64 {
        1.0 / self.meridian.eval(eta.cos().abs(), eta.sin())
    }
    /// The surface point (u, v, w) = (τ cos η · ρ cos ω, τ cos η · ρ sin ω, τ sin η)
    /// in normalized coordinates (spec §5.5). g = 1 there up to rounding.
    pub fn polar_point(&self, omega: f64, eta: f64) -> [f64; 3] {
        let rho = self.profile_radius(omega);
        let tau = self.meridian_radius(eta);
        let r = tau * eta.cos();
        [r * rho * omega.cos(), r * rho * omega.sin(), tau * eta.sin()]
    }
    /// Volume of {g ≤ 1} in normalized coordinates: profile area × height integral.
    pub fn unit_volume(&self) -> f64 {
        self.profile.unit_area() * self.meridian.height_integral()
    }
}

impl Primitive {
    /// Area of the x-y profile h ≤ 1 in model units: a·b times 4 (Rect) or
    /// 4·Γ(1+ε2/2)²/Γ(1+ε2) (superellipse).
    pub fn profile_area(&self) -> f64 {
        let s = self.size();
        s[0] as f64 * s[1] as f64 * self.gauge_rules().profile.unit_area()
    }
    /// The closed-form volume of the primitive: Prism types 2c·A; Round and
    /// Star types A·c·ε1·B(ε1/2, ε1+1), where A is [`Primitive::profile_area`].
    /// For the raw superquadric this equals 2abc·ε1·ε2·B(ε1/2+1, ε1)·B(ε2/2, ε2/2).
    pub fn volume(&self) -> f64 {
        let s = self.size();
        s[0] as f64 * s[1] as f64 * s[2] as f64 * self.gauge_rules().unit_volume()
    }
    /// ∇g at a local point in model units: (g_u/a, g_v/b, g_w/c).
    pub fn gauge_gradient_local(&self, p: [f64; 3]) -> [f64; 3] {
        let s = self.size().map(|v| v as f64);
        let u = [p[0] / s[0], p[1] / s[1], p[2] / s[2]];
        let g = self.gauge_rules().gradient(u);
        [g[0] / s[0], g[1] / s[1], g[2] / s[2]]
    }
    /// The analytic gradient of [`Primitive::radial_distance_local`]
    /// d(p) = |p|·(1 − 1/g(p)):
    /// ∇d = (p/|p|)·(1 − 1/g) + |p|·∇g/g². Zero at the centre, where d is
    /// not differentiable.
    pub fn radial_distance_gradient_local(&self, p: [f64; 3]) -> [f64; 3] {
        let norm = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let g = self.gauge_local(p);
        if norm == 0.0 || g <= 0.0 {
            return [0.0; 3];
        }
        let dg = self.gauge_gradient_local(p);
        let a = (1.0 - 1.0 / g) / norm;
        let b = norm / (g * g);
        [a * p[0] + b * dg[0], a * p[1] + b * dg[1], a * p[2] + b * dg[2]]
    }
    /// The gradient of [`Primitive::radial_distance_world`] at a world point
    /// (the local gradient rotated by R).
    pub fn radial_distance_gradient_world(&self, p: [f64; 3]) -> [f64; 3] {
        let pose = self.pose();
        pose.rotate(self.radial_distance_gradient_local(pose.to_local(p)))
    }
}
