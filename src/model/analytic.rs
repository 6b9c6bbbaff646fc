//! Closed forms of the shapes (spec §5): gradients of the gauge and of the
//! signed radial distance, the polar (parametric) forms, profile areas and
//! volumes through the Gamma and Beta functions.
//!
//! Everything here is f64 and exact up to rounding, so tests can compare a
//! tessellation or a Monte Carlo estimate against it.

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
    /// How: with m = max, n = min of |x|, |y|, r = n/m, ρ = r^(2/ε) and
    /// L = ln(1 + ρ): f = m·e^(εL/2), ∂f/∂m = (m/f)^(2/ε−1) = e^((ε/2−1)L),
    /// ∂f/∂n = ∂f/∂m · ρ/r, and ∂f/∂ε = (f/2)·(L − β ln ρ) with
    /// β = ρ/(1 + ρ) (the entropy form, finite as ρ → 0); two logarithms and
    /// three exponentials where the separate calls take eight powers.
    #[inline]
    pub fn eval_gradient_eps(self, x: f64, y: f64) -> (f64, [f64; 2], f64) {
        let Combine::Super(eps) = self else {
            return (self.eval(x, y), self.gradient(x, y), 0.0);
        };
        let (ax, ay) = (x.abs(), y.abs());
        let swap = ay > ax;
        let (m, n) = if swap { (ay, ax) } else { (ax, ay) };
        if m == 0.0 {
            return (0.0, [0.0, 0.0], 0.0);
        }
        let (f, dm, dn, de) = if n == 0.0 {
            (m, 1.0, 0.0, 0.0)
        } else {
            let r = n / m;
            let ln_rho = 2.0 / eps * r.ln();
            let rho = ln_rho.exp();
            let l = (1.0 + rho).ln();
            let dm = ((0.5 * eps - 1.0) * l).exp();
            let f = m * (0.5 * eps * l).exp();
            let beta = rho / (1.0 + rho);
            (f, dm, dm * rho / r, 0.5 * f * (l - beta * ln_rho))
        };
        let (gx, gy) = if swap { (dn, dm) } else { (dm, dn) };
        (f, [sign(x) * gx, sign(y) * gy], de)
    }
    /// ρ(ω) = 1 / combine(cos ω, sin ω): the polar radius of the unit curve.
    pub fn polar_radius(self, omega: f64) -> f64 {
        1.0 / self.eval(omega.cos(), omega.sin())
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
        let (h, [hu, hv], he) = self.profile.eval_gradient_eps(u[0], u[1]);
        let (g, [gh, gw], ge) = self.meridian.eval_gradient_eps(h, u[2]);
        (g, [gh * hu, gh * hv, gw], [ge, gh * he])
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
