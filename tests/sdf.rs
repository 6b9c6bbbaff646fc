//! Tests of `prim::sdf`: the winding number against its exact O(n) sum, and
//! (below) the TSDF against analytic shapes.

use prim::model::TriMesh;
use prim::sdf::{winding_exact, WindingNumber};

/// A tiny deterministic generator (SplitMix64) so tests need no RNG crate.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// A UV sphere of radius `r` at `c`, outward-oriented. With `seam_split`, the
/// seam meridian's vertices are duplicated (as OBJ/glTF UV seams are), so
/// no triangle shares a vertex across the seam.
fn uv_sphere(c: [f64; 3], r: f64, stacks: usize, slices: usize, seam_split: bool) -> TriMesh {
    let mut pos = Vec::new();
    let cols = if seam_split { slices + 1 } else { slices };
    for i in 0..=stacks {
        let th = std::f64::consts::PI * i as f64 / stacks as f64;
        for j in 0..cols {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / slices as f64;
            pos.push([
                (c[0] + r * th.sin() * ph.cos()) as f32,
                (c[1] + r * th.sin() * ph.sin()) as f32,
                (c[2] + r * th.cos()) as f32,
            ]);
        }
    }
    let idx = |i: usize, j: usize| (i * cols + if seam_split { j } else { j % slices }) as u32;
    let mut tris = Vec::new();
    for i in 0..stacks {
        for j in 0..slices {
            let (a, b, cc, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            if i != 0 {
                tris.push([a, b, d]);
            }
            if i != stacks - 1 {
                tris.push([b, cc, d]);
            }
        }
    }
    TriMesh::new(pos, tris).unwrap()
}

/// An axis-aligned box [lo, hi], outward-oriented, each face split into
/// k×k quads; `open_bottom` drops the z = lo face.
fn grid_box(lo: [f64; 3], hi: [f64; 3], k: usize, open_bottom: bool) -> TriMesh {
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    // (normal axis, side) for each face; u, v axes chosen so (u × v) = outward.
    for axis in 0..3 {
        for side in [0, 1] {
            if open_bottom && axis == 2 && side == 0 {
                continue;
            }
            let (u, v) = if side == 1 {
                ((axis + 1) % 3, (axis + 2) % 3)
            } else {
                ((axis + 2) % 3, (axis + 1) % 3)
            };
            let base = pos.len() as u32;
            for i in 0..=k {
                for j in 0..=k {
                    let mut p = [0.0f64; 3];
                    p[axis] = if side == 1 { hi[axis] } else { lo[axis] };
                    p[u] = lo[u] + (hi[u] - lo[u]) * i as f64 / k as f64;
                    p[v] = lo[v] + (hi[v] - lo[v]) * j as f64 / k as f64;
                    pos.push(p.map(|x| x as f32));
                }
            }
            let id = |i: usize, j: usize| base + (i * (k + 1) + j) as u32;
            for i in 0..k {
                for j in 0..k {
                    tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                    tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
                }
            }
        }
    }
    TriMesh::new(pos, tris).unwrap()
}

/// Worst and mean |fast − exact| over random points in [lo, hi]³.
fn error_against_exact(mesh: &TriMesh, beta: f64, lo: f64, hi: f64, seed: u64) -> (f64, f64) {
    let w = WindingNumber::with_beta(mesh, beta).unwrap();
    let mut rng = Rng(seed);
    let (mut worst, mut sum) = (0.0f64, 0.0);
    let n = 400;
    for _ in 0..n {
        let p = [rng.range(lo, hi), rng.range(lo, hi), rng.range(lo, hi)];
        let e = (w.winding(p) - winding_exact(mesh, p)).abs();
        worst = worst.max(e);
        sum += e;
    }
    (worst, sum / n as f64)
}

// The far-field error of a two-term expansion falls like β⁻³ per node; these
// bounds are what the method promises at each β, measured with margin.
#[test]
fn winding_fast_matches_exact_sphere() {
    let m = uv_sphere([0.1, -0.2, 0.3], 0.8, 24, 48, false);
    let (w2, m2) = error_against_exact(&m, 2.0, -1.5, 1.5, 1);
    assert!(w2 < 0.08 && m2 < 0.02, "β = 2: worst {w2}, mean {m2}");
    let (w6, m6) = error_against_exact(&m, 6.0, -1.5, 1.5, 1);
    assert!(w6 < 0.006 && m6 < 0.002, "β = 6: worst {w6}, mean {m6}");
}

#[test]
fn winding_fast_matches_exact_open_box() {
    let m = grid_box([-0.5; 3], [0.5; 3], 6, true);
    let (w2, m2) = error_against_exact(&m, 2.0, -1.0, 1.0, 2);
    assert!(w2 < 0.03 && m2 < 0.005, "β = 2: worst {w2}, mean {m2}");
    let (w4, _) = error_against_exact(&m, 4.0, -1.0, 1.0, 2);
    assert!(w4 < 0.003, "β = 4: worst {w4}");
}

#[test]
fn winding_infinite_beta_is_exact() {
    let m = uv_sphere([0.0; 3], 1.0, 10, 20, true);
    let w = WindingNumber::with_beta(&m, f64::INFINITY).unwrap();
    let mut rng = Rng(3);
    for _ in 0..100 {
        let p = [rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0)];
        assert!((w.winding(p) - winding_exact(&m, p)).abs() < 1e-12);
    }
    assert!(WindingNumber::with_beta(&m, 0.0).is_err());
    assert!(WindingNumber::with_beta(&m, f64::NAN).is_err());
}

#[test]
fn winding_closed_and_seam_split_sphere_is_indicator() {
    for split in [false, true] {
        let m = uv_sphere([0.0; 3], 1.0, 16, 32, split);
        let w = WindingNumber::new(&m);
        let mut rng = Rng(4);
        for _ in 0..500 {
            let p = [rng.range(-1.6, 1.6), rng.range(-1.6, 1.6), rng.range(-1.6, 1.6)];
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            // The polygonal sphere lies between radius cos(π/16)… and 1.
            if (r - 1.0).abs() < 0.05 {
                continue;
            }
            let expect = if r < 1.0 { 1.0 } else { 0.0 };
            let got = w.winding(p);
            assert!((got - expect).abs() < 0.1, "p = {p:?}, w = {got}");
        }
    }
}

#[test]
fn winding_open_box_interior_above_half() {
    // Without its bottom, the box's inside still has w ≥ 0.5 away from the hole,
    // and points below the hole are outside.
    let m = grid_box([-1.0; 3], [1.0; 3], 4, true);
    let w = WindingNumber::new(&m);
    assert!(w.winding([0.0, 0.0, 0.0]) > 0.5);
    assert!(w.winding([0.0, 0.0, 0.5]) > 0.7);
    assert!(w.winding([0.0, 0.0, -1.5]) < 0.5);
    assert!(w.winding([3.0, 0.0, 0.0]).abs() < 0.05);
}

#[test]
fn winding_empty_mesh_is_zero() {
    let m = TriMesh::new(vec![], vec![]).unwrap();
    assert_eq!(WindingNumber::new(&m).winding([0.0; 3]), 0.0);
}
