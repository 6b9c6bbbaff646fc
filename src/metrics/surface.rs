//! Surface metrics between two sample sets: Chamfer, F1, normal consistency.

use super::nn::NearestTree;
use super::sample::SurfaceSamples;
use crate::error::{Error, Result};
use rayon::prelude::*;

/// One direction of the nearest-neighbour matching, P → Q: for every sample of P
/// its nearest sample of Q.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Directed {
    /// Mean Euclidean distance to the nearest neighbour.
    pub mean_distance: f64,
    /// Mean squared distance to the nearest neighbour.
    pub mean_squared_distance: f64,
    /// Mean |cos| between each sample's normal and its nearest neighbour's.
    pub normal_consistency: f64,
    /// Mean cos (signed) between each sample's normal and its nearest neighbour's.
    pub normal_consistency_signed: f64,
}

/// Precision, recall and F-score at one threshold τ.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct F1Score {
    /// The threshold, frame units.
    pub tau: f64,
    /// Share of candidate samples closer than τ to the reference samples.
    pub precision: f64,
    /// Share of reference samples closer than τ to the candidate samples.
    pub recall: f64,
    /// 2PR / (P + R), 0 when both are 0.
    pub f1: f64,
}

/// Every surface figure between a candidate sample set P and a reference sample set Q.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SurfaceMetrics {
    /// ½ (mean d(P→Q) + mean d(Q→P)), frame units.
    pub cd_l1: f64,
    /// ½ (mean d²(P→Q) + mean d²(Q→P)), squared frame units.
    pub cd_l2: f64,
    /// F1 at each threshold, in the order given.
    pub f1: Vec<F1Score>,
    /// ½ (NC(P→Q) + NC(Q→P)) with |cos|.
    pub normal_consistency: f64,
    /// ½ (NC(P→Q) + NC(Q→P)) with signed cos.
    pub normal_consistency_signed: f64,
    /// Candidate → reference (accuracy).
    pub candidate_to_reference: Directed,
    /// Reference → candidate (completeness).
    pub reference_to_candidate: Directed,
}

/// Squared distance and index of each query's nearest neighbour in `targets`.
fn nearest(queries: &[[f64; 3]], targets: &[[f64; 3]]) -> Result<Vec<(f64, usize)>> {
    let tree = NearestTree::new(targets)?;
    // An exact search, so the answer does not depend on how rayon splits the work.
    queries
        .par_iter()
        .with_min_len(1024)
        .map(|q| {
            tree.nearest(q)
                .ok_or_else(|| Error::internal("nearest-neighbour query on an empty tree"))
        })
        .collect()
}

fn mean(values: impl Iterator<Item = f64>, n: usize) -> f64 {
    // Sequential on purpose: a float sum in a fixed order is reproducible.
    values.sum::<f64>() / n as f64
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn directed(from: &SurfaceSamples, to: &SurfaceSamples, nn: &[(f64, usize)]) -> Directed {
    let n = nn.len();
    let cos = |i: usize| dot(from.normals[i], to.normals[nn[i].1]);
    Directed {
        mean_distance: mean(nn.iter().map(|&(d2, _)| d2.sqrt()), n),
        mean_squared_distance: mean(nn.iter().map(|&(d2, _)| d2), n),
        normal_consistency: mean((0..n).map(|i| cos(i).abs()), n),
        normal_consistency_signed: mean((0..n).map(cos), n),
    }
}

/// Compares two sample sets: candidate `p` against reference `q`, with F1 at
/// each of `taus` (a sample is within τ when its nearest-neighbour distance is
/// strictly below τ). Nearest neighbours are exact (a k-d tree).
///
/// Swapping `p` and `q` gives the same Chamfer and NC figures and swaps precision
/// and recall. Fails with [`ErrorKind::Parameter`](crate::ErrorKind::Parameter)
/// when a set is empty or its normals do not match its points.
pub fn compare_samples(p: &SurfaceSamples, q: &SurfaceSamples, taus: &[f64]) -> Result<SurfaceMetrics> {
    for (name, s) in [("candidate samples", p), ("reference samples", q)] {
        if s.points.is_empty() || s.points.len() != s.normals.len() {
            return Err(Error::parameter(
                "samples",
                format!(
                    "{name}: {} points and {} normals (need equal, non-zero counts)",
                    s.points.len(),
                    s.normals.len()
                ),
            ));
        }
    }
    let pq = nearest(&p.points, &q.points)?;
    let qp = nearest(&q.points, &p.points)?;
    let forward = directed(p, q, &pq);
    let backward = directed(q, p, &qp);
    let share_within = |nn: &[(f64, usize)], tau: f64| {
        let t2 = tau * tau;
        nn.iter().filter(|&&(d2, _)| d2 < t2).count() as f64 / nn.len() as f64
    };
    let f1 = taus
        .iter()
        .map(|&tau| {
            let precision = share_within(&pq, tau);
            let recall = share_within(&qp, tau);
            let f1 = if precision + recall > 0.0 {
                2.0 * precision * recall / (precision + recall)
            } else {
                0.0
            };
            F1Score {
                tau,
                precision,
                recall,
                f1,
            }
        })
        .collect();
    Ok(SurfaceMetrics {
        cd_l1: 0.5 * (forward.mean_distance + backward.mean_distance),
        cd_l2: 0.5 * (forward.mean_squared_distance + backward.mean_squared_distance),
        f1,
        normal_consistency: 0.5 * (forward.normal_consistency + backward.normal_consistency),
        normal_consistency_signed: 0.5 * (forward.normal_consistency_signed + backward.normal_consistency_signed),
        candidate_to_reference: forward,
        reference_to_candidate: backward,
    })
}
