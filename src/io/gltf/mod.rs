//! glTF 2.0 and GLB: reading (default scene, node transforms) and writing.

mod writer;
pub use writer::{base_color, GltfWriter};
