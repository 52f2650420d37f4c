//! DFSPH stage `pressure`: the constant-density solve (Bender and Koschier 2017, Algorithm 3, as
//! the relaxed Jacobi solve on the summed kappa of SPlisHSPlasH's TimeStepDFSPH). With the
//! predicted velocities `v*` and the summed `kappa`, `v = v* - dt a(kappa)` (`solve_update`);
//! per iteration the residual `r_i = rho_i / rho0 + dt (sum_j V (v_i - v_j) . grad W_ij + boundary) - 1`
//! updates `kappa_i <- max(0, kappa_i + omega r_i alpha_i / dt^2)` (omega: `relaxation`, in
//! `SimParams::jacobi_omega`). The sum may fall again where
//! an earlier iteration overshot (a particle below rest density gives back pressure); it never
//! becomes negative (no tension). The average of `max(r_i, 0)` (`reduce_sum` / n) is compared with
//! `max_density_error`. Warm start: half of the last step's kappa where the fluid is being
//! compressed (`r_i > 0` under `v*`), else 0. The summed kappa is p / rho0 (m^2/s^2): the density
//! stage's pressure output is `rho0 kappa`.

use rayon::prelude::*;

use crate::cpu::cubic;
use crate::cpu::dfsph::{density_rate, reduce_sum, solve_update, Boundary, SolveResult};
use crate::gpu::types::SimParams;

/// Relaxation of both solves' Jacobi update at `h <= 2 s` (SPlisHSPlasH's 0.5): the diagonal
/// `1 / alpha_i` counts each neighbour's response once, but all particles update at once, so the
/// full step overshoots where neighbours push together. Larger supports use `relaxation`.
pub const OMEGA: f32 = 0.5;

/// The largest eigenvalue of the Jacobi-preconditioned solve operator on the simple cubic
/// lattice at `h = ratio s`: on the lattice a kappa mode `exp(i q . x)` changes its own residual
/// by `-lambda(q)` times the Jacobi diagonal, `lambda(q) = |sum_r grad W(r) sin(q . r)|^2 /
/// sum_r |grad W(r)|^2` (r over the lattice neighbours within h). It is sampled on a grid of
/// `q` over `[0, pi]^3` (lambda is even along each axis and 2 pi periodic); sums in f64.
pub fn jacobi_lambda_max(ratio: f32) -> f64 {
    let reach = ratio.ceil() as i32;
    let mut nb: Vec<([f64; 3], [f64; 3])> = Vec::new();
    for i in -reach..=reach {
        for j in -reach..=reach {
            for k in -reach..=reach {
                let r = [f64::from(i), f64::from(j), f64::from(k)];
                let d = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
                // grad W(r) = g r, in units of the spacing; the normalisation cancels in lambda.
                let g = f64::from(cubic::grad_factor(ratio, 1.0, d as f32));
                if g != 0.0 {
                    nb.push((r, [g * r[0], g * r[1], g * r[2]]));
                }
            }
        }
    }
    let norm: f64 = nb.iter().map(|(_, g)| g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sum();
    const N: u32 = 24;
    let mut best = 0.0f64;
    for a in 0..=N {
        for b in 0..=N {
            for c in 0..=N {
                let q = [a, b, c].map(|n| std::f64::consts::PI * f64::from(n) / f64::from(N));
                let mut s = [0.0f64; 3];
                for (r, g) in &nb {
                    let ph = (q[0] * r[0] + q[1] * r[1] + q[2] * r[2]).sin();
                    for x in 0..3 {
                        s[x] += g[x] * ph;
                    }
                }
                best = best.max((s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) / norm);
            }
        }
    }
    best
}

/// Both solves' Jacobi relaxation at `h = ratio s`: `OMEGA` up to `h = 2 s`; beyond, scaled by
/// `lambda_max(2) / lambda_max(ratio)` (`jacobi_lambda_max`), so the largest factor by which an
/// iteration scales a lattice mode's error, `1 - omega lambda`, stays what it is at `h = 2 s`.
/// The fixed 0.5 diverged at `h >= 2.6 s`: a dam break's particles collapsed within 0.1 s.
pub fn relaxation(ratio: f32) -> f32 {
    if ratio <= 2.0 {
        return OMEGA;
    }
    let scale = jacobi_lambda_max(2.0) / jacobi_lambda_max(ratio);
    (f64::from(OMEGA) * scale.min(1.0)) as f32
}

/// The residual `r_i = rho*_i / rho0 - 1` per particle for the velocities `vel` (the solve's
/// error kernel; `dens` holds `(rho, alpha)`).
pub fn density_residual(p: &SimParams, dt: f32, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], bnd: &Boundary, dens: &[[f32; 2]], vel: &[[f32; 4]]) -> Vec<f32> {
    (0..pos_s.len())
        .into_par_iter()
        .map(|i| {
            let (rate, _) = density_rate(p, pos_s, ranges, bnd, vel, i);
            dens[i][0] / p.rest_density + dt * rate - 1.0
        })
        .collect()
}

/// Runs the solve on the predicted velocities `vel`; returns the corrected velocities, the summed
/// kappa and what it did. `dens` holds `(rho, alpha)`; `warm` is the last step's sum.
#[allow(clippy::too_many_arguments)]
pub fn pressure_solve(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    dens: &[[f32; 2]],
    warm: &[f32],
    vel: Vec<[f32; 4]>,
) -> (Vec<[f32; 4]>, Vec<f32>, SolveResult) {
    let r0 = density_residual(p, dt, pos_s, ranges, bnd, dens, &vel);
    let k0: Vec<f32> = r0.iter().zip(warm).map(|(r, k)| if *r > 0.0 { 0.5 * k.max(0.0) } else { 0.0 }).collect();
    let step: Vec<f32> = dens.iter().map(|d| d[1] / (dt * dt)).collect();
    let resid = |v: &[[f32; 4]]| {
        let r = density_residual(p, dt, pos_s, ranges, bnd, dens, v);
        let e = r.iter().map(|x| x.max(0.0)).collect();
        (r, e)
    };
    let g = Some(crate::cpu::xyz(p.gravity));
    iterate(p, dt, pos_s, ranges, bnd, k0, &vel, &step, p.max_density_error, g, resid)
}

/// Average of the per-particle errors, `reduce_sum(e) / n` in f32 (0 without particles).
pub fn average(e: &[f32]) -> f32 {
    if e.is_empty() {
        0.0
    } else {
        reduce_sum(e) / e.len() as f32
    }
}

/// The relaxed Jacobi loop both solves share (the GPU's check kernel decides the same way).
/// `k` starts at the warm start; each iteration: `v = v* - dt a(k)` (`solve_update` from `v0`),
/// `(r, e) = resid(v)`, error = average(e), `k_i <- max(0, k_i + omega r_i step_i)`; it stops
/// after an iteration whose error is at most `eta` once `min_iterations` are done, or at
/// `max_iterations` (at least one iteration). The velocities returned are `v0 - dt a(k)` with
/// the final k; the error reported is the last iteration's (measured before its update).
/// `gravity`: the walls' hydrostatic term (`wall_kappa`), `None` in the divergence solve.
#[allow(clippy::too_many_arguments)]
pub(crate) fn iterate(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    mut k: Vec<f32>,
    v0: &[[f32; 4]],
    step: &[f32],
    eta: f32,
    gravity: Option<[f32; 3]>,
    resid: impl Fn(&[[f32; 4]]) -> (Vec<f32>, Vec<f32>),
) -> (Vec<[f32; 4]>, Vec<f32>, SolveResult) {
    let mut it = 0u32;
    let mut error;
    loop {
        let v = solve_update(p, dt, pos_s, ranges, bnd, &k, v0, gravity);
        let (r, e) = resid(&v);
        error = average(&e);
        let om = p.jacobi_omega;
        k.par_iter_mut().zip(r.par_iter().zip(step.par_iter())).for_each(|(k, (r, s))| *k = (*k + om * r * s).max(0.0));
        it += 1;
        if (error <= eta && it >= p.min_iterations) || it >= p.max_iterations.max(1) {
            break;
        }
    }
    let v = solve_update(p, dt, pos_s, ranges, bnd, &k, v0, gravity);
    (v, k, SolveResult { iterations: it, error })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Jacobi on the lattice converges while `omega lambda_max < 2`. At `h = 2 s` SPlisHSPlasH's
    /// 0.5 gives 1.41; the fixed 0.5 passes 2 between 2.4 s and 2.5 s (a dam break at 2.5 s slowed
    /// to hundreds of iterations, at 2.6 s and above it collapsed). `relaxation` keeps the product
    /// of `h = 2 s` at every larger support and leaves smaller supports at 0.5.
    #[test]
    fn relaxation_keeps_the_jacobi_solve_contracting() {
        let l2 = jacobi_lambda_max(2.0);
        assert!((l2 * 0.5 - 1.41).abs() < 0.01, "omega lambda at h = 2 s: {}", l2 * 0.5);
        assert!(0.5 * jacobi_lambda_max(2.6) > 2.0, "the fixed 0.5 would diverge at h = 2.6 s");
        for r in [1.2f32, 1.5, 2.0] {
            assert_eq!(relaxation(r), OMEGA);
            assert!(f64::from(OMEGA) * jacobi_lambda_max(r) < 2.0);
        }
        for r in [2.2f32, 2.6, 3.0, 4.0] {
            let product = f64::from(relaxation(r)) * jacobi_lambda_max(r);
            assert!((product - 0.5 * l2).abs() < 1e-5, "ratio {r}: omega lambda {product}");
        }
    }
}
