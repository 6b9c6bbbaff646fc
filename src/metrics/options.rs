//! [`EvalOptions`]: how many samples, which seed, which thresholds.

use crate::error::{Error, Result};
use std::borrow::Cow;

/// Options of [`evaluate`](super::evaluate), in lyon's style: start from
/// [`EvalOptions::DEFAULT`] and change fields with the `with_*` methods.
///
/// ```
/// use prim::metrics::EvalOptions;
/// let opts = EvalOptions::DEFAULT.with_points(20_000).with_seed(7);
/// assert_eq!(opts.points, 20_000);
/// assert_eq!(opts.taus(), &[0.01, 0.02, 0.05]);
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct EvalOptions {
    /// Surface samples drawn on each side (candidate and reference).
    ///
    /// Default value: [`EvalOptions::DEFAULT_POINTS`] (100,000, docs/design.md §7). Units: points.
    pub points: usize,
    /// Seed of the deterministic sample streams (see the module docs).
    ///
    /// Default value: [`EvalOptions::DEFAULT_SEED`].
    pub seed: u64,
    /// F1 thresholds τ, in frame units (the reference's longest bounding-box edge is 1).
    ///
    /// Default value: [`EvalOptions::DEFAULT_TAUS`] (0.01, 0.02, 0.05).
    taus: Cow<'static, [f64]>,
    /// Uniform points in [−0.55, 0.55]³ for the volumetric IoU.
    ///
    /// Default value: [`EvalOptions::DEFAULT_IOU_POINTS`] (100,000). Units: points.
    pub iou_points: usize,
    /// When true, every part's whole surface is sampled (the "concatenated" convention);
    /// when false, samples of a part that lie inside another part are dropped and
    /// redrawn, so the samples cover the outer surface of the union.
    ///
    /// Default value: false (outer surface of the union, docs/design.md §7).
    pub concatenated: bool,
}

impl EvalOptions {
    /// Default number of surface samples per side.
    pub const DEFAULT_POINTS: usize = 100_000;
    /// Default seed.
    pub const DEFAULT_SEED: u64 = 0;
    /// Default F1 thresholds.
    pub const DEFAULT_TAUS: &'static [f64] = &[0.01, 0.02, 0.05];
    /// Default number of IoU points.
    pub const DEFAULT_IOU_POINTS: usize = 100_000;
    /// Largest accepted number of surface samples or IoU points (memory bound:
    /// about 100 bytes per sample).
    pub const MAX_POINTS: usize = 20_000_000;
    /// Largest accepted number of F1 thresholds.
    pub const MAX_TAUS: usize = 32;

    /// The conventions of docs/design.md §7.
    pub const DEFAULT: EvalOptions = EvalOptions {
        points: Self::DEFAULT_POINTS,
        seed: Self::DEFAULT_SEED,
        taus: Cow::Borrowed(Self::DEFAULT_TAUS),
        iou_points: Self::DEFAULT_IOU_POINTS,
        concatenated: false,
    };

    /// Sets [`points`](Self::points).
    pub const fn with_points(mut self, points: usize) -> Self {
        self.points = points;
        self
    }
    /// Sets [`seed`](Self::seed).
    pub const fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// Sets [`iou_points`](Self::iou_points).
    pub const fn with_iou_points(mut self, iou_points: usize) -> Self {
        self.iou_points = iou_points;
        self
    }
    /// Sets [`concatenated`](Self::concatenated).
    pub const fn with_concatenated(mut self, concatenated: bool) -> Self {
        self.concatenated = concatenated;
        self
    }
    /// Sets the F1 thresholds (frame units). Not `const`: the list is owned.
    pub fn with_taus(mut self, taus: impl Into<Vec<f64>>) -> Self {
        self.taus = Cow::Owned(taus.into());
        self
    }
    /// The F1 thresholds, in frame units.
    pub fn taus(&self) -> &[f64] {
        &self.taus
    }

    /// Checks every value; [`evaluate`](super::evaluate) calls it first.
    /// Bad values give [`ErrorKind::Parameter`](crate::ErrorKind::Parameter).
    pub fn validate(&self) -> Result<()> {
        for (name, n) in [("points", self.points), ("iou_points", self.iou_points)] {
            if n == 0 || n > Self::MAX_POINTS {
                return Err(Error::parameter(
                    name,
                    format!("{n} is outside 1..={}", Self::MAX_POINTS),
                ));
            }
        }
        if self.taus.is_empty() || self.taus.len() > Self::MAX_TAUS {
            return Err(Error::parameter(
                "taus",
                format!("{} thresholds given, expected 1..={}", self.taus.len(), Self::MAX_TAUS),
            ));
        }
        if let Some(t) = self.taus.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
            return Err(Error::parameter(
                "taus",
                format!("threshold {t} is not a positive finite number"),
            ));
        }
        Ok(())
    }
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}
