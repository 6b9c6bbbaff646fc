//! Canonical parameters for equal shapes: the exact symmetries of a
//! superquadric (a ↔ b with a quarter turn about z, and the four axis flips)
//! are resolved to one representative. The ε2 dual (45° turn, ε2 → 2 − ε2) is
//! not exact and is decided by residual in the region fit (`em::canonical_dual`).

use super::sq::{matmul, rot_z, Sq};

/// a ≥ b (quarter turn about z when b > a), then among the four proper axis
/// flips the pose with the smallest rotation angle (largest trace).
pub(crate) fn canonical_pose(sq: &Sq) -> Sq {
    let mut s = *sq;
    if s.size[1] > s.size[0] {
        s.r = matmul(&s.r, &rot_z(90.0));
        s.size = [s.size[1], s.size[0], s.size[2]];
    }
    let flips = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]];
    let mut best = (f64::NEG_INFINITY, s.r);
    for f in flips {
        let mut r = s.r;
        for row in r.iter_mut() {
            for (j, v) in row.iter_mut().enumerate() {
                *v *= f[j];
            }
        }
        let trace = r[0][0] + r[1][1] + r[2][2];
        if trace > best.0 + 1e-12 {
            best = (trace, r);
        }
    }
    s.r = best.1;
    s
}
