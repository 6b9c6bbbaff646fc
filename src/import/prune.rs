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

use super::matching::State;
use crate::fit::prune::prune_unique;
use crate::model::Primitive;
use crate::sdf::Tsdf;
use rayon::prelude::*;

/// Indices of `prims` to keep (ascending) after pruning every primitive
/// whose share of its own volume that no other covers falls below
/// `threshold`; at least one is kept.
pub fn prune_redundant(prims: &[Primitive], threshold: f64) -> Vec<usize> {
    let removed = prune_unique(prims, threshold, false);
    (0..prims.len()).filter(|i| !removed.contains(i)).collect()
}

/// Evidence pruning: repeatedly drops the primitive whose removal lowers the
/// union's misfit to the TSDF the most, while some removal does not raise it
/// by more than `tolerance` (a share of the misfit before pruning, a total
/// budget); at least one primitive stays. Returns the removed indices in
/// removal order (none for more than 65 535 primitives, the index width of
/// the voxel lists).
///
/// How: the misfit is Σ (clip(d∪(x), ±τ) − TSDF(x))² over the grid voxels
/// with d∪ = min over the primitives of their signed distance (first-order
/// or radial, as the matching's refits) and τ the truncation. Each primitive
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
pub(crate) fn prune_by_evidence(prims: &[Primitive], grid: &Tsdf, first_order: bool, tolerance: f64) -> Vec<usize> {
    let k = prims.len();
    if k < 2 || k > u16::MAX as usize {
        return Vec::new();
    }
    let trunc = grid.truncation();
    // (voxel, primitive, clipped distance) for every distance below τ.
    let mut entries: Vec<(usize, u16, f32)> = (0..k)
        .into_par_iter()
        .flat_map_iter(|i| {
            let s = State::from_primitive(&prims[i]);
            let gauge = s.gauge();
            let (lo, hi) = s.dilated_box(trunc);
            let [bx, by, bz] = grid.index_box(lo, hi);
            let mut out = Vec::new();
            for ix in bx.0..=bx.1 {
                for iy in by.0..=by.1 {
                    for iz in bz.0..=bz.1 {
                        if !grid.get(ix, iy, iz).is_finite() {
                            continue;
                        }
                        let d = s.distance(&gauge, grid.point(ix, iy, iz), first_order);
                        if d < trunc {
                            out.push((grid.index(ix, iy, iz), i as u16, d.max(-trunc) as f32));
                        }
                    }
                }
            }
            out
        })
        .collect();
    entries.sort_unstable_by_key(|e| (e.0, e.1));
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

    /// The exact TSDF of a union of axis-aligned boxes (centre, half sizes)
    /// on an n³ grid over [−1, 1]³, truncated at two voxels.
    pub(crate) fn boxes_tsdf(n: usize, boxes: &[([f64; 3], [f64; 3])]) -> Tsdf {
        let h = 2.0 / (n - 1) as f64;
        let trunc = 2.0 * h;
        let sd = |p: [f64; 3], (c, e): ([f64; 3], [f64; 3])| {
            let q = [0, 1, 2].map(|k| (p[k] - c[k]).abs() - e[k]);
            let out = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
            out + q[0].max(q[1]).max(q[2]).min(0.0)
        };
        let mut values = Vec::with_capacity(n * n * n);
        for ix in 0..n {
            for iy in 0..n {
                for iz in 0..n {
                    let p = [ix, iy, iz].map(|i| -1.0 + i as f64 * h);
                    let d = boxes.iter().map(|b| sd(p, *b)).fold(f64::INFINITY, f64::min);
                    values.push(d.clamp(-trunc, trunc) as f32);
                }
            }
        }
        Tsdf::new(n, -1.0, 1.0, trunc, crate::sdf::Normalization::IDENTITY, values).unwrap()
    }

    pub(crate) fn cuboid(c: [f32; 3], e: [f32; 3]) -> Primitive {
        Primitive::new(PrimType::Cuboid, e, [0.1, 0.1], c, [0.0; 3]).unwrap()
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
