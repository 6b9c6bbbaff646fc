//! Mesh → truncated signed distance field (DESIGN §5).

mod grid;

pub use grid::{Normalization, Tsdf};
