//! Pruning of redundant primitives (MP has no such step; docs/design.md §6 "No
//! pruning"), written once over [`Solid`] so that the fit's raw
//! superquadrics and the importer's matched primitives (exact gauges) are
//! pruned by the same rules:
//!
//! - [`prune_unique`]: drop, one at a time, the primitive with the smallest
//!   share of volume that no other remaining primitive covers, while that share
//!   is below a threshold;
//! - [`prune_by_occupancy`]: drop primitives while the voxel IoU of the union
//!   against the grid's interior stays within a tolerance;
//! - [`prune_by_evidence`] (over [`Signed`]): drop primitives while the
//!   union's distance misfit to the TSDF does not rise beyond a tolerance.

use super::sq::{Levels, Sq, LANES};
use crate::model::Primitive;
use crate::sdf::Tsdf;
use rayon::prelude::*;

/// Lattice points per axis in each primitive's local box.
pub(crate) const LATTICE: usize = 16;

/// A posed solid with a gauge: inside where `gauge_local < 1`.
pub(crate) trait Solid: Sync {
    /// Semi-axes of the local box.
    fn half_size(&self) -> [f64; 3];
    /// Rotation (columns are the local axes in world coordinates).
    fn rot(&self) -> [[f64; 3]; 3];
    /// Centre.
    fn centre(&self) -> [f64; 3];
    /// The gauge at a local point (< 1 inside). Even in each coordinate
    /// (every gauge takes |x|, |y|, |z|), bit for bit: [`lattice_gauges`]
    /// relies on it.
    fn gauge_at(&self, local: [f64; 3]) -> f64;
    /// The gauge at up to [`LANES`] local points into `out` (as long),
    /// each within a relative [`SCREEN_ERROR`] of [`Solid::gauge_at`]'s but
    /// not necessarily with its bits: a cheaper evaluation for
    /// [`Placed::inside_each`] to tell the points away from the surface.
    /// By default [`Solid::gauge_at`] itself.
    fn gauges_screen(&self, locals: &[[f64; 3]], out: &mut [f64]) {
        for (l, o) in locals.iter().zip(out) {
            *o = self.gauge_at(*l);
        }
    }
    /// Closed-form volume, or `None` to measure it on the lattice.
    fn exact_volume(&self) -> Option<f64>;

    /// The solid with its pose evaluated once, for many inside tests.
    fn placed(&self) -> Placed<'_, Self>
    where
        Self: Sized,
    {
        Placed {
            solid: self,
            r: self.rot(),
            t: self.centre(),
            h: self.half_size(),
        }
    }
}

/// A [`Solid`] with its rotation, centre and semi-axes taken once: a
/// primitive's rotation matrix comes from its Euler angles (three sin_cos), and
/// the coverage tests ask every solid about thousands of points.
pub(crate) struct Placed<'a, S> {
    solid: &'a S,
    r: [[f64; 3]; 3],
    t: [f64; 3],
    h: [f64; 3],
}

impl<S: Solid> Placed<'_, S> {
    /// Whether a world point is inside.
    pub(crate) fn inside(&self, p: [f64; 3]) -> bool {
        let (r, t) = (&self.r, self.t);
        let d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
        let local = [0, 1, 2].map(|j| r[0][j] * d[0] + r[1][j] * d[1] + r[2][j] * d[2]);
        // Every gauge is at least the max-norm of (x/a, y/b, z/c), so nothing
        // outside the local box is inside: most of the coverage tests stop here.
        if (0..3).any(|k| local[k].abs() >= self.h[k]) {
            return false;
        }
        self.solid.gauge_at(local) < 1.0
    }

    /// Calls `f(m)` for every `points[m]` that is inside, in order: the
    /// answers of [`Placed::inside`], bit for bit.
    ///
    /// How: the points in the local box go in blocks of [`LANES`] through
    /// [`Solid::gauges_screen`] (a matched primitive's gauge by the vector
    /// kernel, where `gauge_at` takes four `powf`); a screened gauge
    /// farther than [`SCREEN_MARGIN`] from 1 decides, since both gauges are
    /// within [`SCREEN_ERROR`] of the true value, and only the points
    /// within the margin (or with a non-finite screen) take `gauge_at`.
    pub(crate) fn inside_each(&self, points: &[[f64; 3]], mut f: impl FnMut(usize)) {
        let (r, t) = (&self.r, self.t);
        let mut locals = [[0.0; 3]; LANES];
        let mut index = [0usize; LANES];
        let mut screen = [0.0; LANES];
        let mut n = 0;
        let mut flush = |locals: &[[f64; 3]], index: &[usize], f: &mut dyn FnMut(usize)| {
            self.solid.gauges_screen(locals, &mut screen[..locals.len()]);
            for ((l, &m), &g) in locals.iter().zip(index).zip(&screen) {
                let inside = if g < 1.0 - SCREEN_MARGIN {
                    true
                } else if g >= 1.0 + SCREEN_MARGIN {
                    false
                } else {
                    self.solid.gauge_at(*l) < 1.0
                };
                if inside {
                    f(m);
                }
            }
        };
        for (m, p) in points.iter().enumerate() {
            // The local point and box test of `inside`, operation for operation.
            let d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
            let local = [0, 1, 2].map(|j| r[0][j] * d[0] + r[1][j] * d[1] + r[2][j] * d[2]);
            if (0..3).any(|k| local[k].abs() >= self.h[k]) {
                continue;
            }
            locals[n] = local;
            index[n] = m;
            n += 1;
            if n == LANES {
                flush(&locals, &index, &mut f);
                n = 0;
            }
        }
        if n > 0 {
            flush(&locals[..n], &index[..n], &mut f);
        }
    }

    /// A world box (lower, upper corner) that holds every point
    /// [`Placed::inside`] accepts: the local box's, widened by a relative
    /// 10⁻⁷ for the rounding of the local coordinates, so a box test
    /// against it may skip the inside test and not change its answer.
    pub(crate) fn world_box(&self) -> ([f64; 3], [f64; 3]) {
        let ext = [0, 1, 2].map(|k| (0..3).map(|j| (self.r[k][j] * self.h[j]).abs()).sum::<f64>());
        let scale = 1.0 + (0..3).map(|k| self.t[k].abs() + ext[k]).fold(0.0, f64::max);
        let ext = ext.map(|e| e + 1e-7 * scale);
        (
            [0, 1, 2].map(|k| self.t[k] - ext[k]),
            [0, 1, 2].map(|k| self.t[k] + ext[k]),
        )
    }
}

/// Whether two world boxes (lower, upper corner) meet.
pub(crate) fn boxes_meet(a: &([f64; 3], [f64; 3]), b: &([f64; 3], [f64; 3])) -> bool {
    (0..3).all(|k| a.0[k] <= b.1[k] && b.0[k] <= a.1[k])
}

impl Solid for Sq {
    fn half_size(&self) -> [f64; 3] {
        self.size
    }
    fn rot(&self) -> [[f64; 3]; 3] {
        self.r
    }
    fn centre(&self) -> [f64; 3] {
        self.t
    }
    fn gauge_at(&self, local: [f64; 3]) -> f64 {
        self.gauge_local(local)
    }
    fn exact_volume(&self) -> Option<f64> {
        None
    }
}

impl Solid for Primitive {
    fn half_size(&self) -> [f64; 3] {
        self.size().map(f64::from)
    }
    fn rot(&self) -> [[f64; 3]; 3] {
        self.pose().r
    }
    fn centre(&self) -> [f64; 3] {
        self.pose().t
    }
    fn gauge_at(&self, local: [f64; 3]) -> f64 {
        self.gauge_local(local)
    }
    fn gauges_screen(&self, locals: &[[f64; 3]], out: &mut [f64]) {
        // `gauge_local`'s normalization, then the kernel's levels.
        let s = self.size().map(f64::from);
        let mut u = [[0.0; 3]; LANES];
        for (u, l) in u.iter_mut().zip(locals) {
            *u = [l[0] / s[0], l[1] / s[1], l[2] / s[2]];
        }
        let g = self.gauge_rules().values_block(&u[..locals.len()]);
        out.copy_from_slice(&g[..locals.len()]);
    }
    fn exact_volume(&self) -> Option<f64> {
        Some(self.volume())
    }
}

/// A bound on the relative error of [`Solid::gauges_screen`] and of
/// [`Solid::gauge_at`] against the true gauge: `powf` is within an ulp,
/// the kernel's ln and exp within two (`model::fastmath`), and a level's
/// value m·exp(ε/2·ln(1 + ρ)) carries their errors as a few ulp more, each
/// level over the other's (the test `the_screen_is_within_its_error` measures
/// it). Far above, so that no accident of rounding is near it.
const SCREEN_ERROR: f64 = 1e-12;

/// [`Placed::inside_each`] trusts a screened gauge farther than this from
/// 1 (10⁻⁹): with both gauges within [`SCREEN_ERROR`] of the true value g, a
/// screened value below 1 − 10⁻⁹ means g < 1 − 10⁻⁹ + 2·10⁻¹², and
/// `gauge_at` below 1 as well; above 1 + 10⁻⁹ likewise.
pub(crate) const SCREEN_MARGIN: f64 = 1e3 * SCREEN_ERROR;

/// The centre of lattice cell `j` of [`LATTICE`] over [−1, 1]: a multiple of
/// 1/16, exact, and `lattice_coord(LATTICE − 1 − j) = −lattice_coord(j)`.
fn lattice_coord(j: usize) -> f64 {
    -1.0 + (2 * j + 1) as f64 / LATTICE as f64
}

/// A solid's local lattice point (a, b, c): the cell centres of its local
/// box, (f(a)·a₀, f(b)·b₀, f(c)·c₀) with f = [`lattice_coord`].
pub(crate) fn lattice_point(size: [f64; 3], a: usize, b: usize, c: usize) -> [f64; 3] {
    [
        lattice_coord(a) * size[0],
        lattice_coord(b) * size[1],
        lattice_coord(c) * size[2],
    ]
}

/// [`Solid::gauge_at`] at every point of the solid's [`LATTICE`]³ local
/// lattice ([`lattice_point`]), index (a·L + b)·L + c: the unique-volume
/// prune's and the stray measure's (`import::prune::measure_stray`) samples.
///
/// How: the lattice is symmetric about the centre, the coordinates of
/// point j and point L − 1 − j are negatives of each other exactly (so are
/// their products with a semi-axis) and the gauge is even in each
/// coordinate, so one octant's gauges give all eight, bit for bit: an
/// eighth of the gauge evaluations (four `powf` each for a matched
/// primitive).
pub(crate) fn lattice_gauges<S: Solid>(s: &S) -> Vec<f64> {
    const HALF: usize = LATTICE / 2;
    let size = s.half_size();
    let mut octant = [0.0; HALF * HALF * HALF];
    for a in 0..HALF {
        for b in 0..HALF {
            for c in 0..HALF {
                octant[(a * HALF + b) * HALF + c] = s.gauge_at(lattice_point(size, a, b, c));
            }
        }
    }
    let fold = |j: usize| j.min(LATTICE - 1 - j);
    let mut out = Vec::with_capacity(LATTICE * LATTICE * LATTICE);
    for a in 0..LATTICE {
        for b in 0..LATTICE {
            for c in 0..LATTICE {
                out.push(octant[(fold(a) * HALF + fold(b)) * HALF + fold(c)]);
            }
        }
    }
    out
}

/// For each solid, its inside lattice samples, each with the list of other
/// solids covering it.
fn coverage<S: Solid>(items: &[S]) -> Vec<Vec<Vec<u32>>> {
    let k = items.len();
    let placed: Vec<Placed<'_, S>> = items.iter().map(|s| s.placed()).collect();
    let boxes: Vec<_> = placed.iter().map(Placed::world_box).collect();
    (0..k)
        .into_par_iter()
        .map(|i| {
            // Only the solids whose box meets this one's can cover its
            // points (in index order, as the lists are).
            let near: Vec<usize> = (0..k).filter(|&j| j != i && boxes_meet(&boxes[i], &boxes[j])).collect();
            let s = &items[i];
            let (size, r, t) = (s.half_size(), s.rot(), s.centre());
            let gauges = lattice_gauges(s);
            let mut points = Vec::new();
            for a in 0..LATTICE {
                for b in 0..LATTICE {
                    for c in 0..LATTICE {
                        if gauges[(a * LATTICE + b) * LATTICE + c] >= 1.0 {
                            continue;
                        }
                        let local = lattice_point(size, a, b, c);
                        let mut p = t;
                        for (row, pr) in p.iter_mut().enumerate() {
                            *pr += r[row][0] * local[0] + r[row][1] * local[1] + r[row][2] * local[2];
                        }
                        points.push(p);
                    }
                }
            }
            // Neighbour by neighbour (each point's list in index order, as
            // a point-by-point filter gives it), so that each tests its
            // points as blocks.
            let mut out: Vec<Vec<u32>> = vec![Vec::new(); points.len()];
            for &j in &near {
                placed[j].inside_each(&points, |m| out[m].push(j as u32));
            }
            out
        })
        .collect()
}

/// Unique-volume pruning: repeatedly drops the alive solid with the smallest
/// share of volume no other alive solid covers, while that share is below
/// `threshold`; at least one stays. The share is of the solid's own volume,
/// or with `of_union` the smaller of that and its unique volume over the
/// union's volume (which also drops small slivers that are mostly their own).
/// Ties go to the later solid, so the earlier (larger-region) fit survives.
/// Returns the removed indices in removal order.
pub(crate) fn prune_unique<S: Solid>(items: &[S], threshold: f64, of_union: bool) -> Vec<usize> {
    let k = items.len();
    let covers = coverage(items);
    // Each inside lattice point of solid i stands for volume(i) / (its inside
    // points) when the volume is exact, else for one lattice cell of its box.
    let cell: Vec<f64> = items
        .iter()
        .zip(&covers)
        .map(|(s, c)| match s.exact_volume() {
            Some(v) if !c.is_empty() => v / c.len() as f64,
            Some(_) => 0.0,
            None => {
                let h = s.half_size();
                8.0 * h[0] * h[1] * h[2] / (LATTICE * LATTICE * LATTICE) as f64
            }
        })
        .collect();
    let mut alive = vec![true; k];
    let mut removed = Vec::new();
    // Per inside point of each solid, how many alive others cover it, and
    // per solid the points it covers: a removal then updates only the
    // counts of the points it covered (integers, so the same shares as a
    // recount from scratch every round, which took most of the prune's
    // time at a hundred primitives and more).
    let mut count: Vec<Vec<u32>> = covers
        .iter()
        .map(|c| c.iter().map(|by| by.len() as u32).collect())
        .collect();
    let mut covering: Vec<Vec<(u32, u32)>> = vec![Vec::new(); k];
    for (i, c) in covers.iter().enumerate() {
        for (p, by) in c.iter().enumerate() {
            for &j in by {
                covering[j as usize].push((i as u32, p as u32));
            }
        }
    }
    let mut unique: Vec<usize> = count.iter().map(|c| c.iter().filter(|&&n| n == 0).count()).collect();
    loop {
        // The union's volume: each alive solid's points counted once, by the
        // lowest alive index that contains them.
        let union: f64 = if of_union {
            (0..k)
                .filter(|&i| alive[i])
                .map(|i| {
                    let first = covers[i]
                        .iter()
                        .filter(|by| by.iter().all(|&j| !alive[j as usize] || j as usize > i))
                        .count();
                    first as f64 * cell[i]
                })
                .sum()
        } else {
            0.0
        };
        let mut worst: Option<(f64, usize)> = None;
        for i in (0..k).filter(|&i| alive[i]) {
            let total = covers[i].len();
            let own = if total == 0 {
                0.0
            } else {
                unique[i] as f64 / total as f64
            };
            let share = if of_union {
                let global = if union > 0.0 {
                    unique[i] as f64 * cell[i] / union
                } else {
                    0.0
                };
                own.min(global)
            } else {
                own
            };
            if worst.is_none_or(|(w, _)| share <= w) {
                worst = Some((share, i));
            }
        }
        match worst {
            Some((share, i)) if share < threshold && alive.iter().filter(|a| **a).count() > 1 => {
                alive[i] = false;
                removed.push(i);
                for &(o, p) in &covering[i] {
                    let n = &mut count[o as usize][p as usize];
                    *n -= 1;
                    unique[o as usize] += (*n == 0) as usize;
                }
            }
            _ => break,
        }
    }
    removed
}

/// Greedy pruning by occupancy: while removing some solid keeps the voxel IoU
/// between the union and the grid's interior ({TSDF ≤ 0}) within `tolerance`
/// of the IoU before pruning (a total budget, not per step), remove the one
/// whose removal leaves the highest IoU. Catches duplicates of one part (a
/// poor local minimum beside a good fit) that the unique-volume test keeps
/// because each covers some volume alone. `values` is the N³ grid (x slowest)
/// of vertex-centred samples `lo + i·spacing`; NaN counts as outside.
/// Returns the removed indices in removal order.
pub(crate) fn prune_by_occupancy<S: Solid>(
    items: &[S],
    values: &[f32],
    n: usize,
    lo: f64,
    spacing: f64,
    tolerance: f64,
) -> Vec<usize> {
    let k = items.len();
    if k < 2 || n == 0 {
        return Vec::new();
    }
    // Voxels covered by each solid (within its bounding box).
    let covered: Vec<Vec<usize>> = items
        .par_iter()
        .map(|s| {
            let (size, r, t) = (s.half_size(), s.rot(), s.centre());
            let mut out = Vec::new();
            let mut blo = [0usize; 3];
            let mut bhi = [0usize; 3];
            for j in 0..3 {
                let ext: f64 = (0..3).map(|i| r[j][i].abs() * size[i]).sum();
                let a = ((t[j] - ext - lo) / spacing).floor().max(0.0);
                let b = ((t[j] + ext - lo) / spacing).ceil().max(0.0);
                blo[j] = (a as usize).min(n - 1);
                bhi[j] = (b as usize).min(n - 1);
            }
            let placed = s.placed();
            for ix in blo[0]..=bhi[0] {
                for iy in blo[1]..=bhi[1] {
                    for iz in blo[2]..=bhi[2] {
                        let p = [
                            lo + ix as f64 * spacing,
                            lo + iy as f64 * spacing,
                            lo + iz as f64 * spacing,
                        ];
                        if placed.inside(p) {
                            out.push((ix * n + iy) * n + iz);
                        }
                    }
                }
            }
            out
        })
        .collect();
    let mut count = vec![0u16; values.len()];
    for c in &covered {
        for &v in c {
            count[v] = count[v].saturating_add(1);
        }
    }
    let interior = |v: usize| values[v] <= 0.0;
    let inside_total = (0..values.len()).filter(|&v| interior(v)).count() as f64;
    let mut inter = 0f64;
    let mut union = inside_total;
    for (v, &c) in count.iter().enumerate() {
        if c > 0 {
            if interior(v) {
                inter += 1.0;
            } else {
                union += 1.0;
            }
        }
    }
    let mut alive = vec![true; k];
    let mut removed = Vec::new();
    let initial = inter / union.max(1.0);
    while alive.iter().filter(|a| **a).count() > 1 {
        let mut best: Option<(f64, usize, f64, f64)> = None;
        for i in (0..k).filter(|&i| alive[i]) {
            let (mut di, mut du) = (0.0, 0.0);
            for &v in &covered[i] {
                if count[v] == 1 {
                    if interior(v) {
                        di += 1.0;
                    } else {
                        du += 1.0;
                    }
                }
            }
            let iou = (inter - di) / (union - du).max(1.0);
            if best.is_none_or(|(b, ..)| iou > b) {
                best = Some((iou, i, di, du));
            }
        }
        match best {
            Some((iou, i, di, du)) if iou >= initial - tolerance => {
                alive[i] = false;
                removed.push(i);
                inter -= di;
                union -= du;
                for &v in &covered[i] {
                    count[v] -= 1;
                }
            }
            _ => break,
        }
    }
    removed
}

/// A posed solid with a signed distance, for [`prune_by_evidence`].
pub(crate) trait Signed: Sync {
    /// The world box outside which the distance is at least `margin`.
    fn dilated_box(&self, margin: f64) -> ([f64; 3], [f64; 3]);
    /// The signed distances (negative inside) at world points, into `out`
    /// (as long as `points`).
    fn distances(&self, points: &[[f64; 3]], out: &mut [f64]);
}

/// A fitted superquadric under the fit's residual distance: radial, or
/// first-order with `taubin` (the same values as the LM's residuals).
pub(crate) struct SqDistance {
    pub sq: Sq,
    pub taubin: bool,
    /// The levels in f32 ([`super::FitOptions::single_precision`]).
    pub single: bool,
}

impl Signed for SqDistance {
    fn dilated_box(&self, margin: f64) -> ([f64; 3], [f64; 3]) {
        // The radial surface point lies in the local box, so beyond the box
        // dilated by `margin` the distance is at least `margin`.
        self.sq.dilated_box(margin)
    }
    fn distances(&self, points: &[[f64; 3]], out: &mut [f64]) {
        let mut levels = Levels::new();
        for (p, o) in points.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let mut d = [0.0; LANES];
            self.sq.distance_block(p, self.taubin, self.single, &mut levels, &mut d);
            o.copy_from_slice(&d[..p.len()]);
        }
    }
}

/// Evidence pruning: repeatedly drops the primitive whose removal lowers the
/// union's misfit to the TSDF the most, while some removal does not raise it
/// by more than `tolerance` (a share of the misfit before pruning, a total
/// budget); at least one primitive stays. Returns the removed indices in
/// removal order (none for more than 65 535 primitives, the index width of
/// the voxel lists).
///
/// How: the misfit is Σ (clip(d∪(x), ±τ) − TSDF(x))² over the grid voxels
/// with d∪ = min over the primitives of their signed distance ([`Signed`]:
/// the fit's residual distance, or the matching's) and τ the truncation. Each primitive
/// lists the voxels of its box dilated by τ where its distance is below τ;
/// elsewhere it reads +τ and cannot change the union. Voxels where no
/// primitive is within τ add the same to every candidate's misfit and are
/// left out.
///
/// Why: the unique-volume rule asks how much of a primitive no other covers,
/// which cannot tell a real small part from a cap that sticks out of the
/// surface (a rectangular dome imported with two flat domes on its poles, 5 to
/// 10 % of them their own, and a quarter of them outside the true shape). A
/// voxel occupancy rule removes parts thinner than a voxel (no grid point
/// falls inside the plane's wings); the distance misfit does not, because
/// the TSDF near a thin part is small whether or not a sample lies inside it.
pub(crate) fn prune_by_evidence<S: Signed>(items: &[S], grid: &Tsdf, tolerance: f64) -> Vec<usize> {
    let k = items.len();
    if k < 2 || k > u16::MAX as usize {
        return Vec::new();
    }
    let trunc = grid.truncation();
    let entries = near_entries(items, grid);
    // Group boundaries: one group per voxel.
    let mut starts = vec![0usize];
    for j in 1..entries.len() {
        if entries[j].0 != entries[j - 1].0 {
            starts.push(j);
        }
    }
    starts.push(entries.len());
    let values = grid.values();
    let misfit = |d: f64, s: f64| (d - s) * (d - s);
    let mut alive = vec![true; k];
    let mut removed = Vec::new();
    let mut budget = None;
    while alive.iter().filter(|a| **a).count() > 1 {
        // Per voxel: the union's distance, its owner and the runner-up
        // (the union's distance once the owner goes).
        let mut delta = vec![0.0f64; k];
        let mut total = 0.0;
        for w in starts.windows(2) {
            let group = &entries[w[0]..w[1]];
            let s = (values[group[0].0] as f64).clamp(-trunc, trunc);
            let (mut best, mut owner, mut second) = (trunc, usize::MAX, trunc);
            for &(_, i, d) in group {
                let (i, d) = (i as usize, d as f64);
                if !alive[i] {
                    continue;
                }
                if d < best {
                    second = best;
                    best = d;
                    owner = i;
                } else if d < second {
                    second = d;
                }
            }
            total += misfit(best, s);
            if owner != usize::MAX {
                delta[owner] += misfit(second, s) - misfit(best, s);
            }
        }
        let allowed = *budget.get_or_insert(tolerance * total);
        let pick = (0..k)
            .filter(|&i| alive[i])
            .min_by(|&a, &b| delta[a].total_cmp(&delta[b]).then(b.cmp(&a)));
        match pick {
            Some(i) if delta[i] <= allowed => {
                alive[i] = false;
                removed.push(i);
                budget = Some(allowed - delta[i].max(0.0));
            }
            _ => break,
        }
    }
    removed
}

/// (voxel, primitive, distance clipped below at −τ) for every grid voxel
/// and primitive whose distance there is below the truncation τ, sorted by
/// voxel then primitive. Each primitive visits only its box dilated by τ.
fn near_entries<S: Signed>(items: &[S], grid: &Tsdf) -> Vec<(usize, u16, f32)> {
    let trunc = grid.truncation();
    let k = items.len();
    let mut entries: Vec<(usize, u16, f32)> = (0..k)
        .into_par_iter()
        .flat_map_iter(|i| {
            let s = &items[i];
            let (lo, hi) = s.dilated_box(trunc);
            let [bx, by, bz] = grid.index_box(lo, hi);
            let mut out = Vec::new();
            let (mut points, mut index, mut d) = (Vec::new(), Vec::new(), Vec::new());
            for ix in bx.0..=bx.1 {
                for iy in by.0..=by.1 {
                    // One row at a time, so a solid can evaluate it as a block.
                    points.clear();
                    index.clear();
                    for iz in bz.0..=bz.1 {
                        if grid.get(ix, iy, iz).is_finite() {
                            points.push(grid.point(ix, iy, iz));
                            index.push(grid.index(ix, iy, iz));
                        }
                    }
                    d.resize(points.len(), 0.0);
                    s.distances(&points, &mut d);
                    for (&v, &d) in index.iter().zip(&d) {
                        if d < trunc {
                            out.push((v, i as u16, d.max(-trunc) as f32));
                        }
                    }
                }
            }
            out
        })
        .collect();
    entries.sort_unstable_by_key(|e| (e.0, e.1));
    entries
}

/// The union's misfit to the TSDF, Σ (clip(d∪, ±τ) − clip(TSDF, ±τ))² over
/// the voxels where some primitive is within τ ([`prune_by_evidence`]'s
/// measure before any removal); 0 for more than 65 535 primitives.
pub(crate) fn union_misfit<S: Signed>(items: &[S], grid: &Tsdf) -> f64 {
    if items.len() > u16::MAX as usize {
        return 0.0;
    }
    let trunc = grid.truncation();
    let entries = near_entries(items, grid);
    let values = grid.values();
    let mut total = 0.0;
    for group in entries.chunk_by(|a, b| a.0 == b.0) {
        let best = group.iter().fold(trunc, |m, e| m.min(e.2 as f64));
        let s = (values[group[0].0] as f64).clamp(-trunc, trunc);
        total += (best - s) * (best - s);
    }
    total
}

/// Removes the entries at `removed` (indices into `items`) in place, keeping order.
pub(crate) fn remove_indices<T>(items: &mut Vec<T>, removed: &[usize]) {
    let mut idx = 0;
    items.retain(|_| {
        let keep = !removed.contains(&idx);
        idx += 1;
        keep
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    const I: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

    /// The TSDF of a union of spheres (centre, radius) on a 41³ grid over
    /// [−1, 1]³, truncated at two voxels.
    fn spheres(balls: &[([f64; 3], f64)]) -> Tsdf {
        crate::testing::grid_from(41, 2.0, |p| {
            balls
                .iter()
                .map(|(c, r)| ((0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>()).sqrt() - r)
                .fold(f64::INFINITY, f64::min)
        })
    }

    fn ball(t: [f64; 3], r: f64, taubin: bool) -> SqDistance {
        SqDistance {
            sq: Sq {
                eps: [1.0, 1.0],
                size: [r; 3],
                r: I,
                t,
            },
            taubin,
            single: false,
        }
    }

    /// The unique-volume prune with its shortcuts (neighbours culled by
    /// box, shares updated per removal) removes what the plain rule
    /// removes: every other solid tested at every lattice point
    /// ([`Primitive::contains`]), the shares recounted from scratch each
    /// round, on clusters of overlapping primitives of every type at
    /// several thresholds, in both share modes.
    #[test]
    fn unique_prune_shortcuts_keep_the_plain_rule() {
        use crate::model::PrimType;
        fn plain(items: &[Primitive], threshold: f64, of_union: bool) -> Vec<usize> {
            let k = items.len();
            let f = |j: usize| -1.0 + (2 * j + 1) as f64 / LATTICE as f64;
            let covers: Vec<Vec<Vec<usize>>> = (0..k)
                .map(|i| {
                    let (s, pose) = (items[i].size().map(f64::from), items[i].pose());
                    let mut out = Vec::new();
                    for a in 0..LATTICE {
                        for b in 0..LATTICE {
                            for c in 0..LATTICE {
                                let local = [f(a) * s[0], f(b) * s[1], f(c) * s[2]];
                                if items[i].gauge_local(local) >= 1.0 {
                                    continue;
                                }
                                let mut p = pose.t;
                                for (row, pr) in p.iter_mut().enumerate() {
                                    *pr += (0..3).map(|j| pose.r[row][j] * local[j]).sum::<f64>();
                                }
                                out.push((0..k).filter(|&j| j != i && items[j].contains(p)).collect());
                            }
                        }
                    }
                    out
                })
                .collect();
            let cell: Vec<f64> = (0..k)
                .map(|i| items[i].volume() / covers[i].len().max(1) as f64)
                .collect();
            let (mut alive, mut removed) = (vec![true; k], Vec::new());
            loop {
                let free = |i: usize, by: &Vec<usize>, first: bool| by.iter().all(|&j| !alive[j] || (first && j > i));
                let unique: Vec<usize> = (0..k)
                    .map(|i| covers[i].iter().filter(|b| free(i, b, false)).count())
                    .collect();
                let union: f64 = (0..k)
                    .filter(|&i| alive[i])
                    .map(|i| covers[i].iter().filter(|b| free(i, b, true)).count() as f64 * cell[i])
                    .sum();
                let mut worst: Option<(f64, usize)> = None;
                for i in (0..k).filter(|&i| alive[i]) {
                    let own = unique[i] as f64 / covers[i].len().max(1) as f64;
                    let share = if of_union {
                        own.min(if union > 0.0 {
                            unique[i] as f64 * cell[i] / union
                        } else {
                            0.0
                        })
                    } else {
                        own
                    };
                    if worst.is_none_or(|(w, _)| share <= w) {
                        worst = Some((share, i));
                    }
                }
                match worst {
                    Some((share, i)) if share < threshold && alive.iter().filter(|a| **a).count() > 1 => {
                        alive[i] = false;
                        removed.push(i);
                    }
                    _ => break,
                }
            }
            removed
        }
        let mut seed = 41u64;
        let rnd = crate::testing::lcg;
        for case in 0..4 {
            let mut items = Vec::new();
            for c in 0..3 {
                let centre = [c as f64 - 1.0, 0.3 * rnd(&mut seed), 0.0];
                for _ in 0..6 {
                    let kind = PrimType::ALL[1 + (rnd(&mut seed) * 8.99) as usize];
                    let (c1, c2) = kind.classes().unwrap();
                    let mid = 0.6 + rnd(&mut seed);
                    let eps = |c: crate::model::ExponentClass| match c {
                        crate::model::ExponentClass::Low => 0.2,
                        crate::model::ExponentClass::Mid => mid,
                        crate::model::ExponentClass::High => 2.5,
                    };
                    let e = [eps(c1) as f32, eps(c2) as f32];
                    let size = [0, 1, 2].map(|_| (0.1 + 0.4 * rnd(&mut seed)) as f32);
                    let t = centre.map(|v| (v + 0.2 * rnd(&mut seed) - 0.1) as f32);
                    let r = [0, 1, 2].map(|_| (3.0 * rnd(&mut seed)) as f32);
                    items.push(Primitive::new(kind, size, e, t, r).unwrap());
                }
            }
            // An exact copy: its twin covers all of it.
            items.push(items[case]);
            for threshold in [0.02, 0.2, 0.5] {
                for of_union in [false, true] {
                    let want = plain(&items, threshold, of_union);
                    assert_eq!(
                        prune_unique(&items, threshold, of_union),
                        want,
                        "case {case} {threshold} {of_union}"
                    );
                }
            }
        }
    }

    /// Random primitives of every type (the raw superquadric too) with
    /// exponents inside their classes, posed anywhere near the origin.
    fn random_primitives(seed: &mut u64, count: usize) -> Vec<Primitive> {
        use crate::model::{ExponentClass, PrimType};
        let rnd = crate::testing::lcg;
        (0..count)
            .map(|i| {
                let kind = PrimType::ALL[i % PrimType::ALL.len()];
                let (c1, c2) = kind.classes().unwrap_or((ExponentClass::Mid, ExponentClass::Mid));
                let mut eps = |c: ExponentClass| match c {
                    ExponentClass::Low => 0.05 + 0.4 * rnd(seed),
                    ExponentClass::Mid => 0.5 + 1.5 * rnd(seed),
                    ExponentClass::High => 2.01 + 1.9 * rnd(seed),
                };
                let e = [eps(c1) as f32, eps(c2) as f32];
                let size = [0, 1, 2].map(|_| (0.05 + 0.5 * rnd(seed)) as f32);
                let t = [0, 1, 2].map(|_| (0.4 * rnd(seed) - 0.2) as f32);
                let r = [0, 1, 2].map(|_| (6.0 * rnd(seed)) as f32);
                Primitive::new(kind, size, e, t, r).unwrap()
            })
            .collect()
    }

    /// [`lattice_gauges`] from one octant is the gauge at every lattice
    /// point, bit for bit, for matched primitives and raw superquadrics.
    #[test]
    fn lattice_gauges_are_the_plain_loop() {
        fn plain<S: Solid>(s: &S) -> Vec<u64> {
            let f = |j: usize| -1.0 + (2 * j + 1) as f64 / LATTICE as f64;
            let size = s.half_size();
            let mut out = Vec::new();
            for a in 0..LATTICE {
                for b in 0..LATTICE {
                    for c in 0..LATTICE {
                        out.push(s.gauge_at([f(a) * size[0], f(b) * size[1], f(c) * size[2]]).to_bits());
                    }
                }
            }
            out
        }
        let bits = |g: Vec<f64>| g.into_iter().map(f64::to_bits).collect::<Vec<_>>();
        let mut seed = 5u64;
        for p in random_primitives(&mut seed, 40) {
            assert_eq!(bits(lattice_gauges(&p)), plain(&p), "{p:?}");
            let sq = Sq {
                eps: p.eps().map(f64::from),
                size: p.size().map(f64::from),
                r: p.pose().r,
                t: p.pose().t,
            };
            assert_eq!(bits(lattice_gauges(&sq)), plain(&sq));
        }
    }

    /// Local points of a primitive: random ones in its box and ones on its
    /// surface moved off it by relative steps from 10⁻¹⁴ to 10⁻⁶, either
    /// way, where the screen cannot decide and the gauge must.
    fn test_points(p: &Primitive, seed: &mut u64) -> Vec<[f64; 3]> {
        let rnd = crate::testing::lcg;
        let s = p.size().map(f64::from);
        let gauge = p.gauge_rules();
        let mut out = Vec::new();
        for _ in 0..200 {
            out.push([0, 1, 2].map(|k| (2.4 * rnd(seed) - 1.2) * s[k]));
            let u = gauge.polar_point(6.3 * rnd(seed), 3.1 * rnd(seed) - 1.55);
            for step in [0.0, 1e-14, -1e-14, 1e-11, -1e-11, 1e-9, -1e-9, 1e-6, -1e-6] {
                out.push([0, 1, 2].map(|k| u[k] * (1.0 + step) * s[k]));
            }
        }
        // The centre, the axes and a corner of the box.
        out.extend([[0.0; 3], [s[0], 0.0, 0.0], [0.0, 0.5 * s[1], 0.0], [0.0, 0.0, -s[2]], s]);
        out
    }

    /// [`Solid::gauges_screen`] of a matched primitive (the vector kernel)
    /// is within [`SCREEN_ERROR`] of its `powf` gauge, and
    /// [`Placed::inside_each`] gives [`Placed::inside`]'s answers, also at
    /// points a rounding away from the surface.
    #[test]
    fn the_screen_is_within_its_error() {
        let mut seed = 77u64;
        let mut worst = 0.0f64;
        let (mut near, mut decided) = (0, 0);
        for p in random_primitives(&mut seed, 60) {
            let locals = test_points(&p, &mut seed);
            for block in locals.chunks(LANES) {
                let mut screen = [0.0; LANES];
                p.gauges_screen(block, &mut screen[..block.len()]);
                for (l, g) in block.iter().zip(screen) {
                    let exact = p.gauge_at(*l);
                    if exact == 0.0 {
                        assert_eq!(g, 0.0);
                        continue;
                    }
                    let rel = (g - exact).abs() / exact;
                    worst = worst.max(rel);
                    assert!(rel < SCREEN_ERROR, "{p:?} at {l:?}: {g} against {exact}");
                }
            }
            let placed = p.placed();
            let (r, t) = (placed.r, placed.t);
            let world: Vec<[f64; 3]> = locals
                .iter()
                .map(|l| [0, 1, 2].map(|i| t[i] + r[i][0] * l[0] + r[i][1] * l[1] + r[i][2] * l[2]))
                .collect();
            let want: Vec<usize> = (0..world.len()).filter(|&m| placed.inside(world[m])).collect();
            let mut got = Vec::new();
            placed.inside_each(&world, |m| got.push(m));
            assert_eq!(got, want, "{p:?}");
            for l in &locals {
                let g = p.gauge_at(*l);
                if (g - 1.0).abs() < SCREEN_MARGIN {
                    near += 1;
                } else {
                    decided += 1;
                }
            }
        }
        println!("worst relative error {worst:e}");
        // The surface points reach both sides of the margin.
        assert!(near > 1000 && decided > 1000, "{near} {decided}");
    }

    /// The fit's evidence prune (the code the importer's matched primitives
    /// also go through) drops a primitive the TSDF says is empty space and a
    /// duplicate, and keeps a small real part, under both residual distances.
    #[test]
    fn evidence_prune_over_fitted_superquadrics() {
        for taubin in [false, true] {
            let grid = spheres(&[([0.0; 3], 0.5)]);
            // A ball beside the sphere, where the TSDF reads empty space.
            let stray = ball([0.6, 0.0, 0.0], 0.2, taubin);
            let body = ball([0.0; 3], 0.5, taubin);
            assert_eq!(
                prune_by_evidence(&[ball([0.0; 3], 0.5, taubin), stray], &grid, 0.0),
                vec![1]
            );
            // An exact duplicate changes nothing: the later copy goes.
            assert_eq!(
                prune_by_evidence(&[body, ball([0.0; 3], 0.5, taubin)], &grid, 0.0),
                vec![1]
            );
            // A real second part stays, however small.
            let grid = spheres(&[([0.0; 3], 0.5), ([0.75, 0.75, 0.0], 0.15)]);
            let parts = [ball([0.0; 3], 0.5, taubin), ball([0.75, 0.75, 0.0], 0.15, taubin)];
            assert!(prune_by_evidence(&parts, &grid, 0.0).is_empty());
            // Beyond the dilated box every distance is at least the margin.
            let (lo, hi) = parts[1].dilated_box(0.1);
            let mut d = [0.0; 2];
            parts[1].distances(&[[lo[0] - 1e-9, 0.75, 0.0], [0.75, hi[1] + 1e-9, 0.0]], &mut d);
            assert!(d.iter().all(|&d| d >= 0.1 - 1e-9), "{d:?}");
        }
    }
}
