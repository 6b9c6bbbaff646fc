//! One region's fit: ROI growth, the EM loop with its switch step, and the
//! occupancy counts used to accept or reject (docs/design.md §6, MP `fitSuperquadricTSDF`).

use super::lm::{self, Bounds, Data, LmSettings};
use super::options::{Distance, FitOptions, Init, ScaleLimit, Sigma2Init};
use super::region::{Region, Roi};
use super::sq::{circshift_cols, matmul, rot_z, BoundFactors, Levels, Sq, LANES, NPARAM};
use rayon::prelude::*;

/// The masked grid every region of a round is fitted against.
#[derive(Clone, Copy)]
pub(crate) struct GridView<'a> {
    pub n: usize,
    pub lo: f64,
    pub spacing: f64,
    pub trunc: f64,
    /// TSDF values with explained voxels set to NaN.
    pub values: &'a [f32],
    /// Distances with the superquadric's levels in f32 ([`FitOptions::single_precision`]).
    pub single: bool,
}

/// One voxel of a gather.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Voxel {
    pub index: usize,
    pub point: [f64; 3],
    /// TSDF value, NaN when masked.
    pub sdf: f32,
    /// Radial distance to the current primitive.
    pub d: f64,
}

impl GridView<'_> {
    #[inline]
    fn coord(&self, i: usize) -> f64 {
        self.lo + i as f64 * self.spacing
    }

    /// The unmasked ROI voxels with |d| < `band` (the E-step's active set),
    /// in grid index order. Visits only the voxels within `band` of the
    /// primitive's bounding box (outside it, d ≥ distance to the box ≥ band,
    /// because the radial surface point lies in the box), skips masked
    /// voxels and those whose [`voxel_hash`] is not below `sample`
    /// (`u64::MAX`: none) before any geometry, then, for ε ≤ 2, every voxel
    /// whose cheap gauge bounds ([`Sq::gauge_bounds`]) already put d outside
    /// the band: most of a large primitive's inside and its bounding box's
    /// corners. Only the rest get a distance.
    pub fn gather_shell(&self, roi: &Roi, sq: &Sq, band: f64, sample: u64) -> Vec<Voxel> {
        let factors = sq.bound_factors();
        self.scan(
            roi,
            sq,
            band,
            true,
            sample,
            Pending::<Voxel>::new,
            |pending, xy, c, out| {
                let mut skip = [false; LANES];
                if let Some(k) = &factors {
                    shell_skip(sq, k, band, &c.l, &mut skip);
                }
                for i in (0..c.m).filter(|&i| !skip[i]) {
                    let v = Voxel {
                        index: c.index[i],
                        point: [xy[0], xy[1], c.z[i]],
                        sdf: c.sdf[i],
                        d: 0.0,
                    };
                    if pending.push(v, c.local(i)) {
                        pending.flush(sq, self.single, |v, d| keep_band(out, v, d, band));
                    }
                }
            },
            |pending, out| pending.flush(sq, self.single, |v, d| keep_band(out, v, d, band)),
        )
    }

    /// The voxels of the ROI inside the primitive (d ≤ 0) or nearer to it
    /// than `range` (> 0), masked ones included, in no particular order,
    /// each with its TSDF value and whether it is inside. For ε ≤ 2 the cheap
    /// gauge bounds decide most voxels without a distance: a large
    /// primitive's deep inside (upper bound of g below 1) and everything
    /// beyond `range` (lower bound of d at least `range`).
    fn gather_occupancy(&self, roi: &Roi, sq: &Sq, range: f64) -> Vec<(usize, f32, bool)> {
        let factors = sq.bound_factors();
        let near = |out: &mut Vec<(usize, f32, bool)>, v: (usize, f32), d: f64| {
            if d < range || d <= 0.0 {
                out.push((v.0, v.1, d <= 0.0));
            }
        };
        self.scan(
            roi,
            sq,
            range + 1e-9,
            false,
            u64::MAX,
            Pending::<(usize, f32)>::new,
            |pending, _, c, out| {
                let mut class = [Class::Evaluate; LANES];
                if let Some(k) = &factors {
                    occupancy_class(sq, k, range, &c.l, &mut class);
                }
                for (i, class) in class.iter().enumerate().take(c.m) {
                    match class {
                        Class::Beyond => {}
                        Class::Inside => out.push((c.index[i], c.sdf[i], true)),
                        Class::Evaluate => {
                            if pending.push((c.index[i], c.sdf[i]), c.local(i)) {
                                pending.flush(sq, self.single, |v, d| near(out, v, d));
                            }
                        }
                    }
                }
            },
            |pending, out| pending.flush(sq, self.single, |v, d| near(out, v, d)),
        )
    }

    /// Walks the ROI voxels within `margin` of the primitive's oriented box
    /// by grid rows, slabs of constant x in parallel, and hands `visit`
    /// blocks of up to [`LANES`] candidates with their local coordinates:
    /// the voxels that are not masked (when `skip_masked`) and whose
    /// [`voxel_hash`] is below `sample` (`u64::MAX`: all). Each slab has its
    /// own state from `init`, closed by `finish`; the slabs' outputs are
    /// concatenated in order, so the result does not depend on the thread
    /// count.
    #[allow(clippy::too_many_arguments)] // one private walker for two gathers
    fn scan<S, T: Send>(
        &self,
        roi: &Roi,
        sq: &Sq,
        margin: f64,
        skip_masked: bool,
        sample: u64,
        init: impl Fn() -> S + Sync,
        visit: impl Fn(&mut S, [f64; 2], &Candidates, &mut Vec<T>) + Sync,
        finish: impl Fn(&mut S, &mut Vec<T>) + Sync,
    ) -> Vec<T> {
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        let (wlo, whi) = sq.dilated_box(margin);
        for j in 0..3 {
            let a = ((wlo[j] - self.lo) / self.spacing).floor();
            let b = ((whi[j] - self.lo) / self.spacing).ceil();
            let a = if a.is_finite() { a.max(0.0) as usize } else { 0 };
            let b = if b.is_finite() { b.max(0.0) as usize } else { usize::MAX };
            lo[j] = a.max(roi.lo[j]);
            hi[j] = b.min(roi.hi[j]);
            if lo[j] > hi[j] {
                return Vec::new();
            }
        }
        let n = self.n;
        let slabs: Vec<Vec<T>> = (lo[0]..=hi[0])
            .into_par_iter()
            .map(|ix| {
                let mut out = Vec::new();
                let mut state = init();
                let mut c = Candidates {
                    m: 0,
                    index: [0; LANES],
                    z: [0.0; LANES],
                    sdf: [0.0; LANES],
                    l: [[0.0; LANES]; 3],
                };
                let x = self.coord(ix);
                for iy in lo[1]..=hi[1] {
                    let y = self.coord(iy);
                    let Some((z0, z1)) = row_span(sq, [x, y], self, margin, lo[2], hi[2]) else {
                        continue;
                    };
                    // Rᵀ(p − t) by rows: the (x, y) part once per row, added
                    // to the z part in to_local's order, so each voxel gets
                    // to_local's bits.
                    let cxy = [0, 1, 2].map(|k| sq.r[0][k] * (x - sq.t[0]) + sq.r[1][k] * (y - sq.t[1]));
                    let row = (ix * n + iy) * n;
                    let mut iz = z0;
                    while iz <= z1 {
                        // The mask and hash tests first: they are cheaper than
                        // the gauge bounds, and a thinned band rejects most
                        // voxels by hash.
                        c.m = 0;
                        while iz <= z1 && c.m < LANES {
                            let index = row + iz;
                            let sdf = self.values[index];
                            iz += 1;
                            if (skip_masked && sdf.is_nan()) || (sample != u64::MAX && voxel_hash(index) >= sample) {
                                continue;
                            }
                            let z = self.coord(index - row);
                            let i = c.m;
                            c.index[i] = index;
                            c.z[i] = z;
                            c.sdf[i] = sdf;
                            for (k, l) in c.l.iter_mut().enumerate() {
                                l[i] = cxy[k] + sq.r[2][k] * (z - sq.t[2]);
                            }
                            c.m += 1;
                        }
                        if c.m > 0 {
                            visit(&mut state, [x, y], &c, &mut out);
                        }
                    }
                }
                finish(&mut state, &mut out);
                out
            })
            .collect();
        // One allocation of the total size: collecting the flattened slabs
        // grew the vector by doubling, copying it each time.
        let mut all = Vec::with_capacity(slabs.iter().map(Vec::len).sum());
        for slab in slabs {
            all.extend(slab);
        }
        all
    }
}

/// Up to [`LANES`] voxels of one grid row handed to a gather's visitor
/// ([`GridView::scan`]); lanes ≥ `m` hold stale values.
struct Candidates {
    m: usize,
    index: [usize; LANES],
    /// World z of each voxel (x and y are the row's).
    z: [f64; LANES],
    sdf: [f32; LANES],
    /// Local coordinates Rᵀ(p − t), one array per axis.
    l: [[f64; LANES]; 3],
}

impl Candidates {
    #[inline]
    fn local(&self, i: usize) -> [f64; 3] {
        [self.l[0][i], self.l[1][i], self.l[2][i]]
    }
}

/// Voxels waiting for their distance, so the distances run as one vector
/// evaluation of [`LANES`] lanes.
struct Pending<P> {
    items: Vec<P>,
    local: [[f64; 3]; LANES],
    levels: Levels,
}

impl<P> Pending<P> {
    fn new() -> Self {
        Pending {
            items: Vec::with_capacity(LANES),
            local: [[0.0; 3]; LANES],
            levels: Levels::new(),
        }
    }

    /// Queues `item` at local point `x`; true when the block is full.
    #[inline]
    fn push(&mut self, item: P, x: [f64; 3]) -> bool {
        self.local[self.items.len()] = x;
        self.items.push(item);
        self.items.len() == LANES
    }

    /// Computes the queued distances and hands each item with its distance
    /// to `f`, in queue order.
    fn flush(&mut self, sq: &Sq, single: bool, mut f: impl FnMut(P, f64)) {
        let mut dist = [0.0; LANES];
        sq.distance_local_block(&self.local[..self.items.len()], single, &mut self.levels, &mut dist);
        for (v, &d) in self.items.drain(..).zip(dist.iter()) {
            f(v, d);
        }
    }
}

/// The shell gather's test: |d| < band.
#[inline]
fn keep_band(out: &mut Vec<Voxel>, v: Voxel, d: f64, band: f64) {
    if d < band && d > -band {
        out.push(Voxel { d, ..v });
    }
}

/// What the gauge bounds say about a voxel for the occupancy.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Class {
    /// Undecided: compute the distance.
    Evaluate,
    /// g < 1: inside, so d < 0.
    Inside,
    /// d ≥ the mask range: neither inside nor near.
    Beyond,
}

/// |x| and the gauge bounds ([`Sq::gauge_bounds`], factors `k`) at lane `i`
/// of the local points `l`, widened by 10⁻⁵ for the single-precision
/// rounding of the gauge, so a decision taken on them never changes a set.
#[inline(always)]
fn lane_bounds(sq: &Sq, k: &BoundFactors, l: &[[f64; LANES]; 3], i: usize) -> (f64, f64, f64) {
    let x = [l[0][i], l[1][i], l[2][i]];
    let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    let (glo, ghi) = sq.gauge_bounds(x, k);
    (r, glo * (1.0 - 1e-5), ghi * (1.0 + 1e-5))
}

/// Classifies the lanes of local points `l` by their gauge bounds
/// ([`Sq::gauge_bounds`], factors `k`) against the occupancy's `range`.
/// The radial distance d = r(1 − 1/g) is at least `range` where
/// r(g − 1) ≥ range·g (g > 0): products instead of a quotient per lane,
/// rounded differently only within an ulp, far inside the bounds' 10⁻⁵.
/// Compiled for AVX2 as well and chosen at run time.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn occupancy_class(sq: &Sq, k: &BoundFactors, range: f64, l: &[[f64; LANES]; 3], class: &mut [Class; LANES]) {
    for (i, class) in class.iter_mut().enumerate() {
        let (r, glo, ghi) = lane_bounds(sq, k, l, i);
        *class = if !(r > 0.0 && glo > 0.0) {
            Class::Evaluate
        } else if ghi < 1.0 {
            Class::Inside
        } else if glo > 1.0 && r * (glo - 1.0) >= range * glo {
            Class::Beyond
        } else {
            Class::Evaluate
        };
    }
}

/// Marks the lanes of local points `l` whose cheap gauge bounds
/// ([`Sq::gauge_bounds`], factors `k`) put the radial distance outside
/// (−`band`, `band`): d = r(1 − 1/g) grows with g at fixed r, and
/// r(1 − 1/g) ≥ band ⇔ r(g − 1) ≥ band·g for g > 0 (products, no quotient
/// per lane; as in [`occupancy_class`]). Compiled for AVX2 as well and
/// chosen at run time.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn shell_skip(sq: &Sq, k: &BoundFactors, band: f64, l: &[[f64; LANES]; 3], skip: &mut [bool; LANES]) {
    for (i, skip) in skip.iter_mut().enumerate() {
        let (r, glo, ghi) = lane_bounds(sq, k, l, i);
        *skip = r > 0.0 && glo > 0.0 && (r * (glo - 1.0) >= band * glo || r * (ghi - 1.0) <= -band * ghi);
    }
}

/// The voxels `iz` of the grid row at (x, y) that lie in the primitive's
/// oriented box dilated by `margin` (|Xₖ| ≤ sizeₖ + margin in its frame),
/// within [`lo`, `hi`], widened by a voxel on each side; `None` when there
/// are none. Outside that box the Euclidean distance to the primitive, and so
/// the radial distance, exceeds `margin`, so no gather keeps such a voxel:
/// the span only saves visits. An axis-aligned box gives the whole row.
fn row_span(sq: &Sq, xy: [f64; 2], view: &GridView, margin: f64, lo: usize, hi: usize) -> Option<(usize, usize)> {
    let d = [xy[0] - sq.t[0], xy[1] - sq.t[1]];
    // X_k(z) = c_k + r[2][k]·(z − t_z), z = view.lo + iz·spacing.
    let (mut a, mut b) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        let c = sq.r[0][k] * d[0] + sq.r[1][k] * d[1];
        let e = sq.r[2][k];
        // 10⁻⁵ more than the margin covers the rounding of the single-precision
        // distance (about 10⁻⁷ of |X|).
        let half = sq.size[k] + margin + 1e-5;
        if e.abs() < 1e-12 {
            if c.abs() > half {
                return None;
            }
            continue;
        }
        let (z_lo, z_hi) = ((-half - c) / e, (half - c) / e);
        let (z_lo, z_hi) = if e > 0.0 { (z_lo, z_hi) } else { (z_hi, z_lo) };
        a = a.max(z_lo + sq.t[2]);
        b = b.min(z_hi + sq.t[2]);
    }
    // Also `None` when a bound is NaN.
    if a.partial_cmp(&b).is_none_or(|o| o == std::cmp::Ordering::Greater) {
        return None;
    }
    let first = ((a - view.lo) / view.spacing).floor() - 1.0;
    let last = ((b - view.lo) / view.spacing).ceil() + 1.0;
    let first = if first.is_finite() {
        first.max(lo as f64) as usize
    } else {
        lo
    };
    let last = if last.is_finite() {
        last.min(hi as f64).max(0.0) as usize
    } else {
        hi
    };
    // Both are within [lo, hi] already (a span past `hi` or before `lo` has
    // first > last).
    (first <= last).then_some((first, last))
}

/// The result of fitting one region.
#[derive(Debug, Clone)]
pub(crate) struct RegionFit {
    pub sq: Sq,
    pub roi: Roi,
    /// MP `num_idx`: inside-primitive voxels that are inside the shape or
    /// masked; outside the shape; inside the shape and unmasked.
    pub counts: [usize; 3],
    /// Interior voxels to mask when accepted (d < mask range, TSDF ≤ 0).
    pub occupied: Vec<usize>,
    pub em_iterations: u32,
    pub switches: u32,
    pub switch_accepted: u32,
    pub roi_growths: u32,
    pub active: usize,
    /// Average cost of the last M-step.
    pub cost: f64,
    pub dual_canonicalized: bool,
}

/// ROI corner bounds and scale limits.
fn roi_corners(view: &GridView, roi: &Roi) -> ([f64; 3], [f64; 3]) {
    let lo = [view.coord(roi.lo[0]), view.coord(roi.lo[1]), view.coord(roi.lo[2])];
    let hi = [view.coord(roi.hi[0]), view.coord(roi.hi[1]), view.coord(roi.hi[2])];
    (lo, hi)
}

/// The per-axis scale limit: with [`ScaleLimit::Mp`] the mean
/// |Rᵀ(corner − t)| over the 8 ROI corners, with [`ScaleLimit::Reach`] the
/// largest (how far the ROI reaches along each axis from the centre).
fn scale_limit(sq: &Sq, lo: [f64; 3], hi: [f64; 3], kind: ScaleLimit) -> [f64; 3] {
    let mut acc = [0.0; 3];
    let mut reach = [0.0f64; 3];
    for c in 0..8 {
        let p = [
            if c & 4 != 0 { hi[0] } else { lo[0] },
            if c & 2 != 0 { hi[1] } else { lo[1] },
            if c & 1 != 0 { hi[2] } else { lo[2] },
        ];
        let x = sq.to_local(p);
        for k in 0..3 {
            acc[k] += x[k].abs() / 8.0;
            reach[k] = reach[k].max(x[k].abs());
        }
    }
    match kind {
        ScaleLimit::Mp => acc,
        ScaleLimit::Reach => reach,
    }
}

/// MP's validity test: the six axis end points t ± aᵢ·Rᵢ stay inside the ROI
/// corners ± margin. Entries 0–2: lower x, y, z; 3–5: upper.
fn validity(sq: &Sq, lo: [f64; 3], hi: [f64; 3], margin: f64) -> [bool; 6] {
    let mut mn = [f64::INFINITY; 3];
    let mut mx = [f64::NEG_INFINITY; 3];
    for i in 0..3 {
        let ax = sq.axis(i);
        for sign in [-1.0, 1.0] {
            for k in 0..3 {
                let v = sq.t[k] + sign * ax[k] * sq.size[i];
                mn[k] = mn[k].min(v);
                mx[k] = mx[k].max(v);
            }
        }
    }
    let mut valid = [false; 6];
    for k in 0..3 {
        valid[k] = mn[k] >= lo[k] - margin;
        valid[3 + k] = mx[k] <= hi[k] + margin;
    }
    valid
}

/// Dual scale factor k(ε) of EMS/MP (docs/design.md §3).
fn dual_scale(eps: f64) -> f64 {
    let s2 = std::f64::consts::SQRT_2;
    if eps <= 1.0 {
        (1.0 - s2) * eps + s2
    } else {
        (s2 / 2.0 - 1.0) * eps + 2.0 - s2 / 2.0
    }
}

/// The dual of the x-y profile: turned 45° about z, ε2 → 2 − ε2.
pub(crate) fn profile_dual(sq: &Sq) -> Sq {
    let k = dual_scale(sq.eps[1]) * sq.size[0].min(sq.size[1]);
    Sq {
        eps: [sq.eps[0], 2.0 - sq.eps[1]],
        size: [k, k, sq.size[2]],
        r: matmul(&sq.r, &rot_z(45.0)),
        t: sq.t,
    }
}

/// MP's switch candidates: two cyclic axis permutations (ε1 ↔ ε2), then the
/// 45° duals of every axis pair whose scale ratio lies in (0.8, 1.2).
fn switch_candidates(sq: &Sq) -> Vec<Sq> {
    let [e1, e2] = sq.eps;
    let [a, b, c] = sq.size;
    let axis1 = circshift_cols(&sq.r, 2);
    let axis2 = circshift_cols(&sq.r, 1);
    let mut out = vec![
        Sq {
            eps: [e2, e1],
            size: [b, c, a],
            r: axis1,
            t: sq.t,
        },
        Sq {
            eps: [e2, e1],
            size: [c, a, b],
            r: axis2,
            t: sq.t,
        },
    ];
    let ratio = [b / a, c / b, a / c];
    let near = |r: f64| r > 0.8 && r < 1.2;
    if near(ratio[0]) {
        out.push(profile_dual(sq));
    }
    // The pair (b, c) turned 45° about the first permutation's axes, (c, a)
    // about the second's: the same dual, with the third semi-axis kept.
    for (r, axes, pair, third) in [(ratio[1], &axis1, b.min(c), a), (ratio[2], &axis2, c.min(a), b)] {
        if near(r) {
            let k = dual_scale(e1) * pair;
            out.push(Sq {
                eps: [e2, 2.0 - e1],
                size: [k, k, third],
                r: matmul(axes, &rot_z(45.0)),
                t: sq.t,
            });
        }
    }
    out
}

/// The active set of one EM step, with √weights.
struct Active {
    points: Vec<[f64; 3]>,
    sdf: Vec<f64>,
    sqrt_w: Vec<f64>,
    weight_sum: f64,
}

impl Active {
    fn data(&self, trunc: f64, taubin: bool, single: bool) -> Data<'_> {
        Data {
            points: &self.points,
            sdf: &self.sdf,
            sqrt_w: &self.sqrt_w,
            truncation: trunc,
            taubin,
            single,
        }
    }
}

/// A voxel's place in the thinning's fixed random order: splitmix64 of its
/// grid index.
#[inline]
pub(crate) fn voxel_hash(index: usize) -> u64 {
    let mut z = (index as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The active-set thinning of one EM run ([`FitOptions::max_active`]): the
/// voxels whose [`voxel_hash`] is below `threshold`.
///
/// Why a fixed subsample: an even stride over each E-step's band picks other
/// voxels whenever the band's size changes, so the fit kept moving by a
/// tenth of a voxel per round and its cost never settled; with the same
/// voxels from one round to the next, EM converges and stops, and the gather
/// skips the unsampled voxels before computing their distances.
struct Thinning {
    cap: Option<usize>,
    threshold: u64,
}

impl Thinning {
    fn new(cap: Option<usize>) -> Thinning {
        Thinning {
            cap,
            threshold: u64::MAX,
        }
    }

    /// The thinning of a larger cap after this one of `cap`: the threshold
    /// scaled by their ratio, so the new set holds this one's voxels and
    /// about `full` / `cap` times as many (re-adjusted by [`Thinning::thin`]
    /// at the next E-step); an unthinned band stays unthinned.
    fn widened(&self, cap: usize, full: Option<usize>) -> Thinning {
        let threshold = match full {
            Some(f) if self.threshold != u64::MAX => {
                (self.threshold as f64 * f as f64 / cap as f64).min(u64::MAX as f64) as u64
            }
            _ => u64::MAX,
        };
        Thinning { cap: full, threshold }
    }

    /// Lowers the threshold, and drops the voxels above it, when the band
    /// holds more than the cap (at the first E-step) or 1.5× the cap (once
    /// thinned, as the primitive grows). Returns `false` when a thinned band
    /// fell below half the cap (the primitive shrank): the threshold is then
    /// raised and the band must be gathered again.
    fn thin(&mut self, vox: &mut Vec<Voxel>) -> bool {
        let Some(cap) = self.cap else { return true };
        let thinned = self.threshold != u64::MAX;
        if thinned && 2 * vox.len() < cap {
            let raise = cap as f64 / vox.len().max(1) as f64;
            self.threshold = (self.threshold as f64 * raise).min(u64::MAX as f64) as u64;
            return false;
        }
        let limit = if thinned { cap + cap / 2 } else { cap };
        if vox.len() > limit {
            let share = cap as f64 / vox.len() as f64;
            self.threshold = (self.threshold as f64 * share) as u64;
            let t = self.threshold;
            vox.retain(|v| voxel_hash(v.index) < t);
        }
        true
    }
}

/// E-step: active voxels and inlier weights (MP `inlierWeight`).
fn e_step(view: &GridView, roi: &Roi, sq: &Sq, sigma2: f64, opts: &FitOptions, thinning: &mut Thinning) -> Active {
    let t = view.trunc;
    let m = opts.active_multiplier * t;
    let mut vox = view.gather_shell(roi, sq, m, thinning.threshold);
    if !thinning.thin(&mut vox) {
        vox = view.gather_shell(roi, sq, m, thinning.threshold);
        thinning.thin(&mut vox);
    }
    let w = opts.outlier_prior;
    let konst = w / ((1.0 - w) * (2.0 * std::f64::consts::PI * sigma2).powf(-0.5) * t);
    let mut a = Active {
        points: Vec::with_capacity(vox.len()),
        sdf: Vec::with_capacity(vox.len()),
        sqrt_w: Vec::with_capacity(vox.len()),
        weight_sum: 0.0,
    };
    for v in vox.iter().filter(|v| !v.sdf.is_nan()) {
        let s = v.sdf as f64;
        let weight = if s < 0.0 {
            let r = v.d.clamp(-t, t) - s;
            let p = (-r * r / (2.0 * sigma2)).exp();
            let q = p / (konst + p);
            if q.is_finite() {
                q
            } else {
                0.0
            }
        } else {
            1.0
        };
        a.points.push(v.point);
        a.sdf.push(s);
        a.sqrt_w.push(weight.sqrt());
        a.weight_sum += weight;
    }
    a
}

fn bounds_for(sq: &Sq, lo: [f64; 3], hi: [f64; 3], trunc: f64, opts: &FitOptions) -> Bounds {
    let lim = scale_limit(sq, lo, hi, opts.scale_limit);
    let mut b = Bounds {
        lo: [f64::NEG_INFINITY; NPARAM],
        hi: [f64::INFINITY; NPARAM],
    };
    for k in 0..2 {
        b.lo[k] = opts.eps_min;
        b.hi[k] = opts.eps_max;
    }
    for k in 0..3 {
        b.lo[2 + k] = trunc;
        b.hi[2 + k] = lim[k];
        b.lo[8 + k] = lo[k];
        b.hi[8 + k] = hi[k];
    }
    b
}

/// The solver's settings for `iterations` outer iterations.
fn lm_settings(opts: &FitOptions, iterations: usize) -> LmSettings {
    LmSettings {
        iterations,
        max_retries: 8,
        gain_tolerance: opts.lm_gain_tolerance,
    }
}

/// Outcome of one EM run on a fixed ROI.
struct EmRun {
    sq: Sq,
    valid: [bool; 6],
    iterations: u32,
    switches: u32,
    switch_accepted: u32,
    active: usize,
    cost: f64,
    last: Option<Active>,
}

/// The EM loop of MP's `fitSuperquadricTSDF` on one ROI.
fn em(view: &GridView, roi: &Roi, start: Sq, opts: &FitOptions) -> EmRun {
    let trunc = view.trunc;
    let (lo, hi) = roi_corners(view, roi);
    let margin = opts.validity_margin * trunc;
    let at_border = roi.at_border(view.n);
    let escaped = |v: &[bool; 6]| (0..6).any(|i| !(v[i] || (opts.fit_past_border && at_border[i])));
    let settings = lm_settings(opts, opts.lm_iterations as usize);
    let mut x = start;
    let mut cost = 0.0;
    let mut switched = 0u32;
    let mut accepted = 0u32;
    let mut sigma2 = match opts.sigma2_init {
        Sigma2Init::Mp => trunc.exp().powi(2),
        Sigma2Init::Truncation(f) => f * trunc * trunc,
    };
    let mut valid = [true; 6];
    let mut iterations = 0;
    let mut n_active = 0;
    let mut last = None;
    // The staged active set: `early` holds the small cap while the rounds
    // run on it.
    let mut early = opts.early_active.filter(|&e| opts.max_active.is_none_or(|m| e < m));
    let mut thinning = Thinning::new(early.or(opts.max_active));
    let mut budget = opts.max_em_iterations;
    let mut iter = 0;
    while iter < budget {
        iter += 1;
        valid = validity(&x, lo, hi, margin);
        // Checked after each M-step, not on the start: a warm start after an
        // ROI growth may still overhang the grown ROI, and stopping there left
        // it unrefitted in the larger ROI (kenney_bench at 100³: such a
        // primitive was accepted with a fifth of its inside outside the shape).
        // The check is there to grow the ROI; a side at the grid's border
        // cannot grow, so with `fit_past_border` it does not stop the fit.
        if iter > 1 && escaped(&valid) {
            break;
        }
        iterations = iter;
        let active = e_step(view, roi, &x, sigma2, opts, &mut thinning);
        n_active = active.points.len();
        if n_active == 0 {
            break;
        }
        let data = active.data(trunc, opts.distance == Distance::Taubin, opts.single_precision);
        let bounds = bounds_for(&x, lo, hi, trunc, opts);
        let res = lm::solve(&x, &data, &bounds, settings);
        let (x_n, cost_sum) = (res.sq, res.cost);
        let sigma2_n = cost_sum / active.weight_sum.max(1e-10);
        let cost_n = cost_sum / n_active as f64;
        let relative = (cost - cost_n).abs() / cost_n.max(1e-300);
        if (cost_n < opts.tolerance && iter > 1)
            || (relative < opts.relative_tolerance && switched >= opts.max_switch && iter > opts.min_em_iterations)
        {
            x = x_n;
            last = Some(active);
            if let Some(cap) = early.take() {
                // Converged on the small set: one more round on the full
                // one, then the polish (also on the full set). Letting the
                // full set run to its own convergence cost 40 % more rounds
                // on openscad_example001 and saved nothing.
                thinning = thinning.widened(cap, opts.max_active);
                cost = cost_n;
                sigma2 = sigma2_n;
                budget = iter + 1;
                continue;
            }
            break;
        }
        if relative < opts.switch_tolerance && iter != 1 && switched < opts.max_switch {
            let mut cands: Vec<(f64, Sq)> = switch_candidates(&x)
                .into_iter()
                .map(|c| (lm::cost(&c, &data), c))
                .filter(|(c, _)| c.is_finite())
                .collect();
            cands.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut success = false;
            let switch_settings = lm_settings(opts, opts.switch_lm_iterations as usize);
            for (_, cand) in &cands {
                let b = bounds_for(cand, lo, hi, trunc, opts);
                let r = lm::solve(cand, &data, &b, switch_settings);
                if r.cost / (n_active as f64) < cost_n.min(cost) {
                    x = r.sq;
                    cost = r.cost / n_active as f64;
                    sigma2 = r.cost / active.weight_sum.max(1e-10);
                    success = true;
                    accepted += 1;
                    break;
                }
            }
            if !success {
                cost = cost_n;
                x = x_n;
                sigma2 = sigma2_n;
            }
            switched += 1;
        } else {
            cost = cost_n;
            sigma2 = sigma2_n;
            x = x_n;
        }
        last = Some(active);
    }
    if let Some(cap) = early {
        // The rounds ran out on the small set: the polish sees the full one.
        thinning = thinning.widened(cap, opts.max_active);
    }
    if !escaped(&valid) && opts.polish_iterations > 0 {
        // Polish: MP's stops (average cost < 1e-6, diluted by the many clipped
        // zero residuals of the active band) can end a fit far from converged.
        let active = e_step(view, roi, &x, sigma2, opts, &mut thinning);
        if !active.points.is_empty() {
            let data = active.data(trunc, opts.distance == Distance::Taubin, opts.single_precision);
            let bounds = bounds_for(&x, lo, hi, trunc, opts);
            let polish = lm_settings(opts, opts.polish_iterations as usize);
            let res = lm::solve(&x, &data, &bounds, polish);
            x = res.sq;
            n_active = active.points.len();
            cost = res.cost / n_active as f64;
            last = Some(active);
        }
    }
    if !escaped(&valid) {
        valid = validity(&x, lo, hi, margin);
    }
    EmRun {
        sq: x,
        valid,
        iterations,
        switches: switched,
        switch_accepted: accepted,
        active: n_active,
        cost,
        last,
    }
}

/// Fits one region (found at threshold `tau`): EM from the start of
/// [`FitOptions::init`], growing the ROI on the sides the
/// primitive leaves (refitting from scratch) until it fits or meets the grid border.
pub(crate) fn fit_region(
    view: &GridView,
    region: &Region,
    tau: f64,
    pad: usize,
    min_voxels: usize,
    opts: &FitOptions,
) -> RegionFit {
    let fit = fit_region_from(view, region, tau, pad, opts, opts.init);
    if opts.init == Init::Mp || acceptance(fit.counts, min_voxels, opts).0 {
        return fit;
    }
    // The moment start fails where the inertia ellipsoid is a poor guess (a
    // ring, an L): a rejected fit is retried from MP's start before the
    // region's seeds are given up.
    fit_region_from(view, region, tau, pad, opts, Init::Mp)
}

/// MP's accept rule: (accepted, share of the primitive's inside that lies
/// outside the shape). Rejected when that share exceeds
/// `max_outside_ratio`, or it covers fewer than `min_voxels` inside voxels,
/// or at most one unmasked interior voxel.
pub(crate) fn acceptance(counts: [usize; 3], min_voxels: usize, opts: &FitOptions) -> (bool, f64) {
    let [inside, outside, interior] = counts;
    let share = if inside + outside > 0 {
        outside as f64 / (inside + outside) as f64
    } else {
        1.0
    };
    (
        !(share > opts.max_outside_ratio || inside < min_voxels || interior <= 1),
        share,
    )
}

fn fit_region_from(view: &GridView, region: &Region, tau: f64, pad: usize, opts: &FitOptions, init: Init) -> RegionFit {
    let n = view.n;
    let mut roi = region.roi(n, pad);
    let seed = region.seed(n);
    let centre = [view.coord(seed[0]), view.coord(seed[1]), view.coord(seed[2])];
    let moments = (init == Init::Moments).then(|| {
        let (axes, var) = region.moments(n);
        let grow = tau.abs().min(view.trunc) + 0.5 * view.spacing;
        let size = var.map(|l| (3.0 * l.max(0.0)).sqrt() * view.spacing + grow);
        let t = region.centroid.map(|c| view.lo + c * view.spacing);
        (axes, size, t)
    });
    let mut growths = 0;
    let mut warm: Option<Sq> = None;
    let run = loop {
        let extent: [f64; 3] = std::array::from_fn(|k| (roi.hi[k] - roi.lo[k]) as f64 * view.spacing);
        let start = match moments {
            // The bounds are applied by the first LM step.
            Some((r, size, t)) => Sq {
                eps: [1.0, 1.0],
                size,
                r,
                t,
            },
            None => Sq {
                eps: [1.0, 1.0],
                size: std::array::from_fn(|k| opts.scale_init_ratio * extent[k]),
                r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                t: centre,
            },
        };
        let run = em(view, &roi, warm.unwrap_or(start), opts);
        if run.valid.iter().all(|v| *v) {
            break run;
        }
        if opts.warm_growth {
            warm = Some(run.sq);
        }
        let sides = roi.at_border(n);
        let at_border = (0..6).any(|i| !run.valid[i] && sides[i]);
        if at_border || opts.max_roi_growths.is_some_and(|m| growths >= m) {
            break run;
        }
        for k in 0..3 {
            if !run.valid[k] {
                roi.lo[k] = roi.lo[k].saturating_sub(pad);
            }
            if !run.valid[3 + k] {
                roi.hi[k] = (roi.hi[k] + pad).min(n - 1);
            }
        }
        growths += 1;
    };
    let mut sq = run.sq;
    let mut dual_canonicalized = false;
    if opts.canonicalize {
        if let Some(active) = &run.last {
            if let Some(better) = canonical_dual(view, &roi, &sq, active, opts) {
                sq = better;
                dual_canonicalized = true;
            }
        }
    }
    let (counts, occupied) = occupancy(view, &roi, &sq, opts);
    RegionFit {
        sq,
        roi,
        counts,
        occupied,
        em_iterations: run.iterations,
        switches: run.switches,
        switch_accepted: run.switch_accepted,
        roi_growths: growths,
        active: run.active,
        cost: run.cost,
        dual_canonicalized,
    }
}

/// The ε2 ≤ 1 representative of a fit with ε2 > 1 and a ≈ b, refined on the
/// last active set; kept only when its residual is not higher.
fn canonical_dual(view: &GridView, roi: &Roi, sq: &Sq, active: &Active, opts: &FitOptions) -> Option<Sq> {
    let ratio = sq.size[1] / sq.size[0];
    if sq.eps[1] <= 1.0 || !(ratio > 0.8 && ratio < 1.2) {
        return None;
    }
    let (lo, hi) = roi_corners(view, roi);
    let data = active.data(view.trunc, opts.distance == Distance::Taubin, opts.single_precision);
    let base = lm::cost(sq, &data);
    let cand = profile_dual(sq);
    let b = bounds_for(&cand, lo, hi, view.trunc, opts);
    let settings = lm_settings(opts, 2 * opts.lm_iterations as usize);
    let r = lm::solve(&cand, &data, &b, settings);
    (r.cost <= base && r.sq.eps[1] <= 1.0).then_some(r.sq)
}

/// MP's final occupancy counts and the voxels an accepted fit masks.
fn occupancy(view: &GridView, roi: &Roi, sq: &Sq, opts: &FitOptions) -> ([usize; 3], Vec<usize>) {
    let range = opts.mask_range * view.spacing;
    let mut counts = [0usize; 3];
    let mut occupied = Vec::new();
    for (index, s, inside) in view.gather_occupancy(roi, sq, range.max(0.0)) {
        if inside {
            if s <= 0.0 || s.is_nan() {
                counts[0] += 1;
            }
            if s > 0.0 {
                counts[1] += 1;
            }
            if s <= 0.0 {
                counts[2] += 1;
            }
        }
        // Every voxel gathered is nearer than the range (> 0): inside
        // voxels have d ≤ 0.
        if s <= 0.0 {
            occupied.push(index);
        }
    }
    (counts, occupied)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The distance of one voxel as the gathers compute it.
    fn distance(view: &GridView, sq: &Sq, index: usize) -> f64 {
        let [ix, iy, iz] = super::super::region::unflatten(index, view.n);
        let p = [view.coord(ix), view.coord(iy), view.coord(iz)];
        let mut d = [0.0; LANES];
        sq.distance_local_block(&[sq.to_local(p)], view.single, &mut Levels::new(), &mut d);
        d[0]
    }

    /// Random primitives (ε up to 2.5, past the gauge bounds' range) on a
    /// grid with masked voxels: the shell gather is every unmasked ROI voxel
    /// with |d| < band and a hash below the sample, in index order, and the
    /// occupancy is every ROI voxel with d ≤ 0 or d < range, however many
    /// of them the box, the row spans and the gauge bounds skip.
    #[test]
    fn gathers_are_the_brute_force_sets() {
        let mut state = 5u64;
        let mut next = || crate::testing::lcg(&mut state);
        let n = 24;
        let spacing = 2.0 / (n - 1) as f64;
        let values: Vec<f32> = (0..n * n * n)
            .map(|_| if next() < 0.2 { f32::NAN } else { (next() - 0.5) as f32 })
            .collect();
        for round in 0..40 {
            let sq = Sq {
                eps: [0.05 + 2.4 * next(), 0.05 + 2.4 * next()],
                size: [0.1 + 0.5 * next(), 0.1 + 0.5 * next(), 0.1 + 0.5 * next()],
                r: super::super::sq::rodrigues([4.0 * next() - 2.0, 4.0 * next() - 2.0, 4.0 * next() - 2.0]),
                t: [0.6 * next() - 0.3, 0.6 * next() - 0.3, 0.6 * next() - 0.3],
            };
            let lo: [usize; 3] = std::array::from_fn(|_| (next() * 8.0) as usize);
            let hi: [usize; 3] = std::array::from_fn(|k| (lo[k] + 8 + (next() * 16.0) as usize).min(n - 1));
            let roi = Roi { lo, hi };
            let in_roi = |i: usize| {
                let c = super::super::region::unflatten(i, n);
                (0..3).all(|k| c[k] >= lo[k] && c[k] <= hi[k])
            };
            for single in [false, true] {
                let view = GridView {
                    n,
                    lo: -1.0,
                    spacing,
                    trunc: 1.2 * spacing,
                    values: &values,
                    single,
                };
                let band = 3.0 * view.trunc;
                let sample = if round % 2 == 0 { u64::MAX } else { u64::MAX / 3 };
                let got: Vec<(usize, u64)> = view
                    .gather_shell(&roi, &sq, band, sample)
                    .iter()
                    .map(|v| (v.index, v.d.to_bits()))
                    .collect();
                let want: Vec<(usize, u64)> = (0..values.len())
                    .filter(|&i| in_roi(i) && !values[i].is_nan() && (sample == u64::MAX || voxel_hash(i) < sample))
                    .map(|i| (i, distance(&view, &sq, i)))
                    .filter(|&(_, d)| d < band && d > -band)
                    .map(|(i, d)| (i, d.to_bits()))
                    .collect();
                assert_eq!(got, want, "round {round} single {single}: shell gather");
                let range = 0.5 * spacing;
                let mut got: Vec<(usize, bool)> = view
                    .gather_occupancy(&roi, &sq, range)
                    .iter()
                    .map(|&(i, _, inside)| (i, inside))
                    .collect();
                got.sort_unstable();
                let want: Vec<(usize, bool)> = (0..values.len())
                    .filter(|&i| in_roi(i))
                    .map(|i| (i, distance(&view, &sq, i)))
                    .filter(|&(_, d)| d < range || d <= 0.0)
                    .map(|(i, d)| (i, d <= 0.0))
                    .collect();
                assert_eq!(got, want, "round {round} single {single}: occupancy");
                assert!(round > 3 || !want.is_empty(), "round {round}: nothing to gather");
            }
        }
    }
}
