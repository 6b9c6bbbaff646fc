//! The rasterizer core: a pinhole [`Camera`] aimed at a box's centre and a
//! z-buffer that keeps, per pixel, the view depth and the id of the nearest
//! triangle ([`Frame`]). Shading is not done here, so a depth-map renderer
//! can use the same two pieces.

use crate::error::{Error, Result};

/// Where the camera looks from, as angles about the bounding box's centre.
///
/// Y is up (glTF's convention, and that of most OBJ files). The azimuth turns
/// about +Y, starting from +Z (0°: the camera sits on +Z and looks towards
/// −Z); positive angles turn towards +X. The elevation lifts the camera
/// towards +Y (90°: straight down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Degrees about +Y from +Z towards +X.
    pub azimuth: f64,
    /// Degrees above the XZ plane, in [−90, 90].
    pub elevation: f64,
}

impl View {
    /// Three-quarter view from the front right and above (azimuth 35°,
    /// elevation 25°): the default.
    pub const ISO: View = View {
        azimuth: 35.0,
        elevation: 25.0,
    };
    /// The named views that [`View::parse`] accepts besides `AZ,EL`.
    pub const NAMED: [(&'static str, View); 7] = [
        ("iso", View::ISO),
        ("front", View::new(0.0, 0.0)),
        ("back", View::new(180.0, 0.0)),
        ("right", View::new(90.0, 0.0)),
        ("left", View::new(-90.0, 0.0)),
        ("top", View::new(0.0, 90.0)),
        ("bottom", View::new(0.0, -90.0)),
    ];

    /// A view from explicit angles in degrees.
    pub const fn new(azimuth: f64, elevation: f64) -> View {
        View { azimuth, elevation }
    }

    /// Parses a view name (`iso`, `front`, `back`, `left`, `right`, `top`,
    /// `bottom`) or `AZ,EL` in degrees (`30,20`). A non-finite angle or an
    /// elevation outside [−90, 90] is a [`crate::ErrorKind::Parameter`] error.
    pub fn parse(text: &str) -> Result<View> {
        let t = text.trim().to_ascii_lowercase();
        if let Some((_, v)) = View::NAMED.iter().find(|(n, _)| *n == t) {
            return Ok(*v);
        }
        let bad = || {
            let names: Vec<&str> = View::NAMED.iter().map(|(n, _)| *n).collect();
            Error::parameter(
                "view",
                format!(
                    "`{text}` is neither a view name ({}) nor AZ,EL in degrees",
                    names.join(", ")
                ),
            )
        };
        let (az, el) = t.split_once(',').ok_or_else(bad)?;
        let az: f64 = az.trim().parse().map_err(|_| bad())?;
        let el: f64 = el.trim().parse().map_err(|_| bad())?;
        if !(az.is_finite() && el.is_finite() && (-90.0..=90.0).contains(&el)) {
            return Err(Error::parameter(
                "view",
                format!("azimuth must be finite and elevation in [-90, 90], got {az},{el}"),
            ));
        }
        Ok(View::new(az, el))
    }
}

/// A pinhole camera looking at the centre of a box, far enough away that the
/// whole box is in front of it, with the focal length chosen so that the
/// box's eight corners fill the image up to a small margin.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    eye: [f64; 3],
    right: [f64; 3],
    up: [f64; 3],
    forward: [f64; 3],
    focal: f64,
    width: u32,
    height: u32,
}

/// Share of the image the box's projection may fill along its tighter axis.
const FILL: f64 = 0.92;

impl Camera {
    /// A camera of `width` × `height` pixels that sees the box `min`..`max`
    /// from `view`. A degenerate box (a point, or a flat one) still gets a
    /// camera: its extent is padded to a tiny positive size.
    pub fn looking_at_box(min: [f64; 3], max: [f64; 3], view: View, width: u32, height: u32) -> Camera {
        let centre = [0, 1, 2].map(|i| 0.5 * (min[i] + max[i]));
        let half = [0, 1, 2].map(|i| 0.5 * (max[i] - min[i]));
        let radius = norm(half).max(1e-9);
        let (az, el) = (view.azimuth.to_radians(), view.elevation.to_radians());
        // From the centre towards the eye.
        let back = [el.cos() * az.sin(), el.sin(), el.cos() * az.cos()];
        let forward = scale(back, -1.0);
        // Straight up or down, +Y is along the view: use the azimuth's −Z
        // (turned) as the image's up instead, so "top" shows the front at the bottom.
        let world_up = if back[1].abs() > 0.999 {
            [-az.sin() * back[1].signum(), 0.0, -az.cos() * back[1].signum()]
        } else {
            [0.0, 1.0, 0.0]
        };
        let right = normalize(cross(forward, world_up));
        let up = cross(right, forward);
        // Three radii away the box subtends about 40°: a mild perspective.
        let distance = 3.0 * radius;
        let eye = [0, 1, 2].map(|i| centre[i] + back[i] * distance);
        let mut camera = Camera {
            eye,
            right,
            up,
            forward,
            focal: 1.0,
            width: width.max(1),
            height: height.max(1),
        };
        let (mut sx, mut sy) = (0.0f64, 0.0f64);
        for corner in 0..8 {
            let p = [0, 1, 2].map(|i| if corner >> i & 1 == 0 { min[i] } else { max[i] });
            let [x, y, z] = camera.to_view(p);
            sx = sx.max((x / z).abs());
            sy = sy.max((y / z).abs());
        }
        let fx = if sx > 0.0 {
            0.5 * f64::from(camera.width) / sx
        } else {
            f64::INFINITY
        };
        let fy = if sy > 0.0 {
            0.5 * f64::from(camera.height) / sy
        } else {
            f64::INFINITY
        };
        let focal = fx.min(fy);
        camera.focal = if focal.is_finite() {
            FILL * focal
        } else {
            f64::from(camera.width)
        };
        camera
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// The eye position (world coordinates).
    pub fn eye(&self) -> [f64; 3] {
        self.eye
    }

    /// A world point in view coordinates: x right, y up, z the depth along
    /// the view direction (positive in front of the camera).
    pub fn to_view(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.eye[0], p[1] - self.eye[1], p[2] - self.eye[2]];
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }

    /// A world direction (a normal) in view coordinates.
    pub fn direction_to_view(&self, d: [f64; 3]) -> [f64; 3] {
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }

    /// A world point in pixel coordinates (x right, y down, pixel centres at
    /// half-integers) and its view depth; `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 3]> {
        let [x, y, z] = self.to_view(p);
        (z > 1e-12).then(|| {
            [
                0.5 * f64::from(self.width) + self.focal * x / z,
                0.5 * f64::from(self.height) - self.focal * y / z,
                z,
            ]
        })
    }
}

/// What the z-buffer saw: per pixel, row by row from the top, the view depth
/// of the nearest surface (`f32::INFINITY` where there is none) and the
/// index of its triangle ([`Frame::NONE`] where there is none).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// View depth per pixel, in model units along the view direction.
    pub depth: Vec<f32>,
    /// Triangle index per pixel.
    pub triangle: Vec<u32>,
}

impl Frame {
    /// The triangle id of an empty pixel.
    pub const NONE: u32 = u32::MAX;

    /// Number of pixels that hold a surface.
    pub fn covered(&self) -> usize {
        self.triangle.iter().filter(|&&t| t != Frame::NONE).count()
    }
}

/// Largest image side the rasterizer accepts, in pixels (a 16384² frame is
/// 2 GiB of buffers).
pub const MAX_SIDE: u32 = 16_384;

/// Rasterizes `triangles` (indices into `positions`) with `camera`: every
/// pixel whose centre lies inside a triangle (either winding) takes the
/// nearest one, with perspective-correct depth. Triangles with an index past
/// `positions`, or a corner behind the camera, are skipped.
///
/// The work is proportional to the pixels each triangle's screen box covers.
pub fn rasterize(camera: &Camera, positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Result<Frame> {
    let (w, h) = (camera.width, camera.height);
    if w > MAX_SIDE || h > MAX_SIDE {
        return Err(Error::parameter(
            "size",
            format!("{w}×{h} pixels: each side must be at most {MAX_SIDE}"),
        ));
    }
    let n = w as usize * h as usize;
    let mut depth = vec![f32::INFINITY; n];
    let mut id = vec![Frame::NONE; n];
    let projected: Vec<Option<[f64; 3]>> = positions
        .iter()
        .map(|p| camera.project([f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]))
        .collect();
    for (t, tri) in triangles.iter().enumerate() {
        let corner = |k: usize| projected.get(tri[k] as usize).copied().flatten();
        let (Some(a), Some(b), Some(c)) = (corner(0), corner(1), corner(2)) else {
            continue;
        };
        let area = edge(a, b, c);
        if area.is_nan() || area.abs() <= 1e-12 {
            continue;
        }
        let inv = 1.0 / area;
        let lo_x = a[0].min(b[0]).min(c[0]).floor().max(0.0);
        let hi_x = a[0].max(b[0]).max(c[0]).ceil().min(f64::from(w));
        let lo_y = a[1].min(b[1]).min(c[1]).floor().max(0.0);
        let hi_y = a[1].max(b[1]).max(c[1]).ceil().min(f64::from(h));
        if lo_x >= hi_x || lo_y >= hi_y {
            continue;
        }
        let (inv_za, inv_zb, inv_zc) = (1.0 / a[2], 1.0 / b[2], 1.0 / c[2]);
        // Both bounds are within [0, side] here, so the casts are exact.
        for py in lo_y as u32..hi_y as u32 {
            let y = f64::from(py) + 0.5;
            let row = py as usize * w as usize;
            for px in lo_x as u32..hi_x as u32 {
                let p = [f64::from(px) + 0.5, y, 0.0];
                let wa = edge(b, c, p) * inv;
                let wb = edge(c, a, p) * inv;
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let z = (1.0 / (wa * inv_za + wb * inv_zb + wc * inv_zc)) as f32;
                let i = row + px as usize;
                if z < depth[i] {
                    depth[i] = z;
                    id[i] = t as u32;
                }
            }
        }
    }
    Ok(Frame {
        width: w,
        height: h,
        depth,
        triangle: id,
    })
}

/// Twice the signed area of (a, b, p) in the image plane.
fn edge(a: [f64; 3], b: [f64; 3], p: [f64; 3]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub(crate) fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        [0.0, 0.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_projects_to_image_centre_and_corners_fit() {
        for (_, view) in View::NAMED {
            let cam = Camera::looking_at_box([-1.0, -2.0, -0.5], [3.0, 2.0, 0.5], view, 200, 100);
            let c = cam.project([1.0, 0.0, 0.0]).unwrap();
            assert!(
                (c[0] - 100.0).abs() < 1e-9 && (c[1] - 50.0).abs() < 1e-9,
                "{view:?}: {c:?}"
            );
            for corner in 0..8 {
                let p = [0, 1, 2].map(|i| {
                    if corner >> i & 1 == 0 {
                        [-1.0, -2.0, -0.5][i]
                    } else {
                        [3.0, 2.0, 0.5][i]
                    }
                });
                let q = cam.project(p).unwrap();
                assert!(
                    q[0] >= 0.0 && q[0] <= 200.0 && q[1] >= 0.0 && q[1] <= 100.0,
                    "{view:?}: {q:?}"
                );
            }
        }
    }

    #[test]
    fn nearer_triangle_wins_and_empty_pixels_stay_empty() {
        let cam = Camera::looking_at_box([-1.0; 3], [1.0; 3], View::new(0.0, 0.0), 64, 64);
        // Two squares facing +Z: the far one at z = −1 (id 0, 1), the near one
        // at z = 0.5, half as big (ids 2, 3).
        let positions = [
            [-1.0, -1.0, -1.0],
            [1.0, -1.0, -1.0],
            [1.0, 1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-0.5, -0.5, 0.5],
            [0.5, -0.5, 0.5],
            [0.5, 0.5, 0.5],
            [-0.5, 0.5, 0.5],
        ];
        let triangles = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
        let f = rasterize(&cam, &positions, &triangles).unwrap();
        let centre = 32 * 64 + 32;
        assert!(f.triangle[centre] >= 2, "near square in front");
        assert!((f.depth[centre] - (cam.to_view([0.0, 0.0, 0.5])[2] as f32)).abs() < 1e-4);
        assert_eq!(f.triangle[0], Frame::NONE, "corner pixel empty");
        assert_eq!(f.depth[0], f32::INFINITY);
        // Reversed winding covers the same pixels.
        let flipped: Vec<[u32; 3]> = triangles.iter().map(|t| [t[0], t[2], t[1]]).collect();
        let g = rasterize(&cam, &positions, &flipped).unwrap();
        assert_eq!(f.covered(), g.covered());
        // Out-of-range indices are skipped, not a panic.
        let h = rasterize(&cam, &positions, &[[0, 1, 99]]).unwrap();
        assert_eq!(h.covered(), 0);
    }

    #[test]
    fn views_parse() {
        assert_eq!(View::parse("top").unwrap(), View::new(0.0, 90.0));
        assert_eq!(View::parse(" 30, -20 ").unwrap(), View::new(30.0, -20.0));
        for bad in ["sideways", "30", "30,91", "nan,0", "1,2,3"] {
            assert!(View::parse(bad).is_err(), "{bad}");
        }
    }
}
