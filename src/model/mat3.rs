//! 3×3 matrices as row-major `[[f64; 3]; 3]`: the determinant and inverse the
//! readers and the fusion need (poses from files, camera projections).

/// The determinant, by cofactor expansion along the first row.
pub(crate) fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// The inverse (adjugate over determinant), or `None` when the determinant
/// is not finite or below 10⁻¹² in magnitude.
pub(crate) fn inverse3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let det = det3(m);
    if !(det.is_finite() && det.abs() > 1e-12) {
        return None;
    }
    let c = |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    Some([
        [c(1, 1, 2, 2) / det, -c(0, 1, 2, 2) / det, c(0, 1, 1, 2) / det],
        [-c(1, 0, 2, 2) / det, c(0, 0, 2, 2) / det, -c(0, 0, 1, 2) / det],
        [c(1, 0, 2, 1) / det, -c(0, 0, 2, 1) / det, c(0, 0, 1, 1) / det],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_matrix_is_identity() {
        let m = [[2.0, 0.5, -1.0], [0.3, 1.5, 0.2], [-0.7, 0.1, 3.0]];
        let inv = inverse3(&m).unwrap();
        for (i, j) in (0..3).flat_map(|i| (0..3).map(move |j| (i, j))) {
            let e: f64 = (0..3).map(|k| m[i][k] * inv[k][j]).sum();
            assert!((e - f64::from(u8::from(i == j))).abs() < 1e-12, "{i} {j} {e}");
        }
        assert!((det3(&m) - 7.36).abs() < 1e-9, "{}", det3(&m));
        assert_eq!(inverse3(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]), None);
    }
}
