//! DFSPH stage `divergence`: the divergence-free solve (Bender and Koschier 2017, Algorithm 2, as
//! SPlisHSPlasH's relaxed Jacobi solve, `pressure::iterate`). The source is the density change
//! over one substep under the step's starting velocities `v0`, `src_i = max(0, dt D_i(v0))` with
//! `D_i(v) = sum_j V (v_i - v_j) . grad W_ij + boundary` (1/s), for particles with at least
//! `div_neighbours` neighbours (others 0: the free surface may expand); the residual under `v` is
//! `r_i = src_i + dt (D_i(v) - D_i(v0))`, `step_i = alpha_i / dt^2`. The average of `max(r_i, 0)`
//! over the particles with the neighbours (`reduce_sum` / n) is compared with
//! `max_divergence_error`; warm-started with half of the last step's summed kappa_v where
//! `src_i > 0`.

use rayon::prelude::*;

use crate::cpu::dfsph::{density_rate, Boundary, SolveResult};
use crate::gpu::types::SimParams;

/// `(dt D_i(vel), enough neighbours)` per particle.
pub fn divergence_rate(p: &SimParams, dt: f32, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], bnd: &Boundary, vel: &[[f32; 4]]) -> Vec<(f32, bool)> {
    (0..pos_s.len())
        .into_par_iter()
        .map(|i| {
            let (rate, count) = density_rate(p, pos_s, ranges, bnd, vel, i);
            (dt * rate, count >= p.div_neighbours)
        })
        .collect()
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
    let d0 = divergence_rate(p, dt, pos_s, ranges, bnd, &vel);
    let src: Vec<f32> = d0.iter().map(|&(d, ok)| if ok { d.max(0.0) } else { 0.0 }).collect();
    let k0: Vec<f32> = src.iter().zip(warm).map(|(s, k)| if *s > 0.0 { 0.5 * k.max(0.0) } else { 0.0 }).collect();
    let step: Vec<f32> = alpha.iter().map(|a| a[1] / (dt * dt)).collect();
    let resid = |v: &[[f32; 4]]| {
        let d = divergence_rate(p, dt, pos_s, ranges, bnd, v);
        let r: Vec<f32> = d.iter().zip(&d0).zip(&src).map(|((d, d0), s)| s + (d.0 - d0.0)).collect();
        let e = r.iter().zip(&d0).map(|(r, d0)| if d0.1 { r.max(0.0) } else { 0.0 }).collect();
        (r, e)
    };
    super::pressure::iterate(p, dt, pos_s, ranges, bnd, k0, &vel, &step, p.max_divergence_error, None, resid)
}
