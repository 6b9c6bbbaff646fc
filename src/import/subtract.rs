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
//! 2. **Positives**: six typed starts at the principal-axes box of the
//!    part's vertices (the sixth an ellipsoid through the farthest vertex),
//!    each refitted to the hull's field by the matching
//!    stage's exact-gauge fit; the best cover of the part's inside is kept,
//!    its faces drawn in by large steps while the cover rises
//!    ([`draw_in`]) and then moved to the best cover ([`one_primitive`]).
//!    The cover counts the inside points a primitive holds less the
//!    outside points it holds weighted by [`OUTSIDE_WEIGHT`] times the
//!    part's solidity (its inside points over its hull's): the cavity is
//!    the negatives' to carve, so the hull's primitive always covers best,
//!    also for a part that is a thin frame of its hull. What the positives
//!    leave of the part's inside, more than a voxel away from them, is
//!    then looked at ([`remainder`]): while its largest connected piece
//!    holds [`SubtractOptions::positive_share`] of the part's inside,
//!    another positive is fitted the same way to that piece's hull, the
//!    points inside the positives so far counting neither way (a mug's
//!    handle beside its body), up to [`SubtractOptions::max_positives`]
//!    ([`positives_of`]). An extra positive that does not pay is pruned
//!    with the negatives (step 4).
//! 3. **Negatives**: the whole import of the carved region's field,
//!    inside the positives shrunk by a voxel and outside the part,
//!    `max(min_i d⁺_i + h, −TSDF)`, without its stray rule. Where a point is
//!    outside both the positives and the part, a negative would carve
//!    nothing: the field holds no evidence there (NaN, the fit's mask), so a
//!    negative may reach through an open end or past a face (a bore runs
//!    out of the tube, a ball pokes out of the cube it is taken from)
//!    instead of stopping at the positive's surface.
//! 4. **Grow, search, prune.** Negatives grow out of their faces through
//!    open ends ([`grow_negatives`]); a coordinate search on every
//!    primitive's faces, free exponents and small turns raises the voxel
//!    IoU ([`tighten`]); negatives and extra positives that do not pay are
//!    dropped ([`prune_primitives`]); a difference that after the first prune has
//!    more than [`SEARCH_SLACK`] primitives over what could be kept is
//!    neither searched nor refitted. Their IoUs are kept as integer counts per
//!    grid point ([`Tally`]), so a move of one primitive rescans only the
//!    box around its old and new boxes; the growth takes the positives'
//!    inside tests once ([`Growth`]). Both give the plain count's integers.
//!    The inside tests take a chunk of a grid row at a time ([`Screen`]):
//!    the vector kernel's gauge decides the points away from the surface,
//!    `gauge_local` the rest, so the decisions are `gauge_local`'s.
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
//!    plane ([`mirrored`]), with one positive, and a box beyond the plane
//!    is added as a last negative ([`cut_box`]) before the refit against
//!    the part's own grid.
//!    The nine types are symmetric about their local planes, so a bowl's
//!    hull (a hemisphere, no one primitive) becomes a sphere cut by a box,
//!    and its cavity, mirrored, a whole sphere.
//! 7. **Decision.** The difference replaces the part's union only when it has
//!    fewer primitives and its voxel IoU against the part's inside voxels is
//!    no lower than the union's less [`SubtractOptions::tolerance`]. Both
//!    IoUs are taken on every grid point with the exact inside tests. Of
//!    two differences that both qualify (step 6), the one with fewer
//!    primitives at a voxel IoU within the tolerance, or as few at a higher
//!    one, is taken. A difference kept has its negatives' faces drawn in as
//!    far as its voxel IoU stays ([`retract`]), then a voxel back out, since
//!    the IoU cannot see between grid points: outside its part a negative
//!    carves nothing of it, and its reach there only carves other parts
//!    (step 8). A face is not drawn in where that would uncover the
//!    positive off the grid ([`exposes`]). Last, every face is moved by
//!    quarter and half voxels while the difference's misfit to the TSDF
//!    falls ([`polish`]): the voxel IoU cannot place a face between grid
//!    points, the TSDF can; kept when the voxel IoU still qualifies.
//! 8. **Other parts.** The file's solid is one difference, every positive
//!    less every negative (spec §7.5), so a negative that reaches out of
//!    its part (step 3 leaves it free there) carves any other part in its
//!    way: OpenSCAD's cube ∩ ball, cornered by eight cuboids, took the
//!    faces off the two parts beside it. The parts' differences are taken
//!    in order of the primitives they save (ties by index); one is kept
//!    only if none of its negatives holds a point deeper than a voxel of
//!    its part inside a primitive another part keeps, and no negative kept
//!    so far holds such a point of its positive ([`carves`]).
//!
//! The stage runs after the prunes, which reason about a union: it keeps or
//! replaces each part's final union whole. `--no-subtract` leaves it out.

use rayon::prelude::*;

use super::fit::moved;
use super::matching::{match_primitives, refine_solid, State as Fitted, Union};
use super::options::ImportOptions;
use super::pipeline::import_grid;
use super::state::{map_primitive, move_face, Placed, State};
use crate::error::{ErrorKind, Result};
use crate::fit::prune::SCREEN_MARGIN;
use crate::fit::symmetric_eigen;
use crate::model::kernel::LANES;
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
    /// The most positives a difference may have (module docs, step 2): a
    /// mug's body and its handle are two. Default: 3.
    pub max_positives: usize,
    /// Another positive is fitted to the part's inside that the positives
    /// so far leave out when its largest connected piece holds at least
    /// this share of the part's inside points (module docs, step 2).
    /// Default: 0.03.
    pub positive_share: f64,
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
        max_positives: 3,
        positive_share: 0.03,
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
    /// Voxel IoU of the difference (after the refit and, when kept, the
    /// negatives drawn in).
    pub difference_iou: f64,
    /// True when the difference is that of the part mirrored in a flat
    /// face's plane, less a box beyond that plane (the last negative).
    pub cut: bool,
    /// True when the difference replaced the union.
    pub kept: bool,
    /// The part whose material the difference would have carved, or whose
    /// negatives would have carved the difference's positives, when that
    /// kept the union (step 8 of the module docs); `None` otherwise.
    pub carves_part: Option<usize>,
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

/// Sums `f(point, value)` over every `stride`-th point per axis of `grid`
/// in the box (lo, hi), `value` the grid's there (inside when negative);
/// x slabs in parallel ([`in_box`] with no value per point).
fn sum_in_box(
    grid: &Tsdf,
    bounds: ([f64; 3], [f64; 3]),
    stride: usize,
    f: impl Fn([f64; 3], f32) -> [u64; 2] + Sync,
) -> [u64; 2] {
    sum_chunks_in_box(grid, bounds, stride, |chunk| {
        let mut d = [0u64; 2];
        for (j, x) in chunk.points.iter().enumerate() {
            let [ix, iy, iz] = chunk.at(j);
            let e = f(*x, grid.get(ix, iy, iz));
            d[0] += e[0];
            d[1] += e[1];
        }
        d
    })
}

/// [`sum_in_box`] a chunk of a row at a time ([`in_box_chunks`] with no
/// value per point).
fn sum_chunks_in_box(
    grid: &Tsdf,
    bounds: ([f64; 3], [f64; 3]),
    stride: usize,
    f: impl Fn(&Chunk) -> [u64; 2] + Sync,
) -> [u64; 2] {
    let side = (grid.n() - 1) / stride + 1;
    // Zero-sized: the walk's slots, no memory.
    let mut none = vec![(); side * side * side];
    let sums = in_box_chunks(grid, stride, &mut none, bounds, |chunk, _| f(chunk).map(|c| c as i64));
    sums.map(i64::unsigned_abs)
}

/// The gauge of `p` (posed by `pose`) at the world point `x`, or, when `x`
/// lies outside the primitive's local box, its largest normalized
/// coordinate, a value above 1 that the gauge is no less than (each
/// combination of two arguments is their larger one times a factor of at
/// least 1): either compares with 1 as the gauge does, and the box test
/// spares the powers of the points of the world box outside the local one.
#[cfg(test)]
fn gauge_or_beyond(p: &Primitive, pose: &crate::model::Pose, x: [f64; 3]) -> f64 {
    let l = pose.to_local(x);
    let s = p.size();
    let far = (0..3).map(|k| (l[k] / s[k] as f64).abs()).fold(0.0, f64::max);
    if far > 1.0 {
        far
    } else {
        p.gauge_local(l)
    }
}

/// [`gauge_or_beyond`] for chunks of points, cheaper and with the same
/// comparisons with 1 (`< 1`, `<= 1`, NaN): a point outside the local box
/// gets its largest normalized coordinate, as there; inside it, the gauge
/// by the vector kernel (`crate::fit::prune`'s screen: within a relative
/// 10⁻¹² of `Primitive::gauge_local`, where that takes four `powf`)
/// decides where it lies farther than [`SCREEN_MARGIN`] from 1, written as
/// 0 (inside) or 2 (outside); only the points within the margin (or with a
/// non-finite screen) get `gauge_local` itself. So every decision read from
/// the values is the one `gauge_or_beyond` gives, bit for bit.
struct Screen {
    primitive: Primitive,
    pose: Pose,
    size: [f64; 3],
    gauge: crate::model::Gauge,
}

impl Screen {
    fn new(p: &Primitive) -> Screen {
        Screen {
            primitive: *p,
            pose: p.pose(),
            size: p.size().map(f64::from),
            gauge: p.gauge_rules(),
        }
    }

    /// `f(m, value)` for each point `xs[m]` (world points, at most
    /// [`LANES`]) that `need(m)` asks for, in no set order.
    fn each_value(&self, xs: &[[f64; 3]], need: impl Fn(usize) -> bool, mut f: impl FnMut(usize, f64)) {
        debug_assert!(xs.len() <= LANES);
        let mut u = [[0.0; 3]; LANES];
        let mut locals = [[0.0; 3]; LANES];
        let mut index = [0usize; LANES];
        let mut n = 0;
        for (m, x) in xs.iter().enumerate().filter(|&(m, _)| need(m)) {
            let l = self.pose.to_local(*x);
            // `gauge_or_beyond`'s box test and `gauge_local`'s normalization,
            // operation for operation.
            let v = [0, 1, 2].map(|k| l[k] / self.size[k]);
            let far = v.iter().map(|c| c.abs()).fold(0.0, f64::max);
            if far > 1.0 {
                f(m, far);
                continue;
            }
            u[n] = v;
            locals[n] = l;
            index[n] = m;
            n += 1;
        }
        if n < SCREEN_LEAST {
            // A block costs its LANES lanes however few are used.
            for k in 0..n {
                f(index[k], self.primitive.gauge_local(locals[k]));
            }
            return;
        }
        let screen = self.gauge.values_block(&u[..n]);
        for k in 0..n {
            let g = screen[k];
            let value = if g < 1.0 - SCREEN_MARGIN {
                0.0
            } else if g >= 1.0 + SCREEN_MARGIN {
                2.0
            } else {
                self.primitive.gauge_local(locals[k])
            };
            f(index[k], value);
        }
    }
}

/// Fewer points in the local box than this are given `gauge_local` by
/// [`Screen::each_value`]: the vector kernel costs its [`LANES`] lanes however
/// few are used, about as much as eight points' four `powf`.
const SCREEN_LEAST: usize = 8;

/// Each primitive with its pose (a pose's rotation costs three `sin_cos`;
/// the inside tests below run it once per primitive, not per point).
fn posed(prims: &[Primitive]) -> Vec<(Primitive, Pose)> {
    prims.iter().map(|p| (*p, p.pose())).collect()
}

/// The smallest box holding every primitive of `prims`.
#[cfg(test)]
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
        let [count, _] = sum_in_box(grid, all, stride, |_, v| [u64::from(v < 0.0), 0]);
        Inside { grid, stride, count }
    }

    /// Voxel IoU against the inside points of the solid of `prims`, the
    /// first `positives` of them positive and the rest negative, on every
    /// counted grid point of the positives' box (the solid lies in it), each
    /// point testing every primitive: the plain count that [`Tally`] keeps
    /// by parts.
    #[cfg(test)]
    fn iou(&self, prims: &[Primitive], positives: usize) -> f64 {
        let (pos, neg) = prims.split_at(positives.min(prims.len()));
        let (pp, pn) = (posed(pos), posed(neg));
        let [inter, solid] = sum_in_box(self.grid, boxes(pos), self.stride, |x, v| {
            let inside = v < 0.0;
            let s = pp.iter().any(|(p, o)| p.gauge_local(o.to_local(x)) < 1.0)
                && pn.iter().all(|(q, o)| q.gauge_local(o.to_local(x)) > 1.0);
            [u64::from(s && inside), u64::from(s)]
        });
        self.ratio(inter, solid)
    }

    /// The voxel IoU of a solid of `solid` counted points, `inter` of them
    /// inside.
    fn ratio(&self, inter: u64, solid: u64) -> f64 {
        let union = self.count + solid - inter;
        if union == 0 {
            1.0
        } else {
            inter as f64 / union as f64
        }
    }

    /// How well `p` covers the inside as a positive of a difference:
    /// the inside points it holds less `weight` (below 1) times the outside
    /// points it holds. Moving a face out past the part's surface then
    /// costs and moving it in loses more, so the best is the tightest
    /// cover; a cavity inside `p` costs the same whatever the size of `p`
    /// and does not pull it in. A point whose grid value is NaN counts
    /// neither way: the place of the positives fitted before (step 2).
    fn cover(&self, p: &Primitive, weight: f64) -> f64 {
        let (grid, screen) = (self.grid, Screen::new(p));
        let [inside, outside] = sum_chunks_in_box(grid, p.world_aabb(), self.stride, |chunk| {
            let mut d = [0, 0];
            screen.each_value(
                chunk.points,
                |_| true,
                |j, g| {
                    let [ix, iy, iz] = chunk.at(j);
                    let v = grid.get(ix, iy, iz);
                    // Held (g < 1; a NaN gauge holds nothing) at a point that
                    // counts (a NaN value counts neither way).
                    if g < 1.0 && !v.is_nan() {
                        d[usize::from(v >= 0.0)] += 1;
                    }
                },
            );
            d
        });
        inside as f64 - weight * outside as f64
    }
}

/// What a search scores (module docs, step 4): the primitives of a solid,
/// each of which may be replaced or dropped, and a score of the solid.
trait Scored {
    /// The score of the solid as it is.
    fn score(&self) -> f64;
    /// The score with primitive `i` replaced by `c` (dropped when `None`);
    /// the solid stays as it is.
    fn score_with(&mut self, i: usize, c: Option<&Primitive>) -> f64;
    /// Replaces primitive `i` by `c` (drops it when `None`).
    fn set(&mut self, i: usize, c: Option<&Primitive>);
}

/// One positive scored by [`Inside::cover`] at the outside points' `weight`.
struct Cover<'a> {
    inside: &'a Inside<'a>,
    weight: f64,
    primitive: Primitive,
}

impl Scored for Cover<'_> {
    fn score(&self) -> f64 {
        self.inside.cover(&self.primitive, self.weight)
    }

    fn score_with(&mut self, _: usize, c: Option<&Primitive>) -> f64 {
        c.map_or(0.0, |c| self.inside.cover(c, self.weight))
    }

    fn set(&mut self, _: usize, c: Option<&Primitive>) {
        if let Some(c) = c {
            self.primitive = *c;
        }
    }
}

/// The voxel IoU of a difference against the inside points of an
/// [`Inside`], kept as integer counts. Per counted point of the grid: how
/// many positives hold it (gauge below 1) and how many negatives do not
/// leave it out (gauge not above 1); the point is the solid's when the
/// first count is positive and the second zero. The solid's points and
/// those of them inside are summed, and the IoU is taken from those sums
/// as [`Inside`] takes it.
///
/// A gauge is no less than the largest of its normalized coordinates, so a
/// primitive holds no point outside its box ([`Primitive::world_aabb`]):
/// replacing or dropping one primitive changes the counts only in the box
/// around its old and new boxes, and only that box is scanned. There the
/// old primitive's inside test is read from a cache (kept for the last
/// primitive changed, which a search changes many times in a row), and the
/// new one's is taken only at points whose membership in the solid the
/// others' counts leave open: not held by another positive, nor left out by
/// another negative when the primitive is positive; held by a positive and
/// left out by no other negative when it is negative. The integer sums are
/// those of a count of the whole solid at every point, so every decision
/// read from them is the same.
struct Tally<'a> {
    inside: &'a Inside<'a>,
    /// Every primitive, the first `positives` positive; `None` once dropped.
    prims: Vec<Option<Primitive>>,
    positives: usize,
    /// Per counted point (x-major): [positives holding it, negatives not
    /// leaving it out], and whether primitive `cached` holds it.
    counts: Vec<([u32; 2], bool)>,
    cached: Option<usize>,
    /// Counted points of the solid inside the part, and of the solid.
    inter: u64,
    solid: u64,
}

impl<'a> Tally<'a> {
    /// The counts of the solid of `prims`, the first `positives` positive,
    /// each primitive scanning its own box.
    fn new(inside: &'a Inside<'a>, prims: &[Primitive], positives: usize) -> Tally<'a> {
        let side = (inside.grid.n() - 1) / inside.stride + 1;
        let mut tally = Tally {
            inside,
            prims: vec![None; prims.len()],
            positives: positives.min(prims.len()),
            counts: vec![([0; 2], false); side * side * side],
            cached: None,
            inter: 0,
            solid: 0,
        };
        for (i, p) in prims.iter().enumerate() {
            tally.set(i, Some(p));
        }
        tally
    }

    /// Whether `q` holds each point of `points` where `need` is set (false
    /// elsewhere) as a positive (gauge below 1) or, when `negative`, as a
    /// negative (gauge not above 1), by [`Screen::each_value`] on the
    /// points needed.
    fn holds(q: Option<&Screen>, negative: bool, points: &[[f64; 3]], need: &[bool]) -> [bool; LANES] {
        let mut out = [false; LANES];
        if let Some(q) = q {
            q.each_value(
                points,
                |m| need[m],
                |m, g| {
                    out[m] = if negative { g <= 1.0 || g.is_nan() } else { g < 1.0 };
                },
            );
        }
        out
    }

    /// `f(chunk, counts)` summed over the counted points of the box of the
    /// boxes of `prims` (none when there is none), by chunks of a row
    /// ([`in_box_chunks`]), x slabs in parallel.
    fn walk(
        &mut self,
        prims: &[Option<&Primitive>],
        f: impl Fn(&Chunk, &mut [([u32; 2], bool)]) -> [i64; 2] + Sync,
    ) -> [i64; 2] {
        let Some((lo, hi)) = prims
            .iter()
            .filter_map(|q| q.map(Primitive::world_aabb))
            .reduce(|(lo, hi), (a, b)| ([0, 1, 2].map(|k| lo[k].min(a[k])), [0, 1, 2].map(|k| hi[k].max(b[k]))))
        else {
            return [0, 0];
        };
        in_box_chunks(self.inside.grid, self.inside.stride, &mut self.counts, (lo, hi), f)
    }

    /// The change of (inside points of the solid, points of the solid)
    /// when primitive `i` becomes `c` (is dropped when `None`); the counts
    /// and the cache updated when `commit`.
    fn change(&mut self, i: usize, c: Option<&Primitive>, commit: bool) -> [i64; 2] {
        let negative = i >= self.positives;
        let old = self.prims[i];
        if self.cached != Some(i) {
            // The flags are set only in the box of the cached primitive.
            if let Some(prev) = self.cached {
                let p = self.prims[prev];
                self.walk(&[p.as_ref()], |_, slots| {
                    for k in slots {
                        k.1 = false;
                    }
                    [0, 0]
                });
            }
            let old_screen = old.as_ref().map(Screen::new);
            self.walk(&[old.as_ref()], |chunk, slots| {
                let held = Self::holds(old_screen.as_ref(), negative, chunk.points, &[true; LANES]);
                for (k, h) in slots.iter_mut().zip(held) {
                    k.1 = h;
                }
                [0, 0]
            });
            self.cached = Some(i);
        }
        let grid = self.inside.grid;
        let j = usize::from(negative);
        let member = |k: [u32; 2]| k[0] > 0 && k[1] == 0;
        let new_screen = c.map(Screen::new);
        let delta = self.walk(&[old.as_ref(), c], |chunk, slots| {
            // The others' counts, and the points whose membership they leave
            // open (all of them, to commit).
            let mut others = [[0u32; 2]; LANES];
            let mut need = [false; LANES];
            for (m, &(counts, was)) in slots.iter().enumerate() {
                others[m] = counts;
                others[m][j] -= u32::from(was);
                let open = if negative {
                    others[m][0] > 0 && others[m][1] == 0
                } else {
                    others[m] == [0, 0]
                };
                need[m] = open || commit;
            }
            let is = Self::holds(new_screen.as_ref(), negative, chunk.points, &need[..slots.len()]);
            let mut d = [0i64; 2];
            for (m, k) in slots.iter_mut().enumerate() {
                let (counts, was) = *k;
                if !need[m] || was == is[m] {
                    continue;
                }
                let mut after = others[m];
                after[j] += u32::from(is[m]);
                if commit {
                    *k = (after, is[m]);
                }
                if member(counts) == member(after) {
                    continue;
                }
                let s = if member(after) { 1 } else { -1 };
                let [ix, iy, iz] = chunk.at(m);
                d[0] += if grid.get(ix, iy, iz) < 0.0 { s } else { 0 };
                d[1] += s;
            }
            d
        });
        if commit {
            self.prims[i] = c.copied();
        }
        delta
    }

    /// The sums (inside points of the solid, points of the solid) moved by `d`.
    fn shifted(&self, d: [i64; 2]) -> [u64; 2] {
        let shift = |v: u64, d: i64| v.checked_add_signed(d).unwrap_or(0);
        [shift(self.inter, d[0]), shift(self.solid, d[1])]
    }

    /// The IoU of sums moved by `d`.
    fn ratio(&self, d: [i64; 2]) -> f64 {
        let [inter, solid] = self.shifted(d);
        self.inside.ratio(inter, solid)
    }
}

impl Scored for Tally<'_> {
    fn score(&self) -> f64 {
        self.ratio([0, 0])
    }

    fn score_with(&mut self, i: usize, c: Option<&Primitive>) -> f64 {
        let d = self.change(i, c, false);
        self.ratio(d)
    }

    fn set(&mut self, i: usize, c: Option<&Primitive>) {
        let d = self.change(i, c, true);
        [self.inter, self.solid] = self.shifted(d);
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
/// cylinder along each axis, the ellipsoid in the box and the ellipsoid
/// through the farthest point (the box's axes scaled alike), each refitted
/// to the hull's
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
    // The ellipsoid through the farthest vertex, the box's axes scaled
    // alike: a ball whose poles were bored away (OpenSCAD's example001) has
    // a box smaller than the ball, and the ellipsoid inscribed in the box
    // held a third of it.
    let reach = points
        .iter()
        .map(|p| {
            (0..3)
                .map(|j| {
                    let x = (0..3).map(|k| (p[k] - centre[k]) * axes[k][j]).sum::<f64>();
                    (x / half[j]).powi(2)
                })
                .sum::<f64>()
                .sqrt()
        })
        .fold(1.0, f64::max);
    let mut sources = Vec::new();
    // Principal axis `z` as local z (a cyclic permutation keeps det = +1).
    for (z, eps, scale) in [
        (2, [0.1, 0.1], 1.0),
        (0, [0.1, 1.0], 1.0),
        (1, [0.1, 1.0], 1.0),
        (2, [0.1, 1.0], 1.0),
        (2, [1.0, 1.0], 1.0),
        (2, [1.0, 1.0], reach),
    ] {
        let order = [(z + 1) % 3, (z + 2) % 3, z];
        let r: [[f64; 3]; 3] = [0, 1, 2].map(|k| order.map(|j| axes[k][j]));
        sources.push(Primitive::new(
            PrimType::Superquadric,
            order.map(|j| (scale * half[j]) as f32),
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
    let mut cover = Cover {
        inside,
        weight,
        primitive: p,
    };
    draw_in(&mut one[0], field.spacing(), &mut cover)?;
    tighten(&mut one, field.spacing(), &mut cover)?;
    Ok(Some(one[0]))
}

/// The least step of [`draw_in`], in voxels.
const DRAW_IN_LEAST: f64 = 2.0;

/// Each face of the one primitive `p` that `scored` holds drawn in while
/// that raises its score, in steps of its semi-axis halved down to
/// [`DRAW_IN_LEAST`] voxels `h` (finer ones are [`tighten`]'s): the refit
/// to the hull's field covers a mug's handle and the air around it with
/// the body, which the moves of [`tighten`], a fraction of
/// a voxel each, cannot undo; left to itself, the handle becomes another
/// positive (module docs, step 2).
fn draw_in(p: &mut Primitive, h: f64, scored: &mut impl Scored) -> Result<()> {
    let mut best = scored.score();
    for face in 0..6 {
        let (axis, side) = (face / 2, if face % 2 == 0 { 1.0 } else { -1.0 });
        draw_face_in(p, axis, side, DRAW_IN_LEAST * h, |c| {
            let s = scored.score_with(0, Some(&c));
            let took = s > best;
            if took {
                best = s;
                scored.set(0, Some(&c));
            }
            Ok(took)
        })?;
    }
    Ok(())
}

/// Draws the face (local `axis`, `side`) of `p` in: a step of its
/// semi-axis, then each time `take` refuses the moved primitive, half the
/// step, while the step is at least `least`; `take` records what it takes
/// and `p` becomes it. Returns how far the face moved in. The halving
/// shared by [`draw_in`] and [`retract`].
fn draw_face_in(
    p: &mut Primitive,
    axis: usize,
    side: f64,
    least: f64,
    mut take: impl FnMut(Primitive) -> Result<bool>,
) -> Result<f64> {
    let mut step = f64::from(p.size()[axis]);
    let mut moved_in = 0.0;
    while step >= least {
        match move_face(p, axis, side, -step)? {
            Some(c) if take(c)? => {
                *p = c;
                moved_in += step;
            }
            _ => step *= 0.5,
        }
    }
    Ok(moved_in)
}

/// Coordinate search on the faces of every primitive of `prims`: each face
/// (local axis, side) moved out or in by a quarter and a half voxel (`h`),
/// keeping each move that raises the score of `scored` (which holds the
/// same primitives), for at most [`TIGHTEN_SWEEPS`] sweeps. The matching stage's refit to a convex hull's field came back
/// 0.8 voxel wide of a tube's outside, which cost the tube's wall (5
/// voxels thick) 0.1 of IoU; a face moved alone (not a semi-axis about the
/// centre) deepens a pocket without lifting its floor.
fn tighten(prims: &mut [Primitive], h: f64, scored: &mut impl Scored) -> Result<()> {
    let mut best = scored.score();
    for _ in 0..TIGHTEN_SWEEPS {
        let mut moved = false;
        for (i, p) in prims.iter_mut().enumerate() {
            for m in 0..MOVES {
                let mut pick: Option<(f64, Primitive)> = None;
                let q = *p;
                for step in [-1.0, -0.5, 0.5, 1.0] {
                    let Some(c) = apply_move(&q, m, step, h)? else {
                        continue;
                    };
                    let s = scored.score_with(i, Some(&c));
                    if s > best && pick.as_ref().is_none_or(|(b, _)| s > *b) {
                        pick = Some((s, c));
                    }
                }
                if let Some((s, c)) = pick {
                    best = s;
                    scored.set(i, Some(&c));
                    *p = c;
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

/// Grows each negative (grid frame) out of its own faces, a voxel at a time
/// and at most [`GROW_STEPS`] voxels per face, while a step takes from the
/// positives at most [`GROW_SHARE`] of what it carves (module docs, step
/// 4): through an open end the step carves empty space, into a floor or a
/// wall it carves the part. A step that carves nothing (past the
/// positives) is free. Each step's points are counted by [`Growth`].
fn grow_negatives(positives: &[Primitive], negatives: &mut [Primitive], grid: &Tsdf) -> Result<()> {
    grow_with(negatives, grid.spacing(), &mut Growth::new(positives, grid))
}

/// [`grow_negatives`] with the points of each step counted by `carve`.
fn grow_with(negatives: &mut [Primitive], step: f64, carve: &mut impl Carve) -> Result<()> {
    for q in negatives.iter_mut() {
        carve.start(q);
        for axis in 0..3 {
            for side in [1.0, -1.0] {
                for _ in 0..GROW_STEPS {
                    let Some(grown) = move_face(q, axis, side, step)? else {
                        break;
                    };
                    let [part, carved] = carve.count(q, &grown);
                    if part as f64 > GROW_SHARE * carved as f64 {
                        break;
                    }
                    carve.accept(q, &grown);
                    *q = grown;
                }
            }
        }
    }
    Ok(())
}

/// The count of a growth step of [`grow_negatives`]: the grid points of the
/// grown negative's box that it holds (gauge below 1), the negative before
/// the step leaves out (gauge at least 1) and a positive holds, and those of
/// them inside the part.
trait Carve {
    /// The growth of `q` begins.
    fn start(&mut self, q: &Primitive);
    /// The count of the step from `q` to `grown`.
    fn count(&mut self, q: &Primitive, grown: &Primitive) -> [u64; 2];
    /// `q` has grown into `grown` (the last step counted).
    fn accept(&mut self, q: &Primitive, grown: &Primitive);
}

/// [`Carve`] with the positives' inside tests taken once per grid point and
/// the negative's from the step before: each step tests only the grown
/// negative, at the points a positive holds.
struct Growth<'a> {
    grid: &'a Tsdf,
    /// Per grid point: a positive holds it.
    held: Vec<bool>,
    /// Per grid point a positive holds: the negative does not leave it out.
    before: Vec<bool>,
    /// The same for the grown negative of the last step counted.
    after: Vec<bool>,
}

impl<'a> Growth<'a> {
    fn new(positives: &[Primitive], grid: &'a Tsdf) -> Growth<'a> {
        let n = grid.n();
        let mut held = vec![false; n * n * n];
        for p in positives {
            let screen = Screen::new(p);
            in_box_chunks(grid, 1, &mut held, p.world_aabb(), |chunk, slots| {
                screen.each_value(chunk.points, |_| true, |j, g| slots[j] = slots[j] || g < 1.0);
                [0, 0]
            });
        }
        Growth {
            grid,
            held,
            before: vec![false; n * n * n],
            after: vec![false; n * n * n],
        }
    }
}

/// `f(grid index, point, value)` summed over every `stride`-th grid point
/// per axis in the box (lo, hi), `values` holding one value per such point
/// (x-major); x slabs in parallel.
fn in_box<T: Send>(
    grid: &Tsdf,
    stride: usize,
    values: &mut [T],
    bounds: ([f64; 3], [f64; 3]),
    f: impl Fn([usize; 3], [f64; 3], &mut T) -> [i64; 2] + Sync,
) -> [i64; 2] {
    in_box_chunks(grid, stride, values, bounds, |chunk, slots| {
        let mut d = [0i64; 2];
        for (j, slot) in slots.iter_mut().enumerate() {
            let e = f(chunk.at(j), chunk.points[j], slot);
            d[0] += e[0];
            d[1] += e[1];
        }
        d
    })
}

/// Up to [`LANES`] consecutive counted points of one grid row (along z),
/// for [`in_box_chunks`].
struct Chunk<'a> {
    /// The grid index of the first point.
    first: [usize; 3],
    stride: usize,
    /// The points (world coordinates of the grid frame).
    points: &'a [[f64; 3]],
}

impl Chunk<'_> {
    /// The grid index of point `j`.
    fn at(&self, j: usize) -> [usize; 3] {
        [self.first[0], self.first[1], self.first[2] + j * self.stride]
    }
}

/// [`in_box`] a chunk of points at a time: `f(chunk, slots)` summed over the
/// box's counted points in chunks of at most [`LANES`] along each row,
/// `slots` their values; x slabs in parallel.
fn in_box_chunks<T: Send>(
    grid: &Tsdf,
    stride: usize,
    values: &mut [T],
    (lo, hi): ([f64; 3], [f64; 3]),
    f: impl Fn(&Chunk, &mut [T]) -> [i64; 2] + Sync,
) -> [i64; 2] {
    let side = (grid.n() - 1) / stride + 1;
    // Indices of the box's counted points.
    let [(x0, x1), (y0, y1), (z0, z1)] = grid.index_box(lo, hi).map(|(a, b)| (a.div_ceil(stride), b / stride));
    if z0 > z1 {
        return [0, 0];
    }
    values
        .par_chunks_mut(side * side)
        .enumerate()
        .filter(|(a, _)| (x0..=x1).contains(a))
        .map(|(a, slab)| {
            let mut d = [0i64; 2];
            let mut points = [[0.0; 3]; LANES];
            for b in y0..=y1 {
                let row = &mut slab[b * side + z0..=b * side + z1];
                for (k, slots) in row.chunks_mut(LANES).enumerate() {
                    let c0 = z0 + k * LANES;
                    for (j, x) in points[..slots.len()].iter_mut().enumerate() {
                        *x = grid.point(a * stride, b * stride, (c0 + j) * stride);
                    }
                    let chunk = Chunk {
                        first: [a * stride, b * stride, c0 * stride],
                        stride,
                        points: &points[..slots.len()],
                    };
                    let e = f(&chunk, slots);
                    d[0] += e[0];
                    d[1] += e[1];
                }
            }
            d
        })
        .reduce(|| [0, 0], |a, b| [a[0] + b[0], a[1] + b[1]])
}

impl Carve for Growth<'_> {
    fn start(&mut self, q: &Primitive) {
        let (grid, screen) = (self.grid, Screen::new(q));
        let held = &self.held;
        self.before.fill(false);
        in_box_chunks(grid, 1, &mut self.before, q.world_aabb(), |chunk, slots| {
            screen.each_value(
                chunk.points,
                |_| true,
                |j, v| {
                    let [ix, iy, iz] = chunk.at(j);
                    slots[j] = held[grid.index(ix, iy, iz)] && (v < 1.0 || v.is_nan());
                },
            );
            [0, 0]
        });
    }

    fn count(&mut self, _: &Primitive, grown: &Primitive) -> [u64; 2] {
        let (grid, held, before, screen) = (self.grid, &self.held, &self.before, Screen::new(grown));
        let [part, carved] = in_box_chunks(grid, 1, &mut self.after, grown.world_aabb(), |chunk, slots| {
            slots.fill(false);
            // The grown negative's values where a positive holds the point.
            let index = |j: usize| {
                let [ix, iy, iz] = chunk.at(j);
                grid.index(ix, iy, iz)
            };
            let mut d = [0i64; 2];
            screen.each_value(
                chunk.points,
                |j| held[index(j)],
                |j, v| {
                    slots[j] = v < 1.0 || v.is_nan();
                    let c = v < 1.0 && !before[index(j)];
                    let [ix, iy, iz] = chunk.at(j);
                    d[0] += i64::from(c && grid.get(ix, iy, iz) < 0.0);
                    d[1] += i64::from(c);
                },
            );
            d
        });
        [part, carved].map(|v| v.unsigned_abs())
    }

    fn accept(&mut self, q: &Primitive, grown: &Primitive) {
        let grid = self.grid;
        in_box(grid, 1, &mut self.before, q.world_aabb(), |_, _, b| {
            *b = false;
            [0, 0]
        });
        let after = &self.after;
        in_box(grid, 1, &mut self.before, grown.world_aabb(), |[ix, iy, iz], _, b| {
            *b = after[grid.index(ix, iy, iz)];
            [0, 0]
        });
    }
}

/// [`Carve`] by the plain count: every step tests the grown negative, the
/// negative before it and the positives at every point of the grown box.
#[cfg(test)]
struct PlainCarve<'a> {
    grid: &'a Tsdf,
    positives: Vec<(Primitive, crate::model::Pose)>,
}

#[cfg(test)]
impl Carve for PlainCarve<'_> {
    fn start(&mut self, _: &Primitive) {}

    fn count(&mut self, q: &Primitive, grown: &Primitive) -> [u64; 2] {
        let (g, o, pp) = (grown.pose(), q.pose(), &self.positives);
        sum_in_box(self.grid, grown.world_aabb(), 1, |x, v| {
            let inside = v < 0.0;
            let c = grown.gauge_local(g.to_local(x)) < 1.0
                && q.gauge_local(o.to_local(x)) >= 1.0
                && pp.iter().any(|(p, po)| p.gauge_local(po.to_local(x)) < 1.0);
            [u64::from(c && inside), u64::from(c)]
        })
    }

    fn accept(&mut self, _: &Primitive, _: &Primitive) {}
}

/// At most this many voxels a negative grows out of each face.
const GROW_STEPS: usize = 3;

/// The share of a growth step's carved points that may be the part's.
const GROW_SHARE: f64 = 0.1;

/// Drops primitives but the first, smallest first, whose removal lowers
/// the difference's voxel IoU by at most `gain` (`prims`: the `positives`,
/// then the negatives; `scored` holds the same primitives and scores their
/// IoU). Returns how many positives are left. The first positive, the
/// cover of the part's hull, is never dropped; another one is when it does
/// not pay (the frame of a cube less a ball,
/// mirrored for the cut, left a few edges to a second positive).
fn prune_primitives(prims: &mut Vec<Primitive>, positives: usize, scored: &mut impl Scored, gain: f64) -> usize {
    let mut order: Vec<usize> = (1..prims.len()).collect();
    order.sort_by(|&a, &b| prims[a].volume().total_cmp(&prims[b].volume()).then(a.cmp(&b)));
    let mut keep = vec![true; prims.len()];
    let mut current = scored.score();
    for i in order {
        let without = scored.score_with(i, None);
        if without >= current - gain {
            current = without;
            scored.set(i, None);
            keep[i] = false;
        }
    }
    let left = keep[..positives].iter().filter(|&&k| k).count();
    let mut j = 0;
    prims.retain(|_| {
        j += 1;
        keep[j - 1]
    });
    left
}

/// The difference tried for a part (input coordinates): (positives,
/// negatives, record).
type Tried = (Vec<Primitive>, Vec<Primitive>, SubtractRecord);

/// The least radial distance to a primitive of `prims` (grid frame) at
/// every point of `grid`, in the grid's order.
fn nearest(grid: &Tsdf, prims: &[Primitive]) -> Vec<f64> {
    // `radial_distance_world`, with each pose built once, not per point.
    let posed = posed(prims);
    grid_map(grid, |x| {
        posed
            .iter()
            .map(|(p, o)| p.radial_distance_local(o.to_local(x)))
            .fold(f64::INFINITY, f64::min)
    })
}

/// Voxels by which [`remainder`] grows its piece back towards the
/// positives.
const REMAINDER_GROWTH: usize = 2;

/// The part's inside left to another positive (module docs, step 2): the
/// largest 6-connected piece of the inside points of `grid` more than a
/// voxel outside every primitive of `positives` (grid frame), when it has
/// at least `least` points, grown back by [`REMAINDER_GROWTH`] voxels over
/// the inside points outside the positives. Returned as a grid like `grid`
/// whose value is the TSDF's on the piece, NaN inside a positive (neither
/// inside nor outside for the next positive's cover: it may overlap the
/// others) and a voxel or more elsewhere, with the piece's points for its
/// hull. The margin of a voxel keeps the slivers a positive leaves along
/// the part's faces out; the growth closes the gap it leaves at the
/// positives.
fn remainder(grid: &Tsdf, positives: &[Primitive], least: usize) -> Result<Option<(Tsdf, Vec<[f64; 3]>)>> {
    let (n, h) = (grid.n(), grid.spacing());
    let d = nearest(grid, positives);
    let values = grid.values();
    let open = |a: usize, margin: f64| values[a] < 0.0 && d[a] > margin;
    let neighbours = |a: usize| {
        let (i, j, k) = (a / (n * n), (a / n) % n, a % n);
        let mut out = [None; 6];
        for (m, (c, step)) in [(i, n * n), (j, n), (k, 1)].into_iter().enumerate() {
            out[2 * m] = (c > 0).then(|| a - step);
            out[2 * m + 1] = (c + 1 < n).then(|| a + step);
        }
        out.into_iter().flatten()
    };
    // Connected pieces of the points outside the positives by a margin.
    let mut label = vec![u32::MAX; values.len()];
    let (mut best, mut best_size, mut pieces) = (None, 0, 0u32);
    let mut queue = Vec::new();
    for start in 0..values.len() {
        if label[start] != u32::MAX || !open(start, h) {
            continue;
        }
        label[start] = pieces;
        queue.push(start);
        let mut size = 0;
        while let Some(a) = queue.pop() {
            size += 1;
            for b in neighbours(a) {
                if label[b] == u32::MAX && open(b, h) {
                    label[b] = pieces;
                    queue.push(b);
                }
            }
        }
        if size > best_size {
            (best, best_size) = (Some(pieces), size);
        }
        pieces += 1;
    }
    let Some(best) = best.filter(|_| best_size >= least) else {
        return Ok(None);
    };
    let mut piece: Vec<bool> = label.iter().map(|&l| l == best).collect();
    let mut front: Vec<usize> = (0..values.len()).filter(|&a| piece[a]).collect();
    for _ in 0..REMAINDER_GROWTH {
        let mut next = Vec::new();
        for &a in &front {
            for b in neighbours(a) {
                if !piece[b] && open(b, 0.0) {
                    piece[b] = true;
                    next.push(b);
                }
            }
        }
        front = next;
    }
    let mut points = Vec::new();
    let field: Vec<f64> = (0..values.len())
        .map(|a| {
            if piece[a] {
                points.push(grid.point(a / (n * n), (a / n) % n, a % n));
                f64::from(values[a])
            } else if d[a] < 0.0 {
                f64::NAN
            } else {
                f64::from(values[a]).abs().max(h)
            }
        })
        .collect();
    Ok(Some((truncated(grid, &field)?, points)))
}

/// The positives of a difference for the part whose grid is `grid` and
/// whose vertices (grid frame) are `points` (module docs, step 2): the
/// best cover of the part's hull, then up to
/// [`SubtractOptions::max_positives`] − 1 more, each the best cover of the
/// hull of what the positives so far leave of the part's inside
/// ([`remainder`]) while that holds [`SubtractOptions::positive_share`] of
/// it. `count` is the part's inside points, `hull` its hull's field,
/// `inside` its inside points for the searches.
fn positives_of(
    grid: &Tsdf,
    hull: &Tsdf,
    inside: &Inside,
    points: &[[f64; 3]],
    count: u64,
    sub: &SubtractOptions,
    opts: &ImportOptions,
) -> Result<Vec<Primitive>> {
    let mut out = Vec::new();
    let solidity =
        |field: &Tsdf, count: u64| count as f64 / field.values().iter().filter(|&&v| v < 0.0).count().max(1) as f64;
    // The cavity is the negatives' to carve: an outside point costs the
    // positive in proportion to the part's solidity, so that covering the
    // whole hull always pays. At the full weight a cube less a ball (its
    // frame of edges and corners, 8 % of the cube) got as its positive a
    // ball inside the cube that covered none of the frame.
    let weight = OUTSIDE_WEIGHT * solidity(hull, count);
    let Some(first) = one_primitive(hull, inside, weight, points, opts)? else {
        return Ok(out);
    };
    out.push(first);
    let least = (sub.positive_share * count as f64).ceil() as usize;
    while out.len() < sub.max_positives {
        let Some((rest, rest_points)) = remainder(grid, &out, least.max(4))? else {
            break;
        };
        let rest_hull = truncated(grid, &hull_field(grid, &rest_points))?;
        let rest_inside = Inside::new(&rest, 2);
        let weight = OUTSIDE_WEIGHT * solidity(&rest_hull, rest_points.len() as u64);
        match one_primitive(&rest_hull, &rest_inside, weight, &rest_points, opts)? {
            Some(p) => out.push(p),
            None => break,
        }
    }
    Ok(out)
}

/// The difference searched for the part whose grid is `grid` and whose
/// vertices (grid frame) are `points` (module docs, steps 1–4): the
/// positives first, then the negatives, and how many are positive; `None`
/// when the part is convex enough or no positive was found. A difference
/// of more than `most` + [`SEARCH_SLACK`] primitives after the first prune
/// is returned as it is, not searched further: it cannot be kept.
fn searched(
    grid: &Tsdf,
    points: &[[f64; 3]],
    most: usize,
    sub: &SubtractOptions,
    opts: &ImportOptions,
) -> Result<Option<(Vec<Primitive>, usize)>> {
    let norm = grid.normalization();
    let hull = truncated(grid, &hull_field(grid, points))?;
    // The searches count every second point per axis (an eighth of the
    // time); the decision counts every point.
    let inside = Inside::new(grid, 2);
    let [count, _] = sum_in_box(grid, ([grid.lo(); 3], [grid.hi(); 3]), 1, |_, v| {
        [u64::from(v < 0.0), 0]
    });
    let hull_inside = hull.values().iter().filter(|&&v| v < 0.0).count();
    if hull_inside == 0 || count as f64 > sub.max_solidity * hull_inside as f64 {
        return Ok(None);
    }
    let positives = positives_of(grid, &hull, &inside, points, count, sub, opts)?;
    if positives.is_empty() {
        return Ok(None);
    }
    let np = positives.len();
    // The carved region: inside the positives shrunk by a voxel, outside
    // the part. Where a positive's surface runs along the part's (every
    // convex face) the region is then empty instead of a sliver a fraction
    // of a voxel thick all over that face, which the fit would tile; the
    // negatives grow back out of the positives afterwards (step 4).
    let shrink = grid.spacing();
    let carved_values: Vec<f64> = nearest(grid, &positives)
        .iter()
        .zip(grid.values())
        .map(|(&d, &g)| {
            let (h, g) = (d + shrink, f64::from(g));
            if h > 0.0 && g > 0.0 {
                // Outside the (shrunk) positives and outside the part a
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
    let mut prims = positives;
    for q in import_field(carved, opts)? {
        prims.push(map_primitive(&q, &norm, true)?);
    }
    let mut tally = Tally::new(&inside, &prims, np);
    let mut np = prune_primitives(&mut prims, np, &mut tally, sub.negative_gain);
    if prims.len() > np && prims.len() <= most + SEARCH_SLACK {
        let (pos, neg) = prims.split_at_mut(np);
        grow_negatives(pos, neg, grid)?;
        // The grown negatives, counted afresh.
        let mut tally = Tally::new(&inside, &prims, np);
        tighten(&mut prims, grid.spacing(), &mut tally)?;
        np = prune_primitives(&mut prims, np, &mut tally, sub.negative_gain);
    }
    Ok(Some((prims, np)))
}

/// Draws each negative's faces in (module docs, step 7) as far as the
/// voxel IoU of `prims` (the first `positives` positive, then negatives) on
/// `fine` stays no lower and no point of a positive off the grid comes out
/// of the negatives ([`exposes`]): in steps of half the semi-axis, halved
/// down to a quarter voxel, face by face. Returns the IoU after.
fn retract(prims: &mut [Primitive], positives: usize, fine: &Inside) -> Result<f64> {
    let mut tally = Tally::new(fine, prims, positives);
    let mut best = tally.score();
    let quarter = 0.25 * fine.grid.spacing();
    for i in positives..prims.len() {
        for face in 0..6 {
            let (axis, side) = (face / 2, if face % 2 == 0 { 1.0 } else { -1.0 });
            // Most faces carve up to the part's surface and cannot move at
            // all: a quarter voxel tells, before the halving from the
            // semi-axis down (nine tries).
            let probe = move_face(&prims[i], axis, side, -quarter)?;
            if probe
                .and_then(|c| drawn_in(prims, positives, i, c, &mut tally, best))
                .is_none()
            {
                continue;
            }
            let mut q = prims[i];
            let moved_in = draw_face_in(&mut q, axis, side, quarter, |c| {
                let Some((s, c)) = drawn_in(prims, positives, i, c, &mut tally, best) else {
                    return Ok(false);
                };
                best = s;
                tally.set(i, Some(&c));
                prims[i] = c;
                Ok(true)
            })?;
            // The voxel IoU cannot see between grid points: a face drawn
            // in goes back out by up to a voxel, so that no sliver of the
            // positive thinner than a voxel comes out of the negative (a
            // slab under example016's cuboid left one 0.12 thick).
            if moved_in > 0.0 {
                if let Some(c) = move_face(&prims[i], axis, side, moved_in.min(4.0 * quarter))? {
                    let s = tally.score_with(i, Some(&c));
                    if s >= best {
                        best = s;
                        tally.set(i, Some(&c));
                        prims[i] = c;
                    }
                }
            }
        }
    }
    Ok(best)
}

/// `c` for negative `i` of `prims` (the first `positives` positive) with
/// the voxel IoU of `tally` it gives, when that is `best` or higher and `c`
/// uncovers no point of a positive off the grid ([`retract`]).
fn drawn_in(
    prims: &[Primitive],
    positives: usize,
    i: usize,
    c: Primitive,
    tally: &mut Tally,
    best: f64,
) -> Option<(f64, Primitive)> {
    if exposes(prims, positives, i, &c, tally.inside.grid) {
        return None;
    }
    let s = tally.score_with(i, Some(&c));
    (s >= best).then_some((s, c))
}

/// The distances of `p` (grid frame) at `points` under the matching's
/// distance (first-order or radial), in parallel blocks.
fn distances_of(p: &Primitive, points: &[[f64; 3]], first_order: bool) -> Vec<f64> {
    let state = Fitted::from_primitive(p);
    let gauge = state.gauge();
    let mut out = vec![0.0; points.len()];
    out.par_chunks_mut(1024)
        .zip(points.par_chunks(1024))
        .for_each(|(o, x)| state.distances(&gauge, x, first_order, o));
    out
}

/// Sweeps of [`polish`].
const POLISH_SWEEPS: usize = 2;

/// Moves each face of each primitive of `prims` (the first `positives`
/// positive, then negatives; grid frame) by a quarter or half voxel in or
/// out while that lowers the solid's misfit to `grid`'s TSDF,
/// Σ (clip(d, ±τ) − clip(TSDF, ±τ))² with `d = max(min_i d⁺_i, −min_j d⁻_j)`
/// (the least-squares refit's objective, module docs step 5), counted on the grid points within τ and
/// a voxel of the primitive's box; for [`POLISH_SWEEPS`] sweeps. The voxel
/// IoU cannot place a face between grid points; the TSDF can: example016's
/// slab under its cuboid ended a third of a voxel inside the part's
/// bottom face, 0.7 % of its volume.
fn polish(prims: &mut [Primitive], positives: usize, grid: &Tsdf, first_order: bool) -> Result<()> {
    let (trunc, h) = (grid.truncation(), grid.spacing());
    for _ in 0..POLISH_SWEEPS {
        let mut moved = false;
        for i in 0..prims.len() {
            let (lo, hi) = Fitted::from_primitive(&prims[i]).dilated_box(trunc + h);
            let [(x0, x1), (y0, y1), (z0, z1)] = grid.index_box(lo, hi);
            let mut points = Vec::new();
            let mut sdf = Vec::new();
            for ix in x0..=x1 {
                for iy in y0..=y1 {
                    for iz in z0..=z1 {
                        let v = f64::from(grid.get(ix, iy, iz));
                        if v.is_finite() {
                            points.push(grid.point(ix, iy, iz));
                            sdf.push(v.clamp(-trunc, trunc));
                        }
                    }
                }
            }
            // Where the primitive's own distance is beyond τ by more than
            // its faces can move in a sweep (three quarters of a voxel each,
            // a corner's three together under two voxels), its clipped
            // distance, and so the solid's, stays what it is.
            let own = distances_of(&prims[i], &points, first_order);
            let (points, (sdf, own)): (Vec<_>, (Vec<_>, Vec<_>)) = points
                .into_iter()
                .zip(sdf.into_iter().zip(own))
                .filter(|(_, (_, d))| d.abs() <= trunc + 2.0 * h)
                .unzip();
            if points.is_empty() {
                continue;
            }
            // The others' nearest positive and negative at the points, as
            // the refit reads them (`matching::refine_solid`).
            let negative = i >= positives;
            let (pos, neg) = prims.split_at(positives);
            // Each skips itself.
            let (skip_pos, skip_neg) = if negative {
                (vec![], vec![i - positives])
            } else {
                (vec![i], vec![])
            };
            let near = [
                Union::new(pos, trunc).others_distance(&points, &skip_pos, first_order),
                Union::new(neg, trunc).others_distance(&points, &skip_neg, first_order),
            ];
            let cost = |d: &[f64]| -> f64 {
                (0..points.len())
                    .map(|k| {
                        let (p, q) = if negative {
                            (near[0][k], near[1][k].min(d[k]))
                        } else {
                            (near[0][k].min(d[k]), near[1][k])
                        };
                        let r = p.max(-q).clamp(-trunc, trunc) - sdf[k];
                        r * r
                    })
                    .sum()
            };
            let mut best = cost(&own);
            for m in 0..6 {
                for step in [-1.0, -0.5, 0.5, 1.0] {
                    let Some(c) = apply_move(&prims[i], m, step, h)? else {
                        continue;
                    };
                    let c_cost = cost(&distances_of(&c, &points, first_order));
                    if c_cost < best {
                        best = c_cost;
                        prims[i] = c;
                        moved = true;
                    }
                }
            }
        }
        if !moved {
            break;
        }
    }
    Ok(())
}

/// Lattice points per axis of [`exposes`].
const EXPOSE_LATTICE: usize = 24;

/// True when negative `i` of `prims` (the first `positives` positive, then
/// negatives; grid frame) replaced by `c` would leave a point of a positive
/// outside `grid`'s box uncarved that it carved: tested, positive by
/// positive, on a lattice over the common box of the positive and negative
/// `i` beyond the grid, where the voxel IoU cannot see.
fn exposes(prims: &[Primitive], positives: usize, i: usize, c: &Primitive, grid: &Tsdf) -> bool {
    let (glo, ghi) = (grid.lo(), grid.hi());
    prims[..positives].iter().any(|p| {
        let Some((lo, hi)) = common_box(p.world_aabb(), prims[i].world_aabb()) else {
            return false;
        };
        if (0..3).all(|k| lo[k] >= glo && hi[k] <= ghi) {
            return false;
        }
        any_cell((lo, hi), [EXPOSE_LATTICE; 3], |x| {
            (0..3).any(|k| x[k] < glo || x[k] > ghi)
                && p.contains(x)
                && prims[i].contains(x)
                && !c.contains(x)
                && !prims[positives..]
                    .iter()
                    .enumerate()
                    .any(|(k, q)| k + positives != i && q.contains(x))
        })
    })
}

/// How many primitives more than the most a kept difference may have the
/// search and its second prune are still run on (step 4): over the corpus
/// they dropped at most two negatives (17 Dec 2026: the Duck 22 → 22, the
/// chair 21 → 21, the teapot 16 → 16, the bench 14 → 14 and 21 → 19),
/// while a difference of eight or more over the union's count is common
/// (the Duck 22 against 11) and the search is a third of the stage's time.
const SEARCH_SLACK: usize = 3;

/// A difference for one part (grid frame) and its voxel IoUs.
struct Candidate {
    /// The positives, then the negatives.
    prims: Vec<Primitive>,
    /// How many of `prims` are positive.
    positives: usize,
    /// Voxel IoU after the search, before the least-squares refit.
    search_iou: f64,
    /// Voxel IoU as it is now.
    iou: f64,
}

/// `prims` (the first `positives` positive, then negatives) after the
/// least-squares refit against `grid` (module docs, step 5), with its voxel
/// IoU before and after; no refit for more than `most` primitives (the
/// refit keeps the count, so such a difference cannot be kept).
fn refitted(
    mut prims: Vec<Primitive>,
    positives: usize,
    grid: &Tsdf,
    fine: &Inside,
    most: usize,
    sub: &SubtractOptions,
    opts: &ImportOptions,
) -> Result<Candidate> {
    let search_iou = Tally::new(fine, &prims, positives).score();
    let mut iou = search_iou;
    if prims.len() > positives && prims.len() <= most && sub.refit_sweeps > 0 {
        // The refit minimizes the misfit to the TSDF, not the voxel IoU the
        // decision reads; where it lowers that IoU, the searched difference
        // stays.
        let refit = refine_solid(&prims, positives, grid, &opts.matching, sub.refit_sweeps)?;
        let refit_iou = Tally::new(fine, &refit, positives).score();
        if refit_iou >= search_iou {
            prims = refit;
            iou = refit_iou;
        }
    }
    Ok(Candidate {
        prims,
        positives,
        search_iou,
        iou,
    })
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

/// A cuboid negative that holds everything of `positives` beyond the cut
/// plane, its bottom face on the plane: over the ball about their mean
/// centre that holds each one's bounding ball (centre, semi-axes' norm).
fn cut_box(positives: &[Primitive], (n, off): ([f64; 3], f64)) -> Result<Primitive> {
    let inv = 1.0 / positives.len().max(1) as f64;
    let t = [0, 1, 2].map(|k| positives.iter().map(|p| f64::from(p.translation()[k])).sum::<f64>() * inv);
    let r = positives
        .iter()
        .map(|p| {
            let (s, c) = (p.size().map(f64::from), p.translation().map(f64::from));
            let o = [0, 1, 2].map(|k| c[k] - t[k]);
            dot(&o, &o).sqrt() + dot(&s, &s).sqrt()
        })
        .fold(0.0, f64::max);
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

/// True when the difference `a` is to be preferred to `b`, both kept:
/// fewer primitives at a voxel IoU no more than `tolerance` below, or as
/// few at a higher one.
fn preferred(a: &Candidate, b: &Candidate, tolerance: f64) -> bool {
    (a.prims.len() < b.prims.len() && a.iou >= b.iou - tolerance) || (a.prims.len() == b.prims.len() && a.iou > b.iou)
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
    // A kept difference has fewer primitives than the union (step 7).
    let most = union.len().saturating_sub(1);
    let Some((plain, positives)) = searched(grid, &points, most, sub, opts)? else {
        return Ok(None);
    };
    let fine = Inside::new(grid, 1);
    let union_iou = Tally::new(&fine, union, union.len()).score();
    let keeps = |c: &Candidate| {
        c.prims.len() > c.positives && c.prims.len() < union.len() && c.iou >= union_iou - sub.tolerance
    };
    let mut best = refitted(plain, positives, grid, &fine, most, sub, opts)?;
    let mut cut = false;
    // A kept difference with one negative is as small as a difference of
    // its positives gets; with more negatives the cut may still be smaller.
    if sub.cut && (!keeps(&best) || best.prims.len() > best.positives + 1) {
        // Step 6 of the module docs.
        if let Some(plane) = support_plane(&p.mesh, &points, 0.5 * grid.spacing()) {
            let (mgrid, mpoints) = mirrored(grid, &points, plane)?;
            // The cut box comes on top of the searched difference. One
            // positive: the frame of a cube less a ball, mirrored, left a
            // few edges to a second one that cost more than it saved (2 + 5
            // where one positive gives 1 + 3 to 1 + 5).
            let one = SubtractOptions {
                max_positives: 1,
                ..*sub
            };
            if let Some((mut m, mpositives)) = searched(&mgrid, &mpoints, most.saturating_sub(1), &one, opts)? {
                m.push(cut_box(&m[..mpositives], plane)?);
                let tried = refitted(m, mpositives, grid, &fine, most, sub, opts)?;
                let better = if keeps(&best) {
                    keeps(&tried) && preferred(&tried, &best, sub.tolerance)
                } else {
                    keeps(&tried) || tried.iou > best.iou
                };
                if better {
                    best = tried;
                    cut = true;
                }
            }
        }
    }
    let kept = keeps(&best);
    if kept {
        best.iou = retract(&mut best.prims, best.positives, &fine)?;
        let mut polished = best.prims.clone();
        polish(&mut polished, best.positives, grid, opts.matching.first_order)?;
        let iou = Tally::new(&fine, &polished, best.positives).score();
        if iou >= union_iou - sub.tolerance {
            best.prims = polished;
            best.iou = iou;
        }
    }
    let np = best.positives;
    let record = SubtractRecord {
        part,
        union_primitives: union.len(),
        union_iou,
        positives: np,
        negatives: best.prims.len() - np,
        search_iou: best.search_iou,
        difference_iou: best.iou,
        cut,
        kept,
        carves_part: None,
    };
    let back = |v: &[Primitive]| {
        v.iter()
            .map(|q| map_primitive(q, &norm, false))
            .collect::<Result<Vec<_>>>()
    };
    Ok(Some((back(&best.prims[..np])?, back(&best.prims[np..])?, record)))
}

/// Step 8 of the module docs: the kept differences (input frame) that carve
/// another part's kept primitives, or whose positives another kept
/// difference carves, keep their part's union instead (`kept` false,
/// `carves_part` set); greedily, the differences that save the most
/// primitives first.
fn beside_each_other(
    state: &State,
    ranges: &[std::ops::Range<usize>],
    mut tried: Vec<Option<Tried>>,
) -> Result<Vec<Option<Tried>>> {
    // What each part puts into the solid so far: its union, no negatives.
    let mut solid: Vec<(Vec<Primitive>, Vec<Primitive>)> = ranges
        .iter()
        .map(|r| {
            (
                state.primitives[r.clone()].iter().map(|p| p.primitive).collect(),
                Vec::new(),
            )
        })
        .collect();
    // Where each part's primitives will stand: a translated copy (placed
    // after this stage, `fit::place_copies`) holds its source's, moved.
    let at: Vec<(usize, [f64; 3])> = state
        .parts
        .iter()
        .enumerate()
        .map(|(i, p)| p.copy.map_or((i, [0.0; 3]), |c| (c.source, c.offset)))
        .collect();
    // A voxel of each part's grid, input units (a part without a grid, a
    // bounding-box fallback, has no negatives to test).
    let voxel: Vec<f64> = state
        .parts
        .iter()
        .map(|p| p.grid().map_or(0.0, |g| g.spacing() / g.normalization().scale))
        .collect();
    let saving = |t: &Option<Tried>| {
        t.as_ref()
            .filter(|t| t.2.kept)
            .map(|t| t.2.union_primitives as i64 - (t.0.len() + t.1.len()) as i64)
    };
    let mut order: Vec<usize> = (0..tried.len()).filter(|&k| saving(&tried[k]).is_some()).collect();
    order.sort_by_key(|&k| (std::cmp::Reverse(saving(&tried[k])), k));
    for k in order {
        let Some((pos, neg, record)) = tried[k].as_mut() else {
            continue;
        };
        let mut clash = None;
        // Every place of part k against every other place, its own copies'
        // included (they hold the same difference).
        'places: for (a, &(_, oa)) in at.iter().enumerate().filter(|(_, (s, _))| *s == k) {
            for (b, &(src, ob)) in at.iter().enumerate().filter(|&(b, _)| b != a) {
                let (bp, bn) = if src == k {
                    (&*pos, &*neg)
                } else {
                    (&solid[src].0, &solid[src].1)
                };
                let shift = [0, 1, 2].map(|i| ob[i] - oa[i]);
                let bp = bp.iter().map(|p| moved(p, shift)).collect::<Result<Vec<_>>>()?;
                let bn = bn.iter().map(|p| moved(p, shift)).collect::<Result<Vec<_>>>()?;
                if neg.iter().any(|q| bp.iter().any(|p| carves(q, p, voxel[k])))
                    || bn.iter().any(|q| pos.iter().any(|p| carves(q, p, voxel[src])))
                {
                    clash = Some(b);
                    break 'places;
                }
            }
        }
        match clash {
            Some(b) => {
                record.kept = false;
                record.carves_part = Some(b);
            }
            None => solid[k] = (pos.clone(), neg.clone()),
        }
    }
    Ok(tried)
}

/// At most this many lattice points per axis [`carves`] tests.
const CARVE_LATTICE: usize = 32;

/// True when the negative `q` holds a point more than `depth` (or a quarter
/// of `p`'s least semi-axis, if less) inside the positive `p`, both in the
/// same frame: tested at the cell centres of a lattice over the two
/// primitives' common box, `depth` apart or [`CARVE_LATTICE`] per axis.
fn carves(q: &Primitive, p: &Primitive, depth: f64) -> bool {
    let Some((lo, hi)) = common_box(q.world_aabb(), p.world_aabb()) else {
        return false;
    };
    let least = p.size().iter().fold(f64::INFINITY, |m, &v| m.min(f64::from(v)));
    let depth = depth.min(0.25 * least);
    let cells = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / depth).ceil().clamp(1.0, CARVE_LATTICE as f64) as usize);
    let (qo, po) = (q.pose(), p.pose());
    any_cell((lo, hi), cells, |x| {
        q.gauge_local(qo.to_local(x)) < 1.0 && p.radial_distance_local(po.to_local(x)) < -depth
    })
}

/// The box two boxes have in common, `None` when they do not overlap (NaN
/// bounds, which no valid primitive has, count as apart).
fn common_box(a: ([f64; 3], [f64; 3]), b: ([f64; 3], [f64; 3])) -> Option<([f64; 3], [f64; 3])> {
    let lo = [0, 1, 2].map(|k| a.0[k].max(b.0[k]));
    let hi = [0, 1, 2].map(|k| a.1[k].min(b.1[k]));
    (0..3)
        .all(|k| lo[k].partial_cmp(&hi[k]) == Some(std::cmp::Ordering::Less))
        .then_some((lo, hi))
}

/// True when `f` holds at some cell centre of the lattice of `cells` cells
/// per axis over the box (lo, hi).
fn any_cell((lo, hi): ([f64; 3], [f64; 3]), cells: [usize; 3], f: impl Fn([f64; 3]) -> bool) -> bool {
    let step = [0, 1, 2].map(|k| (hi[k] - lo[k]) / cells[k] as f64);
    (0..cells[0] * cells[1] * cells[2]).any(|i| {
        let c = [i % cells[0], (i / cells[0]) % cells[1], i / (cells[0] * cells[1])];
        f([0, 1, 2].map(|k| lo[k] + (c[k] as f64 + 0.5) * step[k]))
    })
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
    let tried = beside_each_other(state, &ranges, tried)?;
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
    use crate::import::prune::tests::{box_sdf, boxes_tsdf, cuboid};

    /// A pocket's negative reaching far out of the grid through the open
    /// top is drawn in to within a voxel of the positive, carving the same;
    /// a negative that carves the positive where it lies off the grid is
    /// not drawn in there, though the voxel IoU cannot see it.
    #[test]
    fn retract_draws_negatives_in_without_exposing_the_positive() {
        // A cube of half 0.5 with a pocket [−0.2, 0.2]² × [0.2, 0.5].
        let grid = crate::testing::grid_from(41, 2.0, |p| {
            box_sdf(p, ([0.0; 3], [0.5; 3])).max(-box_sdf(p, ([0.0, 0.0, 0.6], [0.2, 0.2, 0.4])))
        });
        let h = grid.spacing();
        let fine = Inside::new(&grid, 1);
        let mut prims = vec![cuboid([0.0; 3], [0.5; 3]), cuboid([0.0, 0.0, 2.0], [0.2, 0.2, 1.8])];
        let before = Tally::new(&fine, &prims, 1).score();
        let after = retract(&mut prims, 1, &fine).unwrap();
        assert!(after >= before, "{after} < {before}");
        let (lo, hi) = prims[1].world_aabb();
        assert!(hi[2] > 0.5 && hi[2] <= 0.5 + 1.5 * h, "top at {}", hi[2]);
        assert!((lo[2] - 0.2).abs() < 0.5 * h, "floor at {}", lo[2]);
        assert!(
            (0..2).all(|k| (hi[k] - 0.2).abs() <= h && (lo[k] + 0.2).abs() <= h),
            "{lo:?} {hi:?}"
        );
        // The positive reaches 0.3 above the grid (z ≤ 1); a slab carves
        // that, resting on the grid's top face.
        let grid = crate::testing::grid_from(41, 2.0, |p| box_sdf(p, ([0.0, 0.0, 0.75], [0.5, 0.5, 0.25])));
        let fine = Inside::new(&grid, 1);
        let mut prims = vec![
            cuboid([0.0, 0.0, 0.8], [0.5, 0.5, 0.5]),
            cuboid([0.0, 0.0, 1.25], [0.7, 0.7, 0.25]),
        ];
        retract(&mut prims, 1, &fine).unwrap();
        for x in [[0.0, 0.0, 1.1], [0.45, -0.45, 1.25], [-0.3, 0.2, 1.28]] {
            assert!(
                prims[0].contains(x) && prims[1].contains(x),
                "{x:?} uncarved: {:?}",
                prims[1]
            );
        }
    }

    /// A pocket's floor placed 0.6 voxel too deep, which no voxel count
    /// between two grid layers sees, is put back to within a quarter voxel
    /// by the TSDF misfit; the exact walls stay.
    /// A body with a handle (a thin box against its side): what a body's
    /// positive leaves is the handle, in one piece grown back to the body,
    /// the body's own points NaN; a positive that holds all but a sliver
    /// thinner than a voxel leaves nothing.
    #[test]
    fn the_remainder_is_the_handle_a_body_leaves() {
        let body = ([-0.2, 0.0, 0.0], [0.5, 0.5, 0.5]);
        let handle = ([0.55, 0.0, 0.0], [0.25, 0.1, 0.3]);
        let grid = boxes_tsdf(41, &[body, handle]);
        let h = grid.spacing();
        let body_prim = cuboid([-0.2, 0.0, 0.0], [0.5, 0.5, 0.5]);
        let (rest, points) = remainder(&grid, &[body_prim], 10).unwrap().expect("the handle");
        // Every point is the handle's, from the body's face (x = 0.3) out.
        assert!(
            points.iter().all(|p| box_sdf(*p, handle) < 1e-9),
            "a point off the handle"
        );
        let xs = points.iter().map(|p| p[0]);
        let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        assert!(lo <= 0.3 + 1.5 * h && hi >= 0.8 - h, "x from {lo} to {hi}");
        let at = |p: [f64; 3]| {
            let [(i, _), (j, _), (k, _)] = grid.index_box(p, p);
            rest.get(i, j, k)
        };
        assert!(at([-0.2, 0.0, 0.0]).is_nan(), "the body's inside is not NaN");
        assert!(at([0.6, 0.0, 0.0]) < 0.0 && at([0.6, 0.5, 0.0]) > 0.0);
        // The count asked for is more than the handle holds: none.
        assert!(remainder(&grid, &[body_prim], points.len() + 1).unwrap().is_none());
        // The whole shape held but for half a voxel along a face: none.
        let both = [
            cuboid([-0.2, 0.0, 0.0], [0.5, 0.5, 0.5]),
            cuboid([0.55, 0.0, 0.0], [0.25 - 0.25 * h as f32, 0.1, 0.3]),
        ];
        assert!(remainder(&grid, &both, 1).unwrap().is_none());
    }

    /// A cuboid over a body and its handle and the air between, drawn in
    /// by the cover, leaves the handle out; one over the body alone stays.
    #[test]
    fn draw_in_leaves_a_handle_and_its_air_out() {
        let body = ([-0.2, 0.0, 0.0], [0.5, 0.5, 0.5]);
        let grid = crate::testing::grid_from(41, 2.0, |p| {
            // The body and a thin bar beside it, held by two thin arms.
            let bar = box_sdf(p, ([0.75, 0.0, 0.0], [0.05, 0.05, 0.4]));
            let arms = [0.35, -0.35].map(|z| box_sdf(p, ([0.55, 0.0, z], [0.25, 0.05, 0.05])));
            box_sdf(p, body).min(bar).min(arms[0]).min(arms[1])
        });
        let h = grid.spacing();
        let inside = Inside::new(&grid, 1);
        // From the body's −x face to the bar's +x face.
        let all = cuboid([0.05, 0.0, 0.0], [0.75, 0.5, 0.5]);
        // The weight of step 2: half the solidity, about 1.02 / 1.5.
        let weight = OUTSIDE_WEIGHT * 0.68;
        let drawn = |start: Primitive| {
            let mut cover = Cover {
                inside: &inside,
                weight,
                primitive: start,
            };
            let mut p = start;
            draw_in(&mut p, h, &mut cover).unwrap();
            p
        };
        let p = drawn(all);
        // The bar and most of the arms out, the body in; the last few
        // voxels are the fine search's.
        let (lo, hi) = p.world_aabb();
        assert!(hi[0] >= 0.3 - 1e-6 && hi[0] <= 0.3 + 3.0 * h, "{lo:?} {hi:?}");
        assert!((lo[0] + 0.7).abs() < 1e-6, "{lo:?} {hi:?}");
        let own = cuboid([-0.2, 0.0, 0.0], [0.5, 0.5, 0.5]);
        assert_eq!(drawn(own), own);
    }

    #[test]
    fn polish_puts_a_face_between_grid_points() {
        let grid = crate::testing::grid_from(41, 2.0, |p| {
            box_sdf(p, ([0.0; 3], [0.5; 3])).max(-box_sdf(p, ([0.0, 0.0, 0.6], [0.2, 0.2, 0.4])))
        });
        let h = grid.spacing();
        // Floor at 0.2 − 0.6 h, top well above the cube.
        let floor = 0.2 - 0.6 * h;
        let mut prims = vec![
            cuboid([0.0; 3], [0.5; 3]),
            cuboid(
                [0.0, 0.0, (0.5 * (floor + 0.7)) as f32],
                [0.2, 0.2, (0.5 * (0.7 - floor)) as f32],
            ),
        ];
        polish(&mut prims, 1, &grid, true).unwrap();
        let (lo, hi) = prims[1].world_aabb();
        assert!((lo[2] - 0.2).abs() <= 0.26 * h, "floor at {} (h {h})", lo[2]);
        assert!(
            (0..2).all(|k| (hi[k] - 0.2).abs() <= 0.26 * h && (lo[k] + 0.2).abs() <= 0.26 * h),
            "{lo:?} {hi:?}"
        );
        let (plo, phi) = prims[0].world_aabb();
        assert!(
            (0..3).all(|k| (plo[k] + 0.5).abs() <= 0.26 * h && (phi[k] - 0.5).abs() <= 0.26 * h),
            "{plo:?} {phi:?}"
        );
    }

    #[test]
    fn a_negative_carves_a_primitive_only_deeper_than_the_depth() {
        let cube = |x: f32, half: f32| {
            Primitive::new(PrimType::Cuboid, [half; 3], [0.1, 0.1], [x, 0.0, 0.0], [0.0; 3]).unwrap()
        };
        let q = cube(0.0, 1.0);
        // Half a unit of overlap, a tenth of a unit deep at least.
        assert!(carves(&q, &cube(1.5, 1.0), 0.1));
        // Face to face, apart, and an overlap shallower than the depth.
        assert!(!carves(&q, &cube(2.0, 1.0), 0.1));
        assert!(!carves(&q, &cube(3.0, 1.0), 0.1));
        assert!(!carves(&q, &cube(1.95, 1.0), 0.1));
        // A small primitive wholly inside: its own quarter least semi-axis
        // stands for the depth.
        assert!(carves(&q, &cube(0.5, 0.01), 0.1));
        // A turned one, poking in by an edge 0.41 deep.
        let turned = Primitive::new(
            PrimType::Cuboid,
            [1.0; 3],
            [0.1, 0.1],
            [2.0, 0.0, 0.0],
            [0.0, 0.0, 0.785],
        )
        .unwrap();
        assert!(carves(&q, &turned, 0.1));
    }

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
        let cut = cut_box(std::slice::from_ref(&ball), plane).unwrap();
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

    /// A TSDF with a hollow (a ball less a box) and primitives about it,
    /// drawn from `seed`: `positives` positives, then up to five negatives.
    fn random_case(seed: u64, positives: usize) -> (Tsdf, Vec<Primitive>) {
        let mut state = seed;
        let mut next = || crate::testing::lcg(&mut state);
        let n = 17 + (next() * 10.0) as usize;
        let (r, c) = (0.5 + 0.3 * next(), 0.3 * next() - 0.15);
        let grid = crate::testing::grid_from(n, 1.2, |p| {
            let ball = dot(&p, &p).sqrt() - r;
            let hole = (p[0].abs() - 0.3).max((p[1] - c).abs() - 0.25).max(p[2].abs() - 0.6);
            ball.max(-hole)
        });
        let kinds = [
            PrimType::Superquadric,
            PrimType::Cuboid,
            PrimType::SuperellipticCylinder,
            PrimType::Superellipsoid,
            PrimType::RectangularDome,
            PrimType::Star,
        ];
        let total = positives + (next() * 6.0) as usize;
        let mut prims = Vec::new();
        while prims.len() < total {
            let kind = kinds[(next() * kinds.len() as f64) as usize % kinds.len()];
            let size = [0, 1, 2].map(|_| (0.1 + 0.6 * next()) as f32);
            let eps = [0, 1].map(|_| (0.1 + 1.8 * next()) as f32);
            let t = [0, 1, 2].map(|_| (next() - 0.5) as f32);
            let rot = [0, 1, 2].map(|_| (6.0 * next() - 3.0) as f32);
            if let Ok(p) = Primitive::new(kind, size, eps, t, rot) {
                prims.push(p);
            }
        }
        (grid, prims)
    }

    /// A random change of `q` drawn from `next`: a move of the search, a
    /// primitive elsewhere, or nothing (a drop).
    fn random_change(q: &Primitive, h: f64, next: &mut impl FnMut() -> f64) -> Option<Primitive> {
        let pick = next();
        if pick < 0.15 {
            return None;
        }
        if pick < 0.3 {
            let t = [0, 1, 2].map(|_| (next() - 0.5) as f32);
            return Primitive::new(q.kind(), q.size(), q.eps(), t, q.rotation()).ok();
        }
        let m = (next() * MOVES as f64) as usize % MOVES;
        let step = [-1.0, -0.5, 0.5, 1.0][(next() * 4.0) as usize % 4];
        apply_move(q, m, step, 4.0 * h).ok().flatten().or(Some(*q))
    }

    /// The plain count of [`Inside::iou`] as a [`Scored`]: every score
    /// tests every primitive at every point of the positives' box.
    struct Plain<'a> {
        inside: &'a Inside<'a>,
        prims: Vec<Option<Primitive>>,
        positives: usize,
    }

    impl Plain<'_> {
        fn iou_of(&self, prims: &[Option<Primitive>]) -> f64 {
            let positives = prims[..self.positives].iter().flatten().count();
            let v: Vec<Primitive> = prims.iter().flatten().copied().collect();
            self.inside.iou(&v, positives)
        }
    }

    impl Scored for Plain<'_> {
        fn score(&self) -> f64 {
            self.iou_of(&self.prims)
        }

        fn score_with(&mut self, i: usize, c: Option<&Primitive>) -> f64 {
            let mut v = self.prims.clone();
            v[i] = c.copied();
            self.iou_of(&v)
        }

        fn set(&mut self, i: usize, c: Option<&Primitive>) {
            self.prims[i] = c.copied();
        }
    }

    /// The tally's IoU is the plain count's, bit for bit, on random solids
    /// under random changes and drops of random primitives, at strides 1
    /// and 2.
    #[test]
    fn the_tally_counts_as_the_plain_iou() {
        for seed in 0..24u64 {
            let positives = 1 + (seed % 3) as usize;
            let (grid, prims) = random_case(seed, positives);
            let inside = Inside::new(&grid, 1 + (seed % 2) as usize);
            let mut tally = Tally::new(&inside, &prims, positives);
            let mut plain = Plain {
                inside: &inside,
                prims: prims.iter().copied().map(Some).collect(),
                positives,
            };
            assert_eq!(tally.score().to_bits(), plain.score().to_bits(), "seed {seed}");
            let mut state = seed ^ 0x5eed;
            let mut next = || crate::testing::lcg(&mut state);
            for round in 0..40 {
                let i = (next() * prims.len() as f64) as usize % prims.len();
                let Some(q) = plain.prims[i].or(Some(prims[i])) else {
                    continue;
                };
                let c = random_change(&q, grid.spacing(), &mut next);
                let (t, p) = (tally.score_with(i, c.as_ref()), plain.score_with(i, c.as_ref()));
                assert_eq!(t.to_bits(), p.to_bits(), "seed {seed} round {round}: {t} vs {p}");
                if next() < 0.5 {
                    tally.set(i, c.as_ref());
                    plain.set(i, c.as_ref());
                    assert_eq!(
                        tally.score().to_bits(),
                        plain.score().to_bits(),
                        "seed {seed} round {round}"
                    );
                }
            }
        }
    }

    /// The search and the prune make the same primitives counting by
    /// tally as by the plain count.
    #[test]
    fn the_search_and_the_prune_decide_as_with_the_plain_count() {
        let (mut moved, mut pruned) = (0, 0);
        for seed in 100..106u64 {
            let (grid, prims) = random_case(seed, 1);
            let inside = Inside::new(&grid, 2);
            let plain_scored = |prims: &[Primitive]| Plain {
                inside: &inside,
                prims: prims.iter().copied().map(Some).collect(),
                positives: 1,
            };
            let (mut a, mut b) = (prims.clone(), prims.clone());
            tighten(&mut a, grid.spacing(), &mut Tally::new(&inside, &prims, 1)).unwrap();
            tighten(&mut b, grid.spacing(), &mut plain_scored(&prims)).unwrap();
            assert_eq!(a, b, "seed {seed}");
            moved += usize::from(a != prims);
            let (mut a, mut b) = (prims.clone(), prims.clone());
            prune_primitives(&mut a, 1, &mut Tally::new(&inside, &prims, 1), 0.01);
            prune_primitives(&mut b, 1, &mut plain_scored(&prims), 0.01);
            assert_eq!(a, b, "seed {seed}");
            pruned += usize::from(a.len() < prims.len());
        }
        // The draws are not all trivial: the search moved and the prune
        // dropped something.
        assert!(moved > 0 && pruned > 0, "{moved} {pruned}");
    }

    /// The negatives grow as with the plain count, on random solids with
    /// one and two positives.
    #[test]
    fn the_negatives_grow_as_with_the_plain_count() {
        let mut grew = 0;
        for seed in 200..212u64 {
            let positives = 1 + (seed % 2) as usize;
            let (grid, prims) = random_case(seed, positives);
            let (pos, neg) = prims.split_at(positives);
            let (mut a, mut b) = (neg.to_vec(), neg.to_vec());
            grow_with(&mut a, grid.spacing(), &mut Growth::new(pos, &grid)).unwrap();
            let mut plain = PlainCarve {
                grid: &grid,
                positives: posed(pos),
            };
            grow_with(&mut b, grid.spacing(), &mut plain).unwrap();
            assert_eq!(a, b, "seed {seed}");
            grew += usize::from(a != neg);
        }
        // The draws are not all trivial: some negatives grew.
        assert!(grew > 0);
    }

    /// A primitive of type `round` (cycling through the ten) with random
    /// semi-axes, exponents in `lo + width·[0, 1)`, centre and rotation from
    /// `next`; `None` where the exponents do not fit the type.
    fn random_primitive(next: &mut impl FnMut() -> f64, round: usize, (lo, width): (f64, f64)) -> Option<Primitive> {
        let kind = PrimType::ALL[round % PrimType::ALL.len()];
        let size = [0, 1, 2].map(|_| (0.05 + 0.8 * next()) as f32);
        let eps = [0, 1].map(|_| (lo + width * next()) as f32);
        let t = [0, 1, 2].map(|_| (next() - 0.5) as f32);
        let rot = [0, 1, 2].map(|_| (6.0 * next() - 3.0) as f32);
        Primitive::new(kind, size, eps, t, rot).ok()
    }

    /// The box test of [`gauge_or_beyond`] compares with 1 as the gauge
    /// does, at random points about random primitives of every type, some
    /// on the local box's faces.
    #[test]
    fn the_box_test_compares_with_one_as_the_gauge() {
        let mut state = 11u64;
        let mut next = || crate::testing::lcg(&mut state);
        let mut beyond = 0;
        for round in 0..400 {
            let Some(p) = random_primitive(&mut next, round, (0.1, 1.8)) else {
                continue;
            };
            let (pose, size) = (p.pose(), p.size());
            for _ in 0..200 {
                let mut l = [0, 1, 2].map(|k| (2.4 * next() - 1.2) * f64::from(size[k]));
                if next() < 0.2 {
                    let k = (next() * 3.0) as usize % 3;
                    l[k] = f64::from(size[k]) * if next() < 0.5 { 1.0 } else { -1.0 };
                }
                let x = pose.to_world(l);
                let (g, b) = (p.gauge_local(pose.to_local(x)), gauge_or_beyond(&p, &pose, x));
                assert_eq!(
                    (g < 1.0, g > 1.0, g >= 1.0),
                    (b < 1.0, b > 1.0, b >= 1.0),
                    "{p:?} {x:?}"
                );
                beyond += usize::from(g != b);
            }
        }
        assert!(beyond > 0);
    }

    /// [`Screen::each_value`] compares with 1 (`<`, `<=`, NaN) as
    /// [`gauge_or_beyond`] does, point for point, at random points about
    /// random primitives of every type: some beyond the local box, some on
    /// its faces, and a quarter on the surface moved by less than the
    /// screen's margin or a few times it, where the exact gauge decides.
    #[test]
    fn the_screen_compares_with_one_as_gauge_or_beyond() {
        let mut state = 29u64;
        let mut next = || crate::testing::lcg(&mut state);
        let (mut near, mut screened) = (0, 0);
        for round in 0..300 {
            let Some(p) = random_primitive(&mut next, round, (0.02, 3.5)) else {
                continue;
            };
            let (pose, screen, size) = (p.pose(), Screen::new(&p), p.size());
            let xs: Vec<[f64; 3]> = (0..LANES)
                .map(|_| {
                    let mut l = [0, 1, 2].map(|k| (2.4 * next() - 1.2) * f64::from(size[k]));
                    let roll = next();
                    if roll < 0.15 {
                        let k = (next() * 3.0) as usize % 3;
                        l[k] = f64::from(size[k]) * if next() < 0.5 { 1.0 } else { -1.0 };
                    } else if roll < 0.4 {
                        // Onto the surface along the ray, then off it by up
                        // to a few margins either way.
                        let g = p.gauge_local(l);
                        if g.is_finite() && g > 0.0 {
                            let off = 1.0 + (next() - 0.5) * 8.0 * SCREEN_MARGIN;
                            l = l.map(|v| v / g * off);
                        }
                    }
                    pose.to_world(l)
                })
                .collect();
            let mut v = [f64::INFINITY; LANES];
            screen.each_value(&xs, |_| true, |m, g| v[m] = g);
            for (x, v) in xs.iter().zip(v) {
                let b = gauge_or_beyond(&p, &pose, *x);
                assert_eq!(
                    (v < 1.0, v <= 1.0, v.is_nan()),
                    (b < 1.0, b <= 1.0, b.is_nan()),
                    "{p:?} {x:?}: {v} against {b}"
                );
                if (b - 1.0).abs() < SCREEN_MARGIN {
                    // Within the margin the exact gauge decides.
                    assert_eq!(v, b);
                    near += 1;
                }
                screened += usize::from(v != b);
            }
        }
        // Both ways of deciding were taken.
        assert!(near > 100 && screened > 500, "{near} {screened}");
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
