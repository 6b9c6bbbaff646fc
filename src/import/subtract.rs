//! Stage: subtraction. A hollow or concave part as a difference of a few
//! primitives (spec §7.5) instead of a union of many.
//!
//! # How
//! For every part with at least [`SubtractOptions::min_primitives`] matched
//! primitives (parts in parallel, each on its own grid):
//!
//! 1. **Filled shape.** The part's convex hull, as the intersection of the
//!    half-spaces `d·x ≤ h(d)` over [`DIRECTIONS`] directions spread evenly
//!    on the sphere (a Fibonacci lattice), with `h(d)` the largest `d·v`
//!    over the part's vertices. Its field on the part's grid is
//!    `max_d (d·x − h(d))`, truncated as the TSDF is: exact inside the
//!    polytope, a lower bound of the distance outside. A part whose inside
//!    voxels fill more than [`SubtractOptions::max_solidity`] of the hull's
//!    is convex enough that nothing would be carved: it is left as it is.
//! 2. **One positive**: five typed starts at the principal-axes box of the
//!    part's vertices, each refitted to the hull's field by the matching
//!    stage's exact-gauge fit; the best cover of the part's inside is kept
//!    and its faces moved to the best cover ([`one_primitive`]). The cover
//!    counts the inside points a primitive holds less the outside points it
//!    holds weighted by [`OUTSIDE_WEIGHT`] times the part's solidity (its
//!    inside points over its hull's): the cavity is the negatives' to carve,
//!    so the hull's primitive always covers best, also for a part that is
//!    a thin frame of its hull.
//! 3. **Negatives**: the whole import of the carved region's field,
//!    inside the positive shrunk by a voxel and outside the part,
//!    `max(d_positive + h, −TSDF)`, without its stray rule. Where a point is
//!    outside both the positive and the part, a negative would carve
//!    nothing: the field holds no evidence there (NaN, the fit's mask), so a
//!    negative may reach through an open end or past a face (a bore runs
//!    out of the tube, a ball pokes out of the cube it is taken from)
//!    instead of stopping at the positive's surface.
//! 4. **Grow, search, prune.** Negatives grow out of their faces through
//!    open ends ([`grow_negatives`]); a coordinate search on every
//!    primitive's faces, free exponents and small turns raises the voxel
//!    IoU ([`tighten`]); negatives that do not pay are dropped
//!    ([`prune_negatives`]).
//! 5. **Least-squares refit** of the whole difference against the part's
//!    TSDF: the solid's distance `max(min_i d⁺_i, −min_j d⁻_j)` fitted by
//!    Levenberg–Marquardt, primitive by primitive against the others'
//!    latest state, for [`SubtractOptions::refit_sweeps`] passes
//!    (`matching::refine_solid`, the union refit's solver generalized to a
//!    difference). The search moves faces by quarter voxels on every second
//!    grid point; the refit places them to a fraction of a voxel. Kept when
//!    it does not lower the voxel IoU.
//! 6. **Cut.** When that difference is not kept, or kept with more than
//!    one negative, and the part has a flat
//!    face in a plane it lies wholly below ([`support_plane`]: a bowl's
//!    rim), steps 1–5 run again on the part and its mirror image in that
//!    plane ([`mirrored`]), and a box beyond the plane is added as a last
//!    negative ([`cut_box`]) before the refit against the part's own grid.
//!    The nine types are symmetric about their local planes, so a bowl's
//!    hull (a hemisphere, no one primitive) becomes a sphere cut by a box,
//!    and its cavity, mirrored, a whole sphere.
//! 7. **Decision.** The difference replaces the part's union only when it has
//!    fewer primitives and its voxel IoU against the part's inside voxels is
//!    no lower than the union's less [`SubtractOptions::tolerance`]. Both
//!    IoUs are taken on every grid point with the exact inside tests. Of
//!    two differences that both qualify (step 6), the one with fewer
//!    primitives at a voxel IoU within the tolerance, or as few at a higher
//!    one, is taken.
//!
//! The stage runs after the prunes, which reason about a union: it keeps or
//! replaces each part's final union whole. `--no-subtract` leaves it out.

use rayon::prelude::*;

use super::matching::{match_primitives, refine_solid};
use super::options::ImportOptions;
use super::pipeline::import_grid;
use super::state::{map_primitive, Placed, State};
use crate::error::{ErrorKind, Result};
use crate::fit::symmetric_eigen;
use crate::model::{euler_from_matrix, rotation_matrix, ExponentClass, Pose, PrimType, Primitive};
use crate::sdf::Tsdf;

/// Directions of the half-spaces whose intersection stands for the hull.
pub const DIRECTIONS: usize = 96;

/// Options of the subtraction stage ([`ImportOptions::subtract`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct SubtractOptions {
    /// Parts whose union has fewer primitives are left alone (a difference
    /// has at least two). Default: 3.
    pub min_primitives: usize,
    /// Parts whose inside voxels are more than this share of their hull's
    /// are left alone. Default: 0.9.
    pub max_solidity: f64,
    /// How much voxel IoU the difference may lose against the union and
    /// still replace it. Default: 0.005.
    pub tolerance: f64,
    /// A negative whose removal lowers the difference's voxel IoU by no
    /// more than this is dropped. Default: 0.002.
    pub negative_gain: f64,
    /// Gauss–Seidel passes of the least-squares refit of the difference
    /// against the part's TSDF (`matching::refine_solid`); 0 leaves it out.
    /// Default: 3.
    pub refit_sweeps: usize,
    /// Try a part that has a flat face as its mirror image in that face's
    /// plane less a box beyond it, when the plain difference is not kept
    /// (module docs, step 6). Default: true.
    pub cut: bool,
}

impl SubtractOptions {
    /// The defaults.
    pub const DEFAULT: SubtractOptions = SubtractOptions {
        min_primitives: 3,
        max_solidity: 0.9,
        tolerance: 0.005,
        negative_gain: 0.002,
        refit_sweeps: 3,
        cut: true,
    };
}

impl Default for SubtractOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What the stage did with one part.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SubtractRecord {
    /// Index of the part.
    pub part: usize,
    /// Its primitives as a union.
    pub union_primitives: usize,
    /// Voxel IoU of the union against the part's inside.
    pub union_iou: f64,
    /// Positives of the difference tried.
    pub positives: usize,
    /// Negatives of the difference tried.
    pub negatives: usize,
    /// Voxel IoU of the difference after the coordinate search, before
    /// the least-squares refit.
    pub search_iou: f64,
    /// Voxel IoU of the difference.
    pub difference_iou: f64,
    /// True when the difference is that of the part mirrored in a flat
    /// face's plane, less a box beyond that plane (the last negative).
    pub cut: bool,
    /// True when the difference replaced the union.
    pub kept: bool,
}

/// `k` unit vectors spread evenly over the sphere (Fibonacci lattice).
fn directions(k: usize) -> Vec<[f64; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..k)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / k as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let a = golden * i as f64;
            [r * a.cos(), r * a.sin(), z]
        })
        .collect()
}

/// The hull's field on `grid`'s points (module docs, step 1) for the part's
/// vertices `points` in the grid's normalized frame, unclamped.
fn hull_field(grid: &Tsdf, points: &[[f64; 3]]) -> Vec<f64> {
    let dirs = directions(DIRECTIONS);
    let support: Vec<f64> = dirs
        .iter()
        .map(|d| points.iter().map(|p| dot(d, p)).fold(f64::NEG_INFINITY, f64::max))
        .collect();
    grid_map(grid, |x| {
        dirs.iter()
            .zip(&support)
            .map(|(d, h)| dot(d, &x) - h)
            .fold(f64::NEG_INFINITY, f64::max)
    })
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `f` at every point of `grid`, in the grid's order (x slabs in parallel).
fn grid_map(grid: &Tsdf, f: impl Fn([f64; 3]) -> f64 + Sync) -> Vec<f64> {
    let n = grid.n();
    let mut values = vec![0f64; n * n * n];
    values.par_chunks_mut(n * n).enumerate().for_each(|(ix, slab)| {
        for iy in 0..n {
            for iz in 0..n {
                slab[iy * n + iz] = f(grid.point(ix, iy, iz));
            }
        }
    });
    values
}

/// A grid like `grid` holding `values` clamped to its truncation.
fn truncated(grid: &Tsdf, values: &[f64]) -> Result<Tsdf> {
    let mu = grid.truncation();
    let v = values.iter().map(|&s| s.clamp(-mu, mu) as f32).collect();
    Tsdf::new(grid.n(), grid.lo(), grid.hi(), mu, grid.normalization(), v)
}

/// Sums `f(point, inside)` over every `stride`-th point per axis of `grid`
/// in the box (lo, hi), `inside` when the grid's value there is negative;
/// x slabs in parallel.
fn sum_in_box(
    grid: &Tsdf,
    (lo, hi): ([f64; 3], [f64; 3]),
    stride: usize,
    f: impl Fn([f64; 3], bool) -> [u64; 2] + Sync,
) -> [u64; 2] {
    let [(x0, x1), (y0, y1), (z0, z1)] = grid.index_box(lo, hi);
    let on = |i: usize| i.is_multiple_of(stride);
    (x0..=x1)
        .into_par_iter()
        .filter(|&i| on(i))
        .map(|ix| {
            let mut acc = [0u64; 2];
            for iy in (y0..=y1).filter(|&i| on(i)) {
                for iz in (z0..=z1).filter(|&i| on(i)) {
                    let c = f(grid.point(ix, iy, iz), grid.get(ix, iy, iz) < 0.0);
                    acc[0] += c[0];
                    acc[1] += c[1];
                }
            }
            acc
        })
        .reduce(|| [0, 0], |a, b| [a[0] + b[0], a[1] + b[1]])
}

/// Each primitive with its pose (a pose's rotation costs three `sin_cos`;
/// the inside tests below run it once per primitive, not per point).
fn posed(prims: &[Primitive]) -> Vec<(Primitive, Pose)> {
    prims.iter().map(|p| (*p, p.pose())).collect()
}

/// The smallest box holding every primitive of `prims`.
fn boxes(prims: &[Primitive]) -> ([f64; 3], [f64; 3]) {
    prims
        .iter()
        .map(Primitive::world_aabb)
        .fold(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]), |(lo, hi), (a, b)| {
            ([0, 1, 2].map(|k| lo[k].min(a[k])), [0, 1, 2].map(|k| hi[k].max(b[k])))
        })
}

/// The part's grid and its count of inside points, for voxel IoUs.
struct Inside<'a> {
    grid: &'a Tsdf,
    /// Every `stride`-th point per axis is counted.
    stride: usize,
    count: u64,
}

impl<'a> Inside<'a> {
    fn new(grid: &'a Tsdf, stride: usize) -> Inside<'a> {
        let all = ([grid.lo(); 3], [grid.hi(); 3]);
        let [count, _] = sum_in_box(grid, all, stride, |_, inside| [u64::from(inside), 0]);
        Inside { grid, stride, count }
    }

    /// Voxel IoU against the inside points of the solid of `prims`, the
    /// first `positives` of them positive and the rest negative, on every
    /// grid point (the solid lies in its positives' box, so only that box
    /// is visited).
    fn iou(&self, prims: &[Primitive], positives: usize) -> f64 {
        let (pos, neg) = prims.split_at(positives.min(prims.len()));
        let (pp, pn) = (posed(pos), posed(neg));
        let [inter, solid] = sum_in_box(self.grid, boxes(pos), self.stride, |x, inside| {
            let s = pp.iter().any(|(p, o)| p.gauge_local(o.to_local(x)) < 1.0)
                && pn.iter().all(|(q, o)| q.gauge_local(o.to_local(x)) > 1.0);
            [u64::from(s && inside), u64::from(s)]
        });
        let union = self.count + solid - inter;
        if union == 0 {
            1.0
        } else {
            inter as f64 / union as f64
        }
    }

    /// How well `p` covers the inside as the one positive of a difference:
    /// the inside points it holds less `weight` (below 1) times the outside
    /// points it holds. Moving a face out past the part's surface then
    /// costs and moving it in loses more, so the best is the tightest
    /// cover; a cavity inside `p` costs the same whatever the size of `p`
    /// and does not pull it in.
    fn cover(&self, p: &Primitive, weight: f64) -> f64 {
        let pose = p.pose();
        let [inside, outside] = sum_in_box(self.grid, p.world_aabb(), self.stride, |x, inside| {
            let c = u64::from(p.gauge_local(pose.to_local(x)) < 1.0);
            if inside {
                [c, 0]
            } else {
                [0, c]
            }
        });
        inside as f64 - weight * outside as f64
    }
}

/// The weight of an outside point in [`Inside::cover`] for a part as solid
/// as its hull, scaled by the part's solidity (module docs, step 2).
const OUTSIDE_WEIGHT: f64 = 0.5;

/// The primitives the import makes of `field` alone (fit, match, the
/// prunes and the union refit: [`import_grid`] without this stage), in the
/// input's coordinates; none when the fit finds nothing.
fn import_field(field: Tsdf, opts: &ImportOptions) -> Result<Vec<Primitive>> {
    let mut inner = opts.clone();
    inner.subtract = None;
    inner.max_primitives = None;
    // The carved field has no evidence where a negative carves nothing
    // (`searched`); the stray rule would read that as empty space and cut
    // a bore's negative back to the positive's faces.
    inner.strays = None;
    match import_grid(field, &inner, &|_, _, _| {}) {
        Ok(import) => Ok(import.model.primitives().to_vec()),
        Err(e) if matches!(e.kind(), ErrorKind::Parameter { .. }) => Ok(Vec::new()),
        Err(e) => Err(e),
    }
}

/// One primitive of the nine types for a convex body (module docs, step 2):
/// starts at the principal-axes box of `points` (grid frame) as a cuboid, a
/// cylinder along each axis and an ellipsoid, each refitted to the hull's
/// `field` by the matching stage's exact-gauge fit; the best cover of the
/// part's inside at the outside points' `weight` (the first on a tie), its
/// faces then moved to the best cover ([`tighten`]).
fn one_primitive(
    field: &Tsdf,
    inside: &Inside,
    weight: f64,
    points: &[[f64; 3]],
    opts: &ImportOptions,
) -> Result<Option<Primitive>> {
    let inv = 1.0 / points.len() as f64;
    let mean = [0, 1, 2].map(|k| points.iter().map(|p| p[k]).sum::<f64>() * inv);
    let mut cov = [[0.0; 3]; 3];
    for p in points {
        let d = [0, 1, 2].map(|k| p[k] - mean[k]);
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c += d[i] * d[j] * inv;
            }
        }
    }
    let (axes, _) = symmetric_eigen(cov);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        for j in 0..3 {
            let x = (0..3).map(|k| (p[k] - mean[k]) * axes[k][j]).sum::<f64>();
            lo[j] = lo[j].min(x);
            hi[j] = hi[j].max(x);
        }
    }
    let floor = field.spacing();
    let half = [0, 1, 2].map(|j| (0.5 * (hi[j] - lo[j])).max(floor));
    let centre = [0, 1, 2].map(|k| mean[k] + (0..3).map(|j| axes[k][j] * 0.5 * (hi[j] + lo[j])).sum::<f64>());
    let mut sources = Vec::new();
    // Principal axis `z` as local z (a cyclic permutation keeps det = +1).
    for (z, eps) in [
        (2, [0.1, 0.1]),
        (0, [0.1, 1.0]),
        (1, [0.1, 1.0]),
        (2, [0.1, 1.0]),
        (2, [1.0, 1.0]),
    ] {
        let order = [(z + 1) % 3, (z + 2) % 3, z];
        let r: [[f64; 3]; 3] = [0, 1, 2].map(|k| order.map(|j| axes[k][j]));
        sources.push(Primitive::new(
            PrimType::Superquadric,
            order.map(|j| half[j] as f32),
            eps,
            centre.map(|v| v as f32),
            euler_from_matrix(&r).map(|v| v as f32),
        )?);
    }
    let fitted: Vec<Primitive> = sources
        .par_iter()
        .map(|s| Ok(match_primitives(std::slice::from_ref(s), field, &opts.matching)?[0].primitive))
        .collect::<Result<_>>()?;
    let mut best: Option<(f64, Primitive)> = None;
    for p in fitted {
        let s = inside.cover(&p, weight);
        if best.is_none_or(|(b, _)| s > b) {
            best = Some((s, p));
        }
    }
    let Some((_, p)) = best else {
        return Ok(None);
    };
    let mut one = vec![p];
    tighten(&mut one, field.spacing(), |v| inside.cover(&v[0], weight))?;
    Ok(Some(one[0]))
}

/// Coordinate search on the faces of every primitive of `prims`: each face
/// (local axis, side) moved out or in by a quarter and a half voxel (`h`),
/// keeping each move that raises `score`, for at most [`TIGHTEN_SWEEPS`]
/// sweeps. The matching stage's refit to a convex hull's field came back
/// 0.8 voxel wide of a tube's outside, which cost the tube's wall (5
/// voxels thick) 0.1 of IoU; a face moved alone (not a semi-axis about the
/// centre) deepens a pocket without lifting its floor.
fn tighten(prims: &mut [Primitive], h: f64, score: impl Fn(&[Primitive]) -> f64) -> Result<()> {
    let mut best = score(prims);
    for _ in 0..TIGHTEN_SWEEPS {
        let mut moved = false;
        for i in 0..prims.len() {
            for m in 0..MOVES {
                let mut pick: Option<(f64, Primitive)> = None;
                let q = prims[i];
                for step in [-1.0, -0.5, 0.5, 1.0] {
                    let Some(c) = apply_move(&q, m, step, h)? else {
                        continue;
                    };
                    prims[i] = c;
                    let s = score(prims);
                    if s > best && pick.as_ref().is_none_or(|(b, _)| s > *b) {
                        pick = Some((s, c));
                    }
                }
                prims[i] = q;
                if let Some((s, c)) = pick {
                    best = s;
                    prims[i] = c;
                    moved = true;
                }
            }
        }
        if !moved {
            break;
        }
    }
    Ok(())
}

/// The moves of [`tighten`]: six faces, two exponents, three turns.
const MOVES: usize = 11;

/// Move `m` of [`tighten`] at `step` (±½, ±1): a face (local axis, side)
/// moved by `step`·h/2, an exponent changed by `step`·0.04 (a free one, in
/// its type's interval), a turn by `step`·0.6° about a local axis; `None`
/// where the move leaves the primitive's valid range or does nothing.
fn apply_move(q: &Primitive, m: usize, step: f64, h: f64) -> Result<Option<Primitive>> {
    match m {
        0..6 => move_face(q, m / 2, if m.is_multiple_of(2) { 1.0 } else { -1.0 }, 0.5 * step * h),
        6 | 7 => {
            let mut eps = q.eps();
            let e = f64::from(eps[m - 6]) + 0.04 * step;
            eps[m - 6] = e as f32;
            // An exact class (Rect, Prism) has nothing to move; out of the
            // type's interval is no move either.
            let exact = q
                .kind()
                .classes()
                .is_some_and(|c| [c.0, c.1][m - 6] == ExponentClass::Low);
            if exact {
                return Ok(None);
            }
            Ok(Primitive::new(q.kind(), q.size(), eps, q.translation(), q.rotation()).ok())
        }
        _ => {
            let axis = m - 8;
            let a = (0.6 * step).to_radians();
            let (s, c) = a.sin_cos();
            let mut turn = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            turn[u][u] = c;
            turn[u][v] = -s;
            turn[v][u] = s;
            turn[v][v] = c;
            let r = rotation_matrix(q.rotation());
            let rt: [[f64; 3]; 3] = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| r[i][k] * turn[k][j]).sum()));
            let e = euler_from_matrix(&rt).map(|v| v as f32);
            Primitive::new(q.kind(), q.size(), q.eps(), q.translation(), e).map(Some)
        }
    }
}

/// Sweeps of [`tighten`].
const TIGHTEN_SWEEPS: usize = 2;

/// `q` with its face on local axis `axis`, side `side` (±1), moved out by
/// `d` (in when negative); `None` when the semi-axis would not stay
/// positive.
fn move_face(q: &Primitive, axis: usize, side: f64, d: f64) -> Result<Option<Primitive>> {
    let mut size = q.size();
    let a = f64::from(size[axis]) + 0.5 * d;
    if a <= 0.0 {
        return Ok(None);
    }
    size[axis] = a as f32;
    let r = rotation_matrix(q.rotation());
    let t = q.translation();
    let t = [0, 1, 2].map(|k| (f64::from(t[k]) + side * 0.5 * d * r[k][axis]) as f32);
    Primitive::new(q.kind(), size, q.eps(), t, q.rotation()).map(Some)
}

/// Grows each negative (grid frame) out of its own faces, a voxel at a time
/// and at most [`GROW_STEPS`] voxels per face, while a step takes from the
/// positives at most [`GROW_SHARE`] of what it carves (module docs, step
/// 4): through an open end the step carves empty space, into a floor or a
/// wall it carves the part. A step that carves nothing (past the
/// positives) is free.
fn grow_negatives(positives: &[Primitive], negatives: &mut [Primitive], grid: &Tsdf) -> Result<()> {
    let step = grid.spacing();
    let pp = posed(positives);
    for q in negatives.iter_mut() {
        for axis in 0..3 {
            for side in [1.0, -1.0] {
                for _ in 0..GROW_STEPS {
                    let Some(grown) = move_face(q, axis, side, step)? else {
                        break;
                    };
                    let (g, o) = (grown.pose(), q.pose());
                    let [part, carved] = sum_in_box(grid, grown.world_aabb(), 1, |x, inside| {
                        let c = grown.gauge_local(g.to_local(x)) < 1.0
                            && q.gauge_local(o.to_local(x)) >= 1.0
                            && pp.iter().any(|(p, po)| p.gauge_local(po.to_local(x)) < 1.0);
                        [u64::from(c && inside), u64::from(c)]
                    });
                    if part as f64 > GROW_SHARE * carved as f64 {
                        break;
                    }
                    *q = grown;
                }
            }
        }
    }
    Ok(())
}

/// At most this many voxels a negative grows out of each face.
const GROW_STEPS: usize = 3;

/// The share of a growth step's carved points that may be the part's.
const GROW_SHARE: f64 = 0.1;

/// Drops negatives, smallest first, whose removal lowers the difference's
/// voxel IoU by at most `gain` (`prims`: the positives, then the
/// negatives).
fn prune_negatives(prims: &mut Vec<Primitive>, positives: usize, inside: &Inside, gain: f64) {
    let mut order: Vec<usize> = (positives..prims.len()).collect();
    order.sort_by(|&a, &b| prims[a].volume().total_cmp(&prims[b].volume()).then(a.cmp(&b)));
    let mut keep = vec![true; prims.len()];
    let mut current = inside.iou(prims, positives);
    for i in order {
        keep[i] = false;
        let rest: Vec<Primitive> = (0..prims.len()).filter(|&j| keep[j]).map(|j| prims[j]).collect();
        let without = inside.iou(&rest, positives);
        if without >= current - gain {
            current = without;
        } else {
            keep[i] = true;
        }
    }
    let mut j = 0;
    prims.retain(|_| {
        j += 1;
        keep[j - 1]
    });
}

/// The difference tried for a part (input coordinates): (positives,
/// negatives, record).
type Tried = (Vec<Primitive>, Vec<Primitive>, SubtractRecord);

/// The difference searched for the part whose grid is `grid` and whose
/// vertices (grid frame) are `points` (module docs, steps 1–4): the
/// positive first, then the negatives; `None` when the part is convex
/// enough or no positive was found.
fn searched(
    grid: &Tsdf,
    points: &[[f64; 3]],
    sub: &SubtractOptions,
    opts: &ImportOptions,
) -> Result<Option<Vec<Primitive>>> {
    let norm = grid.normalization();
    let hull = truncated(grid, &hull_field(grid, points))?;
    // The searches count every second point per axis (an eighth of the
    // time); the decision counts every point.
    let inside = Inside::new(grid, 2);
    let [count, _] = sum_in_box(grid, ([grid.lo(); 3], [grid.hi(); 3]), 1, |_, i| [u64::from(i), 0]);
    let hull_inside = hull.values().iter().filter(|&&v| v < 0.0).count();
    if hull_inside == 0 || count as f64 > sub.max_solidity * hull_inside as f64 {
        return Ok(None);
    }
    // The cavity is the negatives' to carve: an outside point costs the
    // positive in proportion to the part's solidity, so that covering the
    // whole hull always pays. At the full weight a cube less a ball (its
    // frame of edges and corners, 8 % of the cube) got as its positive a
    // ball inside the cube that covered none of the frame.
    let weight = OUTSIDE_WEIGHT * count as f64 / hull_inside as f64;
    let Some(positive) = one_primitive(&hull, &inside, weight, points, opts)? else {
        return Ok(None);
    };
    // The carved region: inside the positive shrunk by a voxel, outside
    // the part. Where the positive's surface runs along the part's (every
    // convex face) the region is then empty instead of a sliver a fraction
    // of a voxel thick all over that face, which the fit would tile; the
    // negatives grow back out of the positive afterwards (step 4).
    let shrink = grid.spacing();
    let carved_values: Vec<f64> = grid_map(grid, |x| positive.radial_distance_world(x) + shrink)
        .iter()
        .zip(grid.values())
        .map(|(&h, &g)| {
            let g = f64::from(g);
            if h > 0.0 && g > 0.0 {
                // Outside the (shrunk) positive and outside the part a
                // negative carves nothing: no evidence either way (the
                // fit's mask), so a bore runs out through its open end and
                // a ball past the cube's face, instead of stopping at the
                // positive's surface.
                f64::NAN
            } else {
                h.max(-g)
            }
        })
        .collect();
    let carved = truncated(grid, &carved_values)?;
    let mut prims = vec![positive];
    for q in import_field(carved, opts)? {
        prims.push(map_primitive(&q, &norm, true)?);
    }
    prune_negatives(&mut prims, 1, &inside, sub.negative_gain);
    if prims.len() > 1 {
        let (pos, neg) = prims.split_at_mut(1);
        grow_negatives(pos, neg, grid)?;
        tighten(&mut prims, grid.spacing(), |v| inside.iou(v, 1))?;
        prune_negatives(&mut prims, 1, &inside, sub.negative_gain);
    }
    Ok(Some(prims))
}

/// `prims` (one positive, then negatives) after the least-squares refit
/// against `grid` (module docs, step 5), with its voxel IoU before and
/// after.
fn refitted(
    mut prims: Vec<Primitive>,
    grid: &Tsdf,
    fine: &Inside,
    sub: &SubtractOptions,
    opts: &ImportOptions,
) -> Result<(Vec<Primitive>, f64, f64)> {
    let search_iou = fine.iou(&prims, 1);
    let mut difference_iou = search_iou;
    if prims.len() > 1 && sub.refit_sweeps > 0 {
        // The refit minimizes the misfit to the TSDF, not the voxel IoU the
        // decision reads; where it lowers that IoU, the searched difference
        // stays.
        let refit = refine_solid(&prims, 1, grid, &opts.matching, sub.refit_sweeps)?;
        let iou = fine.iou(&refit, 1);
        if iou >= search_iou {
            prims = refit;
            difference_iou = iou;
        }
    }
    Ok((prims, search_iou, difference_iou))
}

/// A plane `n·x = off` (grid frame, `n` unit) that the part lies below
/// (every vertex within `tol` of that side) and that holds a flat face of
/// at least [`CUT_SHARE`] of the part's area: the cut of a bowl's rim, the
/// open top of a box. The faces are grouped by their plane (normal and
/// offset rounded); of the [`CUT_CANDIDATES`] largest groups, the largest
/// that supports the part.
fn support_plane(mesh: &crate::model::TriMesh, points: &[[f64; 3]], tol: f64) -> Option<([f64; 3], f64)> {
    let mut groups: std::collections::BTreeMap<[i64; 4], (f64, [f64; 3], f64)> = Default::default();
    let mut total = 0.0;
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|i| points[i as usize]);
        let (u, v) = ([0, 1, 2].map(|k| b[k] - a[k]), [0, 1, 2].map(|k| c[k] - a[k]));
        let area_normal = cross(&u, &v);
        let len = dot(&area_normal, &area_normal).sqrt();
        if !len.is_finite() || len <= 0.0 {
            continue;
        }
        let n = area_normal.map(|x| x / len);
        let off = dot(&n, &a);
        total += 0.5 * len;
        let key = [n[0], n[1], n[2]].map(|x| (x * 50.0).round() as i64);
        let key = [key[0], key[1], key[2], (off / tol).round() as i64];
        let g = groups.entry(key).or_insert((0.0, [0.0; 3], 0.0));
        g.0 += 0.5 * len;
        g.1 = [0, 1, 2].map(|k| g.1[k] + 0.5 * len * n[k]);
        g.2 += 0.5 * len * off;
    }
    let mut by_area: Vec<(f64, [f64; 3], f64)> = groups.into_values().collect();
    // Largest first; equal areas by normal, so the order is the same on
    // every run.
    by_area.sort_by(|a, b| {
        b.0.total_cmp(&a.0)
            .then(a.1.partial_cmp(&b.1).unwrap_or(std::cmp::Ordering::Equal))
    });
    by_area
        .into_iter()
        .take(CUT_CANDIDATES)
        .filter(|g| g.0 >= CUT_SHARE * total)
        .find_map(|(area, sum, off)| {
            let len = dot(&sum, &sum).sqrt();
            if !len.is_finite() || len <= 0.0 {
                return None;
            }
            let n = sum.map(|x| x / len);
            let off = off / area;
            points.iter().all(|p| dot(&n, p) <= off + tol).then_some((n, off))
        })
}

/// The least share of the part's area a cut plane's face holds.
const CUT_SHARE: f64 = 0.02;

/// Face groups tried as cut planes, largest first.
const CUT_CANDIDATES: usize = 8;

/// The reflection of `x` in the plane `n·x = off`.
fn reflect(x: &[f64; 3], (n, off): ([f64; 3], f64)) -> [f64; 3] {
    let d = 2.0 * (dot(&n, x) - off);
    [0, 1, 2].map(|k| x[k] - d * n[k])
}

/// The grid's value at `x` by trilinear interpolation; the truncation
/// (outside) off the grid.
fn sample(grid: &Tsdf, x: [f64; 3]) -> f64 {
    let n = grid.n();
    let h = grid.spacing();
    let f = x.map(|v| (v - grid.lo()) / h);
    if f.iter().any(|v| !(*v >= 0.0 && *v <= (n - 1) as f64)) {
        return grid.truncation();
    }
    let i = f.map(|v| (v.floor() as usize).min(n - 2));
    let w = [0, 1, 2].map(|k| f[k] - i[k] as f64);
    let mut out = 0.0;
    for corner in 0..8 {
        let b = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let weight: f64 = (0..3).map(|k| if b[k] == 1 { w[k] } else { 1.0 - w[k] }).product();
        if weight > 0.0 {
            out += weight * f64::from(grid.get(i[0] + b[0], i[1] + b[1], i[2] + b[2]));
        }
    }
    out
}

/// The part and its mirror image in the cut plane, as a grid like `grid`
/// (beyond the plane, the TSDF at the reflected point) and vertices.
fn mirrored(grid: &Tsdf, points: &[[f64; 3]], cut: ([f64; 3], f64)) -> Result<(Tsdf, Vec<[f64; 3]>)> {
    let values = grid_map(grid, |x| {
        if dot(&cut.0, &x) > cut.1 {
            sample(grid, reflect(&x, cut))
        } else {
            sample(grid, x)
        }
    });
    let mut both = points.to_vec();
    both.extend(points.iter().map(|p| reflect(p, cut)));
    Ok((truncated(grid, &values)?, both))
}

/// A cuboid negative that holds everything of `positive` beyond the cut
/// plane, its bottom face on the plane.
fn cut_box(positive: &Primitive, (n, off): ([f64; 3], f64)) -> Result<Primitive> {
    let t = positive.translation().map(f64::from);
    let s = positive.size().map(f64::from);
    let r = dot(&s, &s).sqrt();
    let above = dot(&n, &t) - off;
    let height = (above + r).max(r * 1e-3);
    let c = [0, 1, 2].map(|k| t[k] - above * n[k] + 0.5 * height * n[k]);
    // Local z along n; x, y any orthonormal pair with x × y = n.
    let k = (0..3).min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs())).unwrap_or(0);
    let mut e = [0.0; 3];
    e[k] = 1.0;
    let u = cross(&e, &n);
    let ul = dot(&u, &u).sqrt();
    let u = u.map(|x| x / ul);
    let v = cross(&n, &u);
    let rot: [[f64; 3]; 3] = [0, 1, 2].map(|i| [u[i], v[i], n[i]]);
    Primitive::new(
        PrimType::Cuboid,
        [r as f32, r as f32, (0.5 * height) as f32],
        [0.1, 0.1],
        c.map(|x| x as f32),
        euler_from_matrix(&rot).map(|x| x as f32),
    )
}

/// True when the difference `a` (primitives, search IoU, voxel IoU) is to
/// be preferred to `b`, both kept: fewer primitives at a voxel IoU no more
/// than `tolerance` below, or as few at a higher one.
fn preferred(a: &(Vec<Primitive>, f64, f64), b: &(Vec<Primitive>, f64, f64), tolerance: f64) -> bool {
    (a.0.len() < b.0.len() && a.2 >= b.2 - tolerance) || (a.0.len() == b.0.len() && a.2 > b.2)
}

fn try_part(
    state: &State,
    part: usize,
    union: &[Primitive],
    sub: &SubtractOptions,
    opts: &ImportOptions,
) -> Result<Option<Tried>> {
    let p = &state.parts[part];
    let grid = p.grid()?;
    let norm = grid.normalization();
    let points: Vec<[f64; 3]> = p
        .mesh
        .positions()
        .iter()
        .map(|v| norm.forward(v.map(f64::from)))
        .collect();
    if points.len() < 4 {
        return Ok(None);
    }
    let Some(plain) = searched(grid, &points, sub, opts)? else {
        return Ok(None);
    };
    let fine = Inside::new(grid, 1);
    let union_iou = fine.iou(union, union.len());
    let keeps = |(prims, _, iou): &(Vec<Primitive>, f64, f64)| {
        prims.len() > 1 && prims.len() < union.len() && *iou >= union_iou - sub.tolerance
    };
    let mut best = refitted(plain, grid, &fine, sub, opts)?;
    let mut cut = false;
    // A kept difference of the positive and one negative is as small as a
    // difference gets; with more negatives the cut may still be smaller.
    if sub.cut && (!keeps(&best) || best.0.len() > 2) {
        // Step 6 of the module docs.
        if let Some(plane) = support_plane(&p.mesh, &points, 0.5 * grid.spacing()) {
            let (mgrid, mpoints) = mirrored(grid, &points, plane)?;
            if let Some(mut m) = searched(&mgrid, &mpoints, sub, opts)? {
                m.push(cut_box(&m[0], plane)?);
                let tried = refitted(m, grid, &fine, sub, opts)?;
                let better = if keeps(&best) {
                    keeps(&tried) && preferred(&tried, &best, sub.tolerance)
                } else {
                    keeps(&tried) || tried.2 > best.2
                };
                if better {
                    best = tried;
                    cut = true;
                }
            }
        }
    }
    let kept = keeps(&best);
    let (prims, search_iou, difference_iou) = best;
    let record = SubtractRecord {
        part,
        union_primitives: union.len(),
        union_iou,
        positives: 1,
        negatives: prims.len() - 1,
        search_iou,
        difference_iou,
        cut,
        kept,
    };
    let back = |v: &[Primitive]| {
        v.iter()
            .map(|q| map_primitive(q, &norm, false))
            .collect::<Result<Vec<_>>>()
    };
    Ok(Some((back(&prims[..1])?, back(&prims[1..])?, record)))
}

/// The stage (module docs).
pub fn run(state: &mut State, opts: &ImportOptions) -> Result<()> {
    let Some(sub) = opts.subtract else {
        return Ok(());
    };
    let ranges = state.part_ranges();
    let st = &*state;
    let tried: Vec<Option<Tried>> = ranges
        .par_iter()
        .enumerate()
        .map(|(part, r)| {
            let p = &st.parts[part];
            if r.len() < sub.min_primitives || p.fallback || p.shell.is_some() {
                return Ok(None);
            }
            let union = st.to_grid(part, r.clone())?;
            try_part(st, part, &union, &sub, opts)
        })
        .collect::<Result<_>>()?;
    let mut out = Vec::with_capacity(state.primitives.len());
    for (part, (r, t)) in ranges.iter().zip(tried).enumerate() {
        match t {
            Some((pos, neg, record)) => {
                state.subtract.push(record);
                if !record.kept {
                    out.extend(state.primitives[r.clone()].iter().cloned());
                    continue;
                }
                for (p, negative) in pos.iter().map(|p| (p, false)).chain(neg.iter().map(|p| (p, true))) {
                    out.push(Placed {
                        primitive: *p,
                        part,
                        source_cost: 0.0,
                        candidates: Vec::new(),
                        negative,
                    });
                }
            }
            None => out.extend(state.primitives[r.clone()].iter().cloned()),
        }
    }
    state.primitives = out;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cut box holds everything of the positive beyond the plane and
    /// nothing below it; reflecting twice is the identity; the grid's
    /// sample at a grid point is its value there.
    #[test]
    fn the_cut_box_holds_the_positive_beyond_the_plane() {
        let ball = Primitive::new(
            PrimType::Superellipsoid,
            [0.5, 0.4, 0.3],
            [1.0, 1.0],
            [0.1, 0.0, -0.1],
            [0.3, 0.2, 0.1],
        )
        .unwrap();
        let l = 14f64.sqrt();
        let plane = ([1.0 / l, 2.0 / l, 3.0 / l], 0.05);
        let cut = cut_box(&ball, plane).unwrap();
        let (bp, cp) = (ball.pose(), cut.pose());
        let mut seed = 3u64;
        let mut next = || crate::testing::lcg(&mut seed);
        for _ in 0..20_000 {
            let x = [0, 1, 2].map(|_| 1.4 * next() - 0.7);
            let side = dot(&plane.0, &x) - plane.1;
            let in_cut = cut.gauge_local(cp.to_local(x)) < 1.0;
            if ball.gauge_local(bp.to_local(x)) < 1.0 && side > 1e-4 {
                assert!(in_cut, "{x:?}");
            }
            if side < -1e-4 {
                assert!(!in_cut, "{x:?}");
            }
            let back = reflect(&reflect(&x, plane), plane);
            assert!((0..3).all(|k| (back[k] - x[k]).abs() < 1e-12));
        }
        let grid = crate::testing::grid_from(21, 1.2, |p| dot(&p, &p).sqrt() - 0.5);
        for (ix, iy, iz) in [(0, 0, 0), (3, 7, 11), (20, 20, 20), (10, 0, 19)] {
            let v = sample(&grid, grid.point(ix, iy, iz));
            assert!((v - f64::from(grid.get(ix, iy, iz))).abs() < 1e-6, "{ix} {iy} {iz}");
        }
        assert_eq!(sample(&grid, [2.0, 0.0, 0.0]), grid.truncation());
    }

    #[test]
    fn directions_are_unit_and_cover_both_hemispheres() {
        let d = directions(DIRECTIONS);
        assert_eq!(d.len(), DIRECTIONS);
        for v in &d {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            assert!((n - 1.0).abs() < 1e-12);
        }
        // Every axis direction has a lattice direction within 15°.
        for axis in [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]] {
            let best = d
                .iter()
                .map(|v| v[0] * axis[0] + v[1] * axis[1] + v[2] * axis[2])
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(best > 15f64.to_radians().cos(), "{axis:?}: {best}");
        }
    }
}
