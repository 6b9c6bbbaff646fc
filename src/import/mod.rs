//! The importer: mesh → parts → TSDF per part → superquadric fit →
//! nine-type match → `.prim`.
//!
//! [`import_mesh`] runs the whole chain, an ordered list of stages over one
//! [`State`](state::State), one file each: `parts.rs` (split into parts),
//! `grid.rs` (a grid per part, its resolution adapted to the part's
//! thickness), `fit.rs` (Marching-Primitives per part, shells for parts with
//! no interior; a part that is a translated copy of another, found by
//! `copies.rs`, takes that part's primitives, moved), [`matching`] (the nine-type classification and exact-gauge
//! refits), `prune.rs` (volume and evidence prunes, and the stray rule),
//! `refine.rs` (the union refit), `merge.rs` (merging touching primitives),
//! `subtract.rs` (concave parts as a difference of primitives). [`fidelity`] measures a result against its source so an archive
//! knows what it kept.

pub mod batch;
mod copies;
mod files;
mod fit;
mod grid;
pub mod matching;
pub mod merge;
mod options;
mod parts;
mod pipeline;
mod prune;
mod refine;
mod report;
pub mod state;
mod subtract;

pub use copies::CopyOf;
pub use files::stamp_source;
pub use grid::resolution_for;
pub use matching::refine_union;
pub use options::{Import, ImportOptions, MatchRecord, PartReport, Stage, StageSeconds};
pub use parts::components;
pub use pipeline::{import_grid, import_mesh, import_mesh_with_groups};
pub use prune::{prune_redundant, Stray, StrayBound, StrayRecord};
pub use report::{describe_counts, fidelity, settings_metadata};
pub use subtract::{SubtractOptions, SubtractRecord};
