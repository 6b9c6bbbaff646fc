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
//! 2. **Positives** are fitted to the hull's field and matched to the nine
//!    types, as the part itself was (`fit.rs`, `matching.rs`).
//! 3. **Negatives** are fitted and matched the same way to the carved
//!    region, the field of (inside the hull) ∧ (outside the part):
//!    `max(hull, −part)`.
//! 4. **Decision.** The difference replaces the part's union only when it has
//!    fewer primitives and its voxel IoU against the part's inside voxels is
//!    no lower than the union's less [`SubtractOptions::tolerance`]. Both
//!    IoUs are taken on every second grid point per axis with the exact
//!    inside tests (`Solid::contains`).
//!
//! The stage runs after the prunes, which reason about a union: it keeps or
//! replaces each part's final union whole. `--no-subtract` leaves it out.

use rayon::prelude::*;

use super::options::ImportOptions;
use super::pipeline::import_grid;
use super::state::{map_primitive, Placed, State};
use crate::error::{ErrorKind, Result};
use crate::model::{Primitive, Solid};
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
}

impl SubtractOptions {
    /// The defaults.
    pub const DEFAULT: SubtractOptions = SubtractOptions {
        min_primitives: 3,
        max_solidity: 0.9,
        tolerance: 0.005,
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
    /// Voxel IoU of the difference.
    pub difference_iou: f64,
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
/// vertices `points` in the grid's normalized frame.
fn hull_field(grid: &Tsdf, points: &[[f64; 3]]) -> Result<Tsdf> {
    let dirs = directions(DIRECTIONS);
    let support: Vec<f64> = dirs
        .iter()
        .map(|d| {
            points
                .iter()
                .map(|p| d[0] * p[0] + d[1] * p[1] + d[2] * p[2])
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    let n = grid.n();
    let mu = grid.truncation();
    let mut values = vec![0f32; n * n * n];
    values.par_chunks_mut(n * n).enumerate().for_each(|(ix, slab)| {
        for iy in 0..n {
            for iz in 0..n {
                let x = grid.point(ix, iy, iz);
                let s = dirs
                    .iter()
                    .zip(&support)
                    .map(|(d, h)| d[0] * x[0] + d[1] * x[1] + d[2] * x[2] - h)
                    .fold(f64::NEG_INFINITY, f64::max);
                slab[iy * n + iz] = s.clamp(-mu, mu) as f32;
            }
        }
    });
    Tsdf::new(n, grid.lo(), grid.hi(), mu, grid.normalization(), values)
}

/// Voxel IoU of `solid` against `grid`'s inside, on every second point per
/// axis.
fn voxel_iou(solid: &Solid<'_>, grid: &Tsdf) -> f64 {
    let n = grid.n();
    let (inter, union) = (0..n)
        .into_par_iter()
        .step_by(2)
        .map(|ix| {
            let (mut i, mut u) = (0u64, 0u64);
            for iy in (0..n).step_by(2) {
                for iz in (0..n).step_by(2) {
                    let a = grid.get(ix, iy, iz) < 0.0;
                    let b = solid.contains(grid.point(ix, iy, iz));
                    i += u64::from(a && b);
                    u += u64::from(a || b);
                }
            }
            (i, u)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// The primitives the import makes of `field` alone (fit, match, the
/// prunes and the union refit: [`import_grid`] without this stage), in the
/// input's coordinates; none when the fit finds nothing.
fn import_field(field: Tsdf, opts: &ImportOptions) -> Result<Vec<Primitive>> {
    let mut inner = opts.clone();
    inner.subtract = None;
    inner.max_primitives = None;
    match import_grid(field, &inner, &|_, _, _| {}) {
        Ok(import) => Ok(import.model.primitives().to_vec()),
        Err(e) if matches!(e.kind(), ErrorKind::Parameter { .. }) => Ok(Vec::new()),
        Err(e) => Err(e),
    }
}

/// The difference tried for a part (input coordinates): (positives,
/// negatives, record).
type Tried = (Vec<Primitive>, Vec<Primitive>, SubtractRecord);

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
    let hull = hull_field(grid, &points)?;
    let inside = grid.values().iter().filter(|&&v| v < 0.0).count();
    let hull_inside = hull.values().iter().filter(|&&v| v < 0.0).count();
    if hull_inside == 0 || inside as f64 > sub.max_solidity * hull_inside as f64 {
        return Ok(None);
    }
    // The hull shrunk by a voxel: where the hull's faceted surface runs
    // along the part's own (every convex face), (inside the hull) ∧
    // (outside the part) would otherwise be a sliver a fraction of a voxel
    // thick all over that face, and the fit would tile it.
    let shrink = grid.spacing() as f32;
    let mu = grid.truncation() as f32;
    let carved_values: Vec<f32> = hull
        .values()
        .iter()
        .zip(grid.values())
        .map(|(&h, &g)| (h + shrink).max(-g).clamp(-mu, mu))
        .collect();
    let carved = Tsdf::new(grid.n(), grid.lo(), grid.hi(), grid.truncation(), norm, carved_values)?;
    let positives = import_field(hull, opts)?;
    let negatives = import_field(carved, opts)?;
    let union_iou = voxel_iou(&Solid::union(union), grid);
    let all = positives
        .iter()
        .chain(&negatives)
        .map(|q| map_primitive(q, &norm, true))
        .collect::<Result<Vec<_>>>()?;
    let roles: Vec<bool> = (0..all.len()).map(|i| i >= positives.len()).collect();
    let difference_iou = if positives.is_empty() {
        0.0
    } else {
        voxel_iou(&Solid::new(&all, &roles)?, grid)
    };
    let kept = !positives.is_empty()
        && !negatives.is_empty()
        && all.len() < union.len()
        && difference_iou >= union_iou - sub.tolerance;
    let record = SubtractRecord {
        part,
        union_primitives: union.len(),
        union_iou,
        positives: positives.len(),
        negatives: negatives.len(),
        difference_iou,
        kept,
    };
    Ok(Some((positives, negatives, record)))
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
