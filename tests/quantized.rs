//! spec §7.6.3 through the real binary: a model whose quantization grid the old
//! writer never settled is written with `RECQ` records, validates, and converts
//! back to the same bytes.

use prim::io::{write_model, WriteOptions};
use prim::model::{Model, PrimType, Primitive};
use std::process::Command;

// spec §7.6.3: "so that a file it wrote reads and writes back to the same bytes (§9.3)"; the
// centres span orders of magnitude and one sits where `origin + R` rounds up to an f32.
#[test]
fn s7_6_3_convert_to_quantized_and_back_is_byte_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = tmp.path().join("plain.prim");
    let ps = [
        (PrimType::Superquadric, [0.01; 3], [-6.023351e-5, 0.0, 0.0]),
        (PrimType::Superquadric, [0.01; 3], [9.805507e-5, 0.0, 0.0]),
        (PrimType::Cuboid, [2e-4, 3e-4, 1e-4], [1.5e-5, 7.25e-5, -3.0e-6]),
        (
            PrimType::SuperellipticCylinder,
            [5e-3, 5e-3, 8e-3],
            [4.0e-5, -1.0e-5, 2.0e-5],
        ),
    ];
    let model = Model::new(
        ps.iter()
            .map(|&(kind, size, t)| {
                let eps = match kind {
                    PrimType::Superquadric => [0.001, 0.001],
                    PrimType::Cuboid => [0.1, 0.1],
                    _ => [0.1, 1.0],
                };
                Primitive::new(kind, size, eps, t, [0.3, -1.2, 3.1]).unwrap()
            })
            .collect(),
    );
    write_model(&plain, &model, &WriteOptions::DEFAULT).unwrap();
    let q1 = tmp.path().join("q1.prim");
    let q2 = tmp.path().join("q2.prim");
    let convert = |from: &std::path::Path, to: &std::path::Path, extra: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_prim"));
        c.arg("convert").arg(from).arg(to).args(extra);
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    convert(&plain, &q1, &["--records", "quantized"]);
    convert(&q1, &q2, &[]);
    assert_eq!(std::fs::read(&q1).unwrap(), std::fs::read(&q2).unwrap());
    let v = Command::new(env!("CARGO_BIN_EXE_prim"))
        .arg("validate")
        .arg(&q1)
        .output()
        .unwrap();
    assert_eq!(v.status.code(), Some(0), "{}", String::from_utf8_lossy(&v.stdout));
}
