//! Flags shared by several commands, spelled and documented once and
//! flattened into each command's arguments.

use std::path::{Path, PathBuf};

use prim::io::{MeshRead, MeshReadOptions};

/// Where a `.gltf` file's external buffers, or the depth maps and masks of a
/// `transforms.json`, may come from (SECURITY.md, docs/hostile-input.md).
/// Every command that reads a mesh or views flattens this, so
/// `--resource-root` and `--allow-outside-resources` mean the same
/// everywhere.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ResourceArgs {
    /// Folder a .gltf file's external buffers (a transforms.json's depth maps)
    /// must stay inside; they still resolve relative to the file (default:
    /// the file's own folder).
    #[arg(long, value_name = "DIR")]
    pub resource_root: Option<PathBuf>,
    /// Let a .gltf file read buffers outside the resource root, by absolute
    /// path, or from non-regular files (a transforms.json: depth maps outside
    /// it); only for trusted files, the memory budget still applies.
    #[arg(long)]
    pub allow_outside_resources: bool,
}

impl ResourceArgs {
    /// The library's read options these flags ask for, over the defaults.
    pub fn read_options(&self) -> MeshReadOptions {
        MeshReadOptions::DEFAULT.with_allow_outside_resources(self.allow_outside_resources)
    }

    /// Reads the mesh at `path` with [`ResourceArgs::read_options`], its
    /// resources confined to `--resource-root` when given
    /// ([`prim::io::read_mesh_in`]) and to the file's folder otherwise.
    pub fn read_mesh(&self, path: &Path) -> prim::Result<MeshRead> {
        let options = self.read_options();
        match &self.resource_root {
            Some(root) => prim::io::read_mesh_in(path, root, &options),
            None => prim::io::read_mesh(path, &options),
        }
    }
}
