//! Validated types: primitives, their shapes and poses, and triangle meshes.
//!
//! Everything downstream of [`crate::format`](mod@crate::format) works on these types, never on raw
//! records: a [`Primitive`] has passed the value rules of spec §8.10–§8.14.

mod analytic;
mod batch;
pub(crate) mod disjoint;
mod document;
pub(crate) mod fastmath;
pub(crate) mod kernel;
pub(crate) mod mat3;
mod mesh;
mod pose;
mod primitive;
mod shape;
mod solid;

pub use analytic::{beta, meridian_integral, superellipse_area};
pub(crate) use analytic::{sign, GaugeLevel, ProfileLevel};
pub use document::*;
pub use mesh::TriMesh;
pub use pose::{euler_from_matrix, rotation_matrix, Pose};
pub use primitive::{
    ExponentClass, Field, FieldFinding, PrimType, Primitive, RawPrimitive, CLASS_HIGH, CLASS_LOW, EPS_MAX, EPS_MIN,
    RESERVED_SUPERTOROID,
};
pub use shape::{superellipse, Combine, Gauge};
pub use solid::Solid;
