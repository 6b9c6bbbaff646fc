//! Marching-Primitives / EMS result rows ↔ type-0 primitives (`prim::io::mp`).

use prim::io::{mp_csv, mp_npy, mp_row, parse_mp_csv, parse_mp_npy, read_mp_rows, write_mp_rows, MpRowFormat};
use prim::model::{rotation_matrix, PrimType, Primitive};
use prim::Limits;
use proptest::prelude::*;

/// MATLAB's `eul2rotm(eul)` for eul = [z, y, x] (default "ZYX"), written out
/// independently of our `rotation_matrix` from MPS.m's own element formulas.
fn matlab_eul2rotm(eul: [f64; 3]) -> [[f64; 3]; 3] {
    let (c1, s1) = (eul[0].cos(), eul[0].sin());
    let (c2, s2) = (eul[1].cos(), eul[1].sin());
    let (c3, s3) = (eul[2].cos(), eul[2].sin());
    [
        [c2 * c1, s3 * s2 * c1 - c3 * s1, c3 * s2 * c1 + s3 * s1],
        [c2 * s1, s3 * s2 * s1 + c3 * c1, c3 * s2 * s1 - s3 * c1],
        [-s2, s3 * c2, c3 * c2],
    ]
}

fn row_strategy() -> impl Strategy<Value = [f64; 11]> {
    (
        (0.01f64..2.0, 0.01f64..2.0),
        (0.01f64..1.0, 0.01f64..1.0, 0.01f64..1.0),
        (-3.1f64..3.1, -1.5f64..1.5, -3.1f64..3.1),
        (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
    )
        .prop_map(|((e1, e2), (a, b, c), (rz, ry, rx), (tx, ty, tz))| [e1, e2, a, b, c, rz, ry, rx, tx, ty, tz])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    // rows → primitives → rows, through CSV and .npy: the same f32 values; the
    // rotation equals MATLAB's eul2rotm of the row's (rz, ry, rx).
    #[test]
    fn rows_round_trip(rows in proptest::collection::vec(row_strategy(), 1..6)) {
        let text: String = rows
            .iter()
            .map(|r| r.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",") + "\n")
            .collect();
        let read = parse_mp_csv(&text, &Limits::DEFAULT).unwrap();
        prop_assert!(read.warnings.is_empty());
        prop_assert_eq!(read.primitives.len(), rows.len());
        for (p, r) in read.primitives.iter().zip(&rows) {
            prop_assert_eq!(p.kind(), PrimType::Superquadric);
            let back = mp_row(p);
            for k in 0..11 {
                prop_assert_eq!(back[k], r[k] as f32 as f64);
            }
            let ours = rotation_matrix(p.rotation());
            let theirs = matlab_eul2rotm([r[5] as f32 as f64, r[6] as f32 as f64, r[7] as f32 as f64]);
            for i in 0..3 {
                for j in 0..3 {
                    prop_assert!((ours[i][j] - theirs[i][j]).abs() < 1e-12);
                }
            }
        }
        let again = parse_mp_csv(&mp_csv(&read.primitives), &Limits::DEFAULT).unwrap();
        prop_assert_eq!(&again.primitives, &read.primitives);
        let npy = parse_mp_npy(&mp_npy(&read.primitives), &Limits::DEFAULT).unwrap();
        prop_assert_eq!(&npy.primitives, &read.primitives);
    }
}

#[test]
fn zero_eps_is_clamped_with_a_warning() {
    let text = "eps1,eps2,ax,ay,az,eul_z,eul_y,eul_x,tx,ty,tz\n0,9.5,0.1,0.2,0.3,0,0,0,0,0,0\n";
    let read = parse_mp_csv(text, &Limits::DEFAULT).unwrap();
    assert_eq!(read.primitives[0].eps(), [0.001, 8.0]);
    assert_eq!(read.warnings.len(), 2, "{:?}", read.warnings);
    assert!(read.warnings[0].contains("row 0"));
}

#[test]
fn bad_rows_report_their_line() {
    let err = parse_mp_csv("1,1,0.1,0.1,0.1,0,0,0,0,0,0\n\n1,1,0.1\n", &Limits::DEFAULT).unwrap_err();
    assert_eq!(err.kind_name(), "format");
    assert_eq!(err.position().and_then(|p| p.line), Some(3));
    let err = parse_mp_csv(
        "1,1,0.1,0.1,0.1,0,0,0,0,0,0\n1,1,-0.1,0.1,0.1,0,0,0,0,0,0\n",
        &Limits::DEFAULT,
    )
    .unwrap_err();
    assert_eq!(err.position().and_then(|p| p.line), Some(2));
    assert_eq!(err.position().and_then(|p| p.record), Some(1));
    let err = parse_mp_csv(
        "1,1,0.1,0.1,0.1,0,0,0,0,0,0\nx,1,0.1,0.1,0.1,0,0,0,0,0,0\n",
        &Limits::DEFAULT,
    )
    .unwrap_err();
    assert_eq!(err.position().and_then(|p| p.line), Some(2));
}

#[test]
fn npy_limits_and_truncation() {
    let p = Primitive::new(
        PrimType::Superquadric,
        [0.1, 0.2, 0.3],
        [0.5, 1.5],
        [0.1, 0.2, 0.3],
        [0.3, 0.2, 0.1],
    )
    .unwrap();
    let bytes = mp_npy(&[p, p, p]);
    assert_eq!(
        parse_mp_npy(&bytes, &Limits::DEFAULT).unwrap().primitives,
        vec![p, p, p]
    );
    let few = Limits::DEFAULT.with_max_primitives(2);
    assert_eq!(parse_mp_npy(&bytes, &few).unwrap_err().kind_name(), "limits");
    for cut in [0, 5, 9, 40, bytes.len() - 1] {
        assert!(parse_mp_npy(&bytes[..cut], &Limits::DEFAULT).is_err(), "cut at {cut}");
    }
}

#[test]
fn files_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let p = Primitive::new(
        PrimType::Superquadric,
        [0.1, 0.2, 0.3],
        [0.5, 1.5],
        [0.1, 0.2, 0.3],
        [0.3, 0.2, 0.1],
    )
    .unwrap();
    for name in ["rows.csv", "rows.npy"] {
        let path = dir.path().join(name);
        write_mp_rows(&path, &[p], MpRowFormat::from_path(&path)).unwrap();
        assert_eq!(read_mp_rows(&path, &Limits::DEFAULT).unwrap().primitives, vec![p]);
    }
}
