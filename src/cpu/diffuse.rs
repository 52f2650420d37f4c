//! CPU twin of the diffuse stages (Ihmsen, Akinci, Akinci and Teschner 2012, "Unified spray,
//! foam and bubbles for particle-based fluids"; shaders/sim/diffuse_*.wgsl, src/sim/diffuse.rs),
//! with the shaders' loop order: `diffuse_potential` (per fluid slot: trapped-air, wave-crest
//! and kinetic-energy potentials, eqs. 2-6, and the spawn count n_d of eq. 7, stochastically
//! rounded by a hash), `diffuse_spawn` (exclusive prefix sum of the counts, so particle k of
//! fluid slot i lands in slot count + offset_i + k, clamped to the capacity; placed in the
//! cylinder behind the particle, sec. 4.2), `diffuse_advect` (class by fluid neighbours, sec.
//! 5: spray ballistic, foam with the fluid's averaged velocity, bubbles with buoyancy and drag;
//! foam's lifetime runs down) and `diffuse_compact` (stable compaction of the survivors).
//! Inputs are the fluid's last substep in sorted order: `pos_s`, `vel_s`, `(n, class)`, ids
//! and cell ranges. Every random number is a hash of (seed, frame, particle id, draw), never of
//! the thread order.

use rayon::prelude::*;

use crate::cpu::{dot3, for_each_neighbour, xyz};
use crate::gpu::types::SimParams;
use crate::sim::diffuse::DiffuseParams;
use crate::sim::Stage;

/// Class of a diffuse particle (`dvel.w`).
pub const SPRAY: f32 = 0.0;
pub const FOAM: f32 = 1.0;
pub const BUBBLE: f32 = 2.0;

/// The diffuse particles and the counters the GPU keeps in `dstate`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DiffuseState {
    /// (x, y, z, lifetime s) and (vx, vy, vz, class) per live particle, m and m/s.
    pub pos: Vec<[f32; 4]>,
    pub vel: Vec<[f32; 4]>,
    /// Diffuse steps taken (the hash's frame input).
    pub frame: u32,
    /// Particles the last step asked for and made (fewer at the capacity).
    pub wanted: u32,
    pub made: u32,
}

/// The `dstate` words: live count, frame, wanted, made.
impl DiffuseState {
    pub fn words(&self) -> [u32; 4] {
        [self.pos.len() as u32, self.frame, self.wanted, self.made]
    }
}

/// PCG-style integer hash (Jarzynski and Olano 2020), as `hash` in sim/diffuse_common.wgsl.
#[inline]
pub fn hash(x: u32) -> u32 {
    let s = x.wrapping_mul(747796405).wrapping_add(2891336453);
    let w = ((s >> ((s >> 28) + 4)) ^ s).wrapping_mul(277803737);
    (w >> 22) ^ w
}

/// Hash of four words.
#[inline]
pub fn hash4(a: u32, b: u32, c: u32, d: u32) -> u32 {
    hash(a ^ hash(b ^ hash(c ^ hash(d))))
}

/// A uniform number in [0, 1) from a hash (24 bits, exact in f32).
#[inline]
pub fn unit(h: u32) -> f32 {
    (h >> 8) as f32 / 16777216.0
}

/// The paper's clamped linear map of a potential to [0, 1] between `t[0]` and `t[1]` (eq. 1).
#[inline]
pub fn phi(i: f32, t: [f32; 2]) -> f32 {
    (i.min(t[1]) - i.min(t[0])) / (t[1] - t[0])
}

#[inline]
fn length(a: [f32; 3]) -> f32 {
    dot3(a, a).sqrt()
}

#[inline]
fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
fn scale(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline]
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The three potentials of a fluid slot: trapped air (m/s), wave crest (-), kinetic energy (J/kg).
pub fn potentials(p: &SimParams, pos_s: &[[f32; 4]], vel_s: &[[f32; 4]], normal: &[[f32; 4]], ranges: &[[u32; 2]], i: usize) -> [f32; 3] {
    let xi = xyz(pos_s[i]);
    let vi = xyz(vel_s[i]);
    let ni = xyz(normal[i]);
    let class = normal[i][3];
    let surface = class > 0.5 && class < 1.5;
    let nl = length(ni);
    let nhat = if surface && nl > 0.0 { scale(ni, 1.0 / nl) } else { [0.0; 3] };
    let mut ta = 0.0f32;
    let mut wc = 0.0f32;
    for_each_neighbour(p, pos_s, ranges, xi, |j, d, r2| {
        if j == i {
            return;
        }
        let r = r2.sqrt();
        let w = 1.0 - r / p.h;
        let vij = sub(vi, xyz(vel_s[j]));
        let vl = length(vij);
        if vl > 0.0 && r > 0.0 {
            ta += vl * (1.0 - dot3(vij, d) / (vl * r)) * w;
        }
        if surface {
            let nj = xyz(normal[j]);
            let njl = length(nj);
            // x_ji . n_i < 0: the neighbour lies behind i (a convex crest).
            if njl > 0.0 && dot3(d, nhat) > 0.0 {
                wc += (1.0 - dot3(nhat, scale(nj, 1.0 / njl))) * w;
            }
        }
    });
    let vl = length(vi);
    // Only where the particle moves along its normal (v̂ . n̂ >= 0.6).
    if !(surface && vl > 0.0 && dot3(scale(vi, 1.0 / vl), nhat) >= 0.6) {
        wc = 0.0;
    }
    [ta, wc, 0.5 * dot3(vi, vi)]
}

/// `diffuse_potential`: particles to generate per fluid slot this frame (`dt`: the frame's
/// elapsed time, s).
#[allow(clippy::too_many_arguments)]
pub fn potential(
    p: &SimParams,
    dp: &DiffuseParams,
    dt: f32,
    frame: u32,
    pos_s: &[[f32; 4]],
    vel_s: &[[f32; 4]],
    normal: &[[f32; 4]],
    ids: &[u32],
    ranges: &[[u32; 2]],
) -> Vec<u32> {
    (0..pos_s.len())
        .into_par_iter()
        .map(|i| {
            let [ta, wc, ke] = potentials(p, pos_s, vel_s, normal, ranges, i);
            let nd = phi(ke, dp.kinetic_energy) * (dp.k_ta * phi(ta, dp.trapped_air) + dp.k_wc * phi(wc, dp.wave_crest)) * dt;
            let u = unit(hash4(dp.seed, frame, ids[i], u32::MAX));
            ((nd + u).floor() as u32).min(dp.max_per_particle)
        })
        .collect()
}

/// A new diffuse particle, the k-th of fluid particle (x, v, id), in the cylinder of radius
/// `dp.radius` and length |v| dt behind it, with its velocity and a lifetime from the range.
pub fn spawn_one(dp: &DiffuseParams, dt: f32, frame: u32, x: [f32; 3], v: [f32; 3], id: u32, k: u32) -> ([f32; 4], [f32; 4]) {
    let u = |c: u32| unit(hash4(dp.seed, frame, id, 4 * k + c));
    let vl = length(v);
    let vhat = if vl > 1.0e-6 { scale(v, 1.0 / vl) } else { [0.0, 1.0, 0.0] };
    let a = if vhat[1].abs() < 0.9 { [0.0, 1.0, 0.0] } else { [1.0, 0.0, 0.0] };
    let c = cross(vhat, a);
    let e1 = scale(c, 1.0 / length(c));
    let e2 = cross(vhat, e1);
    let r = dp.radius * u(0).sqrt();
    let th = std::f32::consts::TAU * u(1);
    let back = u(2) * vl * dt;
    let (rc, rs) = (r * th.cos(), r * th.sin());
    let mut q = [0.0f32; 3];
    for a in 0..3 {
        q[a] = x[a] + e1[a] * rc + e2[a] * rs - vhat[a] * back;
    }
    let life = dp.lifetime[0] + u(3) * (dp.lifetime[1] - dp.lifetime[0]);
    ([q[0], q[1], q[2], life], [v[0], v[1], v[2], SPRAY])
}

/// `diffuse_spawn`: appends the new particles in slot order (exclusive prefix sum of `counts`),
/// dropping those past the capacity.
#[allow(clippy::too_many_arguments)]
pub fn spawn(dp: &DiffuseParams, dt: f32, s: &mut DiffuseState, counts: &[u32], pos_s: &[[f32; 4]], vel_s: &[[f32; 4]], ids: &[u32]) {
    let cap = dp.capacity as usize;
    let before = s.pos.len();
    let mut wanted = 0u32;
    for (i, &c) in counts.iter().enumerate() {
        for k in 0..c {
            if before + (wanted + k) as usize >= cap {
                break;
            }
            let (x, v) = spawn_one(dp, dt, s.frame, xyz(pos_s[i]), xyz(vel_s[i]), ids[i], k);
            s.pos.push(x);
            s.vel.push(v);
        }
        wanted += c;
    }
    s.wanted = wanted;
    s.made = (s.pos.len() - before) as u32;
}

/// `diffuse_advect` of one particle: its new (x, lifetime), (v, class) and whether it lives on.
#[allow(clippy::too_many_arguments)]
pub fn advect_one(p: &SimParams, dp: &DiffuseParams, dt: f32, pos_s: &[[f32; 4]], vel_s: &[[f32; 4]], ranges: &[[u32; 2]], x4: [f32; 4], v4: [f32; 4]) -> ([f32; 4], [f32; 4], bool) {
    let mut x = xyz(x4);
    let mut v = xyz(v4);
    let mut life = x4[3];
    let mut neighbours = 0u32;
    let mut vf = [0.0f32; 3];
    let mut wsum = 0.0f32;
    for_each_neighbour(p, pos_s, ranges, x, |j, _d, r2| {
        let w = 1.0 - r2.sqrt() / p.h;
        let vj = xyz(vel_s[j]);
        for a in 0..3 {
            vf[a] += vj[a] * w;
        }
        wsum += w;
        neighbours += 1;
    });
    if wsum > 0.0 {
        vf = scale(vf, 1.0 / wsum);
    }
    let g = xyz(p.gravity);
    let class;
    if neighbours < dp.spray_neighbours {
        class = SPRAY;
        for a in 0..3 {
            v[a] += dt * g[a];
        }
    } else if neighbours > dp.bubble_neighbours {
        class = BUBBLE;
        for a in 0..3 {
            v[a] = v[a] + dt * (-dp.buoyancy * g[a]) + dp.drag * (vf[a] - v[a]);
        }
    } else {
        class = FOAM;
        v = vf;
        life -= dt;
    }
    for a in 0..3 {
        x[a] += dt * v[a];
    }
    let inside = (0..3).all(|a| x[a] >= p.domain_min[a] && x[a] <= p.domain_max[a]);
    ([x[0], x[1], x[2], life], [v[0], v[1], v[2], class], inside && life > 0.0)
}

/// `diffuse_advect` of every particle; returns the keep flags.
pub fn advect(p: &SimParams, dp: &DiffuseParams, dt: f32, s: &mut DiffuseState, pos_s: &[[f32; 4]], vel_s: &[[f32; 4]], ranges: &[[u32; 2]]) -> Vec<bool> {
    let out: Vec<([f32; 4], [f32; 4], bool)> =
        s.pos.par_iter().zip(&s.vel).map(|(x, v)| advect_one(p, dp, dt, pos_s, vel_s, ranges, *x, *v)).collect();
    let mut keep = Vec::with_capacity(out.len());
    for (k, (x, v, alive)) in out.into_iter().enumerate() {
        s.pos[k] = x;
        s.vel[k] = v;
        keep.push(alive);
    }
    keep
}

/// `diffuse_compact`: the survivors, in order; the frame counter moves on.
pub fn compact(s: &mut DiffuseState, keep: &[bool]) {
    let mut k = 0;
    s.pos.retain(|_| {
        k += 1;
        keep[k - 1]
    });
    let mut k = 0;
    s.vel.retain(|_| {
        k += 1;
        keep[k - 1]
    });
    s.frame = s.frame.wrapping_add(1);
}

/// One whole diffuse step over a frame of `dt` seconds, reporting each stage's wall time.
#[allow(clippy::too_many_arguments)]
pub fn step_timed(
    p: &SimParams,
    dp: &DiffuseParams,
    dt: f32,
    s: &mut DiffuseState,
    pos_s: &[[f32; 4]],
    vel_s: &[[f32; 4]],
    normal: &[[f32; 4]],
    ids: &[u32],
    ranges: &[[u32; 2]],
    t: &mut dyn FnMut(&'static str, f64),
) {
    let mut clock = std::time::Instant::now();
    let mut lap = |name: &'static str| {
        let now = std::time::Instant::now();
        t(name, (now - clock).as_secs_f64() * 1e3);
        clock = now;
    };
    let counts = potential(p, dp, dt, s.frame, pos_s, vel_s, normal, ids, ranges);
    lap(Stage::DiffusePotential.name());
    spawn(dp, dt, s, &counts, pos_s, vel_s, ids);
    lap(Stage::DiffuseSpawn.name());
    let keep = advect(p, dp, dt, s, pos_s, vel_s, ranges);
    lap(Stage::DiffuseAdvect.name());
    compact(s, &keep);
    lap(Stage::DiffuseCompact.name());
}

/// The fluid's last substep as the diffuse stages read it: sorted positions and velocities and
/// the cell ranges of that sort (normals and ids are the twin's own, in the same order).
#[derive(Clone, Debug, Default)]
pub struct LastGrid {
    pub pos_s: Vec<[f32; 4]>,
    pub vel_s: Vec<[f32; 4]>,
    pub ranges: Vec<[u32; 2]>,
}

/// The CPU backend's diffuse particles (`CpuSim::diffuse`).
#[derive(Clone, Debug)]
pub struct Twin {
    pub params: DiffuseParams,
    pub state: DiffuseState,
    /// Kept by every substep while diffuse particles are on.
    pub grid: Option<LastGrid>,
}

impl Twin {
    pub fn new(params: DiffuseParams) -> Twin {
        Twin { params, state: DiffuseState::default(), grid: None }
    }

    /// Checkpoint sections of the particles and counters.
    pub fn save_state(&self) -> Vec<(String, Vec<u8>)> {
        vec![
            ("cpu.diffuse.state".into(), bytemuck::cast_slice(&self.state.words()).to_vec()),
            ("cpu.diffuse.pos".into(), bytemuck::cast_slice(&self.state.pos).to_vec()),
            ("cpu.diffuse.vel".into(), bytemuck::cast_slice(&self.state.vel).to_vec()),
        ]
    }

    pub fn restore_state(&mut self, sections: &[(String, Vec<u8>)]) -> crate::error::Result<()> {
        let bad = |what: &str| crate::error::TidalError::Other(format!("checkpoint: diffuse `{what}` is malformed"));
        let w: Vec<u32> = bytemuck::pod_collect_to_vec(crate::sim::section(sections, "cpu.diffuse.state")?);
        let pos: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(crate::sim::section(sections, "cpu.diffuse.pos")?);
        let vel: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(crate::sim::section(sections, "cpu.diffuse.vel")?);
        if w.len() != 4 || pos.len() != w[0] as usize || vel.len() != pos.len() || pos.len() > self.params.capacity as usize {
            return Err(bad("cpu.diffuse.state"));
        }
        self.state = DiffuseState { pos, vel, frame: w[1], wanted: w[2], made: w[3] };
        Ok(())
    }
}

/// The run summary's line for the diffuse particles of frame `frame`.
pub fn summary(s: &DiffuseState, capacity: u32, frame: u32) -> String {
    let mut k = [0usize; 3];
    for v in &s.vel {
        k[(v[3] as usize).min(2)] += 1;
    }
    format!(
        "diffuse particles at frame {frame}: {} of capacity {capacity} (diffuse.max_particles): {} spray, {} foam, {} bubbles; \
         its step made {} of {} asked for{}",
        s.pos.len(),
        k[0],
        k[1],
        k[2],
        s.made,
        s.wanted,
        if s.made < s.wanted { " (the capacity is full)" } else { "" }
    )
}
