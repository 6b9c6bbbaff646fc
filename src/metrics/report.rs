//! [`EvalReport`]: the figures of one evaluation and the conventions behind them.

use super::coverage::Coverage;
use super::shape::Frame;
use super::surface::{Directed, F1Score};
use std::fmt;

/// Sample counts behind the figures.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SampleCounts {
    /// Candidate surface samples used.
    pub candidate: usize,
    /// Candidate surface draws made (more than `candidate` when samples inside
    /// another part were dropped).
    pub candidate_drawn: usize,
    /// Reference surface samples used.
    pub reference: usize,
    /// Reference surface draws made.
    pub reference_drawn: usize,
    /// Uniform IoU points.
    pub iou_points: usize,
    /// IoU points inside the candidate.
    pub iou_inside_candidate: usize,
    /// IoU points inside the reference.
    pub iou_inside_reference: usize,
    /// IoU points inside both.
    pub iou_inside_both: usize,
}

/// The conventions an [`EvalReport`] was computed with, in words and numbers, so
/// that a published figure can be compared with others (docs/design.md §7).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Conventions {
    /// How both shapes were mapped into one frame.
    pub frame: &'static str,
    /// The frame transform: frame = (model − centre) · scale.
    pub frame_transform: Frame,
    /// Units of every distance in the report.
    pub units: &'static str,
    /// How surface samples were drawn.
    pub sampling: &'static str,
    /// Surface samples requested per side.
    pub surface_points: usize,
    /// The random number generator and its streams.
    pub rng: &'static str,
    /// The seed.
    pub seed: u64,
    /// Which candidate surface was sampled: outer surface of the union or concatenated parts.
    pub candidate_surface: &'static str,
    /// The candidate's inside test.
    pub candidate_occupancy: String,
    /// The reference's inside test.
    pub reference_occupancy: String,
    /// The nearest-neighbour search.
    pub nearest_neighbour: &'static str,
    /// Definition of CD-L1.
    pub chamfer_l1: &'static str,
    /// Definition of CD-L2.
    pub chamfer_l2: &'static str,
    /// Definition of precision, recall and F1.
    pub f1: &'static str,
    /// The F1 thresholds, frame units.
    pub taus: Vec<f64>,
    /// Definition of normal consistency.
    pub normal_consistency: &'static str,
    /// Definition of the volumetric IoU.
    pub iou: &'static str,
    /// Half the edge of the IoU cube, frame units.
    pub iou_half_extent: f64,
}

/// Every figure of an evaluation of a candidate against a reference, with its
/// [`Conventions`]. Serializes to the JSON of `prim eval --json`; `Display`
/// prints a table followed by the conventions.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalReport {
    /// CD-L1 = ½ (mean d(P→Q) + mean d(Q→P)), frame units.
    pub cd_l1: f64,
    /// CD-L2 = ½ (mean d²(P→Q) + mean d²(Q→P)), squared frame units.
    pub cd_l2: f64,
    /// CD-L2 × 10³, the scale papers print ("3.09 ×10⁻³" is 3.09 here).
    pub cd_l2_x1e3: f64,
    /// F1 at each threshold.
    pub f1: Vec<F1Score>,
    /// Normal consistency, mean |cos|, both directions averaged.
    pub normal_consistency: f64,
    /// Normal consistency with signed cos.
    pub normal_consistency_signed: f64,
    /// Volumetric IoU; `None` (JSON `null`) when neither shape contains any IoU point.
    pub iou: Option<f64>,
    /// Recall@0.02 of the visible reference surface and precision@0.01.
    pub coverage: Coverage,
    /// Candidate → reference figures (accuracy).
    pub candidate_to_reference: Directed,
    /// Reference → candidate figures (completeness).
    pub reference_to_candidate: Directed,
    /// Sample counts.
    pub samples: SampleCounts,
    /// How every figure was computed.
    pub conventions: Conventions,
}

impl fmt::Display for EvalReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "CD-L1          {:.6}", self.cd_l1)?;
        writeln!(f, "CD-L2 (x1e3)   {:.6}", self.cd_l2_x1e3)?;
        for s in &self.f1 {
            writeln!(
                f,
                "F1@{:<11} {:.4}  (precision {:.4}, recall {:.4})",
                s.tau, s.f1, s.precision, s.recall
            )?;
        }
        let c = &self.coverage;
        writeln!(
            f,
            "recall@{}    {:.4}  (visible reference surface: {} samples, {} internal left out)",
            c.recall_tau, c.recall, c.reference_visible, c.reference_internal
        )?;
        writeln!(f, "precision@{} {:.4}", c.precision_tau, c.precision)?;
        writeln!(f, "NC             {:.4}", self.normal_consistency)?;
        writeln!(f, "NC (signed)    {:.4}", self.normal_consistency_signed)?;
        match self.iou {
            Some(iou) => writeln!(f, "IoU            {iou:.4}")?,
            None => writeln!(f, "IoU            undefined (no IoU point inside either shape)")?,
        }
        let s = &self.samples;
        writeln!(
            f,
            "samples        candidate {} (of {} drawn), reference {}, IoU points {} (inside: candidate {}, reference {}, both {})",
            s.candidate, s.candidate_drawn, s.reference, s.iou_points, s.iou_inside_candidate,
            s.iou_inside_reference, s.iou_inside_both
        )?;
        let c = &self.conventions;
        writeln!(f, "conventions:")?;
        writeln!(f, "  frame:             {}", c.frame)?;
        writeln!(
            f,
            "                     centre {:?}, scale {} (frame = (model - centre) * scale)",
            c.frame_transform.centre, c.frame_transform.scale
        )?;
        writeln!(f, "  units:             {}", c.units)?;
        writeln!(
            f,
            "  sampling:          {} points per side, {}",
            c.surface_points, c.sampling
        )?;
        writeln!(f, "  rng:               {} (seed {})", c.rng, c.seed)?;
        writeln!(f, "  candidate surface: {}", c.candidate_surface)?;
        writeln!(f, "  candidate inside:  {}", c.candidate_occupancy)?;
        writeln!(f, "  reference inside:  {}", c.reference_occupancy)?;
        writeln!(f, "  nearest neighbour: {}", c.nearest_neighbour)?;
        writeln!(f, "  CD-L1:             {}", c.chamfer_l1)?;
        writeln!(f, "  CD-L2:             {}", c.chamfer_l2)?;
        writeln!(f, "  F1:                {} (tau = {:?})", c.f1, c.taus)?;
        writeln!(f, "  NC:                {}", c.normal_consistency)?;
        write!(f, "  IoU:               {}", c.iou)
    }
}
