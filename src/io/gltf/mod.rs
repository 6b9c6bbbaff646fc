//! glTF 2.0 and GLB: reading (default scene, node transforms) and writing.

mod reader;
pub(crate) use reader::read_gltf_rooted;
pub use reader::{read_glb, read_gltf};
mod writer;
pub use writer::{base_color, GltfWriter};
