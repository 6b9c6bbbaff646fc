//! Pictures without a GPU: a small software rasterizer that draws a mesh or
//! tessellated primitives into a PNG (`prim render`).
//!
//! The core ([`raster`]) is a [`Camera`] aimed at the scene's bounding box and
//! a z-buffer ([`rasterize`]) that keeps each pixel's depth and triangle id.
//! [`render`] shades that frame: flat Lambert shading of each triangle under
//! one light from the upper left of the camera plus an ambient term, in the
//! triangle's colour (for primitives, the base colour of their type as the
//! glTF writer gives it, [`crate::io::gltf::base_color`]), supersampled and
//! written as 8-bit sRGB with a transparent background.
//!
//! A model with negative primitives (spec §7.5) is drawn as its solid:
//! [`Scene::from_model`] takes the closed pieces of
//! [`crate::tess::solid_pieces`] (each positive less the negatives that
//! reach it) instead of every primitive's shell.
//!
//! ```
//! use prim::model::{PrimType, Primitive};
//! use prim::render::{render, RenderOptions, Scene};
//! # fn main() -> Result<(), prim::Error> {
//! let ball = Primitive::new(PrimType::Superellipsoid, [1.0; 3], [1.0, 1.0], [0.0; 3], [0.0; 3])?;
//! let scene = Scene::from_primitives(&[ball], &prim::tess::TessOptions::DEFAULT)?;
//! let image = render(&scene, None, &RenderOptions::DEFAULT.with_size(64, 64))?;
//! assert_eq!((image.width, image.height), (64, 64));
//! let png = image.to_png()?;
//! assert_eq!(&png[1..4], b"PNG");
//! # Ok(())
//! # }
//! ```

pub mod depth;
pub mod raster;

pub use raster::{rasterize, Camera, Frame, View, MAX_SIDE};

use crate::error::{Error, Result};
use crate::io::gltf::base_color;
use crate::model::{Model, Pose, Primitive, Solid, TriMesh};
use crate::tess::{solid_pieces, MeshBuffers, TessOptions, Tessellator};
use raster::{dot, normalize};
use rayon::prelude::*;
use std::path::Path;

/// Linear RGB of a plain mesh (an input that is not primitives): light grey.
pub const MESH_COLOUR: [f32; 3] = [0.62, 0.62, 0.62];

/// A negative primitive's type colour is multiplied by this where its
/// surface bounds a solid ([`Scene::from_solid`]): the carved faces read as
/// carved.
pub const NEGATIVE_SHADE: f32 = 0.55;

/// Triangles to draw, each with its own linear RGB colour.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// Vertex positions, world coordinates.
    pub positions: Vec<[f32; 3]>,
    /// Triangles (indices into `positions`).
    pub triangles: Vec<[u32; 3]>,
    /// Linear RGB per triangle.
    pub colours: Vec<[f32; 3]>,
}

impl Scene {
    /// A mesh in one colour.
    pub fn from_mesh(mesh: &TriMesh, colour: [f32; 3]) -> Scene {
        Scene {
            positions: mesh.positions().to_vec(),
            triangles: mesh.triangles().to_vec(),
            colours: vec![colour; mesh.triangle_count()],
        }
    }

    /// Primitives tessellated with `tess`, each triangle in its primitive's
    /// type colour.
    pub fn from_primitives(primitives: &[Primitive], tess: &TessOptions) -> Result<Scene> {
        let mut buffers = MeshBuffers::new();
        Tessellator::new().tessellate_all(primitives, tess, &mut buffers)?;
        let mut colours = Vec::new();
        colours.try_reserve_exact(buffers.triangles.len()).map_err(|_| {
            Error::limits(
                Default::default(),
                "render triangles",
                buffers.triangles.len() as u64,
                u32::MAX as u64,
            )
        })?;
        for range in &buffers.primitives {
            let c = base_color(range.kind);
            colours.extend(std::iter::repeat_n([c[0], c[1], c[2]], range.triangle_count));
        }
        Ok(Scene {
            positions: buffers.positions,
            triangles: buffers.triangles,
            colours,
        })
    }

    /// The solid (∪ positives) − (∪ negatives) (spec §7.5) as the closed
    /// pieces of [`solid_pieces`] (each positive less the negatives that
    /// reach it; drawn together, their visible surface is the solid's),
    /// each triangle in the type colour of the primitive whose surface it
    /// lies on: of the piece's positive and its negatives, the one whose
    /// radial distance (spec §5.6) at the triangle's centroid is nearest
    /// zero, the positive on a tie; a negative's colour is darkened by
    /// [`NEGATIVE_SHADE`].
    pub fn from_solid(solid: Solid<'_>, tess: &TessOptions) -> Result<Scene> {
        let prims = solid.primitives();
        let colour = |i: usize| {
            let c = base_color(prims[i].kind());
            let shade = if solid.is_negative(i) { NEGATIVE_SHADE } else { 1.0 };
            [c[0] * shade, c[1] * shade, c[2] * shade]
        };
        let mut scene = Scene::default();
        for piece in solid_pieces(solid, tess)? {
            let positions = piece.mesh.positions();
            let total = (scene.positions.len() + positions.len()) as u64;
            if total > u64::from(u32::MAX) {
                return Err(Error::limits(
                    Default::default(),
                    "render vertices",
                    total,
                    u64::from(u32::MAX),
                ));
            }
            let base = scene.positions.len() as u32;
            // Each owner's pose built once (`radial_distance_world` builds it
            // per call).
            let owners: Vec<(usize, Pose)> = std::iter::once(piece.positive)
                .chain(piece.negatives.iter().copied())
                .map(|i| (i, prims[i].pose()))
                .collect();
            let colours: Vec<[f32; 3]> = piece
                .mesh
                .triangles()
                .par_iter()
                .map(|t| {
                    if owners.len() == 1 {
                        return colour(piece.positive);
                    }
                    let c =
                        [0, 1, 2].map(|k| t.iter().map(|&v| f64::from(positions[v as usize][k])).sum::<f64>() / 3.0);
                    let mut best = (f64::INFINITY, piece.positive);
                    for &(i, ref pose) in &owners {
                        let d = prims[i].radial_distance_local(pose.to_local(c)).abs();
                        if d < best.0 {
                            best = (d, i);
                        }
                    }
                    colour(best.1)
                })
                .collect();
            scene.positions.extend_from_slice(positions);
            scene
                .triangles
                .extend(piece.mesh.triangles().iter().map(|t| t.map(|v| v + base)));
            scene.colours.extend(colours);
        }
        Ok(scene)
    }

    /// A model as `prim render` draws it: every primitive
    /// ([`Scene::from_primitives`]) when none is subtracted, else its solid
    /// ([`Scene::from_solid`]), since the shells of its primitives would
    /// show the negatives as material.
    pub fn from_model(model: &Model, tess: &TessOptions) -> Result<Scene> {
        let solid = model.solid();
        if solid.has_negatives() {
            Scene::from_solid(solid, tess)
        } else {
            Scene::from_primitives(model.primitives(), tess)
        }
    }

    /// The box around every vertex that a triangle uses, or `None` when there
    /// is no triangle.
    pub fn bounds(&self) -> Option<([f64; 3], [f64; 3])> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in &self.triangles {
            for &v in t {
                let Some(p) = self.positions.get(v as usize) else {
                    continue;
                };
                for i in 0..3 {
                    lo[i] = lo[i].min(f64::from(p[i]));
                    hi[i] = hi[i].max(f64::from(p[i]));
                }
            }
        }
        (lo[0] <= hi[0]).then_some((lo, hi))
    }
}

/// The union of two optional boxes.
pub fn union_bounds(a: Option<([f64; 3], [f64; 3])>, b: Option<([f64; 3], [f64; 3])>) -> Option<([f64; 3], [f64; 3])> {
    match (a, b) {
        (Some(a), Some(b)) => Some((
            [0, 1, 2].map(|i| a.0[i].min(b.0[i])),
            [0, 1, 2].map(|i| a.1[i].max(b.1[i])),
        )),
        (a, None) => a,
        (None, b) => b,
    }
}

/// How [`render`] draws.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct RenderOptions {
    /// Image width in pixels. Default: 512. At most [`MAX_SIDE`] / `supersample`.
    pub width: u32,
    /// Image height in pixels. Default: 512.
    pub height: u32,
    /// Where the camera looks from. Default: [`View::ISO`].
    pub view: View,
    /// Samples per pixel along each axis (anti-aliasing). Default: 3.
    pub supersample: u32,
}

impl RenderOptions {
    /// Default width and height.
    pub const DEFAULT_SIZE: u32 = 512;
    /// The defaults.
    pub const DEFAULT: RenderOptions = RenderOptions {
        width: RenderOptions::DEFAULT_SIZE,
        height: RenderOptions::DEFAULT_SIZE,
        view: View::ISO,
        supersample: 3,
    };
    /// With another image size.
    pub const fn with_size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }
    /// With another view.
    pub const fn with_view(mut self, view: View) -> Self {
        self.view = view;
        self
    }
    /// With another supersampling factor.
    pub const fn with_supersample(mut self, n: u32) -> Self {
        self.supersample = n;
        self
    }
    /// Checks the sizes: each side in 1..=[`MAX_SIDE`] once supersampled.
    pub fn validate(&self) -> Result<()> {
        let ss = self.supersample;
        if !(1..=8).contains(&ss) {
            return Err(Error::parameter("supersample", format!("must be in 1..=8, got {ss}")));
        }
        for (name, side) in [("width", self.width), ("height", self.height)] {
            if side == 0 || side.saturating_mul(ss) > MAX_SIDE {
                return Err(Error::parameter(
                    "size",
                    format!(
                        "{name} {side}: must be in 1..={} (at {ss}× supersampling)",
                        MAX_SIDE / ss
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// An 8-bit sRGB image with alpha, row by row from the top.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGBA bytes, `4 · width · height`.
    pub rgba: Vec<u8>,
}

impl Image {
    /// A fully transparent image.
    pub fn transparent(width: u32, height: u32) -> Image {
        Image {
            width,
            height,
            rgba: vec![0; 4 * width as usize * height as usize],
        }
    }

    /// The images side by side, left to right, `gap` transparent pixels
    /// apart, top-aligned (the height is the tallest one's).
    pub fn side_by_side(images: &[Image], gap: u32) -> Image {
        let height = images.iter().map(|i| i.height).max().unwrap_or(0);
        let width = images.iter().map(|i| i.width).sum::<u32>() + gap * images.len().saturating_sub(1) as u32;
        let mut out = Image::transparent(width, height);
        let mut x0 = 0usize;
        for img in images {
            for y in 0..img.height as usize {
                let src = &img.rgba[4 * y * img.width as usize..4 * (y + 1) * img.width as usize];
                let at = 4 * (y * width as usize + x0);
                out.rgba[at..at + src.len()].copy_from_slice(src);
            }
            x0 += (img.width + gap) as usize;
        }
        out
    }

    /// Number of pixels that are not fully transparent.
    pub fn opaque_pixels(&self) -> usize {
        self.rgba.chunks_exact(4).filter(|p| p[3] > 0).count()
    }

    /// The image as PNG bytes (8-bit RGBA).
    pub fn to_png(&self) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        self.write_png(&mut out)?;
        Ok(out)
    }

    /// Encodes the image as PNG into `w`.
    pub fn write_png(&self, w: &mut dyn std::io::Write) -> Result<()> {
        let png_err = |e: png::EncodingError| match e {
            png::EncodingError::IoError(e) => Error::io(None, e),
            other => Error::internal(format!("PNG encoder: {other}")),
        };
        let mut enc = png::Encoder::new(w, self.width, self.height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(&self.rgba).map_err(png_err)?;
        writer.finish().map_err(png_err)
    }

    /// Writes the image as a PNG file, atomically.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        crate::io::atomic_write(path, |w| self.write_png(w))
    }
}

/// Draws `scene`; the camera frames `frame_box` (default: the scene's own
/// bounds), so several scenes rendered with the same box line up. A scene
/// with no triangle gives a transparent image.
pub fn render(scene: &Scene, frame_box: Option<([f64; 3], [f64; 3])>, options: &RenderOptions) -> Result<Image> {
    options.validate()?;
    if scene.colours.len() != scene.triangles.len() {
        return Err(Error::parameter(
            "scene",
            format!(
                "{} colours for {} triangles",
                scene.colours.len(),
                scene.triangles.len()
            ),
        ));
    }
    let ss = options.supersample;
    let (lo, hi) = frame_box.or_else(|| scene.bounds()).unwrap_or(([-1.0; 3], [1.0; 3]));
    let camera = Camera::looking_at_box(lo, hi, options.view, options.width * ss, options.height * ss);
    let frame = rasterize(&camera, &scene.positions, &scene.triangles)?;
    let shades = shade_triangles(scene, &camera);
    Ok(resolve(&frame, &shades, ss))
}

/// Direction towards the light in view coordinates (x right, y up, z away
/// from the camera): from the upper left, somewhat behind the camera.
const LIGHT: [f64; 3] = [-0.40, 0.55, -0.73];
/// Light that reaches every face, whatever its orientation.
const AMBIENT: f64 = 0.28;

/// The flat-shaded linear colour of each triangle. Both sides of a triangle
/// are lit alike (its normal is turned towards the camera), so open meshes
/// and either winding look right.
fn shade_triangles(scene: &Scene, camera: &Camera) -> Vec<[f32; 3]> {
    let light = normalize(LIGHT);
    let eye = camera.eye();
    scene
        .triangles
        .iter()
        .zip(&scene.colours)
        .map(|(t, colour)| {
            let p = |k: usize| {
                let v = scene.positions.get(t[k] as usize).copied().unwrap_or_default();
                [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])]
            };
            let (a, b, c) = (p(0), p(1), p(2));
            let n = normalize(raster::cross(
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            ));
            let to_eye = [eye[0] - a[0], eye[1] - a[1], eye[2] - a[2]];
            let n = if dot(n, to_eye) < 0.0 { n.map(|x| -x) } else { n };
            let lambert = dot(camera.direction_to_view(n), light).max(0.0);
            let k = (AMBIENT + (1.0 - AMBIENT) * lambert) as f32;
            colour.map(|x| x * k)
        })
        .collect()
}

/// Averages each `ss` × `ss` block of the frame into one sRGB pixel, its
/// alpha the share of covered samples.
fn resolve(frame: &Frame, shades: &[[f32; 3]], ss: u32) -> Image {
    let (w, h) = (frame.width / ss, frame.height / ss);
    let mut img = Image::transparent(w, h);
    let fw = frame.width as usize;
    let ss = ss as usize;
    for y in 0..h as usize {
        for x in 0..w as usize {
            let mut sum = [0.0f32; 3];
            let mut n = 0usize;
            for sy in 0..ss {
                for sx in 0..ss {
                    let t = frame.triangle[(y * ss + sy) * fw + x * ss + sx];
                    if let Some(c) = shades.get(t as usize) {
                        for i in 0..3 {
                            sum[i] += c[i];
                        }
                        n += 1;
                    }
                }
            }
            if n > 0 {
                let at = 4 * (y * w as usize + x);
                for (px, s) in img.rgba[at..at + 3].iter_mut().zip(sum) {
                    *px = srgb(s / n as f32);
                }
                img.rgba[at + 3] = ((n * 255 + ss * ss / 2) / (ss * ss)) as u8;
            }
        }
    }
    img
}

/// Linear [0, 1] to an 8-bit sRGB value.
fn srgb(linear: f32) -> u8 {
    let l = linear.clamp(0.0, 1.0);
    let s = if l <= 0.003_130_8 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::PrimType;

    fn cuboid() -> Primitive {
        Primitive::new(PrimType::Cuboid, [1.0, 0.5, 0.25], [0.1, 0.1], [0.0; 3], [0.0; 3]).unwrap()
    }

    #[test]
    fn primitives_take_their_type_colour() {
        let scene = Scene::from_primitives(&[cuboid()], &TessOptions::DEFAULT).unwrap();
        assert_eq!(scene.triangles.len(), 12);
        let img = render(&scene, None, &RenderOptions::DEFAULT.with_size(48, 48)).unwrap();
        // The centre pixel is the cuboid's red, shaded: red dominates.
        let at = 4 * (24 * 48 + 24);
        let px = &img.rgba[at..at + 4];
        assert_eq!(px[3], 255);
        assert!(px[0] > px[1] && px[0] > px[2], "{px:?}");
        // The corners are background.
        assert_eq!(img.rgba[3], 0);
        assert!(img.opaque_pixels() > 48 * 48 / 10);
    }

    // spec §7.5: a negative is not material. A tube (cylinder less a
    // longer, thinner one) seen along its axis shows its hole: the centre
    // pixel is background, where the primitives' shells would show the
    // inner cylinder's cap, and the ring is drawn.
    #[test]
    fn a_model_with_negatives_renders_its_solid() {
        let cyl = |r: f32, h: f32| {
            Primitive::new(
                PrimType::SuperellipticCylinder,
                [r, r, h],
                [0.1, 1.0],
                [0.0; 3],
                [0.0; 3],
            )
            .unwrap()
        };
        let mut tube = Model::new(vec![cyl(1.0, 1.0)]);
        tube.push_negative(cyl(0.5, 2.0));
        let options = RenderOptions::DEFAULT
            .with_size(64, 64)
            .with_view(View::parse("0,0").unwrap());
        let centre = |scene: &Scene| {
            let img = render(scene, None, &options).unwrap();
            let at = 4 * (32 * 64 + 32);
            (img.rgba[at + 3], img.opaque_pixels())
        };
        let shells = Scene::from_primitives(tube.primitives(), &TessOptions::DEFAULT).unwrap();
        assert_eq!(centre(&shells).0, 255, "the shells cover the hole");
        let scene = Scene::from_model(&tube, &TessOptions::DEFAULT).unwrap();
        let (alpha, opaque) = centre(&scene);
        assert_eq!(alpha, 0, "the hole is background");
        assert!(opaque > 64 * 64 / 4, "{opaque}");
        // The bore's wall is the negative's surface, darkened; the rest is
        // the positive's colour.
        let c = base_color(PrimType::SuperellipticCylinder);
        let dark = [c[0] * NEGATIVE_SHADE, c[1] * NEGATIVE_SHADE, c[2] * NEGATIVE_SHADE];
        assert!(scene.colours.contains(&[c[0], c[1], c[2]]));
        assert!(scene.colours.contains(&dark));
        assert!(scene.colours.iter().all(|&k| k == [c[0], c[1], c[2]] || k == dark));
        // Without negatives the model draws as its primitives.
        let one = Model::new(vec![cyl(1.0, 1.0)]);
        let plain = Scene::from_model(&one, &TessOptions::DEFAULT).unwrap();
        let each = Scene::from_primitives(one.primitives(), &TessOptions::DEFAULT).unwrap();
        assert_eq!(plain.triangles, each.triangles);
    }

    #[test]
    fn empty_scene_is_transparent_and_sizes_are_checked() {
        let img = render(&Scene::default(), None, &RenderOptions::DEFAULT.with_size(8, 4)).unwrap();
        assert_eq!((img.width, img.height, img.opaque_pixels()), (8, 4, 0));
        for bad in [
            RenderOptions::DEFAULT.with_size(0, 10),
            RenderOptions::DEFAULT.with_size(MAX_SIDE, 10),
            RenderOptions::DEFAULT.with_supersample(0),
        ] {
            let e = render(&Scene::default(), None, &bad).unwrap_err();
            assert_eq!(e.kind_name(), "parameter");
        }
    }

    #[test]
    fn side_by_side_places_images() {
        let mut a = Image::transparent(2, 2);
        a.rgba[3] = 255;
        let b = Image::transparent(3, 1);
        let c = Image::side_by_side(&[a, b], 1);
        assert_eq!((c.width, c.height), (6, 2));
        assert_eq!(c.opaque_pixels(), 1);
        let png = c.to_png().unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }
}
