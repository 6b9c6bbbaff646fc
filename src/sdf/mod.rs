//! Mesh → truncated signed distance field (DESIGN §5).
//!
//! - [`WindingNumber`]: the fast generalized winding number (inside test for
//!   open, seam-split and soup meshes).

// The distance half of the BVH is used by the TSDF builder (next commit).
#[allow(dead_code)]
mod bvh;
mod grid;
#[allow(dead_code)]
mod winding;

pub use grid::{Normalization, Tsdf};
pub use winding::{winding_exact, WindingNumber};
