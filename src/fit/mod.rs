//! Superquadric fitting on a TSDF: Marching-Primitives (docs/design.md §6), faster
//! and with optional improvements.
//!
//! [`fit`] runs the marching loop on a [`Tsdf`]: threshold the unexplained
//! voxels at decreasing levels, take the 26-connected components, fit one
//! superquadric per component (EM over inlier weights, bounded
//! Levenberg–Marquardt with analytic Jacobians, MP's switch step), accept or
//! reject it, mask what it explains, repeat. Regions of a round are fitted in
//! parallel against the same masked state and merged in region order, so the
//! output does not depend on the thread count.
//!
//! [`FitOptions::MP`] reproduces the released algorithm; [`FitOptions::DEFAULT`]
//! adds pruning of redundant primitives and canonical parameters.
//!
//! # Example
//! ```
//! use prim::fit::{fit, FitOptions};
//! use prim::sdf::{Normalization, Tsdf};
//! # fn main() -> Result<(), prim::Error> {
//! // A sphere of radius 0.5 on a coarse 40³ grid.
//! let n = 40;
//! let h = 2.0 / (n - 1) as f64;
//! let trunc = 1.2 * h;
//! let mut values = Vec::new();
//! for ix in 0..n {
//!     for iy in 0..n {
//!         for iz in 0..n {
//!             let p = [ix, iy, iz].map(|i| -1.0 + i as f64 * h);
//!             let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
//!             values.push((r - 0.5).clamp(-trunc, trunc) as f32);
//!         }
//!     }
//! }
//! let grid = Tsdf::new(n, -1.0, 1.0, trunc, Normalization::IDENTITY, values)?;
//! let result = fit(&grid, &FitOptions::DEFAULT)?;
//! assert_eq!(result.primitives.len(), 1);
//! let a = result.primitives[0].size()[0];
//! assert!((a - 0.5).abs() < 0.05);
//! # Ok(())
//! # }
//! ```

mod canon;
mod em;
mod lm;
mod options;
pub(crate) mod prune;
pub(crate) mod region;
mod report;
pub(crate) mod sq;

pub(crate) use em::voxel_hash;
pub use options::{Distance, FitMode, FitOptions, Init, ScaleLimit, Sigma2Init};
pub(crate) use region::symmetric_eigen;
pub use report::{FitReport, RegionReport, RoundReport};

use crate::error::{Error, Result};
use crate::model::{euler_from_matrix, PrimType, Primitive, EPS_MAX, EPS_MIN};
use crate::sdf::Tsdf;
use em::GridView;
use rayon::prelude::*;
use sq::Sq;
use std::time::Instant;

/// The result of [`fit`]: the primitives (type 0, in the input mesh's
/// coordinates) and a report of what happened.
#[derive(Debug, Clone)]
pub struct Fit {
    /// Accepted superquadrics in acceptance order, after pruning.
    pub primitives: Vec<Primitive>,
    /// Per-round and per-region statistics, timing and settings.
    pub report: FitReport,
}

/// Fits superquadrics to a TSDF (docs/design.md §6).
///
/// The grid's values are signed distances in normalized units (negative
/// inside); its [`Normalization`](crate::sdf::Normalization) is undone on the
/// output, so primitives come out in the input mesh's coordinates.
pub fn fit(grid: &Tsdf, opts: &FitOptions) -> Result<Fit> {
    opts.validate()?;
    let t0 = Instant::now();
    let n = grid.n();
    let trunc = grid.truncation();
    let spacing = grid.spacing();
    let pad = (opts.padding_factor * trunc / spacing).ceil().max(0.0) as usize;
    let min_voxels = n.div_ceil(opts.min_region_divisor as usize).max(1);
    let mut values: Vec<f32> = grid.values().to_vec();
    if values.iter().any(|v| v.is_infinite()) {
        return Err(Error::parameter("grid", "TSDF holds infinite values"));
    }
    let ratios: Vec<f64> = (0..opts.threshold_levels)
        .map(|k| opts.threshold_ratio.powi(k as i32))
        .collect();
    let mut fitted: Vec<(Sq, usize)> = Vec::new();
    let mut rounds = Vec::new();
    let mut pointer = 0usize;
    let mut found = 1usize;
    let mut counter = 1u32;
    let mut stop_reason = "max_rounds";
    let mut least = region::LeastValue::new(&values);
    while counter < opts.max_rounds {
        if pointer != 0 && found != 0 {
            pointer = 0;
        }
        let min = least.get(&values) as f64;
        if !min.is_finite() {
            stop_reason = "all_masked";
            break;
        }
        let tau = ratios[pointer] * min;
        if tau > -trunc * opts.stop_ratio {
            stop_reason = "threshold";
            break;
        }
        let round_start = Instant::now();
        let regions = region::components(&values, n, tau, min_voxels);
        found = regions.len();
        if found == 0 {
            if pointer + 1 < ratios.len() {
                pointer += 1;
                continue;
            }
            stop_reason = "no_region";
            break;
        }
        let view = GridView {
            n,
            lo: grid.lo(),
            spacing,
            trunc,
            values: &values,
            single: opts.single_precision,
        };
        // Regions too small to fit are masked as rejected ones are.
        let (regions, small): (Vec<region::Region>, Vec<region::Region>) =
            regions.into_iter().partition(|r| r.voxels.len() >= opts.min_fit_voxels);
        let fits: Vec<em::RegionFit> = regions
            .par_iter()
            .map(|r| em::fit_region(&view, r, tau, pad, min_voxels, opts))
            .collect();
        let mut round = RoundReport {
            round: counter,
            level: pointer as u32,
            threshold: tau,
            regions: Vec::new(),
            skipped: small.len(),
            millis: 0.0,
        };
        // Accept or reject in region order; every fit saw the same state.
        let mut mask: Vec<usize> = Vec::new();
        for (r, f) in regions.iter().zip(&fits) {
            let (accepted, share) = em::acceptance(f.counts, min_voxels, opts);
            if accepted {
                mask.extend_from_slice(&f.occupied);
                fitted.push((f.sq, rounds.len()));
            } else {
                mask.extend_from_slice(&r.voxels);
            }
            round.regions.push(RegionReport::new(r, f, share, accepted));
        }
        for r in &small {
            mask.extend_from_slice(&r.voxels);
        }
        for i in mask {
            values[i] = f32::NAN;
        }
        round.millis = round_start.elapsed().as_secs_f64() * 1e3;
        rounds.push(round);
        counter += 1;
    }
    let fit_millis = t0.elapsed().as_secs_f64() * 1e3;
    let before_prune = fitted.len();
    let mut sqs: Vec<Sq> = fitted.iter().map(|f| f.0).collect();
    // Indices into the acceptance order of what each prune removes.
    let mut order: Vec<usize> = (0..sqs.len()).collect();
    let mut pruned = Vec::new();
    if opts.prune_unique_volume > 0.0 {
        let removed = prune::prune_unique(&sqs, opts.prune_unique_volume, false);
        pruned.extend(removed.iter().map(|&i| order[i]));
        prune::remove_indices(&mut sqs, &removed);
        prune::remove_indices(&mut order, &removed);
    }
    if let Some(tol) = opts.prune_iou_tolerance {
        let removed = prune::prune_by_occupancy(&sqs, grid.values(), n, grid.lo(), spacing, tol);
        pruned.extend(removed.iter().map(|&i| order[i]));
        prune::remove_indices(&mut sqs, &removed);
        prune::remove_indices(&mut order, &removed);
    }
    if let Some(tol) = opts.prune_evidence {
        let taubin = opts.distance == Distance::Taubin;
        let single = opts.single_precision;
        let items: Vec<prune::SqDistance> = sqs.iter().map(|&sq| prune::SqDistance { sq, taubin, single }).collect();
        let removed = prune::prune_by_evidence(&items, grid, tol);
        pruned.extend(removed.iter().map(|&i| order[i]));
        prune::remove_indices(&mut sqs, &removed);
    }
    if opts.canonicalize {
        for s in &mut sqs {
            *s = canon::canonical_pose(s);
        }
    }
    let primitives = sqs.iter().map(|s| to_primitive(s, grid)).collect::<Result<Vec<_>>>()?;
    let report = FitReport {
        settings: *opts,
        grid_n: n,
        truncation: trunc,
        spacing,
        padding: pad,
        min_region_voxels: min_voxels,
        rounds,
        stop_reason: stop_reason.to_string(),
        accepted: before_prune,
        pruned,
        primitives: primitives.len(),
        fit_millis,
        total_millis: t0.elapsed().as_secs_f64() * 1e3,
        threads: rayon::current_num_threads(),
    };
    Ok(Fit { primitives, report })
}

/// A fitted superquadric in the input mesh's coordinates: a, b, c and T scaled
/// by 1/scale, T moved back by the centre; Euler angles from R.
fn to_primitive(s: &Sq, grid: &Tsdf) -> Result<Primitive> {
    let norm = grid.normalization();
    let size = s.size.map(|v| (v / norm.scale) as f32);
    let t = norm.inverse(s.t).map(|v| v as f32);
    let rot = euler_from_matrix(&s.r).map(|v| v as f32);
    let eps = s.eps.map(|e| (e as f32).clamp(EPS_MIN, EPS_MAX));
    Primitive::new(PrimType::Superquadric, size, eps, t, rot)
        .map_err(|e| Error::internal(format!("fitted primitive failed validation: {e}")))
}
