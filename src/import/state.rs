//! The one state every import stage reads and writes ([`State`]).
//!
//! A stage is `fn run(state: &mut State, opts: &ImportOptions) -> Result<()>`
//! (the list is in `pipeline.rs`). It reads what earlier stages left, writes
//! its own fields, and the pipeline adds its wall time to
//! [`State::timings`].
//!
//! Primitives are held in the input's coordinates, each with the part it
//! came from, sorted by part. A stage that needs a grid runs once per part,
//! against that part's grid: [`State::part_ranges`] gives each part's
//! primitives, [`State::to_grid`] and [`State::from_grid`] map them into
//! and out of the part's normalized frame. Parts do not overlap (touching
//! and interpenetrating components are one part, `parts.rs`), so a union
//! refit or prune per part sees every primitive that competes for its
//! grid's voxels; the volume prune, which needs no grid, runs on all
//! primitives at once. The one exception: the thin and thick pieces the
//! grid stage splits a thin part into (`grid.rs`) touch along their seams,
//! and each is refitted against its own grid.

use std::ops::Range;

use super::matching::Candidate;
use super::options::PartReport;
use super::Stage;
use crate::error::Result;
use crate::fit::FitReport;
use crate::io::MeshGroup;
use crate::model::{rotation_matrix, Primitive, TriMesh};
use crate::sdf::{Normalization, Tsdf};

/// A part of the input (`import/parts.rs`) and what the stages made of it.
#[derive(Debug, Clone)]
pub struct Part {
    /// Its triangles, input coordinates.
    pub mesh: TriMesh,
    /// Connected components joined into it.
    pub components: usize,
    /// Bounding box (min, max), input units.
    pub bounds: ([f64; 3], [f64; 3]),
    /// The thinnest piece's thickness estimate, input units (`grid.rs`; a
    /// piece is a component, or a lid with the pot it closes: `parts.rs`).
    pub thickness: f64,
    /// Its grid, set by the grid stage (replaced by a shell grid when the
    /// part has no interior, `fit.rs`).
    pub grid: Option<Tsdf>,
    /// Half-thickness of the shell its grid holds, input units; `None` for
    /// the solid's field.
    pub shell: Option<f64>,
    /// The fit's report on its grid.
    pub fit: Option<FitReport>,
    /// True when the fit found nothing, even on the shell, and the part got
    /// its bounding-box primitive (`fit.rs`).
    pub fallback: bool,
    /// The earlier part this one is a translated copy of (`copies.rs`), set
    /// by the fit stage; the copies' stage moves that part's primitives here.
    pub copy: Option<super::copies::CopyOf>,
}

impl Part {
    /// The part's grid, or an internal error when the grid stage has not run.
    pub fn grid(&self) -> Result<&Tsdf> {
        self.grid
            .as_ref()
            .ok_or_else(|| crate::error::Error::internal("a stage needs a part's grid before the grid stage ran"))
    }

    /// Diagonal of the bounding box, input units.
    pub fn diagonal(&self) -> f64 {
        let (lo, hi) = self.bounds;
        (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt()
    }
}

/// A primitive of the result, in the input's coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Placed {
    /// The primitive.
    pub primitive: Primitive,
    /// Index of its part in [`State::parts`].
    pub part: usize,
    /// Cost of the raw superquadric it was matched from (0 before matching).
    pub source_cost: f64,
    /// The matching's candidates (empty before matching).
    pub candidates: Vec<Candidate>,
    /// True for a subtracted primitive (spec §7.5), set only by the
    /// subtraction stage (`subtract.rs`).
    pub negative: bool,
}

/// The import's state, passed through every stage.
pub struct State<'a> {
    /// The input mesh.
    pub mesh: &'a TriMesh,
    /// The groups of the input's file, hints for the parts stage
    /// (`parts.rs`); empty when none were given.
    pub groups: &'a [MeshGroup],
    /// Progress callback of [`super::import_mesh`].
    pub progress: &'a (dyn Fn(Stage, usize, usize) + Sync),
    /// The parts, set by the parts stage.
    pub parts: Vec<Part>,
    /// The primitives, sorted by part.
    pub primitives: Vec<Placed>,
    /// Wall time of each stage run, in order, seconds.
    pub timings: Vec<(&'static str, f64)>,
    /// Metadata entries a stage adds (`import.*`), written after the settings.
    pub metadata: Vec<(String, String)>,
    /// What the merge stage did, summed over the parts.
    pub merge: super::merge::MergeReport,
    /// What the stray rule did, indices into the primitives it found.
    pub strays: Vec<super::prune::StrayRecord>,
    /// What the subtraction stage tried, per part it looked at.
    pub subtract: Vec<super::subtract::SubtractRecord>,
}

impl<'a> State<'a> {
    /// A fresh state over `mesh`.
    pub fn new(mesh: &'a TriMesh, progress: &'a (dyn Fn(Stage, usize, usize) + Sync)) -> State<'a> {
        State {
            mesh,
            groups: &[],
            progress,
            parts: Vec::new(),
            primitives: Vec::new(),
            timings: Vec::new(),
            metadata: Vec::new(),
            merge: Default::default(),
            strays: Vec::new(),
            subtract: Vec::new(),
        }
    }

    /// For each part, the range of its primitives in [`State::primitives`].
    pub fn part_ranges(&self) -> Vec<Range<usize>> {
        let mut out = vec![0..0; self.parts.len()];
        let mut i = 0;
        while i < self.primitives.len() {
            let p = self.primitives[i].part;
            let start = i;
            while i < self.primitives.len() && self.primitives[i].part == p {
                i += 1;
            }
            if let Some(r) = out.get_mut(p) {
                *r = start..i;
            }
        }
        out
    }

    /// Part `part`'s primitives in its grid's normalized frame.
    pub fn to_grid(&self, part: usize, range: Range<usize>) -> Result<Vec<Primitive>> {
        let norm = self.parts[part].grid()?.normalization();
        self.primitives[range]
            .iter()
            .map(|p| map_primitive(&p.primitive, &norm, true))
            .collect()
    }

    /// Maps `prim` from part `part`'s grid frame to the input's coordinates.
    pub fn from_grid(&self, part: usize, prim: &Primitive) -> Result<Primitive> {
        map_primitive(prim, &self.parts[part].grid()?.normalization(), false)
    }

    /// Runs `f` on every part with primitives and a grid (not the
    /// bounding-box fallbacks), the parts in parallel, on the part's
    /// primitives in its grid's frame; `f` returns the primitives to keep as
    /// (index in the part's list, new primitive in the grid frame). The
    /// state's primitives become those, mapped back, each keeping its
    /// matching record. Returns what `f` gave besides, per part.
    pub fn replace_per_part<T: Send>(
        &mut self,
        f: impl Fn(usize, &[Primitive], &Tsdf) -> Result<(Vec<(usize, Primitive)>, T)> + Sync,
    ) -> Result<Vec<T>> {
        use rayon::prelude::*;
        let ranges = self.part_ranges();
        let st = &*self;
        let results: Vec<Option<(Vec<Placed>, T)>> = ranges
            .par_iter()
            .enumerate()
            .map(|(part, r)| {
                if r.is_empty() || st.parts[part].fallback {
                    return Ok(None);
                }
                let in_grid = st.to_grid(part, r.clone())?;
                let (kept, extra) = f(part, &in_grid, st.parts[part].grid()?)?;
                let placed = kept
                    .into_iter()
                    .map(|(i, p)| {
                        Ok(Placed {
                            primitive: st.from_grid(part, &p)?,
                            ..st.primitives[r.start + i].clone()
                        })
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok(Some((placed, extra)))
            })
            .collect::<Result<_>>()?;
        let mut out = Vec::with_capacity(self.primitives.len());
        let mut extras = Vec::new();
        for (r, res) in ranges.iter().zip(results) {
            match res {
                Some((placed, extra)) => {
                    out.extend(placed);
                    extras.push(extra);
                }
                None => out.extend(self.primitives[r.clone()].iter().cloned()),
            }
        }
        self.primitives = out;
        Ok(extras)
    }

    /// Keeps the primitives for which `keep(index)` is true, in order.
    pub fn retain(&mut self, keep: impl Fn(usize) -> bool) {
        let mut i = 0;
        self.primitives.retain(|_| {
            let k = keep(i);
            i += 1;
            k
        });
    }

    /// Sorts the primitives by part, keeping each part's order (after a stage
    /// that appended out of order).
    pub fn sort_by_part(&mut self) {
        self.primitives.sort_by_key(|p| p.part);
    }

    /// What each part was, for [`super::Import::parts`].
    pub fn part_reports(&self) -> Vec<PartReport> {
        let ranges = self.part_ranges();
        self.parts
            .iter()
            .zip(ranges)
            .map(|(p, r)| PartReport {
                triangles: p.mesh.triangle_count(),
                components: p.components,
                bounds: p.bounds,
                thickness: p.thickness,
                grid: p.grid.as_ref().map_or(0, Tsdf::n),
                shell: p.shell.map(|h| 2.0 * h),
                bounding_box: p.fallback,
                copy_of: p.copy.map(|c| c.source),
                primitives: r.len(),
            })
            .collect()
    }
}

/// Maps a primitive between frames with a uniform scale + translation:
/// `forward` takes input coordinates to the grid's normalized frame.
pub fn map_primitive(p: &Primitive, norm: &Normalization, forward: bool) -> Result<Primitive> {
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

/// `q` with its face on local axis `axis`, side `side` (±1), moved out by
/// `d` (in when negative); `None` when the semi-axis would not stay
/// positive. The face moves of the subtraction stage and the stray rule.
pub(crate) fn move_face(q: &Primitive, axis: usize, side: f64, d: f64) -> Result<Option<Primitive>> {
    let mut size = q.size();
    let a = f64::from(size[axis]) + 0.5 * d;
    if a <= 0.0 {
        return Ok(None);
    }
    size[axis] = a as f32;
    let r = rotation_matrix(q.rotation());
    let t = q.translation();
    let t = [0, 1, 2].map(|k| (f64::from(t[k]) + side * 0.5 * d * r[k][axis]) as f32);
    Primitive::new(q.kind(), size, q.eps(), t, q.rotation()).map(Some)
}
