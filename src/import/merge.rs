//! Merge (issue 16 §2): after matching, replace two overlapping or touching
//! primitives by one refitted primitive of any type when the union's misfit
//! to the TSDF rises by no more than a tolerance.
//!
//! How: the measure is the evidence prune's (`fit::prune`): the misfit
//! Σ (clip(d∪, ±τ) − clip(TSDF, ±τ))² over the grid voxels, d∪ the union's
//! distance under the matching's distance, and the tolerance a share of
//! the misfit before merging, a total budget as the prune's. A pair is a
//! candidate when some voxel lies within one voxel of both. Its merged
//! primitive starts on the inertia ellipsoid of the pair's volume (lattice
//! samples of both, weighted by volume) as a cuboid, a superellipsoid and a
//! superelliptic cylinder along each principal axis, and each start is
//! refitted against the union of the other primitives (held fixed) on the
//! voxels near the pair; the one with the lowest misfit is the pair's
//! merge. Greedy: the merge that raises the misfit least is made while it
//! fits in the budget, the pairs whose voxels it changed are evaluated
//! again, and it stops when no merge fits.
//!
//! Every evaluation is independent of the others and of the thread count;
//! ties go to the lower pair of indices, so the result is deterministic.

use super::matching::{refit_in_union, MatchOptions, State, Union};
use super::options::ImportOptions;
use super::prune::union_misfit;
use crate::error::Result;
use crate::fit::prune::boxes_meet;
use crate::fit::region::symmetric_eigen;
use crate::model::{PrimType, Primitive};
use crate::sdf::Tsdf;
use rayon::prelude::*;

/// Lattice points per axis of a primitive's samples for the merged start.
const LATTICE: usize = 12;

/// An axis-aligned world box (lower, upper corner).
type WorldBox = ([f64; 3], [f64; 3]);

fn hull(a: &WorldBox, b: &WorldBox) -> WorldBox {
    (
        [0, 1, 2].map(|k| a.0[k].min(b.0[k])),
        [0, 1, 2].map(|k| a.1[k].max(b.1[k])),
    )
}

/// The evaluated merge of one pair.
#[derive(Clone)]
struct Eval {
    /// The misfit's rise (may be negative: the merge fits better).
    rise: f64,
    merged: State,
    /// The voxels the evaluation read (the pair's boxes dilated by τ).
    region: WorldBox,
}

/// Volume-weighted lattice samples inside a primitive: (point, weight).
fn samples(p: &Primitive) -> Vec<([f64; 3], f64)> {
    let pose = p.pose();
    let s = p.size().map(f64::from);
    let f = |j: usize| -1.0 + (2 * j + 1) as f64 / LATTICE as f64;
    let mut pts = Vec::new();
    for a in 0..LATTICE {
        for b in 0..LATTICE {
            for c in 0..LATTICE {
                let q = [f(a) * s[0], f(b) * s[1], f(c) * s[2]];
                if p.gauge_local(q) < 1.0 {
                    pts.push([0, 1, 2].map(|i| pose.t[i] + (0..3).map(|j| pose.r[i][j] * q[j]).sum::<f64>()));
                }
            }
        }
    }
    let w = p.volume() / pts.len().max(1) as f64;
    pts.into_iter().map(|q| (q, w)).collect()
}

/// The starts of a merged primitive: the inertia ellipsoid of both
/// primitives' volume as each candidate type.
fn starts(a: &Primitive, b: &Primitive) -> Vec<State> {
    let mut pts = samples(a);
    pts.extend(samples(b));
    let total: f64 = pts.iter().map(|p| p.1).sum();
    if pts.is_empty() || total.is_nan() || total <= 0.0 {
        return Vec::new();
    }
    let mut c = [0.0; 3];
    for (p, w) in &pts {
        for k in 0..3 {
            c[k] += w * p[k] / total;
        }
    }
    let mut cov = [[0.0; 3]; 3];
    for (p, w) in &pts {
        let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += w * d[i] * d[j] / total;
            }
        }
    }
    let (axes, var) = symmetric_eigen(cov);
    let var = var.map(|v| v.max(1e-12));
    // Semi-axes from the variance along each axis: a box's half-width is
    // √(3λ), an ellipsoid's √(5λ), a disc's radius √(4λ).
    let sized = |kind: PrimType, eps: [f64; 2], f: [f64; 3], r: [[f64; 3]; 3]| State {
        kind,
        size: [0, 1, 2].map(|k| (f[k] * var_in(&axes, &r, &var, k)).sqrt()),
        eps,
        r,
        t: c,
    };
    let mut out = vec![
        sized(PrimType::Cuboid, [0.1, 0.1], [3.0; 3], axes),
        sized(PrimType::Superellipsoid, [1.0, 1.0], [5.0; 3], axes),
    ];
    // A cylinder along the principal axis whose variance differs most from
    // the other two (the axes turned so that it is z).
    let log = var.map(f64::ln);
    let distinct = |z: usize| (2.0 * log[z] - log[(z + 1) % 3] - log[(z + 2) % 3]).abs();
    let z = (0..3).fold(0, |b, z| if distinct(z) > distinct(b) { z } else { b });
    {
        let (x, y) = ((z + 1) % 3, (z + 2) % 3);
        let r = [0, 1, 2].map(|i| [axes[i][x], axes[i][y], axes[i][z]]);
        out.push(sized(PrimType::SuperellipticCylinder, [0.1, 1.0], [4.0, 4.0, 3.0], r));
    }
    out
}

/// The variance along column `k` of `r`, which is one of the columns of
/// `axes` (with variances `var`).
fn var_in(axes: &[[f64; 3]; 3], r: &[[f64; 3]; 3], var: &[f64; 3], k: usize) -> f64 {
    (0..3)
        .map(|j| {
            let dot: f64 = (0..3).map(|i| axes[i][j] * r[i][k]).sum();
            dot * dot * var[j]
        })
        .sum()
}

/// The grid voxels of a world box with finite TSDF: points and values.
fn voxels(grid: &Tsdf, region: &WorldBox) -> (Vec<[f64; 3]>, Vec<f64>) {
    let [bx, by, bz] = grid.index_box(region.0, region.1);
    let (mut pts, mut sdf) = (Vec::new(), Vec::new());
    for ix in bx.0..=bx.1 {
        for iy in by.0..=by.1 {
            for iz in bz.0..=bz.1 {
                let v = grid.get(ix, iy, iz) as f64;
                if v.is_finite() {
                    pts.push(grid.point(ix, iy, iz));
                    sdf.push(v);
                }
            }
        }
    }
    (pts, sdf)
}

/// Σ (clip(min(d, other), ±τ) − clip(s, ±τ))².
fn misfit(d: impl Iterator<Item = f64>, sdf: &[f64], trunc: f64) -> f64 {
    d.zip(sdf)
        .map(|(d, &s)| {
            let r = d.clamp(-trunc, trunc) - s.clamp(-trunc, trunc);
            r * r
        })
        .sum()
}

/// Evaluates merging slots `i` and `j` of `union` (the slots in `skip` are
/// gone): `None` when they neither touch nor overlap or no start refits.
fn evaluate(union: &Union, i: usize, j: usize, skip: &[usize], grid: &Tsdf, opts: &MatchOptions) -> Option<Eval> {
    let trunc = grid.truncation();
    let spacing = grid.spacing();
    let (si, sj) = (&union.states[i], &union.states[j]);
    let region = hull(&si.dilated_box(trunc), &sj.dilated_box(trunc));
    let (points, sdf, scale) = thinned(voxels(grid, &region));
    if points.is_empty() {
        return None;
    }
    let mut di = vec![0.0; points.len()];
    let mut dj = vec![0.0; points.len()];
    si.distances(&si.gauge(), &points, opts.first_order, &mut di);
    sj.distances(&sj.gauge(), &points, opts.first_order, &mut dj);
    if !di.iter().zip(&dj).any(|(a, b)| *a < spacing && *b < spacing) {
        return None;
    }
    let mut gone = skip.to_vec();
    gone.extend([i, j]);
    let others = union.others_distance(&points, &gone, opts.first_order);
    let before = misfit((0..points.len()).map(|k| others[k].min(di[k]).min(dj[k])), &sdf, trunc);
    // The refit sees an even thinning of the region's voxels (the
    // measure below sees them all).
    let cap = opts.max_samples;
    let pick: Vec<usize> = if points.len() > cap {
        (0..cap).map(|k| k * points.len() / cap).collect()
    } else {
        (0..points.len()).collect()
    };
    let (pp, ps, po): (Vec<[f64; 3]>, Vec<f64>, Vec<f64>) = (
        pick.iter().map(|&k| points[k]).collect(),
        pick.iter().map(|&k| sdf[k]).collect(),
        pick.iter().map(|&k| others[k]).collect(),
    );
    let (a, b) = (si.to_primitive().ok()?, sj.to_primitive().ok()?);
    let mut best: Option<(f64, State)> = None;
    let mut dm = vec![0.0; points.len()];
    for start in starts(&a, &b) {
        let Some((s, _)) = refit_in_union(start, &pp, &ps, &po, trunc, 1.0, opts.union_iterations, opts) else {
            continue;
        };
        if s.to_primitive().is_err() {
            continue;
        }
        s.distances(&s.gauge(), &points, opts.first_order, &mut dm);
        let after = misfit((0..points.len()).map(|k| others[k].min(dm[k])), &sdf, trunc);
        if best.as_ref().is_none_or(|(b, _)| after < *b) {
            best = Some((after, s));
        }
    }
    let (after, merged) = best?;
    // The merged primitive may reach beyond the pair's boxes: its own
    // voxels there count too.
    let outer = merged.dilated_box(trunc);
    let region = hull(&region, &outer);
    let (bi, bj) = (si.dilated_box(trunc), sj.dilated_box(trunc));
    Some(Eval {
        rise: (after - before) * scale + beyond(union, &gone, &merged, &region, &bi, &bj, grid, opts),
        merged,
        region,
    })
}

/// The misfit's rise on the voxels of `region` outside both pair boxes
/// (`bi`, `bj`), where only the merged primitive changes the union.
#[allow(clippy::too_many_arguments)]
fn beyond(
    union: &Union,
    gone: &[usize],
    merged: &State,
    region: &WorldBox,
    bi: &WorldBox,
    bj: &WorldBox,
    grid: &Tsdf,
    opts: &MatchOptions,
) -> f64 {
    let trunc = grid.truncation();
    let inside = |p: &[f64; 3], b: &WorldBox| (0..3).all(|k| p[k] >= b.0[k] && p[k] <= b.1[k]);
    let (all, all_sdf) = voxels(grid, region);
    let (mut points, mut sdf) = (Vec::new(), Vec::new());
    for (p, s) in all.into_iter().zip(all_sdf) {
        if !inside(&p, bi) && !inside(&p, bj) {
            points.push(p);
            sdf.push(s);
        }
    }
    let (points, sdf, scale) = thinned((points, sdf));
    if points.is_empty() {
        return 0.0;
    }
    let others = union.others_distance(&points, gone, opts.first_order);
    let mut dm = vec![0.0; points.len()];
    merged.distances(&merged.gauge(), &points, opts.first_order, &mut dm);
    let after = misfit((0..points.len()).map(|k| others[k].min(dm[k])), &sdf, trunc);
    let before = misfit(others.iter().copied(), &sdf, trunc);
    (after - before) * scale
}

/// Voxels a merge is measured on, at most this many (an even thinning;
/// the misfit is scaled back by the share kept).
const MEASURE_VOXELS: usize = 8000;

/// An even thinning of `(points, sdf)` to [`MEASURE_VOXELS`] in index
/// order, and the factor that scales a sum over it to one over all.
fn thinned((points, sdf): (Vec<[f64; 3]>, Vec<f64>)) -> (Vec<[f64; 3]>, Vec<f64>, f64) {
    let n = points.len();
    if n <= MEASURE_VOXELS {
        return (points, sdf, 1.0);
    }
    let pick = (0..MEASURE_VOXELS).map(|k| k * n / MEASURE_VOXELS);
    let (p, s) = pick.map(|k| (points[k], sdf[k])).unzip();
    (p, s, n as f64 / MEASURE_VOXELS as f64)
}

/// Candidate pairs per primitive, at most (see [`merge`]).
const MAX_PAIRS_PER_PRIMITIVE: usize = 2;

/// What the merge stage did.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct MergeReport {
    /// Merges made.
    pub merges: usize,
    /// Pair evaluations (refits of the candidate types) run.
    pub evaluated: usize,
    /// The union's misfit to the TSDF before merging.
    pub misfit: f64,
    /// The share of the misfit before merging that the merges added.
    pub used: f64,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Merges primitives (grid frame) greedily while the union's misfit to the
/// TSDF rises by at most `tolerance` of the misfit before merging (see the
/// module docs). Returns the primitives kept with their input index (a
/// merged one in the place of the first of its pair), and what was done.
pub(crate) fn merge(
    prims: &[Primitive],
    grid: &Tsdf,
    opts: &MatchOptions,
    tolerance: f64,
) -> Result<(Vec<(usize, Primitive)>, MergeReport)> {
    let t0 = std::time::Instant::now();
    let k = prims.len();
    let mut report = MergeReport::default();
    if k < 2 {
        return Ok((prims.iter().copied().enumerate().collect(), report));
    }
    let trunc = grid.truncation();
    let spacing = grid.spacing();
    let total = union_misfit(prims, grid, opts.first_order);
    report.misfit = total;
    let mut budget = tolerance * total;
    let mut union = Union::new(prims, trunc);
    let mut alive = vec![true; k];
    // Pairs whose boxes (dilated by a voxel) meet, and their evaluations.
    let near = |u: &Union, i: usize, j: usize| {
        boxes_meet(&u.states[i].dilated_box(spacing), &u.states[j].dilated_box(spacing))
    };
    let mut pairs: Vec<(usize, usize)> = (0..k)
        .flat_map(|i| (i + 1..k).map(move |j| (i, j)))
        .filter(|&(i, j)| near(&union, i, j))
        .collect();
    let run = |union: &Union, alive: &[bool], list: &[(usize, usize)]| -> Vec<Option<Eval>> {
        let skip: Vec<usize> = (0..alive.len()).filter(|&s| !alive[s]).collect();
        list.par_iter()
            .map(|&(i, j)| evaluate(union, i, j, &skip, grid, opts))
            .collect()
    };
    // The most overlapping pairs, at most MAX_PAIRS_PER_PRIMITIVE·k of
    // them (many small primitives on one part touch every neighbour).
    if pairs.len() > MAX_PAIRS_PER_PRIMITIVE * k {
        let overlap = |&(i, j): &(usize, usize)| {
            let (a, b) = (
                union.states[i].dilated_box(spacing),
                union.states[j].dilated_box(spacing),
            );
            let vol = |x: &WorldBox| (0..3).map(|q| x.1[q] - x.0[q]).product::<f64>();
            let inter: f64 = (0..3)
                .map(|q| (a.1[q].min(b.1[q]) - a.0[q].max(b.0[q])).max(0.0))
                .product();
            inter / vol(&a).min(vol(&b)).max(1e-300)
        };
        let mut scored: Vec<(f64, (usize, usize))> = pairs.iter().map(|p| (overlap(p), *p)).collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        pairs = scored
            .into_iter()
            .take(MAX_PAIRS_PER_PRIMITIVE * k)
            .map(|x| x.1)
            .collect();
        pairs.sort_unstable();
    }
    let mut evals = run(&union, &alive, &pairs);
    report.evaluated += pairs.len();
    loop {
        let pick = (0..pairs.len())
            .filter_map(|p| evals[p].as_ref().map(|e| (p, e.rise)))
            .min_by(|a, b| a.1.total_cmp(&b.1).then(pairs[a.0].cmp(&pairs[b.0])));
        let Some((p, rise)) = pick else { break };
        if rise > budget {
            break;
        }
        let (i, j) = pairs[p];
        let Some(e) = evals[p].clone() else { break };
        budget -= rise.max(0.0);
        report.used += rise.max(0.0);
        report.merges += 1;
        union.set(i, e.merged);
        alive[j] = false;
        // Drop the pairs of the gone slot; re-evaluate those of the merged
        // slot, new neighbours of it, and those whose voxels it changed.
        let changed = e.region;
        let mut keep_pairs = Vec::new();
        let mut keep_evals = Vec::new();
        let mut redo = Vec::new();
        for (q, ev) in pairs.iter().zip(evals) {
            let (a, b) = *q;
            if a == j || b == j {
                continue;
            }
            let touched = a == i || b == i || ev.as_ref().is_some_and(|ev| boxes_meet(&ev.region, &changed));
            if touched {
                redo.push(*q);
            } else {
                keep_pairs.push(*q);
                keep_evals.push(ev);
            }
        }
        for other in (0..k).filter(|&o| alive[o] && o != i) {
            let q = (i.min(other), i.max(other));
            if near(&union, i, other) && !redo.contains(&q) && !keep_pairs.contains(&q) {
                redo.push(q);
            }
        }
        redo.retain(|&(a, b)| near(&union, a, b));
        redo.sort_unstable();
        let fresh = run(&union, &alive, &redo);
        report.evaluated += redo.len();
        keep_pairs.extend(redo);
        keep_evals.extend(fresh);
        pairs = keep_pairs;
        evals = keep_evals;
    }
    if total > 0.0 {
        report.used /= total;
    }
    report.seconds = t0.elapsed().as_secs_f64();
    let mut out = Vec::new();
    for s in 0..k {
        if alive[s] {
            out.push((
                s,
                if union_state_unchanged(&union, s, &prims[s]) {
                    prims[s]
                } else {
                    union.states[s].to_primitive()?
                },
            ));
        }
    }
    Ok((out, report))
}

/// Whether slot `s` still holds the input primitive (so it is returned
/// bit for bit, not through a state round trip).
fn union_state_unchanged(union: &Union, s: usize, p: &Primitive) -> bool {
    let st = State::from_primitive(p);
    let u = &union.states[s];
    st.kind == u.kind && st.size == u.size && st.eps == u.eps && st.t == u.t && st.r == u.r
}

/// The import's merge stage ([`ImportOptions::merge_tolerance`]): [`merge`]
/// per part, against the part's grid, the parts in parallel; the reports are
/// summed (`used` weighted by each part's misfit).
pub(crate) fn run(state: &mut super::state::State, opts: &ImportOptions) -> Result<()> {
    let Some(tolerance) = opts.merge_tolerance else {
        return Ok(());
    };
    let reports = state.replace_per_part(|_, prims, grid| merge(prims, grid, &opts.matching, tolerance))?;
    let mut total = MergeReport::default();
    let mut added = 0.0;
    for r in reports {
        total.merges += r.merges;
        total.evaluated += r.evaluated;
        total.misfit += r.misfit;
        added += r.used * r.misfit;
        total.seconds += r.seconds;
    }
    total.used = if total.misfit > 0.0 { added / total.misfit } else { 0.0 };
    state.merge = total;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::import::prune::tests::{boxes_tsdf, cuboid};

    fn sorted(p: &Primitive) -> [f32; 3] {
        let mut s = p.size();
        s.sort_by(|a, b| b.total_cmp(a));
        s
    }

    /// Two halves of one box become one cuboid of the whole box; a box and
    /// a leg across its corner (an L) stay two; the result is the same
    /// every run.
    #[test]
    fn halves_of_a_box_merge_and_an_l_does_not() {
        let grid = boxes_tsdf(41, &[([0.0; 3], [0.5, 0.3, 0.3])]);
        let halves = [
            cuboid([-0.25, 0.0, 0.0], [0.25, 0.3, 0.3]),
            cuboid([0.25, 0.0, 0.0], [0.25, 0.3, 0.3]),
        ];
        let (out, report) = merge(&halves, &grid, &MatchOptions::DEFAULT, 0.02).unwrap();
        assert_eq!(out.len(), 1, "{out:?} {report:?}");
        assert_eq!(out[0].0, 0);
        assert_eq!(out[0].1.kind(), PrimType::Cuboid, "{out:?}");
        let s = sorted(&out[0].1);
        for (got, want) in s.iter().zip([0.5, 0.3, 0.3]) {
            assert!((got - want).abs() < 0.03, "{s:?}");
        }
        let again = merge(&halves, &grid, &MatchOptions::DEFAULT, 0.02).unwrap().0;
        assert_eq!(out, again);

        let seat = ([0.0, 0.0, 0.3], [0.5, 0.5, 0.06]);
        let leg = ([0.44, 0.44, -0.1], [0.06, 0.06, 0.34]);
        let grid = boxes_tsdf(41, &[seat, leg]);
        let parts = [
            cuboid([0.0, 0.0, 0.3], [0.5, 0.5, 0.06]),
            cuboid([0.44, 0.44, -0.1], [0.06, 0.06, 0.34]),
        ];
        let (out, report) = merge(&parts, &grid, &MatchOptions::DEFAULT, 0.02).unwrap();
        assert_eq!(out.len(), 2, "{out:?} {report:?}");
        assert_eq!(report.evaluated, 1);
        assert_eq!(out[0].1, parts[0]);
    }
}
