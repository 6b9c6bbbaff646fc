//! The gauge of each type (spec §5): inside g < 1, surface g = 1, g homogeneous
//! of degree 1. Computed in f64 and arranged so that small exponents (2/ε large)
//! never overflow.

use super::primitive::{ExponentClass, PrimType, Primitive};

/// How a 2-argument gauge combines its arguments (spec §5.1, §5.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Combine {
    /// max(|x|, |y|): the exact rectangle / prism (Low class).
    Max,
    /// (|x|^(2/ε) + |y|^(2/ε))^(ε/2): the superellipse with exponent ε.
    Super(f64),
}

impl Combine {
    /// The combination rule for an exponent of a matched type's class.
    pub fn for_class(class: ExponentClass, eps: f64) -> Combine {
        match class {
            ExponentClass::Low => Combine::Max,
            _ => Combine::Super(eps),
        }
    }
    /// Evaluates the 2-argument gauge.
    #[inline]
    pub fn eval(self, x: f64, y: f64) -> f64 {
        let (x, y) = (x.abs(), y.abs());
        match self {
            Combine::Max => x.max(y),
            Combine::Super(eps) => superellipse(x, y, eps),
        }
    }
}

/// (|x|^(2/ε) + |y|^(2/ε))^(ε/2), evaluated as m·(1 + (n/m)^(2/ε))^(ε/2) with
/// m = max, n = min, so that it cannot overflow for small ε.
#[inline]
pub fn superellipse(x: f64, y: f64, eps: f64) -> f64 {
    let (x, y) = (x.abs(), y.abs());
    let (m, n) = if x >= y { (x, y) } else { (y, x) };
    if m == 0.0 {
        return 0.0;
    }
    let r = n / m;
    if r == 0.0 {
        return m;
    }
    m * (1.0 + r.powf(2.0 / eps)).powf(eps / 2.0)
}

/// The two combination rules of a primitive: (profile in x-y, combination with z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gauge {
    /// h(u, v), the x-y profile (ε2).
    pub profile: Combine,
    /// g(h, w), the combination with z (ε1).
    pub meridian: Combine,
}

impl Gauge {
    /// The gauge of a type with exponents (ε1, ε2). Type 0 uses the superellipse
    /// formula for both, whatever the exponents (spec §5.4).
    pub fn new(kind: PrimType, eps: [f32; 2]) -> Gauge {
        Gauge::with_exponents(kind, [eps[0] as f64, eps[1] as f64])
    }
    /// [`Gauge::new`] with f64 exponents, as a solver holds them between
    /// records (no rounding to the record's f32).
    pub fn with_exponents(kind: PrimType, eps: [f64; 2]) -> Gauge {
        let [e1, e2] = eps;
        match kind.classes() {
            None => Gauge {
                profile: Combine::Super(e2),
                meridian: Combine::Super(e1),
            },
            Some((c1, c2)) => Gauge {
                profile: Combine::for_class(c2, e2),
                meridian: Combine::for_class(c1, e1),
            },
        }
    }
    /// g(u, v, w) at normalized local coordinates u = x/a, v = y/b, w = z/c.
    #[inline]
    pub fn eval(&self, u: [f64; 3]) -> f64 {
        let h = self.profile.eval(u[0], u[1]);
        self.meridian.eval(h, u[2])
    }
}

impl Primitive {
    /// The gauge rules of this primitive.
    pub fn gauge_rules(&self) -> Gauge {
        Gauge::new(self.kind(), self.eps())
    }
    /// g at a point in the primitive's local frame, in model units (after
    /// undoing T and R, before dividing by a, b, c).
    pub fn gauge_local(&self, p: [f64; 3]) -> f64 {
        let s = self.size();
        self.gauge_rules()
            .eval([p[0] / s[0] as f64, p[1] / s[1] as f64, p[2] / s[2] as f64])
    }
    /// g at a world point.
    pub fn gauge_world(&self, p: [f64; 3]) -> f64 {
        self.gauge_local(self.pose().to_local(p))
    }
    /// Inside test at a world point: g < 1 (spec §5).
    pub fn contains(&self, p: [f64; 3]) -> bool {
        self.gauge_world(p) < 1.0
    }
    /// Signed radial distance at a local point in model units:
    /// |p|·(1 − 1/g(p)), negative inside (spec §5.6). At the centre it is
    /// −min(a, b, c), the limit along the shortest axis.
    pub fn radial_distance_local(&self, p: [f64; 3]) -> f64 {
        let norm = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let g = self.gauge_local(p);
        if g <= 0.0 || norm == 0.0 {
            let s = self.size();
            return -(s[0].min(s[1]).min(s[2]) as f64);
        }
        norm * (1.0 - 1.0 / g)
    }
    /// Signed radial distance at a world point.
    pub fn radial_distance_world(&self, p: [f64; 3]) -> f64 {
        self.radial_distance_local(self.pose().to_local(p))
    }
}
