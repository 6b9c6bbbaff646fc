//! The importer: mesh → TSDF → superquadric fit → nine-type match → `.prim`.
//!
//! [`import_mesh`] runs the whole chain; [`matching`] holds the nine-type
//! classification and exact-gauge refits; [`fidelity`] measures a result
//! against its source so an archive knows what it kept.

mod files;
pub mod matching;
mod pipeline;
mod prune;

pub use files::{eval_shape_from_file, source_metadata};
pub use matching::refine_union;
pub use pipeline::{describe_counts, fidelity, import_mesh, Import, ImportOptions, MatchRecord, Stage, StageSeconds};
pub use prune::prune_redundant;
