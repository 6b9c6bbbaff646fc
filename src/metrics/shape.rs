//! The evaluation input: surface parts with inside tests, and the reference frame.

use crate::error::{Error, Result};
use crate::model::{Primitive, TriMesh};
use std::borrow::Cow;

/// An inside test (occupancy oracle) in the part's own coordinates.
///
/// Implemented for every `Fn([f64; 3]) -> bool + Sync` closure and for
/// [`Primitive`] (the exact gauge test g < 1, spec §5).
pub trait Inside: Sync {
    /// True when `p` is inside.
    fn contains(&self, p: [f64; 3]) -> bool;
}

impl<F: Fn([f64; 3]) -> bool + Sync> Inside for F {
    fn contains(&self, p: [f64; 3]) -> bool {
        self(p)
    }
}

impl Inside for Primitive {
    fn contains(&self, p: [f64; 3]) -> bool {
        Primitive::contains(self, p)
    }
}

/// One part of an [`EvalShape`]: a triangle surface to sample and an inside test
/// for its solid. Both are in the same (model) coordinates. A *negative* part
/// (spec §7.5) is subtracted from the shape instead of added to it.
pub struct EvalPart<'a> {
    surface: Cow<'a, TriMesh>,
    inside: Box<dyn Inside + 'a>,
    negative: bool,
}

impl<'a> EvalPart<'a> {
    /// A part from its surface (owned or borrowed) and its inside test.
    pub fn new(surface: impl Into<Cow<'a, TriMesh>>, inside: impl Inside + 'a) -> EvalPart<'a> {
        EvalPart {
            surface: surface.into(),
            inside: Box::new(inside),
            negative: false,
        }
    }
    /// A negative part: its solid is carved out of the positive parts' union.
    /// Its surface is wound outward from its own solid, as a positive part's;
    /// the sampler flips its normals, which face into the shape's solid.
    pub fn negative(surface: impl Into<Cow<'a, TriMesh>>, inside: impl Inside + 'a) -> EvalPart<'a> {
        EvalPart {
            negative: true,
            ..EvalPart::new(surface, inside)
        }
    }
    /// Whether the part is subtracted.
    pub fn is_negative(&self) -> bool {
        self.negative
    }
    /// The part's surface.
    pub fn surface(&self) -> &TriMesh {
        &self.surface
    }
    /// The part's inside test at a model-coordinate point.
    pub fn contains(&self, p: [f64; 3]) -> bool {
        self.inside.contains(p)
    }
}

// `Cow` has no generic `From` impls, so give [`EvalPart::new`] both forms.
impl From<TriMesh> for Cow<'_, TriMesh> {
    fn from(mesh: TriMesh) -> Self {
        Cow::Owned(mesh)
    }
}

impl<'a> From<&'a TriMesh> for Cow<'a, TriMesh> {
    fn from(mesh: &'a TriMesh) -> Self {
        Cow::Borrowed(mesh)
    }
}

impl std::fmt::Debug for EvalPart<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EvalPart")
            .field("triangles", &self.surface.triangle_count())
            .finish_non_exhaustive()
    }
}

/// A shape to evaluate: one or more parts whose solid is the union of the
/// positive parts' inside tests minus the union of the negative parts' (spec
/// §7.5), plus a one-line description of that inside test for the report's
/// conventions (for example `"exact gauge test g < 1, union of primitives"`).
///
/// A mesh is one part whose inside test is |winding number| ≥ 0.5; a `.prim` is
/// one part per primitive, each with its tessellation and [`Primitive::contains`].
#[derive(Debug)]
pub struct EvalShape<'a> {
    parts: Vec<EvalPart<'a>>,
    occupancy: String,
}

impl<'a> EvalShape<'a> {
    /// A shape from its parts. Fails with [`ErrorKind::Parameter`](crate::ErrorKind::Parameter)
    /// when there is no part or no triangle at all.
    pub fn new(parts: Vec<EvalPart<'a>>, occupancy: impl Into<String>) -> Result<EvalShape<'a>> {
        if parts.iter().all(|p| p.surface.is_empty()) {
            return Err(Error::parameter("shape", "has no triangle to sample"));
        }
        Ok(EvalShape {
            parts,
            occupancy: occupancy.into(),
        })
    }
    /// The parts.
    pub fn parts(&self) -> &[EvalPart<'a>] {
        &self.parts
    }
    /// The description of the inside test, as printed in the conventions.
    pub fn occupancy(&self) -> &str {
        &self.occupancy
    }
    /// True when `p` (model coordinates) is inside some positive part and
    /// inside no negative part.
    pub fn contains(&self, p: [f64; 3]) -> bool {
        let inside = |negative: bool| self.parts.iter().any(|q| q.negative == negative && q.contains(p));
        inside(false) && !inside(true)
    }
    /// True when `p`, a point on the surface of part `on`, is not on the
    /// boundary of the shape's solid: for a positive part, when another
    /// positive part or a negative part holds it; for a negative part, when no
    /// positive part holds it or another negative part does.
    pub(crate) fn hides(&self, p: [f64; 3], on: usize) -> bool {
        let others = |negative: bool| {
            self.parts
                .iter()
                .enumerate()
                .any(|(j, part)| j != on && part.negative == negative && part.contains(p))
        };
        if self.parts[on].negative {
            !others(false) || others(true)
        } else {
            others(false) || others(true)
        }
    }
    /// True when some part is negative.
    pub fn has_negatives(&self) -> bool {
        self.parts.iter().any(|p| p.negative)
    }
    /// Bounding box (min, max) of every part's surface vertices.
    pub fn bounds(&self) -> Option<([f64; 3], [f64; 3])> {
        self.parts
            .iter()
            .filter_map(|p| p.surface.bounds())
            .reduce(|(lo, hi), (l, h)| {
                (
                    [lo[0].min(l[0]), lo[1].min(l[1]), lo[2].min(l[2])],
                    [hi[0].max(h[0]), hi[1].max(h[1]), hi[2].max(h[2])],
                )
            })
    }
}

/// The evaluation frame (docs/design.md §7): the uniform scale and translation that centre
/// the *reference's* bounding box at the origin and make its longest edge 1, so the
/// reference lies in [−0.5, 0.5]³. The candidate is mapped by the same transform.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Frame {
    /// Centre of the reference's bounding box, model units.
    pub centre: [f64; 3],
    /// Multiplier from model units to frame units (1 / longest edge).
    pub scale: f64,
}

impl Frame {
    /// The frame of a reference shape. Fails with
    /// [`ErrorKind::Parameter`](crate::ErrorKind::Parameter) when its bounding box
    /// is a single point.
    pub fn of(reference: &EvalShape) -> Result<Frame> {
        let (lo, hi) = reference
            .bounds()
            .ok_or_else(|| Error::parameter("reference", "has no triangle"))?;
        let edge = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
        if !(edge > 0.0 && edge.is_finite()) {
            return Err(Error::parameter(
                "reference",
                "its bounding box has no extent, so it defines no frame",
            ));
        }
        Ok(Frame {
            centre: [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k])),
            scale: 1.0 / edge,
        })
    }
    /// Model coordinates → frame coordinates.
    #[inline]
    pub fn to_frame(&self, p: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|k| (p[k] - self.centre[k]) * self.scale)
    }
    /// Frame coordinates → model coordinates.
    #[inline]
    pub fn to_model(&self, q: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|k| q[k] / self.scale + self.centre[k])
    }
}
