//! Redundancy pruning after matching: two superquadrics that the fit kept
//! because each covered a little volume alone (a rounded and a sharp copy of
//! one box, say) can become the same primitive once both are refitted under
//! the exact gauge. Drop, one at a time, the primitive with the smallest share
//! of its own volume that no other remaining primitive covers, while it is
//! below the threshold: the rule the fit applies to raw superquadrics
//! (`fit::prune`, the same code), here with the matched types' exact inside tests.
//!
//! Then, after the union refit, [`prune_by_evidence`] drops primitives whose
//! removal does not worsen the union's misfit to the TSDF.

use super::matching::{refit_in_union, shell, MatchOptions, State, Union};
use super::options::ImportOptions;
use super::state::move_face;
use crate::error::Result;
use crate::fit::prune::{
    lattice_gauges, lattice_point, prune_by_evidence as evidence, prune_unique, union_misfit as misfit, Signed, LATTICE,
};
use crate::model::{Gauge, Primitive};
use crate::sdf::Tsdf;
use rayon::prelude::*;

/// The import's volume prune ([`ImportOptions::prune_after_match`]): over
/// every primitive of every part at once, in the input's coordinates (it
/// needs no grid), so a part covered by another's primitives is not
/// covered twice.
pub(crate) fn redundant(state: &mut super::state::State, opts: &ImportOptions) -> Result<()> {
    let prims: Vec<Primitive> = state.primitives.iter().map(|p| p.primitive).collect();
    let keep = prune_redundant(&prims, opts.prune_after_match);
    state.retain(|i| keep.binary_search(&i).is_ok());
    Ok(())
}

/// The import's evidence prune ([`ImportOptions::prune_by_evidence`]): per
/// part, against the part's grid, the parts in parallel. A part keeps at
/// least one primitive.
pub(crate) fn by_evidence(state: &mut super::state::State, opts: &ImportOptions) -> Result<()> {
    let Some(tolerance) = opts.prune_by_evidence else {
        return Ok(());
    };
    let ranges = state.part_ranges();
    let st = &*state;
    let removed: Vec<Vec<usize>> = ranges
        .par_iter()
        .enumerate()
        .map(|(part, r)| {
            if r.is_empty() || st.parts[part].fallback {
                return Ok(Vec::new());
            }
            let in_grid = st.to_grid(part, r.clone())?;
            let mut gone = prune_by_evidence(&in_grid, st.parts[part].grid()?, opts.matching.first_order, tolerance);
            gone.truncate(in_grid.len().saturating_sub(1));
            Ok(gone.into_iter().map(|i| r.start + i).collect())
        })
        .collect::<Result<_>>()?;
    let mut removed: Vec<usize> = removed.into_iter().flatten().collect();
    removed.sort_unstable();
    state.retain(|i| removed.binary_search(&i).is_err());
    Ok(())
}

/// The import's primitive cap ([`ImportOptions::max_primitives`]): keeps
/// the k largest by closed-form volume, in their order.
pub(crate) fn keep_largest(state: &mut super::state::State, opts: &ImportOptions) -> Result<()> {
    let Some(k) = opts.max_primitives else {
        return Ok(());
    };
    let prims = &state.primitives;
    if prims.len() <= k {
        return Ok(());
    }
    let mut order: Vec<usize> = (0..prims.len()).collect();
    order.sort_by(|&a, &b| {
        prims[b]
            .primitive
            .volume()
            .partial_cmp(&prims[a].primitive.volume())
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.cmp(&b))
    });
    let mut keep: Vec<usize> = order[..k].to_vec();
    keep.sort_unstable();
    state.retain(|i| keep.binary_search(&i).is_ok());
    Ok(())
}

/// Indices of `prims` to keep (ascending) after pruning every primitive
/// whose share of its own volume that no other covers falls below
/// `threshold`; at least one is kept.
pub fn prune_redundant(prims: &[Primitive], threshold: f64) -> Vec<usize> {
    let removed = prune_unique(prims, threshold, false);
    (0..prims.len()).filter(|i| !removed.contains(i)).collect()
}

/// [`fit::prune::prune_by_evidence`](crate::fit::prune) over matched
/// primitives, under the matching's distance (first-order or radial, as its
/// refits): drops primitives while the union's misfit to the TSDF does not
/// rise by more than `tolerance` (a share of the misfit before pruning).
/// Returns the removed indices in removal order.
pub(crate) fn prune_by_evidence(prims: &[Primitive], grid: &Tsdf, first_order: bool, tolerance: f64) -> Vec<usize> {
    evidence(&matched_distances(prims, first_order), grid, tolerance)
}

/// The union's misfit to the TSDF under the matching's distance, as the
/// evidence prune measures it before any removal.
pub(crate) fn union_misfit(prims: &[Primitive], grid: &Tsdf, first_order: bool) -> f64 {
    misfit(&matched_distances(prims, first_order), grid)
}

fn matched_distances(prims: &[Primitive], first_order: bool) -> Vec<MatchedDistance> {
    prims
        .iter()
        .map(|p| {
            let state = State::from_primitive(p);
            MatchedDistance {
                gauge: state.gauge(),
                state,
                first_order,
            }
        })
        .collect()
}

/// How much of a primitive covers empty space (issue 16 §3), measured on
/// the TSDF it was fitted to.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stray {
    /// The share of the primitive's volume outside the shape: of a 16³
    /// lattice over its local box (the unique-volume prune's), the points inside it where the
    /// trilinearly interpolated TSDF is positive.
    pub outside_share: f64,
    /// How far its surface reaches outside the shape, in voxels: the largest
    /// interpolated TSDF over the lattice points projected radially onto
    /// its surface (at most the truncation, which the TSDF cannot see past).
    pub depth: f64,
}

/// The bound of the stray rule (`fix_strays`): a primitive breaks it when more than
/// `outside_share` of its volume, or its surface deeper than `depth`
/// voxels, lies outside the shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrayBound {
    /// Largest share of a primitive's volume outside the shape, in [0, 1].
    pub outside_share: f64,
    /// Deepest reach of its surface outside the shape, in voxels (≥ 0;
    /// at or above the truncation the depth never breaks it).
    pub depth: f64,
}

impl StrayBound {
    fn allows(&self, m: &Stray) -> bool {
        m.outside_share <= self.outside_share && m.depth <= self.depth
    }
}

/// The grid's TSDF at a world point, trilinear between the eight voxels
/// around it; +τ outside the grid or beside a non-finite value.
fn tsdf_at(grid: &Tsdf, p: [f64; 3]) -> f64 {
    let trunc = grid.truncation();
    let n = grid.n();
    let mut base = [0usize; 3];
    let mut frac = [0.0; 3];
    for k in 0..3 {
        let x = (p[k] - grid.lo()) / grid.spacing();
        if !(x >= 0.0 && x <= (n - 1) as f64) {
            return trunc;
        }
        let i = (x.floor() as usize).min(n.saturating_sub(2));
        base[k] = i;
        frac[k] = x - i as f64;
    }
    let mut v = 0.0;
    for c in 0..8 {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let idx = [0, 1, 2].map(|k| (base[k] + o[k]).min(n - 1));
        let w: f64 = (0..3)
            .map(|k| if o[k] == 1 { frac[k] } else { 1.0 - frac[k] })
            .product();
        let s = grid.get(idx[0], idx[1], idx[2]) as f64;
        if !s.is_finite() {
            return trunc;
        }
        v += w * s;
    }
    v
}

/// [`Stray`] of one primitive (grid frame) on `grid`.
pub(crate) fn measure_stray(p: &Primitive, grid: &Tsdf) -> Stray {
    measure_beyond(p, grid, f64::INFINITY).0
}

/// [`Stray`] of one primitive (grid frame) on `grid`, and the share of the
/// lattice's rays whose surface point reaches deeper than `depth_bound`
/// voxels outside. The depth is one largest value, which a face drawn in
/// lowers only when it was the farthest; this share falls with every face
/// that reaches out, so a search can follow it.
fn measure_beyond(p: &Primitive, grid: &Tsdf, depth_bound: f64) -> (Stray, f64) {
    let pose = p.pose();
    let s = p.size().map(f64::from);
    let world = |q: [f64; 3]| [0, 1, 2].map(|i| pose.t[i] + (0..3).map(|j| pose.r[i][j] * q[j]).sum::<f64>());
    // `p.gauge_local` at each q below, bit for bit, from one octant.
    let gauges = lattice_gauges(p);
    let (mut inside, mut outside) = (0usize, 0usize);
    let (mut rays, mut beyond) = (0usize, 0usize);
    let mut depth = f64::NEG_INFINITY;
    let h = grid.spacing();
    for a in 0..LATTICE {
        for b in 0..LATTICE {
            for c in 0..LATTICE {
                let q = lattice_point(s, a, b, c);
                let g = gauges[(a * LATTICE + b) * LATTICE + c];
                if !(g.is_finite() && g > 0.0) {
                    continue;
                }
                if g < 1.0 {
                    inside += 1;
                    outside += (tsdf_at(grid, world(q)) > 0.0) as usize;
                }
                // The surface point on the ray through q (spec §5.6).
                let reach = tsdf_at(grid, world(q.map(|v| v / g)));
                depth = depth.max(reach);
                rays += 1;
                beyond += usize::from(reach.max(0.0) / h > depth_bound);
            }
        }
    }
    let stray = Stray {
        outside_share: if inside > 0 {
            outside as f64 / inside as f64
        } else {
            0.0
        },
        depth: depth.max(0.0) / h,
    };
    (stray, beyond as f64 / rays.max(1) as f64)
}

/// How far `m` (with `beyond`, [`measure_beyond`]'s share of rays past the
/// depth bound) is from `bound`: the outside share over the bound plus the
/// share of rays past it; 0 within the bound.
fn excess(m: &Stray, beyond: f64, bound: StrayBound) -> f64 {
    (m.outside_share - bound.outside_share).max(0.0) + beyond
}

/// Steps of [`faces_drawn_in`], a voxel each.
const FACE_STEPS: usize = 24;

/// `p` (grid frame) with its faces drawn in, a voxel at a time, each step
/// on the face whose move lowers the [`excess`] over `bound` most (the
/// first face on a tie), until it is within the bound. `None` when no face
/// move lowers the excess (the TSDF is flat at its truncation, so a face
/// more than the truncation out is left to the shrink), or after
/// [`FACE_STEPS`] steps. No semi-axis goes below a voxel. A cuboid laid
/// over a die's pip reaches out of one face, and the shrink about its
/// centre took the material of all six.
fn faces_drawn_in(p: &Primitive, grid: &Tsdf, bound: StrayBound) -> Result<Option<(Primitive, Stray)>> {
    let h = grid.spacing();
    let (mut cur, (mut m, mut beyond)) = (*p, measure_beyond(p, grid, bound.depth));
    for _ in 0..FACE_STEPS {
        let now = excess(&m, beyond, bound);
        if now <= 0.0 {
            return Ok(Some((cur, m)));
        }
        let mut best: Option<(f64, Primitive, Stray, f64)> = None;
        for face in 0..6 {
            let (axis, side) = (face / 2, if face % 2 == 0 { 1.0 } else { -1.0 });
            if f64::from(cur.size()[axis]) - 0.5 * h < h {
                continue;
            }
            let Some(c) = move_face(&cur, axis, side, -h)? else {
                continue;
            };
            let (mc, bc) = measure_beyond(&c, grid, bound.depth);
            let e = excess(&mc, bc, bound);
            if e < now && best.as_ref().is_none_or(|b| e < b.0) {
                best = Some((e, c, mc, bc));
            }
        }
        let Some((_, c, mc, bc)) = best else {
            return Ok(None);
        };
        (cur, m, beyond) = (c, mc, bc);
    }
    Ok(bound.allows(&m).then_some((cur, m)))
}

/// The primitives a stage keeps, each with its input index and its new
/// value, and what the stage reports besides.
pub(crate) type Kept<T> = (Vec<(usize, Primitive)>, T);

/// What the stray rule (`fix_strays`) did to one primitive that broke the bound.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StrayRecord {
    /// Its index in the input.
    pub index: usize,
    /// Its measure before.
    pub before: Stray,
    /// Its measure after, `None` when it was dropped.
    pub after: Option<Stray>,
    /// `refit`, `faces` (drawn in), `shrunk` or `dropped`.
    pub action: &'static str,
}

/// Outside samples weigh this many times the others in a stray's refit.
const STRAY_OUTSIDE_WEIGHT: f64 = 16.0;

/// Brings every primitive (grid frame) within `bound` (issue 16 §3): one
/// that breaks it is refitted against the union of the others with the
/// samples outside the shape weighted [`STRAY_OUTSIDE_WEIGHT`] times; if
/// the refit still breaks it, the primitive is shrunk about its centre by
/// the largest factor in [0.5, 1] (bisection) that keeps it within, or,
/// under a finite depth bound, has its faces drawn in ([`faces_drawn_in`])
/// where the union then fits the TSDF better; if neither passes, it is
/// dropped. In index order, each against the others'
/// latest state. Returns the primitives kept with their input index, and
/// what was done.
pub(crate) fn fix_strays(
    prims: &[Primitive],
    grid: &Tsdf,
    opts: &MatchOptions,
    bound: StrayBound,
) -> Result<Kept<Vec<StrayRecord>>> {
    let trunc = grid.truncation();
    let mut out: Vec<Option<Primitive>> = prims.iter().map(|p| Some(*p)).collect();
    let mut union = Union::new(prims, trunc);
    let mut records = Vec::new();
    for i in 0..prims.len() {
        let before = measure_stray(&prims[i], grid);
        if bound.allows(&before) {
            continue;
        }
        let dropped: Vec<usize> = (0..prims.len()).filter(|&j| j == i || out[j].is_none()).collect();
        let src = union.states[i];
        let samples = shell(&src, grid, opts);
        let mut fixed = None;
        if !samples.points.is_empty() {
            let others = union.others_distance(&samples.points, &dropped, opts.first_order);
            if let Some((s, _)) = refit_in_union(
                src,
                &samples.points,
                &samples.sdf,
                &others,
                trunc,
                STRAY_OUTSIDE_WEIGHT,
                opts.max_iterations,
                opts,
            ) {
                let p = s.to_primitive()?;
                let m = measure_stray(&p, grid);
                if bound.allows(&m) {
                    fixed = Some((p, m, "refit"));
                }
            }
        }
        if fixed.is_none() {
            let scaled = |f: f64| {
                let mut st = src;
                st.size = st.size.map(|v| v * f);
                st.to_primitive()
            };
            let low = scaled(0.5)?;
            let m_low = measure_stray(&low, grid);
            if bound.allows(&m_low) {
                let (mut lo, mut hi, mut best) = (0.5, 1.0, (low, m_low));
                for _ in 0..6 {
                    let mid = 0.5 * (lo + hi);
                    let p = scaled(mid)?;
                    let m = measure_stray(&p, grid);
                    if bound.allows(&m) {
                        lo = mid;
                        best = (p, m);
                    } else {
                        hi = mid;
                    }
                }
                fixed = Some((best.0, best.1, "shrunk"));
            }
            // A finite depth bound asks for the surface, and what reaches
            // out is often a face or two (a cuboid over a die's pip):
            // drawing those in keeps the rest of the primitive. Of the two
            // fixes, the one under which the union (the others as they are
            // now) fits the TSDF better is taken: taking the faces whenever
            // they passed cost the chair precision (0.860 → 0.739 at a
            // one-voxel bound), which the shrink did not. Under the share bound
            // alone (the default) the faces measured no better over the
            // corpus (cabinet, plane, tea set, CSG), so that path is left
            // as it was.
            if bound.depth.is_finite() {
                if let Some((p, m)) = faces_drawn_in(&prims[i], grid, bound)? {
                    let misfit_with = |q: &Primitive| {
                        let all: Vec<Primitive> = (0..prims.len())
                            .filter_map(|j| if j == i { Some(*q) } else { out[j] })
                            .collect();
                        union_misfit(&all, grid, opts.first_order)
                    };
                    if fixed.as_ref().is_none_or(|(q, ..)| misfit_with(&p) < misfit_with(q)) {
                        fixed = Some((p, m, "faces"));
                    }
                }
            }
        }
        match fixed {
            Some((p, m, action)) => {
                union.set(i, State::from_primitive(&p));
                out[i] = Some(p);
                records.push(StrayRecord {
                    index: i,
                    before,
                    after: Some(m),
                    action,
                });
            }
            None => {
                out[i] = None;
                records.push(StrayRecord {
                    index: i,
                    before,
                    after: None,
                    action: "dropped",
                });
            }
        }
    }
    let kept = out
        .into_iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p)))
        .collect();
    Ok((kept, records))
}

/// A matched primitive under the matching's distance.
struct MatchedDistance {
    state: State,
    gauge: Gauge,
    first_order: bool,
}

impl Signed for MatchedDistance {
    fn dilated_box(&self, margin: f64) -> ([f64; 3], [f64; 3]) {
        self.state.dilated_box(margin)
    }
    fn distances(&self, points: &[[f64; 3]], out: &mut [f64]) {
        self.state.distances(&self.gauge, points, self.first_order, out);
    }
}

/// The import's stray rule ([`ImportOptions::strays`]): [`fix_strays`] per
/// part, against the part's grid, the parts in parallel. Record indices are
/// into the primitives as the stage found them.
pub(crate) fn strays(state: &mut super::state::State, opts: &ImportOptions) -> Result<()> {
    let Some(bound) = opts.strays else {
        return Ok(());
    };
    let ranges = state.part_ranges();
    let records = state.replace_per_part(|part, prims, grid| {
        let (kept, mut records) = fix_strays(prims, grid, &opts.matching, bound)?;
        for r in &mut records {
            r.index += ranges[part].start;
        }
        Ok((kept, records))
    })?;
    state.strays = records.into_iter().flatten().collect();
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::PrimType;

    #[test]
    fn a_duplicate_is_dropped_and_distinct_parts_stay() {
        let cube = |t: [f32; 3], r: [f32; 3]| Primitive::new(PrimType::Cuboid, [0.5; 3], [0.1, 0.1], t, r).unwrap();
        // The same cube twice (once turned a quarter about z) and a separate one.
        let prims = [
            cube([0.0; 3], [0.0; 3]),
            cube([0.0; 3], [0.0, 0.0, std::f32::consts::FRAC_PI_2]),
            cube([3.0, 0.0, 0.0], [0.0; 3]),
        ];
        assert_eq!(prune_redundant(&prims, 0.02), vec![0, 2]);
        // A small box half inside a big one: half of it is its own, so it
        // stays below a 50 % threshold and goes above it.
        let small = Primitive::new(PrimType::Cuboid, [0.2; 3], [0.1, 0.1], [0.5, 0.0, 0.0], [0.0; 3]).unwrap();
        assert_eq!(prune_redundant(&[prims[0], small], 0.4), vec![0, 1]);
        assert_eq!(prune_redundant(&[prims[0], small], 0.6), vec![0]);
        // A sliver along the big box's face, 95 % inside it, goes at 10 %.
        let sliver = Primitive::new(
            PrimType::Cuboid,
            [0.45, 0.05, 0.05],
            [0.1, 0.1],
            [0.0, 0.455, 0.0],
            [0.0; 3],
        )
        .unwrap();
        assert_eq!(prune_redundant(&[prims[0], sliver], 0.1), vec![0]);
    }

    /// The exact signed distance at `p` of the axis-aligned box (centre,
    /// half sizes).
    pub(crate) fn box_sdf(p: [f64; 3], (c, e): ([f64; 3], [f64; 3])) -> f64 {
        let q = [0, 1, 2].map(|k| (p[k] - c[k]).abs() - e[k]);
        let out = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        out + q[0].max(q[1]).max(q[2]).min(0.0)
    }

    /// The exact TSDF of a union of axis-aligned boxes (centre, half sizes)
    /// on an n³ grid over [−1, 1]³, truncated at two voxels.
    pub(crate) fn boxes_tsdf(n: usize, boxes: &[([f64; 3], [f64; 3])]) -> Tsdf {
        crate::testing::grid_from(n, 2.0, |p| {
            boxes.iter().map(|b| box_sdf(p, *b)).fold(f64::INFINITY, f64::min)
        })
    }

    pub(crate) fn cuboid(c: [f32; 3], e: [f32; 3]) -> Primitive {
        Primitive::new(PrimType::Cuboid, e, [0.1, 0.1], c, [0.0; 3]).unwrap()
    }

    /// A cuboid whose +x face reaches 1.5 voxels out of the box it was
    /// fitted to (within the TSDF's truncation of two voxels) has that face
    /// drawn back in under a one-voxel depth bound; the other five stay.
    #[test]
    fn a_face_reaching_out_is_drawn_in_and_the_others_stay() {
        let grid = boxes_tsdf(41, &[([0.0; 3], [0.5, 0.4, 0.3])]);
        let h = grid.spacing() as f32;
        let p = cuboid([0.75 * h, 0.0, 0.0], [0.5 + 0.75 * h, 0.4, 0.3]);
        let bound = StrayBound {
            outside_share: 0.1,
            depth: 1.0,
        };
        assert!(!bound.allows(&measure_stray(&p, &grid)));
        let (q, m) = faces_drawn_in(&p, &grid, bound).unwrap().unwrap();
        assert!(bound.allows(&m), "{m:?}");
        let (t, s) = (q.translation(), q.size());
        assert!((t[0] - s[0] + 0.5).abs() < 1e-5, "the −x face moved: {q:?}");
        assert!(t[0] + s[0] < 0.5 + 1.5 * h - 0.5 * h, "the +x face: {q:?}");
        assert_eq!((s[1], s[2], t[1], t[2]), (0.4, 0.3, 0.0, 0.0), "{q:?}");
    }

    #[test]
    fn evidence_drops_a_cap_outside_the_surface_and_keeps_real_parts() {
        let body = ([0.0, 0.0, 0.0], [0.5, 0.3, 0.3]);
        let grid = boxes_tsdf(41, &[body]);
        let fit = cuboid([0.0; 3], [0.5, 0.3, 0.3]);
        // A flat cap over the top face, two thirds inside and one third
        // above it: only a tenth of the cap is its own, but that tenth is
        // where the data says empty space.
        let cap = cuboid([0.0, 0.0, 0.3], [0.3, 0.2, 0.06]);
        assert_eq!(prune_by_evidence(&[fit, cap], &grid, true, 0.0), vec![1]);
        assert_eq!(prune_by_evidence(&[cap, fit], &grid, false, 0.0), vec![0]);
        // An exact duplicate changes nothing: the later copy goes.
        assert_eq!(prune_by_evidence(&[fit, fit], &grid, true, 0.0), vec![1]);

        // Two real boxes both stay, however small the second.
        let small = ([0.7, 0.7, 0.7], [0.1, 0.1, 0.1]);
        let grid = boxes_tsdf(41, &[body, small]);
        let parts = [fit, cuboid([0.7; 3], [0.1; 3])];
        assert!(prune_by_evidence(&parts, &grid, true, 0.0).is_empty());

        // A plate thinner than a voxel (0.02 thick between grid planes 0.05
        // apart): no grid point lies inside it, yet the TSDF near it is small, so
        // removing it raises the misfit and it stays.
        let plate = ([0.0, 0.0, 0.625], [0.6, 0.6, 0.01]);
        let grid = boxes_tsdf(41, &[body, plate]);
        let parts = [fit, cuboid([0.0, 0.0, 0.625], [0.6, 0.6, 0.01])];
        let n = grid.n();
        let inside = (0..n * n * n)
            .filter(|i| parts[1].contains(grid.point(i / (n * n), i / n % n, i % n)))
            .count();
        assert_eq!(inside, 0, "the plate must fall between grid points");
        assert!(prune_by_evidence(&parts, &grid, true, 0.0).is_empty());
        // With a budget of many times the misfit even a real part may go
        // (the body fitted a little short, so that the misfit is not zero).
        let parts = [cuboid([0.0; 3], [0.48, 0.3, 0.3]), parts[1]];
        assert!(prune_by_evidence(&parts, &grid, true, 0.0).is_empty());
        assert_eq!(prune_by_evidence(&parts, &grid, true, 1e3).len(), 1);
    }
}
