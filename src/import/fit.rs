//! Stage 3, fit: Marching-Primitives superquadrics on every part's grid, the
//! parts in parallel (rayon; each part's fit depends only on its grid, so
//! the result does not depend on the thread count).
//!
//! # Parts with no interior
//! A part thinner than its grid's voxels (an open sheet, one quad, a cloth,
//! a wall below a voxel even at the resolution cap) has no inside voxel for
//! the fit to find. Such a part is fitted to a *shell* instead: the field of
//! the points within h of its surface (`TsdfOptions::shell_voxels`), with h
//! the larger of half its measured thickness and
//! [`ImportOptions::shell_voxels`] (1.5) voxels of its grid. The shell's full
//! thickness 2h is recorded (`import.shells` metadata and
//! [`super::PartReport::shell`]). The shell grid replaces the part's grid,
//! so matching, the union refit and the prunes see the same evidence. What
//! is fitted to the shell is the part dilated by h, so after the last stage
//! that reads a grid every such primitive's semi-axes are shrunk by h
//! ([`erode_shells`]). A flat part (a quad, a disc) needs no fit: it gets
//! its bounding box, a thin cuboid or a thin cylinder.
//!
//! Should the fit still find nothing, the part gets one primitive anyway:
//! its principal-axes bounding box (a cuboid, or a thin cylinder when the
//! part is a flat disc), at least 2h thick. No part with a positive-area
//! triangle is dropped.

use super::options::ImportOptions;
use super::state::{Part, Placed, State};
use super::Stage;
use crate::error::Result;
use crate::fit::{fit, symmetric_eigen, FitReport};
use crate::model::{euler_from_matrix, PrimType, Primitive};
use crate::sdf::{compute_tsdf, Tsdf};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// True when `grid` has fewer inside voxels than the fit's smallest region,
/// and a shell is allowed.
pub fn needs_shell(grid: &Tsdf, opts: &ImportOptions) -> bool {
    if opts.shell_voxels.is_none() {
        return false;
    }
    let min = grid
        .n()
        .div_ceil(opts.effective_fit().min_region_divisor.max(1) as usize)
        .max(1);
    grid.values().iter().filter(|&&v| v < 0.0).count() < min
}

/// The part's thickness in voxels of an `n`-point grid over it.
pub fn thickness_voxels(part: &Part, n: usize, opts: &ImportOptions) -> f64 {
    part.thickness / spacing(part, n, opts)
}

/// Voxel spacing of an `n`-point grid over `part`, input units.
pub(super) fn spacing(part: &Part, n: usize, opts: &ImportOptions) -> f64 {
    let (lo, hi) = part.bounds;
    let longest = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    let span = opts.tsdf.range[1] - opts.tsdf.range[0];
    span / (n.max(2) - 1) as f64 * longest / opts.tsdf.longest_edge
}

/// The shell grid of `part` (module docs) and its half-thickness, input
/// units. The grid has `n` points per axis, but no more than N₀
/// (`opts.tsdf.resolution`): the shell is at least three voxels thick by
/// construction, so a finer grid buys it no interior, only time
/// (`import/grid.rs`).
pub fn shell_grid(part: &Part, n: usize, opts: &ImportOptions) -> Result<(Tsdf, Option<f64>)> {
    let n = n.min(opts.tsdf.resolution);
    let s = spacing(part, n, opts);
    let voxels = opts.shell_voxels.unwrap_or(1.5).max(0.5 * part.thickness / s);
    let grid = compute_tsdf(
        &part.mesh,
        &opts.tsdf.with_resolution(n).with_shell_voxels(Some(voxels)),
    )?;
    Ok((grid, Some(voxels * s)))
}

/// What the fit made of one part: its primitives (input coordinates), the
/// fit's report, the shell grid that replaced its grid (with the shell's
/// half-thickness), and whether it got its bounding box.
type PartFit = (Vec<Primitive>, FitReport, Option<(Tsdf, Option<f64>)>, bool);

/// The stage: fits every part, sets [`State::primitives`] (sorted by part)
/// and each part's fit report. A part that is a translated copy of an
/// earlier one (`copies.rs`) takes that part's fit report, and its
/// primitives at the copies' stage ([`place_copies`]).
pub fn run(state: &mut State, opts: &ImportOptions) -> Result<()> {
    if opts.copies {
        take_copies(&mut state.parts);
    }
    let total = state.parts.len();
    let min_half = min_half(state, opts);
    let done = AtomicUsize::new(0);
    let progress = state.progress;
    let step = || progress(Stage::Fit, done.fetch_add(1, Ordering::Relaxed) + 1, total);
    let fitted: Vec<Option<PartFit>> = state
        .parts
        .par_iter()
        .map(|part| {
            if part.copy.is_some() {
                return Ok(None);
            }
            let r = fit_part(part, min_half, opts)?;
            step();
            Ok(Some(r))
        })
        .collect::<Result<_>>()?;
    // Copies in part order: a copy's source comes before it and is no copy.
    // A copy that takes its source's fit holds no primitive until the
    // copies' stage ([`place_copies`]) gives it its source's final ones:
    // the stages in between would only repeat the source's work on it. A
    // source whose fit was not a plain one (a shell, a bounding box) is
    // rare, and its copy is fitted as a part of its own.
    let mut results: Vec<PartFit> = Vec::with_capacity(total);
    for (i, r) in fitted.into_iter().enumerate() {
        let r = match (r, state.parts[i].copy) {
            (Some(r), _) => r,
            (None, Some(c)) => {
                let r = match &results[c.source] {
                    (_, report, None, false) => (Vec::new(), report.clone(), None, false),
                    _ => {
                        state.parts[i].copy = None;
                        fit_part(&state.parts[i], min_half, opts)?
                    }
                };
                step();
                r
            }
            (None, None) => return Err(crate::error::Error::internal("a part was neither fitted nor a copy")),
        };
        results.push(r);
    }
    state.primitives.clear();
    for (i, (prims, report, replaced, fallback)) in results.into_iter().enumerate() {
        let part = &mut state.parts[i];
        part.fit = Some(report);
        part.fallback = fallback;
        if let Some((g, h)) = replaced {
            part.grid = Some(g);
            part.shell = h;
        }
        state.primitives.extend(prims.into_iter().map(|primitive| Placed {
            primitive,
            part: i,
            source_cost: 0.0,
            candidates: Vec::new(),
            negative: false,
        }));
    }
    Ok(())
}

/// Marks the parts that are translated copies of an earlier part
/// (`copies.rs`) and gives each its source's shell and thickness, so the
/// last shell step treats both alike. Only where the grid stage treated the
/// two alike: grids of one size, both solid or both shells of the same
/// thickness (to 10⁻⁶); a part whose grid differs stays a part of its own.
/// A copy keeps its own grid, which no stage reads while it holds no
/// primitive ([`run`]).
fn take_copies(parts: &mut [Part]) {
    let copies = super::copies::find_copies(parts);
    for (i, copy) in copies.into_iter().enumerate() {
        let Some(c) = copy else { continue };
        let (source, part) = (&parts[c.source], &parts[i]);
        let (Some(from), Some(own)) = (source.grid.as_ref(), part.grid.as_ref()) else {
            continue;
        };
        let same_shell = match (source.shell, part.shell) {
            (None, None) => true,
            (Some(a), Some(b)) => (a - b).abs() <= 1e-6 * a.abs().max(b.abs()),
            _ => false,
        };
        if from.n() != own.n() || !same_shell {
            continue;
        }
        let (shell, thickness) = (source.shell, source.thickness);
        parts[i].shell = shell;
        parts[i].thickness = thickness;
        parts[i].copy = Some(c);
    }
}

/// Fits one part (module docs): its bounding box when it is flat, else the
/// fit on its grid, on a shell when that finds nothing, and its bounding
/// box when the shell finds nothing either.
fn fit_part(part: &Part, min_half: f64, opts: &ImportOptions) -> Result<PartFit> {
    let fit_opts = opts.effective_fit();
    let grid = part.grid()?;
    if let Some(p) = flat_primitive(part, min_half.max(0.5 * part.thickness), opts)? {
        let report = fit(grid, &fit_opts)?.report;
        return Ok((vec![p], report, None, true));
    }
    let mut fitted = fit(grid, &fit_opts)?;
    let mut replaced = None;
    if fitted.primitives.is_empty() && part.shell.is_none() && opts.shell_voxels.is_some() {
        let (g, h) = shell_grid(part, grid.n(), opts)?;
        fitted = fit(&g, &fit_opts)?;
        replaced = Some((g, h));
    }
    let mut fallback = false;
    // A part with no triangles is a grid imported alone
    // (`import_grid`): it has no box to fall back on (its box of no
    // vertices was NaN), so the import reports that it found nothing.
    if fitted.primitives.is_empty() && part.mesh.triangle_count() > 0 {
        let half = replaced
            .as_ref()
            .and_then(|r| r.1)
            .or(part.shell)
            .unwrap_or_else(|| opts.shell_voxels.unwrap_or(1.5) * spacing(part, grid.n(), opts));
        fitted.primitives.push(bounding_primitive(part, half, opts.raw)?);
        fallback = true;
    }
    Ok((fitted.primitives, fitted.report, replaced, fallback))
}

/// The primitive moved by `offset` (input units).
pub(super) fn moved(p: &Primitive, offset: [f64; 3]) -> Result<Primitive> {
    let t = p.translation();
    let t = [0, 1, 2].map(|k| (f64::from(t[k]) + offset[k]) as f32);
    Primitive::new(p.kind(), p.size(), p.eps(), t, p.rotation())
}

/// The copies' stage, after every stage that refits or prunes per part:
/// each copy that took its source's fit (it has held no primitive since,
/// [`run`]) gets its source's final primitives, moved. Why not let the
/// stages in between run on the copy, even on its source's grid moved
/// (tried): a refit can land elsewhere from a start that differs by the
/// rounding of the move (one of the tea set's 99 copied primitives came
/// out 29 % longer in one axis), and the work would be the source's again.
pub(crate) fn place_copies(state: &mut State, _opts: &ImportOptions) -> Result<()> {
    if state.parts.iter().all(|p| p.copy.is_none()) {
        return Ok(());
    }
    let ranges = state.part_ranges();
    let mut out: Vec<Placed> = Vec::with_capacity(state.primitives.len());
    for (i, part) in state.parts.iter().enumerate() {
        match part.copy {
            Some(c) => {
                for placed in &state.primitives[ranges[c.source].clone()] {
                    let mut p = placed.clone();
                    p.primitive = moved(&placed.primitive, c.offset)?;
                    p.part = i;
                    out.push(p);
                }
            }
            None => out.extend_from_slice(&state.primitives[ranges[i].clone()]),
        }
    }
    state.primitives = out;
    Ok(())
}

/// Half of [`ImportOptions::min_thickness`], input units.
fn min_half(state: &State, opts: &ImportOptions) -> f64 {
    0.5 * opts.min_thickness
        * state.mesh.bounds().map_or(0.0, |(lo, hi)| {
            (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt()
        })
}

/// The last shell step (module docs), run after every stage that reads a
/// grid: a primitive fitted to a shell of half-thickness h stands for the
/// part dilated by h (the shell holds every point within h of the
/// surface), so each of its semi-axes is shrunk by h, down to no less than
/// half the part's thickness and half of [`ImportOptions::min_thickness`].
/// A rod 0.02 thick in a shell 1.5 voxels deep came back 0.067 thick
/// before this, and forty such rods 0.1 apart merged into one slab
/// (tests/parts.rs, the lattice). Parts with no shell and the
/// bounding-box fallbacks (already the part's box) are left as they are.
pub(crate) fn erode_shells(state: &mut State, opts: &ImportOptions) -> Result<()> {
    let min_half = min_half(state, opts);
    for placed in &mut state.primitives {
        let part = &state.parts[placed.part];
        let Some(h) = part.shell.filter(|&h| h > 0.0 && !part.fallback) else {
            continue;
        };
        let floor = min_half.max(0.5 * part.thickness);
        let p = &placed.primitive;
        let size = p.size().map(|a| (f64::from(a) - h).max(floor.min(f64::from(a))) as f32);
        placed.primitive = Primitive::new(p.kind(), size, p.eps(), p.translation(), p.rotation())?;
    }
    Ok(())
}

/// The bounding-box primitive of a flat part ([`ImportOptions::flat_ratio`]),
/// or `None` for a part that is not flat.
fn flat_primitive(part: &Part, min_half: f64, opts: &ImportOptions) -> Result<Option<Primitive>> {
    if is_flat(part, opts) {
        Ok(Some(bounding_primitive(part, min_half, opts.raw)?))
    } else {
        Ok(None)
    }
}

/// True when the part's principal-axes box is thinner than
/// [`ImportOptions::flat_ratio`] of its middle extent.
pub fn is_flat(part: &Part, opts: &ImportOptions) -> bool {
    let (mut h, _, _) = principal_box(part);
    h.sort_by(f64::total_cmp);
    h[0] < opts.flat_ratio * h[1]
}

/// The part's principal-axes box: half extents, centre, axes (columns).
fn principal_box(part: &Part) -> ([f64; 3], [f64; 3], [[f64; 3]; 3]) {
    let (half, centre, axes, _) = principal_box_area(part);
    (half, centre, axes)
}

/// [`principal_box`] and the part's face area: its area seen along its
/// thinnest principal axis, counting a closed surface's two sides once
/// (½ (Σ |Aₖ·z| + |Σ Aₖ·z|) over the triangles' vector areas Aₖ: a closed
/// plate gives each face once in the first sum and nothing in the second,
/// an open sheet its one side in each).
fn principal_box_area(part: &Part) -> ([f64; 3], [f64; 3], [[f64; 3]; 3], f64) {
    let mesh = &part.mesh;
    let mut area = 0.0;
    let mut mean = [0.0; 3];
    // Each triangle's corners, area and vector area (normal × area).
    let tris: Vec<([[f64; 3]; 3], f64, [f64; 3])> = (0..mesh.triangle_count())
        .map(|i| {
            let t = mesh.corners(i);
            let e1 = [0, 1, 2].map(|k| t[1][k] - t[0][k]);
            let e2 = [0, 1, 2].map(|k| t[2][k] - t[0][k]);
            let c = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            let vector = c.map(|v| 0.5 * v);
            (t, 0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt(), vector)
        })
        .collect();
    for (t, a, _) in &tris {
        area += a;
        for k in 0..3 {
            mean[k] += a * (t[0][k] + t[1][k] + t[2][k]) / 3.0;
        }
    }
    let area = area.max(f64::MIN_POSITIVE);
    let mean = mean.map(|v| v / area);
    // The exact second moment of the surface about its centroid: over a
    // triangle of area A with corners dₖ (relative to the centroid),
    // ∫ x xᵀ dA = A/12 (Σ dₖ dₖᵀ + s sᵀ), s = Σ dₖ. Weighting the corners
    // alone turned a two-triangle quad's axes by 0.21 rad towards its
    // diagonal (the two corners the triangles share counted twice), so its
    // bounding cuboid left the quad's box (tests/parts.rs).
    let mut cov = [[0.0; 3]; 3];
    for (t, a, _) in &tris {
        let d = t.map(|p| [0, 1, 2].map(|k| p[k] - mean[k]));
        let s = [0, 1, 2].map(|k| d[0][k] + d[1][k] + d[2][k]);
        for i in 0..3 {
            for j in 0..3 {
                let corners: f64 = d.iter().map(|q| q[i] * q[j]).sum();
                cov[i][j] += a / 12.0 * (corners + s[i] * s[j]);
            }
        }
    }
    let (axes, _) = symmetric_eigen(cov);
    // Project onto the axes for the extents.
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in mesh.positions() {
        let d = [0, 1, 2].map(|k| p[k] as f64 - mean[k]);
        for j in 0..3 {
            let x = d[0] * axes[0][j] + d[1] * axes[1][j] + d[2] * axes[2][j];
            lo[j] = lo[j].min(x);
            hi[j] = hi[j].max(x);
        }
    }
    let half = [0, 1, 2].map(|j| 0.5 * (hi[j] - lo[j]));
    let mid = [0, 1, 2].map(|j| 0.5 * (hi[j] + lo[j]));
    let centre = [0, 1, 2].map(|k| mean[k] + (0..3).map(|j| axes[k][j] * mid[j]).sum::<f64>());
    let thin = (0..3).min_by(|&a, &b| half[a].total_cmp(&half[b])).unwrap_or(2);
    let along = |v: &[f64; 3]| (0..3).map(|k| v[k] * axes[k][thin]).sum::<f64>();
    let unsigned: f64 = tris.iter().map(|(_, _, v)| along(v).abs()).sum();
    let signed: f64 = tris.iter().map(|(_, _, v)| along(v)).sum();
    (half, centre, axes, 0.5 * (unsigned + signed.abs()))
}

/// The part's principal-axes bounding box as one primitive, each semi-axis
/// at least `min_half` (input units): a cylinder when the part is flat and
/// fills about π/4 of its box's face (a disc), else a cuboid. With `raw`,
/// the same shapes as type-0 superquadrics.
pub fn bounding_primitive(part: &Part, min_half: f64, raw: bool) -> Result<Primitive> {
    if part.mesh.triangle_count() == 0 {
        return Err(crate::error::Error::internal(
            "the bounding box of a part with no triangle",
        ));
    }
    let (half, centre, mut axes, face) = principal_box_area(part);
    let mut half = half.map(|h| h.max(min_half));
    // Put the thinnest axis on local z (a cyclic permutation keeps det = +1).
    let thin = (0..3).min_by(|&a, &b| half[a].total_cmp(&half[b])).unwrap_or(2);
    for _ in 0..(2 - thin) {
        half.rotate_right(1);
        for row in axes.iter_mut() {
            row.rotate_right(1);
        }
    }
    // A flat part covering ≈ π/4 of its box's face is a disc (an open
    // disc as well as a closed one: `face` counts one side).
    let fill = face / (4.0 * half[0] * half[1]);
    let flat = half[2] < 0.1 * half[0].min(half[1]);
    let disc = flat && (0.70..0.88).contains(&fill);
    let (kind, eps) = match (raw, disc) {
        (false, true) => (PrimType::SuperellipticCylinder, [0.1, 1.0]),
        (false, false) => (PrimType::Cuboid, [0.1, 0.1]),
        (true, true) => (PrimType::Superquadric, [0.1, 1.0]),
        (true, false) => (PrimType::Superquadric, [0.1, 0.1]),
    };
    let r = euler_from_matrix(&axes);
    Primitive::new(
        kind,
        half.map(|v| v as f32),
        eps,
        centre.map(|v| v as f32),
        r.map(|v| v as f32),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::TriMesh;

    fn part(mesh: TriMesh) -> Part {
        crate::testing::part_of(mesh)
    }

    #[test]
    fn a_rectangle_s_box_has_the_rectangle_s_edges() {
        // Two triangles of a 2 × 1 quad share the diagonal's corners: the
        // exact moments still give the edges as axes.
        let quad = TriMesh::new(
            vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        let p = bounding_primitive(&part(quad), 0.01, false).unwrap();
        assert_eq!(p.kind(), PrimType::Cuboid);
        let mut s = p.size().map(f64::from);
        s.sort_by(f64::total_cmp);
        assert!(
            (s[0] - 0.01).abs() < 1e-6 && (s[1] - 0.5).abs() < 1e-5 && (s[2] - 1.0).abs() < 1e-5,
            "{p:?}"
        );
        let t = p.translation();
        assert!((t[0] - 1.0).abs() < 1e-5 && (t[1] - 0.5).abs() < 1e-5, "{p:?}");
    }

    #[test]
    fn an_open_disc_is_a_cylinder_and_a_closed_square_plate_a_cuboid() {
        let n = 64;
        let mut v = vec![[0.0f32; 3]];
        let mut t = Vec::new();
        for i in 0..n {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            v.push([a.cos(), a.sin(), 0.0]);
            t.push([0, 1 + i as u32, 1 + ((i + 1) % n) as u32]);
        }
        let disc = bounding_primitive(&part(TriMesh::new(v, t).unwrap()), 0.01, false).unwrap();
        assert_eq!(disc.kind(), PrimType::SuperellipticCylinder, "{disc:?}");
        let plate = Primitive::new(PrimType::Cuboid, [1.0, 1.0, 0.01], [0.1, 0.1], [0.0; 3], [0.0; 3]).unwrap();
        let mesh = crate::tess::tessellate(&plate, &crate::tess::TessOptions::DEFAULT).unwrap();
        let boxed = bounding_primitive(&part(mesh), 0.01, false).unwrap();
        assert_eq!(boxed.kind(), PrimType::Cuboid, "{boxed:?}");
    }
}
