//! Tessellation: closed 2-manifold, orientation, exact surface points,
//! volumes against the closed forms, analytic normals, sharp features.

use prim::model::{ExponentClass, PrimType, Primitive};
use prim::tess::{tessellate, MeshBuffers, TessOptions, Tessellator};
use proptest::prelude::*;
use std::collections::HashMap;

/// Checks that a welded mesh is a closed, consistently oriented 2-manifold:
/// every directed edge appears once and its reverse once; no degenerate
/// triangle; the edge graph around each vertex is one fan (Euler's formula
/// for a sphere, V − E + F = 2).
fn check_closed_manifold(mesh: &prim::model::TriMesh) -> Result<(), String> {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
    for (i, t) in mesh.triangles().iter().enumerate() {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            return Err(format!("triangle {i} {t:?} is degenerate"));
        }
        for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *directed.entry(e).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        if n != 1 {
            return Err(format!("directed edge {a}->{b} used {n} times"));
        }
        if directed.get(&(b, a)) != Some(&1) {
            return Err(format!(
                "edge {a}->{b} has no opposite: open or inconsistently oriented"
            ));
        }
    }
    let used: std::collections::HashSet<u32> = mesh.triangles().iter().flatten().copied().collect();
    let (v, e, f) = (
        used.len() as i64,
        directed.len() as i64 / 2,
        mesh.triangle_count() as i64,
    );
    if v - e + f != 2 {
        return Err(format!(
            "Euler characteristic {} (V {v}, E {e}, F {f}), expected 2",
            v - e + f
        ));
    }
    Ok(())
}

/// A representative exponent of each class, spread by `t` ∈ [0, 1].
fn eps_in(class: Option<ExponentClass>, t: f32, lo_raw: f32, hi_raw: f32) -> f32 {
    match class {
        None => lo_raw + t * (hi_raw - lo_raw),
        Some(ExponentClass::Low) => 0.001 + t * 0.498,
        Some(ExponentClass::Mid) => 0.5 + t * 1.5,
        Some(ExponentClass::High) => 2.001 + t * 5.999,
    }
}

fn make(kind: PrimType, size: [f32; 3], t: [f32; 2], translation: [f32; 3], rotation: [f32; 3]) -> Primitive {
    let (c1, c2) = match kind.classes() {
        Some((a, b)) => (Some(a), Some(b)),
        None => (None, None),
    };
    let eps = [eps_in(c1, t[0], 0.001, 8.0), eps_in(c2, t[1], 0.001, 8.0)];
    Primitive::new(kind, size, eps, translation, rotation).unwrap()
}

fn arb_primitive() -> impl Strategy<Value = Primitive> {
    (
        0u8..10,
        prop::array::uniform3(0.1f32..2.0),
        prop::array::uniform2(0.0f32..=1.0),
        prop::array::uniform3(-3.0f32..3.0),
        prop::array::uniform3(-3.2f32..3.2),
    )
        .prop_map(|(code, size, t, tr, rot)| make(PrimType::from_code(code).unwrap(), size, t, tr, rot))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn closed_oriented_manifold(p in arb_primitive()) {
        let mesh = tessellate(&p, &TessOptions::DEFAULT).unwrap();
        if let Err(e) = check_closed_manifold(&mesh) {
            prop_assert!(false, "{:?}: {}", p, e);
        }
        prop_assert!(mesh.signed_volume() > 0.0, "{:?}: inward orientation", p);
    }

    #[test]
    fn volume_within_one_percent(p in arb_primitive()) {
        let mesh = tessellate(&p, &TessOptions::DEFAULT).unwrap();
        let exact = p.volume();
        let v = mesh.signed_volume();
        prop_assert!((v - exact).abs() < 0.01 * exact, "{:?}: volume {} vs {}", p, v, exact);
    }
}

fn raw(p: &Primitive, options: &TessOptions) -> MeshBuffers {
    let mut out = MeshBuffers::new();
    Tessellator::new().tessellate_all(&[*p], options, &mut out).unwrap();
    out
}

fn unposed(p: &Primitive) -> Primitive {
    Primitive::new(p.kind(), p.size(), p.eps(), [0.0; 3], [0.0; 3]).unwrap()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = dot(v, v).sqrt();
    v.map(|c| c / l)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    // Every vertex lies on the surface: |g − 1| < 1e-5 in the local frame.
    #[test]
    fn vertices_on_surface(p in arb_primitive()) {
        let local = unposed(&p);
        let out = raw(&local, &TessOptions::DEFAULT);
        for (i, q) in out.positions.iter().enumerate() {
            let g = local.gauge_local(q.map(|c| c as f64));
            prop_assert!((g - 1.0).abs() < 1e-5, "{:?}: vertex {} {:?} has g = {}", p, i, q, g);
        }
    }

    // Normals are unit, point outward (n·p ≥ 0 for a star-shaped gauge,
    // since ∇g·p = g = 1), and equal the analytic gradient wherever the
    // vertex is not split.
    #[test]
    fn normals_outward_and_analytic(p in arb_primitive()) {
        let out = raw(&p, &TessOptions::DEFAULT);
        let pose = p.pose();
        // The analytic comparison is made in the local frame, where vertex
        // positions are not perturbed by the pose's rounding.
        let local_out = raw(&unposed(&p), &TessOptions::DEFAULT);
        let mut copies: HashMap<[u32; 3], usize> = HashMap::new();
        for q in &local_out.positions {
            *copies.entry(q.map(f32::to_bits)).or_default() += 1;
        }
        for (q, n) in out.positions.iter().zip(&out.normals) {
            let n64 = n.map(|c| c as f64);
            prop_assert!((dot(n64, n64).sqrt() - 1.0).abs() < 1e-6, "normal {:?} not unit", n);
            let local = pose.to_local(q.map(|c| c as f64));
            let nl = unit(pose.to_local([n64[0] + pose.t[0], n64[1] + pose.t[1], n64[2] + pose.t[2]]));
            prop_assert!(dot(nl, unit(local)) > -1e-4, "{:?}: inward normal {:?} at {:?}", p, n, q);
        }
        for (q, n) in local_out.positions.iter().zip(&local_out.normals) {
            if copies[&q.map(f32::to_bits)] == 1 {
                let q = q.map(|c| c as f64);
                let g = unit(p.gauge_gradient_local(q));
                let n = n.map(|c| c as f64);
                prop_assert!(dot(g, n) > 0.999, "{:?}: normal {:?} vs gradient {:?} at {:?}", p, n, g, q);
            }
        }
    }

    // The volume converges to the closed form as the resolution grows (in
    // the local frame, so f32 rounding far from the origin sets no floor).
    #[test]
    fn volume_converges(p in arb_primitive()) {
        let p = unposed(&p);
        let exact = p.volume();
        let err = |n: u32| {
            let m = tessellate(&p, &TessOptions::DEFAULT.with_segments(n)).unwrap();
            (m.signed_volume() / exact - 1.0).abs()
        };
        let (coarse, fine) = (err(16), err(128));
        // Not strictly monotone: the error changes sign with the resolution
        // for cusped shapes, and a coarse mesh can cancel to near zero by
        // chance (a round star with ε2 = 6.7: 3.5e-6 at 16 segments, 5.8e-5
        // at 128; 2.6e-5 and 1.2e-4 for ε2 = 5.1). Below 1e-3 either is converged.
        prop_assert!(fine <= coarse.max(1e-3), "{:?}: error {} at 16 segments, {} at 128", p, coarse, fine);
        prop_assert!(fine < 2.5e-3, "{:?}: error {} at 128 segments", p, fine);
    }
}

// Under a tolerance, the triangles stay within it of the surface: every
// triangle centroid is within the tolerance of the surface, by the
// first-order distance |g − 1| / |∇g|, for the convex types.
#[test]
fn tolerance_bounds_chord_error() {
    for kind in [
        PrimType::Superellipsoid,
        PrimType::SuperellipticCylinder,
        PrimType::RectangularDome,
    ] {
        for t in [0.0, 0.5, 1.0] {
            let p = make(kind, [1.0, 0.6, 0.8], [t, t], [0.5, -1.0, 2.0], [0.3, 0.2, 0.1]);
            for tol in [1e-2, 1e-3] {
                let m = tessellate(&p, &TessOptions::DEFAULT.with_tolerance(Some(tol))).unwrap();
                let mut worst: f64 = 0.0;
                for i in 0..m.triangle_count() {
                    let c = m.corners(i);
                    let centroid = [0, 1, 2].map(|k| (c[0][k] + c[1][k] + c[2][k]) / 3.0);
                    let q = p.pose().to_local(centroid);
                    let g = p.gauge_local(q);
                    let d = (g - 1.0).abs() / dot(p.gauge_gradient_local(q), p.gauge_gradient_local(q)).sqrt();
                    worst = worst.max(d);
                }
                assert!(worst <= tol, "{p:?} at tolerance {tol}: chord error {worst}");
                let coarse = tessellate(&p, &TessOptions::DEFAULT.with_tolerance(Some(tol * 10.0))).unwrap();
                assert!(coarse.triangle_count() <= m.triangle_count());
            }
        }
    }
}

// Vertices lie exactly on the sharp features: rectangle corners (u = ±1,
// v = ±1) and prism rims (w = ±1).
#[test]
fn vertices_on_sharp_features() {
    let has = |m: &prim::model::TriMesh, q: [f32; 3]| m.positions().contains(&q);
    let dome = make(
        PrimType::RectangularDome,
        [1.0, 2.0, 0.5],
        [0.3, 0.2],
        [0.0; 3],
        [0.0; 3],
    );
    let m = tessellate(&dome, &TessOptions::DEFAULT).unwrap();
    for (x, y) in [(1.0, 2.0), (-1.0, 2.0), (-1.0, -2.0), (1.0, -2.0)] {
        assert!(has(&m, [x, y, 0.0]), "dome corner ({x}, {y}, 0) missing");
    }
    assert!(
        has(&m, [0.0, 0.0, 0.5]) && has(&m, [0.0, 0.0, -0.5]),
        "dome apexes missing"
    );
    let cyl = make(
        PrimType::SuperellipticCylinder,
        [1.0, 2.0, 0.5],
        [0.0, 0.3],
        [0.0; 3],
        [0.0; 3],
    );
    let m = tessellate(&cyl, &TessOptions::DEFAULT).unwrap();
    for z in [0.5, -0.5] {
        for (x, y) in [(1.0, 0.0), (0.0, 2.0), (-1.0, 0.0), (0.0, -2.0)] {
            assert!(has(&m, [x, y, z]), "cylinder rim point ({x}, {y}, {z}) missing");
        }
    }
    // A cuboid's vertices are its 8 corners.
    let cube = make(PrimType::Cuboid, [1.0, 2.0, 3.0], [0.0, 0.0], [0.0; 3], [0.0; 3]);
    let m = tessellate(&cube, &TessOptions::DEFAULT).unwrap();
    for q in m.positions() {
        assert_eq!(q.map(f32::abs), [1.0, 2.0, 3.0]);
    }
}

// Straight pieces get one segment and no vertex clustering: the samples of
// a near-rectangular raw superquadric are spread along its sides.
#[test]
fn no_clustering_at_extreme_exponents() {
    for eps in [0.001f32, 8.0] {
        let p = Primitive::new(PrimType::Superquadric, [1.0; 3], [1.0, eps], [0.0; 3], [0.0; 3]).unwrap();
        let out = raw(&p, &TessOptions::DEFAULT);
        // The equator ring: vertices with z = 0.
        let mut ring: Vec<[f32; 3]> = out.positions.iter().copied().filter(|q| q[2] == 0.0).collect();
        ring.sort_by(|a, b| a[1].atan2(a[0]).total_cmp(&b[1].atan2(b[0])));
        ring.dedup();
        let n = ring.len();
        let gaps: Vec<f64> = (0..n)
            .map(|i| {
                let (a, b) = (ring[i], ring[(i + 1) % n]);
                ((a[0] - b[0]) as f64).hypot((a[1] - b[1]) as f64)
            })
            .collect();
        let mean = gaps.iter().sum::<f64>() / n as f64;
        let longest = gaps.iter().cloned().fold(0.0, f64::max);
        let shortest = gaps.iter().cloned().fold(f64::INFINITY, f64::min);
        println!("eps {eps}: {n} samples, gaps {shortest}..{longest}, mean {mean}");
        // No gap is far longer than the mean (the sides are sampled) and
        // none is far shorter (no cluster in a corner or at a tip).
        assert!(
            longest < 8.0 * mean && shortest > mean / 20.0,
            "eps {eps}: gaps {shortest}..{longest}, mean {mean}"
        );
    }
}

#[test]
fn options_are_checked() {
    let p = make(PrimType::Superellipsoid, [1.0; 3], [0.5, 0.5], [0.0; 3], [0.0; 3]);
    for bad in [
        TessOptions::DEFAULT.with_segments(0),
        TessOptions::DEFAULT.with_segments(1 << 20),
        TessOptions::DEFAULT.with_tolerance(Some(f64::NAN)),
        TessOptions::DEFAULT.with_tolerance(Some(-1.0)),
        TessOptions::DEFAULT.with_tolerance(Some(0.0)),
    ] {
        let e = tessellate(&p, &bad).unwrap_err();
        assert_eq!(e.kind_name(), "parameter");
    }
}

// A failing sink gets `abort` and the error comes back.
#[test]
fn sink_errors_abort() {
    struct Failing {
        added: usize,
        aborted: bool,
    }
    impl prim::tess::MeshSink for Failing {
        fn begin_primitive(&mut self, _: &str, _: PrimType) -> prim::Result<()> {
            Ok(())
        }
        fn add_vertex(&mut self, _: [f32; 3], _: [f32; 3]) -> prim::Result<u32> {
            self.added += 1;
            if self.added > 10 {
                Err(prim::Error::internal("full"))
            } else {
                Ok(self.added as u32 - 1)
            }
        }
        fn add_triangle(&mut self, _: [u32; 3]) -> prim::Result<()> {
            Ok(())
        }
        fn end_primitive(&mut self) -> prim::Result<()> {
            panic!("end_primitive after a failure")
        }
        fn abort(&mut self) {
            self.aborted = true;
        }
    }
    let p = make(PrimType::Superellipsoid, [1.0; 3], [0.5, 0.5], [0.0; 3], [0.0; 3]);
    let mut sink = Failing {
        added: 0,
        aborted: false,
    };
    let r = Tessellator::new().tessellate_all(&[p], &TessOptions::DEFAULT, &mut sink);
    assert!(r.is_err() && sink.aborted);
    // MeshBuffers drops the partial primitive on abort.
    let mut buffers = MeshBuffers::new();
    use prim::tess::MeshSink;
    buffers.begin_primitive("x", PrimType::Cuboid).unwrap();
    buffers.add_vertex([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    buffers.abort();
    assert!(buffers.positions.is_empty() && buffers.primitives.is_empty());
}

#[test]
fn cuboid_exact() {
    let p = Primitive::new(
        PrimType::Cuboid,
        [0.5, 1.0, 2.0],
        [0.2, 0.3],
        [1.0, 2.0, 3.0],
        [0.3, -0.2, 1.1],
    )
    .unwrap();
    let mut out = MeshBuffers::new();
    Tessellator::new()
        .tessellate_all(&[p], &TessOptions::DEFAULT, &mut out)
        .unwrap();
    assert_eq!(out.triangles.len(), 12);
    assert_eq!(out.positions.len(), 24);
    let mesh = tessellate(&p, &TessOptions::DEFAULT).unwrap();
    assert_eq!(mesh.positions().len(), 8);
    assert_eq!(mesh.triangle_count(), 12);
    assert!((mesh.signed_volume() - 8.0).abs() < 1e-5);
}

// Where a star profile's cusp meets the rim of a near-flat cap (raw
// superquadric, ε1 → 0, ε2 large) the meridian's radial normal underflows
// and the cusp drops its axial part; the normal must still point outward
// (it once fell back to world +z, inward on the bottom cap). Fixed grid of
// sizes and poses, so the case is checked on every run, not by chance.
#[test]
fn normals_outward_where_cusp_meets_flat_cap() {
    let mut inward = Vec::new();
    for e1 in [0.001f32, 0.002, 0.01] {
        for e2 in [7.99f32, 6.0, 4.0, 0.001] {
            for si in 0..5 {
                for ri in 0..8 {
                    let size = [
                        0.1 + 0.4 * si as f32,
                        0.1 + 0.3 * ((si * 3) % 5) as f32,
                        0.1 + 0.45 * ((si * 2) % 5) as f32,
                    ];
                    let rot = [0.4 * ri as f32 - 1.6, 0.7 * ri as f32 - 2.0, 0.3 * ri as f32];
                    let p = Primitive::new(PrimType::Superquadric, size, [e1, e2], [0.5, -1.0, 2.0], rot).unwrap();
                    let out = raw(&p, &TessOptions::DEFAULT);
                    let pose = p.pose();
                    for (q, n) in out.positions.iter().zip(&out.normals) {
                        let n64 = n.map(|c| c as f64);
                        let local = pose.to_local(q.map(|c| c as f64));
                        let nl = unit(pose.to_local([n64[0] + pose.t[0], n64[1] + pose.t[1], n64[2] + pose.t[2]]));
                        if dot(nl, unit(local)) <= -1e-4 {
                            inward.push(format!(
                                "ε {e1} {e2}, size {size:?}, rotation {rot:?}: normal {n:?} at {local:?}"
                            ));
                        }
                    }
                }
            }
        }
    }
    assert!(
        inward.is_empty(),
        "{} inward normals, first: {:?}",
        inward.len(),
        inward.first()
    );
}
