//! The import's options and outcome.

use super::matching::{Candidate, MatchOptions};
use super::merge::MergeReport;
use super::prune::{StrayBound, StrayRecord};
use super::subtract::{SubtractOptions, SubtractRecord};
use crate::fit::{FitOptions, FitReport};
use crate::model::Model;
use crate::sdf::{Tsdf, TsdfOptions};

/// Options of [`import_mesh`](super::import_mesh).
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
    /// their own volume is covered by no other ([`prune_redundant`](super::prune_redundant)); 0 turns
    /// it off. Default: 0.02. On the 13 meshes of docs/design.md §8 0.05 dropped real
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
    /// came back with (tests/import.rs); on the 13 meshes of docs/design.md §8 it removed
    /// one of bench's 13 primitives and nothing else.
    pub prune_by_evidence: Option<f64>,
    /// Between the two prunes, refit every matched primitive against the
    /// misfit of the whole union to the TSDF ([`refine_union`](super::refine_union)). Default:
    /// true. Measured on the 13 meshes of docs/design.md §8 (docs/benchmarks.md), before the
    /// extrusion distance of the flat-ended types came in: mean CD-L2
    /// 0.190 → 0.172 ×10⁻³ and mean IoU 0.904 → 0.910, matched no worse than
    /// raw on both 8 → 9 of 13.
    pub refine_union: bool,
    /// Keep the fit's own prunes (`FitOptions::prune_unique_volume`,
    /// `FitOptions::prune_iou_tolerance`) when matching. Default: false: the
    /// fit runs unpruned and the matching stage prunes (the two prunes above),
    /// on the matched primitives, with the TSDF's evidence. With `raw` the
    /// fit's prunes always run, since nothing prunes after them. Measured on
    /// the 13 meshes of docs/design.md §8 (docs/benchmarks.md): the matched import's mean CD-L2 went
    /// from 0.168 to 0.042 ×10⁻³ and mean IoU from 0.919 to 0.940; the fit's
    /// prunes had dropped real parts that matching would have kept
    /// (table_medium, 4 primitives: CD-L2 0.748 → 0.026), at a median import
    /// time of 4.3 s against 3.9 s.
    pub prune_in_fit: bool,
    /// Split the mesh into parts before the TSDF (`import/parts.rs`): each
    /// part gets its own grid and fit, in parallel. Default: true. Off, the
    /// whole mesh is one part (the import before parts existed).
    pub split_parts: bool,
    /// At most this many parts; beyond it the smallest part joins its
    /// nearest neighbour, one at a time. Default: 64.
    pub max_parts: usize,
    /// Take the file's groups (OBJ objects and groups, glTF nodes' mesh
    /// primitives: [`MeshGroup`](crate::io::MeshGroup)) as hints for the
    /// split into parts, when they are passed
    /// ([`import_mesh_with_groups`](super::import_mesh_with_groups)): a
    /// triangle soup is split by its groups, and the part cap prefers to
    /// join parts of one group (`import/parts.rs`). A hint never splits a
    /// component, nor parts that touch. Default: true; off, the groups
    /// are ignored (`prim import --no-hints`).
    pub hints: bool,
    /// Fit a part that is a translated copy of an earlier part (the same
    /// triangles moved, to 10⁻⁶ of its size: `import/copies.rs`) by moving
    /// that part's fit instead of fitting it again; the stages after the
    /// fit still run on it. Default: true; off, every part is fitted
    /// (`prim import --no-copies`).
    pub copies: bool,
    /// Two components closer than this share of the model's bounding-box
    /// diagonal (or one inside the other) are one part. Default: 0.002.
    pub touch_tolerance: f64,
    /// An open component (one with boundary edges) whose every boundary
    /// vertex lies closer than this share of the model's bounding-box
    /// diagonal to another component closes that component's opening: the
    /// two are one part, and their thickness is measured together
    /// (`import/parts.rs`: a lid on a pot). Default: 0.02 (about 1.5
    /// voxels of the whole model's 100³ grid).
    pub close_tolerance: f64,
    /// Resolution that adapts to thickness (`import/grid.rs`): each part's N
    /// is raised from `tsdf.resolution` until its thinnest piece spans
    /// [`ImportOptions::feature_voxels`] voxels, up to this cap. `None`
    /// keeps `tsdf.resolution` for every part (`prim import --resolution N`).
    /// Default: `Some(160)`: the 256 cost the homecart frame (one
    /// part, fitted as a shell) 32 s of CPU on the 2-core machine
    /// (docs/bench-import.md).
    pub max_resolution: Option<usize>,
    /// Voxels the thinnest feature of a part should span. Default: 3.
    pub feature_voxels: f64,
    /// At most this many voxels over all part grids together (they are all
    /// held until the union refit and prune, and the fit's time grows with
    /// them); larger grids are scaled down evenly to fit. Default: 2²⁴ (one
    /// 256³ grid, 64 MiB of f32 values).
    pub max_total_voxels: u64,
    /// Half-thickness, in voxels of the part's grid, of the shell a part
    /// with no interior is fitted to (`import/fit.rs`); `None` turns the
    /// shell off (such a part then gets only its bounding-box primitive).
    /// Default: `Some(1.5)`: a three-voxel wall, the least the fit's regions
    /// are found in.
    pub shell_voxels: Option<f64>,
    /// A part (not flat) whose thickness spans fewer voxels of its grid
    /// than this is fitted to its shell ([`ImportOptions::shell_voxels`])
    /// even when its grid has some inside voxels: a wall of one or two
    /// voxels has an interior only in patches, and the fit fragments it
    /// into slivers (`import/grid.rs`). Default: 2.
    pub shell_below_voxels: f64,
    /// A part whose solid grid, below the cap, leaves more than this share
    /// of its surface with no inside voxel half a voxel deep nearby (a thin
    /// wing on a fat body: its thickness by 2·volume / area is a mean) is
    /// gridded again at [`ImportOptions::max_resolution`] (`import/grid.rs`).
    /// Default: `Some(0.03)`; `None` never regrids.
    pub regrid_uncovered: Option<f64>,
    /// A part whose principal-axes box is thinner than this share of its
    /// middle extent is *flat* (a quad, a sheet, a disc): it gets its
    /// bounding-box primitive at once (`fit.rs`), at least
    /// [`ImportOptions::min_thickness`] thick. Default: 0.02.
    pub flat_ratio: f64,
    /// Least full thickness of a flat part's primitive, as a share of the
    /// model's bounding-box diagonal. Default: 0.005.
    pub min_thickness: f64,
    /// After the union refit, merge pairs of touching or overlapping
    /// primitives into one refitted primitive of any type while the union's
    /// misfit to the TSDF rises by at most this share of it (`import::merge`,
    /// per part); `None` turns it off. Default: `None`, off: the stage is new
    /// and not yet measured on the corpus (docs/bench-parsimony.md);
    /// `Some(0.02)` is the value its tests use.
    pub merge_tolerance: Option<f64>,
    /// Then refit, shrink or drop the primitives that cover empty space
    /// beyond this bound (`import::prune`, issue 16 §3, per part); `None`
    /// turns it off. Default: more than 10 % of a primitive's volume outside
    /// the shape, and no bound on how deep its surface reaches (depth
    /// `f64::INFINITY`). Measured on the corpus (docs/bench-parsimony.md,
    /// 16 Dec 2026): the one-voxel depth bound shrank whole bodies about
    /// their centres for a local bump at the TSDF's truncation (ketchup:
    /// 1.7 % of its volume outside, depth 1.2 voxels; precision@0.01 0.215
    /// against 0.895 without the depth bound; teapot 0.772 against 0.929),
    /// while the share alone changes those models not at all and still
    /// refits the bloated ones.
    pub strays: Option<StrayBound>,
    /// Try each concave part as a difference of primitives (`subtract.rs`,
    /// spec §7.5, `prim import --subtract`); `None` keeps every part a
    /// union. Default: `None`, off until measured on the corpus: the stage
    /// costs seconds per concave part, and the tea set ran for over 4 min
    /// of CPU with it against 62 s without (docs/bench-subtraction.md).
    pub subtract: Option<SubtractOptions>,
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
        split_parts: true,
        max_parts: 64,
        hints: true,
        copies: true,
        touch_tolerance: 0.002,
        close_tolerance: 0.02,
        max_resolution: Some(160),
        feature_voxels: 3.0,
        max_total_voxels: 1 << 24,
        shell_voxels: Some(1.5),
        shell_below_voxels: 2.0,
        regrid_uncovered: Some(0.03),
        flat_ratio: 0.02,
        min_thickness: 0.005,
        merge_tolerance: None,
        strays: Some(StrayBound {
            outside_share: 0.1,
            depth: f64::INFINITY,
        }),
        subtract: None,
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
    /// Mesh → TSDF (with the split into parts).
    pub tsdf: f64,
    /// Superquadric fit.
    pub fit: f64,
    /// Matching and every stage after it (0 with `raw`).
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

/// The outcome of [`import_mesh`](super::import_mesh).
#[derive(Debug, Clone)]
pub struct Import {
    /// The primitives in the input mesh's coordinates, with `fit.*` and
    /// `import.*` settings in the metadata.
    pub model: Model,
    /// The TSDF the fit ran on: the grid of the largest part (by
    /// bounding-box diagonal); every part's grid is in [`Import::parts`].
    pub grid: Tsdf,
    /// The fit's report, of the same part as [`Import::grid`].
    pub fit: FitReport,
    /// What each part was and which grid it used, in part order.
    pub parts: Vec<PartReport>,
    /// For each primitive of [`Import::model`], the index of its part in [`Import::parts`].
    pub part_of: Vec<usize>,
    /// Wall time of every stage that ran, in order, seconds.
    pub stages: Vec<(&'static str, f64)>,
    /// Per-primitive matching records (empty with `raw`).
    pub matching: Vec<MatchRecord>,
    /// Seconds per stage.
    pub seconds: StageSeconds,
    /// What the merge stage did (zeros when it is off or nothing matched).
    pub merge: MergeReport,
    /// The primitives the stray rule refitted, shrank or dropped (indices
    /// into the primitives as the stage found them).
    pub strays: Vec<StrayRecord>,
    /// What the subtraction stage tried, per part it looked at.
    pub subtract: Vec<SubtractRecord>,
}

/// One part of an import (`import/parts.rs`) and the grid it was fitted on.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PartReport {
    /// Triangles in the part.
    pub triangles: usize,
    /// Connected components (after welding) joined into the part.
    pub components: usize,
    /// Bounding box (min, max), input units.
    pub bounds: ([f64; 3], [f64; 3]),
    /// The thinnest piece's thickness estimate (2·volume / area), input units.
    pub thickness: f64,
    /// Grid points per axis of the part's grid.
    pub grid: usize,
    /// Full thickness of the shell the part was fitted to when it had no
    /// interior (input units); `None` for a solid part.
    pub shell: Option<f64>,
    /// True when the fit found nothing and the part got its bounding-box primitive.
    pub bounding_box: bool,
    /// The earlier part this one is a translated copy of, whose fit it took
    /// ([`ImportOptions::copies`]).
    pub copy_of: Option<usize>,
    /// Primitives of this part in the output.
    pub primitives: usize,
}
