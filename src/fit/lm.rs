//! A small bounded Levenberg–Marquardt solver for the 11 superquadric
//! parameters.
//!
//! Why our own and not a crate: the problem has exactly 11 parameters, so the
//! normal equations are an 11×11 Cholesky; the rotation lives on a manifold
//! (local increments, see [`super::sq`]); ε, the semi-axes and the centre need
//! box bounds (the `levenberg-marquardt` crate has none, and docs/design.md §9 notes its
//! nalgebra version trap); and we accumulate JᵀJ and Jᵀr chunk by chunk
//! without storing the m×11 Jacobian, in a fixed chunk order so the result is
//! bit-identical whatever the thread count.
//!
//! Bounds: a bounded coordinate sitting at a bound whose gradient pushes it
//! outward is frozen for the step (a simple active set), and the step is then
//! projected onto the box.

use super::sq::{Eval, Levels, Sq, LANES, NPARAM};
use rayon::prelude::*;

/// Residuals per parallel chunk; fixed so the summation order never depends on
/// the thread count.
const CHUNK: usize = 2048;

/// The data of one weighted least-squares problem:
/// rᵢ = √wᵢ·(clip(d(pᵢ), ±trunc) − sᵢ).
pub(crate) struct Data<'a> {
    pub points: &'a [[f64; 3]],
    pub sdf: &'a [f64],
    pub sqrt_w: &'a [f64],
    pub truncation: f64,
    /// Residual distance: radial (MP) or first-order (Taubin).
    pub taubin: bool,
    /// The superquadric's levels in f32 ([`super::FitOptions::single_precision`]).
    pub single: bool,
}

/// Box bounds on the bounded slots of [`Sq::bounded`], indexed by parameter slot.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds {
    pub lo: [f64; NPARAM],
    pub hi: [f64; NPARAM],
}

impl Bounds {
    /// Projects the bounded coordinates of `sq` onto the box.
    pub fn project(&self, sq: &mut Sq) {
        for (k, v) in sq.bounded() {
            let c = v.max(self.lo[k]).min(self.hi[k]);
            sq.set_bounded(k, c);
        }
    }
}

/// Sum of squared residuals.
pub(crate) fn cost(sq: &Sq, data: &Data) -> f64 {
    let t = data.truncation;
    let parts: Vec<f64> = data
        .points
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(ci, pts)| {
            let base = ci * CHUNK;
            let mut acc = 0.0;
            let mut d = [0.0; LANES];
            let mut levels = Levels::new();
            for (bi, block) in pts.chunks(LANES).enumerate() {
                sq.distance_block(block, data.taubin, data.single, &mut levels, &mut d);
                for (j, d) in d[..block.len()].iter().enumerate() {
                    let i = base + bi * LANES + j;
                    let r = data.sqrt_w[i] * (d.clamp(-t, t) - data.sdf[i]);
                    acc += r * r;
                }
            }
            acc
        })
        .collect();
    parts.iter().sum()
}

/// Normal equations: cost, JᵀJ (full 11×11), Jᵀr.
struct Normal {
    cost: f64,
    jtj: [[f64; NPARAM]; NPARAM],
    jtr: [f64; NPARAM],
}

fn normal_equations(sq: &Sq, data: &Data) -> Normal {
    let t = data.truncation;
    let parts: Vec<Normal> = data
        .points
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(ci, pts)| {
            let base = ci * CHUNK;
            let mut n = Normal {
                cost: 0.0,
                jtj: [[0.0; NPARAM]; NPARAM],
                jtr: [0.0; NPARAM],
            };
            let mut evals = [Eval {
                d: 0.0,
                grad: [0.0; NPARAM],
            }; LANES];
            let mut levels = Levels::new();
            for (bi, block) in pts.chunks(LANES).enumerate() {
                sq.eval_block(block, data.taubin, t, data.single, &mut levels, &mut evals);
                for (j, e) in evals[..block.len()].iter().enumerate() {
                    let i = base + bi * LANES + j;
                    let sw = data.sqrt_w[i];
                    let r = sw * (e.d.clamp(-t, t) - data.sdf[i]);
                    n.cost += r * r;
                    // The clip has zero derivative outside ±trunc.
                    if e.d.abs() >= t || sw == 0.0 {
                        continue;
                    }
                    let mut row = e.grad;
                    for v in row.iter_mut() {
                        *v *= sw;
                    }
                    for a in 0..NPARAM {
                        n.jtr[a] += row[a] * r;
                        for b in a..NPARAM {
                            n.jtj[a][b] += row[a] * row[b];
                        }
                    }
                }
            }
            n
        })
        .collect();
    let mut total = Normal {
        cost: 0.0,
        jtj: [[0.0; NPARAM]; NPARAM],
        jtr: [0.0; NPARAM],
    };
    for p in &parts {
        total.cost += p.cost;
        for a in 0..NPARAM {
            total.jtr[a] += p.jtr[a];
            for b in a..NPARAM {
                total.jtj[a][b] += p.jtj[a][b];
            }
        }
    }
    for a in 0..NPARAM {
        for b in 0..a {
            total.jtj[a][b] = total.jtj[b][a];
        }
    }
    total
}

/// Solves A x = b for symmetric positive definite A restricted to the `free`
/// coordinates (others get 0). Returns `None` if the factorisation fails.
fn solve_spd(a: &[[f64; NPARAM]; NPARAM], b: &[f64; NPARAM], free: &[bool; NPARAM]) -> Option<[f64; NPARAM]> {
    let idx: Vec<usize> = (0..NPARAM).filter(|&i| free[i]).collect();
    let n = idx.len();
    let mut l = [[0.0; NPARAM]; NPARAM];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[idx[i]][idx[j]];
            let (li, lj) = (l[i], l[j]);
            for (x, y) in li.iter().zip(lj.iter()).take(j) {
                s -= x * y;
            }
            if i == j {
                if s.is_nan() || s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0; NPARAM];
    for i in 0..n {
        let mut s = b[idx[i]];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut z = [0.0; NPARAM];
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in i + 1..n {
            s -= l[k][i] * z[k];
        }
        z[i] = s / l[i][i];
    }
    let mut out = [0.0; NPARAM];
    for (i, &k) in idx.iter().enumerate() {
        out[k] = z[i];
    }
    Some(out)
}

/// The Gauss–Newton model's decrease of Σ r² for the step `delta`:
/// −2δᵀJᵀr − δᵀJᵀJδ.
fn predicted_decrease(ne: &Normal, delta: &[f64; NPARAM]) -> f64 {
    let mut quad = 0.0;
    let mut lin = 0.0;
    for a in 0..NPARAM {
        lin += delta[a] * ne.jtr[a];
        for b in 0..NPARAM {
            quad += delta[a] * ne.jtj[a][b] * delta[b];
        }
    }
    -2.0 * lin - quad
}

/// Solver settings.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LmSettings {
    /// Jacobian evaluations (outer iterations).
    pub iterations: usize,
    /// Damping retries per iteration before giving up.
    pub max_retries: usize,
    /// Stop when a step's predicted decrease of the cost (the Gauss–Newton
    /// model's −2δᵀJᵀr − δᵀJᵀJδ) is at most this share of the cost (0: never).
    pub gain_tolerance: f64,
}

/// The result of a solve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LmResult {
    pub sq: Sq,
    /// Sum of squared residuals at `sq`.
    pub cost: f64,
}

/// Minimises Σ rᵢ² from `start` (projected onto the bounds first, as MATLAB's
/// `lsqnonlin` does).
pub(crate) fn solve(start: &Sq, data: &Data, bounds: &Bounds, settings: LmSettings) -> LmResult {
    let mut sq = *start;
    bounds.project(&mut sq);
    if data.points.is_empty() {
        return LmResult { sq, cost: 0.0 };
    }
    let mut lambda = 1e-3;
    let mut current: Option<f64> = None;
    // The normal equations at `sq`. An accepted trial's are the next
    // iteration's: a trial is evaluated with its derivatives (the kernel's
    // transcendental functions are shared by the value and the derivatives),
    // which saves one pass over the data per accepted step; the last
    // iteration's trials need only their cost.
    let mut ne = normal_equations(&sq, data);
    for iteration in 0..settings.iterations {
        let c0 = ne.cost;
        current = Some(c0);
        let last = iteration + 1 == settings.iterations;
        // Active set: frozen where a bound is hit and the descent direction
        // (−Jᵀr) points out of the box.
        let mut free = [true; NPARAM];
        for (k, v) in sq.bounded() {
            let descent = -ne.jtr[k];
            let span = (bounds.hi[k] - bounds.lo[k]).abs().max(1e-12);
            if (v <= bounds.lo[k] + 1e-12 * span && descent < 0.0)
                || (v >= bounds.hi[k] - 1e-12 * span && descent > 0.0)
            {
                free[k] = false;
            }
            if bounds.hi[k] <= bounds.lo[k] {
                free[k] = false;
            }
        }
        let mut improved = false;
        for _ in 0..settings.max_retries {
            let mut a = ne.jtj;
            for (k, row) in a.iter_mut().enumerate() {
                row[k] += lambda * ne.jtj[k][k].max(1e-12);
            }
            let neg: [f64; NPARAM] = std::array::from_fn(|k| -ne.jtr[k]);
            let Some(delta) = solve_spd(&a, &neg, &free) else {
                lambda *= 10.0;
                continue;
            };
            if settings.gain_tolerance > 0.0 {
                // (A NaN prediction stops too.)
                let promised = predicted_decrease(&ne, &delta) > settings.gain_tolerance * c0;
                if !promised {
                    // Converged: no trial can gain what the model does not
                    // promise, and at a minimum every retry would be rejected.
                    break;
                }
            }
            let mut cand = sq.step(&delta);
            bounds.project(&mut cand);
            let trial = if last {
                None
            } else {
                Some(normal_equations(&cand, data))
            };
            // The same bits either way: the cost pass and the normal
            // equations sum the same residuals in the same order.
            let c1 = trial.as_ref().map_or_else(|| cost(&cand, data), |t| t.cost);
            if c1.is_finite() && c1 < c0 {
                sq = cand;
                current = Some(c1);
                lambda = (lambda / 3.0).max(1e-9);
                improved = true;
                if let Some(t) = trial {
                    ne = t;
                }
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    let cost = current.unwrap_or_else(|| cost(&sq, data));
    LmResult { sq, cost }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The solver reuses an accepted trial's normal equations as the next
    /// iteration's and takes its cost from them: that is the same solve only
    /// if the normal equations' cost is [`cost`] bit for bit, for both
    /// residual distances and with the clip binding on some points.
    #[test]
    fn normal_equations_cost_is_the_cost_pass() {
        let mut state = 9u64;
        let mut next = || crate::testing::lcg(&mut state);
        for round in 0..20 {
            let sq = Sq {
                eps: [0.2 + 1.7 * next(), 0.2 + 1.7 * next()],
                size: [0.2 + 0.3 * next(), 0.2 + 0.3 * next(), 0.2 + 0.3 * next()],
                r: super::super::sq::rodrigues([next() - 0.5, next() - 0.5, next() - 0.5]),
                t: [0.1 * next(), 0.1 * next(), 0.1 * next()],
            };
            // More points than one chunk, so the chunk sums are exercised too.
            let m = CHUNK + 37 * round;
            let points: Vec<[f64; 3]> = (0..m)
                .map(|_| [next() - 0.5, next() - 0.5, next() - 0.5].map(|v| 1.4 * v))
                .collect();
            let sdf: Vec<f64> = (0..m).map(|_| 0.1 * (next() - 0.5)).collect();
            let sqrt_w: Vec<f64> = (0..m).map(|i| if i % 11 == 0 { 0.0 } else { next() }).collect();
            for (taubin, single) in [(false, false), (true, false), (false, true), (true, true)] {
                let data = Data {
                    points: &points,
                    sdf: &sdf,
                    sqrt_w: &sqrt_w,
                    truncation: 0.05,
                    taubin,
                    single,
                };
                let (a, b) = (normal_equations(&sq, &data).cost, cost(&sq, &data));
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "round {round} taubin {taubin} single {single}: {a} vs {b}"
                );
            }
        }
    }
}
