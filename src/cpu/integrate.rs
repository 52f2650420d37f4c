//! Stage 7, semi-implicit Euler with wall clamping and restitution (docs/physics.md "Stages", 7),
//! and the projection out of the obstacles (`project_solids`, docs/physics.md "Obstacles").

use rayon::prelude::*;

use crate::cpu::FLAG_INTEGRATE;
use crate::gpu::types::{SimParams, SolidGpu};
use crate::sim::obstacle::{Solids, KIND_BOX, KIND_CYLINDER, KIND_GRID, KIND_NONE, KIND_SPHERE};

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
    integrate_solids(p, &Solids::default(), pos_s, vel_s, accel, id_s)
}

/// `integrate_checked`, then `project_solids` out of the obstacles (after the walls' clamp).
pub fn integrate_solids(
    p: &SimParams,
    solids: &Solids,
    pos_s: &[[f32; 4]],
    vel_s: &[[f32; 4]],
    accel: &[[f32; 4]],
    id_s: &[u32],
) -> (Integrated, u32) {
    let dt = p.dt;
    let any = solids.any();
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
            if any {
                let (mut xs, mut vs) = ([x[0], x[1], x[2]], [v[0], v[1], v[2]]);
                project_solids(solids, p.restitution, &mut xs, &mut vs);
                x[..3].copy_from_slice(&xs);
                v[..3].copy_from_slice(&vs);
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

/// Twin of `grid_distance` in shaders/common/solids.wgsl: the trilinear signed distance (m) of a
/// `KIND_GRID` solid at world point `x` and its gradient (unnormalised), or `(band, 0)` outside
/// the grid.
pub fn solid_distance(e: &SolidGpu, sdf: &[f32], x: [f32; 3]) -> (f32, [f32; 3]) {
    let cell = e.dims[0];
    let band = e.dims[1];
    let mut base = [0u32; 3];
    let mut f = [0.0f32; 3];
    for a in 0..3 {
        let u = (x[a] - e.grid_origin[a]) / cell;
        let last = (e.grid[a] - 1) as f32;
        if !(u >= 0.0 && u <= last) {
            return (band, [0.0; 3]);
        }
        let i = u.floor().min(last - 1.0);
        base[a] = i as u32;
        f[a] = u - i;
    }
    let (nx, ny) = (e.grid[0], e.grid[1]);
    let at = |i: u32, j: u32, k: u32| sdf[(e.grid[3] + (base[0] + i) + nx * ((base[1] + j) + ny * (base[2] + k))) as usize];
    let (c000, c100, c010, c110) = (at(0, 0, 0), at(1, 0, 0), at(0, 1, 0), at(1, 1, 0));
    let (c001, c101, c011, c111) = (at(0, 0, 1), at(1, 0, 1), at(0, 1, 1), at(1, 1, 1));
    let (fx, fy, fz) = (f[0], f[1], f[2]);
    let x00 = c000 + (c100 - c000) * fx;
    let x10 = c010 + (c110 - c010) * fx;
    let x01 = c001 + (c101 - c001) * fx;
    let x11 = c011 + (c111 - c011) * fx;
    let y0 = x00 + (x10 - x00) * fy;
    let y1 = x01 + (x11 - x01) * fy;
    let d = y0 + (y1 - y0) * fz;
    // d/dx, d/dy, d/dz of the trilinear interpolant (per cell; the length is normalised away).
    let gx0 = (c100 - c000) + ((c110 - c010) - (c100 - c000)) * fy;
    let gx1 = (c101 - c001) + ((c111 - c011) - (c101 - c001)) * fy;
    let gx = gx0 + (gx1 - gx0) * fz;
    let gy = (x10 - x00) + ((x11 - x01) - (x10 - x00)) * fz;
    let gz = y1 - y0;
    (d, [gx, gy, gz])
}

/// Twin of `primitive_inside` in shaders/common/solids.wgsl: for a point `p` in a primitive's
/// local frame, `Some((d, n))` when it is inside (d < 0, m) with the local outward direction
/// `n` of its nearest face.
fn primitive_inside(e: &SolidGpu, p: [f32; 3]) -> Option<(f32, [f32; 3])> {
    match e.kind {
        KIND_BOX => {
            let q = [p[0].abs() - e.dims[0], p[1].abs() - e.dims[1], p[2].abs() - e.dims[2]];
            if !(q[0] < 0.0 && q[1] < 0.0 && q[2] < 0.0) {
                return None;
            }
            let mut a = 0;
            if q[1] > q[a] {
                a = 1;
            }
            if q[2] > q[a] {
                a = 2;
            }
            let mut n = [0.0f32; 3];
            n[a] = if p[a] < 0.0 { -1.0 } else { 1.0 };
            Some((q[a], n))
        }
        KIND_SPHERE => {
            let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let d = l - e.dims[0];
            if d.is_nan() || d >= 0.0 {
                return None;
            }
            Some((d, if l > 0.0 { [p[0] / l, p[1] / l, p[2] / l] } else { [0.0, 1.0, 0.0] }))
        }
        KIND_CYLINDER => {
            let rr = (p[0] * p[0] + p[2] * p[2]).sqrt();
            let dr = rr - e.dims[0];
            let dy = p[1].abs() - e.dims[1];
            if !(dr < 0.0 && dy < 0.0) {
                return None;
            }
            if dr > dy {
                Some((dr, if rr > 0.0 { [p[0] / rr, 0.0, p[2] / rr] } else { [1.0, 0.0, 0.0] }))
            } else {
                Some((dy, [0.0, if p[1] < 0.0 { -1.0 } else { 1.0 }, 0.0]))
            }
        }
        _ => None,
    }
}

/// Newton steps of the projection out of a mesh's distance grid (`GRID_STEPS` in solids.wgsl).
pub const GRID_STEPS: u32 = 8;
/// Where the grid projection aims: this fraction of a grid cell outside the surface.
pub const GRID_OVERSHOOT: f32 = 1e-3;

/// `R^T (x - trans)`: a world point in a solid's local frame (twin of `to_local` in
/// shaders/common/solids.wgsl).
fn to_local(e: &SolidGpu, x: [f32; 3]) -> [f32; 3] {
    let dx = [x[0] - e.trans[0], x[1] - e.trans[1], x[2] - e.trans[2]];
    [e.m0, e.m1, e.m2].map(|r| r[0] * dx[0] + r[1] * dx[1] + r[2] * dx[2])
}

/// `R v`: a local vector in world axes (twin of `turn` in shaders/common/solids.wgsl).
fn turn(e: &SolidGpu, v: [f32; 3]) -> [f32; 3] {
    [0, 1, 2].map(|a| e.m0[a] * v[0] + e.m1[a] * v[1] + e.m2[a] * v[2])
}

/// Twin of `project_solids` in shaders/common/solids.wgsl: moves `x` (m) out of every solid it
/// is inside, in list order, to the surface along the outward normal, and reflects the inward
/// normal part of `v` (m/s) with `restitution`.
pub fn project_solids(solids: &Solids, restitution: f32, x: &mut [f32; 3], v: &mut [f32; 3]) {
    for e in &solids.list {
        let (d, n) = match e.kind {
            KIND_NONE => continue,
            KIND_GRID => {
                // A moving mesh's grid is local: the projection runs in its frame.
                let moving = e.moving != 0;
                let p = if moving { to_local(e, *x) } else { *x };
                let (d, g) = solid_distance(e, &solids.sdf, p);
                let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                if !(d < 0.0 && len > 0.0) {
                    continue;
                }
                let n = [g[0] / len, g[1] / len, g[2] / len];
                // Newton steps towards d = GRID_OVERSHOOT cell (just outside, so rounding and the
                // interpolant's curvature do not leave the particle inside); near edges and
                // corners the interpolated gradient is not the exact normal, so up to GRID_STEPS.
                let eps = GRID_OVERSHOOT * e.dims[0];
                let t = d - eps;
                let mut y = [p[0] - t * n[0], p[1] - t * n[1], p[2] - t * n[2]];
                for _ in 1..GRID_STEPS {
                    let (d2, g2) = solid_distance(e, &solids.sdf, y);
                    let l2 = (g2[0] * g2[0] + g2[1] * g2[1] + g2[2] * g2[2]).sqrt();
                    if !(d2 < 0.0 && l2 > 0.0) {
                        break;
                    }
                    let t2 = d2 - eps;
                    y = [y[0] - t2 * (g2[0] / l2), y[1] - t2 * (g2[1] / l2), y[2] - t2 * (g2[2] / l2)];
                }
                if moving {
                    let w = turn(e, y);
                    *x = [e.trans[0] + w[0], e.trans[1] + w[1], e.trans[2] + w[2]];
                    (0.0, turn(e, n))
                } else {
                    *x = y;
                    (0.0, n)
                }
            }
            _ => {
                let Some((d, nl)) = primitive_inside(e, to_local(e, *x)) else { continue };
                (d, turn(e, nl))
            }
        };
        for a in 0..3 {
            x[a] -= d * n[a];
        }
        if e.moving != 0 {
            // A moving solid: reflect the inward normal velocity relative to its surface's.
            let r = [x[0] - e.trans[0], x[1] - e.trans[1], x[2] - e.trans[2]];
            let w = e.omega;
            let u = [e.vel[0] + (w[1] * r[2] - w[2] * r[1]), e.vel[1] + (w[2] * r[0] - w[0] * r[2]), e.vel[2] + (w[0] * r[1] - w[1] * r[0])];
            let vn = (v[0] - u[0]) * n[0] + (v[1] - u[1]) * n[1] + (v[2] - u[2]) * n[2];
            if vn < 0.0 {
                let k = (1.0 + restitution) * vn;
                for a in 0..3 {
                    v[a] -= k * n[a];
                }
            }
            continue;
        }
        let vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
        if vn < 0.0 {
            let k = (1.0 + restitution) * vn;
            for a in 0..3 {
                v[a] -= k * n[a];
            }
        }
    }
}
