//! Redundancy pruning after matching: two superquadrics that the fit kept
//! because each covered a little volume alone (a rounded and a sharp copy of
//! one box, say) can become the same primitive once both are refitted under
//! the exact gauge. Drop, one at a time, the primitive with the smallest share
//! of volume no other remaining primitive covers, while it is below the
//! threshold — the rule the fit applies to raw superquadrics, here with the
//! matched types' exact inside tests. A primitive whose unique volume is
//! below the same fraction of the whole union's volume goes too: the slivers
//! the marching loop fits along a box's edges after the box itself.

use crate::model::Primitive;
use rayon::prelude::*;

/// Lattice points per axis in each primitive's local box.
const LATTICE: usize = 16;

/// Indices of `prims` to keep (ascending) after pruning every primitive
/// whose unique-volume share falls below `threshold`; at least one is kept.
pub fn prune_redundant(prims: &[Primitive], threshold: f64) -> Vec<usize> {
    let k = prims.len();
    // For each primitive, its inside lattice points, each with the list of
    // other primitives covering it.
    let covers: Vec<Vec<Vec<u32>>> = (0..k)
        .into_par_iter()
        .map(|i| {
            let p = &prims[i];
            let pose = p.pose();
            let s = p.size().map(|v| v as f64);
            let f = |j: usize| -1.0 + (2 * j + 1) as f64 / LATTICE as f64;
            let mut out = Vec::new();
            for a in 0..LATTICE {
                for b in 0..LATTICE {
                    for c in 0..LATTICE {
                        let local = [f(a) * s[0], f(b) * s[1], f(c) * s[2]];
                        if p.gauge_local(local) >= 1.0 {
                            continue;
                        }
                        let w = pose.to_world(local);
                        out.push(
                            (0..k)
                                .filter(|&j| j != i && prims[j].contains(w))
                                .map(|j| j as u32)
                                .collect(),
                        );
                    }
                }
            }
            out
        })
        .collect();
    // Each lattice point of primitive i stands for volume(i) / LATTICE³.
    let cell: Vec<f64> = prims
        .iter()
        .map(|p| p.volume() / (LATTICE * LATTICE * LATTICE) as f64)
        .collect();
    let mut alive = vec![true; k];
    loop {
        let unique: Vec<f64> = (0..k)
            .map(|i| {
                let n = covers[i]
                    .iter()
                    .filter(|by: &&Vec<u32>| by.iter().all(|&j| !alive[j as usize]))
                    .count();
                n as f64
            })
            .collect();
        // The union's volume: every alive primitive's points counted once,
        // by the lowest alive index that contains them.
        let union: f64 = (0..k)
            .filter(|&i| alive[i])
            .map(|i| {
                let first = covers[i]
                    .iter()
                    .filter(|by: &&Vec<u32>| by.iter().all(|&j| !alive[j as usize] || j as usize > i))
                    .count();
                first as f64 * cell[i]
            })
            .sum();
        let mut worst: Option<(f64, usize)> = None;
        for i in (0..k).filter(|&i| alive[i]) {
            let total = covers[i].len();
            let own = if total == 0 { 0.0 } else { unique[i] / total as f64 };
            let global = if union > 0.0 { unique[i] * cell[i] / union } else { 0.0 };
            let share = own.min(global);
            // Ties go to the later primitive, so the earlier (larger-region) fit survives.
            if worst.is_none_or(|(w, _)| share <= w) {
                worst = Some((share, i));
            }
        }
        match worst {
            Some((share, i)) if share < threshold && alive.iter().filter(|a| **a).count() > 1 => alive[i] = false,
            _ => break,
        }
    }
    (0..k).filter(|&i| alive[i]).collect()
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
        // A small box half inside a big one: its outside half is 0.032 of a
        // union of 1.032 (3.1 %), so it stays at 2 % ...
        let small = Primitive::new(PrimType::Cuboid, [0.2; 3], [0.1, 0.1], [0.5, 0.0, 0.0], [0.0; 3]).unwrap();
        assert_eq!(prune_redundant(&[prims[0], small], 0.02), vec![0, 1]);
        // ... and goes at 5 %, though half of it is its own.
        assert_eq!(prune_redundant(&[prims[0], small], 0.05), vec![0]);
    }
}
