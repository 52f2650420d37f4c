//! CPU twin of stage `motion` (shaders/sim/motion.wgsl, the same operations in the same order):
//! each kinematic body's pose at the substep's start and velocity at its middle, its solid's
//! pose at the substep's end, the boundary particles placed at their body's pose, and the
//! boundary binned again (`Boundary::moving`). `sin` and `cos` are the platform's on each side,
//! so a sine motion, a hinge or a rotating keyframe agrees to rounding; translation keyframes and dynamic
//! bodies are bit-identical.

use crate::cpu::dfsph::Boundary;
use crate::cpu::xyz;
use crate::gpu::types::{BodyCfg, BodyGpu, BodyKeyGpu, SimParams, StepState};
use crate::sim::obstacle::Solids;

/// `Body.info.x` values (`MODE_*` in shaders/common/bodies.wgsl).
pub const MODE_SINE: u32 = 1;
pub const MODE_KEYS: u32 = 2;
pub const MODE_DYNAMIC: u32 = 3;
pub const MODE_HINGE: u32 = 4;
/// `bnd_owner` of a boundary particle that belongs to no body.
pub const NO_BODY: u32 = u32::MAX;

/// The moving bodies and the boundary particles' rest data (the GPU's buffers of `sim::motion`).
#[derive(Clone, Debug, PartialEq)]
pub struct Bodies {
    pub cfg: BodyCfg,
    pub list: Vec<BodyGpu>,
    pub keys: Vec<BodyKeyGpu>,
    /// Per boundary particle, unsorted: world position (static) or body-local position (m), face
    /// bits in w; and its body (`NO_BODY`).
    pub local: Vec<[f32; 4]>,
    pub owner: Vec<u32>,
    /// The boundary placed by the last `place`: world positions (face bits in w) and velocities.
    pub world: Vec<[f32; 4]>,
    pub wvel: Vec<[f32; 4]>,
    /// Per body: a sine's (phase at t = 0, angular frequency), rad and rad/s, for the clock.
    pub phase: Vec<Option<(f64, f64)>>,
}

pub type Q = [f32; 4];
pub type V = [f32; 3];

pub fn quat_mul(a: Q, b: Q) -> Q {
    [
        a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
        a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
        a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
        a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
    ]
}

pub fn quat_normalize(q: Q) -> Q {
    let l = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [q[0] / l, q[1] / l, q[2] / l, q[3] / l]
}

/// The rotation by the vector `s` (unit axis times angle, rad).
pub fn quat_from_vec(s: V) -> Q {
    let th = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
    if th.is_nan() || th <= 0.0 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let h = 0.5 * th;
    let k = h.sin() / th;
    [s[0] * k, s[1] * k, s[2] * k, h.cos()]
}

/// The rotation matrix of a unit quaternion, as three columns.
pub fn quat_mat(q: Q) -> [V; 3] {
    let (xx, yy, zz) = (q[0] * q[0], q[1] * q[1], q[2] * q[2]);
    let (xy, xz, yz) = (q[0] * q[1], q[0] * q[2], q[1] * q[2]);
    let (wx, wy, wz) = (q[3] * q[0], q[3] * q[1], q[3] * q[2]);
    [
        [1.0 - 2.0 * (yy + zz), 2.0 * (xy + wz), 2.0 * (xz - wy)],
        [2.0 * (xy - wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz + wx)],
        [2.0 * (xz + wy), 2.0 * (yz - wx), 1.0 - 2.0 * (xx + yy)],
    ]
}

pub fn mat_mul(m: &[V; 3], v: V) -> V {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

pub fn cross3(a: V, b: V) -> V {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The index of the last key at or before `t` (the first if none).
fn key_at(keys: &[BodyKeyGpu], b: &BodyGpu, t: f32) -> usize {
    let (first, count) = (b.info[1] as usize, b.info[2] as usize);
    let mut k = first;
    for j in 1..count {
        if keys[first + j].t[0] <= t {
            k = first + j;
        }
    }
    k
}

/// Twin of `key_pose`.
fn key_pose(keys: &[BodyKeyGpu], b: &BodyGpu, t: f32) -> (V, Q) {
    let (first, count) = (b.info[1] as usize, b.info[2] as usize);
    let k = key_at(keys, b, t);
    let a = &keys[k];
    if t <= a.t[0] || k + 1 >= first + count {
        return (xyz(a.x), a.q);
    }
    let n = &keys[k + 1];
    let u = (t - a.t[0]) * a.t[1];
    let x = [0, 1, 2].map(|c| a.x[c] + (n.x[c] - a.x[c]) * u);
    let s = [a.seg[0] * u, a.seg[1] * u, a.seg[2] * u];
    (x, quat_normalize(quat_mul(quat_from_vec(s), a.q)))
}

/// Twin of `key_velocity`: (linear, angular).
fn key_velocity(keys: &[BodyKeyGpu], b: &BodyGpu, t: f32) -> (V, V) {
    let (first, count) = (b.info[1] as usize, b.info[2] as usize);
    let k = key_at(keys, b, t);
    let a = &keys[k];
    if t < a.t[0] || k + 1 >= first + count {
        return ([0.0; 3], [0.0; 3]);
    }
    let n = &keys[k + 1];
    let inv = a.t[1];
    ([0, 1, 2].map(|c| (n.x[c] - a.x[c]) * inv), [a.seg[0] * inv, a.seg[1] * inv, a.seg[2] * inv])
}

/// Twin of `pose_at`: the pose at `tau` s into the frame.
pub fn pose_at(keys: &[BodyKeyGpu], b: &BodyGpu, tau: f32) -> (V, Q) {
    if b.info[0] == MODE_SINE {
        let s = (b.clock[1] + b.sine[3] * tau).sin();
        return ([b.x0[0] + b.sine[0] * s, b.x0[1] + b.sine[1] * s, b.x0[2] + b.sine[2] * s], b.q0);
    }
    if b.info[0] == MODE_HINGE {
        let s = (b.clock[1] + b.sine[3] * tau).sin();
        let qr = quat_from_vec([b.sine[0] * s, b.sine[1] * s, b.sine[2] * s]);
        let d = [b.x0[0] - b.pivot[0], b.x0[1] - b.pivot[1], b.x0[2] - b.pivot[2]];
        let r = mat_mul(&quat_mat(qr), d);
        return ([b.pivot[0] + r[0], b.pivot[1] + r[1], b.pivot[2] + r[2]], quat_normalize(quat_mul(qr, b.q0)));
    }
    key_pose(keys, b, b.clock[0] + tau)
}

/// Writes a body's pose and velocities into its solid (`SolidGpu`: rows of the world-to-local
/// rotation = the columns of R).
pub fn set_solid(solids: &mut Solids, s: usize, x: V, q: Q, v: V, w: V) {
    let m = quat_mat(q);
    let e = &mut solids.list[s];
    e.m0 = [m[0][0], m[0][1], m[0][2], 0.0];
    e.m1 = [m[1][0], m[1][1], m[1][2], 0.0];
    e.m2 = [m[2][0], m[2][1], m[2][2], 0.0];
    e.trans = [x[0], x[1], x[2], 0.0];
    e.vel = [v[0], v[1], v[2], 0.0];
    e.omega = [w[0], w[1], w[2], 0.0];
}

impl Bodies {
    /// The clock of a frame starting at `t` s: every body's `clock` (the frame's start time in
    /// f32, a sine's phase then, from f64 so that a long run does not drift).
    pub fn set_clock(&mut self, t: f64) {
        for (b, ph) in self.list.iter_mut().zip(&self.phase) {
            b.clock[0] = t as f32;
            b.clock[1] = ph.map_or(0.0, |(p0, w)| (p0 + w * t).rem_euclid(std::f64::consts::TAU) as f32);
        }
    }

    /// Twin of `pose`: the kinematic bodies' poses for the substep the controller has just
    /// chosen (`step.t_frame` is its end), and their solids' poses at its end.
    pub fn pose(&mut self, step: &StepState, solids: &mut Solids) {
        let dt = step.dt;
        let tau0 = step.t_frame - dt;
        let tm = tau0 + 0.5 * dt;
        for b in &mut self.list {
            if b.info[0] == MODE_DYNAMIC {
                continue;
            }
            let (x0, q0) = pose_at(&self.keys, b, tau0);
            let (v, w) = if b.info[0] == MODE_SINE {
                let c = b.sine[3] * (b.clock[1] + b.sine[3] * tm).cos();
                ([b.sine[0] * c, b.sine[1] * c, b.sine[2] * c], [0.0; 3])
            } else if b.info[0] == MODE_HINGE {
                let c = b.sine[3] * (b.clock[1] + b.sine[3] * tm).cos();
                let w = [b.sine[0] * c, b.sine[1] * c, b.sine[2] * c];
                let (pm, _) = pose_at(&self.keys, b, tm);
                (cross3(w, [pm[0] - b.pivot[0], pm[1] - b.pivot[1], pm[2] - b.pivot[2]]), w)
            } else {
                key_velocity(&self.keys, b, b.clock[0] + tm)
            };
            b.x = [x0[0], x0[1], x0[2], 0.0];
            b.q = q0;
            b.v = [v[0], v[1], v[2], 0.0];
            b.w = [w[0], w[1], w[2], 0.0];
            let (x1, q1) = pose_at(&self.keys, b, step.t_frame);
            set_solid(solids, b.info[3] as usize, x1, q1, v, w);
        }
    }

    /// Twin of `place`: every boundary particle at its body's pose, with velocity v + w x r.
    pub fn place(&mut self) {
        let list = &self.list;
        let (world, wvel): (Vec<[f32; 4]>, Vec<[f32; 4]>) = self
            .local
            .iter()
            .zip(&self.owner)
            .map(|(l, &o)| {
                if o == NO_BODY {
                    return (*l, [0.0; 4]);
                }
                let b = &list[o as usize];
                let r = mat_mul(&quat_mat(b.q), xyz(*l));
                let wr = cross3(xyz(b.w), r);
                ([b.x[0] + r[0], b.x[1] + r[1], b.x[2] + r[2], l[3]], [b.v[0] + wr[0], b.v[1] + wr[1], b.v[2] + wr[2], 0.0])
            })
            .unzip();
        self.world = world;
        self.wvel = wvel;
    }

    /// The whole stage: pose, place, and the boundary binned again on the fluid's grid.
    pub fn motion(&mut self, p: &SimParams, step: &StepState, solids: &mut Solids) -> Boundary {
        self.pose(step, solids);
        self.place();
        Boundary::moving(p, &self.world, &self.wvel)
    }
}
