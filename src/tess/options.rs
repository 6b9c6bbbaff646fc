//! Tessellation options.

use crate::error::{Error, Result};

/// How finely primitives are tessellated.
///
/// Resolution is set either by a segment count or by a chordal tolerance:
/// when [`TessOptions::tolerance`] is `Some`, it decides and
/// [`TessOptions::segments`] is ignored.
///
/// *Tolerance* is the largest distance between the exact surface and the
/// triangles, in model units (the units of the primitives' sizes and
/// translations). The tessellator splits it evenly between the x-y profile
/// and the meridian and bounds each curve's chord error (sagitta) by half of it.
///
/// ```
/// use prim::tess::TessOptions;
/// let fine = TessOptions::DEFAULT.with_segments(128);
/// let exact = TessOptions::DEFAULT.with_tolerance(Some(1e-3));
/// assert!(fine.validate().is_ok() && exact.validate().is_ok());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct TessOptions {
    /// Resolution by segment count N. Each curved profile gets N/2 segments
    /// spaced by arc length, plus the segments that keep its area error
    /// (∫κ^⅓ ds)³/(12 n²) near 0.3 %·(64/N)² of its area, placed by equal area
    /// error: a circle gets about 80 in all at N = 64, a thin star more, a
    /// near-rectangle's tiny corners almost none. The meridian is sampled
    /// the same way with the same arc-length spacing (at least N/4 by arc
    /// length). Straight pieces (rectangle sides, prism walls and caps)
    /// always get one segment. Default: [`TessOptions::DEFAULT_SEGMENTS`];
    /// range [`TessOptions::MIN_SEGMENTS`]..=[`TessOptions::MAX_SEGMENTS`].
    pub segments: u32,
    /// Chordal tolerance in model units (see the type's documentation), or
    /// `None` to use [`TessOptions::segments`]. Default: `None`. Must be finite
    /// and positive.
    pub tolerance: Option<f64>,
}

impl TessOptions {
    /// Default segment count: about 6,000 triangles for a sphere, 12 for a
    /// cuboid, every type's volume within 1 % of its closed form.
    pub const DEFAULT_SEGMENTS: u32 = 64;
    /// Smallest segment count accepted.
    pub const MIN_SEGMENTS: u32 = 8;
    /// Largest segment count accepted (and the most segments one piece of a
    /// curve, tip to diagonal, ever gets).
    pub const MAX_SEGMENTS: u32 = 8192;
    /// The default options.
    pub const DEFAULT: TessOptions = TessOptions {
        segments: Self::DEFAULT_SEGMENTS,
        tolerance: None,
    };
    /// Sets [`TessOptions::segments`].
    pub const fn with_segments(mut self, segments: u32) -> Self {
        self.segments = segments;
        self
    }
    /// Sets [`TessOptions::tolerance`].
    pub const fn with_tolerance(mut self, tolerance: Option<f64>) -> Self {
        self.tolerance = tolerance;
        self
    }
    /// Checks the values: segments in range, tolerance finite and positive.
    pub fn validate(&self) -> Result<()> {
        if !(Self::MIN_SEGMENTS..=Self::MAX_SEGMENTS).contains(&self.segments) {
            return Err(Error::parameter(
                "segments",
                format!(
                    "{} is outside {}..={}",
                    self.segments,
                    Self::MIN_SEGMENTS,
                    Self::MAX_SEGMENTS
                ),
            ));
        }
        if let Some(t) = self.tolerance {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::parameter(
                    "tolerance",
                    format!("{t} is not a positive finite length"),
                ));
            }
        }
        Ok(())
    }
}

impl Default for TessOptions {
    fn default() -> Self {
        TessOptions::DEFAULT
    }
}
