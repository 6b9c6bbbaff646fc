//! Nine-type matching: each fitted superquadric is replaced by the primitive
//! type its exponents name (spec §5.3), refitted under that type's exact
//! gauge against the same TSDF.
//!
//! How:
//! 1. Candidates. The type of (ε1, ε2) by the intervals (0, 0.5), [0.5, 2],
//!    (2, ∞); when an exponent lies within [`MatchOptions::boundary_margin`]
//!    of 0.5 or 2, the neighbouring class too; and when ε2 is near 2 with
//!    a ≈ b, the 45°-rotated dual with ε2 → 2 − ε2 (a rhombus-like profile is
//!    a square turned 45°, docs/design.md §3).
//! 2. Data. Grid voxels within [`MatchOptions::band`] truncations of the source
//!    superquadric's surface (by radial distance), subsampled deterministically
//!    to at most [`MatchOptions::max_samples`]. Weights: 1 where the TSDF is
//!    outside (the primitive must not cover empty space); inside, 0 when the
//!    voxel lies inside a *larger* fitted primitive, whose part it is (so a
//!    leg is not dragged into the seat it touches), else a Gaussian in the
//!    source's residual, so interior the source does not explain (another
//!    part's) does not drag the refit into it (the role the EM outlier
//!    weights play in the fit). Measured on Duck, openscad_CSG, spot and
//!    chair_A: weight 1 for that interior instead made refits swell over
//!    neighbouring parts (Duck CD-L2 0.26 → 6.5 ×10⁻³), the Gaussian keeps
//!    them at or below the raw superquadrics' (Duck 0.08).
//! 3. Refit. Levenberg–Marquardt on r = √w·(clip(d, ±trunc) − TSDF) with the
//!    exact gauge of the candidate type (max-norms for the Rect and Prism
//!    classes), over log-sizes, the free exponents (bounded to the type's
//!    interval), a rotation increment and the translation. Analytic Jacobian
//!    rows (`State::distance_at`): exact for the radial distance,
//!    Gauss–Newton's ∂g/∂θ / |∇g| for the first-order ones, one-sided on the
//!    ridges of the exact Rect / Prism gauges (where a max or the clip
//!    binds). They replaced forward differences, one residual pass per
//!    parameter, which took half the matching time; the rotation increment is
//!    re-based on the current state each iteration, so ∂d/∂ω = ∇d × q holds
//!    exactly where the row is taken.
//! 4. Choice. The candidate with the lowest cost on the same data and weights;
//!    among candidates within [`MatchOptions::tie_tolerance`] of it, the one
//!    with the fewest free exponents (an exact rectangle beats a superellipse
//!    at ε2 = 2 that draws the same rhombus: the square leg turned 45°).
//! 5. The pipeline then refits the chosen primitives against the whole
//!    union's misfit ([`refine_union`]).
//!
//! The distance d is the first-order (g − 1)/|∇g| by default
//! ([`MatchOptions::first_order`]), and for the flat-ended types the
//! distance of an extrusion of their profile.

use crate::error::Result;
use crate::fit::prune::{boxes_meet, Placed, Solid};
use crate::fit::sq::{matmul, rodrigues};
use crate::fit::voxel_hash;
use crate::metrics::nn::bounds;
use crate::model::kernel::LANES;
use crate::model::{
    euler_from_matrix, rotation_matrix, sign, Combine, ExponentClass, Gauge, PrimType, Primitive, CLASS_HIGH,
    CLASS_LOW, EPS_MIN,
};
use crate::model::{GaugeLevel, ProfileLevel};
use crate::sdf::Tsdf;
use rayon::prelude::*;

/// Options of [`match_primitives`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct MatchOptions {
    /// Exponents within this distance of a class boundary (0.5 or 2) also try
    /// the neighbouring class. Default: 0.1.
    pub boundary_margin: f32,
    /// Try the 45° dual when ε2 ≥ 2 − this and a/b is within
    /// [`MatchOptions::dual_ratio`]. Default: 0.5.
    pub dual_margin: f32,
    /// a/b ratio range (low, high) in which the 45° dual is plausible. Default: (0.8, 1.25).
    pub dual_ratio: (f64, f64),
    /// Levenberg–Marquardt iterations per candidate. Default: 12.
    pub max_iterations: u32,
    /// Residual voxels per primitive, at most. Default: 2000.
    pub max_samples: usize,
    /// Half-width of the residual band around the source surface, in
    /// truncations. Default: 3.
    pub band: f64,
    /// Upper bound of exponents in the Star classes. Default: 4.
    pub eps_max: f32,
    /// Relative cost margin within which the simpler candidate (fewer free
    /// exponents) is preferred. Default: 0.02.
    pub tie_tolerance: f64,
    /// Also a tie: costs apart by less than this RMS residual, as a fraction
    /// of the truncation, over the samples' total weight. Default: 0.02.
    /// Two near-perfect fits differ by noise (a square column fits as an
    /// exact cuboid and as a ε2 = 2 superelliptic cylinder, both at an RMS
    /// residual of 3 % of the truncation), where a relative margin decides
    /// by chance.
    pub tie_rms: f64,
    /// Compare the TSDF with the first-order distance (g − 1)/|∇ₓg| instead
    /// of the radial distance |X|(1 − 1/g). Default: true. The radial
    /// distance beside a flat face is the true one times |X|/|X·n|, so for
    /// an exact box it grows without bound along a wide face, and the refit
    /// shrinks a flat seat to lower it (chair_A: the seat's cuboid cost 2.4×
    /// the raw superquadric's); the first-order distance of the max-norm gauge
    /// is the box's exact signed distance inside and beside every face.
    /// Flat-ended types (ε1 in the Low class) go further and use the
    /// distance of an extrusion of their profile, exact for a box also
    /// beyond its edges and corners (`State::extrusion_distance`).
    pub first_order: bool,
    /// Levenberg–Marquardt iterations per primitive of [`refine_union`]
    /// (it starts from the matched fit). Default: 6.
    pub union_iterations: u32,
    /// Thin the residual band of every box larger than twice
    /// [`MatchOptions::max_samples`] voxels by a hash presample (a first
    /// pass over one voxel in 16 estimates the band, then only the voxels
    /// whose hash is below a threshold chosen to keep about twice the cap
    /// are scanned), not only of boxes larger than 32 times the cap; the
    /// others are scanned whole (every voxel's distance) and thinned
    /// evenly. Default: false: it cuts the tea set's band distances from
    /// 34.8 M to 20.4 M, but the samples change and the corpus table
    /// worsens (teapot CD-L2 +7.5 %, F1@0.01 −0.013; docs/bench-postfit.md).
    pub presample_small_boxes: bool,
}

impl MatchOptions {
    /// The defaults.
    pub const DEFAULT: MatchOptions = MatchOptions {
        boundary_margin: 0.25,
        dual_margin: 0.5,
        dual_ratio: (0.8, 1.25),
        max_iterations: 12,
        max_samples: 2000,
        band: 3.0,
        eps_max: 4.0,
        tie_tolerance: 0.02,
        tie_rms: 0.02,
        first_order: true,
        union_iterations: 6,
        presample_small_boxes: PRESAMPLE_SMALL_BOXES,
    };
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions::DEFAULT
    }
}

/// [`MatchOptions::presample_small_boxes`]'s default.
const PRESAMPLE_SMALL_BOXES: bool = false;

/// One refitted candidate and its cost.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Candidate {
    /// The candidate type.
    #[serde(serialize_with = "ser_type")]
    pub kind: PrimType,
    /// Whether this candidate is the 45° dual of the source.
    pub dual: bool,
    /// Weighted sum of squared residuals after the refit.
    pub cost: f64,
}

fn ser_type<S: serde::Serializer>(t: &PrimType, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(t.name())
}

/// The outcome for one superquadric.
#[derive(Debug, Clone, PartialEq)]
pub struct Matched {
    /// The chosen primitive, in the grid's frame.
    pub primitive: Primitive,
    /// Cost of the source superquadric on the same data.
    pub source_cost: f64,
    /// Every candidate tried, in the order tried.
    pub candidates: Vec<Candidate>,
}

/// Matches every superquadric (in the grid's normalized frame) to a type and
/// refits it. Primitives are processed in parallel; the result does not
/// depend on the thread count.
pub fn match_primitives(sources: &[Primitive], grid: &Tsdf, opts: &MatchOptions) -> Result<Vec<Matched>> {
    let volumes: Vec<f64> = sources.iter().map(Primitive::volume).collect();
    // Each pose taken once (`Primitive::contains` takes it, three sin_cos,
    // at every call), with the world box outside which nothing is inside.
    let placed: Vec<Inside<'_>> = sources.iter().map(|p| (p.placed().world_box(), p.placed())).collect();
    (0..sources.len())
        .into_par_iter()
        .map(|i| {
            // Interior voxels inside a larger neighbour are that neighbour's to
            // explain (ties go to the earlier primitive).
            let larger: Vec<&Inside<'_>> = (0..sources.len())
                .filter(|&j| j != i && (volumes[j] > volumes[i] || (volumes[j] == volumes[i] && j < i)))
                .map(|j| &placed[j])
                .collect();
            match_one(&sources[i], &larger, grid, opts)
        })
        .collect()
}

/// A primitive ready for many inside tests: its world box and its placed
/// gauge; `inside` gives [`Primitive::contains`]'s answer bit for bit.
type Inside<'a> = (WorldBox, Placed<'a, Primitive>);

/// [`Primitive::contains`] of an [`Inside`]: the box test first.
fn inside(o: &Inside<'_>, p: [f64; 3]) -> bool {
    let (lo, hi) = &o.0;
    (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]) && o.1.inside(p)
}

/// An axis-aligned world box (lower, upper corner).
type WorldBox = ([f64; 3], [f64; 3]);

/// Samples of the residual: positions, TSDF values and √weights.
struct Data {
    points: Vec<[f64; 3]>,
    sdf: Vec<f64>,
    sqrt_w: Vec<f64>,
    truncation: f64,
    first_order: bool,
    /// With [`refine_union`]: the clipped distance of the union of the other
    /// primitives at each point; the residual then compares the union's
    /// distance min(d, other) with the TSDF.
    others: Option<Vec<f64>>,
    /// With [`refine_solid`] on a difference: a lower bound of the solid's
    /// distance at each point, set by the primitives of the other sign; the
    /// solid's distance is then max(min(±d, other), floor) (module docs of
    /// [`refine_solid`]).
    floor: Option<Vec<f64>>,
    /// The primitive under refit is a negative one: it meets the solid as
    /// −d (its outside is the solid's inside).
    negative: bool,
    /// The world box the samples were drawn from (the source's box dilated by the band).
    region: WorldBox,
}

impl Data {
    /// The distance that meets sample `i` for a primitive distance `d`: `d`,
    /// or with the other primitives the union's, min(d, other), or in a
    /// difference the solid's, max(min(±d, other), floor).
    #[inline]
    fn solid_distance(&self, i: usize, d: f64) -> f64 {
        let e = if self.negative { -d } else { d };
        let e = match &self.others {
            Some(o) => e.min(o[i]),
            None => e,
        };
        match &self.floor {
            Some(f) => e.max(f[i]),
            None => e,
        }
    }

    /// The cost Σ r² ([`State::cost`], summed in the same order, so with
    /// its bits) and the sample IoU ([`State::sample_iou`]) of a primitive
    /// whose distances at the samples are `d`: a primitive whose distances
    /// are at hand (its shell's) needs no pass of its own.
    fn cost_and_iou(&self, d: &[f64]) -> (f64, f64) {
        let (mut cost, mut inter, mut union) = (0.0, 0usize, 0usize);
        for (i, &d) in d.iter().enumerate() {
            let e = self.solid_distance(i, d);
            let r = self.residual(i, e);
            cost += r * r;
            let (a, b) = (e < 0.0, self.sdf[i] < 0.0);
            inter += (a && b) as usize;
            union += (a || b) as usize;
        }
        (cost, inter as f64 / union.max(1) as f64)
    }

    /// The residual √w·(clip(d, ±τ) − TSDF) of sample `i` for the union
    /// distance `d` (the others' distances are clipped already, so clipping
    /// after the min is the same as before it).
    #[inline]
    fn residual(&self, i: usize, d: f64) -> f64 {
        let t = self.truncation;
        self.sqrt_w[i] * (d.clamp(-t, t) - self.sdf[i])
    }
}

/// A primitive under refit: centre, rotation, sizes, exponents.
#[derive(Debug, Clone, Copy)]
pub(super) struct State {
    pub(super) kind: PrimType,
    pub(super) size: [f64; 3],
    pub(super) eps: [f64; 2],
    /// Columns: the local axes in world coordinates (q = Rᵀ(p − t)).
    pub(super) r: [[f64; 3]; 3],
    pub(super) t: [f64; 3],
}

/// The derivatives of [`State::distance`] at one point: w.r.t. the local
/// point q = Rᵀ(p − t) (from which the pose's follow), the log semi-axes and
/// the exponents (ε1, ε2).
#[derive(Debug, Clone, Copy, Default)]
struct DGrad {
    local: [f64; 3],
    q: [f64; 3],
    log_size: [f64; 3],
    eps: [f64; 2],
}

impl DGrad {
    /// Sets the derivatives of `k`·g, g the gauge with ∂g/∂uᵢ = `gu` at
    /// normalized coordinates `u` = q/s and ∂g/∂ε = `ge`.
    #[inline]
    fn set_gauge(&mut self, k: f64, gu: [f64; 3], u: [f64; 3], ge: [f64; 2], s: [f64; 3]) {
        for i in 0..3 {
            self.q[i] = k * gu[i] / s[i];
            self.log_size[i] = -k * gu[i] * u[i];
        }
        self.eps = [k * ge[0], k * ge[1]];
    }
}

impl State {
    pub(super) fn from_primitive(p: &Primitive) -> State {
        State {
            kind: p.kind(),
            size: p.size().map(|v| v as f64),
            eps: p.eps().map(|v| v as f64),
            r: rotation_matrix(p.rotation()),
            t: p.translation().map(|v| v as f64),
        }
    }

    pub(super) fn to_primitive(self) -> Result<Primitive> {
        let e = euler_from_matrix(&self.r);
        Primitive::new(
            self.kind,
            self.size.map(|v| v as f32),
            self.eps.map(|v| v as f32),
            self.t.map(|v| v as f32),
            e.map(|v| v as f32),
        )
        // The refit's bounds keep every field valid: a failure here is ours.
        .map_err(|e| crate::error::Error::internal(format!("refitted primitive failed validation: {e}")))
    }

    /// Signed distance at a grid-frame point: radial (spec §5.6), or with
    /// `first_order` (g − 1)/|∇ₓg| (falling back to radial where ∇g vanishes).
    /// (The one-point reference of [`State::distance_block`], for tests.)
    #[cfg(test)]
    pub(super) fn distance(&self, gauge: &Gauge, p: [f64; 3], first_order: bool) -> f64 {
        self.distance_at::<false>(gauge, p, first_order).0
    }

    /// [`State::distance`] and, when `GRAD`, its derivatives ([`DGrad`]).
    ///
    /// The radial distance's are exact. For the first-order distances they
    /// are Gauss–Newton's, ∂g/∂θ / |∇ₓg|: the dropped term
    /// (g − 1)·∂(1/|∇ₓg|)/∂θ vanishes on the surface, and the solver accepts
    /// steps on the true cost, so it changes the path, not the minimum (the
    /// fit's first-order residual does the same, `fit::sq`).
    #[cfg(test)]
    fn distance_at<const GRAD: bool>(&self, gauge: &Gauge, p: [f64; 3], first_order: bool) -> (f64, DGrad) {
        let (q, u) = self.local(p);
        let (profile, level) = gauge.levels(u);
        self.distance_from::<GRAD>(gauge, q, u, profile, level, first_order)
    }

    /// The local point q = Rᵀ(p − t) and its normalized coordinates u = q/s.
    #[inline]
    fn local(&self, p: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let d = [p[0] - self.t[0], p[1] - self.t[1], p[2] - self.t[2]];
        let r = &self.r;
        let q = [
            r[0][0] * d[0] + r[1][0] * d[1] + r[2][0] * d[2],
            r[0][1] * d[0] + r[1][1] * d[1] + r[2][1] * d[2],
            r[0][2] * d[0] + r[1][2] * d[1] + r[2][2] * d[2],
        ];
        let s = self.size;
        (q, [q[0] / s[0], q[1] / s[1], q[2] / s[2]])
    }

    /// [`State::distance_at`] over a block of at most [`LANES`] points, the
    /// gauge's levels evaluated as one vector block; lane i gives
    /// `distance_at(points[i])` bit for bit.
    fn distance_block<const GRAD: bool>(
        &self,
        gauge: &Gauge,
        points: &[[f64; 3]],
        first_order: bool,
        out: &mut [(f64, DGrad)],
    ) {
        self.each_in_block::<GRAD>(gauge, points, first_order, |i, r| out[i] = r);
    }

    /// Calls `f(i, distance_at(points[i]))` for every point of a block of
    /// at most [`LANES`], in order, the gauge's levels evaluated as one
    /// vector block (the one body of [`State::distance_block`] and
    /// [`State::for_distances`]).
    #[inline]
    fn each_in_block<const GRAD: bool>(
        &self,
        gauge: &Gauge,
        points: &[[f64; 3]],
        first_order: bool,
        mut f: impl FnMut(usize, (f64, DGrad)),
    ) {
        let mut q = [[0.0; 3]; LANES];
        let mut u = [[0.0; 3]; LANES];
        for (i, p) in points.iter().enumerate() {
            (q[i], u[i]) = self.local(*p);
        }
        let levels = gauge.levels_block(&u[..points.len()]);
        for i in 0..points.len() {
            f(
                i,
                self.distance_from::<GRAD>(gauge, q[i], u[i], levels.profile_level(i), levels.level(i), first_order),
            );
        }
    }

    /// Calls `f(i, d)` with the distance at every point, in order, evaluated
    /// block by block ([`State::distance_block`]).
    pub(super) fn for_distances(
        &self,
        gauge: &Gauge,
        points: &[[f64; 3]],
        first_order: bool,
        mut f: impl FnMut(usize, f64),
    ) {
        // Each block's lanes are handed on as they are computed: an output
        // array of (distance, derivatives) zeroed for every call was 3 kB
        // of `memset` per grid row of the shell's scan, most rows far
        // shorter than that.
        for (bi, block) in points.chunks(LANES).enumerate() {
            self.each_in_block::<false>(gauge, block, first_order, |i, (d, _)| f(bi * LANES + i, d));
        }
    }

    /// The distances at `points` into `out` (as long), block by block.
    pub(super) fn distances(&self, gauge: &Gauge, points: &[[f64; 3]], first_order: bool, out: &mut [f64]) {
        self.for_distances(gauge, points, first_order, |i, d| out[i] = d);
    }

    /// The distance and its derivatives from the local point `q`, its
    /// normalized `u` and the gauge's two levels there (`profile` =
    /// (h, ∂h/∂(u, v), ∂h/∂ε2), `level` = [`Gauge::eval_gradient_eps`]).
    #[inline]
    fn distance_from<const GRAD: bool>(
        &self,
        gauge: &Gauge,
        q: [f64; 3],
        u: [f64; 3],
        profile: ProfileLevel,
        level: GaugeLevel,
        first_order: bool,
    ) -> (f64, DGrad) {
        let s = self.size;
        let mut grad = DGrad {
            local: q,
            ..DGrad::default()
        };
        if first_order && gauge.meridian == Combine::Max {
            if let Some(d) = self.extrusion_distance::<GRAD>(gauge.profile, q, profile, &mut grad) {
                return (d, grad);
            }
        }
        let (g, gu, ge) = level;
        if first_order {
            let gx = [gu[0] / s[0], gu[1] / s[1], gu[2] / s[2]];
            let norm = (gx[0] * gx[0] + gx[1] * gx[1] + gx[2] * gx[2]).sqrt();
            if norm.is_finite() && norm > 0.0 && g.is_finite() {
                if GRAD {
                    grad.set_gauge(1.0 / norm, gu, u, ge, s);
                }
                return ((g - 1.0) / norm, grad);
            }
        }
        let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        if g <= 0.0 || norm == 0.0 {
            // grad is still all zero here: set_gauge runs only for g > 0, |q| > 0.
            return (-s[0].min(s[1]).min(s[2]), grad);
        }
        if GRAD {
            // d = |q|(1 − 1/g): ∂d/∂g = |q|/g², plus the |q| term in q.
            grad.set_gauge(norm / (g * g), gu, u, ge, s);
            for (gq, qk) in grad.q.iter_mut().zip(q) {
                *gq += qk / norm * (1.0 - 1.0 / g);
            }
        }
        (norm * (1.0 - 1.0 / g), grad)
    }

    /// The signed distance of a flat-ended type (ε1 in the Low class: the
    /// profile extruded over z ∈ [−c, c]) at local point `q`: the distance of
    /// an extrusion, √(max(d₂, 0)² + max(|z| − c, 0)²) outside and
    /// max(d₂, |z| − c) inside, with d₂ the profile's 2-D distance: exact for
    /// the rectangle, first order (h − 1)/|∇h| for a superellipse. `None`
    /// where the profile's gradient vanishes (the axis of a star). With
    /// `GRAD`, its derivatives go into `grad` (Gauss–Newton's for the
    /// first-order profile, as in [`State::distance_at`]).
    ///
    /// Why: the first-order distance of the max-norm gauge is exact beside a
    /// face but is the max-norm distance beyond an edge, shorter than the true
    /// one; around a leg one or two voxels thick most of the band lies beyond
    /// an edge, and the refit shrinks the leg to make up for it.
    fn extrusion_distance<const GRAD: bool>(
        &self,
        profile: Combine,
        q: [f64; 3],
        level: ProfileLevel,
        grad: &mut DGrad,
    ) -> Option<f64> {
        let [a, b, c] = self.size;
        let dz = q[2].abs() - c;
        // ∂d₂ as (∂/∂q₀, ∂/∂q₁, ∂/∂ln a, ∂/∂ln b, ∂/∂ε2).
        let mut g2 = [0.0; 5];
        let d2 = match profile {
            Combine::Max => {
                let (qx, qy) = (q[0].abs() - a, q[1].abs() - b);
                if qx > 0.0 || qy > 0.0 {
                    let (px, py) = (qx.max(0.0), qy.max(0.0));
                    let d2 = px.hypot(py);
                    if GRAD && d2 > 0.0 {
                        g2 = [
                            sign(q[0]) * px / d2,
                            sign(q[1]) * py / d2,
                            -a * px / d2,
                            -b * py / d2,
                            0.0,
                        ];
                    }
                    d2
                } else {
                    if GRAD {
                        g2 = if qx >= qy {
                            [sign(q[0]), 0.0, -a, 0.0, 0.0]
                        } else {
                            [0.0, sign(q[1]), 0.0, -b, 0.0]
                        };
                    }
                    qx.max(qy)
                }
            }
            Combine::Super(_) => {
                let (u, v) = (q[0] / a, q[1] / b);
                let (h, [hu, hv], he) = level;
                let norm = (hu / a).hypot(hv / b);
                if !(norm.is_finite() && norm > 0.0 && h.is_finite()) {
                    return None;
                }
                if GRAD {
                    let k = 1.0 / norm;
                    g2 = [k * hu / a, k * hv / b, -k * hu * u, -k * hv * v, k * he];
                }
                (h - 1.0) / norm
            }
        };
        // ∂dz: ∂/∂q₂ = sign(q₂), ∂/∂ln c = −c.
        let (d, w2, wz) = if d2 > 0.0 || dz > 0.0 {
            let (p2, pz) = (d2.max(0.0), dz.max(0.0));
            let d = p2.hypot(pz);
            if d > 0.0 {
                (d, p2 / d, pz / d)
            } else {
                (d, 0.0, 0.0)
            }
        } else if d2 >= dz {
            (d2, 1.0, 0.0)
        } else {
            (dz, 0.0, 1.0)
        };
        if GRAD {
            grad.q = [w2 * g2[0], w2 * g2[1], wz * sign(q[2])];
            grad.log_size = [w2 * g2[2], w2 * g2[3], -wz * c];
            grad.eps = [0.0, w2 * g2[4]];
        }
        Some(d)
    }

    /// Whether the oriented box stays inside the sampled region grown by
    /// `margin`: outside it no sample constrains the refit, and a refit that
    /// leaves it has escaped (a thin wing, say, growing into empty space
    /// that the data does not cover).
    fn within(&self, region: &WorldBox, margin: f64) -> bool {
        let (lo, hi) = self.dilated_box(0.0);
        (0..3).all(|k| lo[k] >= region.0[k] - margin && hi[k] <= region.1[k] + margin)
    }

    /// The axis-aligned world box of the oriented box, grown by `margin` on
    /// every side.
    pub(super) fn dilated_box(&self, margin: f64) -> WorldBox {
        let ext = [0, 1, 2].map(|k| (0..3).map(|j| (self.r[k][j] * self.size[j]).abs()).sum::<f64>() + margin);
        (
            [0, 1, 2].map(|k| self.t[k] - ext[k]),
            [0, 1, 2].map(|k| self.t[k] + ext[k]),
        )
    }

    pub(super) fn gauge(&self) -> Gauge {
        Gauge::new(self.kind, [self.eps[0] as f32, self.eps[1] as f32])
    }

    fn cost(&self, data: &Data) -> f64 {
        let mut sum = 0.0;
        self.for_residuals(data, |_, r| sum += r * r);
        sum
    }

    fn residuals(&self, data: &Data, out: &mut [f64]) {
        self.for_residuals(data, |i, r| out[i] = r);
    }

    /// The IoU of the inside of the solid (this primitive with the data's
    /// others, [`Data::solid_distance`]) with the TSDF's inside {TSDF < 0},
    /// counted on the samples.
    fn sample_iou(&self, data: &Data) -> f64 {
        self.cost_and_iou(data).1
    }

    /// [`State::cost`] and [`State::sample_iou`] from one pass over the
    /// samples ([`Data::cost_and_iou`]).
    fn cost_and_iou(&self, data: &Data) -> (f64, f64) {
        let mut d = vec![0.0; data.points.len()];
        self.distances(&self.gauge(), &data.points, data.first_order, &mut d);
        data.cost_and_iou(&d)
    }

    /// Calls `f(i, d)` with the distance at every sample: this primitive's,
    /// or with the other primitives' in the data the solid's
    /// ([`Data::solid_distance`]).
    fn for_solid_distances(&self, data: &Data, mut f: impl FnMut(usize, f64)) {
        let gauge = self.gauge();
        self.for_distances(&gauge, &data.points, data.first_order, |i, d| {
            f(i, data.solid_distance(i, d))
        });
    }

    /// Calls `f(i, r)` with [`Data::residual`] at every sample, d from
    /// [`State::for_solid_distances`].
    fn for_residuals(&self, data: &Data, mut f: impl FnMut(usize, f64)) {
        self.for_solid_distances(data, |i, d| f(i, data.residual(i, d)));
    }
}

/// Which exponents a type lets vary, and their bounds.
fn free_exponents(kind: PrimType, eps_max: f64) -> [Option<(f64, f64)>; 2] {
    let bounds = |c: ExponentClass| match c {
        ExponentClass::Low => None,
        ExponentClass::Mid => Some((CLASS_LOW as f64, CLASS_HIGH as f64)),
        // Strictly above 2 so the stored value stays in the Star interval.
        ExponentClass::High => Some((CLASS_HIGH as f64 + 1e-3, eps_max)),
    };
    match kind.classes() {
        None => [Some((EPS_MIN as f64, CLASS_HIGH as f64)); 2],
        Some((c1, c2)) => [bounds(c1), bounds(c2)],
    }
}

/// An exponent value inside a class interval, closest to `e`. For the exact
/// Low classes the value only records provenance, kept below 0.5.
fn clamp_to_class(e: f64, class: ExponentClass, eps_max: f64) -> f64 {
    match class {
        ExponentClass::Low => e.clamp(EPS_MIN as f64, CLASS_LOW as f64 - 1e-3),
        ExponentClass::Mid => e.clamp(CLASS_LOW as f64, CLASS_HIGH as f64),
        ExponentClass::High => e.clamp(CLASS_HIGH as f64 + 1e-3, eps_max),
    }
}

fn neighbours(e: f32, margin: f32) -> Vec<ExponentClass> {
    let mut out = vec![ExponentClass::of(e)];
    for (edge, below, above) in [
        (CLASS_LOW, ExponentClass::Low, ExponentClass::Mid),
        (CLASS_HIGH, ExponentClass::Mid, ExponentClass::High),
    ] {
        if (e - edge).abs() < margin {
            for c in [below, above] {
                if !out.contains(&c) {
                    out.push(c);
                }
            }
        }
    }
    out
}

fn class_code(c: ExponentClass) -> u8 {
    c.index()
}

fn type_of(c1: ExponentClass, c2: ExponentClass) -> PrimType {
    PrimType::ALL[(3 * class_code(c1) + class_code(c2) + 1) as usize]
}

/// The candidate starting states for a source superquadric.
fn candidates(src: &State, opts: &MatchOptions) -> Vec<(State, bool)> {
    let eps_max = opts.eps_max as f64;
    let mut out = Vec::new();
    let e = [src.eps[0] as f32, src.eps[1] as f32];
    for c1 in neighbours(e[0], opts.boundary_margin) {
        for c2 in neighbours(e[1], opts.boundary_margin) {
            let mut s = *src;
            s.kind = type_of(c1, c2);
            s.eps = [
                clamp_to_class(src.eps[0], c1, eps_max),
                clamp_to_class(src.eps[1], c2, eps_max),
            ];
            out.push((s, false));
        }
    }
    // The 45° dual about z: ε2 → 2 − ε2, semi-axes k·min(a, b) (docs/design.md §3).
    let ratio = src.size[0] / src.size[1];
    if e[1] >= CLASS_HIGH - opts.dual_margin && ratio > opts.dual_ratio.0 && ratio < opts.dual_ratio.1 {
        let eps2 = (2.0 - src.eps[1]).max(EPS_MIN as f64);
        let k = if src.eps[1] <= 1.0 {
            (1.0 - std::f64::consts::SQRT_2) * src.eps[1] + std::f64::consts::SQRT_2
        } else {
            (std::f64::consts::FRAC_1_SQRT_2 - 1.0) * src.eps[1] + 2.0 - std::f64::consts::FRAC_1_SQRT_2
        };
        let side = k * src.size[0].min(src.size[1]);
        let turn = rotation_matrix([0.0, 0.0, std::f32::consts::FRAC_PI_4]);
        let r = matmul(&src.r, &turn);
        let c2 = ExponentClass::of(eps2 as f32);
        for c1 in neighbours(e[0], opts.boundary_margin) {
            let mut s = *src;
            s.kind = type_of(c1, c2);
            s.eps = [
                clamp_to_class(src.eps[0], c1, eps_max),
                clamp_to_class(eps2, c2, eps_max),
            ];
            s.size = [side, side, src.size[2]];
            s.r = r;
            out.push((s, true));
        }
    }
    out
}

/// The refit's parameter vector around a base state: log-sizes, free
/// exponents, rotation increment, translation.
struct Param {
    base: State,
    free: [Option<(f64, f64)>; 2],
    /// ln of the smallest semi-axis a refit may reach: a part the data
    /// rejects shrinks towards it (and a prune then removes it) instead of
    /// to a size that rounds to 0 in the f32 record (spec §8.11).
    min_log_size: f64,
}

impl Param {
    fn dim(&self) -> usize {
        9 + self.free.iter().filter(|f| f.is_some()).count()
    }
    fn initial(&self) -> Vec<f64> {
        let mut x = vec![self.base.size[0].ln(), self.base.size[1].ln(), self.base.size[2].ln()];
        for (i, f) in self.free.iter().enumerate() {
            if f.is_some() {
                x.push(self.base.eps[i]);
            }
        }
        x.extend_from_slice(&[0.0, 0.0, 0.0]);
        x.extend_from_slice(&self.base.t);
        x
    }
    fn project(&self, x: &mut [f64]) {
        for v in &mut x[..3] {
            *v = v.max(self.min_log_size);
        }
        for (k, (lo, hi)) in (3..).zip(self.free.iter().flatten()) {
            x[k] = x[k].clamp(*lo, *hi);
        }
    }
    /// The Jacobian row of the distance at one point, in [`Param::initial`]'s
    /// order, from its derivatives at `st` = the base state (rotation
    /// increment 0): ∂d/∂ω = ∇_q d × q and ∂d/∂t = −R∇_q d.
    fn row(&self, st: &State, g: &DGrad, out: &mut [f64]) {
        out[..3].copy_from_slice(&g.log_size);
        let mut k = 3;
        for i in 0..2 {
            if self.free[i].is_some() {
                out[k] = g.eps[i];
                k += 1;
            }
        }
        let (gq, q) = (g.q, g.local);
        out[k] = gq[1] * q[2] - gq[2] * q[1];
        out[k + 1] = gq[2] * q[0] - gq[0] * q[2];
        out[k + 2] = gq[0] * q[1] - gq[1] * q[0];
        for i in 0..3 {
            out[k + 3 + i] = -(st.r[i][0] * gq[0] + st.r[i][1] * gq[1] + st.r[i][2] * gq[2]);
        }
    }
    fn state(&self, x: &[f64]) -> State {
        let mut s = self.base;
        s.size = [x[0].exp(), x[1].exp(), x[2].exp()];
        let mut k = 3;
        for i in 0..2 {
            if self.free[i].is_some() {
                s.eps[i] = x[k];
                k += 1;
            }
        }
        s.r = matmul(&self.base.r, &rodrigues([x[k], x[k + 1], x[k + 2]]));
        s.t = [x[k + 3], x[k + 4], x[k + 5]];
        s
    }
}

/// Solves the symmetric positive definite system `a·x = b` by Cholesky;
/// `None` if `a` is not positive definite.
fn cholesky_solve(a: &[f64], b: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    let mut y = vec![0.0; n];
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[i * n + k] * y[k]).sum();
        y[i] = (b[i] - s) / l[i * n + i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k * n + i] * x[k]).sum();
        x[i] = (y[i] - s) / l[i * n + i];
    }
    Some(x)
}

/// Levenberg–Marquardt from `start`; returns the refitted state and its cost.
fn refit(start: State, data: &Data, opts: &MatchOptions, iterations: u32) -> (State, f64) {
    let mut param = Param {
        base: start,
        free: free_exponents(start.kind, opts.eps_max as f64),
        // A hundredth of the truncation, a fraction of a voxel.
        min_log_size: (0.01 * data.truncation).ln(),
    };
    let n = param.dim();
    let m = data.points.len();
    let mut x = param.initial();
    param.project(&mut x);
    // Residuals and Jacobian rows come from one pass at a state, and an
    // accepted trial's are the next iteration's: the trial is evaluated
    // with its derivatives (the gauge's block computes them anyway), which
    // saves the residual and row passes of every accepted step.
    let (mut r0, mut jac) = (vec![0.0; m], vec![0.0; m * n]);
    let (mut r1, mut jac1) = (vec![0.0; m], vec![0.0; m * n]);
    let mut st = param.state(&x);
    let mut cost = residuals_and_rows(&st, &param, data, &mut r0, Some(&mut jac));
    let mut lambda = 1e-3;
    for iteration in 0..iterations {
        // Re-base on the current state, so the rotation increment is 0 where
        // the Jacobian is taken and ∂d/∂ω = ∇_q d × q holds exactly (the
        // rows at `st` were taken so).
        param.base = st;
        x = param.initial();
        let (jtj, jtr) = normal_equations(&jac, &r0, n);
        let last = iteration + 1 == iterations;
        let mut improved = false;
        for _ in 0..6 {
            let mut damped = jtj.clone();
            for a in 0..n {
                damped[a * n + a] += lambda * jtj[a * n + a].max(1e-12);
            }
            let neg: Vec<f64> = jtr.iter().map(|v| -v).collect();
            let Some(step) = cholesky_solve(&damped, &neg, n) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial: Vec<f64> = x.iter().zip(&step).map(|(a, b)| a + b).collect();
            param.project(&mut trial);
            let trial_state = param.state(&trial);
            let rows = (!last).then_some(&mut jac1[..]);
            let c = residuals_and_rows(&trial_state, &param, data, &mut r1, rows);
            if c.is_finite() && c < cost {
                let rel = (cost - c) / cost.max(1e-300);
                x = trial;
                cost = c;
                st = trial_state;
                std::mem::swap(&mut r0, &mut r1);
                std::mem::swap(&mut jac, &mut jac1);
                lambda = (lambda / 3.0).max(1e-9);
                improved = rel > 1e-6;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (param.state(&x), cost)
}

/// JᵀJ (full, row-major) and Jᵀr of the rows `jac` (n wide) and residuals
/// `r`, each sum in row order.
///
/// A zero row (a sample beyond the clip, or where the union's min or the
/// difference's max binds) adds ±0 to every sum, which leaves a sum as it
/// is (the sums start at +0 and never become −0), so it is skipped unless
/// its residual is not finite (0·∞ would make the sums NaN).
fn normal_equations(jac: &[f64], r: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut jtj = vec![0.0; n * n];
    let mut jtr = vec![0.0; n];
    for (row, ri) in jac.chunks_exact(n).zip(r) {
        if ri.is_finite() && row.iter().all(|v| *v == 0.0) {
            continue;
        }
        for a in 0..n {
            jtr[a] += row[a] * ri;
            for b in 0..=a {
                jtj[a * n + b] += row[a] * row[b];
            }
        }
    }
    for a in 0..n {
        for b in 0..a {
            jtj[b * n + a] = jtj[a * n + b];
        }
    }
    (jtj, jtr)
}

/// The residuals at `st` into `r` and, with `jac`, the weighted Jacobian rows
/// for `param`'s free parameters, re-based at `st` (the rotation increment 0
/// there); returns the cost Σ r², summed in index order as [`State::cost`]
/// does, so it has the same bits.
fn residuals_and_rows(st: &State, param: &Param, data: &Data, r: &mut [f64], jac: Option<&mut [f64]>) -> f64 {
    match jac {
        Some(jac) => residuals_with_rows(st, param, data, r, jac),
        None => st.residuals(data, r),
    }
    r.iter().map(|v| v * v).fold(0.0, |a, b| a + b)
}

/// The residuals and rows of [`residuals_and_rows`], in parallel over fixed
/// chunks (each row is independent).
fn residuals_with_rows(st: &State, param: &Param, data: &Data, r: &mut [f64], jac: &mut [f64]) {
    let n = param.dim();
    let t = data.truncation;
    let gauge = st.gauge();
    // Analytic rows, in parallel over fixed chunks (each row is independent).
    const ROWS: usize = 256;
    jac.par_chunks_mut(n * ROWS)
        .zip(r.par_chunks_mut(ROWS))
        .enumerate()
        .for_each(|(ci, (rows, res))| {
            let mut evals = [(0.0, DGrad::default()); LANES];
            for (bi, (block, rb)) in rows.chunks_mut(n * LANES).zip(res.chunks_mut(LANES)).enumerate() {
                let first = ci * ROWS + bi * LANES;
                let count = block.len() / n;
                st.distance_block::<true>(&gauge, &data.points[first..first + count], data.first_order, &mut evals);
                for (j, (row, rj)) in block.chunks_mut(n).zip(rb.iter_mut()).enumerate() {
                    let i = first + j;
                    let (d, g) = &evals[j];
                    *rj = data.residual(i, data.solid_distance(i, *d));
                    let other = data.others.as_ref().map_or(f64::INFINITY, |o| o[i]);
                    let floor = data.floor.as_ref().map_or(f64::NEG_INFINITY, |f| f[i]);
                    let (e, w) = if data.negative {
                        (-*d, -data.sqrt_w[i])
                    } else {
                        (*d, data.sqrt_w[i])
                    };
                    // The clip, the union's min and the difference's max
                    // pass no derivative where they bind.
                    if w == 0.0 || e > other || e < floor || d.abs() >= t {
                        row.fill(0.0);
                    } else {
                        param.row(st, g, row);
                        for v in row.iter_mut() {
                            *v *= w;
                        }
                    }
                }
            }
        });
}

/// The samples of [`shell`]: positions, TSDF values, `src`'s distances there
/// and the world box they were drawn from.
pub(super) struct Shell {
    pub(super) points: Vec<[f64; 3]>,
    pub(super) sdf: Vec<f64>,
    distance: Vec<f64>,
    region: WorldBox,
}

/// Grid voxels within the band of `src`'s surface, evenly thinned to at
/// most `max_samples` in index order.
///
/// How: a large primitive's box holds far more band voxels than the cap
/// (a body half the grid wide: some 50 000 for 2 000 kept), and every voxel
/// of the box used to get an exact distance before the thinning threw most
/// away. Now a first pass takes the distances of the voxels whose
/// [`voxel_hash`] lies in the lowest 1/[`PRESAMPLE`] of its range only, which
/// estimates the band's size. When the band is larger than
/// [`SAMPLE_SLACK`] × the cap, only the voxels below a hash threshold chosen
/// to keep about that many are scanned (a subset of the first pass, or a
/// second pass over the voxels the first did not see, merged with its);
/// otherwise the whole box is, as before. Either way the samples are then
/// evenly thinned to the cap in index order. A box of at most
/// [`PRESAMPLE`] × [`SAMPLE_SLACK`] × the cap voxels is scanned whole
/// (with [`MatchOptions::presample_small_boxes`], one of at most
/// [`SAMPLE_SLACK`] × the cap). The hash is
/// of the voxel's grid index, so the subsample is the same whatever the
/// thread count and from one call to the next for the same primitive.
pub(super) fn shell(src: &State, grid: &Tsdf, opts: &MatchOptions) -> Shell {
    let band = opts.band * grid.truncation();
    let gauge = src.gauge();
    // World AABB of the source's oriented box, dilated by the band.
    let (lo, hi) = src.dilated_box(band);
    let [bx, by, bz] = grid.index_box(lo, hi);
    let n = grid.n();
    // The box's band voxels whose hash is in [from, to); slabs in
    // parallel, concatenated in index order.
    let scan = |from: u64, to: u64| -> Vec<Sample> {
        let slabs: Vec<Vec<Sample>> = (bx.0..=bx.1)
            .into_par_iter()
            .map(|ix| {
                let mut out = Vec::new();
                let (mut row, mut values, mut index) = (Vec::new(), Vec::new(), Vec::new());
                for iy in by.0..=by.1 {
                    // One row at a time, its distances as vector blocks.
                    row.clear();
                    values.clear();
                    index.clear();
                    for iz in bz.0..=bz.1 {
                        let g = (ix * n + iy) * n + iz;
                        if from != 0 || to != u64::MAX {
                            let h = voxel_hash(g);
                            if h < from || h >= to {
                                continue;
                            }
                        }
                        let v = grid.get(ix, iy, iz) as f64;
                        if v.is_finite() {
                            row.push(grid.point(ix, iy, iz));
                            values.push(v);
                            index.push(g);
                        }
                    }
                    src.for_distances(&gauge, &row, opts.first_order, |i, d| {
                        if d.abs() <= band {
                            out.push((index[i], row[i], values[i], d));
                        }
                    });
                }
                out
            })
            .collect();
        slabs.concat()
    };
    let voxels = (bx.1 + 1 - bx.0) * (by.1 + 1 - by.0) * (bz.1 + 1 - bz.0);
    let want = SAMPLE_SLACK * opts.max_samples;
    let whole = if opts.presample_small_boxes {
        want
    } else {
        PRESAMPLE * want
    };
    let mut all = if voxels <= whole {
        // Too small a box for the estimate to pay.
        scan(0, u64::MAX)
    } else {
        let first_threshold = u64::MAX / PRESAMPLE as u64;
        let first = scan(0, first_threshold);
        let estimate = first.len() * PRESAMPLE;
        // A second pass scans only the voxels the first did not: merged in
        // index order, the two are the one scan below the new threshold.
        let rest = |first: Vec<Sample>, threshold: u64| merge_by_index(first, scan(first_threshold, threshold));
        if estimate <= want {
            rest(first, u64::MAX)
        } else {
            let share = want as f64 / estimate as f64;
            let threshold = (u64::MAX as f64 * share) as u64;
            if threshold <= first_threshold {
                let mut kept = first;
                kept.retain(|v| voxel_hash(v.0) < threshold);
                kept
            } else {
                rest(first, threshold)
            }
        }
    };
    if all.len() > opts.max_samples {
        // Deterministic even thinning in index order.
        let m = all.len();
        all = (0..opts.max_samples).map(|i| all[i * m / opts.max_samples]).collect();
    }
    Shell {
        points: all.iter().map(|v| v.1).collect(),
        sdf: all.iter().map(|v| v.2).collect(),
        distance: all.iter().map(|v| v.3).collect(),
        region: (lo, hi),
    }
}

/// A voxel of [`shell`]: grid index, position, TSDF value, distance.
type Sample = (usize, [f64; 3], f64, f64);

/// Two lists of distinct voxels, each in grid index order, as one in
/// index order.
fn merge_by_index(a: Vec<Sample>, b: Vec<Sample>) -> Vec<Sample> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut a, mut b) = (a.into_iter().peekable(), b.into_iter().peekable());
    loop {
        let take_a = match (a.peek(), b.peek()) {
            (Some(x), Some(y)) => x.0 < y.0,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => break,
        };
        out.extend(if take_a { a.next() } else { b.next() });
    }
    out
}

/// The first pass of [`shell`] computes distances for one voxel in this many.
const PRESAMPLE: usize = 16;

/// [`shell`] scans about this many times the cap of band voxels before the
/// even thinning, so that the thinned samples still spread over the band.
const SAMPLE_SLACK: usize = 2;

/// Gathers the residual voxels around a source superquadric (grid frame).
/// Returns the samples and the source's distances there.
fn gather(src: &State, larger: &[&Inside<'_>], grid: &Tsdf, opts: &MatchOptions) -> (Data, Vec<f64>) {
    let trunc = grid.truncation();
    let shell = shell(src, grid, opts);
    let sigma = 0.5 * trunc;
    let mut sqrt_w: Vec<f64> = (0..shell.points.len())
        .map(|i| {
            let (p, s) = (shell.points[i], shell.sdf[i]);
            if s >= 0.0 {
                1.0
            } else if larger.iter().any(|o| inside(o, p)) {
                0.0
            } else {
                let r = shell.distance[i].clamp(-trunc, trunc) - s;
                (-(r * r) / (4.0 * sigma * sigma)).exp()
            }
        })
        .collect();
    let Shell {
        mut points,
        mut sdf,
        mut distance,
        region,
    } = shell;
    // A sample of weight 0 has residual ±0 and a zero Jacobian row at every
    // state, so it adds +0 to every sum of the refit and of the choice:
    // leaving it out changes no bit and saves its distance at every trial.
    // (A distance is NaN only at a NaN state, and then at every sample, so
    // such a trial is refused either way.) Unless none would be left, which
    // `match_one` treats as no data.
    if sqrt_w.contains(&0.0) && sqrt_w.iter().any(|w| *w != 0.0) {
        let keep: Vec<bool> = sqrt_w.iter().map(|w| *w != 0.0).collect();
        let mut k = keep.iter();
        points.retain(|_| *k.next().unwrap_or(&true));
        for v in [&mut sdf, &mut distance, &mut sqrt_w] {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&true));
        }
    }
    let data = Data {
        points,
        sdf,
        sqrt_w,
        truncation: trunc,
        first_order: opts.first_order,
        others: None,
        floor: None,
        negative: false,
        region,
    };
    (data, distance)
}

/// Refits every primitive, its type kept, against the misfit of the whole
/// union to the TSDF: Σ (clip(min(d, d_others), ±τ) − TSDF)² over the voxels
/// within the band of its surface, d_others the distance of the union of the
/// other primitives, held fixed. One pass, largest primitive first, each
/// against the others' latest state (Gauss–Seidel; the Jacobian columns and
/// the gathers run in parallel, so the result does not depend on the thread
/// count). A refit is kept only if it lowers the misfit, stays in its sampled
/// region and does not lower the union's IoU with {TSDF < 0} on the samples.
///
/// Why: each primitive's matching refit weighs interior voxels by how well
/// the source explains them, so that it is not dragged into a neighbour's
/// part; it cannot see which interior no primitive covers, nor where it
/// sticks out beside a neighbour. Under the union's distance a voxel another
/// primitive already explains costs nothing either way, and interior that no
/// one covers pulls the closest primitive over it.
pub fn refine_union(prims: &[Primitive], grid: &Tsdf, opts: &MatchOptions) -> Result<Vec<Primitive>> {
    refine_solid(prims, prims.len(), grid, opts, 1)
}

/// [`refine_union`] generalized to a difference (spec §7.5): the first
/// `positives` of `prims` are positive, the rest negative, and the misfit is
/// that of the solid's distance max(min_i d⁺_i, −min_j d⁻_j) to the TSDF
/// (clipped to ±τ), over at most `sweeps` Gauss–Seidel passes (fewer when a
/// pass changes nothing). With no negative and one sweep it is
/// [`refine_union`], bit for bit.
///
/// How: primitive k under refit meets the solid as max(min(±d_k, other),
/// floor), with the others' distances held fixed: for a positive, other =
/// the other positives' union and floor = −(the negatives' union); for a
/// negative, the sign is − (its outside is the solid's inside), no other,
/// and floor = max(the positives' union, −(the other negatives' union)).
/// The Jacobian row of a sample is then ±∂d_k where neither the min nor the
/// max binds and 0 where one does.
///
/// Why Gauss–Seidel and not one Levenberg–Marquardt over every primitive's
/// parameters at once: in the non-smooth solid distance each sample's
/// distance is one primitive's, so each Jacobian row has one non-zero block
/// and JᵀJ is block diagonal; a joint step is one step per primitive under
/// a shared damping. Passes that refit each primitive against the others'
/// latest state do the same, each with its own damping and guard (lower
/// misfit, in its sampled region, no lower sample IoU), on the solver the
/// matching stage has.
pub fn refine_solid(
    prims: &[Primitive],
    positives: usize,
    grid: &Tsdf,
    opts: &MatchOptions,
    sweeps: usize,
) -> Result<Vec<Primitive>> {
    let trunc = grid.truncation();
    let margin = opts.band * trunc;
    let positives = positives.min(prims.len());
    let mut pos = Union::new(&prims[..positives], trunc);
    let mut neg = Union::new(&prims[positives..], trunc);
    let mut out = prims.to_vec();
    // Largest first, so that small parts refit against the final state of
    // the parts they sit on; ties in index order.
    let mut order: Vec<usize> = (0..prims.len()).collect();
    let volumes: Vec<f64> = prims.iter().map(Primitive::volume).collect();
    order.sort_by(|&a, &b| volumes[b].total_cmp(&volumes[a]).then(a.cmp(&b)));
    for _ in 0..sweeps {
        let mut changed = false;
        for &i in &order {
            let negative = i >= positives;
            let src = if negative {
                neg.states[i - positives]
            } else {
                pos.states[i]
            };
            let Shell {
                points,
                sdf,
                distance,
                region,
            } = shell(&src, grid, opts);
            if points.is_empty() {
                continue;
            }
            let (others, floor) = if negative {
                let p = pos.others_distance(&points, &[], opts.first_order);
                let o = neg.others_distance(&points, &[i - positives], opts.first_order);
                (None, Some(p.iter().zip(&o).map(|(p, o)| p.max(-o)).collect()))
            } else {
                let o = pos.others_distance(&points, &[i], opts.first_order);
                let f = (positives < prims.len()).then(|| {
                    let n = neg.others_distance(&points, &[], opts.first_order);
                    n.iter().map(|v| -v).collect()
                });
                (Some(o), f)
            };
            let data = Data {
                sqrt_w: vec![1.0; points.len()],
                points,
                sdf,
                truncation: trunc,
                first_order: opts.first_order,
                others,
                floor,
                negative,
                region,
            };
            // The shell holds the source's distances at the samples.
            let (before, iou_before) = data.cost_and_iou(&distance);
            let (s, c) = refit(src, &data, opts, opts.union_iterations);
            // The sample IoU guard: a lower misfit bought by giving up covered
            // interior (a thin part thinned further) is refused.
            if c < before && s.within(&data.region, margin) && s.sample_iou(&data) >= iou_before {
                out[i] = s.to_primitive()?;
                let state = State::from_primitive(&out[i]);
                if negative {
                    neg.set(i - positives, state);
                } else {
                    pos.set(i, state);
                }
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    Ok(out)
}

/// The primitives of a union under refit: each state, its gauge and its box
/// dilated by the truncation τ (beyond it the distance reads +τ and cannot
/// change the union), kept together as states change.
pub(super) struct Union {
    pub(super) states: Vec<State>,
    gauges: Vec<Gauge>,
    boxes: Vec<WorldBox>,
    trunc: f64,
}

impl Union {
    pub(super) fn new(prims: &[Primitive], trunc: f64) -> Union {
        let states: Vec<State> = prims.iter().map(State::from_primitive).collect();
        Union {
            gauges: states.iter().map(State::gauge).collect(),
            boxes: states.iter().map(|s| s.dilated_box(trunc)).collect(),
            states,
            trunc,
        }
    }

    /// Replaces primitive `i`'s state.
    pub(super) fn set(&mut self, i: usize, state: State) {
        self.gauges[i] = state.gauge();
        self.boxes[i] = state.dilated_box(self.trunc);
        self.states[i] = state;
    }

    /// The union distance of every primitive but those in `skip` at
    /// `points`, clipped to ±τ: per chunk of points, each primitive
    /// evaluates the points inside its box as blocks.
    pub(super) fn others_distance(&self, points: &[[f64; 3]], skip: &[usize], first_order: bool) -> Vec<f64> {
        let trunc = self.trunc;
        let mut others = vec![0.0; points.len()];
        points
            .par_chunks(LANES * 8)
            .zip(others.par_chunks_mut(LANES * 8))
            .for_each(|(pts, out)| {
                out.fill(trunc);
                let mut idx = Vec::with_capacity(pts.len());
                let mut sel = Vec::with_capacity(pts.len());
                // A primitive whose box misses the chunk's has no point to
                // evaluate.
                let chunk = bounds(pts.iter());
                for j in (0..self.states.len()).filter(|j| !skip.contains(j) && boxes_meet(&self.boxes[*j], &chunk)) {
                    idx.clear();
                    sel.clear();
                    let b = &self.boxes[j];
                    for (k, p) in pts.iter().enumerate() {
                        if (0..3).all(|a| p[a] >= b.0[a] && p[a] <= b.1[a]) {
                            idx.push(k);
                            sel.push(*p);
                        }
                    }
                    self.states[j].for_distances(&self.gauges[j], &sel, first_order, |m, d| {
                        let o = &mut out[idx[m]];
                        *o = o.min(d);
                    });
                }
                for o in out.iter_mut() {
                    *o = o.max(-trunc);
                }
            });
        others
    }
}

/// Refits `start` (its type kept) so that the union of it with primitives
/// whose clipped union distance at `points` is `others` meets the TSDF
/// values `sdf` there; `outside_weight` weighs the samples outside the
/// shape (TSDF > 0), 1 the rest. Returns the refit, its cost, and its and
/// the start's sample IoU; `None` when the refit left the samples' box
/// (grown by the band), where nothing constrains it.
#[allow(clippy::too_many_arguments)] // the refit's data, each used once; a struct would only rename them
pub(super) fn refit_in_union(
    start: State,
    points: &[[f64; 3]],
    sdf: &[f64],
    others: &[f64],
    trunc: f64,
    outside_weight: f64,
    iterations: u32,
    opts: &MatchOptions,
) -> Option<(State, f64)> {
    let (lo, hi) = bounds(points.iter());
    let w = outside_weight.sqrt();
    let data = Data {
        sqrt_w: sdf.iter().map(|&s| if s > 0.0 { w } else { 1.0 }).collect(),
        points: points.to_vec(),
        sdf: sdf.to_vec(),
        truncation: trunc,
        first_order: opts.first_order,
        others: Some(others.to_vec()),
        floor: None,
        negative: false,
        region: (lo, hi),
    };
    let (s, c) = refit(start, &data, opts, iterations);
    s.within(&data.region, opts.band * trunc).then_some((s, c))
}

fn match_one(source: &Primitive, larger: &[&Inside<'_>], grid: &Tsdf, opts: &MatchOptions) -> Result<Matched> {
    let src = State::from_primitive(source);
    let (data, distance) = gather(&src, larger, grid, opts);
    let source_cost = data.cost_and_iou(&distance).0;
    if data.points.is_empty() {
        // Nothing to refit against: classify only.
        let mut s = src;
        let [c1, c2] = [ExponentClass::of(s.eps[0] as f32), ExponentClass::of(s.eps[1] as f32)];
        s.kind = type_of(c1, c2);
        return Ok(Matched {
            primitive: s.to_primitive()?,
            source_cost,
            candidates: vec![Candidate {
                kind: s.kind,
                dual: false,
                cost: source_cost,
            }],
        });
    }
    let mut fits = Vec::new();
    let mut tried = Vec::new();
    let margin = opts.band * grid.truncation();
    for (start, dual) in candidates(&src, opts) {
        let (s, c) = refit(start, &data, opts, opts.max_iterations);
        // An escaped refit keeps the candidate's start (classification only).
        let (s, c) = if s.within(&data.region, margin) {
            (s, c)
        } else {
            (start, start.cost(&data))
        };
        tried.push(Candidate {
            kind: s.kind,
            dual,
            cost: c,
        });
        fits.push((s, c));
    }
    let lowest = fits.iter().map(|f| f.1).fold(f64::INFINITY, f64::min);
    let weight: f64 = data.sqrt_w.iter().map(|w| w * w).sum();
    let noise = (opts.tie_rms * data.truncation).powi(2) * weight;
    let complexity = |s: &State| free_exponents(s.kind, opts.eps_max as f64).iter().flatten().count();
    // First the simplest among the near-best, then the lowest cost; ties keep
    // the earlier candidate, so the choice is deterministic.
    let state = fits
        .iter()
        .filter(|(_, c)| *c <= lowest * (1.0 + opts.tie_tolerance) + noise)
        .min_by(|a, b| {
            complexity(&a.0)
                .cmp(&complexity(&b.0))
                .then(a.1.partial_cmp(&b.1).unwrap_or(std::cmp::Ordering::Equal))
        })
        .map(|f| f.0)
        .unwrap_or(src);
    Ok(Matched {
        primitive: state.to_primitive()?,
        source_cost,
        candidates: tried,
    })
}

/// The import's matching stage: every part's superquadrics matched on its
/// own grid ([`match_primitives`]), the parts in parallel.
pub(crate) fn run(state: &mut super::state::State, opts: &super::ImportOptions) -> Result<()> {
    let ranges = state.part_ranges();
    let total = state.primitives.len();
    (state.progress)(super::Stage::Match, 0, total);
    let st = &*state;
    let matched: Vec<Vec<(Primitive, Matched)>> = ranges
        .par_iter()
        .enumerate()
        .map(|(part, r)| {
            if st.parts[part].fallback {
                // A bounding-box primitive has no fit to match (`fit.rs`).
                let keep = |p: &super::state::Placed| {
                    let m = Matched {
                        primitive: p.primitive,
                        source_cost: 0.0,
                        candidates: Vec::new(),
                    };
                    (p.primitive, m)
                };
                return Ok(st.primitives[r.clone()].iter().map(keep).collect());
            }
            if r.is_empty() {
                return Ok(Vec::new());
            }
            let in_grid = st.to_grid(part, r.clone())?;
            match_primitives(&in_grid, st.parts[part].grid()?, &opts.matching)?
                .into_iter()
                .map(|m| Ok((st.from_grid(part, &m.primitive)?, m)))
                .collect()
        })
        .collect::<Result<_>>()?;
    for (placed, (p, m)) in state.primitives.iter_mut().zip(matched.into_iter().flatten()) {
        placed.primitive = p;
        placed.source_cost = m.source_cost;
        placed.candidates = m.candidates;
    }
    (state.progress)(super::Stage::Match, total, total);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::import::prune::tests::{box_sdf, boxes_tsdf, cuboid};

    /// A random state of `kind` with exponents inside its classes.
    fn random_state(kind: PrimType, next: &mut impl FnMut() -> f64) -> State {
        let (c1, c2) = kind.classes().unwrap_or((ExponentClass::Mid, ExponentClass::Mid));
        let pick = |c: ExponentClass, x: f64| match c {
            ExponentClass::Low => 0.3,
            ExponentClass::Mid => 0.6 + 1.2 * x,
            ExponentClass::High => 2.3 + 1.5 * x,
        };
        State {
            kind,
            size: [0.2 + 0.3 * next(), 0.2 + 0.3 * next(), 0.2 + 0.3 * next()],
            eps: [pick(c1, next()), pick(c2, next())],
            r: rotation_matrix([3.0 * next() as f32, next() as f32 - 0.5, 2.0 * next() as f32]),
            t: [next() - 0.5, next() - 0.5, next() - 0.5],
        }
    }

    /// The refit takes its cost from the pass that also gives the Jacobian
    /// rows, and reuses an accepted trial's rows: the same refit only if that
    /// pass's residuals and cost are [`State::residuals`] and
    /// [`State::cost`] bit for bit, with and without the others' union, and
    /// in a difference (a floor; a negative primitive).
    #[test]
    fn the_rows_pass_gives_the_cost_bits() {
        let mut seed = 21u64;
        let mut next = || crate::testing::lcg(&mut seed);
        for kind in PrimType::ALL {
            let st = random_state(kind, &mut next);
            let m = 700;
            let points: Vec<[f64; 3]> = (0..m).map(|_| [0, 1, 2].map(|_| 1.4 * next() - 0.7)).collect();
            let sdf: Vec<f64> = (0..m).map(|_| 0.1 * next() - 0.05).collect();
            let sqrt_w: Vec<f64> = (0..m).map(|i| if i % 9 == 0 { 0.0 } else { next() }).collect();
            let others: Vec<f64> = (0..m).map(|_| 0.1 * next() - 0.05).collect();
            let floor: Vec<f64> = (0..m).map(|_| 0.1 * next() - 0.05).collect();
            for (first_order, others, floor, negative) in [
                (true, None, None, false),
                (false, None, None, false),
                (true, Some(others.clone()), None, false),
                (true, Some(others), Some(floor.clone()), false),
                (true, None, Some(floor), true),
            ] {
                let data = Data {
                    points: points.clone(),
                    sdf: sdf.clone(),
                    sqrt_w: sqrt_w.clone(),
                    truncation: 0.04,
                    first_order,
                    others,
                    floor,
                    negative,
                    region: ([-1.0; 3], [1.0; 3]),
                };
                let param = Param {
                    base: st,
                    free: free_exponents(kind, 4.0),
                    min_log_size: -20.0,
                };
                let (mut r, mut jac) = (vec![0.0; m], vec![0.0; m * param.dim()]);
                let c = residuals_and_rows(&st, &param, &data, &mut r, Some(&mut jac));
                assert_eq!(c.to_bits(), st.cost(&data).to_bits(), "{kind:?}");
                let mut r1 = vec![0.0; m];
                st.residuals(&data, &mut r1);
                assert!(r.iter().zip(&r1).all(|(a, b)| a.to_bits() == b.to_bits()), "{kind:?}");
                assert_eq!(
                    residuals_and_rows(&st, &param, &data, &mut r1, None).to_bits(),
                    c.to_bits()
                );
            }
        }
    }

    /// The shortcuts of the hot loops answer as the plain code they
    /// replaced, bit for bit: the box-first inside test as
    /// [`Primitive::contains`] (also on and a hair off the surface), the
    /// union distance with boxes culled per chunk as every primitive's
    /// distance at every point of its box, the normal equations with zero
    /// rows skipped as the full sums, and [`State::cost_and_iou`] as
    /// [`State::cost`] and a direct count.
    #[test]
    fn shortcuts_give_the_plain_bits() {
        let mut seed = 29u64;
        let mut next = || crate::testing::lcg(&mut seed);
        let mut prims = Vec::new();
        for kind in PrimType::ALL {
            for _ in 0..3 {
                prims.push(random_state(kind, &mut next).to_primitive().unwrap());
            }
        }
        let mut points: Vec<[f64; 3]> = (0..3000).map(|_| [0, 1, 2].map(|_| 2.0 * next() - 1.0)).collect();
        for p in &prims {
            let (pose, gauge, s) = (p.pose(), p.gauge_rules(), p.size().map(f64::from));
            for _ in 0..40 {
                let dir = [next() - 0.5, next() - 0.5, next() - 0.5];
                let g = gauge.eval([0, 1, 2].map(|k| dir[k] / s[k]));
                for f in [1.0 - 1e-12, 1.0, 1.0 + 1e-12] {
                    points.push(pose.to_world(dir.map(|v| f * v / g)));
                }
            }
        }
        for p in &prims {
            let o = (p.placed().world_box(), p.placed());
            for x in &points {
                assert_eq!(inside(&o, *x), p.contains(*x), "{p:?} {x:?}");
            }
        }
        let trunc = 0.05;
        let union = Union::new(&prims, trunc);
        for first_order in [true, false] {
            let skip = [2, 7];
            let got = union.others_distance(&points, &skip, first_order);
            for (x, got) in points.iter().zip(&got) {
                let mut want = trunc;
                for j in (0..prims.len()).filter(|j| !skip.contains(j)) {
                    let b = &union.boxes[j];
                    if (0..3).all(|a| x[a] >= b.0[a] && x[a] <= b.1[a]) {
                        let mut d = [0.0];
                        union.states[j].distances(&union.gauges[j], &[*x], first_order, &mut d);
                        want = want.min(d[0]);
                    }
                }
                assert_eq!(got.to_bits(), want.max(-trunc).to_bits(), "{x:?}");
            }
        }
        let n = 11;
        let m = 500;
        let mut jac: Vec<f64> = (0..m * n).map(|_| next() - 0.5).collect();
        let r: Vec<f64> = (0..m).map(|_| next() - 0.5).collect();
        for i in (0..m).filter(|i| i % 3 != 0) {
            jac[i * n..(i + 1) * n].fill(if i % 2 == 0 { 0.0 } else { -0.0 });
        }
        let (jtj, jtr) = normal_equations(&jac, &r, n);
        let (mut full, mut full_r) = (vec![0.0; n * n], vec![0.0; n]);
        for i in 0..m {
            for a in 0..n {
                full_r[a] += jac[i * n + a] * r[i];
                for b in 0..n {
                    full[a * n + b] += jac[i * n + a] * jac[i * n + b];
                }
            }
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&jtr), bits(&full_r));
        assert_eq!(bits(&jtj), bits(&full));
        // A zero row with an infinite residual still makes the sums NaN.
        let mut r_inf = r.clone();
        r_inf[1] = f64::INFINITY;
        assert!(normal_equations(&jac, &r_inf, n).1.iter().all(|v| v.is_nan()));
        let st = State::from_primitive(&prims[4]);
        let m = points.len();
        let data = Data {
            points: points.clone(),
            sdf: (0..m).map(|_| 0.1 * next() - 0.05).collect(),
            sqrt_w: vec![1.0; m],
            truncation: trunc,
            first_order: true,
            others: Some(union.others_distance(&points, &[4], true)),
            floor: None,
            negative: false,
            region: ([-1.0; 3], [1.0; 3]),
        };
        let (cost, iou) = st.cost_and_iou(&data);
        assert_eq!(cost.to_bits(), st.cost(&data).to_bits());
        let (mut inter, mut uni) = (0, 0);
        st.for_solid_distances(&data, |i, d| {
            inter += (d < 0.0 && data.sdf[i] < 0.0) as usize;
            uni += (d < 0.0 || data.sdf[i] < 0.0) as usize;
        });
        assert!(inter > 0 && inter < uni);
        assert_eq!(iou, inter as f64 / uni as f64);
    }

    /// A lane of [`State::distance_block`] gives the one-point
    /// [`State::distance_at`]'s bits, value and derivatives, for every type,
    /// both distances, points inside, outside, on the axes and at the centre,
    /// and a partial block; so does [`State::distances`] over several blocks.
    #[test]
    fn blocks_give_the_one_point_bits() {
        let mut seed = 5u64;
        let mut next = || crate::testing::lcg(&mut seed);
        for kind in PrimType::ALL {
            for _ in 0..6 {
                let st = random_state(kind, &mut next);
                let gauge = st.gauge();
                let mut points: Vec<[f64; 3]> = (0..LANES + 7)
                    .map(|_| [next() * 1.4 - 0.7, next() * 1.4 - 0.7, next() * 1.4 - 0.7])
                    .collect();
                // The centre and points on the local axes (n = 0 in a level).
                points[0] = st.t;
                for (k, p) in points[1..4].iter_mut().enumerate() {
                    *p = [0, 1, 2].map(|i| st.t[i] + st.r[i][k] * 0.1);
                }
                for first_order in [false, true] {
                    for block in points.chunks(LANES) {
                        let mut out = [(0.0, DGrad::default()); LANES];
                        st.distance_block::<true>(&gauge, block, first_order, &mut out);
                        for (p, (d, g)) in block.iter().zip(&out) {
                            let (d1, g1) = st.distance_at::<true>(&gauge, *p, first_order);
                            assert_eq!(d.to_bits(), d1.to_bits(), "{kind:?} {p:?}");
                            let bits = |g: &DGrad| {
                                [g.local, g.q, g.log_size]
                                    .concat()
                                    .iter()
                                    .chain(&g.eps)
                                    .map(|v| v.to_bits())
                                    .collect::<Vec<_>>()
                            };
                            assert_eq!(bits(g), bits(&g1), "{kind:?} {p:?}");
                        }
                        let mut d = vec![0.0; block.len()];
                        st.distances(&gauge, block, first_order, &mut d);
                        for (p, d) in block.iter().zip(&d) {
                            assert_eq!(d.to_bits(), st.distance(&gauge, *p, first_order).to_bits());
                        }
                    }
                    // More than one block in one call: each lane lands at its point.
                    let mut all = vec![0.0; points.len()];
                    st.distances(&gauge, &points, first_order, &mut all);
                    for (p, d) in points.iter().zip(&all) {
                        assert_eq!(d.to_bits(), st.distance(&gauge, *p, first_order).to_bits());
                    }
                }
            }
        }
    }

    /// The analytic Jacobian rows of the refit agree with central differences
    /// of the distance through [`Param::state`]: everywhere for the radial
    /// distance (its derivatives are exact), and on the surface for the
    /// first-order and extrusion distances (where Gauss–Newton's dropped term
    /// vanishes), for every type.
    #[test]
    fn analytic_rows_match_central_differences() {
        let mut seed = 17u64;
        let mut next = || crate::testing::lcg(&mut seed);
        for kind in PrimType::ALL {
            for case in 0..40 {
                let base = random_state(kind, &mut next);
                let gauge = base.gauge();
                let param = Param {
                    base,
                    free: free_exponents(kind, 4.0),
                    min_log_size: -20.0,
                };
                let x0 = param.initial();
                let dir = [next() - 0.5, next() - 0.5, next() - 0.5];
                let world =
                    |l: [f64; 3]| [0, 1, 2].map(|k| base.t[k] + (0..3).map(|j| base.r[k][j] * l[j]).sum::<f64>());
                for first_order in [false, true] {
                    let local = if first_order {
                        // Onto the surface along the ray: g is homogeneous of degree 1.
                        let g = gauge.eval([0, 1, 2].map(|k| dir[k] / base.size[k]));
                        dir.map(|v| v / g)
                    } else {
                        dir.map(|v| 1.5 * v)
                    };
                    let p = world(local);
                    let (d, g) = base.distance_at::<true>(&gauge, p, first_order);
                    assert!((d - base.distance(&gauge, p, first_order)).abs() < 1e-12);
                    let mut row = vec![0.0; param.dim()];
                    param.row(&base, &g, &mut row);
                    for k in 0..param.dim() {
                        let h = 1e-6;
                        let (mut xp, mut xm) = (x0.clone(), x0.clone());
                        xp[k] += h;
                        xm[k] -= h;
                        let fd = (param.state(&xp).distance(&gauge_of(&param, &xp), p, first_order)
                            - param.state(&xm).distance(&gauge_of(&param, &xm), p, first_order))
                            / (2.0 * h);
                        assert!(
                            (fd - row[k]).abs() < 1e-4 * (1.0 + fd.abs()),
                            "{kind:?} case {case} first_order {first_order} slot {k}: analytic {} vs {fd}",
                            row[k]
                        );
                    }
                }
            }
        }
    }

    /// The gauge of the state at `x`, exponents unrounded (the refit's f32
    /// rounding in [`State::gauge`] would swamp a central difference).
    fn gauge_of(param: &Param, x: &[f64]) -> Gauge {
        let s = param.state(x);
        Gauge::with_exponents(s.kind, s.eps)
    }

    #[test]
    fn flat_ended_types_use_the_extrusion_distance() {
        let cub = State::from_primitive(&cuboid([0.0; 3], [0.5, 0.2, 0.1]));
        let g = cub.gauge();
        // (The sizes are f32.)
        let close = |a: f64, b: f64| (a - b).abs() < 1e-7;
        // Beside a face, inside, beyond an edge and beyond a corner: the box's
        // exact Euclidean signed distance.
        assert!(close(cub.distance(&g, [0.0, 0.5, 0.0], true), 0.3));
        assert!(close(cub.distance(&g, [0.0, 0.15, 0.0], true), -0.05));
        assert!(close(cub.distance(&g, [0.0, 0.5, 0.5], true), 0.3f64.hypot(0.4)));
        assert!(close(
            cub.distance(&g, [0.8, 0.6, 0.4], true),
            (0.09f64 + 0.16 + 0.09).sqrt()
        ));
        // A circular cylinder (ε2 = 1) of radius 0.3, half-height 0.2: beyond
        // the rim the distance is hypot(ρ − 0.3, z − 0.2).
        let cyl = Primitive::new(
            PrimType::SuperellipticCylinder,
            [0.3, 0.3, 0.2],
            [0.1, 1.0],
            [0.0; 3],
            [0.0; 3],
        )
        .unwrap();
        let cyl = State::from_primitive(&cyl);
        let g = cyl.gauge();
        let p = [0.5 * 0.6f64, 0.5 * 0.8, 0.5];
        assert!((cyl.distance(&g, p, true) - 0.2f64.hypot(0.3)).abs() < 1e-6);
        assert!((cyl.distance(&g, [0.0, 0.0, 0.15], true) + 0.05).abs() < 1e-7);
    }

    #[test]
    fn union_refit_closes_a_gap_and_keeps_exact_fits() {
        // Two boxes side by side, x ∈ [−0.6, 0] and [0, 0.6]; the right one
        // was fitted too narrow, leaving interior between x = 0.4 and 0.6
        // that no primitive covers.
        let grid = boxes_tsdf(
            41,
            &[([-0.3, 0.0, 0.0], [0.3, 0.3, 0.3]), ([0.3, 0.0, 0.0], [0.3, 0.3, 0.3])],
        );
        let left = cuboid([-0.3, 0.0, 0.0], [0.3, 0.3, 0.3]);
        let right = cuboid([0.2, 0.0, 0.0], [0.2, 0.3, 0.3]);
        let out = refine_union(&[left, right], &grid, &MatchOptions::DEFAULT).unwrap();
        assert_eq!(out.len(), 2);
        assert!(out.iter().all(|p| p.kind() == PrimType::Cuboid));
        // The right box now reaches x = 0.6 (within a tenth of a voxel).
        let reach = out[1].translation()[0] + out[1].size()[0];
        assert!((reach - 0.6).abs() < 0.005, "{:?}", out[1]);
        // The left one was exact: whatever it moved, it still is.
        for k in 0..3 {
            assert!((out[0].translation()[k] - left.translation()[k]).abs() < 0.005);
            assert!((out[0].size()[k] - left.size()[k]).abs() < 0.005);
        }
    }

    /// The difference refit moves a positive and a negative that were
    /// fitted a voxel off back onto a box with a pocket (the exact SDF of
    /// box − box), whatever the thread count, and with no negative is the
    /// union refit.
    #[test]
    fn difference_refit_recovers_a_pocket() {
        let (body, hole) = (([0.0; 3], [0.5, 0.35, 0.3]), ([0.0, 0.0, 0.2], [0.3, 0.2, 0.3]));
        let grid = crate::testing::grid_from(41, 2.0, |p| box_sdf(p, body).max(-box_sdf(p, hole)));
        let h = grid.spacing() as f32;
        // The positive a voxel too wide in x, the negative a voxel too
        // shallow (its floor a voxel high) and half a voxel narrow in y.
        let pos = cuboid([0.0; 3], [0.5 + h, 0.35, 0.3]);
        let neg = cuboid([0.0, 0.0, 0.2 + 0.5 * h], [0.3, 0.2 - 0.5 * h, 0.3 - 0.5 * h]);
        let out = refine_solid(&[pos, neg], 1, &grid, &MatchOptions::DEFAULT, 3).unwrap();
        let err = |p: &Primitive, (c, e): ([f64; 3], [f64; 3]), axes: &[usize]| {
            axes.iter()
                .map(|&k| {
                    let (t, s) = (f64::from(p.translation()[k]), f64::from(p.size()[k]));
                    ((t - s) - (c[k] - e[k])).abs().max(((t + s) - (c[k] + e[k])).abs())
                })
                .fold(0.0, f64::max)
        };
        // Within a tenth of a voxel on every face the data sees (the
        // negative's top face lies above the positive: nothing holds it).
        let tol = 0.1 * grid.spacing();
        assert!(err(&out[0], body, &[0, 1, 2]) < tol, "{:?}", out[0]);
        let floor = f64::from(out[1].translation()[2] - out[1].size()[2]);
        assert!((floor - (hole.0[2] - hole.1[2])).abs() < tol, "{:?}", out[1]);
        assert!(err(&out[1], hole, &[0, 1]) < tol, "{:?}", out[1]);
        // The same bits on one thread and on three.
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let again = pool.install(|| refine_solid(&[pos, neg], 1, &grid, &MatchOptions::DEFAULT, 3));
            assert_eq!(again.unwrap(), out, "{threads} threads");
        }
        // All positive and one sweep: the union refit.
        assert_eq!(
            refine_solid(&[pos, neg], 2, &grid, &MatchOptions::DEFAULT, 1).unwrap(),
            refine_union(&[pos, neg], &grid, &MatchOptions::DEFAULT).unwrap()
        );
    }

    #[test]
    fn neighbours_near_boundaries() {
        assert_eq!(neighbours(1.0, 0.1), vec![ExponentClass::Mid]);
        assert_eq!(neighbours(0.45, 0.1), vec![ExponentClass::Low, ExponentClass::Mid]);
        assert_eq!(neighbours(1.95, 0.1), vec![ExponentClass::Mid, ExponentClass::High]);
    }

    /// [`shell`]'s second pass over only the voxels the first did not see,
    /// merged with the first's, gives the samples of the plain rule: every
    /// band voxel of the box in index order, kept when its hash is below
    /// the threshold the estimate chose, then thinned evenly; with caps
    /// that take each branch (whole box, the first pass's subset, a second
    /// pass, the whole band) and with and without the small-box presample.
    #[test]
    fn the_shell_reuses_its_first_pass() {
        fn plain(src: &State, grid: &Tsdf, opts: &MatchOptions) -> Vec<(usize, u64, u64, u64)> {
            let band = opts.band * grid.truncation();
            let gauge = src.gauge();
            let [bx, by, bz] = grid.index_box(src.dilated_box(band).0, src.dilated_box(band).1);
            let n = grid.n();
            let mut all = Vec::new();
            for ix in bx.0..=bx.1 {
                for iy in by.0..=by.1 {
                    for iz in bz.0..=bz.1 {
                        let v = grid.get(ix, iy, iz) as f64;
                        let p = grid.point(ix, iy, iz);
                        let d = src.distance(&gauge, p, opts.first_order);
                        if v.is_finite() && d.abs() <= band {
                            all.push(((ix * n + iy) * n + iz, p, v, d));
                        }
                    }
                }
            }
            let voxels = (bx.1 + 1 - bx.0) * (by.1 + 1 - by.0) * (bz.1 + 1 - bz.0);
            let want = SAMPLE_SLACK * opts.max_samples;
            let whole = if opts.presample_small_boxes {
                want
            } else {
                PRESAMPLE * want
            };
            let below = |t: u64| all.iter().copied().filter(|v| voxel_hash(v.0) < t).collect::<Vec<_>>();
            let mut kept = if voxels <= whole {
                all.clone()
            } else {
                let estimate = below(u64::MAX / PRESAMPLE as u64).len() * PRESAMPLE;
                if estimate <= want {
                    all.clone()
                } else {
                    below((u64::MAX as f64 * (want as f64 / estimate as f64)) as u64)
                }
            };
            if kept.len() > opts.max_samples {
                let m = kept.len();
                kept = (0..opts.max_samples).map(|i| kept[i * m / opts.max_samples]).collect();
            }
            kept.iter()
                .map(|v| {
                    (
                        v.0,
                        v.1[0].to_bits() ^ v.1[1].to_bits() ^ v.1[2].to_bits(),
                        v.2.to_bits(),
                        v.3.to_bits(),
                    )
                })
                .collect()
        }
        let grid = grid_from(41, |p| box_sdf(p, ([0.05, 0.0, -0.1], [0.6, 0.45, 0.5])));
        let src = State::from_primitive(
            &Primitive::new(
                PrimType::Superquadric,
                [0.6, 0.45, 0.5],
                [0.4, 0.7],
                [0.05, 0.0, -0.1],
                [0.3, 0.2, 0.1],
            )
            .unwrap(),
        );
        let n = grid.n();
        for max_samples in [20, 150, 600, 2000, 10000, 20000] {
            for presample_small_boxes in [false, true] {
                let opts = MatchOptions {
                    max_samples,
                    presample_small_boxes,
                    ..MatchOptions::DEFAULT
                };
                let got = shell(&src, &grid, &opts);
                let index = |p: [f64; 3]| {
                    let [i, j, k] = [0, 1, 2].map(|a| ((p[a] - grid.lo()) / grid.spacing()).round() as usize);
                    (i * n + j) * n + k
                };
                let got: Vec<_> = (0..got.points.len())
                    .map(|i| {
                        let p = got.points[i];
                        (
                            index(p),
                            p[0].to_bits() ^ p[1].to_bits() ^ p[2].to_bits(),
                            got.sdf[i].to_bits(),
                            got.distance[i].to_bits(),
                        )
                    })
                    .collect();
                assert_eq!(got, plain(&src, &grid, &opts), "{max_samples} {presample_small_boxes}");
            }
        }
    }

    /// [`merge_by_index`] of two index-sorted lists of distinct voxels is
    /// their union in index order.
    #[test]
    fn merge_by_index_is_the_sorted_union() {
        let mut seed = 3u64;
        for _ in 0..50 {
            let mut a = Vec::new();
            let mut b = Vec::new();
            for i in 0..200usize {
                let x = crate::testing::lcg(&mut seed);
                let v = (i, [x; 3], x, x);
                if x < 0.3 {
                    a.push(v);
                } else if x < 0.6 {
                    b.push(v);
                }
            }
            let mut want: Vec<usize> = a.iter().chain(&b).map(|v| v.0).collect();
            want.sort_unstable();
            let got: Vec<usize> = merge_by_index(a, b).iter().map(|v| v.0).collect();
            assert_eq!(got, want);
        }
    }

    #[test]
    fn cholesky_solves() {
        let a = [4.0, 2.0, 2.0, 3.0];
        let x = cholesky_solve(&a, &[2.0, 1.0], 2).unwrap();
        assert!((4.0 * x[0] + 2.0 * x[1] - 2.0).abs() < 1e-12);
        assert!((2.0 * x[0] + 3.0 * x[1] - 1.0).abs() < 1e-12);
        assert!(cholesky_solve(&[0.0, 0.0, 0.0, 0.0], &[1.0, 1.0], 2).is_none());
    }

    #[test]
    fn rodrigues_is_a_rotation() {
        let r = rodrigues([0.3, -0.2, 0.9]);
        let rt_r = matmul(
            &[
                [r[0][0], r[1][0], r[2][0]],
                [r[0][1], r[1][1], r[2][1]],
                [r[0][2], r[1][2], r[2][2]],
            ],
            &r,
        );
        for (i, row) in rt_r.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }

    /// A TSDF on linspace(−1, 1, n) from an exact signed distance function,
    /// truncated at 1.2 voxels.
    fn grid_from(n: usize, sdf: impl Fn([f64; 3]) -> f64) -> Tsdf {
        crate::testing::grid_from(n, 1.2, sdf)
    }

    #[test]
    fn a_boxy_superquadric_becomes_an_exact_cuboid() {
        let h = [0.5, 0.3, 0.2];
        let grid = grid_from(60, |p| box_sdf(p, ([0.0; 3], h)));
        let sq = Primitive::new(
            PrimType::Superquadric,
            [0.47, 0.31, 0.19],
            [0.15, 0.2],
            [0.01, 0.0, -0.01],
            [0.0; 3],
        )
        .unwrap();
        let m = match_primitives(&[sq], &grid, &MatchOptions::DEFAULT).unwrap();
        let p = m[0].primitive;
        assert_eq!(p.kind(), PrimType::Cuboid);
        for (k, hk) in h.iter().enumerate() {
            assert!((p.size()[k] as f64 - hk).abs() < 0.01, "{:?}", p.size());
            assert!(p.translation()[k].abs() < 0.01);
        }
        assert!(m[0].candidates[0].cost <= m[0].source_cost);
    }

    #[test]
    fn a_round_superquadric_becomes_an_ellipsoid() {
        let grid = grid_from(50, |p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.5);
        let sq = Primitive::new(
            PrimType::Superquadric,
            [0.48, 0.5, 0.52],
            [0.95, 1.05],
            [0.0; 3],
            [0.2, 0.1, 0.0],
        )
        .unwrap();
        let m = match_primitives(&[sq], &grid, &MatchOptions::DEFAULT).unwrap();
        let p = m[0].primitive;
        assert_eq!(p.kind(), PrimType::Superellipsoid);
        for k in 0..3 {
            assert!((p.size()[k] - 0.5).abs() < 0.01, "{:?}", p.size());
        }
        for e in p.eps() {
            assert!((e - 1.0).abs() < 0.1, "{:?}", p.eps());
        }
    }

    #[test]
    fn the_45_degree_dual_of_a_square_leg_is_a_cuboid() {
        // A square column turned 45° about z, fitted as ε2 ≈ 1.9 unrotated.
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let grid = grid_from(60, |p| {
            let q = [c * p[0] + c * p[1], -c * p[0] + c * p[1], p[2]];
            box_sdf(q, ([0.0; 3], [0.2, 0.2, 0.6]))
        });
        let sq = Primitive::new(
            PrimType::Superquadric,
            [0.28, 0.28, 0.6],
            [0.2, 1.9],
            [0.0; 3],
            [0.0; 3],
        )
        .unwrap();
        let m = match_primitives(&[sq], &grid, &MatchOptions::DEFAULT).unwrap();
        let p = m[0].primitive;
        assert_eq!(p.kind(), PrimType::Cuboid, "{:?}", m[0].candidates);
        assert!(m[0].candidates.iter().any(|c| c.dual));
        assert!(
            (p.size()[0] - 0.2).abs() < 0.01 && (p.size()[1] - 0.2).abs() < 0.01,
            "{:?}",
            p.size()
        );
    }
}
