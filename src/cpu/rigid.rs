//! CPU twin of stage `rigid` (shaders/sim/rigid.wgsl, the same operations in the same order):
//! per dynamic body, the fluid's pressure force on its boundary particles (its part along the
//! normals of the faces fluid reaches them through, `surface_normal_part`) and its torque, summed as
//! the GPU's workgroup does (thread t sums particles start + t, start + t + RIGID_WG, ...; then
//! a tree over the threads), the semi-implicit Euler step with gravity, and the wall contact.

use crate::cpu::dfsph::grad_w;
use crate::cpu::{dot3, for_each_neighbour};
use crate::cpu::motion::{cross3, mat_mul, quat_mat, quat_mul, quat_normalize, set_solid, Bodies, MODE_DYNAMIC, V};
use crate::gpu::types::{BodyGpu, SimParams};
use crate::sim::obstacle::{Solids, KIND_CYLINDER, KIND_SPHERE};

/// Threads per body of the GPU's reduction.
pub const RIGID_WG: usize = 64;

/// The fluid's force on a boundary particle at `xb` (N): `sum_i m (kappa_i + kappa_v_i) V grad W(x_i - x_b)`.
pub fn particle_force(p: &SimParams, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], kappa: &[f32], kappa_v: &[f32], xb: V) -> V {
    let vol = p.mass / p.rest_density;
    let mut f = [0.0f32; 3];
    for_each_neighbour(p, pos_s, ranges, xb, |j, r, r2| {
        let g = grad_w(p, r, r2);
        let c = p.mass * (kappa[j] + kappa_v[j]) * vol;
        f = [f[0] - c * g[0], f[1] - c * g[1], f[2] - c * g[2]];
    });
    f
}

/// The part of a boundary particle's force `f` (at offset `r`) along the normals of the body's faces
/// that fluid can reach it through: the nearest face (and any within s / 2 of it, so an edge or
/// corner particle of the outer layer keeps each of its faces), and every face nearer than
/// `h - s / 2` (the fluid's first layer sits about s / 2 beyond a face). Normals: a box's axes, a
/// sphere's radius, a cylinder's radius in its cross section and its axis for the caps. Pressure
/// acts normal to a surface: a pair force's component along a face comes from the kernel
/// smearing the hydrostatic gradient along it, and on a body's vertical faces those components
/// add up to a spurious lift (docs/physics.md, "Buoyancy").
///
/// `m`: the body's rotation columns (`quat_mat(b.q)`, once per body); `r`: the particle's offset
/// from the body's origin, world axes (the torque's lever).
pub fn surface_normal_part(p: &SimParams, b: &BodyGpu, m: &[V; 3], r: V, f: V) -> V {
    let l = [dot3(m[0], r), dot3(m[1], r), dot3(m[2], r)];
    let fl = [dot3(m[0], f), dot3(m[1], f), dot3(m[2], f)];
    let tol = 0.5 * p.spacing;
    let reach = p.h - 0.5 * p.spacing;
    let mut out = [0.0f32; 3];
    if b.range[2] == KIND_SPHERE {
        let len = dot3(l, l).sqrt();
        if len > 0.0 {
            let c = dot3(fl, l) / (len * len);
            out = [c * l[0], c * l[1], c * l[2]];
        }
    } else if b.range[2] == KIND_CYLINDER {
        let rho = (l[0] * l[0] + l[2] * l[2]).sqrt();
        let (side, cap) = (b.half[0] - rho, b.half[1] - l[1].abs());
        let near = side.min(cap);
        if (side <= near + tol || side < reach) && rho > 0.0 {
            let c = (fl[0] * l[0] + fl[2] * l[2]) / (rho * rho);
            out = [c * l[0], 0.0, c * l[2]];
        }
        if cap <= near + tol || cap < reach {
            out[1] = fl[1];
        }
    } else {
        let e = [b.half[0] - l[0].abs(), b.half[1] - l[1].abs(), b.half[2] - l[2].abs()];
        let near = e[0].min(e[1]).min(e[2]);
        for a in 0..3 {
            if e[a] <= near + tol || e[a] < reach {
                out[a] = fl[a];
            }
        }
    }
    mat_mul(m, out)
}

/// `R diag(d) R^T v` for the rotation columns `m`.
pub(crate) fn world_diag(m: &[V; 3], d: V, v: V) -> V {
    let l = [dot3(m[0], v), dot3(m[1], v), dot3(m[2], v)];
    mat_mul(m, [d[0] * l[0], d[1] * l[1], d[2] * l[2]])
}

/// Force and torque (about the body's position) on body `bi`, summed in the GPU's order.
pub fn body_force(p: &SimParams, bodies: &Bodies, bi: usize, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], kappa: &[f32], kappa_v: &[f32]) -> (V, V) {
    use rayon::prelude::*;
    let b = &bodies.list[bi];
    let (start, end) = (b.range[0] as usize, b.range[1] as usize);
    let m = quat_mat(b.q);
    let mut tile: Vec<(V, V)> = (0..RIGID_WG)
        .into_par_iter()
        .map(|t| {
            let (mut f, mut tq) = ([0.0f32; 3], [0.0f32; 3]);
            let mut j = start + t;
            while j < end {
                let w = bodies.world[j];
                let xb = [w[0], w[1], w[2]];
                let r = [xb[0] - b.x[0], xb[1] - b.x[1], xb[2] - b.x[2]];
                let fb = surface_normal_part(p, b, &m, r, particle_force(p, pos_s, ranges, kappa, kappa_v, xb));
                let tb = cross3(r, fb);
                f = [f[0] + fb[0], f[1] + fb[1], f[2] + fb[2]];
                tq = [tq[0] + tb[0], tq[1] + tb[1], tq[2] + tb[2]];
                j += RIGID_WG;
            }
            (f, tq)
        })
        .collect();
    let mut stride = RIGID_WG / 2;
    while stride > 0 {
        for t in 0..stride {
            let (a, c) = (tile[t], tile[t + stride]);
            tile[t] = ([a.0[0] + c.0[0], a.0[1] + c.0[1], a.0[2] + c.0[2]], [a.1[0] + c.1[0], a.1[1] + c.1[1], a.1[2] + c.1[2]]);
        }
        stride /= 2;
    }
    tile[0]
}

/// Twin of `integrate_body`: one step of body `bi` under `force` and `torque`, its wall
/// contact, and its solid's new pose.
pub fn integrate_body(p: &SimParams, dt: f32, bodies: &mut Bodies, bi: usize, force: V, torque: V, solids: &mut Solids) {
    let cfg = bodies.cfg;
    let b = &mut bodies.list[bi];
    let im = b.inv_mass[0];
    let ii = [b.inv_mass[1], b.inv_mass[2], b.inv_mass[3]];
    let inertia = [1.0 / ii[0], 1.0 / ii[1], 1.0 / ii[2]];
    let g = p.gravity;
    let mut v = [0, 1, 2].map(|c| b.v[c] + dt * (force[c] * im + g[c]));
    let m0 = quat_mat(b.q);
    let w0 = [b.w[0], b.w[1], b.w[2]];
    let gyro = cross3(w0, world_diag(&m0, inertia, w0));
    let dw = world_diag(&m0, ii, [torque[0] - gyro[0], torque[1] - gyro[1], torque[2] - gyro[2]]);
    let mut w = [0, 1, 2].map(|c| w0[c] + dt * dw[c]);
    let mut x = [0, 1, 2].map(|c| b.x[c] + dt * v[c]);
    let hw = 0.5 * dt;
    let dq = quat_mul([w[0] * hw, w[1] * hw, w[2] * hw, 0.0], b.q);
    let q = quat_normalize([b.q[0] + dq[0], b.q[1] + dq[1], b.q[2] + dq[2], b.q[3] + dq[3]]);
    let m = quat_mat(q);
    for face in 0..6usize {
        let a = face / 2;
        let hi = face & 1 == 1;
        let sgn = if hi { -1.0f32 } else { 1.0 };
        let mut best = [0.0f32; 3];
        let mut depth = -1.0e30f32;
        for c in 0..8u32 {
            let l = [
                if c & 1 != 0 { b.half[0] } else { -b.half[0] },
                if c & 2 != 0 { b.half[1] } else { -b.half[1] },
                if c & 4 != 0 { b.half[2] } else { -b.half[2] },
            ];
            let mut r = mat_mul(&m, l);
            if b.range[2] == KIND_SPHERE {
                r = [0.0; 3];
                r[a] = -sgn * b.half[0];
            }
            let pt = x[a] + r[a];
            let d = if hi { pt - p.domain_max[a] } else { p.domain_min[a] - pt };
            if d > depth {
                depth = d;
                best = r;
            }
        }
        if depth.is_nan() || depth <= 0.0 {
            continue;
        }
        x[a] += sgn * depth;
        let mut n = [0.0f32; 3];
        n[a] = sgn;
        let cr = cross3(w, best);
        let u = [v[0] + cr[0], v[1] + cr[1], v[2] + cr[2]];
        let un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2];
        if un.is_nan() || un >= 0.0 {
            continue;
        }
        let rn = cross3(best, n);
        let kn = im + dot3(rn, world_diag(&m, ii, rn));
        let jn = -(1.0 + cfg.restitution) * un / kn;
        let mut jv = [jn * n[0], jn * n[1], jn * n[2]];
        let ut = [u[0] - un * n[0], u[1] - un * n[1], u[2] - un * n[2]];
        let lt = (ut[0] * ut[0] + ut[1] * ut[1] + ut[2] * ut[2]).sqrt();
        if lt > 0.0 {
            let tt = [ut[0] / lt, ut[1] / lt, ut[2] / lt];
            let rt = cross3(best, tt);
            let kt = im + dot3(rt, world_diag(&m, ii, rt));
            let jt = (lt / kt).min(cfg.friction * jn);
            jv = [jv[0] - jt * tt[0], jv[1] - jt * tt[1], jv[2] - jt * tt[2]];
        }
        v = [v[0] + jv[0] * im, v[1] + jv[1] * im, v[2] + jv[2] * im];
        let dwc = world_diag(&m, ii, cross3(best, jv));
        w = [w[0] + dwc[0], w[1] + dwc[1], w[2] + dwc[2]];
    }
    b.x = [x[0], x[1], x[2], 0.0];
    b.q = q;
    b.v = [v[0], v[1], v[2], 0.0];
    b.w = [w[0], w[1], w[2], 0.0];
    let s = b.info[3] as usize;
    set_solid(solids, s, x, q, v, w);
}

/// The whole stage: every dynamic body moved by the fluid's pressure (this substep's summed
/// kappas, sorted like `pos_s`) and gravity.
pub fn rigid(p: &SimParams, bodies: &mut Bodies, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], kappa: &[f32], kappa_v: &[f32], solids: &mut Solids) {
    for bi in 0..bodies.list.len() {
        if bodies.list[bi].info[0] != MODE_DYNAMIC {
            continue;
        }
        let (f, t) = body_force(p, bodies, bi, pos_s, ranges, kappa, kappa_v);
        integrate_body(p, p.dt, bodies, bi, f, t, solids);
    }
}
