//! glTF 2.0 and GLB: reading (default scene, node transforms) and writing.
