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
    /// Largest number of mesh instances one glTF scene may expand to (a node
    /// DAG that lists a child twice doubles its subtree), counted before
    /// anything is expanded. Default: 1,000,000.
    pub max_instances: u64,
    /// Largest number of validation findings kept for one file; the rest are
    /// counted in [`crate::Report::dropped`]. Default: 1,000.
    pub max_findings: u64,
    /// Largest number of bytes one export may write (all files together; for
    /// glTF / GLB also what is held in memory before writing). Default: 2 GiB.
    pub max_output_bytes: u64,
}

impl Limits {
    /// The default limits.
    pub const DEFAULT: Limits = Limits {
        max_alloc: 1 << 30,
        max_primitives: 1_000_000,
        max_triangles: 50_000_000,
        max_vertices: 50_000_000,
        max_sdf_voxels: 512 * 512 * 512,
        max_instances: 1_000_000,
        max_findings: 1_000,
        max_output_bytes: 1 << 31,
    };

    /// No limits at all (only for trusted inputs).
    pub const UNLIMITED: Limits = Limits {
        max_alloc: u64::MAX,
        max_primitives: u64::MAX,
        max_triangles: u64::MAX,
        max_vertices: u64::MAX,
        max_sdf_voxels: u64::MAX,
        max_instances: u64::MAX,
        max_findings: u64::MAX,
        max_output_bytes: u64::MAX,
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

    /// Sets [`Limits::max_vertices`].
    pub const fn with_max_vertices(mut self, n: u64) -> Self {
        self.max_vertices = n;
        self
    }
    /// Sets [`Limits::max_instances`].
    pub const fn with_max_instances(mut self, n: u64) -> Self {
        self.max_instances = n;
        self
    }
    /// Sets [`Limits::max_findings`].
    pub const fn with_max_findings(mut self, n: u64) -> Self {
        self.max_findings = n;
        self
    }
    /// Sets [`Limits::max_output_bytes`].
    pub const fn with_max_output_bytes(mut self, n: u64) -> Self {
        self.max_output_bytes = n;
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

/// One memory budget for a whole read: a running total of the bytes a reader
/// has allocated (file bytes, buffers, decoded values, the mesh itself),
/// checked against [`Limits::max_alloc`] before each allocation. Limits that
/// apply per structure let a file ask for the limit once per structure; this
/// one is shared by all of them.
///
/// ```
/// use prim::limits::{Budget, Limits};
/// use prim::Position;
/// let mut budget = Budget::new(&Limits::DEFAULT.with_max_alloc(100));
/// budget.reserve(Position::default(), "buffer bytes", 60, 1)?;
/// assert!(budget.reserve(Position::default(), "accessor values", 6, 8).is_err());
/// budget.release(60);
/// budget.reserve(Position::default(), "accessor values", 6, 8)?;
/// # Ok::<(), prim::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Budget {
    limit: u64,
    used: u64,
}

impl Budget {
    /// An empty budget of `limits.max_alloc` bytes.
    pub fn new(limits: &Limits) -> Budget {
        Budget {
            limit: limits.max_alloc,
            used: 0,
        }
    }
    /// Reserves `count × item_size` bytes, or returns [`crate::ErrorKind::Limits`]
    /// at `position` (with the running total as the amount asked for) and
    /// reserves nothing.
    pub fn reserve(&mut self, position: Position, what: &'static str, count: u64, item_size: u64) -> Result<()> {
        let total = self.used.saturating_add(count.saturating_mul(item_size));
        Limits::check(position, what, total, self.limit)?;
        self.used = total;
        Ok(())
    }
    /// Gives back `bytes` reserved earlier (a temporary that was freed).
    pub fn release(&mut self, bytes: u64) {
        self.used = self.used.saturating_sub(bytes);
    }
    /// Bytes reserved so far.
    pub fn used(&self) -> u64 {
        self.used
    }
}

impl Default for Limits {
    fn default() -> Self {
        Limits::DEFAULT
    }
}
