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
use super::options::ImportOptions;
use crate::error::Result;
use crate::fit::prune::{prune_by_evidence as evidence, prune_unique, Signed};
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
    let items: Vec<MatchedDistance> = prims
        .iter()
        .map(|p| {
            let state = State::from_primitive(p);
            MatchedDistance {
                gauge: state.gauge(),
                state,
                first_order,
            }
        })
        .collect();
    evidence(&items, grid, tolerance)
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
        let sd = |p: [f64; 3], (c, e): ([f64; 3], [f64; 3])| {
            let q = [0, 1, 2].map(|k| (p[k] - c[k]).abs() - e[k]);
            let out = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
            out + q[0].max(q[1]).max(q[2]).min(0.0)
        };
        crate::testing::grid_from(n, 2.0, |p| {
            boxes.iter().map(|b| sd(p, *b)).fold(f64::INFINITY, f64::min)
        })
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
