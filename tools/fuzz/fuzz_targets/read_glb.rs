//! Fuzz target for the GLB reader (`prim::io::read_mesh_bytes` as GLB); see
//! `mesh_common.rs` for the limits and what is checked.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "mesh_common.rs"]
mod mesh_common;

fuzz_target!(|data: &[u8]| {
    mesh_common::read(data, prim::io::FileFormat::Glb);
});
