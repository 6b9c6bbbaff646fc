//! 26-connected components of {TSDF ≤ τ} and regions of interest (docs/design.md §6).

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

impl Roi {
    /// Which of its six sides (−x, −y, −z, +x, +y, +z, the order of the fit's
    /// validity flags) lie on the border of an N³ grid, where it cannot grow.
    pub fn at_border(&self, n: usize) -> [bool; 6] {
        std::array::from_fn(|i| {
            if i < 3 {
                self.lo[i] == 0
            } else {
                self.hi[i - 3] == n - 1
            }
        })
    }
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
        let c = self.centroid.map(|v| v.floor() as usize);
        if self.centroid_inside(n) {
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

    /// Whether the voxel at floor(centroid) belongs to the region (false for
    /// a ring, whose centroid lies in the hole).
    pub fn centroid_inside(&self, n: usize) -> bool {
        let c = self.centroid.map(|v| v.floor() as usize);
        self.voxels.binary_search(&((c[0] * n + c[1]) * n + c[2])).is_ok()
    }

    /// The region's second moments in voxel units: centroid, principal
    /// axes (columns of a proper rotation) and the variance along each.
    pub fn moments(&self, n: usize) -> ([[f64; 3]; 3], [f64; 3]) {
        let c = self.centroid;
        let mut cov = [[0f64; 3]; 3];
        for &v in &self.voxels {
            let p = unflatten(v, n);
            let d = [p[0] as f64 - c[0], p[1] as f64 - c[1], p[2] as f64 - c[2]];
            for i in 0..3 {
                for j in 0..3 {
                    cov[i][j] += d[i] * d[j];
                }
            }
        }
        let count = self.voxels.len().max(1) as f64;
        for row in &mut cov {
            for x in row.iter_mut() {
                // + 1/12: a voxel is a unit cell, not a point.
                *x /= count;
            }
        }
        for (i, row) in cov.iter_mut().enumerate() {
            row[i] += 1.0 / 12.0;
        }
        symmetric_eigen(cov)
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

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations:
/// (V, λ) with the eigenvectors as the columns of V, det V = +1. Converges
/// to machine precision in a few sweeps; a diagonal input returns V = I.
pub(crate) fn symmetric_eigen(mut a: [[f64; 3]; 3]) -> ([[f64; 3]; 3], [f64; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..32 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let scale = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off <= 1e-15 * scale || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            // The rotation angle that zeroes a[p][q] (Golub & Van Loan 8.4.2).
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let det = v[0][0] * (v[1][1] * v[2][2] - v[1][2] * v[2][1]) - v[0][1] * (v[1][0] * v[2][2] - v[1][2] * v[2][0])
        + v[0][2] * (v[1][0] * v[2][1] - v[1][1] * v[2][0]);
    if det < 0.0 {
        for row in &mut v {
            row[2] = -row[2];
        }
    }
    (v, [a[0][0], a[1][1], a[2][2]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_diagonalizes_a_rotated_matrix() {
        let r = crate::fit::sq::rodrigues([0.3, -0.7, 0.4]);
        let d = [4.0, 1.0, 0.25];
        // A = R·diag(d)·Rᵀ.
        let a: [[f64; 3]; 3] =
            std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| r[i][k] * d[k] * r[j][k]).sum()));
        let (v, l) = symmetric_eigen(a);
        let mut sorted = l;
        sorted.sort_by(|x, y| y.partial_cmp(x).unwrap());
        for k in 0..3 {
            assert!((sorted[k] - d[k]).abs() < 1e-12, "{l:?}");
        }
        // A·v = λ·v for each column.
        for k in 0..3 {
            for i in 0..3 {
                let av: f64 = (0..3).map(|j| a[i][j] * v[j][k]).sum();
                assert!((av - l[k] * v[i][k]).abs() < 1e-12);
            }
        }
        let (v, _) = symmetric_eigen([[2.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(v, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    }
}
