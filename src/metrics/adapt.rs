//! Ready-made [`EvalShape`]s: a mesh with the winding-number inside test.

use super::shape::{EvalPart, EvalShape, Inside};
use crate::error::Result;
use crate::model::TriMesh;
use crate::sdf::WindingNumber;
use std::borrow::Cow;

/// The inside test of a mesh: |generalized winding number| ≥ 0.5. The absolute
/// value makes it work for files wound either way (DESIGN §7).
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

impl<'a> EvalShape<'a> {
    /// A mesh as a one-part shape whose inside test is [`WindingInside`].
    pub fn from_mesh(mesh: impl Into<Cow<'a, TriMesh>>) -> Result<EvalShape<'a>> {
        let mesh = mesh.into();
        let inside = WindingInside::new(&mesh);
        EvalShape::new(vec![EvalPart::new(mesh, inside)], MESH_OCCUPANCY)
    }
}
