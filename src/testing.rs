//! Helpers shared by the unit tests.

/// A 64-bit LCG (Knuth's MMIX constants) stepping `state`, returning a
/// uniform double in [0, 1): reproducible test inputs without a dependency.
pub(crate) fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// The TSDF of an exact signed distance function on an n³ grid over
/// [−1, 1]³ (identity normalization), truncated at `voxels` grid spacings.
pub(crate) fn grid_from(n: usize, voxels: f64, sdf: impl Fn([f64; 3]) -> f64) -> crate::sdf::Tsdf {
    let h = 2.0 / (n - 1) as f64;
    let trunc = voxels * h;
    let mut values = Vec::with_capacity(n * n * n);
    for ix in 0..n {
        for iy in 0..n {
            for iz in 0..n {
                let p = [ix, iy, iz].map(|i| -1.0 + i as f64 * h);
                values.push(sdf(p).clamp(-trunc, trunc) as f32);
            }
        }
    }
    crate::sdf::Tsdf::new(n, -1.0, 1.0, trunc, crate::sdf::Normalization::IDENTITY, values).unwrap()
}

/// An axis-aligned box as 8 vertices and 12 outward triangles.
pub(crate) fn cube(lo: [f32; 3], hi: [f32; 3]) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let v = (0..8)
        .map(|i| [0, 1, 2].map(|k| if (i >> k) & 1 == 1 { hi[k] } else { lo[k] }))
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    (v, t)
}

/// A part of one component holding `mesh`, as the parts stage makes it,
/// before any stage has given it a grid.
pub(crate) fn part_of(mesh: crate::model::TriMesh) -> crate::import::state::Part {
    crate::import::state::Part {
        bounds: mesh.bounds().unwrap_or(([0.0; 3], [0.0; 3])),
        mesh,
        components: 1,
        thickness: 0.0,
        grid: None,
        shell: None,
        fit: None,
        fallback: false,
        copy: None,
    }
}
