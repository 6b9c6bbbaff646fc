//! `FitOptions::min_fit_voxels`: regions below it are masked without a fit.

use prim::fit::{fit, FitOptions};
use prim::sdf::{Normalization, Tsdf};

/// A 40³ grid over [−1, 1]³ of the union of two spheres (centre, radius),
/// and the number of voxels inside each.
fn two_spheres(spheres: [([f64; 3], f64); 2]) -> (Tsdf, [usize; 2]) {
    let n = 40;
    let h = 2.0 / (n - 1) as f64;
    let trunc = 1.2 * h;
    let mut values = Vec::new();
    let mut inside = [0usize; 2];
    for ix in 0..n {
        for iy in 0..n {
            for iz in 0..n {
                let p = [ix, iy, iz].map(|i| -1.0 + i as f64 * h);
                let d = spheres.map(|(c, r)| {
                    let q = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt() - r
                });
                for k in 0..2 {
                    inside[k] += usize::from(d[k] < 0.0);
                }
                values.push(d[0].min(d[1]).clamp(-trunc, trunc) as f32);
            }
        }
    }
    let grid = Tsdf::new(n, -1.0, 1.0, trunc, Normalization::IDENTITY, values).expect("a valid grid");
    (grid, inside)
}

fn near(p: [f32; 3], c: [f64; 3], tol: f64) -> bool {
    (0..3).all(|k| (f64::from(p[k]) - c[k]).abs() < tol)
}

#[test]
fn regions_below_the_bound_get_no_primitive() {
    let big = ([-0.35, 0.0, 0.0], 0.45);
    let small = ([0.6, 0.3, 0.2], 0.15);
    let (grid, inside) = two_spheres([big, small]);
    assert!(inside[1] < inside[0] / 4, "{inside:?}");
    let plain = fit(&grid, &FitOptions::DEFAULT).expect("the fit runs");
    // 0 (the default) fits every region.
    let zero = fit(
        &grid,
        &FitOptions::DEFAULT
            .with_setting("min_fit_voxels", "0")
            .expect("a setting"),
    )
    .expect("the fit runs");
    assert_eq!(format!("{:?}", plain.primitives), format!("{:?}", zero.primitives));
    assert!(plain.report.rounds.iter().all(|r| r.skipped == 0));
    assert!(plain.primitives.iter().any(|p| near(p.translation(), small.0, 0.1)));
    // Every region of the small sphere has fewer voxels than its inside.
    let bound = (inside[1] + 1).to_string();
    let opts = FitOptions::DEFAULT
        .with_setting("min_fit_voxels", &bound)
        .expect("a setting");
    let skipped = fit(&grid, &opts).expect("the fit runs");
    assert!(skipped.report.rounds.iter().any(|r| r.skipped > 0));
    assert!(!skipped.primitives.is_empty());
    assert!(skipped.primitives.iter().all(|p| !near(p.translation(), small.0, 0.1)));
    assert!(skipped.primitives.iter().any(|p| near(p.translation(), big.0, 0.1)));
    // A bound above every region fits nothing.
    let all = FitOptions::DEFAULT
        .with_setting("min_fit_voxels", "1000000")
        .expect("a setting");
    let none = fit(&grid, &all).expect("the fit runs");
    assert!(none.primitives.is_empty());
    assert!(none.report.rounds.iter().all(|r| r.regions.is_empty()));
}
