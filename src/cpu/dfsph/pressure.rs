//! DFSPH stage `pressure`: the constant-density solve (Bender and Koschier 2017, Algorithm 3).
//! Per iteration `rho*_i / rho0 = rho_i / rho0 + dt (sum_j V (v_i - v_j) . grad W_ij + boundary)`,
//! `s_i = max(0, rho*_i / rho0 - 1)`, `kappa_i = s_i alpha_i / dt^2`, then `solve_update`. The
//! average `s_i` (`reduce_sum` / n) is compared with `max_density_error`; warm-started with half
//! of the last step's summed kappa. The summed kappa is p / rho0 (m^2/s^2): the density stage's
//! pressure output is `rho0 kappa`.

use rayon::prelude::*;

use crate::cpu::dfsph::{density_rate, reduce_sum, solve_update, Boundary, SolveResult};
use crate::gpu::types::SimParams;

/// `(kappa_i, s_i)` per particle for the velocities `vel` (the solve's error kernel).
pub fn density_error(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    dens: &[[f32; 2]],
    vel: &[[f32; 4]],
) -> (Vec<f32>, Vec<f32>) {
    (0..pos_s.len())
        .into_par_iter()
        .map(|i| {
            let (rate, _) = density_rate(p, pos_s, ranges, bnd, vel, i);
            let s = (dens[i][0] / p.rest_density + dt * rate - 1.0).max(0.0);
            (s * dens[i][1] / (dt * dt), s)
        })
        .unzip()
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
    let err = |v: &[[f32; 4]]| density_error(p, dt, pos_s, ranges, bnd, dens, v);
    iterate(p, dt, pos_s, ranges, bnd, warm, vel, p.max_density_error, err)
}

/// Average of the per-particle errors, `reduce_sum(e) / n` in f32 (0 without particles).
pub fn average(e: &[f32]) -> f32 {
    if e.is_empty() {
        0.0
    } else {
        reduce_sum(e) / e.len() as f32
    }
}

/// The loop both solves share (the GPU's check kernel decides the same way): warm start with
/// `0.5 warm` (one update), error; then while (error > eta or fewer than min_iterations) and
/// fewer than max_iterations: update with the last error kernel's kappa, add it to the sum,
/// error again.
#[allow(clippy::too_many_arguments)]
pub(crate) fn iterate(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    warm: &[f32],
    mut vel: Vec<[f32; 4]>,
    eta: f32,
    err: impl Fn(&[[f32; 4]]) -> (Vec<f32>, Vec<f32>),
) -> (Vec<[f32; 4]>, Vec<f32>, SolveResult) {
    let mut sum: Vec<f32> = warm.iter().map(|k| 0.5 * k).collect();
    vel = solve_update(p, dt, pos_s, ranges, bnd, &sum, &vel);
    let (mut kappa, e) = err(&vel);
    let mut error = average(&e);
    let mut it = 0u32;
    while (error > eta || it < p.min_iterations) && it < p.max_iterations {
        vel = solve_update(p, dt, pos_s, ranges, bnd, &kappa, &vel);
        for (s, k) in sum.iter_mut().zip(&kappa) {
            *s += k;
        }
        let (k2, e) = err(&vel);
        kappa = k2;
        error = average(&e);
        it += 1;
    }
    (vel, sum, SolveResult { iterations: it, error })
}
