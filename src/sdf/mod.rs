//! Mesh → truncated signed distance field (docs/design.md §5).
//!
//! - [`compute_tsdf`] with [`TsdfOptions`]: normalize, then sample exact
//!   distances in the truncation band, signed by the winding number.
//! - [`WindingNumber`]: the fast generalized winding number (inside test for
//!   open, seam-split and soup meshes).
//! - [`write_grid`] / [`read_grid`]: `.npy` + `GRID.json` sidecar, or the
//!   Marching-Primitives CSV grid.

mod bvh;
mod crossings;
mod file;
mod fuse;
mod grid;
mod tsdf;
mod winding;

pub use file::{read_grid, sidecar_path, write_grid, GridFormat, GridSidecar, SidecarGrid};
pub use fuse::{fuse_views, FuseOptions, FuseReport};
pub use grid::{Normalization, Tsdf};
pub use tsdf::{bbox_normalization, compute_tsdf, compute_tsdf_with_progress, TsdfOptions, SIGN_BLOCK, SIGN_MARGIN};
pub use winding::{winding_exact, WindingNumber};
