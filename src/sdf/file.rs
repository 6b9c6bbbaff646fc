//! TSDF grid files: float32 `.npy` with a `GRID.json` sidecar, and the
//! Marching-Primitives CSV grid.
//!
//! # `.npy` (NumPy format 1.0)
//! A float32 little-endian (`'<f4'`) array of shape `(N, N, N)`, C order,
//! indexed `[ix][iy][iz]` exactly as [`Tsdf::values`] stores it: z varies
//! fastest, and sample `(ix, iy, iz)` lies at
//! `(lo + ix·spacing, lo + iy·spacing, lo + iz·spacing)` in the normalized
//! frame. In NumPy, `np.load("GRID.npy")[ix, iy, iz]`.
//!
//! The sidecar (same path, extension `.json`) holds what the array cannot:
//! ```json
//! { "format": "prim-tsdf", "version": 1,
//!   "axis_order": "...",
//!   "normalization": { "centre": [cx, cy, cz], "scale": s },
//!   "grid": { "n": 100, "range": [-1.0, 1.0], "spacing": 0.0202 },
//!   "truncation": 0.0242 }
//! ```
//! with `normalized = (input − centre) · scale`. Distances are in normalized
//! units, negative inside, clamped to ±truncation.
//!
//! # Marching-Primitives CSV
//! One number per line: N, then the six range values x_lo, x_hi, y_lo, y_hi,
//! z_lo, z_hi, then the N³ samples with **x fastest** (MATLAB's column-major
//! `ndgrid` order, as `mesh2sdf_convert.py` writes and `demo_script.m` reads
//! it). The file has no normalization or truncation; [`read_grid`] takes the
//! identity map and Marching-Primitives' own 1.2 × spacing, and reads commas
//! or whitespace as separators.
//!
//! Readers check everything before trusting it: magic, version, header
//! dictionary, dtype, shape against [`Limits`] (before allocating), the data
//! length, every sidecar field, and every CSV number (with its line).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::grid::{Normalization, Tsdf};
use crate::error::{Error, Position, Result};
use crate::limits::Limits;

/// Which grid file to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum GridFormat {
    /// float32 `.npy` plus the `.json` sidecar.
    Npy,
    /// Marching-Primitives' CSV grid.
    MpCsv,
}

/// The `.json` sidecar of a `.npy` grid (see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridSidecar {
    /// Always `"prim-tsdf"`.
    pub format: String,
    /// Sidecar version; this build writes and reads 1.
    pub version: u32,
    /// How the array is indexed, in words.
    pub axis_order: String,
    /// Input → normalized map.
    pub normalization: Normalization,
    /// The sample grid.
    pub grid: SidecarGrid,
    /// Truncation distance, normalized units.
    pub truncation: f64,
}

/// The `grid` object of [`GridSidecar`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SidecarGrid {
    /// Points per axis.
    pub n: usize,
    /// `[lo, hi]` on every axis.
    pub range: [f64; 2],
    /// (hi − lo)/(N − 1).
    pub spacing: f64,
}

const SIDECAR_FORMAT: &str = "prim-tsdf";
const AXIS_ORDER: &str = "C order, values[ix][iy][iz] (z fastest); sample (ix, iy, iz) at \
                          (lo + ix*spacing, lo + iy*spacing, lo + iz*spacing); negative inside";

/// The sidecar path of a `.npy` grid: the same path with extension `.json`.
pub fn sidecar_path(npy: &Path) -> PathBuf {
    npy.with_extension("json")
}

/// Writes `tsdf` to `path` (atomically; for [`GridFormat::Npy`] also the
/// sidecar beside it).
pub fn write_grid(path: &Path, tsdf: &Tsdf, format: GridFormat) -> Result<()> {
    match format {
        GridFormat::Npy => {
            let side = GridSidecar {
                format: SIDECAR_FORMAT.into(),
                version: 1,
                axis_order: AXIS_ORDER.into(),
                normalization: tsdf.normalization(),
                grid: SidecarGrid {
                    n: tsdf.n(),
                    range: [tsdf.lo(), tsdf.hi()],
                    spacing: tsdf.spacing(),
                },
                truncation: tsdf.truncation(),
            };
            let text = serde_json::to_string_pretty(&side).map_err(|e| Error::internal(e.to_string()))?;
            // Both files or neither: a grid without its sidecar cannot be read back.
            crate::io::atomic_write_pair(path, &sidecar_path(path), |w, side| {
                write_npy(w, tsdf)?;
                side.write_all(text.as_bytes())?;
                side.write_all(b"\n")?;
                Ok(())
            })
        }
        GridFormat::MpCsv => crate::io::atomic_write(path, |w| write_mp_csv(w, tsdf)),
    }
}

fn write_npy(w: &mut dyn Write, tsdf: &Tsdf) -> Result<()> {
    let n = tsdf.n();
    w.write_all(&crate::io::npy::encode_f32(&[n, n, n], tsdf.values())?)?;
    Ok(())
}

fn write_mp_csv(w: &mut dyn Write, tsdf: &Tsdf) -> Result<()> {
    let n = tsdf.n();
    let mut s = String::new();
    s.push_str(&format!("{n}\n"));
    for _ in 0..3 {
        s.push_str(&format!("{}\n{}\n", tsdf.lo(), tsdf.hi()));
    }
    for iz in 0..n {
        for iy in 0..n {
            for ix in 0..n {
                s.push_str(&format!("{}\n", tsdf.get(ix, iy, iz)));
            }
        }
    }
    w.write_all(s.as_bytes())?;
    Ok(())
}

/// Reads a grid written by [`write_grid`] (format by extension: `.npy` needs
/// its sidecar, `.csv` is the Marching-Primitives grid). Every count is
/// checked against `limits` before allocation.
pub fn read_grid(path: &Path, limits: &Limits) -> Result<Tsdf> {
    let bytes = crate::io::read::read_file_limited(path, limits)?;
    let is_csv = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let r = if is_csv {
        read_mp_csv(&bytes, limits)
    } else {
        read_npy_with_sidecar(&bytes, path, limits)
    };
    r.map_err(|e| e.with_path(path))
}

fn check_n(n: u64, position: Position, limits: &Limits) -> Result<usize> {
    if n < 2 {
        return Err(Error::format(
            position,
            None,
            format!("N = {n}; a grid needs at least 2 points per axis"),
        ));
    }
    let voxels = n.saturating_pow(3);
    Limits::check(position.clone(), "SDF voxels", voxels, limits.max_sdf_voxels)?;
    limits.check_alloc(position, "SDF bytes", voxels, 4)?;
    Ok(n as usize)
}

fn read_npy_with_sidecar(bytes: &[u8], path: &Path, limits: &Limits) -> Result<Tsdf> {
    let (n, values) = read_npy(bytes, limits)?;
    let side_path = sidecar_path(path);
    let text = crate::io::read::read_file_limited(&side_path, limits)?;
    let side: GridSidecar = serde_json::from_slice(&text).map_err(|e| {
        Error::format(
            Position::line(e.line() as u64).with_path(&side_path),
            None,
            format!("grid sidecar (column {}): {e}", e.column()),
        )
    })?;
    let at = || Position::default().with_path(&side_path);
    let bad = |m: String| Error::format(at(), None, m);
    if side.format != SIDECAR_FORMAT || side.version != 1 {
        return Err(Error::unsupported(
            at(),
            format!(
                "sidecar format {:?} version {} (this build reads {SIDECAR_FORMAT:?} 1)",
                side.format, side.version
            ),
        ));
    }
    if side.grid.n != n {
        return Err(bad(format!("sidecar grid.n = {} but the array is {n}³", side.grid.n)));
    }
    let [lo, hi] = side.grid.range;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(bad(format!("grid.range [{lo}, {hi}] is not a finite, non-empty range")));
    }
    let spacing = (hi - lo) / (n - 1) as f64;
    let close = (side.grid.spacing - spacing).abs() <= 1e-9 * spacing.abs().max(1.0);
    if !close {
        return Err(bad(format!(
            "grid.spacing {} disagrees with range and n ({spacing})",
            side.grid.spacing
        )));
    }
    let t = side.truncation;
    if !(t.is_finite() && t > 0.0) {
        return Err(bad(format!("truncation {t} is not positive")));
    }
    let m = side.normalization;
    if !(m.scale.is_finite() && m.scale > 0.0 && m.centre.iter().all(|c| c.is_finite())) {
        return Err(bad("normalization.scale must be positive and centre finite".into()));
    }
    Tsdf::new(n, lo, hi, t, m, values).map_err(|e| bad(format!("{e}")))
}

/// Parses a `.npy` array of shape (N, N, N), `<f4` or `<f8`, C or Fortran
/// order ([`crate::io::npy::read_f32`]), into C-order f32 values, all finite.
fn read_npy(bytes: &[u8], limits: &Limits) -> Result<(usize, Vec<f32>)> {
    const SEC: Option<&str> = Some("NumPy .npy format");
    let (dims, values) = crate::io::npy::read_f32(bytes, limits)?;
    let at = || Position::byte(10);
    if dims.len() != 3 || dims[0] != dims[1] || dims[1] != dims[2] {
        return Err(Error::format(
            at(),
            SEC,
            format!("shape {dims:?} is not a cube (N, N, N)"),
        ));
    }
    let n = check_n(dims[0] as u64, at(), limits)?;
    if let Some(src) = values.iter().position(|v| !v.is_finite()) {
        let data_at = crate::io::npy::data_offset(bytes);
        let width = (bytes.len() - data_at) / values.len().max(1);
        return Err(Error::format(
            Position::record(src as u64, Some((data_at + src * width) as u64)),
            SEC,
            format!("sample {src} is not finite"),
        ));
    }
    Ok((n, values))
}

fn read_mp_csv(bytes: &[u8], limits: &Limits) -> Result<Tsdf> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        Error::format(
            Position::byte(e.valid_up_to() as u64),
            None,
            "Marching-Primitives CSV is not UTF-8 text",
        )
    })?;
    // (number, line) in file order.
    let mut nums = text.lines().enumerate().flat_map(|(i, l)| {
        l.split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(move |s| (s, i as u64 + 1))
    });
    let last_line = text.lines().count() as u64;
    let mut next = |what: &str| -> Result<(f64, u64)> {
        let Some((s, line)) = nums.next() else {
            return Err(Error::format(
                Position::line(last_line),
                None,
                format!("file ends where {what} was expected"),
            ));
        };
        let v: f64 = s
            .parse()
            .map_err(|_| Error::format(Position::line(line), None, format!("`{s}` ({what}) is not a number")))?;
        if !v.is_finite() {
            return Err(Error::format(
                Position::line(line),
                None,
                format!("{what} {s} is not finite"),
            ));
        }
        Ok((v, line))
    };
    let (nf, nline) = next("N")?;
    if nf.fract() != 0.0 || nf < 0.0 {
        return Err(Error::format(
            Position::line(nline),
            None,
            format!("N = {nf} is not a whole number"),
        ));
    }
    let n = check_n(nf as u64, Position::line(nline), limits)?;
    let mut range = [0.0; 6];
    let mut rline = nline;
    for r in &mut range {
        let (v, l) = next("a range value")?;
        *r = v;
        rline = l;
    }
    let (lo, hi) = (range[0], range[1]);
    if range[2..] != [lo, hi, lo, hi] || lo >= hi {
        return Err(Error::unsupported(
            Position::line(rline),
            format!("range {range:?}: only cubic grids with lo < hi, equal on every axis, are read"),
        ));
    }
    let mut values = vec![0f32; n * n * n];
    for iz in 0..n {
        for iy in 0..n {
            for ix in 0..n {
                values[(ix * n + iy) * n + iz] = next("a sample")?.0 as f32;
            }
        }
    }
    if let Some((s, line)) = nums.next() {
        return Err(Error::format(
            Position::line(line),
            None,
            format!("`{s}` after the {n}³ samples (N and the data disagree)"),
        ));
    }
    let spacing = (hi - lo) / (n - 1) as f64;
    // Marching-Primitives' demo_script.m: truncation = 1.2 × interval.
    Tsdf::new(n, lo, hi, 1.2 * spacing, Normalization::IDENTITY, values)
}
