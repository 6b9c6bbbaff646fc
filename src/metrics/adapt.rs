//! Ready-made [`EvalShape`]s: a mesh with the winding-number inside test, and a
//! set of primitives tessellated, each with its exact gauge test.

use super::shape::{EvalPart, EvalShape, Inside};
use crate::error::Result;
use crate::model::{Primitive, Solid, TriMesh};
use crate::sdf::WindingNumber;
use crate::tess::{tessellate, TessOptions};
use std::borrow::Cow;

/// The inside test of a mesh: |generalized winding number| ≥ 0.5. The absolute
/// value makes it work for files wound either way (docs/design.md §7).
#[derive(Debug, Clone)]
pub struct WindingInside(WindingNumber);

impl WindingInside {
    /// Prepares the (hierarchical) winding number of `mesh`.
    pub fn new(mesh: &TriMesh) -> WindingInside {
        WindingInside(WindingNumber::new(mesh))
    }
}

impl Inside for WindingInside {
    fn contains(&self, p: [f64; 3]) -> bool {
        self.0.winding(p).abs() >= 0.5
    }
}

/// The description of [`WindingInside`] in a report's conventions.
pub const MESH_OCCUPANCY: &str = "|generalized winding number| >= 0.5 (mesh)";
/// The description of the primitive inside test in a report's conventions.
pub const PRIMITIVE_OCCUPANCY: &str = "exact gauge test g < 1, union of the primitives (.prim)";

/// The description of the inside test of primitives with negatives (spec §7.5).
pub const PRIMITIVE_DIFFERENCE_OCCUPANCY: &str =
    "exact gauge test: g < 1 for some positive primitive and not g < 1 for any negative one (.prim, spec §7.5)";

/// Chordal tolerance of [`tess_options_for`], as a share of the primitives' extent.
pub const PRIMITIVE_TOLERANCE: f64 = 1e-4;

/// Tessellation options for sampling `primitives`: a chordal tolerance of
/// [`PRIMITIVE_TOLERANCE`] times the longest edge of a box that holds them all
/// (each primitive lies within |u|, |v|, |w| ≤ 1 of its frame, so within
/// √(a² + b² + c²) of its centre). In the evaluation frame that is at most about
/// 10⁻⁴, far below the sampling floor (≈ 3·10⁻³ at 100k samples).
pub fn tess_options_for(primitives: &[Primitive]) -> TessOptions {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in primitives {
        let r = p.size().iter().map(|&s| (s as f64).powi(2)).sum::<f64>().sqrt();
        let t = p.translation();
        for k in 0..3 {
            lo[k] = lo[k].min(t[k] as f64 - r);
            hi[k] = hi[k].max(t[k] as f64 + r);
        }
    }
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    if extent.is_finite() && extent > 0.0 {
        TessOptions::DEFAULT.with_tolerance(Some(PRIMITIVE_TOLERANCE * extent))
    } else {
        TessOptions::DEFAULT
    }
}

impl<'a> EvalShape<'a> {
    /// A mesh as a one-part shape whose inside test is [`WindingInside`].
    pub fn from_mesh(mesh: impl Into<Cow<'a, TriMesh>>) -> Result<EvalShape<'a>> {
        let mesh = mesh.into();
        let inside = WindingInside::new(&mesh);
        EvalShape::new(vec![EvalPart::new(mesh, inside)], MESH_OCCUPANCY)
    }

    /// Primitives as one part each: the surface is the primitive tessellated with
    /// `tess` (watertight, outward), the inside test the exact gauge test
    /// [`Primitive::contains`]. Fails with
    /// [`ErrorKind::Parameter`](crate::ErrorKind::Parameter) for an empty list.
    ///
    /// ```
    /// use prim::metrics::{evaluate, tess_options_for, EvalOptions, EvalShape};
    /// use prim::model::{PrimType, Primitive};
    /// use prim::tess::{tessellate, TessOptions};
    /// # fn main() -> Result<(), prim::Error> {
    /// let ball = Primitive::new(PrimType::Superellipsoid, [1.0; 3], [1.0, 1.0], [0.0; 3], [0.0; 3])?;
    /// let candidate = EvalShape::from_primitives(&[ball], &tess_options_for(&[ball]))?;
    /// // The reference: the same ball as a coarse mesh, inside by winding number.
    /// let reference = EvalShape::from_mesh(tessellate(&ball, &TessOptions::DEFAULT)?)?;
    /// let opts = EvalOptions::DEFAULT.with_points(10_000).with_iou_points(10_000);
    /// let report = evaluate(&candidate, &reference, &opts)?;
    /// assert!(report.iou.unwrap() > 0.99 && report.f1[2].f1 > 0.99); // F1 at τ = 0.05
    /// # Ok(())
    /// # }
    /// ```
    pub fn from_primitives(primitives: &[Primitive], tess: &TessOptions) -> Result<EvalShape<'static>> {
        EvalShape::from_solid(Solid::union(primitives), tess)
    }

    /// The solid of primitives with roles (spec §7.5): one part per primitive,
    /// negative primitives as negative parts, so the inside test is
    /// [`Solid::contains`] and the sampled surface the boundary of the
    /// difference. Fails with [`ErrorKind::Parameter`](crate::ErrorKind::Parameter)
    /// when there is no primitive.
    pub fn from_solid(solid: Solid<'_>, tess: &TessOptions) -> Result<EvalShape<'static>> {
        if solid.primitives().is_empty() {
            return Err(crate::Error::parameter(
                "primitives",
                "there is no primitive to evaluate",
            ));
        }
        let parts = solid
            .primitives()
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mesh = tessellate(p, tess)?;
                Ok(if solid.is_negative(i) {
                    EvalPart::negative(mesh, *p)
                } else {
                    EvalPart::new(mesh, *p)
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let surface = match tess.tolerance {
            Some(t) => format!("chordal tolerance {t:.3e} model units"),
            None => format!("{} segments", tess.segments),
        };
        let occupancy = if solid.has_negatives() {
            PRIMITIVE_DIFFERENCE_OCCUPANCY
        } else {
            PRIMITIVE_OCCUPANCY
        };
        EvalShape::new(parts, format!("{occupancy}; surface tessellated with {surface}"))
    }
}
