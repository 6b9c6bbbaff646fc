//! The import's settings as metadata, its summary line, and its fidelity.

use super::options::ImportOptions;
use super::state::State;
use crate::error::Result;
use crate::fit::FitOptions;
use crate::model::{PrimType, TriMesh};
use crate::sdf::TsdfOptions;

/// The fit and import settings as `fit.*` / `import.*` metadata (spec §7.2).
///
/// A preset (`fit.mode` with `fit.preset` = this crate's version) names every
/// fit setting at once; only settings that differ from the mode's preset are
/// written out besides. That keeps a typical `.prim` under 1 KB (docs/design.md §8)
/// while still recording exactly how it was made.
pub fn settings_metadata(opts: &ImportOptions) -> Vec<(String, String)> {
    let preset = FitOptions::for_mode(opts.fit.mode).metadata();
    let mut out: Vec<(String, String)> = Vec::new();
    for (k, v) in opts.effective_fit().metadata() {
        let is_mode = k == "fit.mode";
        if is_mode || !preset.iter().any(|(pk, pv)| *pk == k && *pv == v) {
            out.push((k, v));
        }
    }
    out.push(("fit.preset".to_string(), format!("prim {}", env!("CARGO_PKG_VERSION"))));
    let tsdf = &opts.tsdf;
    let d = TsdfOptions::DEFAULT;
    out.push(("import.resolution".to_string(), tsdf.resolution.to_string()));
    if opts.max_resolution != ImportOptions::DEFAULT.max_resolution {
        out.push((
            "import.max_resolution".to_string(),
            opts.max_resolution.map_or("off".to_string(), |n| n.to_string()),
        ));
    }
    if !opts.split_parts {
        out.push(("import.parts".to_string(), "off".to_string()));
    }
    if !opts.hints {
        out.push(("import.hints".to_string(), "off".to_string()));
    }
    if !opts.copies {
        out.push(("import.copies".to_string(), "off".to_string()));
    }
    if opts.matching.presample_small_boxes != ImportOptions::DEFAULT.matching.presample_small_boxes {
        out.push((
            "import.presample_small_boxes".to_string(),
            opts.matching.presample_small_boxes.to_string(),
        ));
    }
    if opts.shell_below_voxels != ImportOptions::DEFAULT.shell_below_voxels {
        out.push((
            "import.shell_below_voxels".to_string(),
            opts.shell_below_voxels.to_string(),
        ));
    }
    if opts.regrid_uncovered != ImportOptions::DEFAULT.regrid_uncovered {
        out.push((
            "import.regrid_uncovered".to_string(),
            opts.regrid_uncovered.map_or("off".to_string(), |s| s.to_string()),
        ));
    }
    if tsdf.truncation_voxels != d.truncation_voxels {
        out.push((
            "import.truncation_voxels".to_string(),
            tsdf.truncation_voxels.to_string(),
        ));
    }
    if tsdf.longest_edge != d.longest_edge {
        out.push(("import.longest_edge".to_string(), tsdf.longest_edge.to_string()));
    }
    out.push((
        "import.matching".to_string(),
        if opts.raw { "raw" } else { "nine-type" }.to_string(),
    ));
    if let Some(k) = opts.max_primitives {
        out.push(("import.max_primitives".to_string(), k.to_string()));
    }
    if !opts.refine_union {
        out.push(("import.refine_union".to_string(), "off".to_string()));
    }
    if opts.prune_by_evidence != ImportOptions::DEFAULT.prune_by_evidence {
        out.push((
            "import.prune_by_evidence".to_string(),
            opts.prune_by_evidence.map_or("off".to_string(), |t| t.to_string()),
        ));
    }
    if opts.prune_after_match != ImportOptions::DEFAULT.prune_after_match {
        out.push((
            "import.prune_after_match".to_string(),
            opts.prune_after_match.to_string(),
        ));
    }
    // Issue 16 §2: a merge records its tolerance.
    if let Some(t) = opts.merge_tolerance {
        out.push(("import.merge_tolerance".to_string(), t.to_string()));
    }
    if opts.strays != ImportOptions::DEFAULT.strays {
        out.push((
            "import.strays".to_string(),
            opts.strays.map_or("off".to_string(), |b| {
                format!("outside_share {} depth {}", b.outside_share, b.depth)
            }),
        ));
    }
    if opts.subtract != ImportOptions::DEFAULT.subtract {
        out.push((
            "import.subtract".to_string(),
            opts.subtract.map_or("off".to_string(), |s| {
                format!(
                    "min_primitives {} max_solidity {} tolerance {} max_positives {}",
                    s.min_primitives, s.max_solidity, s.tolerance, s.max_positives
                )
            }),
        ));
    }
    out
}

/// A short "2 cuboid, 1 superellipsoid" summary of counts per type.
pub fn describe_counts(counts: &[usize; 10]) -> String {
    let parts: Vec<String> = PrimType::ALL
        .iter()
        .filter(|t| counts[t.code() as usize] > 0)
        .map(|t| format!("{} {}", counts[t.code() as usize], t.name()))
        .collect();
    if parts.is_empty() {
        "no primitive".to_string()
    } else {
        parts.join(", ")
    }
}

/// Measures `model`'s solid (its positives minus its negatives, spec §7.5)
/// against the `reference` mesh with the `prim eval`
/// conventions (docs/design.md §7) and returns the figures as the well-known
/// `fidelity.*` metadata entries of spec §7.2 (CD-L2 ×10³, CD-L1, F1 at the
/// first τ, NC, IoU), in that order.
pub fn fidelity(
    model: &crate::model::Model,
    reference: &TriMesh,
    opts: &crate::metrics::EvalOptions,
) -> Result<(crate::metrics::EvalReport, Vec<(String, String)>)> {
    use crate::metrics::{evaluate, tess_options_for, EvalShape};
    let candidate = EvalShape::from_solid(model.solid(), &tess_options_for(model.primitives()))?;
    let reference = EvalShape::from_mesh(reference)?;
    let report = evaluate(&candidate, &reference, opts)?;
    // Five significant digits in JSON number syntax (spec §8.18): the
    // figures carry sampling noise well above that.
    let num = |v: f64| format!("{v:.4e}");
    let mut entries = vec![
        ("fidelity.cd_l2".to_string(), num(report.cd_l2_x1e3)),
        ("fidelity.cd_l1".to_string(), num(report.cd_l1)),
    ];
    if let Some(f1) = report.f1.first() {
        entries.push(("fidelity.f1".to_string(), num(f1.f1)));
        entries.push(("fidelity.f1_tau".to_string(), format!("{}", f1.tau)));
    }
    entries.push(("fidelity.nc".to_string(), num(report.normal_consistency)));
    if let Some(iou) = report.iou {
        entries.push(("fidelity.iou".to_string(), num(iou)));
    }
    entries.retain(|(_, v)| v.parse::<f64>().is_ok_and(f64::is_finite));
    Ok((report, entries))
}

/// What the parts stage and the grids made, as `import.*` metadata (spec
/// §7.2): `import.grids`, the grid points per axis of each part's grid in
/// part order (comma-separated); `import.shells`, when a part was fitted to
/// a shell, each part's shell thickness in input units (`-` for a solid
/// part); `import.bounding_box`, the parts that got their bounding-box
/// primitive; `import.copy_of`, `i=j` for each part i that took the fit of
/// part j, of which it is a translated copy.
pub fn parts_metadata(state: &State) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let join = |v: Vec<String>| v.join(",");
    out.push((
        "import.grids".to_string(),
        join(
            state
                .parts
                .iter()
                .map(|p| p.grid.as_ref().map_or(0, |g| g.n()).to_string())
                .collect(),
        ),
    ));
    if state.parts.iter().any(|p| p.shell.is_some()) {
        out.push((
            "import.shells".to_string(),
            join(
                state
                    .parts
                    .iter()
                    .map(|p| p.shell.map_or("-".to_string(), |h| format!("{:.4e}", 2.0 * h)))
                    .collect(),
            ),
        ));
    }
    let boxed: Vec<String> = (0..state.parts.len())
        .filter(|&i| state.parts[i].fallback)
        .map(|i| i.to_string())
        .collect();
    if !boxed.is_empty() {
        out.push(("import.bounding_box".to_string(), join(boxed)));
    }
    let copies: Vec<String> = (state.parts.iter().enumerate())
        .filter_map(|(i, p)| p.copy.map(|c| format!("{i}={}", c.source)))
        .collect();
    if !copies.is_empty() {
        out.push(("import.copy_of".to_string(), join(copies)));
    }
    out
}
