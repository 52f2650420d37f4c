//! CPU twin of stage 0, timestep (`shaders/sim/timestep.wgsl`): the substep controller. The
//! same f32 operations in the same order, so the GPU and the CPU pick the same dt from the same
//! state (up to fused multiply-adds in |v|^2).

use rayon::prelude::*;

use crate::gpu::types::{StepCfg, StepState};

/// |x|^2 as the shader forms it; non-finite values count as 0 (the stages that made them flag them).
#[inline]
pub fn norm2(x: [f32; 4]) -> f32 {
    let s = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
    if s.is_finite() {
        s
    } else {
        0.0
    }
}

/// The largest |v|^2 over `vel` (the `reduce` entry point's speed half; a max is order-free).
pub fn max_norm2(v: &[[f32; 4]]) -> f32 {
    v.par_iter().map(|x| norm2(*x)).reduce(|| 0.0, f32::max)
}

/// The state at the start of a frame (`begin`).
pub fn begin(s: &mut StepState) {
    s.t_frame = 0.0;
    s.substeps = 0;
    s.done = 0;
    s.dt_lo = 3.0e38;
    s.dt_hi = 0.0;
}

/// One `decide`: from the largest |v|^2 and |a|^2, the next substep's dt into `s`. Returns
/// false (and changes nothing) when the frame was already done, so the substep is skipped.
pub fn decide(cfg: &StepCfg, s: &mut StepState, v2: f32, a2: f32) -> bool {
    if s.done != 0 {
        return false;
    }
    let v = v2.sqrt();
    let a = a2.sqrt().max(cfg.gravity);
    s.v_max = v;
    s.a_max = a;
    let mut dt = cfg.dt_fixed;
    let mut t = s.t_frame + dt;
    let mut done = s.substeps + 1 >= cfg.substeps;
    if cfg.adaptive != 0 {
        dt = cfg.dt_cap;
        if v > 0.0 {
            dt = dt.min(cfg.cfl * cfg.spacing / v);
        }
        if a > 0.0 {
            dt = dt.min(0.25 * (cfg.h / a).sqrt());
        }
        dt = dt.max(cfg.dt_min);
        s.dt_lo = s.dt_lo.min(dt);
        s.dt_hi = s.dt_hi.max(dt);
        s.dt_last = dt;
        let remaining = cfg.frame_len - s.t_frame;
        // Within 1e-4 of a step counts as the frame's last (rounding in t_frame).
        done = remaining <= dt * 1.0001;
        if done {
            dt = remaining;
            t = cfg.frame_len;
        } else {
            // Less than two steps left: two halves, not a full step and a sliver.
            if remaining < 2.0 * dt {
                dt = 0.5 * remaining;
            }
            t = s.t_frame + dt;
        }
    } else {
        s.dt_lo = dt;
        s.dt_hi = dt;
        s.dt_last = dt;
        if done {
            t = cfg.frame_len;
        }
    }
    s.dt = dt;
    s.t_frame = t;
    s.substeps += 1;
    s.done = u32::from(done);
    true
}
