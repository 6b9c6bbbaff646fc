//! Tessellation of primitives into triangle meshes.
