//! Mesh → TSDF (docs/design.md §5): normalize, then sample the truncated signed
//! distance on a vertex-centred grid.
//!
//! # How
//! 1. **Normalize**: centre the mesh's bounding box and scale it uniformly so
//!    its longest edge is [`TsdfOptions::longest_edge`] (1.6, inside
//!    [−1, 1]³), unless [`TsdfOptions::normalization`] fixes the map.
//! 2. **Band**: every triangle's bounding box, dilated by the truncation, is
//!    rasterized into the grid; only the voxels it covers can be nearer to the
//!    surface than the truncation, so only they get a distance query. Every
//!    other voxel's magnitude is the truncation.
//! 3. **Distance**: the exact point–triangle distance to the nearest triangle,
//!    through a BVH, searched within the truncation radius only.
//! 4. **Sign**: negative where the generalized winding number's magnitude is
//!    ≥ 0.5 (so a closed mesh wound inward still has an inside)
//!    ([`super::WindingNumber`]), so open, seam-split and soup meshes get the
//!    right inside. The winding number is a sum over triangles: the closed
//!    components' share is an integer, counted exactly for whole grid rows by
//!    signed ray crossings (`crossings.rs`); when every component is closed
//!    that is the sign. An open component is closed by a cone over its
//!    boundary, counted with the closed ones, and the cone's own winding
//!    number is added back: the hierarchical winding number of the cones
//!    (and of soups, which are not closed this way), evaluated where needed:
//!    band voxels one by one. Away from the band
//!    the winding number is harmonic (no surface passes between the voxels),
//!    so the grid is split into blocks of [`SIGN_BLOCK`]³ voxels, each solved
//!    by recursive bisection: a box without band voxels whose eight corner
//!    values all lie on one side of ½ by more than [`SIGN_MARGIN`] takes that
//!    sign wholesale; any other box is halved, down to single voxels, which
//!    are evaluated. Near the surface this evaluates little more than the
//!    band; far from it, one corner per block.
//!
//! Voxels are computed independently in parallel (rayon) and the result does
//! not depend on the thread count.

use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

use super::bvh::Bvh;
use super::crossings;
use super::grid::{Normalization, Tsdf};
use super::winding::WindingNumber;
use crate::error::{Error, Result};
use crate::limits::Limits;
use crate::model::TriMesh;

/// The memo's mark of a winding number not computed yet (a NaN no query returns).
const NOT_YET: u64 = 0x7ff8_dead_beef_0001;

/// Edge of the blocks whose sign is decided from their corners (voxels).
pub const SIGN_BLOCK: usize = 8;
/// How far from ½ every corner winding number of a band-free block must be
/// for the block to take one sign without per-voxel evaluation.
pub const SIGN_MARGIN: f64 = 0.15;

/// Options of [`compute_tsdf`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct TsdfOptions {
    /// Grid points per axis, N (≥ 2). Default: [`TsdfOptions::DEFAULT_RESOLUTION`] = 100.
    pub resolution: usize,
    /// Truncation distance in voxel spacings. Default: 1.2.
    pub truncation_voxels: f64,
    /// Longest bounding-box edge after normalization, normalized units.
    /// Default: 1.6 (docs/design.md §5). Ignored when [`TsdfOptions::normalization`] is set.
    pub longest_edge: f64,
    /// The grid spans `[lo, hi]` on every axis. Default: [−1, 1].
    pub range: [f64; 2],
    /// A fixed input → normalized map instead of the bounding-box one (to put
    /// several meshes on one grid). Default: `None`.
    pub normalization: Option<Normalization>,
    /// Winding-number accuracy β ([`WindingNumber::DEFAULT_BETA`]). Default: 2.
    pub beta: f64,
    /// Resource budget: N³ must fit `max_sdf_voxels` and `max_alloc`. Default: [`Limits::DEFAULT`].
    pub limits: Limits,
    /// The field of a *shell* around the surface instead of the solid it
    /// bounds: every point within this many voxel spacings of a triangle is
    /// inside, so an open sheet or a wall thinner than a voxel gets an
    /// interior of twice this thickness. The sign then comes from the
    /// distance alone (no winding number). Default: `None` (the solid).
    pub shell_voxels: Option<f64>,
}

impl TsdfOptions {
    /// Default N.
    pub const DEFAULT_RESOLUTION: usize = 100;
    /// Default truncation, in voxel spacings.
    pub const DEFAULT_TRUNCATION_VOXELS: f64 = 1.2;
    /// Default longest edge after normalization.
    pub const DEFAULT_LONGEST_EDGE: f64 = 1.6;
    /// The defaults (docs/design.md §5, matching Marching-Primitives).
    pub const DEFAULT: TsdfOptions = TsdfOptions {
        resolution: Self::DEFAULT_RESOLUTION,
        truncation_voxels: Self::DEFAULT_TRUNCATION_VOXELS,
        longest_edge: Self::DEFAULT_LONGEST_EDGE,
        range: [-1.0, 1.0],
        normalization: None,
        beta: WindingNumber::DEFAULT_BETA,
        limits: Limits::DEFAULT,
        shell_voxels: None,
    };
    /// Sets [`TsdfOptions::resolution`].
    pub const fn with_resolution(mut self, n: usize) -> Self {
        self.resolution = n;
        self
    }
    /// Sets [`TsdfOptions::truncation_voxels`].
    pub const fn with_truncation_voxels(mut self, k: f64) -> Self {
        self.truncation_voxels = k;
        self
    }
    /// Sets [`TsdfOptions::longest_edge`].
    pub const fn with_longest_edge(mut self, edge: f64) -> Self {
        self.longest_edge = edge;
        self
    }
    /// Sets [`TsdfOptions::range`].
    pub const fn with_range(mut self, lo: f64, hi: f64) -> Self {
        self.range = [lo, hi];
        self
    }
    /// Sets [`TsdfOptions::normalization`].
    pub const fn with_normalization(mut self, n: Option<Normalization>) -> Self {
        self.normalization = n;
        self
    }
    /// Sets [`TsdfOptions::beta`].
    pub const fn with_beta(mut self, beta: f64) -> Self {
        self.beta = beta;
        self
    }
    /// Sets [`TsdfOptions::limits`].
    pub const fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }
    /// Sets [`TsdfOptions::shell_voxels`].
    pub const fn with_shell_voxels(mut self, half_thickness: Option<f64>) -> Self {
        self.shell_voxels = half_thickness;
        self
    }

    fn validate(&self) -> Result<()> {
        // values (f32) + band mask + inside flags + the shared winding memo
        // (f64) + the closed components' crossing counts (i16) + per-block
        // signs and prefix sums: about 16 bytes a voxel at the peak.
        super::grid::check_grid(
            self.resolution,
            self.truncation_voxels,
            self.longest_edge,
            self.range,
            self.normalization,
            &self.limits,
            16,
        )?;
        if let Some(s) = self.shell_voxels {
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::parameter(
                    "shell",
                    format!("{s} voxels is not positive and finite"),
                ));
            }
        }
        if self.beta.is_nan() || self.beta <= 0.0 {
            return Err(Error::parameter("beta", format!("{} is not positive", self.beta)));
        }
        Ok(())
    }
}

impl Default for TsdfOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The bounding-box normalization of docs/design.md §5: centre the box, scale its
/// longest edge to `longest_edge`. Errors for an empty or single-point mesh.
pub fn bbox_normalization(mesh: &TriMesh, longest_edge: f64) -> Result<Normalization> {
    let (lo, hi) = mesh
        .bounds()
        .ok_or_else(|| Error::parameter("mesh", "has no triangle to take a distance field of"))?;
    Normalization::of_box(lo, hi, longest_edge)
        .ok_or_else(|| Error::parameter("mesh", "all its vertices coincide; no scale can be chosen"))
}

/// Computes the TSDF of `mesh` (see the module docs for how).
///
/// # Example
/// ```
/// use prim::model::TriMesh;
/// use prim::sdf::{compute_tsdf, TsdfOptions};
/// let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
/// let tsdf = compute_tsdf(&TriMesh::new(p, t)?, &TsdfOptions::DEFAULT.with_resolution(16))?;
/// assert_eq!(tsdf.values().len(), 16 * 16 * 16);
/// # Ok::<(), prim::Error>(())
/// ```
pub fn compute_tsdf(mesh: &TriMesh, options: &TsdfOptions) -> Result<Tsdf> {
    compute_tsdf_with_progress(mesh, options, &|_, _| {})
}

/// [`compute_tsdf`], calling `progress(done, total)` as x-slabs of the grid
/// finish (from several threads; `done` grows to `total`).
pub fn compute_tsdf_with_progress(
    mesh: &TriMesh,
    options: &TsdfOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Tsdf> {
    options.validate()?;
    let norm = match options.normalization {
        Some(m) => m,
        None => bbox_normalization(mesh, options.longest_edge)?,
    };
    if mesh.is_empty() {
        return Err(Error::parameter("mesh", "has no triangle to take a distance field of"));
    }
    let n = options.resolution;
    let [lo, hi] = options.range;
    let h = (hi - lo) / (n - 1) as f64;
    let trunc = options.truncation_voxels * h;
    let tris: Vec<[[f64; 3]; 3]> = (0..mesh.triangle_count())
        .map(|i| mesh.corners(i).map(|p| norm.forward(p)))
        .collect();
    let coord = |i: usize| lo + i as f64 * h;
    if let Some(s) = options.shell_voxels {
        return shell_field(tris, n, [lo, hi], trunc, s * h, norm, progress);
    }
    let band = band_mask(&tris, n, lo, h, trunc);
    let (signs, bvh) = signs(tris, &band, n, options.beta, &coord);

    let mut values = vec![0f32; n * n * n];
    let done = std::sync::atomic::AtomicUsize::new(0);
    values.par_chunks_mut(n * n).enumerate().for_each(|(ix, slab)| {
        let x = coord(ix);
        for iy in 0..n {
            let y = coord(iy);
            for iz in 0..n {
                let i = iy * n + iz;
                let g = (ix * n + iy) * n + iz;
                let mag = if band[g] {
                    let p = [x, y, coord(iz)];
                    bvh.nearest_dist2(p, trunc * trunc).sqrt().min(trunc)
                } else {
                    trunc
                };
                slab[i] = if signs[g] { -mag as f32 } else { mag as f32 };
            }
        }
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(d, n);
    });
    Tsdf::new(n, lo, hi, trunc, norm, values)
}

/// The TSDF of the shell of half-thickness `half` around the triangles
/// ([`TsdfOptions::shell_voxels`]): `clamp(d − half, ±trunc)` with `d` the
/// unsigned distance. Only voxels within `half + trunc` of a triangle can
/// differ from `trunc`, so the band is that wide.
#[allow(clippy::too_many_arguments)]
fn shell_field(
    tris: Vec<[[f64; 3]; 3]>,
    n: usize,
    [lo, hi]: [f64; 2],
    trunc: f64,
    half: f64,
    norm: Normalization,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Tsdf> {
    let h = (hi - lo) / (n - 1) as f64;
    let reach = half + trunc;
    let band = band_mask(&tris, n, lo, h, reach);
    let bvh = Bvh::from_triangles(tris);
    let coord = |i: usize| lo + i as f64 * h;
    let mut values = vec![0f32; n * n * n];
    let done = std::sync::atomic::AtomicUsize::new(0);
    values.par_chunks_mut(n * n).enumerate().for_each(|(ix, slab)| {
        for iy in 0..n {
            for iz in 0..n {
                let g = (ix * n + iy) * n + iz;
                let d = if band[g] {
                    bvh.nearest_dist2([coord(ix), coord(iy), coord(iz)], reach * reach)
                        .sqrt()
                } else {
                    reach
                };
                slab[iy * n + iz] = (d - half).clamp(-trunc, trunc) as f32;
            }
        }
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(d, n);
    });
    Tsdf::new(n, lo, hi, trunc, norm, values)
}

/// Marks the voxels that may lie within `trunc` of some triangle: inside
/// the triangle's bounding box dilated by `trunc` and within `trunc` of its
/// plane (a lower bound on the distance to the triangle, so no voxel of the
/// true band is missed). The plane test matters for large slanted
/// triangles, whose boxes are mostly far from them: every band voxel costs
/// an exact winding number and a nearest-triangle query.
fn band_mask(tris: &[[[f64; 3]; 3]], n: usize, lo: f64, h: f64, trunc: f64) -> Vec<bool> {
    let mut band = vec![false; n * n * n];
    let last = (n - 1) as f64;
    for t in tris {
        let mut r = [(0usize, 0usize); 3];
        let mut empty = false;
        for (k, rk) in r.iter_mut().enumerate() {
            let mn = t[0][k].min(t[1][k]).min(t[2][k]) - trunc;
            let mx = t[0][k].max(t[1][k]).max(t[2][k]) + trunc;
            let a = ((mn - lo) / h).ceil().max(0.0);
            let b = ((mx - lo) / h).floor().min(last);
            if a > b {
                empty = true;
            }
            *rk = (a as usize, b as usize);
        }
        if empty {
            continue;
        }
        // Unit normal; a degenerate triangle keeps its whole box.
        let e1 = [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]];
        let e2 = [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]];
        let c = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        let len = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let plane = (len.is_finite() && len > 0.0).then(|| {
            let nrm = c.map(|v| v / len);
            let off = nrm[0] * t[0][0] + nrm[1] * t[0][1] + nrm[2] * t[0][2];
            (nrm, off)
        });
        // A little slack over rounding: the mask may only be conservative.
        let reach = trunc * (1.0 + 1e-9) + 1e-12;
        for ix in r[0].0..=r[0].1 {
            let x = lo + ix as f64 * h;
            for iy in r[1].0..=r[1].1 {
                let y = lo + iy as f64 * h;
                let (mut za, mut zb) = r[2];
                if let Some((nrm, off)) = plane {
                    // |nrm·p − off| ≤ reach along this z row.
                    let rest = off - nrm[0] * x - nrm[1] * y;
                    if nrm[2].abs() > 1e-12 {
                        let (z0, z1) = ((rest - reach) / nrm[2], (rest + reach) / nrm[2]);
                        let (z0, z1) = (z0.min(z1), z0.max(z1));
                        let a = ((z0 - lo) / h).ceil().max(za as f64);
                        let b = ((z1 - lo) / h).floor().min(zb as f64);
                        if a > b {
                            continue;
                        }
                        (za, zb) = (a as usize, b as usize);
                    } else if rest.abs() > reach {
                        continue;
                    }
                }
                let row = (ix * n + iy) * n;
                band[row + za..=row + zb].fill(true);
            }
        }
    }
    band
}

/// Inside flags (|winding number| ≥ ½) for every voxel, and the BVH of all
/// triangles for the distances (module docs, step 4): the closed components,
/// and the open ones closed by a cone over their boundary, count exactly by
/// ray crossings ([`super::crossings`]); the winding number of the rest (the
/// cones, and soups) is added where the blocks need it. When the crossings
/// cannot be used, the winding number of every triangle signs every voxel.
fn signs(
    tris: Vec<[[f64; 3]; 3]>,
    band: &[bool],
    n: usize,
    beta: f64,
    coord: &(dyn Fn(usize) -> f64 + Sync),
) -> (Vec<bool>, Bvh) {
    // |w|, as `prim eval` does: a closed mesh wound inward has w = −1
    // inside, and is still a solid (the CLI warns about it).
    let (closed, rest) = crossings::split_closed(&tris);
    let counts = if closed.is_empty() {
        None
    } else {
        crossings::grid_winding(&closed, n, coord)
    };
    match counts {
        Some(w) if rest.is_empty() => (w.par_iter().map(|&v| v != 0).collect(), Bvh::from_triangles(tris)),
        Some(w) => {
            let rest = WindingNumber::from_bvh(Bvh::from_triangles(rest), beta);
            let field = |g: usize, p: [f64; 3]| (f64::from(w[g]) + rest.winding(p)).abs();
            (sign_field(&field, band, n, coord), Bvh::from_triangles(tris))
        }
        None => {
            let wn = WindingNumber::from_bvh(Bvh::from_triangles(tris), beta);
            let field = |_: usize, p: [f64; 3]| wn.winding(p).abs();
            (sign_field(&field, band, n, coord), wn.into_bvh())
        }
    }
}

/// |Winding number| at voxel `g` (its index and its point).
type Field<'a> = dyn Fn(usize, [f64; 3]) -> f64 + Sync + 'a;

/// Inside flags (|winding number| ≥ ½) for every voxel, by blocks (module docs).
fn sign_field(wn: &Field, band: &[bool], n: usize, coord: &(dyn Fn(usize) -> f64 + Sync)) -> Vec<bool> {
    let nb = (n - 1).div_ceil(SIGN_BLOCK);
    let blocks: Vec<[usize; 3]> = (0..nb * nb * nb)
        .map(|i| [i / (nb * nb), (i / nb) % nb, i % nb])
        .collect();
    // Winding numbers computed so far, shared by all blocks (f64 bits, NaN:
    // not yet): neighbouring blocks share a face, and near the surface nearly
    // every voxel of a face is evaluated. Two threads may compute the same
    // voxel at once; both store the same bits, so the result stays the same.
    let memo: Vec<AtomicU64> = (0..n * n * n).map(|_| AtomicU64::new(NOT_YET)).collect();
    let solved: Vec<Block> = blocks
        .par_iter()
        .map(|b| {
            let lo = b.map(|k| k * SIGN_BLOCK);
            let hi = lo.map(|k| (k + SIGN_BLOCK).min(n - 1));
            // Keep only the signs: the prefix sums are 4 bytes a voxel.
            let mut b = Block::solve(wn, band, &memo, n, coord, lo, hi);
            b.band_sum = Vec::new();
            b
        })
        .collect();
    // Each block owns [lo, hi) on every axis, and the last block also hi = N − 1,
    // so every voxel is written exactly once.
    let mut inside = vec![false; n * n * n];
    for blk in &solved {
        let own = |k: usize| if blk.hi[k] == n - 1 { blk.hi[k] + 1 } else { blk.hi[k] };
        for x in blk.lo[0]..own(0) {
            for y in blk.lo[1]..own(1) {
                for z in blk.lo[2]..own(2) {
                    inside[(x * n + y) * n + z] = blk.get([x, y, z]);
                }
            }
        }
    }
    inside
}

/// One block of the sign field, solved by recursive subdivision: a box whose
/// voxels are all outside the band and whose corners agree (with margin)
/// takes their sign; otherwise it is split in two along every axis longer
/// than one voxel, down to single voxels, which are evaluated.
struct Block {
    lo: [usize; 3],
    hi: [usize; 3],
    /// Side lengths + 1 (the block includes both ends).
    dim: [usize; 3],
    /// The grid's N.
    n: usize,
    /// 0 unknown, 1 inside, 2 outside.
    sign: Vec<u8>,
    /// Prefix sums of band flags over the block, (dim + 1)³.
    band_sum: Vec<u32>,
}

impl Block {
    fn solve(
        wn: &Field,
        band: &[bool],
        memo: &[AtomicU64],
        n: usize,
        coord: &(dyn Fn(usize) -> f64 + Sync),
        lo: [usize; 3],
        hi: [usize; 3],
    ) -> Block {
        let dim = [0, 1, 2].map(|k| hi[k] - lo[k] + 1);
        let cells = dim[0] * dim[1] * dim[2];
        let (sx, sy, sz) = (dim[0] + 1, dim[1] + 1, dim[2] + 1);
        let mut band_sum = vec![0u32; sx * sy * sz];
        for x in 1..sx {
            for y in 1..sy {
                for z in 1..sz {
                    let g = ((lo[0] + x - 1) * n + lo[1] + y - 1) * n + lo[2] + z - 1;
                    let at = |a: usize, b: usize, c: usize| band_sum[(a * sy + b) * sz + c];
                    let v = band[g] as u32 + at(x - 1, y, z) + at(x, y - 1, z) + at(x, y, z - 1)
                        - at(x - 1, y - 1, z)
                        - at(x - 1, y, z - 1)
                        - at(x, y - 1, z - 1)
                        + at(x - 1, y - 1, z - 1);
                    band_sum[(x * sy + y) * sz + z] = v;
                }
            }
        }
        let mut blk = Block {
            lo,
            hi,
            dim,
            n,
            sign: vec![0; cells],
            band_sum,
        };
        blk.recurse(wn, memo, coord, [0; 3], [dim[0] - 1, dim[1] - 1, dim[2] - 1]);
        blk
    }

    fn local(&self, p: [usize; 3]) -> usize {
        (p[0] * self.dim[1] + p[1]) * self.dim[2] + p[2]
    }

    fn get(&self, g: [usize; 3]) -> bool {
        self.sign[self.local([0, 1, 2].map(|k| g[k] - self.lo[k]))] == 1
    }

    fn winding(&self, wn: &Field, memo: &[AtomicU64], coord: &(dyn Fn(usize) -> f64 + Sync), p: [usize; 3]) -> f64 {
        let g = [0, 1, 2].map(|k| self.lo[k] + p[k]);
        let index = (g[0] * self.n + g[1]) * self.n + g[2];
        let slot = &memo[index];
        let known = slot.load(Ordering::Relaxed);
        if known != NOT_YET {
            return f64::from_bits(known);
        }
        let w = wn(index, g.map(coord));
        slot.store(w.to_bits(), Ordering::Relaxed);
        w
    }

    /// Number of band voxels in the inclusive local box [a, b].
    fn band_count(&self, a: [usize; 3], b: [usize; 3]) -> u32 {
        let (sy, sz) = (self.dim[1] + 1, self.dim[2] + 1);
        let s = |x: usize, y: usize, z: usize| self.band_sum[(x * sy + y) * sz + z] as i64;
        let (x0, y0, z0) = (a[0], a[1], a[2]);
        let (x1, y1, z1) = (b[0] + 1, b[1] + 1, b[2] + 1);
        let v = s(x1, y1, z1) - s(x0, y1, z1) - s(x1, y0, z1) - s(x1, y1, z0)
            + s(x0, y0, z1)
            + s(x0, y1, z0)
            + s(x1, y0, z0)
            - s(x0, y0, z0);
        v as u32
    }

    fn recurse(
        &mut self,
        wn: &Field,
        memo: &[AtomicU64],
        coord: &(dyn Fn(usize) -> f64 + Sync),
        a: [usize; 3],
        b: [usize; 3],
    ) {
        let mut all_in = true;
        let mut all_out = true;
        // In a box of at most 2 voxels per axis the corners are all its voxels.
        let mut corner_in = [false; 8];
        for (k, inside) in corner_in.iter_mut().enumerate() {
            let p = [0, 1, 2].map(|d| if (k >> d) & 1 == 1 { b[d] } else { a[d] });
            let w = self.winding(wn, memo, coord, p);
            *inside = w >= 0.5;
            all_in &= w >= 0.5 + SIGN_MARGIN;
            all_out &= w < 0.5 - SIGN_MARGIN;
        }
        let small = (0..3).all(|d| b[d] - a[d] <= 1);
        if small || ((all_in || all_out) && self.band_count(a, b) == 0) {
            for x in a[0]..=b[0] {
                for y in a[1]..=b[1] {
                    for z in a[2]..=b[2] {
                        let i = self.local([x, y, z]);
                        // A box of at most 2 per axis has only corners: exact values.
                        let corner = (x != a[0]) as usize | ((y != a[1]) as usize) << 1 | ((z != a[2]) as usize) << 2;
                        let inside = if small { corner_in[corner] } else { all_in };
                        self.sign[i] = if inside { 1 } else { 2 };
                    }
                }
            }
            return;
        }
        // Split every axis longer than one voxel at its middle.
        let mids = [0, 1, 2].map(|d| {
            if b[d] - a[d] >= 2 {
                Some((a[d] + b[d]) / 2)
            } else {
                None
            }
        });
        for k in 0..8 {
            let mut sa = a;
            let mut sb = b;
            let mut skip = false;
            for d in 0..3 {
                match (mids[d], (k >> d) & 1) {
                    (Some(m), 0) => sb[d] = m,
                    (Some(m), _) => sa[d] = m,
                    (None, 0) => {}
                    (None, _) => skip = true,
                }
            }
            if !skip {
                self.recurse(wn, memo, coord, sa, sb);
            }
        }
    }
}
