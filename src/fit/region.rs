//! 26-connected components of {TSDF ≤ τ} and regions of interest (DESIGN §6).

/// A connected region of voxels, indices in the grid's `[ix][iy][iz]` order.
#[derive(Debug, Clone)]
pub(crate) struct Region {
    /// Linear voxel indices, ascending.
    pub voxels: Vec<usize>,
    /// Inclusive voxel bounding box.
    pub min: [usize; 3],
    /// Inclusive voxel bounding box.
    pub max: [usize; 3],
    /// Mean voxel index per axis.
    pub centroid: [f64; 3],
}

/// An inclusive box of voxel indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub(crate) struct Roi {
    pub lo: [usize; 3],
    pub hi: [usize; 3],
}

#[inline]
pub(crate) fn unflatten(i: usize, n: usize) -> [usize; 3] {
    [i / (n * n), (i / n) % n, i % n]
}

/// Components of `values[i] <= tau` (NaN never qualifies), 26-connected, with at
/// least `min_voxels` voxels, ordered by their first voxel in index order.
pub(crate) fn components(values: &[f32], n: usize, tau: f64, min_voxels: usize) -> Vec<Region> {
    let total = values.len();
    let tau = tau as f32;
    // Either visited or not in the set.
    let mut seen = vec![false; total];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..total {
        if seen[start] || values[start].is_nan() || values[start] > tau {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut voxels = Vec::new();
        while let Some(v) = stack.pop() {
            voxels.push(v);
            let [x, y, z] = unflatten(v, n);
            for dx in -1i64..=1 {
                let nx = x as i64 + dx;
                if nx < 0 || nx >= n as i64 {
                    continue;
                }
                for dy in -1i64..=1 {
                    let ny = y as i64 + dy;
                    if ny < 0 || ny >= n as i64 {
                        continue;
                    }
                    for dz in -1i64..=1 {
                        let nz = z as i64 + dz;
                        if nz < 0 || nz >= n as i64 {
                            continue;
                        }
                        let j = (nx as usize * n + ny as usize) * n + nz as usize;
                        if !seen[j] && values[j] <= tau {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
            }
        }
        if voxels.len() < min_voxels {
            continue;
        }
        voxels.sort_unstable();
        let mut min = [usize::MAX; 3];
        let mut max = [0usize; 3];
        let mut sum = [0f64; 3];
        for &v in &voxels {
            let c = unflatten(v, n);
            for k in 0..3 {
                min[k] = min[k].min(c[k]);
                max[k] = max[k].max(c[k]);
                sum[k] += c[k] as f64;
            }
        }
        let count = voxels.len() as f64;
        out.push(Region {
            centroid: [sum[0] / count, sum[1] / count, sum[2] / count],
            voxels,
            min,
            max,
        });
    }
    out
}

impl Region {
    /// MP's start voxel: the voxel at floor(centroid) if it belongs to the
    /// region, else the region voxel nearest to it (first in index order on ties).
    pub fn seed(&self, n: usize) -> [usize; 3] {
        let c = [
            self.centroid[0].floor() as usize,
            self.centroid[1].floor() as usize,
            self.centroid[2].floor() as usize,
        ];
        let ci = (c[0] * n + c[1]) * n + c[2];
        if self.voxels.binary_search(&ci).is_ok() {
            return c;
        }
        let mut best = (f64::INFINITY, c);
        for &v in &self.voxels {
            let p = unflatten(v, n);
            let d: f64 = (0..3).map(|k| (p[k] as f64 - c[k] as f64).powi(2)).sum();
            if d < best.0 {
                best = (d, p);
            }
        }
        best.1
    }

    /// MP's ROI: the bounding box padded by `pad` below and `pad + 1` above
    /// (MATLAB's `ceil(BoundingBox)` arithmetic), clamped to the grid.
    pub fn roi(&self, n: usize, pad: usize) -> Roi {
        let mut lo = [0; 3];
        let mut hi = [0; 3];
        for k in 0..3 {
            lo[k] = self.min[k].saturating_sub(pad);
            hi[k] = (self.max[k] + 1 + pad).min(n - 1);
        }
        Roi { lo, hi }
    }
}
