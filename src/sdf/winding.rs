//! The generalized winding number of a triangle mesh (Jacobson et al. 2013),
//! evaluated hierarchically after Barill et al., "Fast Winding Numbers for
//! Soups and Clouds" (SIGGRAPH 2018).
//!
//! The winding number of a point `q` is the signed solid angle the mesh
//! subtends at `q`, divided by 4π: 1 inside a closed outward-oriented mesh,
//! 0 outside, and a smooth, harmonic blend in between for open, seam-split or
//! self-intersecting meshes — which is why `prim` signs its distance fields
//! by `w ≥ 0.5` instead of by ray parity. Nothing about it needs shared
//! vertices, so meshes split at UV seams work as they are read.
//!
//! # How it is computed
//! A BVH over the triangles stores, per node, the area-weighted centroid
//! `p̃`, the dipole moment `N = Σ Aₜ n̂ₜ`, the second moment
//! `C = Σ Aₜ n̂ₜ (cₜ − p̃)ᵀ` and the radius `r` of a ball about `p̃` that holds
//! the node's triangles. A query at `q` uses a node's two-term Taylor series
//! of the far field when `|q − p̃| > β·r`, and otherwise descends; leaves are
//! summed exactly with the Van Oosterom–Strackee solid angle. `β` is the
//! accuracy parameter ([`WindingNumber::DEFAULT_BETA`] = 2, as in the paper;
//! larger is more accurate and slower; `f64::INFINITY` gives the exact sum).

use rayon::prelude::*;

use super::bvh::{cross, dot, sub, Bvh};
use crate::error::{Error, Result};
use crate::model::fastmath::atan2;
use crate::model::kernel::LANES;
use crate::model::TriMesh;

const INV_4PI: f64 = 1.0 / (4.0 * std::f64::consts::PI);

/// Far-field data of one BVH node.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    /// Area-weighted centroid p̃.
    centre: [f64; 3],
    /// Σ Aₜ n̂ₜ (half the sum of the cross products).
    dipole: [f64; 3],
    /// Σ Aₜ n̂ₜ (cₜ − p̃)ᵀ, row i = normal component i.
    second: [[f64; 3]; 3],
    /// Squared acceptance radius (β·r)².
    accept2: f64,
}

/// A mesh prepared for fast generalized winding number queries.
///
/// # Example
/// ```
/// use prim::model::TriMesh;
/// use prim::sdf::WindingNumber;
/// // A tetrahedron, outward-oriented.
/// let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
/// let w = WindingNumber::new(&TriMesh::new(p, t)?);
/// assert!((w.winding([0.1, 0.1, 0.1]) - 1.0).abs() < 1e-9);
/// assert!(w.winding([2.0, 2.0, 2.0]).abs() < 1e-3);
/// # Ok::<(), prim::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct WindingNumber {
    bvh: Bvh,
    moments: Vec<Moments>,
    beta: f64,
}

impl WindingNumber {
    /// The default accuracy parameter β (Barill et al. 2018 use 2).
    pub const DEFAULT_BETA: f64 = 2.0;

    /// Prepares `mesh` with β = [`WindingNumber::DEFAULT_BETA`].
    pub fn new(mesh: &TriMesh) -> WindingNumber {
        Self::build(Bvh::new(mesh), Self::DEFAULT_BETA)
    }

    /// Prepares `mesh` with accuracy parameter `beta` (> 0; `f64::INFINITY`
    /// makes every query exact). Bad values give [`crate::ErrorKind::Parameter`].
    pub fn with_beta(mesh: &TriMesh, beta: f64) -> Result<WindingNumber> {
        if beta.is_nan() || beta <= 0.0 {
            return Err(Error::parameter("beta", format!("{beta} is not positive")));
        }
        Ok(Self::build(Bvh::new(mesh), beta))
    }

    /// Takes over a BVH (whose β the caller has validated).
    pub(crate) fn from_bvh(bvh: Bvh, beta: f64) -> WindingNumber {
        Self::build(bvh, beta)
    }

    /// The accuracy parameter β in use.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Distance from `p` to the nearest triangle, searching only within
    /// `max` (returned when nothing is nearer); same units as the mesh.
    pub fn distance_within(&self, p: [f64; 3], max: f64) -> f64 {
        self.bvh.nearest_dist2(p, max * max).sqrt()
    }

    /// Gives the BVH back (for distance queries after the signs are known).
    pub(crate) fn into_bvh(self) -> Bvh {
        self.bvh
    }

    fn build(bvh: Bvh, beta: f64) -> WindingNumber {
        let mut moments = vec![Moments::default(); bvh.nodes.len()];
        if !bvh.nodes.is_empty() {
            compute_moments(&bvh, 0, &mut moments, beta);
        }
        WindingNumber { bvh, moments, beta }
    }

    /// The winding number at `p` (same units as the mesh).
    ///
    /// The far-field terms are summed during the descent; the triangles of
    /// the nodes summed exactly are listed and their solid angles evaluated
    /// afterwards in blocks of 32, vectorized: on a
    /// low-poly mesh, whose large triangles are near most voxels, those are
    /// nearly all of the work.
    pub fn winding(&self, p: [f64; 3]) -> f64 {
        if self.bvh.nodes.is_empty() {
            return 0.0;
        }
        let mut far = 0.0;
        let mut stack: [u32; 128] = [0; 128];
        let mut top = 1usize;
        let mut block = TriBlock::new(p);
        let mut exact = 0.0;
        while top > 0 {
            top -= 1;
            let i = stack[top] as usize;
            let m = &self.moments[i];
            let r = sub(m.centre, p);
            let d2 = dot(r, r);
            if d2 > m.accept2 {
                far += far_field(m, r, d2);
                continue;
            }
            let node = &self.bvh.nodes[i];
            if node.is_leaf() || top + 2 > stack.len() {
                // The stack bound is never reached by a median-split tree
                // (depth ≈ log2 n); if it were, exact summation stays correct.
                let (s, e) = node_range(&self.bvh, i);
                for t in &self.bvh.tris[s..e] {
                    if block.push(t) {
                        exact += block.flush();
                    }
                }
            } else {
                stack[top] = node.a;
                stack[top + 1] = node.b;
                top += 2;
            }
        }
        exact += block.flush();
        (far + exact) * INV_4PI
    }

    /// Winding numbers of many points, in parallel (rayon); the result is the
    /// same whatever the thread count.
    pub fn winding_many(&self, points: &[[f64; 3]]) -> Vec<f64> {
        points.par_iter().map(|&p| self.winding(p)).collect()
    }

    /// True when `p` is inside by the usual rule `w ≥ 0.5`.
    pub fn is_inside(&self, p: [f64; 3]) -> bool {
        self.winding(p) >= 0.5
    }
}

/// The exact winding number at `p`: the O(n) sum of every triangle's signed
/// solid angle over 4π. A reference for tests and small meshes.
pub fn winding_exact(mesh: &TriMesh, p: [f64; 3]) -> f64 {
    (0..mesh.triangle_count())
        .map(|i| solid_angle(&mesh.corners(i), p))
        .sum::<f64>()
        * INV_4PI
}

/// Triangles waiting for their solid angles at one point, structure of
/// arrays (the corners relative to the point).
struct TriBlock {
    p: [f64; 3],
    len: usize,
    c: [[[f64; LANES]; 3]; 3],
}

impl TriBlock {
    fn new(p: [f64; 3]) -> TriBlock {
        TriBlock {
            p,
            len: 0,
            c: [[[0.0; LANES]; 3]; 3],
        }
    }
    /// Adds a triangle; true when the block is full.
    #[inline]
    fn push(&mut self, t: &[[f64; 3]; 3]) -> bool {
        for (v, corner) in t.iter().enumerate() {
            for (k, x) in corner.iter().enumerate() {
                self.c[v][k][self.len] = x - self.p[k];
            }
        }
        self.len += 1;
        self.len == LANES
    }
    /// The sum of the waiting triangles' solid angles, in order; empties the block.
    fn flush(&mut self) -> f64 {
        let mut angles = [0.0; LANES];
        solid_angle_block(&self.c, &mut angles);
        let sum = angles[..self.len].iter().sum();
        self.len = 0;
        sum
    }
}

/// [`solid_angle`] over a block of triangles given by their corners relative
/// to the query point (unused lanes are computed and ignored), with the
/// branch-free `atan2` of `model::fastmath` so the loop vectorizes; compiled
/// for AVX2 as well as the baseline, without fused multiply-add, so both give
/// the same bits.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn solid_angle_block(c: &[[[f64; LANES]; 3]; 3], out: &mut [f64; LANES]) {
    let mut num = [0.0; LANES];
    let mut den = [0.0; LANES];
    for i in 0..LANES {
        let a = [c[0][0][i], c[0][1][i], c[0][2][i]];
        let b = [c[1][0][i], c[1][1][i], c[1][2][i]];
        let cc = [c[2][0][i], c[2][1][i], c[2][2][i]];
        let la = dot(a, a).sqrt();
        let lb = dot(b, b).sqrt();
        let lc = dot(cc, cc).sqrt();
        num[i] = dot(a, cross(b, cc));
        den[i] = la * lb * lc + dot(a, b) * lc + dot(b, cc) * la + dot(cc, a) * lb;
    }
    for i in 0..LANES {
        out[i] = 2.0 * atan2(num[i], den[i]);
    }
}

/// Signed solid angle of triangle `t` seen from `p` (Van Oosterom &
/// Strackee 1983): positive when `p` is behind the counter-clockwise face.
#[inline]
fn solid_angle(t: &[[f64; 3]; 3], p: [f64; 3]) -> f64 {
    let a = sub(t[0], p);
    let b = sub(t[1], p);
    let c = sub(t[2], p);
    let la = dot(a, a).sqrt();
    let lb = dot(b, b).sqrt();
    let lc = dot(c, c).sqrt();
    let num = dot(a, cross(b, c));
    let den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb;
    // atan2(0, 0) = 0: a query exactly on the triangle's plane edge-on counts nothing.
    2.0 * num.atan2(den)
}

/// Two-term Taylor expansion of Σ Aₜ n̂ₜ·(x − q)/|x − q|³ about p̃, with
/// r = p̃ − q (times 4π is the caller's job).
#[inline]
fn far_field(m: &Moments, r: [f64; 3], d2: f64) -> f64 {
    let d = d2.sqrt();
    let inv3 = 1.0 / (d2 * d);
    let inv5 = inv3 / d2;
    let first = dot(m.dipole, r) * inv3;
    let c = &m.second;
    let trace = c[0][0] + c[1][1] + c[2][2];
    let cr = [dot(c[0], r), dot(c[1], r), dot(c[2], r)];
    let second = trace * inv3 - 3.0 * dot(r, cr) * inv5;
    first + second
}

fn compute_moments(bvh: &Bvh, i: usize, out: &mut [Moments], beta: f64) {
    let node = bvh.nodes[i];
    if !node.is_leaf() {
        compute_moments(bvh, node.a as usize, out, beta);
        compute_moments(bvh, node.b as usize, out, beta);
    }
    let s = node_range(bvh, i);
    let tris = &bvh.tris[s.0..s.1];
    // Area-weighted centroid; falls back to the plain mean of the corners when
    // every triangle is degenerate (area 0), so the radius stays meaningful.
    let mut area = 0.0;
    let mut centre = [0.0; 3];
    let mut dipole = [0.0; 3];
    for t in tris {
        let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        let a = 0.5 * dot(n, n).sqrt();
        let c = [0, 1, 2].map(|k| (t[0][k] + t[1][k] + t[2][k]) / 3.0);
        for k in 0..3 {
            centre[k] += a * c[k];
            dipole[k] += 0.5 * n[k];
        }
        area += a;
    }
    if area > 0.0 {
        centre = centre.map(|c| c / area);
    } else {
        let mut m = [0.0; 3];
        for t in tris {
            for v in t {
                for k in 0..3 {
                    m[k] += v[k];
                }
            }
        }
        centre = m.map(|c| c / (3 * tris.len()) as f64);
    }
    let mut second = [[0.0; 3]; 3];
    let mut r2: f64 = 0.0;
    for t in tris {
        let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        let c = [0, 1, 2].map(|k| (t[0][k] + t[1][k] + t[2][k]) / 3.0);
        let off = sub(c, centre);
        for (row, nk) in second.iter_mut().zip(n) {
            for (e, o) in row.iter_mut().zip(off) {
                *e += 0.5 * nk * o;
            }
        }
        for v in t {
            let d = sub(*v, centre);
            r2 = r2.max(dot(d, d));
        }
    }
    let accept2 = if beta.is_infinite() {
        f64::INFINITY
    } else {
        beta * beta * r2
    };
    out[i] = Moments {
        centre,
        dipole,
        second,
        accept2,
    };
}

/// The range of `bvh.tris` below node `i` (leaves of a median-split tree are
/// contiguous, so it is [first leaf start, last leaf end)).
fn node_range(bvh: &Bvh, i: usize) -> (usize, usize) {
    let mut lo = i;
    while !bvh.nodes[lo].is_leaf() {
        lo = bvh.nodes[lo].a as usize;
    }
    let mut hi = i;
    while !bvh.nodes[hi].is_leaf() {
        hi = bvh.nodes[hi].b as usize;
    }
    let l = &bvh.nodes[lo];
    let h = &bvh.nodes[hi];
    (l.a as usize, (h.a + h.count) as usize)
}
