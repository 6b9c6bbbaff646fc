//! Stage 2, grid: one normalized TSDF grid per part, fine enough for the
//! part's thinnest feature.
//!
//! # The resolution rule
//! A part is normalized like a whole mesh (docs/design.md §5: its bounding box
//! centred, its longest edge L scaled to [`TsdfOptions::longest_edge`] = 1.6
//! inside [−1, 1]³), so its voxel spacing is `s = 2·L / (1.6·(N − 1))` input
//! units. With the part's thickness t (the thinnest of its pieces carrying
//! ≥ 5 % of its area, each measured as 2·volume / area; a piece is a
//! component, or a lid with the pot it closes: `parts.rs`), the grid has
//!
//! `N = clamp(⌈1 + k·2·L / (1.6·t)⌉, N₀, N_max)`
//!
//! points per axis, so that t spans k = [`ImportOptions::feature_voxels`]
//! (3) voxels; N₀ is [`TsdfOptions::resolution`] (100) and N_max
//! [`ImportOptions::max_resolution`] (160). A compact part keeps N₀ (a
//! single-part model imports exactly as before parts existed); a plate 2 %
//! of its extent gets 160 (the cap) where 189 was asked. When the grids together would hold more than
//! [`ImportOptions::max_total_voxels`], every N is scaled by the same factor.
//! With `max_resolution` `None` every part uses N₀ (`--resolution N`).
//!
//! A flat part keeps N₀: it gets its bounding-box primitive (`fit.rs`).
//!
//! # Thin features on a fat part: regrid at the cap
//! The thickness 2·volume / area is a mean, and a thin feature on a fat
//! body hides in it: a plane's wings (3.6 % of its extent, N = 107; recall@0.02
//! 0.935, the wing tips lost). So after a part's solid grid is made below
//! the cap, the grid is checked: of [`COVER_SAMPLES`] points spread over
//! the part's surface by area, the share with no inside voxel at least
//! [`COVER_DEPTH`] (½) voxel deep among the 4³ grid points around it is
//! surface the fit cannot reach. Above [`ImportOptions::regrid_uncovered`]
//! (3 %) the part is gridded again at the cap, in part order while the
//! grids stay within [`ImportOptions::max_total_voxels`]. Measured on the
//! corpus (17 Dec 2026): the plane 8.7 % (→ 160: recall 0.999, CD-L2 0.126 →
//! 0.011 ×10⁻³ at 30 000 points, 16 → 22 primitives, 1.1 → 4.2 s of CPU);
//! every other solid part at most 2.3 % (CSG's third part; its recall is
//! already 1.000), most 0. Why 3 %: recall@0.02 ≥ 0.95 leaves 5 % of the
//! surface to lose, and a grid that already cannot reach 3 % of it puts
//! that at risk.
//!
//! # Thin parts with thick components: split first
//! A part is as thin as its thinnest real piece, so one thin panel put a
//! whole cabinet (carcass, doors, drawers: one part, since they touch) on
//! the shell below, and the volume between the panels was lost (IoU
//! 0.944 → 0.795). So before the grids are made, a part that is thin by
//! the test below is split into its thin components (thinner than
//! [`ImportOptions::shell_below_voxels`] voxels of the part's grid) and its
//! thick ones, each side into touching groups again (`parts.rs`,
//! `split_thin`), when the thick ones carry at least 5 % of the part's area
//! and the parts stay within [`ImportOptions::max_parts`]. Each piece then
//! gets the grid its own thickness asks for: a door over its own, smaller
//! box may span enough voxels to be fitted solid.
//!
//! # Thin parts: the shell
//! A part whose thickness still spans fewer than
//! [`ImportOptions::shell_below_voxels`] (2) voxels of its grid, and a part
//! whose grid has no interior region the fit could find (fewer inside
//! voxels than the fit's smallest region), get the shell grid of `fit.rs`
//! instead, at N₀: the shell is at least three voxels thick by construction,
//! so a finer grid buys it no interior. Why the first test: a wall of one
//! or two voxels has inside voxels only in patches, and the fit broke it
//! into slivers. Measured (16–17 Dec 2026, `tests/parts.rs`, the cup with a
//! 1 % wall, 1.27 voxels at the cap): solid grid 116 primitives, recall@0.02
//! 0.816; shell at the cap 61, 0.993; shell at N₀ 34, 0.989, in a third of
//! the time. The tea set (ten thin-walled cups, a pot, a tray): recall
//! 0.853 → 1.000, CD-L2 0.148 → 0.007 ×10⁻³; the homecart frame (44 rods,
//! a shell at the cap before): 13.9 → 2.1 s of CPU, 29 → 12 primitives
//! (docs/bench-import.md).

use super::fit::{is_flat, needs_shell, shell_grid, spacing, thickness_voxels};
use super::options::ImportOptions;
use super::parts::{area, split_thin};
use super::state::{Part, State};
use super::Stage;
use crate::error::{Error, Result};
use crate::sdf::{compute_tsdf, Tsdf};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The grid points per axis the rule of the module docs gives a part with
/// longest edge `longest` and thickness `thickness` (input units).
pub fn resolution_for(longest: f64, thickness: f64, opts: &ImportOptions) -> usize {
    let base = opts.tsdf.resolution;
    let Some(cap) = opts.max_resolution else {
        return base;
    };
    let cap = cap.max(base);
    let span = opts.tsdf.range[1] - opts.tsdf.range[0];
    let want = 1.0 + opts.feature_voxels * span * longest / (opts.tsdf.longest_edge * thickness);
    if want.is_finite() {
        (want.ceil() as usize).clamp(base, cap)
    } else {
        cap
    }
}

/// True when `part` (not flat, of measured thickness) is thinner than
/// [`ImportOptions::shell_below_voxels`] voxels of its `n`-point grid, so
/// that it is fitted to its shell (module docs).
fn is_thin(part: &Part, flat: bool, n: usize, opts: &ImportOptions) -> bool {
    opts.shell_voxels.is_some()
        && part.thickness > 0.0
        && !flat
        && thickness_voxels(part, n, opts) < opts.shell_below_voxels
}

/// The grid points per axis of a part that is not flat (the rule of the module docs).
fn part_resolution(part: &Part, opts: &ImportOptions) -> usize {
    let (lo, hi) = part.bounds;
    let longest = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    resolution_for(longest, part.thickness, opts)
}

/// What the grid stage measures of a part once: whether it is flat, and
/// the grid points per axis the resolution rule gives it (N₀ when flat).
#[derive(Debug, Clone, Copy)]
struct Measured {
    flat: bool,
    n: usize,
}

/// Measures `part` ([`Measured`]): one pass over its triangles for the
/// flatness test.
fn measure(part: &Part, opts: &ImportOptions) -> Measured {
    let flat = is_flat(part, opts);
    // A flat part gets its bounding-box primitive (`fit.rs`), which no
    // finer grid would improve.
    let n = if flat {
        opts.tsdf.resolution
    } else {
        part_resolution(part, opts)
    };
    Measured { flat, n }
}

/// Replaces every thin part that also holds thick components by its thin
/// and its thick pieces (`parts.rs`, [`split_thin`]), as long as the parts
/// stay within [`ImportOptions::max_parts`]; the module docs say why.
/// Returns what it measured of each part in the new list: a part that is
/// kept is measured once, here, and only new pieces are measured besides.
fn split_thin_parts(state: &mut State, opts: &ImportOptions) -> Result<Vec<Measured>> {
    let diag = state.mesh.bounds().map_or(0.0, |(lo, hi)| {
        (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt()
    });
    let (tol, close_tol) = (opts.touch_tolerance * diag, opts.close_tolerance * diag);
    let before = std::mem::take(&mut state.parts);
    let mut budget = opts.max_parts.saturating_sub(before.len());
    let mut measured = Vec::with_capacity(before.len());
    for part in before {
        let m = measure(&part, opts);
        if opts.split_parts && is_thin(&part, m.flat, m.n, opts) {
            let s = spacing(&part, m.n, opts);
            if let Some(pieces) = split_thin(&part, |t| t < opts.shell_below_voxels * s, tol, close_tol)? {
                if pieces.len() - 1 <= budget {
                    budget -= pieces.len() - 1;
                    measured.extend(pieces.iter().map(|p| measure(p, opts)));
                    state.parts.extend(pieces);
                    continue;
                }
            }
        }
        measured.push(m);
        state.parts.push(part);
    }
    Ok(measured)
}

/// Surface samples [`uncovered_share`] takes.
pub const COVER_SAMPLES: usize = 4096;
/// How deep (voxels) an inside voxel near a surface sample must be for the sample to count as covered.
pub const COVER_DEPTH: f64 = 0.5;

/// The share of `part`'s surface (area-weighted samples, deterministic)
/// with no inside voxel [`COVER_DEPTH`] deep among the 4³ grid points
/// around it: surface the fit cannot reach, since a region is made of
/// inside voxels.
fn uncovered_share(part: &Part, grid: &Tsdf) -> f64 {
    let mesh = &part.mesh;
    let areas: Vec<f64> = (0..mesh.triangle_count()).map(|i| area(&mesh.corners(i))).collect();
    let total: f64 = areas.iter().sum();
    if total.is_nan() || total <= 0.0 {
        return 0.0;
    }
    let n = grid.n();
    let norm = grid.normalization();
    let step = total / COVER_SAMPLES as f64;
    let (mut acc, mut next, mut k) = (0.0, 0.5 * step, 0usize);
    let (mut drawn, mut uncovered) = (0usize, 0usize);
    for (i, a) in areas.iter().enumerate() {
        acc += a;
        while next <= acc && k < COVER_SAMPLES {
            next += step;
            k += 1;
            // A point of the triangle from a low-discrepancy pair (folded into it).
            let (mut u, mut v) = (
                (k as f64 * 0.618_033_988_749_895) % 1.0,
                (k as f64 * 0.754_877_666_246_693) % 1.0,
            );
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let t = mesh.corners(i);
            let p = [0, 1, 2].map(|j| t[0][j] + u * (t[1][j] - t[0][j]) + v * (t[2][j] - t[0][j]));
            let q = norm.forward(p);
            let cell =
                q.map(|c| (((c - grid.lo()) / grid.spacing()).floor().max(0.0) as usize).min(n.saturating_sub(2)));
            let lo = cell.map(|c| c.saturating_sub(1));
            let hi = cell.map(|c| (c + 2).min(n - 1));
            let deep = -(COVER_DEPTH * grid.spacing()) as f32;
            let inside =
                (lo[0]..=hi[0]).any(|x| (lo[1]..=hi[1]).any(|y| (lo[2]..=hi[2]).any(|z| grid.get(x, y, z) <= deep)));
            drawn += 1;
            if !inside {
                uncovered += 1;
            }
        }
    }
    if drawn == 0 {
        0.0
    } else {
        uncovered as f64 / drawn as f64
    }
}

/// Scales `ns` evenly until Σ N³ ≤ `budget` (no N below 16, nor above what it was).
fn fit_budget(ns: &mut [usize], budget: u64) {
    let total = |ns: &[usize]| ns.iter().map(|&n| (n as u64).pow(3)).sum::<u64>();
    let mut t = total(ns);
    while t > budget && ns.iter().any(|&n| n > 16) {
        let f = (budget as f64 / t as f64).cbrt().min(0.97);
        for n in ns.iter_mut() {
            *n = ((*n as f64 * f).floor() as usize).max(16).min(*n);
        }
        t = total(ns);
    }
}

/// The stage: sets every part's grid.
pub fn run(state: &mut State, opts: &ImportOptions) -> Result<()> {
    if let Some(cap) = opts.max_resolution {
        if cap < 2 {
            return Err(Error::parameter(
                "max_resolution",
                format!("{cap}: at least 2 points per axis"),
            ));
        }
    }
    if !(opts.feature_voxels.is_finite() && opts.feature_voxels > 0.0) {
        return Err(Error::parameter("feature_voxels", "must be positive and finite"));
    }
    if opts.regrid_uncovered.is_some_and(|s| !(0.0..=1.0).contains(&s)) {
        return Err(Error::parameter("regrid_uncovered", "must be a share in [0, 1]"));
    }
    if !(opts.shell_below_voxels.is_finite() && opts.shell_below_voxels >= 0.0) {
        return Err(Error::parameter(
            "shell_below_voxels",
            "must be finite and not negative",
        ));
    }
    // Each part's flatness and resolution, once (each flatness test is a
    // pass over the part's triangles).
    let measured = split_thin_parts(state, opts)?;
    let flat: Vec<bool> = measured.iter().map(|m| m.flat).collect();
    let mut ns: Vec<usize> = measured.iter().map(|m| m.n).collect();
    if opts.max_resolution.is_some() {
        fit_budget(&mut ns, opts.max_total_voxels);
    }
    let total = state.parts.len();
    let done = AtomicUsize::new(0);
    let progress = state.progress;
    let grids: Vec<_> = state
        .parts
        .par_iter()
        .zip(&ns)
        .zip(&flat)
        .map(|((part, &n), &flat)| {
            let out = if is_thin(part, flat, n, opts) {
                shell_grid(part, n, opts)?
            } else {
                let grid = compute_tsdf(&part.mesh, &opts.tsdf.with_resolution(n))?;
                if needs_shell(&grid, opts) && !flat {
                    shell_grid(part, n, opts)?
                } else {
                    (grid, None)
                }
            };
            // Only a solid grid below the cap can be refined.
            let refine = out.1.is_none()
                && !flat
                && opts.regrid_uncovered.is_some()
                && opts.max_resolution.is_some_and(|cap| n < cap);
            let uncovered = if refine { uncovered_share(part, &out.0) } else { 0.0 };
            progress(Stage::Tsdf, done.fetch_add(1, Ordering::Relaxed) + 1, total);
            Ok((out, uncovered))
        })
        .collect::<Result<_>>()?;
    let (mut grids, uncovered): (Vec<(Tsdf, Option<f64>)>, Vec<f64>) = grids.into_iter().unzip();
    refine_uncovered(state, opts, &ns, &uncovered, &mut grids)?;
    for (part, (grid, shell)) in state.parts.iter_mut().zip(grids) {
        part.grid = Some(grid);
        part.shell = shell;
    }
    Ok(())
}

/// Regrids at the cap every part whose solid grid leaves more than
/// [`ImportOptions::regrid_uncovered`] of its surface uncovered ([`uncovered_share`]), in part
/// order while the grids stay within [`ImportOptions::max_total_voxels`]
/// (module docs).
fn refine_uncovered(
    state: &State,
    opts: &ImportOptions,
    ns: &[usize],
    uncovered: &[f64],
    grids: &mut [(Tsdf, Option<f64>)],
) -> Result<()> {
    let (Some(cap), Some(limit)) = (opts.max_resolution, opts.regrid_uncovered) else {
        return Ok(());
    };
    let cube = |n: usize| (n as u64).pow(3);
    let mut room = opts.max_total_voxels.saturating_sub(ns.iter().map(|&n| cube(n)).sum());
    let mut chosen = Vec::new();
    for (i, (&n, &share)) in ns.iter().zip(uncovered).enumerate() {
        if share > limit && cube(cap) - cube(n) <= room {
            room -= cube(cap) - cube(n);
            chosen.push(i);
        }
    }
    let finer: Vec<Tsdf> = chosen
        .par_iter()
        .map(|&i| compute_tsdf(&state.parts[i].mesh, &opts.tsdf.with_resolution(cap)))
        .collect::<Result<_>>()?;
    for (i, g) in chosen.into_iter().zip(finer) {
        grids[i] = (g, None);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_keeps_compact_parts_and_refines_thin_ones() {
        let o = ImportOptions::DEFAULT;
        // A cube of edge 1: thickness 1/3, far above 3 voxels at N = 100.
        assert_eq!(resolution_for(1.0, 1.0 / 3.0, &o), 100);
        // A plate 4 % thick: 1 + 3·2/(1.6·0.04) = 94.75, below N₀.
        assert_eq!(resolution_for(1.0, 0.04, &o), 100);
        // 3 % thick: 1 + 3·2/(1.6·0.03) = 126.
        assert_eq!(resolution_for(1.0, 0.03, &o), 126);
        // Thinner than the cap allows, or no thickness at all: the cap.
        assert_eq!(resolution_for(1.0, 0.001, &o), 160);
        assert_eq!(resolution_for(1.0, 0.0, &o), 160);
        let mut fixed = o.clone();
        fixed.max_resolution = None;
        assert_eq!(resolution_for(1.0, 0.0, &fixed), 100);
    }

    #[test]
    fn the_budget_scales_every_grid() {
        let mut ns = vec![256, 256, 100];
        fit_budget(&mut ns, 2 * 200u64.pow(3));
        assert!(ns.iter().map(|&n| (n as u64).pow(3)).sum::<u64>() <= 2 * 200u64.pow(3));
        assert!(ns[0] == ns[1] && ns[2] < 100 && ns[0] > 150, "{ns:?}");
    }
}
