//! Evaluation metrics: Chamfer, F1, normal consistency, volumetric IoU (docs/design.md §7).
//!
//! The conventions are those of the Occupancy Networks lineage that most peers
//! copy, so figures compare with published ones:
//!
//! - **Frame.** Both shapes are mapped by the *reference's* transform: its bounding
//!   box centred at the origin, its longest edge scaled to 1 (so it lies in
//!   [−0.5, 0.5]³). Every distance and threshold is in these frame units.
//! - **Surface samples.** [`EvalOptions::points`] (100,000) per side, area-weighted,
//!   each with the unit normal of its face, from a fixed seed (SplitMix64, see
//!   [`SplitMix64`]). The draws are cut into fixed chunks, so the result is the same
//!   whatever the thread count.
//! - **CD-L2** = ½ (mean d²(P→Q) + mean d²(Q→P)), also reported × 10³;
//!   **CD-L1** = ½ (mean d(P→Q) + mean d(Q→P)) (a mean of the two means, not
//!   their sum), P the candidate samples, Q the reference samples, nearest
//!   neighbours exact (a k-d tree).
//! - **F1** at τ = 0.01, 0.02, 0.05: precision = share of candidate samples closer
//!   than τ to the reference samples, recall the converse, F = 2PR / (P + R).
//! - **NC**: mean |cos| between each sample's normal and its nearest neighbour's,
//!   both directions averaged; the signed variant too.
//! - **IoU** on [`EvalOptions::iou_points`] (100,000) uniform points in
//!   [−0.55, 0.55]³; a shape's inside is the union of its parts' inside tests
//!   (minus the union of its negative parts', spec §7.5).
//! - **Coverage** ([`Coverage`]): recall@0.02 of the reference's *visible*
//!   surface (samples with the reference's inside on both sides of their face
//!   are left out and counted) and precision@0.01.
//! - **Candidate surface**: the outer surface of the union (a sample of one part
//!   inside another part is dropped and redrawn; with negative parts, the
//!   boundary of the difference, see [`sample_surface`]), or with
//!   [`EvalOptions::concatenated`] every part's whole surface.
//!
//! This module reads no file. Its input is an [`EvalShape`]: surface parts
//! ([`TriMesh`](crate::model::TriMesh)) each with an [`Inside`] test. A mesh is one
//! part with the winding-number test |w| ≥ 0.5; a `.prim` is one part per
//! primitive with [`Primitive::contains`](crate::model::Primitive::contains).
//!
//! # Example
//!
//! ```
//! use prim::metrics::{evaluate, EvalOptions, EvalPart, EvalShape};
//! use prim::model::TriMesh;
//!
//! // The unit cube [0, 1]³ as 12 outward triangles, with its exact inside test.
//! fn cube(dx: f32) -> TriMesh {
//!     let v: Vec<[f32; 3]> = (0..8)
//!         .map(|i| [(i & 1) as f32 + dx, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
//!         .collect();
//!     let t = vec![
//!         [0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
//!         [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5],
//!     ];
//!     TriMesh::new(v, t).unwrap()
//! }
//! let inside = |dx: f64| move |p: [f64; 3]| p.iter().zip([dx, 0.0, 0.0]).all(|(c, o)| *c > o && *c < o + 1.0);
//! let reference = EvalShape::new(vec![EvalPart::new(cube(0.0), inside(0.0))], "exact box")?;
//! let candidate = EvalShape::new(vec![EvalPart::new(cube(0.05), inside(0.05))], "exact box")?;
//! let opts = EvalOptions::DEFAULT.with_points(5_000).with_iou_points(20_000);
//! let report = evaluate(&candidate, &reference, &opts)?;
//! // Overlap 0.95, union 1.05: IoU 0.905, up to Monte Carlo error.
//! assert!((report.iou.unwrap() - 0.95 / 1.05).abs() < 0.01);
//! assert!(report.to_string().contains("conventions:"));
//! # Ok::<(), prim::Error>(())
//! ```

mod adapt;
mod coverage;
pub(crate) mod nn;
mod options;
mod report;
mod sample;
mod shape;
mod surface;

pub use adapt::{
    tess_options_for, WindingInside, MESH_OCCUPANCY, PRIMITIVE_DIFFERENCE_OCCUPANCY, PRIMITIVE_OCCUPANCY,
    PRIMITIVE_TOLERANCE,
};
pub use coverage::{coverage, Coverage, PRECISION_TAU, RECALL_TAU, SIDE_STEP};
pub use nn::NearestTree;
pub use options::EvalOptions;
pub use report::{Conventions, EvalReport, SampleCounts};
pub use sample::{sample_surface, uniform_cube, SplitMix64, SurfaceSamples, CHUNK};
pub use shape::{EvalPart, EvalShape, Frame, Inside};
pub use surface::{compare_samples, Directed, F1Score, SurfaceMetrics};

use crate::error::Result;
use rayon::prelude::*;
use sample::{STREAM_CANDIDATE, STREAM_IOU, STREAM_REFERENCE};

/// Half the edge of the IoU cube in frame units: points are drawn in [−0.55, 0.55]³.
pub const IOU_HALF_EXTENT: f64 = 0.55;

/// Volumetric IoU of two shapes on `n` uniform points in [−0.55, 0.55]³ of `frame`:
/// (IoU or `None` when no point is inside either shape, inside candidate, inside
/// reference, inside both).
pub fn volumetric_iou(
    candidate: &EvalShape,
    reference: &EvalShape,
    frame: &Frame,
    n: usize,
    seed: u64,
) -> (Option<f64>, usize, usize, usize) {
    let points = uniform_cube(n, IOU_HALF_EXTENT, seed, STREAM_IOU);
    let flags: Vec<(bool, bool)> = points
        .par_iter()
        .with_min_len(256)
        .map(|&q| {
            let p = frame.to_model(q);
            (candidate.contains(p), reference.contains(p))
        })
        .collect();
    let in_c = flags.iter().filter(|f| f.0).count();
    let in_r = flags.iter().filter(|f| f.1).count();
    let both = flags.iter().filter(|f| f.0 && f.1).count();
    let union = in_c + in_r - both;
    let iou = (union > 0).then(|| both as f64 / union as f64);
    (iou, in_c, in_r, both)
}

/// Evaluates `candidate` against `reference` with the conventions of the module
/// docs. Fails with [`ErrorKind::Parameter`](crate::ErrorKind::Parameter) on bad
/// options or a shape without surface.
pub fn evaluate(candidate: &EvalShape, reference: &EvalShape, opts: &EvalOptions) -> Result<EvalReport> {
    opts.validate()?;
    let frame = Frame::of(reference)?;
    let p = sample_surface(
        candidate,
        &frame,
        opts.points,
        opts.seed,
        STREAM_CANDIDATE,
        !opts.concatenated,
    )?;
    // The reference is sampled by the same rule: a multi-part reference (a `.prim`)
    // gets its outer surface too.
    let q = sample_surface(
        reference,
        &frame,
        opts.points,
        opts.seed,
        STREAM_REFERENCE,
        !opts.concatenated,
    )?;
    let surface = compare_samples(&p, &q, opts.taus())?;
    let (iou, in_c, in_r, both) = volumetric_iou(candidate, reference, &frame, opts.iou_points, opts.seed);
    let coverage = coverage(&p, &q, reference, &frame)?;
    Ok(EvalReport {
        cd_l1: surface.cd_l1,
        cd_l2: surface.cd_l2,
        cd_l2_x1e3: surface.cd_l2 * 1e3,
        f1: surface.f1,
        normal_consistency: surface.normal_consistency,
        normal_consistency_signed: surface.normal_consistency_signed,
        iou,
        coverage,
        candidate_to_reference: surface.candidate_to_reference,
        reference_to_candidate: surface.reference_to_candidate,
        samples: SampleCounts {
            candidate: p.points.len(),
            candidate_drawn: p.drawn,
            reference: q.points.len(),
            reference_drawn: q.drawn,
            iou_points: opts.iou_points,
            iou_inside_candidate: in_c,
            iou_inside_reference: in_r,
            iou_inside_both: both,
        },
        conventions: conventions(candidate, reference, &frame, opts),
    })
}

fn conventions(candidate: &EvalShape, reference: &EvalShape, frame: &Frame, opts: &EvalOptions) -> Conventions {
    Conventions {
        frame: "reference bounding box centred at the origin, longest edge scaled to 1 (reference in \
                [-0.5, 0.5]^3); the candidate is mapped by the same transform",
        frame_transform: *frame,
        units: "frame units (the reference's longest bounding-box edge = 1)",
        sampling: "area-weighted uniform on the triangles, one unit face normal per sample (as wound)",
        surface_points: opts.points,
        rng: "SplitMix64; streams 1 candidate surface, 2 reference surface, 3 IoU points; chunks of 4096 \
              draws each seeded from (seed, stream, chunk), so results do not depend on the thread count",
        seed: opts.seed,
        candidate_surface: if opts.concatenated {
            "concatenated: every part's whole surface is sampled"
        } else {
            "outer surface of the union: a sample of part i inside another part j != i is dropped and redrawn \
             (applies to both shapes); with negative parts (spec 7.5) the boundary of the difference: a sample \
             of a negative part is kept inside a positive part and outside the other negative parts, normal \
             flipped"
        },
        candidate_occupancy: candidate.occupancy().to_string(),
        reference_occupancy: reference.occupancy().to_string(),
        nearest_neighbour: "exact Euclidean nearest neighbour (k-d tree)",
        chamfer_l1: "1/2 (mean d(P->Q) + mean d(Q->P)), P candidate samples, Q reference samples",
        chamfer_l2: "1/2 (mean d^2(P->Q) + mean d^2(Q->P)); cd_l2_x1e3 = cd_l2 * 1000",
        f1: "precision = share of candidate samples with d < tau to the reference samples, recall = share of \
             reference samples with d < tau to the candidate samples, F1 = 2PR/(P+R)",
        taus: opts.taus().to_vec(),
        normal_consistency: "mean |cos| between each sample's face normal and its nearest neighbour's, both \
                             directions averaged; nc_signed the same with signed cos",
        iou: "uniform points in [-0.55, 0.55]^3 (frame units); inside = union of the parts' inside tests \
              (minus the negative parts' union, spec 7.5); \
              IoU = |C and R| / |C or R|, null when no point is inside either",
        iou_half_extent: IOU_HALF_EXTENT,
    }
}
