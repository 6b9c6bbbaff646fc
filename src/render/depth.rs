//! Depth maps of a mesh from many views, in the `transforms.json` convention
//! of [`crate::io::views`] (`prim render-depth`): what a multi-view
//! generator hands to `prim fuse`, made from a mesh so the whole path can be
//! tested without one.
//!
//! Views sit on rings around the bounding box's centre, each looking at it
//! with the [`raster::Camera`] of `prim render` (three radii away, the box
//! filling the image). By default 8 azimuths × 6 elevations (−62.5° to
//! 62.5° in steps of 25°, every other ring turned by half a step), as the
//! paper's 48 views. A view count that is not a multiple of 8 is spread over
//! the sphere on a Fibonacci spiral instead. Depth is z-depth along each
//! camera's optical axis (the rasterizer's perspective-correct view depth
//! at the pixel centre); the mask marks the pixels the mesh covers.

use super::raster::{self, rasterize, Camera};
use crate::error::{Error, Result};
use crate::io::views::{Intrinsics, View};
use crate::model::TriMesh;
use rayon::prelude::*;

/// Options of [`render_depth_views`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct DepthViewsOptions {
    /// Number of views. Default: 48 (8 azimuths × 6 elevations).
    pub views: usize,
    /// Image side, pixels (square images). Default: 512.
    pub size: u32,
    /// Write object masks. Default: true.
    pub masks: bool,
}

impl DepthViewsOptions {
    /// The defaults.
    pub const DEFAULT: DepthViewsOptions = DepthViewsOptions {
        views: 48,
        size: 512,
        masks: true,
    };
}

impl Default for DepthViewsOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Azimuth and elevation, degrees, of each of `n` views (module docs).
pub fn view_angles(n: usize) -> Vec<raster::View> {
    if n.is_multiple_of(8) && n > 0 {
        let rings = n / 8;
        let step = if rings > 1 { 125.0 / (rings - 1) as f64 } else { 0.0 };
        let mut out = Vec::with_capacity(n);
        for r in 0..rings {
            let el = if rings > 1 { -62.5 + step * r as f64 } else { 20.0 };
            for a in 0..8 {
                let az = 45.0 * (a as f64 + 0.5 * (r % 2) as f64);
                out.push(raster::View::new(az, el));
            }
        }
        out
    } else {
        // Fibonacci spiral: even coverage of the sphere for any count.
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|i| {
                let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let el = y.asin().to_degrees().clamp(-89.0, 89.0);
                let az = (golden * i as f64).to_degrees().rem_euclid(360.0);
                raster::View::new(az, el)
            })
            .collect()
    }
}

/// Renders `mesh` from [`DepthViewsOptions::views`] directions into depth
/// views (camera-to-world, intrinsics, z-depth, mask), in the mesh's units.
pub fn render_depth_views(mesh: &TriMesh, opts: &DepthViewsOptions) -> Result<Vec<View>> {
    if opts.views == 0 || opts.views > 10_000 {
        return Err(Error::parameter(
            "views",
            format!("{}: between 1 and 10000", opts.views),
        ));
    }
    if opts.size == 0 || opts.size > raster::MAX_SIDE {
        return Err(Error::parameter(
            "size",
            format!("{} pixels: between 1 and {}", opts.size, raster::MAX_SIDE),
        ));
    }
    let (lo, hi) = mesh
        .bounds()
        .ok_or_else(|| Error::parameter("mesh", "has no triangle to render"))?;
    let positions = mesh.positions();
    let triangles = mesh.triangles();
    view_angles(opts.views)
        .into_par_iter()
        .enumerate()
        .map(|(k, angles)| {
            let cam = Camera::looking_at_box(lo, hi, angles, opts.size, opts.size);
            let frame = rasterize(&cam, positions, triangles)?;
            let depth: Vec<f32> = frame
                .depth
                .iter()
                .map(|&d| if d.is_finite() { d } else { f32::NAN })
                .collect();
            let mask = opts
                .masks
                .then(|| frame.triangle.iter().map(|&t| t != raster::Frame::NONE).collect());
            let (w, h) = (cam.width() as usize, cam.height() as usize);
            Ok(View {
                name: format!("view {k}"),
                camera_to_world: camera_to_world(&cam),
                intrinsics: Intrinsics {
                    fl_x: focal(&cam),
                    fl_y: focal(&cam),
                    cx: 0.5 * w as f64,
                    cy: 0.5 * h as f64,
                    w,
                    h,
                },
                depth,
                mask,
            })
        })
        .collect()
}

/// The camera's pose in OpenGL camera axes: columns right, up, −forward
/// (the camera looks along its −Z) and the eye.
fn camera_to_world(cam: &Camera) -> [[f64; 4]; 4] {
    // direction_to_view(e_k) is column k of the matrix whose rows are
    // right, up and forward.
    let cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(|e| cam.direction_to_view(e));
    let eye = cam.eye();
    let mut m = [[0.0; 4]; 4];
    for (r, row) in m.iter_mut().take(3).enumerate() {
        *row = [cols[r][0], cols[r][1], -cols[r][2], eye[r]];
    }
    m[3] = [0.0, 0.0, 0.0, 1.0];
    m
}

/// The focal length in pixels: a point one unit ahead and one unit right
/// of the eye projects `focal` pixels right of the image centre.
fn focal(cam: &Camera) -> f64 {
    let m = camera_to_world(cam);
    let eye = cam.eye();
    let p = [0, 1, 2].map(|k| eye[k] + m[k][0] - m[k][2]);
    cam.project(p).map_or(1.0, |q| q[0] - 0.5 * f64::from(cam.width()))
}

/// A 16-bit PNG depth scale (world units per sample unit) that holds every
/// finite depth of `views`: a power of ten, so the files read as round numbers.
pub fn png_depth_scale(views: &[View]) -> f64 {
    let max = views
        .iter()
        .flat_map(|v| v.depth.iter())
        .filter(|d| d.is_finite())
        .fold(0.0f64, |m, &d| m.max(d as f64));
    if max <= 0.0 {
        return 1e-3;
    }
    10f64.powf((max / 65_000.0).log10().ceil())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_views_are_eight_azimuths_by_six_elevations() {
        let v = view_angles(48);
        assert_eq!(v.len(), 48);
        let mut els: Vec<i64> = v.iter().map(|a| (a.elevation * 10.0).round() as i64).collect();
        els.dedup();
        assert_eq!(els, vec![-625, -375, -125, 125, 375, 625]);
        assert_eq!(view_angles(13).len(), 13);
    }

    #[test]
    fn pose_and_focal_reproduce_the_rasterizer_projection() {
        let cam = Camera::looking_at_box(
            [-1.0, -0.5, -0.2],
            [1.0, 0.5, 0.2],
            raster::View::new(30.0, 20.0),
            64,
            48,
        );
        let m = camera_to_world(&cam);
        let f = focal(&cam);
        for p in [[0.3, 0.2, -0.1], [-0.9, 0.4, 0.2], [0.0, 0.0, 0.0]] {
            // World → camera with the inverse of the rigid pose (its transpose).
            let d = [0, 1, 2].map(|k| p[k] - m[k][3]);
            let q = [0, 1, 2].map(|c| (0..3).map(|r| m[r][c] * d[r]).sum::<f64>());
            let z = -q[2];
            let u = f * q[0] / z + 32.0;
            let v = -f * q[1] / z + 24.0;
            let want = cam.project(p).unwrap();
            assert!(
                (u - want[0]).abs() < 1e-9 && (v - want[1]).abs() < 1e-9,
                "{u} {v} {want:?}"
            );
            assert!((z - want[2]).abs() < 1e-9);
        }
    }
}
