//! Tests of the validated model types (spec §4–§6, §8.10–§8.14).

use prim::model::{euler_from_matrix, rotation_matrix, PrimType, Primitive, RawPrimitive};

// spec §5.3: "code = 3·class(ε1) + class(ε2) + 1"
#[test]
fn s5_3_classification_intervals() {
    assert_eq!(PrimType::classify(0.1, 0.1), PrimType::Cuboid);
    assert_eq!(PrimType::classify(0.1, 0.5), PrimType::SuperellipticCylinder);
    assert_eq!(PrimType::classify(0.1, 2.0), PrimType::SuperellipticCylinder);
    assert_eq!(PrimType::classify(0.1, 2.5), PrimType::StarPrism);
    assert_eq!(PrimType::classify(0.5, 0.49), PrimType::RectangularDome);
    assert_eq!(PrimType::classify(1.0, 1.0), PrimType::Superellipsoid);
    assert_eq!(PrimType::classify(2.0, 3.0), PrimType::RoundStar);
    assert_eq!(PrimType::classify(2.01, 0.2), PrimType::PinchedRectangle);
    assert_eq!(PrimType::classify(3.0, 1.0), PrimType::PinchedEllipse);
    assert_eq!(PrimType::classify(3.0, 3.0), PrimType::Star);
    for t in PrimType::ALL {
        assert_eq!(PrimType::from_code(t.code()), Some(t));
        assert_eq!(PrimType::from_name(t.name()), Some(t));
    }
    assert_eq!(PrimType::from_code(10), None);
}

// spec §8.13: exponents must lie in the intervals of the type.
#[test]
fn s8_13_eps_in_type_interval() {
    assert!(Primitive::new(PrimType::Cuboid, [1.0; 3], [0.6, 0.1], [0.0; 3], [0.0; 3]).is_err());
    assert!(Primitive::new(PrimType::Cuboid, [1.0; 3], [0.1, 0.1], [0.0; 3], [0.0; 3]).is_ok());
    assert!(Primitive::new(PrimType::Superquadric, [1.0; 3], [0.1, 1.9], [0.0; 3], [0.0; 3]).is_ok());
}

// spec §8.11: semi-axes positive; §8.10: finite.
#[test]
fn s8_10_s8_11_values() {
    let raw = RawPrimitive {
        type_code: 5,
        size: [1.0, -1.0, f32::NAN],
        eps: [1.0, 1.0],
        translation: [0.0; 3],
        rotation: [0.0, f32::INFINITY, 0.0],
    };
    let f = raw.findings();
    let sections: Vec<_> = f.iter().map(|f| f.section).collect();
    assert_eq!(sections, vec!["§8.10", "§8.10", "§8.11"]);
}

// spec §5: surface g = 1 for every type, on the axis ends.
#[test]
fn s5_gauge_axis_ends() {
    for t in PrimType::ALL {
        let eps = match t.classes() {
            None => [1.3, 0.7],
            Some((c1, c2)) => {
                let pick = |c| match c {
                    prim::model::ExponentClass::Low => 0.2,
                    prim::model::ExponentClass::Mid => 1.0,
                    prim::model::ExponentClass::High => 3.0,
                };
                [pick(c1), pick(c2)]
            }
        };
        let p = Primitive::new(t, [1.0, 2.0, 3.0], eps, [0.5, -1.0, 2.0], [0.3, -0.2, 1.1]).unwrap();
        for local in [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, -3.0]] {
            let world = p.pose().to_world(local);
            assert!((p.gauge_world(world) - 1.0).abs() < 1e-6, "{t}: {local:?}");
            assert!(p.radial_distance_world(world).abs() < 1e-6);
        }
        assert!(p.contains(p.pose().to_world([0.1, 0.1, 0.1])));
    }
    // The cuboid corner is on the surface; the ellipsoid's is outside.
    let c = Primitive::new(PrimType::Cuboid, [1.0; 3], [0.1, 0.1], [0.0; 3], [0.0; 3]).unwrap();
    assert!((c.gauge_local([1.0, 1.0, 1.0]) - 1.0).abs() < 1e-12);
    let e = Primitive::new(PrimType::Superellipsoid, [1.0; 3], [1.0, 1.0], [0.0; 3], [0.0; 3]).unwrap();
    assert!((e.gauge_local([1.0, 1.0, 1.0]) - 3f64.sqrt()).abs() < 1e-12);
}

// spec §6: R = Rz·Ry·Rx and its inverse.
#[test]
fn s6_euler_round_trip() {
    let r = [0.3f32, -0.7, 2.1];
    let m = rotation_matrix(r);
    let back = euler_from_matrix(&m);
    for k in 0..3 {
        assert!((back[k] - r[k] as f64).abs() < 1e-6);
    }
    // Rz(π/2) maps x to y.
    let m = rotation_matrix([0.0, 0.0, std::f32::consts::FRAC_PI_2]);
    assert!((m[1][0] - 1.0).abs() < 1e-6);
}
