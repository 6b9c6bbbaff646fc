//! `prim` turns 3D meshes into a handful of parameterized primitives and back.
//!
//! # Pipeline
//!
//! ```text
//! mesh file ─read─> TriMesh ─split─> parts (components; touching ones together)
//!    ─normalize─> a TSDF grid per part (finer for thin parts; shells for parts with no inside)
//!    ─marching primitives─> superquadrics (a translated copy of a part takes that part's)
//!    ─classify (ε1, ε2)─> nine types ─refit per type─> ─refit the union, prune─> primitives
//!    ─map back─> .prim
//! .prim ─tessellate (polar forms)─> TriMesh ─write─> OBJ / STL / glTF / GLB
//! candidate (.prim or mesh) + reference mesh ─sample─> CD, IoU, F1, NC
//! ```
//!
//! Layers point one way: [`format`](mod@format) (bytes ↔ records) ← [`model`] (validated
//! types, the nine shapes) ← [`tess`], [`io`], [`sdf`], [`fit`], [`metrics`], [`render`] ←
//! [`import`] (the pipeline above as stages over one state, one file each). The `prim`
//! binary is glue over these.
//!
//! The file format is specified normatively in `spec/prim-format.md`; code
//! cites its sections as `spec §N.M`.
#![deny(missing_docs)]

pub mod error;
pub mod fit;
pub mod format;
pub mod import;
pub mod io;
pub mod limits;
pub mod metrics;
pub mod model;
pub mod render;
pub mod sdf;
pub mod tess;
#[cfg(test)]
mod testing;

pub use error::{Error, ErrorKind, Finding, Position, Report, Result};
pub use limits::Limits;

/// The README's Rust examples, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
