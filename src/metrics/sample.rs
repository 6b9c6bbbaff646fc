//! Deterministic random streams and area-weighted surface sampling.
//!
//! # Random numbers
//!
//! Every draw comes from SplitMix64 (Steele, Lea & Flood 2014; the generator that
//! seeds xoshiro): state += 0x9E3779B97F4A7C15, then the "mix13" finalizer. A
//! uniform in [0, 1) is the top 53 bits × 2⁻⁵³. Draws are cut into *chunks* of
//! [`CHUNK`] samples; chunk `k` of stream `s` under seed `S` starts from the state
//! `mix(mix(S ^ mix(s)) ^ k)`. The chunks are computed in parallel and joined in
//! chunk order, so the samples are the same whatever the thread count.

use super::shape::{EvalShape, Frame};
use crate::error::{Error, Result};
use rayon::prelude::*;

/// Samples per chunk of a random stream.
pub const CHUNK: usize = 4096;

/// Stream of the candidate's surface samples.
pub(crate) const STREAM_CANDIDATE: u64 = 1;
/// Stream of the reference's surface samples.
pub(crate) const STREAM_REFERENCE: u64 = 2;
/// Stream of the IoU points.
pub(crate) const STREAM_IOU: u64 = 3;

/// Give up on filling the outer surface after this many draws per requested
/// sample (then the report holds fewer samples and says so).
const MAX_DRAWS_PER_SAMPLE: usize = 64;

/// The SplitMix64 finalizer ("mix13").
#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// SplitMix64: a tiny, fast, well-tested generator with a 64-bit state.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// The generator for chunk `chunk` of stream `stream` under `seed`.
    pub fn for_chunk(seed: u64, stream: u64, chunk: u64) -> SplitMix64 {
        SplitMix64(mix(mix(seed ^ mix(stream)) ^ chunk))
    }
    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0)
    }
    /// A uniform in [0, 1).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Points on a surface, in frame units, each with the unit normal of the face it
/// was drawn from (as the face is wound).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceSamples {
    /// Positions, frame units.
    pub points: Vec<[f64; 3]>,
    /// Unit face normals, one per point.
    pub normals: Vec<[f64; 3]>,
    /// How many points were drawn in total, including those dropped because they
    /// lay inside another part (equals `points.len()` when nothing was dropped).
    pub drawn: usize,
}

/// One triangle of the shape, ready to sample: corners in model units.
struct Face {
    part: usize,
    corners: [[f64; 3]; 3],
    normal: [f64; 3],
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Draws `n` area-weighted samples on a shape's surface, mapped into `frame`.
///
/// With `outer_only`, a sample of part i that lies inside another part j ≠ i is
/// dropped and further draws are made until `n` samples survive (or
/// 64·`n` draws were made): the samples are then uniform on the outer surface of
/// the union. With negative parts (spec §7.5) the samples are uniform on the
/// boundary of the difference: a positive part's sample is also dropped inside
/// a negative part, and a negative part's sample is kept only inside some
/// positive part and outside the other negative parts, with its normal flipped. Degenerate (zero-area) triangles are never drawn.
pub fn sample_surface(
    shape: &EvalShape,
    frame: &Frame,
    n: usize,
    seed: u64,
    stream: u64,
    outer_only: bool,
) -> Result<SurfaceSamples> {
    let mut faces = Vec::new();
    let mut cumulative = Vec::new();
    let mut total = 0.0f64;
    for (part, p) in shape.parts().iter().enumerate() {
        let mesh = p.surface();
        for t in 0..mesh.triangle_count() {
            let corners = mesh.corners(t);
            let c = cross(sub(corners[1], corners[0]), sub(corners[2], corners[0]));
            let len = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            if !(len > 0.0 && len.is_finite()) {
                continue;
            }
            total += 0.5 * len;
            cumulative.push(total);
            // A negative part's surface bounds the solid from outside its own
            // solid, so the shape's outward normal is its inward one (spec §7.5).
            let sign = if p.is_negative() { -1.0 } else { 1.0 };
            faces.push(Face {
                part,
                corners,
                normal: c.map(|x| sign * x / len),
            });
        }
    }
    if faces.is_empty() {
        return Err(Error::parameter("shape", "its surface has zero area"));
    }
    let single_part = shape.parts().len() == 1;
    // One chunk of draws: (draw index in the chunk, point in frame, normal) for the survivors.
    let draw_chunk = |k: usize| -> Vec<(usize, [f64; 3], [f64; 3])> {
        let mut rng = SplitMix64::for_chunk(seed, stream, k as u64);
        let mut out = Vec::new();
        for d in 0..CHUNK {
            let u = rng.next_f64() * total;
            let i = cumulative.partition_point(|&c| c <= u).min(faces.len() - 1);
            let f = &faces[i];
            let (r1, r2) = (rng.next_f64().sqrt(), rng.next_f64());
            let [a, b, c] = f.corners;
            let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
            let p = [0, 1, 2].map(|k| wa * a[k] + wb * b[k] + wc * c[k]);
            if outer_only && !single_part && shape.hides(p, f.part) {
                continue;
            }
            out.push((d, frame.to_frame(p), f.normal));
        }
        out
    };
    let mut samples = SurfaceSamples::default();
    let mut next_chunk = 0usize;
    let max_chunks = (n.saturating_mul(MAX_DRAWS_PER_SAMPLE)).div_ceil(CHUNK);
    while samples.points.len() < n && next_chunk < max_chunks {
        // Enough chunks for what is still missing at the acceptance rate seen so far.
        let missing = n - samples.points.len();
        let rate = if samples.drawn == 0 {
            1.0
        } else {
            (samples.points.len() as f64 / samples.drawn as f64).max(1.0 / MAX_DRAWS_PER_SAMPLE as f64)
        };
        let want = ((missing as f64 / rate * 1.05) as usize).div_ceil(CHUNK).max(1);
        let end = (next_chunk + want).min(max_chunks);
        let chunks: Vec<Vec<_>> = (next_chunk..end).into_par_iter().map(draw_chunk).collect();
        next_chunk = end;
        // Joined in chunk order; `drawn` counts the draws up to the last kept
        // sample, so neither figure depends on how many chunks were batched.
        for chunk in chunks {
            let take = (n - samples.points.len()).min(chunk.len());
            for &(_, p, nrm) in &chunk[..take] {
                samples.points.push(p);
                samples.normals.push(nrm);
            }
            if samples.points.len() == n {
                samples.drawn += chunk[take - 1].0 + 1;
                break;
            }
            samples.drawn += CHUNK;
        }
    }
    if samples.points.is_empty() {
        return Err(Error::parameter(
            "shape",
            "no surface sample lies on the outer surface of the union of its parts",
        ));
    }
    Ok(samples)
}

/// `n` uniform points in the cube [−h, h]³ (frame units), from stream `stream`.
pub fn uniform_cube(n: usize, half: f64, seed: u64, stream: u64) -> Vec<[f64; 3]> {
    let chunks = n.div_ceil(CHUNK);
    let mut out: Vec<[f64; 3]> = (0..chunks)
        .into_par_iter()
        .flat_map_iter(|k| {
            let mut rng = SplitMix64::for_chunk(seed, stream, k as u64);
            (0..CHUNK).map(move |_| [0, 1, 2].map(|_| half * (2.0 * rng.next_f64() - 1.0)))
        })
        .collect();
    out.truncate(n);
    out
}
