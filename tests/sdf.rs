//! Tests of `prim::sdf`: the winding number against its exact O(n) sum, and
//! (below) the TSDF against analytic shapes.

mod common;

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

// ---------------------------------------------------------------------------
// TSDF against exact signed distances of analytic shapes.

use prim::sdf::{compute_tsdf, read_grid, write_grid, GridFormat, Tsdf, TsdfOptions};
use prim::Limits;

/// A closed cylinder of radius r and half-height hz about the z axis.
fn cylinder(r: f64, hz: f64, slices: usize) -> TriMesh {
    let mut pos = vec![[0.0, 0.0, -hz as f32], [0.0, 0.0, hz as f32]];
    for j in 0..slices {
        let a = 2.0 * std::f64::consts::PI * j as f64 / slices as f64;
        let (x, y) = ((r * a.cos()) as f32, (r * a.sin()) as f32);
        pos.push([x, y, -hz as f32]);
        pos.push([x, y, hz as f32]);
    }
    let mut tris = Vec::new();
    for j in 0..slices {
        let k = (j + 1) % slices;
        let (b0, t0, b1, t1) = (2 + 2 * j as u32, 3 + 2 * j as u32, 2 + 2 * k as u32, 3 + 2 * k as u32);
        tris.push([b0, b1, t1]);
        tris.push([b0, t1, t0]);
        tris.push([0, b1, b0]);
        tris.push([1, t0, t1]);
    }
    TriMesh::new(pos, tris).unwrap()
}

fn box_sdf(p: [f64; 3], c: [f64; 3], half: [f64; 3]) -> f64 {
    let q: Vec<f64> = (0..3).map(|k| (p[k] - c[k]).abs() - half[k]).collect();
    let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
    outside + q.iter().cloned().fold(f64::NEG_INFINITY, f64::max).min(0.0)
}

fn sphere_sdf(p: [f64; 3], c: [f64; 3], r: f64) -> f64 {
    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt() - r
}

fn cylinder_sdf(p: [f64; 3], r: f64, hz: f64) -> f64 {
    let dr = (p[0] * p[0] + p[1] * p[1]).sqrt() - r;
    let dz = p[2].abs() - hz;
    (dr.max(0.0).powi(2) + dz.max(0.0).powi(2)).sqrt() + dr.max(dz).min(0.0)
}

/// Compares every voxel with the exact SDF (given in input units): the
/// magnitude within `tol_voxels` everywhere, the sign wherever the surface is
/// more than one voxel away.
fn check_tsdf(tsdf: &Tsdf, exact: impl Fn([f64; 3]) -> f64, tol_voxels: f64) {
    let n = tsdf.n();
    let h = tsdf.spacing();
    let t = tsdf.truncation();
    let norm = tsdf.normalization();
    let (mut worst, mut sign_errors, mut band) = (0.0f64, 0, 0);
    for ix in 0..n {
        for iy in 0..n {
            for iz in 0..n {
                let p = tsdf.point(ix, iy, iz);
                let d = exact(norm.inverse(p)) * norm.scale;
                let v = tsdf.get(ix, iy, iz) as f64;
                worst = worst.max((v.abs() - d.abs().min(t)).abs());
                if d.abs() < t {
                    band += 1;
                }
                if d.abs() > h && (v < 0.0) != (d < 0.0) {
                    sign_errors += 1;
                }
            }
        }
    }
    assert!(band > 100, "only {band} voxels in the band");
    assert!(worst < tol_voxels * h, "worst magnitude error {} voxels", worst / h);
    assert_eq!(
        sign_errors, 0,
        "voxels with the wrong sign beyond one voxel of the surface"
    );
}

#[test]
fn tsdf_box_matches_exact_sdf() {
    let (lo, hi) = ([-1.0, 0.5, 2.0], [3.0, 2.0, 3.0]);
    let m = grid_box(lo, hi, 3, false);
    let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(40)).unwrap();
    let c = [1.0, 1.25, 2.5];
    check_tsdf(&tsdf, |p| box_sdf(p, c, [2.0, 0.75, 0.5]), 0.05);
    // The normalization of docs/design.md §5: bbox centred, longest edge 1.6.
    let norm = tsdf.normalization();
    assert_eq!(norm.centre, c);
    assert!((norm.scale - 0.4).abs() < 1e-12);
    assert!((tsdf.truncation() - 1.2 * 2.0 / 39.0).abs() < 1e-12);
}

#[test]
fn tsdf_sphere_matches_exact_sdf() {
    // Fine enough that the chord error (≈ 0.0006 normalized) is far below 0.05 voxel.
    let m = uv_sphere([0.3, -0.1, 0.2], 2.0, 96, 192, false);
    let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(32)).unwrap();
    check_tsdf(&tsdf, |p| sphere_sdf(p, [0.3, -0.1, 0.2], 2.0), 0.05);
}

#[test]
fn tsdf_cylinder_matches_exact_sdf() {
    let m = cylinder(1.0, 0.7, 400);
    let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(32)).unwrap();
    check_tsdf(&tsdf, |p| cylinder_sdf(p, 1.0, 0.7), 0.05);
}

#[test]
fn tsdf_seam_split_sphere_has_right_sign() {
    let m = uv_sphere([0.0; 3], 1.0, 96, 192, true);
    let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(28)).unwrap();
    check_tsdf(&tsdf, |p| sphere_sdf(p, [0.0; 3], 1.0), 0.05);
}

#[test]
fn tsdf_open_box_has_closed_box_sign() {
    // Without its bottom face the box's distances change near the hole, but
    // the sign (winding number ≥ ½) is that of the closed box.
    let m = grid_box([-1.0; 3], [1.0; 3], 2, true);
    let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(30)).unwrap();
    let h = tsdf.spacing();
    let n = tsdf.n();
    let mut wrong = 0;
    for ix in 0..n {
        for iy in 0..n {
            for iz in 0..n {
                let p = tsdf.point(ix, iy, iz);
                let d = box_sdf(p, [0.0; 3], [0.8; 3]);
                if d.abs() > h && (tsdf.get(ix, iy, iz) < 0.0) != (d < 0.0) {
                    wrong += 1;
                }
            }
        }
    }
    assert_eq!(wrong, 0);
}

#[test]
fn tsdf_cube_no_bottom_from_corpus() {
    let root = common::corpus();
    let read = prim::io::read_mesh(&root.join("obj/cube_no_bottom.obj"), &Default::default()).unwrap();
    let tsdf = compute_tsdf(&read.mesh, &TsdfOptions::DEFAULT.with_resolution(24)).unwrap();
    let c = tsdf.n() / 2;
    // The centre and every voxel well inside are negative, the corners positive.
    assert!(tsdf.get(c, c, c) < 0.0);
    let inside = tsdf.values().iter().filter(|&&v| v < 0.0).count();
    // The box fills (1.6/2)³ of [−1, 1]³: about (0.8·23)³ ≈ 6,200 voxels, minus the band.
    assert!((3000..8000).contains(&inside), "{inside} voxels inside");
    assert!(tsdf.get(0, 0, 0) > 0.0 && tsdf.get(23, 23, 23) > 0.0);
}

#[test]
fn tsdf_options_reject_bad_values() {
    let m = grid_box([0.0; 3], [1.0; 3], 1, false);
    for o in [
        TsdfOptions::DEFAULT.with_resolution(1),
        TsdfOptions::DEFAULT.with_truncation_voxels(0.0),
        TsdfOptions::DEFAULT.with_truncation_voxels(f64::NAN),
        TsdfOptions::DEFAULT.with_longest_edge(-1.0),
        TsdfOptions::DEFAULT.with_range(1.0, -1.0),
        TsdfOptions::DEFAULT.with_beta(0.0),
    ] {
        assert_eq!(compute_tsdf(&m, &o).unwrap_err().kind_name(), "parameter");
    }
    let tight = TsdfOptions::DEFAULT.with_limits(Limits::DEFAULT.with_max_sdf_voxels(1000));
    assert_eq!(compute_tsdf(&m, &tight).unwrap_err().kind_name(), "limits");
    let empty = TriMesh::new(vec![], vec![]).unwrap();
    assert!(compute_tsdf(&empty, &TsdfOptions::DEFAULT).is_err());
}

#[test]
fn tsdf_is_deterministic_across_thread_counts() {
    let m = uv_sphere([0.0; 3], 1.0, 12, 24, true);
    let o = TsdfOptions::DEFAULT.with_resolution(24);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let a = one.install(|| compute_tsdf(&m, &o).unwrap());
    let b = compute_tsdf(&m, &o).unwrap();
    assert_eq!(a, b);
}

/// Voxels off the surface (|value| > ½ voxel, |w| not within 0.1 of ½)
/// whose TSDF sign differs from the exact winding number's |w| ≥ ½.
fn sign_errors_against_winding(mesh: &TriMesh, tsdf: &Tsdf) -> (usize, usize) {
    let w = WindingNumber::with_beta(mesh, f64::INFINITY).unwrap();
    let (n, h, norm) = (tsdf.n(), tsdf.spacing(), tsdf.normalization());
    let (mut wrong, mut checked) = (0, 0);
    for ix in 0..n {
        for iy in 0..n {
            for iz in 0..n {
                let v = tsdf.get(ix, iy, iz) as f64;
                let wi = w.winding(norm.inverse(tsdf.point(ix, iy, iz))).abs();
                if v.abs() > 0.5 * h && (wi - 0.5).abs() > 0.1 {
                    checked += 1;
                    wrong += ((v < 0.0) != (wi >= 0.5)) as usize;
                }
            }
        }
    }
    (wrong, checked)
}

#[test]
fn tsdf_sign_of_closed_and_open_components_together() {
    // Closed components are signed by ray crossings, the open box by its
    // closing cone's crossings minus the cone's winding number, an
    // inward-wound closed box (w = −1) is still solid: the sum must be the
    // winding number of the whole mesh.
    let mut m = uv_sphere([-1.2, 0.0, 0.0], 0.7, 24, 48, false);
    m.append(&grid_box([0.2, -0.6, -0.6], [1.4, 0.6, 0.6], 3, true))
        .unwrap();
    let inward = grid_box([-0.4, 0.9, -0.3], [0.2, 1.5, 0.3], 2, false);
    let flipped = TriMesh::new(
        inward.positions().to_vec(),
        inward.triangles().iter().map(|t| [t[0], t[2], t[1]]).collect(),
    )
    .unwrap();
    m.append(&flipped).unwrap();
    // And a soup of loose triangles (more boundary edges than triangles:
    // summed by the winding number as they are, not closed by a cone).
    let soup: Vec<[f32; 3]> = (0..30)
        .flat_map(|i| {
            let x = -1.6 + 0.1 * i as f32;
            [[x, -1.2, -0.5], [x + 0.08, -1.2, -0.5], [x, -1.0, 0.4]]
        })
        .collect();
    m.append(&TriMesh::new(soup, (0..30).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect()).unwrap())
        .unwrap();
    let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(36)).unwrap();
    let (wrong, checked) = sign_errors_against_winding(&m, &tsdf);
    assert!(checked > 30_000, "{checked}");
    assert_eq!(wrong, 0, "of {checked}");
    let inside = tsdf.values().iter().filter(|&&v| v < 0.0).count();
    assert!(inside > 2_000, "{inside}");
}

// ---------------------------------------------------------------------------
// Invariance: the normalized grid does not care where the mesh is, how big it
// is, or (for a sphere) how it is turned.

fn transformed(m: &TriMesh, rot: [f64; 3], scale: f64, t: [f64; 3]) -> TriMesh {
    let r = prim::model::rotation_matrix(rot.map(|a| a as f32));
    let mut out = m.clone();
    out.map_positions(|p| {
        let q = [0, 1, 2].map(|i| (0..3).map(|j| r[i][j] * p[j]).sum::<f64>());
        [0, 1, 2].map(|k| q[k] * scale + t[k])
    });
    out
}

fn max_diff(a: &Tsdf, b: &Tsdf) -> f64 {
    a.values()
        .iter()
        .zip(b.values())
        .map(|(x, y)| (x - y).abs() as f64)
        .fold(0.0, f64::max)
}

use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    #[test]
    fn tsdf_invariant_under_translation_and_scale(
        t in prop::array::uniform3(-50.0f64..50.0),
        s in 0.05f64..20.0,
    ) {
        // An asymmetric shape: an open box, so a mistake in any axis shows.
        let m = grid_box([0.0, 0.0, 0.0], [1.0, 0.6, 0.3], 3, true);
        let o = TsdfOptions::DEFAULT.with_resolution(20);
        let a = compute_tsdf(&m, &o).unwrap();
        let b = compute_tsdf(&transformed(&m, [0.0; 3], s, t), &o).unwrap();
        // f32 vertex rounding at |t| ≤ 50 is ~4e-6 input units, far below 0.01 voxel.
        prop_assert!(max_diff(&a, &b) < 0.01 * a.spacing(), "max diff {}", max_diff(&a, &b));
    }

    /// Closed meshes at any orientation and offset (so rows pass through
    /// edges and vertices in every way) get the winding number's sign.
    #[test]
    fn tsdf_sign_of_a_turned_closed_mesh_is_the_winding_numbers(
        rot in prop::array::uniform3(-3.2f64..3.2),
        t in prop::array::uniform3(-0.5f64..0.5),
    ) {
        let mut m = grid_box([-0.5, -0.3, -0.2], [0.5, 0.3, 0.2], 2, false);
        m.append(&uv_sphere([0.6, 0.2, 0.1], 0.35, 12, 24, false)).unwrap();
        let m = transformed(&m, rot, 1.0, t);
        let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(24)).unwrap();
        let (wrong, checked) = sign_errors_against_winding(&m, &tsdf);
        prop_assert!(checked > 5_000, "{}", checked);
        prop_assert_eq!(wrong, 0);
    }

    #[test]
    fn tsdf_sphere_invariant_under_rotation(rot in prop::array::uniform3(-3.2f64..3.2)) {
        let m = uv_sphere([0.0; 3], 1.0, 48, 96, false);
        let o = TsdfOptions::DEFAULT.with_resolution(20);
        let a = compute_tsdf(&m, &o).unwrap();
        let b = compute_tsdf(&transformed(&m, rot, 1.0, [0.0; 3]), &o).unwrap();
        // The polygon's chord error (≈ 0.0004 normalized) plus its bbox change.
        prop_assert!(max_diff(&a, &b) < 0.05 * a.spacing(), "max diff {}", max_diff(&a, &b) / a.spacing());
    }
}

// ---------------------------------------------------------------------------
// Grid files.

#[test]
fn grid_files_round_trip() {
    let m = grid_box([-1.0, 0.0, 0.0], [1.0, 0.5, 0.25], 2, false);
    let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(12)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("GRID.npy");
    write_grid(&npy, &tsdf, GridFormat::Npy).unwrap();
    assert_eq!(read_grid(&npy, &Limits::DEFAULT).unwrap(), tsdf);
    let bytes = std::fs::read(&npy).unwrap();
    assert!(bytes.starts_with(b"\x93NUMPY\x01\x00"));
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + hlen) % 64, 0);
    assert_eq!(bytes.len(), 10 + hlen + 4 * 12 * 12 * 12);
    // The data are [ix][iy][iz] with z fastest.
    let at = |i: usize| f32::from_le_bytes(bytes[10 + hlen + 4 * i..14 + hlen + 4 * i].try_into().unwrap());
    assert_eq!(at((3 * 12 + 5) * 12 + 7), tsdf.get(3, 5, 7));
    let side: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("GRID.json")).unwrap()).unwrap();
    assert_eq!(side["grid"]["n"], 12);
    assert_eq!(side["normalization"]["scale"], tsdf.normalization().scale);

    // Marching-Primitives CSV: N, six range values, samples with x fastest.
    let csv = dir.path().join("grid.csv");
    write_grid(&csv, &tsdf, GridFormat::MpCsv).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 7 + 12 * 12 * 12);
    assert_eq!(lines[..7], ["12", "-1", "1", "-1", "1", "-1", "1"]);
    assert_eq!(lines[7 + 1].parse::<f32>().unwrap(), tsdf.get(1, 0, 0));
    assert_eq!(lines[7 + 12].parse::<f32>().unwrap(), tsdf.get(0, 1, 0));
    let back = read_grid(&csv, &Limits::DEFAULT).unwrap();
    assert_eq!(back.values(), tsdf.values());
    assert_eq!(back.n(), 12);
}

#[test]
fn grid_readers_reject_bad_files() {
    let m = grid_box([0.0; 3], [1.0; 3], 1, false);
    let tsdf = compute_tsdf(&m, &TsdfOptions::DEFAULT.with_resolution(6)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("g.npy");
    write_grid(&npy, &tsdf, GridFormat::Npy).unwrap();
    let good = std::fs::read(&npy).unwrap();
    let side = std::fs::read_to_string(dir.path().join("g.json")).unwrap();
    let err = |bytes: &[u8], side: &str| {
        std::fs::write(&npy, bytes).unwrap();
        std::fs::write(dir.path().join("g.json"), side).unwrap();
        read_grid(&npy, &Limits::DEFAULT).unwrap_err()
    };
    // Truncated data, bad magic, wrong dtype, non-cubic shape.
    assert!(err(&good[..good.len() - 3], &side).position().unwrap().byte.is_some());
    assert_eq!(
        err(&[b"\x93NUMPX", &good[6..]].concat(), &side)
            .position()
            .unwrap()
            .byte,
        Some(0)
    );
    // Replaces text inside the (ASCII) header, keeping the header length.
    let swap = |from: &str, to: &str| {
        let at = good.windows(from.len()).position(|w| w == from.as_bytes()).unwrap();
        let mut b = good.clone();
        let mut to = to.as_bytes().to_vec();
        // Absorb a length change in the header's padding spaces.
        if to.len() > from.len() {
            let extra = to.len() - from.len();
            let pad = b.iter().rposition(|&c| c == b' ').unwrap();
            b.drain(pad + 1 - extra..=pad);
        } else {
            to.resize(from.len(), b' ');
        }
        b.splice(at..at + from.len(), to);
        b
    };
    assert_eq!(err(&swap("<f4", "<i4"), &side).kind_name(), "unsupported");
    assert_eq!(err(&swap("(6, 6, 6)", "(6, 6, 7)"), &side).kind_name(), "format");
    // A shape too large for the limits is refused before allocation.
    assert_eq!(
        err(&swap("(6, 6, 6)", "(9999, 9999, 9999)"), &side).kind_name(),
        "limits"
    );
    // Sidecar fields.
    assert!(err(&good, &side.replace("\"n\": 6", "\"n\": 7"))
        .to_string()
        .contains("grid.n"));
    assert!(
        err(&good, &side.replace("\"truncation\":", "\"truncation\": -1, \"x\":"))
            .to_string()
            .contains("truncation -1")
    );
    assert!(err(&good, "{").position().unwrap().line.is_some());
    std::fs::write(&npy, &good).unwrap();
    std::fs::remove_file(dir.path().join("g.json")).unwrap();
    assert_eq!(read_grid(&npy, &Limits::DEFAULT).unwrap_err().kind_name(), "io");

    // CSV: a bad number names its line; too few samples; a non-cubic range.
    let csv = dir.path().join("g.csv");
    write_grid(&csv, &tsdf, GridFormat::MpCsv).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[20] = "abc".into();
    std::fs::write(&csv, lines.join("\n")).unwrap();
    assert_eq!(
        read_grid(&csv, &Limits::DEFAULT).unwrap_err().position().unwrap().line,
        Some(21)
    );
    std::fs::write(&csv, text.lines().take(100).collect::<Vec<_>>().join("\n")).unwrap();
    assert!(read_grid(&csv, &Limits::DEFAULT).is_err());
    std::fs::write(&csv, text.replacen("-1\n1\n-1", "-1\n1\n-2", 1)).unwrap();
    assert_eq!(
        read_grid(&csv, &Limits::DEFAULT).unwrap_err().kind_name(),
        "unsupported"
    );
}

// ---------------------------------------------------------------------------
// Corpus meshes: the inside of the grid has the mesh's volume.

/// For closed meshes (closed once seam vertices are merged) the signed volume
/// by the divergence theorem is exact whatever the vertex sharing, so the
/// voxels marked inside must add up to it (within the discretization).
#[test]
fn tsdf_inside_volume_matches_mesh_volume_on_corpus() {
    let root = common::corpus();
    let cases = [
        ("obj/spot.obj", 100),
        ("obj/torus.obj", 64),
        ("obj/wingnut.obj", 64),
        ("glb/Duck.glb", 64),
        ("stl/openscad_CSG_ascii.stl", 64),
    ];
    for (path, n) in cases {
        let read = prim::io::read_mesh(&root.join(path), &Default::default()).unwrap();
        let tsdf = compute_tsdf(&read.mesh, &TsdfOptions::DEFAULT.with_resolution(n)).unwrap();
        let s = tsdf.normalization().scale;
        let mesh_volume = read.mesh.signed_volume().abs() * s.powi(3);
        let h = tsdf.spacing();
        let grid_volume = tsdf.values().iter().filter(|&&v| v < 0.0).count() as f64 * h.powi(3);
        // Voxel counting can err only in a shell about the surface; with
        // cancellation the error is a small fraction of area × spacing. Faces
        // lying exactly on a grid plane (the CSG cubes) have w = ½ there and
        // count as inside, a bias of up to half a layer on those faces.
        let area: f64 = (0..read.mesh.triangle_count())
            .map(|i| {
                let [a, b, c] = read.mesh.corners(i);
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .sum::<f64>()
            * s
            * s;
        let shell = (grid_volume - mesh_volume).abs() / (area * h);
        eprintln!("{path}: grid volume {grid_volume:.5} vs mesh {mesh_volume:.5}, error = {shell:.3} × area × h");
        assert!(
            shell < 0.12,
            "{path}: grid volume {grid_volume:.5} vs mesh {mesh_volume:.5} ({shell:.3} × area × h)"
        );
    }
}
