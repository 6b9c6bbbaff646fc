//! Redundancy pruning after matching: two superquadrics that the fit kept
//! because each covered a little volume alone (a rounded and a sharp copy of
//! one box, say) can become the same primitive once both are refitted under
//! the exact gauge. Drop, one at a time, the primitive with the smallest share
//! of its own volume that no other remaining primitive covers, while it is
//! below the threshold: the rule the fit applies to raw superquadrics
//! (`fit::prune`, the same code), here with the matched types' exact inside tests.

use crate::fit::prune::prune_unique;
use crate::model::Primitive;

/// Indices of `prims` to keep (ascending) after pruning every primitive
/// whose share of its own volume that no other covers falls below
/// `threshold`; at least one is kept.
pub fn prune_redundant(prims: &[Primitive], threshold: f64) -> Vec<usize> {
    let removed = prune_unique(prims, threshold, false);
    (0..prims.len()).filter(|i| !removed.contains(i)).collect()
}

#[cfg(test)]
mod tests {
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
}
