//! Sampling of the two plane curves a primitive is built from: the x-y
//! profile h(u, v) = 1 (a closed loop) and the meridian g(r, w) = 1, r ≥ 0
//! (from the bottom pole to the top pole).
//!
//! A superellipse arc is sampled by arc length (or, under a tolerance, by
//! equal chord error) measured in model units, with the axis tips and the
//! diagonal point as fixed vertices, so neither small nor large exponents
//! cluster samples. The arc is first evaluated densely with the classical
//! parametrisation (cos^ε θ, sin^ε θ), which puts its dense points where the
//! curve bends at every ε, and each output sample is a point of the dense
//! polyline pushed radially onto the exact curve.

use crate::model::superellipse;
use crate::model::Combine;

/// Dense points per half arc (tip to diagonal).
const DENSE: usize = 512;

/// Relative area error the equal-area segments of a curve aim at, at 64
/// segments (see `Curves::counts`).
const AREA_ERROR: f64 = 0.003;

/// Placement weights (arc length, ∫√κ ds, ∫κ^⅓ ds).
type Weights = (f64, f64, f64);

/// One sample of a plane curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sample {
    /// The point, in normalized coordinates (the curve is {combine = 1}).
    pub p: [f64; 2],
    /// Outward normal direction (not unit) on the side toward the previous sample.
    pub before: [f64; 2],
    /// Outward normal direction on the side toward the next sample.
    pub after: [f64; 2],
    /// True when `before` and `after` differ: a sharp feature.
    pub crease: bool,
}

impl Sample {
    fn smooth(p: [f64; 2], n: [f64; 2]) -> Sample {
        Sample {
            p,
            before: n,
            after: n,
            crease: false,
        }
    }
}

/// How segments are counted on a curve.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Density {
    /// A total number of segments for the whole curve, shared among its
    /// pieces by arc length.
    Segments(u32),
    /// The largest chord error (sagitta) in model units.
    Tolerance(f64),
}

/// The dense polyline of a half arc from the tip (1, 0) to the diagonal
/// point, in the frame where x is scaled by `sx` and y by `sy`.
#[derive(Debug, Default)]
pub(crate) struct Dense {
    pts: Vec<[f64; 2]>,
    /// Cumulative arc length (model units), one per point.
    len: Vec<f64>,
    /// Cumulative ∫√κ ds: Σ √(chord · turning). Equal steps of it give equal
    /// chord errors (sagitta ≈ κ·l²/8).
    cost: Vec<f64>,
    /// Cumulative ∫κ^⅓ ds: Σ ∛(chord² · turning). Equal steps of it give
    /// equal area errors (≈ κ·l³/12 per chord).
    areal: Vec<f64>,
    /// Area between the origin and the half arc (model units²).
    area: f64,
    /// Largest model-unit distance of a dense point from the origin.
    pub max_radius: f64,
}

impl Dense {
    /// Total arc length.
    pub fn length(&self) -> f64 {
        self.len.last().copied().unwrap_or(0.0)
    }
    /// Total ∫√κ ds.
    pub fn cost(&self) -> f64 {
        self.cost.last().copied().unwrap_or(0.0)
    }
    /// Total ∫κ^⅓ ds.
    pub fn areal(&self) -> f64 {
        self.areal.last().copied().unwrap_or(0.0)
    }
    fn fill(&mut self, eps: f64, sx: f64, sy: f64) {
        self.pts.clear();
        self.len.clear();
        self.cost.clear();
        self.areal.clear();
        let quarter = std::f64::consts::FRAC_PI_4;
        for i in 0..=DENSE {
            let p = if i == 0 {
                [1.0, 0.0]
            } else if i == DENSE {
                let d = diagonal(eps);
                [d, d]
            } else {
                let t = quarter * i as f64 / DENSE as f64;
                [t.cos().powf(eps), t.sin().powf(eps)]
            };
            self.pts.push(p);
        }
        self.max_radius = 0.0;
        // Chord lengths (model units) and the turning angle between each
        // chord and the next.
        let mut prev_dir: Option<[f64; 2]> = None;
        let mut chords: Vec<(f64, f64)> = Vec::new();
        for w in self.pts.windows(2) {
            let d = [(w[1][0] - w[0][0]) * sx, (w[1][1] - w[0][1]) * sy];
            let l = d[0].hypot(d[1]);
            let dir = if l > 0.0 { [d[0] / l, d[1] / l] } else { [0.0, 0.0] };
            if let (Some(pd), Some(last)) = (prev_dir, chords.last_mut()) {
                last.1 = (pd[0] * dir[1] - pd[1] * dir[0])
                    .atan2(pd[0] * dir[0] + pd[1] * dir[1])
                    .abs();
            }
            chords.push((l, 0.0));
            prev_dir = Some(dir);
        }
        let (mut total, mut cost, mut areal, mut turn_in) = (0.0, 0.0, 0.0, 0.0);
        self.len.push(0.0);
        self.cost.push(0.0);
        self.areal.push(0.0);
        for &(l, turn_out) in &chords {
            // A chord owns half of the turning at each of its ends; its
            // sagitta is about l·turning/8, so √(l·turning) measures how many
            // segments it needs (the ∫√κ ds of error equidistribution).
            total += l;
            let turn = 0.5 * (turn_in + turn_out);
            cost += (l * turn).sqrt();
            areal += (l * l * turn).cbrt();
            turn_in = turn_out;
            self.len.push(total);
            self.cost.push(cost);
            self.areal.push(areal);
        }
        self.area = 0.5
            * sx
            * sy
            * self
                .pts
                .windows(2)
                .map(|w| w[0][0] * w[1][1] - w[1][0] * w[0][1])
                .sum::<f64>();
        for p in &self.pts {
            let r = (p[0] * sx).hypot(p[1] * sy);
            self.max_radius = self.max_radius.max(r);
        }
    }
    /// Appends `n − 1` interior samples between the tip and the diagonal,
    /// at equal steps of the key `wl·length + wc·∫√κ + wa·∫κ^⅓`, in normalized
    /// coordinates of this half's frame. Samples whose y times `thin` is
    /// below `min_width` (model units) are dropped: there the two sides of a
    /// star's arm (or the points of a ring next to an apex) would round to
    /// the same f32 position.
    fn place(&self, eps: f64, n: u32, (wl, wc, wa): Weights, (min_width, thin): (f64, f64), out: &mut Vec<Sample>) {
        let key = |i: usize| wl * self.len[i] + wc * self.cost[i] + wa * self.areal[i];
        let last = self.len.len() - 1;
        let total = key(last);
        let mut i = 0usize;
        for k in 1..n {
            let target = total * k as f64 / n as f64;
            while i + 1 < last && key(i + 1) < target {
                i += 1;
            }
            let (k0, k1) = (key(i), key(i + 1));
            let f = if k1 > k0 {
                ((target - k0) / (k1 - k0)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let a = self.pts[i];
            let b = self.pts[i + 1];
            let q = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
            let g = superellipse(q[0], q[1], eps);
            let p = [q[0] / g, q[1] / g];
            if p[1] * thin < min_width {
                continue;
            }
            out.push(Sample::smooth(p, interior_normal(p, eps)));
        }
    }
}

/// The diagonal point (d, d) of the unit superellipse: d = 2^(−ε/2).
fn diagonal(eps: f64) -> f64 {
    (-eps / 2.0 * std::f64::consts::LN_2).exp()
}

/// The outward normal direction (∝ ∇, not unit) at a point with x, y > 0.
fn interior_normal(p: [f64; 2], eps: f64) -> [f64; 2] {
    let k = 2.0 / eps - 1.0;
    let (x, y) = (p[0].abs(), p[1].abs());
    let n = if x >= y {
        [1.0, if y == 0.0 { 0.0 } else { (y / x).powf(k) }]
    } else {
        [if x == 0.0 { 0.0 } else { (x / y).powf(k) }, 1.0]
    };
    let l = n[0].hypot(n[1]);
    [n[0] / l, n[1] / l]
}

/// The one-sided normal at the tip (1, 0) on the side of the quadrant y > 0:
/// the axis for ε < 2 (smooth), the diagonal at ε = 2 (a corner), the
/// perpendicular for ε > 2 (a cusp whose arms are tangent to the axis).
fn tip_normal(eps: f64) -> [f64; 2] {
    if eps < 2.0 {
        [1.0, 0.0]
    } else if eps == 2.0 {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        [s, s]
    } else {
        [0.0, 1.0]
    }
}

fn swap(v: [f64; 2]) -> [f64; 2] {
    [v[1], v[0]]
}

/// Reusable scratch and output of the curve sampler.
#[derive(Debug, Default)]
pub(crate) struct Curves {
    dense_a: Dense,
    dense_b: Dense,
    half_a: Vec<Sample>,
    half_b: Vec<Sample>,
    quad_a: Vec<Sample>,
    quad_b: Vec<Sample>,
    /// The profile loop, counter-clockwise from +z.
    pub profile: Vec<Sample>,
    /// The meridian from the bottom pole (0, −1) to the top pole (0, 1), as (r, w).
    pub meridian: Vec<Sample>,
    /// Largest model-unit radius of the profile.
    pub profile_radius: f64,
    /// Smallest model-unit distance from a profile sample to the axis or to
    /// its neighbour: how fine a ring of radius 1 is.
    profile_feature: f64,
}

impl Curves {
    /// Samples one quadrant from (1, 0) to (0, 1) for scales (sx, sy) into
    /// `out`, given the two half arcs already placed: `first` (frame sx, sy)
    /// and `second` (frame sy, sx).
    fn quadrant(eps: f64, first: &[Sample], second: &[Sample], out: &mut Vec<Sample>) {
        out.clear();
        let t = tip_normal(eps);
        out.push(Sample {
            p: [1.0, 0.0],
            before: t,
            after: t,
            crease: eps >= 2.0,
        });
        out.extend_from_slice(first);
        let d = diagonal(eps);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        out.push(Sample::smooth([d, d], [s, s]));
        out.extend(second.iter().rev().map(|x| Sample::smooth(swap(x.p), swap(x.before))));
        out.push(Sample {
            p: [0.0, 1.0],
            before: swap(t),
            after: swap(t),
            crease: eps >= 2.0,
        });
    }

    /// Segment counts and placement weights for the two half arcs in
    /// `dense_a`, `dense_b`.
    ///
    /// Under a tolerance each half gets what its chord error needs, placed
    /// by equal chord error (∫√κ ds). With `segments` N, a curve (`copies`
    /// of each half) gets two kinds of segments, summed along it:
    /// - by arc length: max(`min_total`, length / `spacing`) of them, so
    ///   flat stretches never get long segments;
    /// - by equal area error (∫κ^⅓ ds): n = √((∫κ^⅓ ds)³ / (12·δ·A)) with
    ///   δ = [`AREA_ERROR`]·(64/N)², the classical estimate of the area
    ///   between an arc and its chords. Thin shapes (stars) get many of these
    ///   at their tight bends; a near-rectangle, whose tiny corners hold
    ///   almost no area, gets almost none, so its corners do not cluster.
    fn counts(&self, density: Density, copies: f64, min_total: u32, spacing: f64) -> ((u32, u32), Weights) {
        let max = super::TessOptions::MAX_SEGMENTS;
        match density {
            Density::Tolerance(tol) => {
                let per = |c: f64| ((c / (8.0 * tol).sqrt()).ceil().min(max as f64) as u32).max(1);
                ((per(self.dense_a.cost()), per(self.dense_b.cost())), (0.0, 1.0, 0.0))
            }
            Density::Segments(n) => {
                let (la, lb) = (self.dense_a.length(), self.dense_b.length());
                let (ca, cb) = (self.dense_a.areal(), self.dense_b.areal());
                let whole_l = copies * (la + lb);
                let whole_c = copies * (ca + cb);
                let whole_area = copies * (self.dense_a.area + self.dense_b.area);
                let mut by_length = min_total as f64;
                if spacing > 0.0 {
                    by_length = by_length.max(whole_l / spacing);
                }
                let delta = AREA_ERROR * (64.0 / n as f64).powi(2);
                let by_area = if whole_area > 0.0 && whole_c > 0.0 {
                    (whole_c.powi(3) / (12.0 * delta * whole_area)).sqrt()
                } else {
                    0.0
                };
                let wl = if whole_l > 0.0 { by_length / whole_l } else { 0.0 };
                let wa = if whole_c > 0.0 { by_area / whole_c } else { 0.0 };
                let share = |l: f64, c: f64| ((wl * l + wa * c).round().min(max as f64) as u32).max(1);
                ((share(la, ca), share(lb, cb)), (wl, 0.0, wa))
            }
        }
    }

    /// Samples the profile of `combine` with semi-axes (a, b). Returns the
    /// arc-length spacing used (segment mode), for the meridian to match.
    /// Samples thinner than `min_width` next to a tip are dropped.
    pub fn sample_profile(&mut self, combine: Combine, a: f64, b: f64, density: Density, min_width: f64) -> f64 {
        let spacing = self.sample_profile_points(combine, a, b, density, min_width);
        let model = |p: [f64; 2]| [a * p[0], b * p[1]];
        let n = self.profile.len();
        self.profile_feature = f64::INFINITY;
        for j in 0..n {
            let p = model(self.profile[j].p);
            let q = model(self.profile[(j + 1) % n].p);
            let d = (p[0] - q[0]).hypot(p[1] - q[1]).min(p[0].hypot(p[1]));
            self.profile_feature = self.profile_feature.min(d);
        }
        spacing
    }

    fn sample_profile_points(&mut self, combine: Combine, a: f64, b: f64, density: Density, min_width: f64) -> f64 {
        self.profile.clear();
        match combine {
            Combine::Max => {
                let corners = [[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]];
                let normals = [[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]];
                for i in 0..4 {
                    self.profile.push(Sample {
                        p: corners[i],
                        before: normals[(i + 3) % 4],
                        after: normals[i],
                        crease: true,
                    });
                }
                self.profile_radius = a.hypot(b);
                let perimeter = 4.0 * (a + b);
                match density {
                    Density::Segments(n) => perimeter / n as f64,
                    Density::Tolerance(_) => 0.0,
                }
            }
            Combine::Super(eps) => {
                self.dense_a.fill(eps, a, b);
                self.dense_b.fill(eps, b, a);
                self.profile_radius = self.dense_a.max_radius.max(self.dense_b.max_radius);
                let n = match density {
                    Density::Segments(n) => n,
                    Density::Tolerance(_) => 0,
                };
                let ((na, nb), w) = self.counts(density, 4.0, n / 2, 0.0);
                self.half_a.clear();
                self.half_b.clear();
                self.dense_a.place(eps, na, w, (min_width, b), &mut self.half_a);
                self.dense_b.place(eps, nb, w, (min_width, a), &mut self.half_b);
                // Quadrant with scales (a, b) and its twin with (b, a).
                Self::quadrant(eps, &self.half_a, &self.half_b, &mut self.quad_a);
                Self::quadrant(eps, &self.half_b, &self.half_a, &mut self.quad_b);
                for q in 0..4 {
                    let src = if q % 2 == 0 { &self.quad_a } else { &self.quad_b };
                    let rot = |v: [f64; 2]| match q {
                        0 => v,
                        1 => [-v[1], v[0]],
                        2 => [-v[0], -v[1]],
                        _ => [v[1], -v[0]],
                    };
                    for s in &src[..src.len() - 1] {
                        self.profile.push(Sample {
                            p: rot(s.p),
                            before: rot(s.before),
                            after: rot(s.after),
                            crease: s.crease,
                        });
                    }
                }
                // Each tip's `before` comes from the quadrant that ends there.
                let n = self.profile.len();
                let per = n / 4;
                for q in 0..4 {
                    let prev = if q % 2 == 0 { &self.quad_b } else { &self.quad_a };
                    let end = prev[prev.len() - 1].before;
                    let rot_prev = match (q + 3) % 4 {
                        0 => end,
                        1 => [-end[1], end[0]],
                        2 => [-end[0], -end[1]],
                        _ => [end[1], -end[0]],
                    };
                    self.profile[q * per].before = rot_prev;
                }
                let whole = 4.0 * (self.dense_a.length() + self.dense_b.length());
                match density {
                    Density::Segments(n) => whole / n as f64,
                    Density::Tolerance(_) => 0.0,
                }
            }
        }
    }

    /// Samples the meridian of `combine` with radial scale `r` (the profile's
    /// largest radius) and height `c`; `spacing` is the profile's arc-length
    /// spacing in segment mode; samples thinner than `min_width` next to a
    /// tip are dropped (see [`Dense::place`]).
    pub fn sample_meridian(
        &mut self,
        combine: Combine,
        r: f64,
        c: f64,
        density: Density,
        spacing: f64,
        min_width: f64,
    ) {
        self.meridian.clear();
        match combine {
            Combine::Max => {
                let pts = [[0.0, -1.0], [1.0, -1.0], [1.0, 1.0], [0.0, 1.0]];
                let before = [[0.0, -1.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
                let after = [[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]];
                for i in 0..4 {
                    self.meridian.push(Sample {
                        p: pts[i],
                        before: before[i],
                        after: after[i],
                        crease: i == 1 || i == 2,
                    });
                }
            }
            Combine::Super(eps) => {
                self.dense_a.fill(eps, r, c);
                self.dense_b.fill(eps, c, r);
                let min = match density {
                    Density::Segments(n) => (n / 4).max(2),
                    Density::Tolerance(_) => 0,
                };
                let ((na, nb), w) = self.counts(density, 2.0, min, 2.0 * spacing);
                self.half_a.clear();
                self.half_b.clear();
                // Next to the equator the thin direction is w (scale c); next
                // to the pole it is r, times the profile's finest feature.
                // (A ring's star arms are thinned per ring by the tessellator.)
                self.dense_a.place(eps, na, w, (min_width, c), &mut self.half_a);
                self.dense_b
                    .place(eps, nb, w, (min_width, self.profile_feature), &mut self.half_b);
                Self::quadrant(eps, &self.half_a, &self.half_b, &mut self.quad_a);
                let q = &self.quad_a;
                let mirror = |v: [f64; 2]| [v[0], -v[1]];
                // Lower half: the mirror image, walked from the pole up.
                for s in q.iter().rev() {
                    self.meridian.push(Sample {
                        p: mirror(s.p),
                        before: mirror(s.after),
                        after: mirror(s.before),
                        crease: s.crease,
                    });
                }
                // The equator's upper side and the upper half.
                let last = self.meridian.len() - 1;
                self.meridian[last].after = q[0].after;
                self.meridian.extend_from_slice(&q[1..]);
                // Poles: r exactly 0, the single normal is the side's.
                let top = self.meridian.len() - 1;
                self.meridian[0].before = self.meridian[0].after;
                self.meridian[top].after = self.meridian[top].before;
            }
        }
    }
}
