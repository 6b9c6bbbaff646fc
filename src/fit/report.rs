//! [`FitReport`]: what [`fit`](super::fit) did, serializable to JSON.

use super::em::RegionFit;
use super::options::FitOptions;
use super::region::Region;

/// Statistics of one fit: settings, rounds, regions, timing.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FitReport {
    /// The settings used.
    pub settings: FitOptions,
    /// Grid points per axis.
    pub grid_n: usize,
    /// Truncation, normalized units.
    pub truncation: f64,
    /// Grid spacing, normalized units.
    pub spacing: f64,
    /// ROI padding, voxels.
    pub padding: usize,
    /// Smallest region considered, voxels.
    pub min_region_voxels: usize,
    /// One entry per marching round that found regions.
    pub rounds: Vec<RoundReport>,
    /// Why marching stopped: `threshold`, `no_region`, `all_masked` or `max_rounds`.
    pub stop_reason: String,
    /// Primitives accepted before pruning.
    pub accepted: usize,
    /// Indices (in acceptance order) of the primitives pruning removed.
    pub pruned: Vec<usize>,
    /// Primitives in the output.
    pub primitives: usize,
    /// Wall time of the marching loop, milliseconds.
    pub fit_millis: f64,
    /// Wall time including pruning and conversion, milliseconds.
    pub total_millis: f64,
    /// Rayon threads available.
    pub threads: usize,
}

/// One marching round.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RoundReport {
    /// Round counter (from 1, MP `numDivision`).
    pub round: u32,
    /// Threshold level k (τ = ratioᵏ·min).
    pub level: u32,
    /// The threshold τ, normalized units.
    pub threshold: f64,
    /// The regions fitted, in region order.
    pub regions: Vec<RegionReport>,
    /// Regions below [`FitOptions::min_fit_voxels`], masked without a fit.
    pub skipped: usize,
    /// Wall time of the round, milliseconds.
    pub millis: f64,
}

/// One region's fit.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RegionReport {
    /// Voxels in the region.
    pub voxels: usize,
    /// Final ROI, inclusive voxel index box (lo, hi).
    pub roi: [[usize; 3]; 2],
    /// ROI growths (refits from scratch).
    pub roi_growths: u32,
    /// EM rounds of the last fit.
    pub em_iterations: u32,
    /// Switch steps tried / accepted.
    pub switches: [u32; 2],
    /// Active voxels in the last E-step.
    pub active_voxels: usize,
    /// Average cost of the last M-step.
    pub cost: f64,
    /// Voxels inside the primitive that are inside the shape (or masked) / outside it.
    pub inside_outside: [usize; 2],
    /// Share of the primitive's inside that lies outside the shape.
    pub outside_share: f64,
    /// Whether the primitive was accepted.
    pub accepted: bool,
    /// Whether the ε2 dual replaced the fit (canonicalization).
    pub dual_canonicalized: bool,
}

impl RegionReport {
    pub(crate) fn new(r: &Region, f: &RegionFit, share: f64, accepted: bool) -> RegionReport {
        RegionReport {
            voxels: r.voxels.len(),
            roi: [f.roi.lo, f.roi.hi],
            roi_growths: f.roi_growths,
            em_iterations: f.em_iterations,
            switches: [f.switches, f.switch_accepted],
            active_voxels: f.active,
            cost: f.cost,
            inside_outside: [f.counts[0], f.counts[1]],
            outside_share: share,
            accepted,
            dual_canonicalized: f.dual_canonicalized,
        }
    }
}
