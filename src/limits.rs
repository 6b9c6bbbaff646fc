//! Resource budgets for everything read from a file.
//!
//! Counts and lengths read from an input are checked against a [`Limits`]
//! before anything is allocated for them, so a 100-byte file cannot ask for
//! gigabytes. The defaults are generous for real models; raise them as options.

use crate::error::{Error, Position, Result};

/// Upper bounds on what one input may make `prim` allocate or compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub struct Limits {
    /// Largest number of bytes one input may make us allocate in total.
    /// Default: 1 GiB.
    pub max_alloc: u64,
    /// Largest number of primitives in one `.prim` model. Default: 1,000,000.
    pub max_primitives: u64,
    /// Largest number of triangles in one mesh (read or tessellated). Default: 50,000,000.
    pub max_triangles: u64,
    /// Largest number of vertices in one mesh. Default: 50,000,000.
    pub max_vertices: u64,
    /// Largest number of voxels in one SDF grid (N³). Default: 512³.
    pub max_sdf_voxels: u64,
}

impl Limits {
    /// The default limits.
    pub const DEFAULT: Limits = Limits {
        max_alloc: 1 << 30,
        max_primitives: 1_000_000,
        max_triangles: 50_000_000,
        max_vertices: 50_000_000,
        max_sdf_voxels: 512 * 512 * 512,
    };

    /// No limits at all (only for trusted inputs).
    pub const UNLIMITED: Limits = Limits {
        max_alloc: u64::MAX,
        max_primitives: u64::MAX,
        max_triangles: u64::MAX,
        max_vertices: u64::MAX,
        max_sdf_voxels: u64::MAX,
    };

    /// Sets [`Limits::max_alloc`].
    pub const fn with_max_alloc(mut self, bytes: u64) -> Self {
        self.max_alloc = bytes;
        self
    }
    /// Sets [`Limits::max_primitives`].
    pub const fn with_max_primitives(mut self, n: u64) -> Self {
        self.max_primitives = n;
        self
    }
    /// Sets [`Limits::max_triangles`].
    pub const fn with_max_triangles(mut self, n: u64) -> Self {
        self.max_triangles = n;
        self
    }
    /// Sets [`Limits::max_sdf_voxels`].
    pub const fn with_max_sdf_voxels(mut self, n: u64) -> Self {
        self.max_sdf_voxels = n;
        self
    }

    /// Checks `requested <= limit`, or returns [`crate::ErrorKind::Limits`] at `position`.
    pub fn check(position: Position, what: &'static str, requested: u64, limit: u64) -> Result<()> {
        if requested > limit {
            Err(Error::limits(position, what, requested, limit))
        } else {
            Ok(())
        }
    }

    /// Checks that `count` items of `item_size` bytes fit [`Limits::max_alloc`].
    pub fn check_alloc(&self, position: Position, what: &'static str, count: u64, item_size: u64) -> Result<()> {
        let bytes = count.saturating_mul(item_size);
        Self::check(position, what, bytes, self.max_alloc)
    }
}

impl Default for Limits {
    fn default() -> Self {
        Limits::DEFAULT
    }
}
