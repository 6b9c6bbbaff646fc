//! Coverage: does the candidate reach every visible part of the reference,
//! and does it stay on the reference? (`prim eval`'s `coverage`.)
//!
//! - **Recall@0.02 of the visible surface**: the share of the reference's
//!   surface samples within [`RECALL_TAU`] of a candidate sample, counting
//!   only *visible* samples. A reference sample is internal, and left out,
//!   when the reference is inside on both sides of its face (at
//!   ±[`SIDE_STEP`] along the face normal): an internal face where
//!   modelled parts overlap (a leg pushed into a seat) cannot be reached by
//!   any union of solids. How many were left out is reported.
//! - **Precision@0.01**: the share of candidate samples within
//!   [`PRECISION_TAU`] of a reference sample (a primitive over empty space
//!   lowers it).
//!
//! A lost part shows as recall below 1; a bloated stand-in as precision below 1.

use super::nn::NearestTree;
use super::sample::SurfaceSamples;
use super::shape::{EvalShape, Frame};
use crate::error::{Error, Result};
use rayon::prelude::*;

/// Recall threshold, frame units.
pub const RECALL_TAU: f64 = 0.02;
/// Precision threshold, frame units.
pub const PRECISION_TAU: f64 = 0.01;
/// How far off a reference sample, along its face normal and against it,
/// the inside test is made, frame units.
pub const SIDE_STEP: f64 = 1e-3;

/// Coverage figures of an evaluation (module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Coverage {
    /// Share of visible reference samples within `recall_tau` of the candidate.
    pub recall: f64,
    /// The recall threshold, frame units.
    pub recall_tau: f64,
    /// Share of candidate samples within `precision_tau` of the reference.
    pub precision: f64,
    /// The precision threshold, frame units.
    pub precision_tau: f64,
    /// Reference samples counted (visible).
    pub reference_visible: usize,
    /// Reference samples left out: inside the reference on both sides.
    pub reference_internal: usize,
}

/// The coverage of candidate samples `p` against reference samples `q`
/// (both in `frame`), with `reference`'s inside test for the visibility rule.
pub fn coverage(p: &SurfaceSamples, q: &SurfaceSamples, reference: &EvalShape, frame: &Frame) -> Result<Coverage> {
    let to_candidate = NearestTree::new(&p.points)?;
    let to_reference = NearestTree::new(&q.points)?;
    let missing = || Error::internal("nearest-neighbour query on an empty tree");
    // (visible, reached) per reference sample.
    let flags: Vec<(bool, bool)> = q
        .points
        .par_iter()
        .zip(&q.normals)
        .with_min_len(512)
        .map(|(x, n)| {
            let side = |s: f64| frame.to_model([0, 1, 2].map(|k| x[k] + s * SIDE_STEP * n[k]));
            let internal = reference.contains(side(1.0)) && reference.contains(side(-1.0));
            if internal {
                return Ok((false, false));
            }
            let (d2, _) = to_candidate.nearest(x).ok_or_else(missing)?;
            Ok((true, d2 < RECALL_TAU * RECALL_TAU))
        })
        .collect::<Result<_>>()?;
    let close: Vec<bool> = p
        .points
        .par_iter()
        .with_min_len(1024)
        .map(|x| Ok(to_reference.nearest(x).ok_or_else(missing)?.0 < PRECISION_TAU * PRECISION_TAU))
        .collect::<Result<_>>()?;
    let visible = flags.iter().filter(|f| f.0).count();
    let reached = flags.iter().filter(|f| f.1).count();
    Ok(Coverage {
        recall: if visible > 0 {
            reached as f64 / visible as f64
        } else {
            1.0
        },
        recall_tau: RECALL_TAU,
        precision: close.iter().filter(|&&c| c).count() as f64 / close.len().max(1) as f64,
        precision_tau: PRECISION_TAU,
        reference_visible: visible,
        reference_internal: q.points.len() - visible,
    })
}
