//! Pruning of redundant primitives: drop, one at a time, the primitive with the
//! smallest share of volume that no other remaining primitive covers, while that
//! share is below a threshold (MP has no such step; DESIGN §6 "No pruning").

use super::sq::Sq;
use rayon::prelude::*;

/// Lattice points per axis in each primitive's local box.
const LATTICE: usize = 16;

/// Removes redundant primitives from `sqs` in place; returns the removed
/// indices (into the original order), in removal order.
pub(crate) fn prune(sqs: &mut Vec<Sq>, threshold: f64) -> Vec<usize> {
    let k = sqs.len();
    // For each primitive, its inside lattice samples, each with the list of
    // other primitives covering it.
    let covers: Vec<Vec<Vec<u32>>> = (0..k)
        .into_par_iter()
        .map(|i| {
            let s = &sqs[i];
            let mut out = Vec::new();
            for a in 0..LATTICE {
                for b in 0..LATTICE {
                    for c in 0..LATTICE {
                        let f = |j: usize| -1.0 + (2 * j + 1) as f64 / LATTICE as f64;
                        let local = [f(a) * s.size[0], f(b) * s.size[1], f(c) * s.size[2]];
                        if s.gauge_local(local) >= 1.0 {
                            continue;
                        }
                        let mut p = s.t;
                        for (row, pr) in p.iter_mut().enumerate() {
                            *pr += s.r[row][0] * local[0] + s.r[row][1] * local[1] + s.r[row][2] * local[2];
                        }
                        let by: Vec<u32> = (0..k)
                            .filter(|&j| j != i && sqs[j].gauge_local(sqs[j].to_local(p)) < 1.0)
                            .map(|j| j as u32)
                            .collect();
                        out.push(by);
                    }
                }
            }
            out
        })
        .collect();
    let mut alive = vec![true; k];
    let mut removed = Vec::new();
    loop {
        let mut worst: Option<(f64, usize)> = None;
        for i in (0..k).filter(|&i| alive[i]) {
            let total = covers[i].len();
            let unique = covers[i]
                .iter()
                .filter(|by| by.iter().all(|&j| !alive[j as usize]))
                .count();
            let share = if total == 0 { 0.0 } else { unique as f64 / total as f64 };
            if worst.is_none_or(|(w, _)| share < w) {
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
    retain_alive(sqs, &alive);
    removed
}

/// Greedy pruning by occupancy: while removing some primitive keeps the voxel
/// IoU between the union and the grid's interior ({TSDF ≤ 0}) within
/// `tolerance` of the IoU before pruning (a total budget, not per step),
/// remove the one whose removal leaves the highest IoU. Catches
/// duplicates of one part (a poor local minimum beside a good fit) that the
/// unique-volume test keeps because each covers some volume alone.
pub(crate) fn prune_by_occupancy(
    sqs: &mut Vec<Sq>,
    values: &[f32],
    n: usize,
    lo: f64,
    spacing: f64,
    tolerance: f64,
) -> Vec<usize> {
    let k = sqs.len();
    if k < 2 {
        return Vec::new();
    }
    // Voxels covered by each primitive (within its bounding box).
    let covered: Vec<Vec<usize>> = sqs
        .par_iter()
        .map(|s| {
            let mut out = Vec::new();
            let mut blo = [0usize; 3];
            let mut bhi = [0usize; 3];
            for j in 0..3 {
                let ext: f64 = (0..3).map(|i| s.r[j][i].abs() * s.size[i]).sum();
                let a = ((s.t[j] - ext - lo) / spacing).floor().max(0.0);
                let b = ((s.t[j] + ext - lo) / spacing).ceil().max(0.0);
                blo[j] = (a as usize).min(n - 1);
                bhi[j] = (b as usize).min(n - 1);
            }
            for ix in blo[0]..=bhi[0] {
                for iy in blo[1]..=bhi[1] {
                    for iz in blo[2]..=bhi[2] {
                        let p = [
                            lo + ix as f64 * spacing,
                            lo + iy as f64 * spacing,
                            lo + iz as f64 * spacing,
                        ];
                        if s.gauge_local(s.to_local(p)) < 1.0 {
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
    let inside_total = values.iter().filter(|v| **v <= 0.0).count() as f64;
    let mut inter = 0f64;
    let mut union = inside_total;
    for (v, &c) in count.iter().enumerate() {
        if c > 0 {
            if values[v] <= 0.0 {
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
                    if values[v] <= 0.0 {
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
    retain_alive(sqs, &alive);
    removed
}

/// Keeps the entries of `sqs` whose `alive` flag is set, in order.
fn retain_alive(sqs: &mut Vec<Sq>, alive: &[bool]) {
    let mut idx = 0;
    sqs.retain(|_| {
        let keep = alive[idx];
        idx += 1;
        keep
    });
}
