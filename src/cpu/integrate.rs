//! Stage 7, semi-implicit Euler with wall clamping and restitution (docs/physics.md "Stages", 7).

use rayon::prelude::*;

use crate::cpu::FLAG_INTEGRATE;
use crate::gpu::types::SimParams;

/// The new state, in sorted order (the next step starts nearly sorted).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Integrated {
    /// Positions, m (w copied from the input).
    pub pos: Vec<[f32; 4]>,
    /// Velocities, m/s (w = 0).
    pub vel: Vec<[f32; 4]>,
    pub id: Vec<u32>,
}

/// `v' = v + a dt`, `x' = x + v' dt`, then per axis: below `domain_min` the position is set to it
/// and a negative velocity becomes `-restitution * v`; likewise above `domain_max`. A particle
/// whose new x or v is non-finite keeps its old position and velocity.
pub fn integrate(
    p: &SimParams,
    pos_s: &[[f32; 4]],
    vel_s: &[[f32; 4]],
    accel: &[[f32; 4]],
    id_s: &[u32],
) -> Integrated {
    integrate_checked(p, pos_s, vel_s, accel, id_s).0
}

/// `integrate` plus its flag word (`FLAG_INTEGRATE` if any value was non-finite, else 0).
pub fn integrate_checked(
    p: &SimParams,
    pos_s: &[[f32; 4]],
    vel_s: &[[f32; 4]],
    accel: &[[f32; 4]],
    id_s: &[u32],
) -> (Integrated, u32) {
    let dt = p.dt;
    let out: Vec<([f32; 4], [f32; 4], bool)> = (0..pos_s.len())
        .into_par_iter()
        .map(|k| {
            let (mut x, mut v, a) = (pos_s[k], vel_s[k], accel[k]);
            for ax in 0..3 {
                v[ax] += a[ax] * dt;
                x[ax] += v[ax] * dt;
                if x[ax] < p.domain_min[ax] {
                    x[ax] = p.domain_min[ax];
                    if v[ax] < 0.0 {
                        v[ax] *= -p.restitution;
                    }
                }
                if x[ax] > p.domain_max[ax] {
                    x[ax] = p.domain_max[ax];
                    if v[ax] > 0.0 {
                        v[ax] *= -p.restitution;
                    }
                }
            }
            let ok = (0..3).all(|ax| x[ax].is_finite() && v[ax].is_finite());
            if ok {
                v[3] = 0.0;
                (x, v, true)
            } else {
                (pos_s[k], vel_s[k], false)
            }
        })
        .collect();
    let flags = if out.iter().all(|o| o.2) { 0 } else { FLAG_INTEGRATE };
    let pos = out.iter().map(|o| o.0).collect();
    let vel = out.iter().map(|o| o.1).collect();
    (Integrated { pos, vel, id: id_s.to_vec() }, flags)
}
