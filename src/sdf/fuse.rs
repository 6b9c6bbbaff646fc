//! Depth maps + cameras → TSDF: weighted fusion after Curless & Levoy (1996),
//! as KinectFusion and Open3D's TSDF volumes do it, with space carving.
//!
//! The grid is [`compute_tsdf`](super::compute_tsdf)'s: vertex-centred
//! `linspace(lo, hi, N)` per axis in a normalized frame (the object's box
//! centred, its longest edge scaled to 1.6), values in normalized units,
//! negative inside, clamped to ±truncation. Everything downstream (fit,
//! import, `.npy` + sidecar) is unchanged.
//!
//! # How
//! For each voxel centre `p` and each view, `p` is taken into the camera's
//! frame and projected to its pixel (nearest pixel, [`crate::io::views`]'
//! ray convention). With the pixel's z-depth `d` and the voxel's `z`, the
//! projective distance is `sdf = d − z` (positive in front of the surface),
//! corrected by the cosine `c` between the pixel's ray and the surface normal
//! estimated from the depth map (`s = c · sdf`, so oblique views do not
//! overstate distances), in normalized units. Then, with truncation `μ`:
//! - `s > μ`: the view saw the voxel empty (a *free* vote); it adds `+μ`
//!   with weight 1, as KinectFusion's truncated `+1`;
//! - `−μ ≤ s ≤ μ` (and `sdf ≥ −4μ`): a *band* sample, `D ← D + c·s`,
//!   `W ← W + c` (the update `D ← (W·D + w·d)/(W + w)` kept as sums);
//! - `s < −μ`: the voxel is hidden behind the surface (an *occluded* vote);
//! - a pixel with no depth: nothing, unless the frame's mask says the pixel
//!   is background, which is a free vote (the whole ray is empty).
//!
//! A voxel's value is `D / W` when at least
//! [`FuseOptions::min_support`] views saw it free or near the surface, or
//! when fewer than that many saw it occluded; else `−μ` when some view saw it
//! occluded (the object's deep inside, which no camera sees); else `+μ`:
//! a voxel no view saw is unknown and taken as outside. Requiring two views'
//! support before a voxel that others see occluded counts as empty is what
//! keeps one view with a wrong pose from carving the object.
//!
//! The normalization (unless given) comes from the measured points: a coarse
//! 48³ pass over the box of all back-projected depth samples finds the
//! object, and the box of the samples within its inside region (widened by
//! two coarse voxels) sets the frame, so a stray view's samples elsewhere
//! do not inflate it.

use super::grid::{check_grid, Normalization, Tsdf};
use crate::error::{Error, Result};
use crate::io::views::View;
use crate::limits::Limits;
use crate::model::mat3::inverse3;
use rayon::prelude::*;

/// Options of [`fuse_views`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct FuseOptions {
    /// Grid points per axis, N (≥ 2). Default: 100.
    pub resolution: usize,
    /// Truncation in voxel spacings. Default: 1.2 (as `prim tsdf`).
    pub truncation_voxels: f64,
    /// Longest edge of the object's box after normalization. Default: 1.6.
    pub longest_edge: f64,
    /// The grid spans `[lo, hi]` on every axis. Default: [−1, 1].
    pub range: [f64; 2],
    /// A fixed input → normalized map (to fuse onto another grid's frame,
    /// e.g. a mesh's `prim tsdf` grid). Default: `None`, from the depth.
    pub normalization: Option<Normalization>,
    /// Views that must see a voxel free or near the surface before the
    /// views that see it hidden are outvoted (see the module docs). Default: 2.
    pub min_support: u32,
    /// Resource budget: N³ against `max_sdf_voxels` and `max_alloc`. Default: [`Limits::DEFAULT`].
    pub limits: Limits,
}

impl FuseOptions {
    /// The defaults.
    pub const DEFAULT: FuseOptions = FuseOptions {
        resolution: 100,
        truncation_voxels: 1.2,
        longest_edge: 1.6,
        range: [-1.0, 1.0],
        normalization: None,
        min_support: 2,
        limits: Limits::DEFAULT,
    };
    /// Sets [`FuseOptions::resolution`].
    pub const fn with_resolution(mut self, n: usize) -> Self {
        self.resolution = n;
        self
    }
    /// Sets [`FuseOptions::truncation_voxels`].
    pub const fn with_truncation_voxels(mut self, k: f64) -> Self {
        self.truncation_voxels = k;
        self
    }
    /// Sets [`FuseOptions::normalization`].
    pub const fn with_normalization(mut self, n: Option<Normalization>) -> Self {
        self.normalization = n;
        self
    }
}

impl Default for FuseOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What [`fuse_views`] saw.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FuseReport {
    /// Views fused.
    pub views: usize,
    /// Depth samples with a measurement, over all views.
    pub measured_pixels: u64,
    /// Voxels with a band value (some view saw the surface near them).
    pub band_voxels: u64,
    /// Voxels taken as inside.
    pub inside_voxels: u64,
    /// Voxels no view saw (taken as outside).
    pub unknown_voxels: u64,
}

/// One view, prepared for projection.
struct Camera<'a> {
    /// World → camera: `q = inv · (p − t)`.
    inv: [[f64; 3]; 3],
    t: [f64; 3],
    fl_x: f64,
    fl_y: f64,
    cx: f64,
    cy: f64,
    w: usize,
    h: usize,
    depth: &'a [f32],
    mask: Option<&'a [bool]>,
    /// Per pixel: the depth and |cos| between the ray and the estimated
    /// surface normal, side by side so the fusion loop reads one cache line.
    samples: Vec<[f32; 2]>,
}

impl<'a> Camera<'a> {
    fn new(v: &'a View, index: usize) -> Result<Camera<'a>> {
        let (r, t) = v.pose();
        let inv = inverse3(&r).ok_or_else(|| {
            Error::parameter(
                "views",
                format!("frame {index} ({}): the pose is not invertible", v.name),
            )
        })?;
        let k = v.intrinsics;
        let expected = k.w * k.h;
        if v.depth.len() != expected || v.mask.as_ref().is_some_and(|m| m.len() != expected) {
            return Err(Error::parameter(
                "views",
                format!("frame {index} ({}): the depth or mask does not have w·h pixels", v.name),
            ));
        }
        let mut cam = Camera {
            inv,
            t,
            fl_x: k.fl_x,
            fl_y: k.fl_y,
            cx: k.cx,
            cy: k.cy,
            w: k.w,
            h: k.h,
            depth: &v.depth,
            mask: v.mask.as_deref(),
            samples: Vec::new(),
        };
        cam.samples = v.depth.iter().zip(cam.cosines()).map(|(&d, c)| [d, c]).collect();
        Ok(cam)
    }

    /// The pixel's point in camera coordinates at depth `z`.
    fn point(&self, i: usize, j: usize, z: f64) -> [f64; 3] {
        let x = (i as f64 + 0.5 - self.cx) / self.fl_x;
        let y = -(j as f64 + 0.5 - self.cy) / self.fl_y;
        [x * z, y * z, -z]
    }

    /// |cos| of the angle between each pixel's ray and the surface normal
    /// estimated from the neighbouring depths (central differences, one-sided
    /// at gaps); 1 where no neighbour has depth. At least 0.1, so a grazing
    /// view still counts a little.
    fn cosines(&self) -> Vec<f32> {
        let (w, h) = (self.w, self.h);
        let at = |i: usize, j: usize| -> Option<[f64; 3]> {
            let d = self.depth[j * w + i];
            d.is_finite().then(|| self.point(i, j, d as f64))
        };
        let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        (0..w * h)
            .into_par_iter()
            .map(|p| {
                let (i, j) = (p % w, p / w);
                let Some(c) = at(i, j) else { return 1.0 };
                // The nearer of the two neighbours on each axis: across a
                // silhouette the farther one lies on another surface.
                let pick = |a: Option<[f64; 3]>, b: Option<[f64; 3]>| -> Option<[f64; 3]> {
                    match (a, b) {
                        (Some(a), Some(b)) => {
                            let (da, db) = (sub(a, c), sub(b, c));
                            let (na, nb) = (
                                da.iter().map(|x| x * x).sum::<f64>(),
                                db.iter().map(|x| x * x).sum::<f64>(),
                            );
                            Some(if na <= nb { da } else { [-db[0], -db[1], -db[2]] })
                        }
                        (Some(a), None) => Some(sub(a, c)),
                        (None, Some(b)) => {
                            let d = sub(b, c);
                            Some([-d[0], -d[1], -d[2]])
                        }
                        (None, None) => None,
                    }
                };
                let right = if i + 1 < w { at(i + 1, j) } else { None };
                let left = if i > 0 { at(i - 1, j) } else { None };
                let down = if j + 1 < h { at(i, j + 1) } else { None };
                let up = if j > 0 { at(i, j - 1) } else { None };
                let (Some(du), Some(dv)) = (pick(right, left), pick(down, up)) else {
                    return 1.0;
                };
                let n = [
                    du[1] * dv[2] - du[2] * dv[1],
                    du[2] * dv[0] - du[0] * dv[2],
                    du[0] * dv[1] - du[1] * dv[0],
                ];
                let nn = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                let cn = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                if !(nn > 0.0 && cn > 0.0) {
                    return 1.0;
                }
                let cos = ((n[0] * c[0] + n[1] * c[1] + n[2] * c[2]) / (nn * cn)).abs();
                cos.clamp(0.1, 1.0) as f32
            })
            .collect()
    }

    /// A world point in camera coordinates.
    #[inline]
    fn to_camera(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.t[0], p[1] - self.t[1], p[2] - self.t[2]];
        let m = &self.inv;
        [
            m[0][0] * d[0] + m[0][1] * d[1] + m[0][2] * d[2],
            m[1][0] * d[0] + m[1][1] * d[1] + m[1][2] * d[2],
            m[2][0] * d[0] + m[2][1] * d[1] + m[2][2] * d[2],
        ]
    }

    /// The pixel a point in camera coordinates falls on and its z in front
    /// of the camera.
    #[inline]
    fn project(&self, q: [f64; 3]) -> Option<(usize, f64)> {
        let z = -q[2];
        if z.is_nan() || z <= 1e-12 {
            return None;
        }
        let u = self.fl_x * q[0] / z + self.cx;
        let v = -self.fl_y * q[1] / z + self.cy;
        if !(u >= 0.0 && v >= 0.0 && u < self.w as f64 && v < self.h as f64) {
            return None;
        }
        Some((v as usize * self.w + u as usize, z))
    }

    /// Every measured sample's world point.
    fn points(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        let r = inverse3(&self.inv).unwrap_or([[0.0; 3]; 3]);
        (0..self.w * self.h).filter_map(move |p| {
            let d = self.depth[p];
            if !d.is_finite() || self.mask.is_some_and(|m| !m[p]) {
                return None;
            }
            let q = self.point(p % self.w, p / self.w, d as f64);
            Some([
                r[0][0] * q[0] + r[0][1] * q[1] + r[0][2] * q[2] + self.t[0],
                r[1][0] * q[0] + r[1][1] * q[1] + r[1][2] * q[2] + self.t[1],
                r[2][0] * q[0] + r[2][1] * q[1] + r[2][2] * q[2] + self.t[2],
            ])
        })
    }
}

/// Per-voxel evidence of all views.
#[derive(Default, Clone, Copy)]
struct Votes {
    d: f64,
    w: f64,
    band: u32,
    free: u32,
    occluded: u32,
}

/// Fuses `views` into a TSDF on [`FuseOptions`]' grid; `progress(done,
/// total)` is called as x-slabs finish.
pub fn fuse_views(
    views: &[View],
    opts: &FuseOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Tsdf, FuseReport)> {
    let n = opts.resolution;
    // values (f32) + per-slab votes, which are n² not n³.
    check_grid(
        n,
        opts.truncation_voxels,
        opts.longest_edge,
        opts.range,
        opts.normalization,
        &opts.limits,
        4,
    )?;
    if views.is_empty() {
        return Err(Error::parameter("views", "no view to fuse"));
    }
    let cams: Vec<Camera<'_>> = views
        .iter()
        .enumerate()
        .map(|(i, v)| Camera::new(v, i))
        .collect::<Result<_>>()?;
    let measured: u64 = cams.iter().map(|c| c.points().count() as u64).sum();
    if measured == 0 {
        return Err(Error::parameter(
            "views",
            "no depth sample with a measurement in any view",
        ));
    }
    let norm = match opts.normalization {
        Some(m) => m,
        None => normalization_from_depth(&cams, opts)?,
    };
    let (tsdf, report) = fuse_on_grid(&cams, norm, n, opts, progress)?;
    Ok((
        tsdf,
        FuseReport {
            views: views.len(),
            measured_pixels: measured,
            ..report
        },
    ))
}

fn box_normalization(lo: [f64; 3], hi: [f64; 3], longest_edge: f64) -> Result<Normalization> {
    Normalization::of_box(lo, hi, longest_edge)
        .ok_or_else(|| Error::parameter("views", "the depth samples span no volume; no scale can be chosen"))
}

fn bounds(points: impl Iterator<Item = [f64; 3]>) -> Option<([f64; 3], [f64; 3])> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut any = false;
    for p in points {
        any = true;
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    any.then_some((lo, hi))
}

/// The frame of the object the views agree on (module docs).
fn normalization_from_depth(cams: &[Camera<'_>], opts: &FuseOptions) -> Result<Normalization> {
    let all = bounds(cams.iter().flat_map(|c| c.points()))
        .ok_or_else(|| Error::parameter("views", "no depth sample with a measurement in any view"))?;
    let coarse_n = 48usize;
    let coarse = box_normalization(all.0, all.1, opts.longest_edge)?;
    let (grid, _) = fuse_on_grid(cams, coarse, coarse_n, opts, &|_, _| {})?;
    let mut ilo = [usize::MAX; 3];
    let mut ihi = [0usize; 3];
    for ix in 0..coarse_n {
        for iy in 0..coarse_n {
            for iz in 0..coarse_n {
                if grid.get(ix, iy, iz) < 0.0 {
                    for (k, i) in [ix, iy, iz].into_iter().enumerate() {
                        ilo[k] = ilo[k].min(i);
                        ihi[k] = ihi[k].max(i);
                    }
                }
            }
        }
    }
    if ilo[0] == usize::MAX {
        // Nothing inside at the coarse level (a sheet seen edge-on, say):
        // every sample counts.
        return Ok(coarse);
    }
    let h = grid.spacing();
    let widen = 2.0 * h;
    let lo_n = ilo.map(|i| grid.coord(i) - widen);
    let hi_n = ihi.map(|i| grid.coord(i) + widen);
    let lo_w = coarse.inverse(lo_n);
    let hi_w = coarse.inverse(hi_n);
    let inside = |p: &[f64; 3]| (0..3).all(|k| p[k] >= lo_w[k] && p[k] <= hi_w[k]);
    let (lo, hi) = bounds(cams.iter().flat_map(|c| c.points()).filter(inside)).unwrap_or(all);
    box_normalization(lo, hi, opts.longest_edge)
}

fn fuse_on_grid(
    cams: &[Camera<'_>],
    norm: Normalization,
    n: usize,
    opts: &FuseOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Tsdf, FuseReport)> {
    let [lo, hi] = opts.range;
    let h = (hi - lo) / (n - 1) as f64;
    let mu = opts.truncation_voxels * h;
    let support = opts.min_support;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut values = vec![0f32; n * n * n];
    let counts: Vec<[u64; 3]> = values
        .par_chunks_mut(n * n)
        .enumerate()
        .map(|(ix, slab)| {
            let mut c = [0u64; 3];
            let x = lo + ix as f64 * h;
            // Camera-outer over the slab: each view's depth and cosine images
            // are then read along coherent lines instead of 48 images per
            // voxel, and a voxel row's camera coordinates are affine in iz
            // (q0 + iz·dq), so the pose is applied twice per row, not per
            // voxel. Votes still add in view order: same sums as voxel-outer.
            //
            // Rows go in blocks of ROWS: the pixels a block of rows projects
            // to stay in cache across the block, where a whole slab's
            // footprint in 48 images would not.
            const ROWS: usize = 8;
            let mut votes = vec![Votes::default(); n * n];
            for rows in (0..n).step_by(ROWS).map(|r| r..(r + ROWS).min(n)) {
                for cam in cams {
                    for iy in rows.clone() {
                        let y = lo + iy as f64 * h;
                        let q0 = cam.to_camera(norm.inverse([x, y, lo]));
                        let q1 = cam.to_camera(norm.inverse([x, y, lo + h]));
                        let dq = [q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]];
                        for iz in 0..n {
                            let t = iz as f64;
                            let q = [q0[0] + t * dq[0], q0[1] + t * dq[1], q0[2] + t * dq[2]];
                            let v = &mut votes[iy * n + iz];
                            let Some((pix, zc)) = cam.project(q) else { continue };
                            let [d, cos] = cam.samples[pix];
                            if !d.is_finite() {
                                if cam.mask.is_some_and(|m| !m[pix]) {
                                    v.free += 1;
                                    v.d += mu;
                                    v.w += 1.0;
                                }
                                continue;
                            }
                            let sdf = (d as f64 - zc) * norm.scale;
                            let cos = cos as f64;
                            let s = sdf * cos;
                            if s > mu {
                                v.free += 1;
                                v.d += mu;
                                v.w += 1.0;
                            } else if s >= -mu && sdf >= -4.0 * mu {
                                v.band += 1;
                                v.d += s * cos;
                                v.w += cos;
                            } else {
                                v.occluded += 1;
                            }
                        }
                    }
                }
            }
            for iy in 0..n {
                for iz in 0..n {
                    let v = votes[iy * n + iz];
                    let seen = v.band + v.free;
                    let value = if v.w > 0.0 && (seen >= support || v.occluded < support) {
                        if v.band > 0 {
                            c[0] += 1;
                        }
                        (v.d / v.w).clamp(-mu, mu)
                    } else if v.occluded > 0 {
                        -mu
                    } else {
                        c[2] += 1;
                        mu
                    };
                    if value < 0.0 {
                        c[1] += 1;
                    }
                    slab[iy * n + iz] = value as f32;
                }
            }
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(k, n);
            c
        })
        .collect();
    let sum = |k: usize| counts.iter().map(|c| c[k]).sum::<u64>();
    let tsdf = Tsdf::new(n, lo, hi, mu, norm, values)?;
    Ok((
        tsdf,
        FuseReport {
            views: cams.len(),
            measured_pixels: 0,
            band_voxels: sum(0),
            inside_voxels: sum(1),
            unknown_voxels: sum(2),
        },
    ))
}
