//! The TSDF grid: vertex-centred samples on linspace(lo, hi, N) per axis
//! (docs/design.md §5), plus the normalization that maps the input mesh into it.

use crate::error::{Error, Position, Result};
use crate::limits::Limits;

/// The uniform scale + translation from input coordinates to the grid's
/// normalized frame: `normalized = (p − centre) · scale`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalization {
    /// Centre of the input's bounding box, input units.
    pub centre: [f64; 3],
    /// Scale factor (normalized units per input unit).
    pub scale: f64,
}

impl Normalization {
    /// The identity map.
    pub const IDENTITY: Normalization = Normalization {
        centre: [0.0; 3],
        scale: 1.0,
    };
    /// Input → normalized.
    pub fn forward(&self, p: [f64; 3]) -> [f64; 3] {
        [
            (p[0] - self.centre[0]) * self.scale,
            (p[1] - self.centre[1]) * self.scale,
            (p[2] - self.centre[2]) * self.scale,
        ]
    }
    /// The bounding-box normalization of docs/design.md §5 for the box
    /// `lo..hi`: centre it, scale its longest edge to `longest_edge`. `None`
    /// when the box has no finite, positive extent.
    pub fn of_box(lo: [f64; 3], hi: [f64; 3], longest_edge: f64) -> Option<Normalization> {
        let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
        (extent > 0.0 && extent.is_finite()).then(|| Normalization {
            centre: [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k])),
            scale: longest_edge / extent,
        })
    }
    /// Normalized → input.
    pub fn inverse(&self, q: [f64; 3]) -> [f64; 3] {
        [
            q[0] / self.scale + self.centre[0],
            q[1] / self.scale + self.centre[1],
            q[2] / self.scale + self.centre[2],
        ]
    }
}

/// The grid parameters `prim tsdf` and `prim fuse` share, checked in one
/// place: N ≥ 2 within `max_sdf_voxels`, N³ · `bytes_per_voxel` (the caller's
/// peak working set per voxel) within `max_alloc`, a positive finite
/// truncation and longest edge, a finite non-empty range, and a fixed
/// normalization (if any) with a positive finite scale.
pub(crate) fn check_grid(
    resolution: usize,
    truncation_voxels: f64,
    longest_edge: f64,
    range: [f64; 2],
    normalization: Option<Normalization>,
    limits: &Limits,
    bytes_per_voxel: u64,
) -> Result<()> {
    let n = resolution;
    if n < 2 {
        return Err(Error::parameter(
            "resolution",
            format!("N = {n}; at least 2 points per axis"),
        ));
    }
    let voxels = (n as u64).saturating_pow(3);
    Limits::check(Position::default(), "SDF voxels", voxels, limits.max_sdf_voxels)?;
    limits.check_alloc(Position::default(), "SDF bytes", voxels, bytes_per_voxel)?;
    let k = truncation_voxels;
    if !(k.is_finite() && k > 0.0) {
        return Err(Error::parameter(
            "truncation",
            format!("{k} voxels is not positive and finite"),
        ));
    }
    let e = longest_edge;
    if !(e.is_finite() && e > 0.0) {
        return Err(Error::parameter(
            "longest_edge",
            format!("{e} is not positive and finite"),
        ));
    }
    let [lo, hi] = range;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(Error::parameter(
            "range",
            format!("[{lo}, {hi}] is not a finite, non-empty range"),
        ));
    }
    if let Some(m) = normalization {
        if !(m.scale.is_finite() && m.scale > 0.0 && m.centre.iter().all(|c| c.is_finite())) {
            return Err(Error::parameter("normalization", "scale must be positive and finite"));
        }
    }
    Ok(())
}

/// A truncated signed distance field on a cubic, vertex-centred grid.
///
/// Sample `(ix, iy, iz)` sits at `lo + i·spacing` on each axis and is stored at
/// `values[(ix·N + iy)·N + iz]` (z fastest: a C-order array indexed
/// `[ix][iy][iz]`). Values are signed distances in normalized units, negative
/// inside, clamped to `[−truncation, truncation]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Tsdf {
    n: usize,
    lo: f64,
    hi: f64,
    truncation: f64,
    normalization: Normalization,
    values: Vec<f32>,
}

impl Tsdf {
    /// Builds a grid, checking `n ≥ 2`, `lo < hi`, `truncation > 0` and `values.len() == n³`.
    pub fn new(
        n: usize,
        lo: f64,
        hi: f64,
        truncation: f64,
        normalization: Normalization,
        values: Vec<f32>,
    ) -> Result<Tsdf> {
        if n < 2 {
            return Err(Error::parameter(
                "resolution",
                format!("N = {n}; at least 2 points per axis"),
            ));
        }
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(Error::parameter(
                "range",
                format!("[{lo}, {hi}] is not a finite, non-empty range"),
            ));
        }
        if !(truncation.is_finite() && truncation > 0.0) {
            return Err(Error::parameter("truncation", format!("{truncation} is not positive")));
        }
        let scale_ok = normalization.scale.is_finite() && normalization.scale > 0.0;
        if !scale_ok || !normalization.centre.iter().all(|c| c.is_finite()) {
            return Err(Error::parameter("normalization", "scale must be positive and finite"));
        }
        let expected = n.checked_mul(n).and_then(|v| v.checked_mul(n));
        if expected != Some(values.len()) {
            return Err(Error::parameter(
                "values",
                format!("{} values for an N = {n} grid (expected N³)", values.len()),
            ));
        }
        Ok(Tsdf {
            n,
            lo,
            hi,
            truncation,
            normalization,
            values,
        })
    }
    /// Points per axis.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Lower end of the range on every axis.
    pub fn lo(&self) -> f64 {
        self.lo
    }
    /// Upper end of the range on every axis.
    pub fn hi(&self) -> f64 {
        self.hi
    }
    /// Distance between neighbouring samples: (hi − lo)/(N − 1).
    pub fn spacing(&self) -> f64 {
        (self.hi - self.lo) / (self.n - 1) as f64
    }
    /// Truncation distance, normalized units.
    pub fn truncation(&self) -> f64 {
        self.truncation
    }
    /// Input → normalized map.
    pub fn normalization(&self) -> Normalization {
        self.normalization
    }
    /// All samples, `[ix][iy][iz]` C order.
    pub fn values(&self) -> &[f32] {
        &self.values
    }
    /// Linear index of `(ix, iy, iz)`.
    #[inline]
    pub fn index(&self, ix: usize, iy: usize, iz: usize) -> usize {
        (ix * self.n + iy) * self.n + iz
    }
    /// The sample at `(ix, iy, iz)`.
    #[inline]
    pub fn get(&self, ix: usize, iy: usize, iz: usize) -> f32 {
        self.values[self.index(ix, iy, iz)]
    }
    /// Coordinate of grid index `i` on any axis.
    #[inline]
    pub fn coord(&self, i: usize) -> f64 {
        self.lo + i as f64 * self.spacing()
    }
    /// Per-axis index ranges `(first, last)` of the samples in the box
    /// `[lo, hi]` (normalized units), widened to whole samples (floor / ceil)
    /// and clamped to the grid.
    pub fn index_box(&self, lo: [f64; 3], hi: [f64; 3]) -> [(usize, usize); 3] {
        let last = (self.n - 1) as f64;
        let sp = self.spacing();
        let at = |v: f64| (v - self.lo) / sp;
        [0, 1, 2].map(|k| {
            (
                at(lo[k]).floor().clamp(0.0, last) as usize,
                at(hi[k]).ceil().clamp(0.0, last) as usize,
            )
        })
    }
    /// Position of sample `(ix, iy, iz)` in normalized units.
    #[inline]
    pub fn point(&self, ix: usize, iy: usize, iz: usize) -> [f64; 3] {
        [self.coord(ix), self.coord(iy), self.coord(iz)]
    }
}
