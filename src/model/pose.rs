//! Pose: world = R · diag(a, b, c) · local + T with R = Rz(rz)·Ry(ry)·Rx(rx) (spec §6).

/// A rigid pose (rotation then translation), computed in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation matrix, row-major: `r[i][j]` is row i, column j.
    pub r: [[f64; 3]; 3],
    /// Translation.
    pub t: [f64; 3],
}

/// R = Rz(rz)·Ry(ry)·Rx(rx) for Euler angles `(rx, ry, rz)` in radians (spec §6).
pub fn rotation_matrix(rotation: [f32; 3]) -> [[f64; 3]; 3] {
    let (rx, ry, rz) = (rotation[0] as f64, rotation[1] as f64, rotation[2] as f64);
    let (sx, cx) = rx.sin_cos();
    let (sy, cy) = ry.sin_cos();
    let (sz, cz) = rz.sin_cos();
    [
        [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
        [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
        [-sy, cy * sx, cy * cx],
    ]
}

/// Euler angles `(rx, ry, rz)` with R = Rz·Ry·Rx for a rotation matrix
/// (the inverse of [`rotation_matrix`]; ry in [−π/2, π/2]).
pub fn euler_from_matrix(r: &[[f64; 3]; 3]) -> [f64; 3] {
    let sy = (-r[2][0]).clamp(-1.0, 1.0);
    let ry = sy.asin();
    if sy.abs() < 1.0 - 1e-12 {
        let rx = r[2][1].atan2(r[2][2]);
        let rz = r[1][0].atan2(r[0][0]);
        [rx, ry, rz]
    } else {
        // Gimbal lock: only rz − sign·rx is determined; put it all in rz.
        let rz = (-r[0][1]).atan2(r[1][1]);
        [0.0, ry, rz]
    }
}

impl Pose {
    /// The pose of translation `t` and Euler angles `(rx, ry, rz)`.
    pub fn new(translation: [f32; 3], rotation: [f32; 3]) -> Pose {
        Pose {
            r: rotation_matrix(rotation),
            t: [translation[0] as f64, translation[1] as f64, translation[2] as f64],
        }
    }
    /// Local (rotated, unscaled) coordinates of a world point: Rᵀ(p − T).
    pub fn to_local(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.t[0], p[1] - self.t[1], p[2] - self.t[2]];
        let r = &self.r;
        [
            r[0][0] * d[0] + r[1][0] * d[1] + r[2][0] * d[2],
            r[0][1] * d[0] + r[1][1] * d[1] + r[2][1] * d[2],
            r[0][2] * d[0] + r[1][2] * d[1] + r[2][2] * d[2],
        ]
    }
    /// World coordinates of a local point: R·q + T.
    pub fn to_world(&self, q: [f64; 3]) -> [f64; 3] {
        let r = &self.r;
        [
            r[0][0] * q[0] + r[0][1] * q[1] + r[0][2] * q[2] + self.t[0],
            r[1][0] * q[0] + r[1][1] * q[1] + r[1][2] * q[2] + self.t[1],
            r[2][0] * q[0] + r[2][1] * q[1] + r[2][2] * q[2] + self.t[2],
        ]
    }
    /// Rotates a direction (no translation): R·v.
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.r;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }
}
