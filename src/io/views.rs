//! Multi-view depth input and output: the nerfstudio / instant-ngp
//! `transforms.json` convention with 16-bit PNG or float32 `.npy` depth maps
//! (`docs/depth.md` states exactly what is read).
//!
//! - [`read_views`] parses `transforms.json` and every frame's depth (and
//!   optional mask) into [`View`]s: a pinhole camera and a depth image in
//!   world units, with "no measurement" as NaN.
//! - [`write_views`] writes views back in the same convention (what
//!   `prim render-depth` produces), all files or none.
//!
//! # Conventions
//! - `transform_matrix` is camera-to-world, 4×4 row-major, in OpenGL camera
//!   axes: +X right, +Y up, the camera looking along −Z.
//! - Intrinsics `fl_x, fl_y, cx, cy, w, h` in pixels, at the top level or per
//!   frame (per frame wins). `camera_angle_x` (Blender / instant-ngp) stands in
//!   for a missing `fl_x` as `fl_x = ½·w / tan(½·camera_angle_x)`; `fl_y`
//!   defaults to `fl_x`, `cx`, `cy` to the image centre.
//! - Pixel `(i, j)` (column, row; row 0 at the top) is the ray through
//!   `((i + ½ − cx)/fl_x, −(j + ½ − cy)/fl_y, −1)` in camera axes.
//! - Depth is z-depth along the optical axis ([`DepthKind::ZDepth`]) unless
//!   told it is the length of the pixel's ray ([`DepthKind::RayLength`]).
//! - A 16-bit PNG sample `v` is the depth `v · scale`, with `scale` from the
//!   options, else the file's `depth_unit_scale_factor` (nerfstudio's name) or
//!   `integer_depth_scale` (instant-ngp's), else 10⁻³. A `.npy` depth is
//!   float32 (or float64) of shape (h, w), in world units. 0 or a non-finite
//!   value means no measurement.
//! - A mask (`mask_path`, PNG, any bit depth; the first channel counts) marks
//!   the object: a pixel whose sample is 0 is background, its ray empty.

use crate::error::{Error, Position, Result};
use crate::io::read::Refusal;
use crate::limits::Limits;
use crate::model::mat3::det3;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// What a depth sample measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DepthKind {
    /// Distance along the camera's optical axis (−Z): nerfstudio's, Open3D's
    /// and most renderers' convention. The default.
    #[default]
    ZDepth,
    /// Distance from the camera centre along the pixel's ray.
    RayLength,
}

/// A pinhole camera's intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x.
    pub fl_x: f64,
    /// Focal length along y.
    pub fl_y: f64,
    /// Principal point, x.
    pub cx: f64,
    /// Principal point, y (rows grow downwards).
    pub cy: f64,
    /// Image width.
    pub w: usize,
    /// Image height.
    pub h: usize,
}

/// One view: camera, z-depth image (world units, NaN where nothing was
/// measured) and optional object mask.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// A name for messages: the frame's depth file path as written.
    pub name: String,
    /// Camera-to-world, row-major, OpenGL camera axes.
    pub camera_to_world: [[f64; 4]; 4],
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// `h·w` z-depths, row-major from the top row; NaN: no measurement.
    /// A ray-length input is converted to z-depth on reading.
    pub depth: Vec<f32>,
    /// `h·w` flags, true on the object; `None` when the frame has no mask.
    pub mask: Option<Vec<bool>>,
}

impl View {
    /// The camera's rotation (camera → world) and centre.
    pub fn pose(&self) -> ([[f64; 3]; 3], [f64; 3]) {
        let m = &self.camera_to_world;
        (
            [
                [m[0][0], m[0][1], m[0][2]],
                [m[1][0], m[1][1], m[1][2]],
                [m[2][0], m[2][1], m[2][2]],
            ],
            [m[0][3], m[1][3], m[2][3]],
        )
    }
}

/// Options of [`read_views`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct ViewsOptions {
    /// Depth of one unit of a 16-bit PNG sample, world units. Default: `None`
    /// (the file's `depth_unit_scale_factor` or `integer_depth_scale`, else 10⁻³).
    pub depth_scale: Option<f64>,
    /// What the samples measure. Default: z-depth.
    pub depth_kind: DepthKind,
    /// Resource budget: total pixels against `max_alloc`. Default: [`Limits::DEFAULT`].
    pub limits: Limits,
    /// Most frames read. Default: 10,000.
    pub max_frames: usize,
    /// Let `depth_file_path` / `mask_path` name files outside the resource
    /// root (the JSON file's folder, or the one given to [`read_views_in`]),
    /// or by absolute path. Only for trusted files. Default: `false`.
    pub allow_outside_resources: bool,
}

impl ViewsOptions {
    /// The defaults.
    pub const DEFAULT: ViewsOptions = ViewsOptions {
        depth_scale: None,
        depth_kind: DepthKind::ZDepth,
        limits: Limits::DEFAULT,
        max_frames: 10_000,
        allow_outside_resources: false,
    };
}

impl Default for ViewsOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The default depth unit of 16-bit PNG samples (nerfstudio's default
/// `depth_unit_scale_factor`: millimetres to metres).
pub const DEFAULT_DEPTH_SCALE: f64 = 1e-3;

const SECTION: Option<&str> = Some("transforms.json");

/// A format error at a JSON path of `transforms.json`.
fn bad(path: &Path, at: &str, message: impl std::fmt::Display) -> Error {
    Error::format(Position::default().with_path(path), SECTION, format!("{at}: {message}"))
}

fn number(obj: &Value, key: &str) -> Option<f64> {
    obj.get(key).and_then(Value::as_f64)
}

/// Reads a `transforms.json` and every depth map (and mask) it names, paths
/// relative to the JSON file's folder and confined to it (as a glTF file's
/// buffers: no absolute path, no `..` or link out of the folder, unless
/// [`ViewsOptions::allow_outside_resources`]). Errors name the frame and the
/// field (`frames[3].transform_matrix`).
pub fn read_views(path: &Path, opts: &ViewsOptions) -> Result<Vec<View>> {
    read_views_in(path, path.parent().unwrap_or(Path::new(".")), opts)
}

/// Like [`read_views`], but the depth maps and masks (still resolved relative
/// to the JSON file) must stay inside `resource_root` instead of its folder.
pub fn read_views_in(path: &Path, resource_root: &Path, opts: &ViewsOptions) -> Result<Vec<View>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    if !meta.is_file() {
        return Err(Error::io(
            Some(path.to_path_buf()),
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a regular file"),
        ));
    }
    opts.limits.check_alloc(
        Position::default().with_path(path),
        "transforms.json bytes",
        meta.len(),
        1,
    )?;
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    let root: Value = serde_json::from_str(&text).map_err(|e| {
        Error::format(
            Position::line(e.line() as u64).with_path(path),
            SECTION,
            format!("not JSON: {e}"),
        )
    })?;
    if !root.is_object() {
        return Err(bad(path, "$", "the top level is not an object"));
    }
    let frames = root
        .get("frames")
        .and_then(Value::as_array)
        .ok_or_else(|| bad(path, "frames", "missing, or not an array"))?;
    if frames.is_empty() {
        return Err(bad(path, "frames", "is empty"));
    }
    Limits::check(
        Position::default().with_path(path),
        "frames",
        frames.len() as u64,
        opts.max_frames as u64,
    )?;
    let scale = match opts.depth_scale {
        Some(s) => s,
        None => number(&root, "depth_unit_scale_factor")
            .or_else(|| number(&root, "integer_depth_scale"))
            .unwrap_or(DEFAULT_DEPTH_SCALE),
    };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::parameter("depth_scale", format!("{scale} is not positive")));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let resource_root = if resource_root.as_os_str().is_empty() {
        Path::new(".")
    } else {
        resource_root
    };
    let resource = |field: &str, rel: &str| -> Result<PathBuf> {
        if opts.allow_outside_resources {
            return Ok(dir.join(rel));
        }
        crate::io::read::confine(dir, resource_root, rel).map_err(|why| match why {
            Refusal::Io(p, e) => annotate(Error::io(Some(p.clone()), e), field, &p),
            why => Error::unsupported(
                Position::json(field.to_string()).with_path(path),
                format!(
                    "{field} `{rel}`: {why} (prim reads depth maps only inside the folder of transforms.json or \
                     the resource root; --allow-outside-resources / ViewsOptions::allow_outside_resources lifts this)"
                ),
            ),
        })
    };
    let mut pixels_total: u64 = 0;
    let mut views = Vec::with_capacity(frames.len());
    for (k, frame) in frames.iter().enumerate() {
        let at = |field: &str| format!("frames[{k}].{field}");
        if !frame.is_object() {
            return Err(bad(path, &format!("frames[{k}]"), "not an object"));
        }
        let intrinsics = intrinsics(frame, &root).map_err(|(field, msg)| bad(path, &at(field), msg))?;
        pixels_total = pixels_total.saturating_add((intrinsics.w as u64).saturating_mul(intrinsics.h as u64));
        // f32 depth + a mask flag per pixel, for every frame.
        opts.limits.check_alloc(
            Position::default().with_path(path),
            "depth pixels (all frames)",
            pixels_total,
            5,
        )?;
        let camera_to_world = matrix(frame).map_err(|msg| bad(path, &at("transform_matrix"), msg))?;
        let depth_name = frame
            .get("depth_file_path")
            .and_then(Value::as_str)
            .ok_or_else(|| bad(path, &at("depth_file_path"), "missing, or not a string"))?;
        let depth_path = resource(&at("depth_file_path"), depth_name)?;
        let mut depth = read_depth(&depth_path, scale, &opts.limits)
            .map_err(|e| annotate(e, &at("depth_file_path"), &depth_path))?;
        check_size(&depth, &intrinsics).map_err(|msg| bad(path, &at("depth_file_path"), msg))?;
        if opts.depth_kind == DepthKind::RayLength {
            ray_length_to_z(&mut depth.values, &intrinsics);
        }
        let mask = match frame.get("mask_path") {
            None | Some(Value::Null) => None,
            Some(Value::String(m)) => {
                let mask_path = resource(&at("mask_path"), m)?;
                let img = read_png(&mask_path, &opts.limits).map_err(|e| annotate(e, &at("mask_path"), &mask_path))?;
                check_size(&img, &intrinsics).map_err(|msg| bad(path, &at("mask_path"), msg))?;
                Some(img.values.iter().map(|&v| v > 0.0).collect())
            }
            Some(_) => return Err(bad(path, &at("mask_path"), "not a string")),
        };
        views.push(View {
            name: depth_name.to_string(),
            camera_to_world,
            intrinsics,
            depth: depth.values,
            mask,
        });
    }
    Ok(views)
}

/// Adds the JSON field that named a file to an error reading that file.
fn annotate(e: Error, field: &str, file: &Path) -> Error {
    match e.kind() {
        crate::ErrorKind::Io { source, .. } => Error::format(
            Position::default().with_path(file),
            SECTION,
            format!("{field}: cannot read {}: {source}", file.display()),
        ),
        _ => Error::format(
            e.position().cloned().unwrap_or_default().with_path(file),
            SECTION,
            format!("{field}: {e}"),
        ),
    }
}

fn check_size(img: &Image, k: &Intrinsics) -> std::result::Result<(), String> {
    if img.w != k.w || img.h != k.h {
        return Err(format!(
            "the image is {}×{} pixels, the camera's w × h is {}×{}",
            img.w, img.h, k.w, k.h
        ));
    }
    Ok(())
}

/// The frame's intrinsics, falling back to the top level's.
fn intrinsics(frame: &Value, root: &Value) -> std::result::Result<Intrinsics, (&'static str, String)> {
    let get = |key: &str| number(frame, key).or_else(|| number(root, key));
    let dim = |key: &'static str| -> std::result::Result<usize, (&'static str, String)> {
        let v = get(key).ok_or((key, "missing (needed at the top level or in the frame)".to_string()))?;
        if !((1.0..=1e5).contains(&v) && v.fract() == 0.0) {
            return Err((key, format!("{v} is not a whole number of pixels in 1..=100000")));
        }
        Ok(v as usize)
    };
    let w = dim("w")?;
    let h = dim("h")?;
    let fl_x = match get("fl_x") {
        Some(f) => f,
        None => match get("camera_angle_x") {
            Some(a) if a > 0.0 && a < std::f64::consts::PI => 0.5 * w as f64 / (0.5 * a).tan(),
            Some(a) => return Err(("camera_angle_x", format!("{a} is not an angle in (0, π)"))),
            None => return Err(("fl_x", "missing (and no camera_angle_x)".to_string())),
        },
    };
    let fl_y = get("fl_y").unwrap_or(fl_x);
    let cx = get("cx").unwrap_or(0.5 * w as f64);
    let cy = get("cy").unwrap_or(0.5 * h as f64);
    for (key, v) in [("fl_x", fl_x), ("fl_y", fl_y)] {
        if !(v.is_finite() && v > 0.0) {
            return Err((key, format!("{v} is not a positive focal length")));
        }
    }
    for (key, v) in [("cx", cx), ("cy", cy)] {
        if !v.is_finite() {
            return Err((key, format!("{v} is not finite")));
        }
    }
    Ok(Intrinsics {
        fl_x,
        fl_y,
        cx,
        cy,
        w,
        h,
    })
}

/// The frame's camera-to-world matrix: 4×4 (or 3×4) finite numbers whose
/// rotation part is invertible and whose last row, if given, is (0, 0, 0, 1).
fn matrix(frame: &Value) -> std::result::Result<[[f64; 4]; 4], String> {
    let rows = frame
        .get("transform_matrix")
        .and_then(Value::as_array)
        .ok_or("missing, or not an array of rows")?;
    if rows.len() != 4 && rows.len() != 3 {
        return Err(format!("{} rows (4 expected)", rows.len()));
    }
    let mut m = [[0.0, 0.0, 0.0, 0.0], [0.0; 4], [0.0; 4], [0.0, 0.0, 0.0, 1.0]];
    for (r, row) in rows.iter().enumerate() {
        let row = row.as_array().ok_or(format!("row {r} is not an array"))?;
        if row.len() != 4 {
            return Err(format!("row {r} has {} numbers (4 expected)", row.len()));
        }
        for (c, v) in row.iter().enumerate() {
            let v = v.as_f64().filter(|v| v.is_finite());
            m[r][c] = v.ok_or(format!("row {r}, column {c} is not a finite number"))?;
        }
    }
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(format!(
            "the last row is {:?}, not (0, 0, 0, 1): not a rigid pose",
            m[3]
        ));
    }
    let det = det3(&[0, 1, 2].map(|i| [m[i][0], m[i][1], m[i][2]]));
    // A camera-to-world rotation has determinant 1; allow a uniform scale
    // (some exporters scale the scene) but not a singular or mirrored matrix.
    if !(det.is_finite() && det > 1e-9) {
        return Err(format!(
            "the rotation part has determinant {det:.3e}: not invertible (or mirrored)"
        ));
    }
    Ok(m)
}

/// A decoded single-channel image, row-major from the top.
struct Image {
    w: usize,
    h: usize,
    values: Vec<f32>,
}

/// Reads a depth file: `.npy` float32/float64 (h, w) in world units, or a PNG
/// whose samples are multiplied by `scale`. 0 and non-finite become NaN.
fn read_depth(path: &Path, scale: f64, limits: &Limits) -> Result<Image> {
    let is_npy = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    let mut img = if is_npy {
        let bytes = read_bounded(path, limits)?;
        let (dims, values) = crate::io::npy::read_f32(&bytes, limits).map_err(|e| e.with_path(path))?;
        if dims.len() != 2 {
            return Err(Error::format(
                Position::byte(0).with_path(path),
                Some("NumPy .npy format"),
                format!("shape {dims:?} is not (h, w)"),
            ));
        }
        Image {
            h: dims[0],
            w: dims[1],
            values,
        }
    } else {
        let mut img = read_png(path, limits)?;
        for v in &mut img.values {
            *v = (*v as f64 * scale) as f32;
        }
        img
    };
    for v in &mut img.values {
        if !(v.is_finite() && *v > 0.0) {
            *v = f32::NAN;
        }
    }
    Ok(img)
}

/// Reads a whole regular file after checking its size against the budget
/// (a FIFO or device is refused rather than read without end).
fn read_bounded(path: &Path, limits: &Limits) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    if !meta.is_file() {
        return Err(Error::io(
            Some(path.to_path_buf()),
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a regular file"),
        ));
    }
    limits.check_alloc(Position::default().with_path(path), "file bytes", meta.len(), 1)?;
    let mut bytes = Vec::new();
    use std::io::Read;
    std::fs::File::open(path)
        .and_then(|f| f.take(meta.len() + 1).read_to_end(&mut bytes))
        .map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    Ok(bytes)
}

/// Decodes a PNG's first channel as raw sample values (0..255 or 0..65535).
fn read_png(path: &Path, limits: &Limits) -> Result<Image> {
    let bytes = read_bounded(path, limits)?;
    let fail = |msg: String| Error::format(Position::default().with_path(path), Some("PNG"), msg);
    let budget = usize::try_from(limits.max_alloc).unwrap_or(usize::MAX);
    let decoder = png::Decoder::new_with_limits(std::io::Cursor::new(&bytes), png::Limits { bytes: budget });
    let mut reader = decoder
        .read_info()
        .map_err(|e| fail(format!("not a readable PNG: {e}")))?;
    let (w, h) = {
        let info = reader.info();
        (info.width as usize, info.height as usize)
    };
    limits.check_alloc(
        Position::default().with_path(path),
        "PNG pixels",
        (w as u64) * (h as u64),
        8,
    )?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| fail("the image is too large to decode".to_string()))?;
    limits.check_alloc(Position::default().with_path(path), "PNG bytes", size as u64, 1)?;
    let mut buf = vec![0u8; size];
    let out = reader
        .next_frame(&mut buf)
        .map_err(|e| fail(format!("PNG data: {e}")))?;
    let channels = out.color_type.samples();
    let values: Vec<f32> = match out.bit_depth {
        png::BitDepth::Sixteen => (0..w * h)
            .map(|p| {
                let (row, col) = (p / w, p % w);
                let o = row * out.line_size + col * channels * 2;
                u16::from_be_bytes([buf[o], buf[o + 1]]) as f32
            })
            .collect(),
        png::BitDepth::Eight => (0..w * h)
            .map(|p| buf[(p / w) * out.line_size + (p % w) * channels] as f32)
            .collect(),
        other => return Err(fail(format!("bit depth {other:?} (8 or 16 bits are read)"))),
    };
    Ok(Image { w, h, values })
}

/// Converts ray lengths to z-depths: z = r / |(x, y, 1)| for the pixel's
/// normalized ray (x, y).
fn ray_length_to_z(values: &mut [f32], k: &Intrinsics) {
    for (p, v) in values.iter_mut().enumerate() {
        let (i, j) = ((p % k.w) as f64, (p / k.w) as f64);
        let x = (i + 0.5 - k.cx) / k.fl_x;
        let y = (j + 0.5 - k.cy) / k.fl_y;
        *v = (*v as f64 / (x * x + y * y + 1.0).sqrt()) as f32;
    }
}

/// How [`write_views`] stores depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthEncoding {
    /// 16-bit PNG, sample = round(depth / scale); `depth_unit_scale_factor`
    /// and `integer_depth_scale` in `transforms.json` say `scale`.
    Png16 {
        /// World units per sample unit.
        scale: f64,
    },
    /// float32 `.npy`, world units (NaN → 0).
    Npy,
}

/// Writes `views` into `dir` as `transforms.json` plus `depth/NNNN.png` (or
/// `.npy`) and `mask/NNNN.png` for views with a mask. Every file is written
/// to a temporary name first and renamed only once all are written, so a
/// failure leaves none of them. Returns the paths written.
pub fn write_views(dir: &Path, views: &[View], encoding: DepthEncoding) -> Result<Vec<PathBuf>> {
    use std::io::Write;
    let Some(first) = views.first() else {
        return Err(Error::parameter("views", "nothing to write"));
    };
    if let DepthEncoding::Png16 { scale } = encoding {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::parameter("scale", format!("{scale} is not positive")));
        }
    }
    for sub in ["depth", "mask"] {
        std::fs::create_dir_all(dir.join(sub)).map_err(|e| Error::io(Some(dir.join(sub)), e))?;
    }
    let k = first.intrinsics;
    let ext = if encoding == DepthEncoding::Npy { "npy" } else { "png" };
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let mut frames = Vec::new();
    for (n, v) in views.iter().enumerate() {
        let depth_rel = format!("depth/{n:04}.{ext}");
        let bytes = match encoding {
            DepthEncoding::Npy => {
                let data: Vec<f32> = v.depth.iter().map(|&d| if d.is_finite() { d } else { 0.0 }).collect();
                crate::io::npy::encode_f32(&[v.intrinsics.h, v.intrinsics.w], &data)?
            }
            DepthEncoding::Png16 { scale } => {
                let mut samples = Vec::with_capacity(v.depth.len());
                for &d in &v.depth {
                    let q = if d.is_finite() { (d as f64 / scale).round() } else { 0.0 };
                    if q > u16::MAX as f64 {
                        return Err(Error::parameter(
                            "scale",
                            format!("depth {d} over {scale} does not fit 16 bits; choose a larger scale"),
                        ));
                    }
                    samples.push(q as u16);
                }
                encode_png(v.intrinsics.w, v.intrinsics.h, &Samples::Sixteen(&samples))?
            }
        };
        files.push((dir.join(&depth_rel), bytes));
        let mut frame = serde_json::json!({
            "file_path": depth_rel,
            "depth_file_path": depth_rel,
            "transform_matrix": v.camera_to_world,
        });
        let vk = v.intrinsics;
        if vk != k {
            for (key, val) in [("fl_x", vk.fl_x), ("fl_y", vk.fl_y), ("cx", vk.cx), ("cy", vk.cy)] {
                frame[key] = serde_json::json!(val);
            }
            frame["w"] = serde_json::json!(vk.w);
            frame["h"] = serde_json::json!(vk.h);
        }
        if let Some(mask) = &v.mask {
            let mask_rel = format!("mask/{n:04}.png");
            let samples: Vec<u8> = mask.iter().map(|&m| if m { 255 } else { 0 }).collect();
            files.push((dir.join(&mask_rel), encode_png(vk.w, vk.h, &Samples::Eight(&samples))?));
            frame["mask_path"] = serde_json::json!(mask_rel);
        }
        frames.push(frame);
    }
    let mut root = serde_json::json!({
        "camera_model": "PINHOLE",
        "fl_x": k.fl_x, "fl_y": k.fl_y, "cx": k.cx, "cy": k.cy, "w": k.w, "h": k.h,
        "depth_kind": "z",
        "frames": frames,
    });
    if let DepthEncoding::Png16 { scale } = encoding {
        root["depth_unit_scale_factor"] = serde_json::json!(scale);
        root["integer_depth_scale"] = serde_json::json!(scale);
    }
    let json = serde_json::to_vec_pretty(&root).map_err(|e| Error::internal(e.to_string()))?;
    files.push((dir.join("transforms.json"), json));
    // All or nothing: every temp file first, then the renames.
    let mut temps = Vec::with_capacity(files.len());
    for (path, bytes) in &files {
        let parent = path.parent().unwrap_or(dir);
        let mut tmp = tempfile::Builder::new()
            .prefix(".prim-tmp-")
            .tempfile_in(parent)
            .map_err(|e| Error::io(Some(parent.to_path_buf()), e))?;
        tmp.write_all(bytes).map_err(|e| Error::io(Some(path.clone()), e))?;
        temps.push((tmp, path.clone()));
    }
    let mut written = Vec::with_capacity(temps.len());
    for (tmp, path) in temps {
        tmp.persist(&path).map_err(|e| Error::io(Some(path.clone()), e.error))?;
        written.push(path);
    }
    Ok(written)
}

enum Samples<'a> {
    Eight(&'a [u8]),
    Sixteen(&'a [u16]),
}

fn encode_png(w: usize, h: usize, samples: &Samples<'_>) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let to_err = |e: png::EncodingError| Error::internal(format!("PNG encoding: {e}"));
    let (w32, h32) = (
        u32::try_from(w).map_err(|_| Error::parameter("size", "image too wide"))?,
        u32::try_from(h).map_err(|_| Error::parameter("size", "image too tall"))?,
    );
    let mut enc = png::Encoder::new(&mut out, w32, h32);
    enc.set_color(png::ColorType::Grayscale);
    let data: Vec<u8> = match samples {
        Samples::Eight(s) => {
            enc.set_depth(png::BitDepth::Eight);
            s.to_vec()
        }
        Samples::Sixteen(s) => {
            enc.set_depth(png::BitDepth::Sixteen);
            s.iter().flat_map(|v| v.to_be_bytes()).collect()
        }
    };
    let mut writer = enc.write_header().map_err(to_err)?;
    writer.write_image_data(&data).map_err(to_err)?;
    writer.finish().map_err(to_err)?;
    Ok(out)
}
