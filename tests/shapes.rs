//! The nine shapes' closed forms (spec §5): volumes against Monte Carlo with
//! the gauge test and against textbook values, gradients against finite
//! differences, polar forms on the surface, classification.

use prim::model::{
    beta, meridian_integral, superellipse, superellipse_area, Combine, ExponentClass, PrimType, Primitive,
};
use proptest::prelude::*;

/// A small deterministic generator (xorshift64*), so Monte Carlo runs are reproducible.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn pick(class: ExponentClass, t: f32) -> f32 {
    match class {
        ExponentClass::Low => 0.01 + 0.48 * t,
        ExponentClass::Mid => 0.5 + 1.5 * t,
        ExponentClass::High => 2.01 + 5.99 * t,
    }
}

fn make(kind: PrimType, size: [f32; 3], t: [f32; 2]) -> Primitive {
    let eps = match kind.classes() {
        None => [0.05 + 7.9 * t[0], 0.05 + 7.9 * t[1]],
        Some((c1, c2)) => [pick(c1, t[0]), pick(c2, t[1])],
    };
    Primitive::new(kind, size, eps, [0.3, -0.2, 0.5], [0.4, -0.3, 1.2]).unwrap()
}

#[test]
fn textbook_values() {
    let pi = std::f64::consts::PI;
    assert!((superellipse_area(1.0) - pi).abs() < 1e-12);
    assert!((superellipse_area(2.0) - 2.0).abs() < 1e-12);
    assert!((meridian_integral(1.0) - 4.0 / 3.0).abs() < 1e-12);
    assert!((beta(2.0, 3.0) - 1.0 / 12.0).abs() < 1e-12);
    let vol = |kind, eps: [f32; 2]| {
        Primitive::new(kind, [1.0, 2.0, 3.0], eps, [0.0; 3], [0.0; 3])
            .unwrap()
            .volume()
    };
    let abc = 6.0;
    assert!((vol(PrimType::Cuboid, [0.1, 0.2]) - 8.0 * abc).abs() < 1e-9);
    assert!((vol(PrimType::Superellipsoid, [1.0, 1.0]) - 4.0 / 3.0 * pi * abc).abs() < 1e-9);
    assert!((vol(PrimType::SuperellipticCylinder, [0.1, 1.0]) - 2.0 * pi * abc).abs() < 1e-9);
    // Rhombus prism: area 2ab, height 2c.
    assert!((vol(PrimType::SuperellipticCylinder, [0.1, 2.0]) - 4.0 * abc).abs() < 1e-9);
    // Rectangular bipyramid at ε1 = 2: two pyramids of base 4ab, height c.
    assert!((vol(PrimType::RectangularDome, [2.0, 0.1]) - 8.0 / 3.0 * abc).abs() < 1e-9);
    // Octahedron (ε1 = ε2 = 2): 4/3·abc.
    assert!((vol(PrimType::Superellipsoid, [2.0, 2.0]) - 4.0 / 3.0 * abc).abs() < 1e-9);
}

// The raw superquadric's volume is the classical
// 2abc·ε1·ε2·B(ε1/2 + 1, ε1)·B(ε2/2, ε2/2).
#[test]
fn raw_superquadric_classical_formula() {
    for &(e1, e2) in &[(0.1f32, 0.3f32), (1.0, 1.0), (1.7, 0.4), (3.0, 6.0), (8.0, 0.01)] {
        let p = Primitive::new(PrimType::Superquadric, [0.5, 1.5, 2.0], [e1, e2], [0.0; 3], [0.0; 3]).unwrap();
        let (e1, e2) = (e1 as f64, e2 as f64);
        let classical = 2.0 * 1.5 * e1 * e2 * beta(e1 / 2.0 + 1.0, e1) * beta(e2 / 2.0, e2 / 2.0);
        assert!(
            (p.volume() / classical - 1.0).abs() < 1e-10,
            "{e1} {e2}: {} vs {classical}",
            p.volume()
        );
    }
}

// Closed-form volume vs Monte Carlo with the world gauge test, every type.
#[test]
fn volume_matches_monte_carlo() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for kind in PrimType::ALL {
        for t in [[0.2f32, 0.7f32], [0.9, 0.1]] {
            let p = make(kind, [0.6, 1.0, 0.8], t);
            let exact = p.volume();
            // Sample the world box that contains the rotated primitive.
            let r = (0.6f64 * 0.6 + 1.0 + 0.64).sqrt();
            let t0 = p.translation().map(|c| c as f64);
            let n = 400_000;
            let mut inside = 0u64;
            for _ in 0..n {
                let q = [0, 1, 2].map(|k| t0[k] + r * (2.0 * rng.next() - 1.0));
                if p.contains(q) {
                    inside += 1;
                }
            }
            let box_vol = (2.0 * r).powi(3);
            let frac = inside as f64 / n as f64;
            let estimate = frac * box_vol;
            let sigma = (frac * (1.0 - frac) / n as f64).sqrt() * box_vol;
            assert!(
                (estimate - exact).abs() < 4.0 * sigma + 1e-9,
                "{kind} {:?}: Monte Carlo {estimate} ± {sigma}, closed form {exact}",
                p.eps()
            );
        }
    }
}

fn arb_primitive() -> impl Strategy<Value = Primitive> {
    (
        0u8..10,
        prop::array::uniform3(0.2f32..2.0),
        prop::array::uniform2(0.0f32..=1.0),
    )
        .prop_map(|(c, s, t)| {
            let kind = PrimType::from_code(c).unwrap();
            let eps = match kind.classes() {
                None => [0.3 + 3.0 * t[0], 0.3 + 3.0 * t[1]],
                Some((c1, c2)) => [pick(c1, t[0]), pick(c2, t[1])],
            };
            Primitive::new(kind, s, eps, [0.0; 3], [0.0; 3]).unwrap()
        })
}

proptest! {
    // The analytic gradient of the signed radial distance matches central
    // differences wherever the function is smooth enough to difference.
    #[test]
    fn radial_distance_gradient(p in arb_primitive(), q in prop::array::uniform3(-2.0f64..2.0)) {
        let smooth = match p.kind().classes() {
            None => true,
            Some((c1, c2)) => c1 != ExponentClass::Low && c2 != ExponentClass::Low,
        };
        let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        prop_assume!(smooth && norm > 0.1);
        // Stay away from the axes, where star gauges are not differentiable.
        prop_assume!(q.iter().all(|c| c.abs() > 0.05));
        let g = p.radial_distance_gradient_local(q);
        let h = 1e-6;
        for k in 0..3 {
            let mut a = q;
            let mut b = q;
            a[k] += h;
            b[k] -= h;
            let fd = (p.radial_distance_local(a) - p.radial_distance_local(b)) / (2.0 * h);
            prop_assert!((fd - g[k]).abs() < 1e-4 * (1.0 + fd.abs()), "{:?} at {:?}: d/dx{} {} vs {}", p, q, k, g[k], fd);
        }
    }

    // The polar form lands on the surface: g = 1.
    #[test]
    fn polar_points_on_surface(p in arb_primitive(), omega in -3.2f64..3.2, eta in -1.57f64..1.57) {
        let rules = p.gauge_rules();
        let u = rules.polar_point(omega, eta);
        let g = rules.eval(u);
        prop_assert!((g - 1.0).abs() < 1e-9, "{:?}: g = {} at ({}, {})", p, g, omega, eta);
        prop_assert!((rules.profile_radius(omega) * rules.profile.eval(omega.cos(), omega.sin()) - 1.0).abs() < 1e-12);
    }

    // The world gradient is the local one rotated, and ∇g·p = g (degree-1 homogeneity).
    #[test]
    fn gauge_gradient_euler_identity(p in arb_primitive(), q in prop::array::uniform3(-2.0f64..2.0)) {
        prop_assume!(q.iter().all(|c| c.abs() > 0.01));
        let g = p.gauge_local(q);
        let d = p.gauge_gradient_local(q);
        let euler = d[0] * q[0] + d[1] * q[1] + d[2] * q[2];
        prop_assert!((euler - g).abs() < 1e-9 * (1.0 + g), "{:?}: ∇g·p = {} vs g = {}", p, euler, g);
    }

    // spec §5: the fused value-and-gradient of the gauge equals the separate
    // evaluations, including on the axes (n = 0) and for every class.
    #[test]
    fn gauge_eval_gradient_is_eval_and_gradient(p in arb_primitive(), q in prop::array::uniform3(-2.0f64..2.0), axis in 0usize..4) {
        let mut u = q;
        if axis < 3 {
            u[axis] = 0.0;
        }
        let rules = p.gauge_rules();
        let (g, d) = rules.eval_gradient(u);
        let g0 = rules.eval(u);
        let d0 = rules.gradient(u);
        prop_assert!((g - g0).abs() <= 1e-12 * (1.0 + g0), "{:?} at {:?}: g {} vs {}", p, u, g, g0);
        for k in 0..3 {
            prop_assert!((d[k] - d0[k]).abs() <= 1e-9 * (1.0 + d0[k].abs()), "{:?} at {:?}: ∂{} {} vs {}", p, u, k, d[k], d0[k]);
        }
    }

    // spec §5.1: ∂S/∂ε of the superellipse, in the entropy form, agrees with
    // a central difference of the value.
    #[test]
    fn superellipse_eps_derivative_matches_central_differences(
        x in -2.0f64..2.0, y in -2.0f64..2.0, eps in 0.05f64..6.0, on_axis in 0usize..4,
    ) {
        let y = if on_axis == 0 { 0.0 } else { y };
        let (f, _, de) = Combine::Super(eps).eval_gradient_eps(x, y);
        prop_assert!((f - superellipse(x, y, eps)).abs() <= 1e-12 * (1.0 + f));
        let h = 1e-6 * eps;
        let fd = (superellipse(x, y, eps + h) - superellipse(x, y, eps - h)) / (2.0 * h);
        prop_assert!((de - fd).abs() <= 1e-5 * (1.0 + fd.abs()), "({x}, {y}; {eps}): {de} vs {fd}");
        prop_assert_eq!(Combine::Max.eval_gradient_eps(x, y).2, 0.0);
    }

    // Classification: the type of (ε1, ε2) has both exponents in its intervals.
    #[test]
    fn classify_matches_intervals(e1 in 0.001f32..8.0, e2 in 0.001f32..8.0) {
        let t = PrimType::classify(e1, e2);
        let (c1, c2) = t.classes().unwrap();
        prop_assert!(c1.contains(e1) && c2.contains(e2));
        prop_assert!(Primitive::new(t, [1.0; 3], [e1, e2], [0.0; 3], [0.0; 3]).is_ok());
    }
}
