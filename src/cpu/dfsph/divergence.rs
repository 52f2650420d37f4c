//! DFSPH stage `divergence`: the divergence-free solve (Bender and Koschier 2017, Algorithm 2).
//! Per iteration, for every particle with at least `div_neighbours` neighbours,
//! `d_i = max(0, sum_j V (v_i - v_j) . grad W_ij + boundary)` (1/s; others 0),
//! `kappa_v_i = d_i alpha_i / dt`, then `solve_update` with kappa_v. The average `d_i dt` over all
//! particles (`reduce_sum` / n) is compared with `max_divergence_error`; warm-started with half of
//! the last step's summed kappa_v.

use rayon::prelude::*;

use crate::cpu::dfsph::{density_rate, Boundary, SolveResult};
use crate::gpu::types::SimParams;

/// `(kappa_v_i, d_i dt)` per particle for the velocities `vel` (the solve's error kernel).
pub fn divergence_error(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    alpha: &[[f32; 2]],
    vel: &[[f32; 4]],
) -> (Vec<f32>, Vec<f32>) {
    (0..pos_s.len())
        .into_par_iter()
        .map(|i| {
            let (rate, count) = density_rate(p, pos_s, ranges, bnd, vel, i);
            let d = if count >= p.div_neighbours { rate.max(0.0) } else { 0.0 };
            (d * alpha[i][1] / dt, d * dt)
        })
        .unzip()
}

/// Runs the solve on `vel`; returns the corrected velocities, the summed kappa_v (the next
/// step's warm start, m^2/s^2) and what it did. `warm` is the last step's sum.
#[allow(clippy::too_many_arguments)]
pub fn divergence_solve(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    alpha: &[[f32; 2]],
    warm: &[f32],
    vel: Vec<[f32; 4]>,
) -> (Vec<[f32; 4]>, Vec<f32>, SolveResult) {
    let err = |v: &[[f32; 4]]| divergence_error(p, dt, pos_s, ranges, bnd, alpha, v);
    super::pressure::iterate(p, dt, pos_s, ranges, bnd, warm, vel, p.max_divergence_error, err)
}
