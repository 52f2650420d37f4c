//! DFSPH stage `pressure`: the constant-density solve (Bender and Koschier 2017, Algorithm 3, as
//! the relaxed Jacobi solve on the summed kappa of SPlisHSPlasH's TimeStepDFSPH). With the
//! predicted velocities `v*` and the summed `kappa`, `v = v* - dt a(kappa)` (`solve_update`);
//! per iteration the residual `r_i = rho_i / rho0 + dt (sum_j V (v_i - v_j) . grad W_ij + boundary) - 1`
//! updates `kappa_i <- max(0, kappa_i + OMEGA r_i alpha_i / dt^2)`. The sum may fall again where
//! an earlier iteration overshot (a particle below rest density gives back pressure); it never
//! becomes negative (no tension). The average of `max(r_i, 0)` (`reduce_sum` / n) is compared with
//! `max_density_error`. Warm start: half of the last step's kappa where the fluid is being
//! compressed (`r_i > 0` under `v*`), else 0. The summed kappa is p / rho0 (m^2/s^2): the density
//! stage's pressure output is `rho0 kappa`.

use rayon::prelude::*;

use crate::cpu::dfsph::{density_rate, reduce_sum, solve_update, Boundary, SolveResult};
use crate::gpu::types::SimParams;

/// Relaxation of both solves' Jacobi update (SPlisHSPlasH's 0.5): the diagonal `1 / alpha_i`
/// counts each neighbour's response once, but all particles update at once, so the full step
/// overshoots where neighbours push together; half of it converges monotonically on the lattice.
pub const OMEGA: f32 = 0.5;

/// The residual `r_i = rho*_i / rho0 - 1` per particle for the velocities `vel` (the solve's
/// error kernel; `dens` holds `(rho, alpha)`).
pub fn density_residual(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    dens: &[[f32; 2]],
    vel: &[[f32; 4]],
) -> Vec<f32> {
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
    iterate(p, dt, pos_s, ranges, bnd, k0, &vel, &step, p.max_density_error, resid)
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
/// `(r, e) = resid(v)`, error = average(e), `k_i <- max(0, k_i + OMEGA r_i step_i)`; it stops
/// after an iteration whose error is at most `eta` once `min_iterations` are done, or at
/// `max_iterations` (at least one iteration). The velocities returned are `v0 - dt a(k)` with
/// the final k; the error reported is the last iteration's (measured before its update).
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
    resid: impl Fn(&[[f32; 4]]) -> (Vec<f32>, Vec<f32>),
) -> (Vec<[f32; 4]>, Vec<f32>, SolveResult) {
    let mut it = 0u32;
    let mut error;
    loop {
        let v = solve_update(p, dt, pos_s, ranges, bnd, &k, v0);
        let (r, e) = resid(&v);
        error = average(&e);
        k.par_iter_mut().zip(r.par_iter().zip(step.par_iter())).for_each(|(k, (r, s))| *k = (*k + OMEGA * r * s).max(0.0));
        it += 1;
        if (error <= eta && it >= p.min_iterations) || it >= p.max_iterations.max(1) {
            break;
        }
    }
    let v = solve_update(p, dt, pos_s, ranges, bnd, &k, v0);
    (v, k, SolveResult { iterations: it, error })
}
