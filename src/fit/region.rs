//! 26-connected components of {TSDF ≤ τ} and regions of interest (docs/design.md §6).

use crate::model::disjoint::{find, union};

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
///
/// How: the qualifying voxels of each grid row (fixed x, y; z varies) form
/// runs; two runs in rows at most one step apart in x and in y touch
/// (26-connectivity) when their z intervals overlap once widened by one
/// voxel. The runs are joined by union–find, then collected in index order,
/// so each region's voxels come out ascending. A large part is a few
/// thousand runs instead of hundreds of thousands of voxel visits with 26
/// neighbours each.
pub(crate) fn components(values: &[f32], n: usize, tau: f64, min_voxels: usize) -> Vec<Region> {
    let tau = tau as f32;
    let qualifies = |v: f32| v <= tau;
    // Runs (z0, z1 inclusive) of every row in index order; rows[r]..rows[r + 1]
    // are row r's.
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut rows = vec![0usize; n * n + 1];
    for (r, row) in values.chunks_exact(n).enumerate().take(n * n) {
        // Most rows hold no qualifying voxel: a whole-row test that
        // vectorizes (no early exit) skips them before the run walk.
        if !row.iter().fold(false, |any, &v| any | qualifies(v)) {
            rows[r + 1] = runs.len();
            continue;
        }
        let mut z = 0;
        while z < n {
            if qualifies(row[z]) {
                let z0 = z;
                while z < n && qualifies(row[z]) {
                    z += 1;
                }
                runs.push((z0, z - 1));
            } else {
                z += 1;
            }
        }
        rows[r + 1] = runs.len();
    }
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    for x in 0..n {
        for y in 0..n {
            let r = x * n + y;
            if rows[r] == rows[r + 1] {
                continue;
            }
            // The earlier neighbour rows; the later ones join this row when
            // their turn comes.
            let earlier = [
                (x > 0 && y > 0, 1, 1),
                (x > 0, 1, 0),
                (x > 0 && y + 1 < n, 1, -1),
                (y > 0, 0, 1),
            ];
            for (ok, dx, dy) in earlier {
                if !ok {
                    continue;
                }
                let q = (x - dx) * n + (y as i64 - dy) as usize;
                let (mut i, mut j) = (rows[r], rows[q]);
                while i < rows[r + 1] && j < rows[q + 1] {
                    let (a, b) = (runs[i], runs[j]);
                    if a.0 <= b.1 + 1 && b.0 <= a.1 + 1 {
                        union(&mut parent, i, j);
                    }
                    if a.1 < b.1 {
                        i += 1;
                    } else {
                        j += 1;
                    }
                }
            }
        }
    }
    let mut size = vec![0usize; runs.len()];
    for (i, run) in runs.iter().enumerate() {
        let root = find(&mut parent, i);
        size[root] += run.1 + 1 - run.0;
    }
    // Region of each kept root, numbered in order of its first voxel.
    let mut slot = vec![usize::MAX; runs.len()];
    let mut out: Vec<Vec<usize>> = Vec::new();
    for r in 0..n * n {
        for (i, run) in runs.iter().enumerate().take(rows[r + 1]).skip(rows[r]) {
            let root = find(&mut parent, i);
            if size[root] < min_voxels {
                continue;
            }
            if slot[root] == usize::MAX {
                slot[root] = out.len();
                out.push(Vec::new());
            }
            let base = r * n;
            out[slot[root]].extend(base + run.0..=base + run.1);
        }
    }
    out.into_iter().map(|voxels| Region::from_voxels(voxels, n)).collect()
}

/// The least value of a grid whose values only ever change by becoming NaN
/// (the marching loop's masking), NaN ignored: what a fold with `f32::min`
/// over the whole grid gives, without the fold every round.
///
/// How: the negative values' indices, sorted by value once; the least is
/// the first of them not yet masked, found by a cursor that only moves
/// forward. Once every negative value is masked, a fold over the grid
/// (then the marching loop stops: its threshold is negative).
pub(crate) struct LeastValue {
    order: Vec<usize>,
    next: usize,
}

impl LeastValue {
    pub fn new(values: &[f32]) -> LeastValue {
        let mut order: Vec<usize> = (0..values.len()).filter(|&i| values[i] < 0.0).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        LeastValue { order, next: 0 }
    }

    /// The least non-NaN value of `values` (+∞ when all are NaN); `values`
    /// must be the grid given to [`LeastValue::new`] with some values set to NaN.
    pub fn get(&mut self, values: &[f32]) -> f32 {
        while let Some(&i) = self.order.get(self.next) {
            if !values[i].is_nan() {
                return values[i];
            }
            self.next += 1;
        }
        values
            .iter()
            .filter(|v| !v.is_nan())
            .fold(f32::INFINITY, |m, v| m.min(*v))
    }
}

impl Region {
    /// The region of `voxels` (ascending): bounding box and centroid.
    fn from_voxels(voxels: Vec<usize>, n: usize) -> Region {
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
        Region {
            centroid: [sum[0] / count, sum[1] / count, sum[2] / count],
            voxels,
            min,
            max,
        }
    }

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

    /// The components by a voxel flood fill with 26 neighbours (the
    /// definition, and the algorithm [`components`] replaced).
    fn flood_fill(values: &[f32], n: usize, tau: f64, min_voxels: usize) -> Vec<Vec<usize>> {
        let tau = tau as f32;
        let mut seen = vec![false; values.len()];
        let mut out = Vec::new();
        for start in 0..values.len() {
            if seen[start] || values[start].is_nan() || values[start] > tau {
                continue;
            }
            seen[start] = true;
            let mut stack = vec![start];
            let mut voxels = Vec::new();
            while let Some(v) = stack.pop() {
                voxels.push(v);
                let p = unflatten(v, n).map(|c| c as i64);
                for d in 0..27 {
                    let q = [p[0] + d / 9 - 1, p[1] + (d / 3) % 3 - 1, p[2] + d % 3 - 1];
                    if q.iter().any(|&c| c < 0 || c >= n as i64) {
                        continue;
                    }
                    let j = ((q[0] * n as i64 + q[1]) * n as i64 + q[2]) as usize;
                    if !seen[j] && values[j] <= tau {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
            if voxels.len() >= min_voxels {
                voxels.sort_unstable();
                out.push(voxels);
            }
        }
        out
    }

    /// Random grids of every density, with NaN (masked) voxels and runs that
    /// touch only diagonally or at their ends: the run-based components are
    /// the flood fill's, in the same order, with the same boxes and centroids.
    #[test]
    fn components_are_the_flood_fill() {
        let mut state = 11u64;
        let mut next = || crate::testing::lcg(&mut state);
        for round in 0..60 {
            let n = 2 + round % 13;
            let density = next();
            let values: Vec<f32> = (0..n * n * n)
                .map(|_| {
                    let u = next();
                    if u < 0.1 {
                        f32::NAN
                    } else if u < 0.1 + 0.9 * density {
                        -1.0
                    } else {
                        1.0
                    }
                })
                .collect();
            for min_voxels in [1, 3] {
                let want = flood_fill(&values, n, -0.5, min_voxels);
                let got = components(&values, n, -0.5, min_voxels);
                let got_voxels: Vec<Vec<usize>> = got.iter().map(|r| r.voxels.clone()).collect();
                assert_eq!(got_voxels, want, "round {round} n {n} min {min_voxels}");
                for r in &got {
                    let again = Region::from_voxels(r.voxels.clone(), n);
                    assert_eq!((r.min, r.max), (again.min, again.max));
                    let lo: Vec<[usize; 3]> = r.voxels.iter().map(|&v| unflatten(v, n)).collect();
                    for k in 0..3 {
                        assert_eq!(r.min[k], lo.iter().map(|c| c[k]).min().unwrap());
                        assert_eq!(r.max[k], lo.iter().map(|c| c[k]).max().unwrap());
                    }
                }
            }
        }
    }

    /// Random grids masked a random share at a time: the running least value
    /// is the fold over the grid after every masking, bit for bit, down to
    /// the grids with only non-negative values (and none) left.
    #[test]
    fn least_value_is_the_fold() {
        let mut state = 17u64;
        let mut next = || crate::testing::lcg(&mut state);
        for round in 0..40 {
            let len = 1 + (next() * 300.0) as usize;
            let mut values: Vec<f32> = (0..len)
                .map(|_| match (next() * 6.0) as u32 {
                    0 => f32::NAN,
                    1 => -0.0,
                    2 => 0.0,
                    3 => -((next() * 4.0).floor() as f32), // ties
                    _ => (next() - 0.6) as f32,
                })
                .collect();
            let mut least = LeastValue::new(&values);
            loop {
                let want = values
                    .iter()
                    .filter(|v| !v.is_nan())
                    .fold(f32::INFINITY, |m, v| m.min(*v));
                assert_eq!(least.get(&values).to_bits(), want.to_bits(), "round {round}");
                if values.iter().all(|v| v.is_nan()) {
                    break;
                }
                let share = next();
                for v in values.iter_mut() {
                    if next() < share {
                        *v = f32::NAN;
                    }
                }
            }
        }
    }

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
