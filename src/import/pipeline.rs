//! The whole import: read → TSDF → fit → match → back to the input's
//! coordinates → (optional) evaluation → [`Model`].

use super::matching::{match_primitives, refine_union, Candidate, MatchOptions};
use super::prune::{prune_by_evidence, prune_redundant};
use crate::error::{Error, Result};
use crate::fit::prune::remove_indices;
use crate::fit::{fit, FitOptions, FitReport};
use crate::model::{Model, PrimType, Primitive, TriMesh};
use crate::sdf::{compute_tsdf_with_progress, Normalization, Tsdf, TsdfOptions};
use std::time::Instant;

/// Options of [`import_mesh`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ImportOptions {
    /// Mesh → TSDF settings (resolution, truncation, normalization).
    pub tsdf: TsdfOptions,
    /// Superquadric fit settings.
    pub fit: FitOptions,
    /// Nine-type matching settings.
    pub matching: MatchOptions,
    /// Keep the raw superquadrics (type 0) instead of matching. Default: false.
    pub raw: bool,
    /// Keep at most this many primitives, the largest by volume. Default: no limit.
    pub max_primitives: Option<usize>,
    /// After matching, drop primitives of which less than this share of
    /// their own volume is covered by no other ([`prune_redundant`]); 0 turns
    /// it off. Default: 0.02. On the 13 DESIGN §8 meshes 0.05 dropped real
    /// parts once the evidence prune follows (mean matched CD-L2 0.045 against
    /// 0.039 at 0.02, IoU 0.942 against 0.950; spot 0.038 against 0.022), and 0
    /// kept copies that the evidence prune does not remove (median `.prim`
    /// 1118 bytes against 946; openscad_example001 176 primitives against 116). Two
    /// superquadrics of one part, or a box and the slivers the marching loop
    /// fitted along its edges, become one cuboid covering all of them once
    /// refitted: the copies go. (A rule on the voxel IoU of the union, as the
    /// fit's second prune, removed the plane's wings: a part thinner than a
    /// voxel covers no grid point. A rule on the share of the union's volume
    /// removed real parts: openscad_CSG CD-L2 0.35 → 9.6 ×10⁻³.)
    pub prune_after_match: f64,
    /// Then drop primitives whose removal does not raise the union's misfit
    /// to the TSDF by more than this share (the evidence prune of
    /// `import::prune`); `None` turns it off. Default: `Some(0.0)`, a removal
    /// may not worsen the fit at all. It removes the caps a rectangular dome
    /// came back with (tests/import.rs); on DESIGN §8's 13 meshes it removed
    /// one of bench's 13 primitives and nothing else.
    pub prune_by_evidence: Option<f64>,
    /// Between the two prunes, refit every matched primitive against the
    /// misfit of the whole union to the TSDF ([`refine_union`]). Default:
    /// true. Measured on the 13 meshes of DESIGN §8 (README), before the
    /// extrusion distance of the flat-ended types came in: mean CD-L2
    /// 0.190 → 0.172 ×10⁻³ and mean IoU 0.904 → 0.910, matched no worse than
    /// raw on both 8 → 9 of 13.
    pub refine_union: bool,
    /// Keep the fit's own prunes (`FitOptions::prune_unique_volume`,
    /// `FitOptions::prune_iou_tolerance`) when matching. Default: false: the
    /// fit runs unpruned and the matching stage prunes (the two prunes above),
    /// on the matched primitives, with the TSDF's evidence. With `raw` the
    /// fit's prunes always run, since nothing prunes after them. Measured on
    /// DESIGN §8's 13 meshes (README): the matched import's mean CD-L2 went
    /// from 0.168 to 0.042 ×10⁻³ and mean IoU from 0.919 to 0.940; the fit's
    /// prunes had dropped real parts that matching would have kept
    /// (table_medium, 4 primitives: CD-L2 0.748 → 0.026), at a median import
    /// time of 4.3 s against 3.9 s.
    pub prune_in_fit: bool,
}

impl ImportOptions {
    /// The fit settings the import runs: [`ImportOptions::fit`] without its
    /// prunes when matching follows and [`ImportOptions::prune_in_fit`] is
    /// false (the matching stage prunes later, on the matched primitives and
    /// with the TSDF's evidence).
    pub fn effective_fit(&self) -> FitOptions {
        let mut fit = self.fit;
        if !self.raw && !self.prune_in_fit {
            fit.prune_unique_volume = 0.0;
            fit.prune_iou_tolerance = None;
            fit.prune_evidence = None;
        }
        fit
    }

    /// Checks the import's own settings (the TSDF and fit options are checked
    /// by their stages): a [`crate::ErrorKind::Parameter`] error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        if self.max_primitives == Some(0) {
            return Err(Error::parameter("max_primitives", "must be at least 1"));
        }
        if !(self.prune_after_match.is_finite() && (0.0..1.0).contains(&self.prune_after_match)) {
            return Err(Error::parameter(
                "prune_after_match",
                format!("must be in [0, 1), got {}", self.prune_after_match),
            ));
        }
        if let Some(t) = self.prune_by_evidence {
            if !(t.is_finite() && t >= 0.0) {
                return Err(Error::parameter("prune_by_evidence", format!("must be ≥ 0, got {t}")));
            }
        }
        Ok(())
    }

    /// The defaults.
    pub const DEFAULT: ImportOptions = ImportOptions {
        tsdf: TsdfOptions::DEFAULT,
        fit: FitOptions::DEFAULT,
        matching: MatchOptions::DEFAULT,
        raw: false,
        max_primitives: None,
        prune_after_match: 0.02,
        prune_by_evidence: Some(0.0),
        refine_union: true,
        prune_in_fit: false,
    };
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions::DEFAULT
    }
}

/// A stage of the import, reported to the progress callback.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Mesh → TSDF; the callback gets (done, total) slabs.
    Tsdf,
    /// Superquadric fitting.
    Fit,
    /// Nine-type matching.
    Match,
}

/// Wall time of each stage, seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct StageSeconds {
    /// Mesh → TSDF.
    pub tsdf: f64,
    /// Superquadric fit.
    pub fit: f64,
    /// Matching (0 with `raw`).
    pub matching: f64,
}

/// What one primitive's matching did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MatchRecord {
    /// Index in the output.
    pub index: usize,
    /// The chosen type.
    pub chosen: String,
    /// Cost of the raw superquadric on the same residuals.
    pub source_cost: f64,
    /// Every candidate refitted.
    pub candidates: Vec<Candidate>,
}

/// The outcome of [`import_mesh`].
#[derive(Debug, Clone)]
pub struct Import {
    /// The primitives in the input mesh's coordinates, with `fit.*` and
    /// `import.*` settings in the metadata.
    pub model: Model,
    /// The TSDF the fit ran on.
    pub grid: Tsdf,
    /// The fit's report.
    pub fit: FitReport,
    /// Per-primitive matching records (empty with `raw`).
    pub matching: Vec<MatchRecord>,
    /// Seconds per stage.
    pub seconds: StageSeconds,
}

/// Maps a primitive between frames with a uniform scale + translation:
/// `forward` takes input coordinates to the grid's normalized frame.
fn map_primitive(p: &Primitive, norm: &Normalization, forward: bool) -> Result<Primitive> {
    let t = p.translation().map(|v| v as f64);
    let (t2, s) = if forward {
        (norm.forward(t), norm.scale)
    } else {
        (norm.inverse(t), 1.0 / norm.scale)
    };
    Primitive::new(
        p.kind(),
        p.size().map(|v| (v as f64 * s) as f32),
        p.eps(),
        t2.map(|v| v as f32),
        p.rotation(),
    )
}

/// Imports a mesh: TSDF, superquadric fit, nine-type matching, mapped back
/// to the mesh's coordinates. `progress(stage, done, total)` is called as
/// stages advance (from several threads during the TSDF).
///
/// The result depends only on the mesh and the options (not on the thread
/// count or the time), so importing the same file twice gives the same bytes.
pub fn import_mesh(
    mesh: &TriMesh,
    opts: &ImportOptions,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<Import> {
    opts.validate()?;
    let t0 = Instant::now();
    let grid = compute_tsdf_with_progress(mesh, &opts.tsdf, &|d, t| progress(Stage::Tsdf, d, t))?;
    let t1 = Instant::now();
    progress(Stage::Fit, 0, 1);
    let fitted = fit(&grid, &opts.effective_fit())?;
    progress(Stage::Fit, 1, 1);
    let t2 = Instant::now();
    let norm = grid.normalization();
    let mut primitives = fitted.primitives.clone();
    let mut records = Vec::new();
    if !opts.raw && !primitives.is_empty() {
        progress(Stage::Match, 0, primitives.len());
        let in_grid: Vec<Primitive> = primitives
            .iter()
            .map(|p| map_primitive(p, &norm, true))
            .collect::<Result<_>>()?;
        let mut matched = match_primitives(&in_grid, &grid, &opts.matching)?;
        if opts.prune_after_match > 0.0 {
            let chosen: Vec<Primitive> = matched.iter().map(|m| m.primitive).collect();
            let keep = prune_redundant(&chosen, opts.prune_after_match);
            let removed: Vec<usize> = (0..chosen.len()).filter(|i| !keep.contains(i)).collect();
            remove_indices(&mut matched, &removed);
        }
        if opts.refine_union {
            let chosen: Vec<Primitive> = matched.iter().map(|m| m.primitive).collect();
            let refined = refine_union(&chosen, &grid, &opts.matching)?;
            for (m, p) in matched.iter_mut().zip(refined) {
                m.primitive = p;
            }
        }
        if let Some(tolerance) = opts.prune_by_evidence {
            let chosen: Vec<Primitive> = matched.iter().map(|m| m.primitive).collect();
            let removed = prune_by_evidence(&chosen, &grid, opts.matching.first_order, tolerance);
            remove_indices(&mut matched, &removed);
        }
        primitives = matched
            .iter()
            .map(|m| map_primitive(&m.primitive, &norm, false))
            .collect::<Result<_>>()?;
        records = matched
            .into_iter()
            .enumerate()
            .map(|(index, m)| MatchRecord {
                index,
                chosen: m.primitive.kind().name().to_string(),
                source_cost: m.source_cost,
                candidates: m.candidates,
            })
            .collect();
        progress(Stage::Match, primitives.len(), primitives.len());
    }
    let t3 = Instant::now();
    if let Some(k) = opts.max_primitives {
        if primitives.len() > k {
            // Keep the k largest by closed-form volume, in their original order.
            let mut order: Vec<usize> = (0..primitives.len()).collect();
            order.sort_by(|&a, &b| {
                primitives[b]
                    .volume()
                    .partial_cmp(&primitives[a].volume())
                    .unwrap_or(std::cmp::Ordering::Equal)
                    .then(a.cmp(&b))
            });
            let mut keep: Vec<usize> = order[..k].to_vec();
            keep.sort_unstable();
            primitives = keep.iter().map(|&i| primitives[i]).collect();
            records = keep
                .iter()
                .filter_map(|&i| records.get(i).cloned())
                .enumerate()
                .map(|(j, mut r)| {
                    r.index = j;
                    r
                })
                .collect();
        }
    }
    let mut model = Model::new(primitives);
    for (k, v) in settings_metadata(opts) {
        model.set_metadata(k, v)?;
    }
    Ok(Import {
        model,
        grid,
        fit: fitted.report,
        matching: records,
        seconds: StageSeconds {
            tsdf: (t1 - t0).as_secs_f64(),
            fit: (t2 - t1).as_secs_f64(),
            matching: (t3 - t2).as_secs_f64(),
        },
    })
}

/// The fit and import settings as `fit.*` / `import.*` metadata (spec §7.2).
///
/// A preset (`fit.mode` with `fit.preset` = this crate's version) names every
/// fit setting at once; only settings that differ from the mode's preset are
/// written out besides. That keeps a typical `.prim` under 1 KB (DESIGN §8)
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

/// Measures `primitives` against the `reference` mesh with the `prim eval`
/// conventions (DESIGN §7) and returns the figures as the well-known
/// `fidelity.*` metadata entries of spec §7.2 (CD-L2 ×10³, CD-L1, F1 at the
/// first τ, NC, IoU), in that order.
pub fn fidelity(
    primitives: &[Primitive],
    reference: &TriMesh,
    opts: &crate::metrics::EvalOptions,
) -> Result<(crate::metrics::EvalReport, Vec<(String, String)>)> {
    use crate::metrics::{evaluate, tess_options_for, EvalShape};
    let candidate = EvalShape::from_primitives(primitives, &tess_options_for(primitives))?;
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
