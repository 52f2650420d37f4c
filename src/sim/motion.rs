//! Stage `motion`: moving obstacles (`[obstacle.motion]`, `[[obstacle.keyframe]]`, dynamic
//! bodies). Each moving obstacle is a body (`BodyGpu`) whose boundary particles keep their
//! body-local positions (`bnd_local`); per substep, on the GPU, `pose` evaluates the kinematic
//! poses at the substep's time from the frame's clock (written by the host per frame, as the
//! sloshing tank's phase) and the controller's `t_frame`, `place` writes every boundary
//! particle's world position and velocity `v + w x r`, and the boundary is binned again by the
//! fluid's own cells, sort (deterministic counting sort, stable rank) and ranges kernels bound to
//! the boundary's buffers, so the neighbour loops are unchanged. Scenes without moving obstacles
//! build none of this (their boundary stays binned once). CPU twin: `crate::cpu::motion`.

use glam::{DQuat, Mat3, Quat};

use super::buffers::{scan_buffers, Buffers, ScanBuffers};
use crate::cpu::motion::{Bodies, MODE_DYNAMIC, MODE_HINGE, MODE_KEYS, MODE_SINE, NO_BODY};
use crate::error::Result;
use crate::gpu::kernel::Chain;
use crate::gpu::types::{BodyCfg, BodyGpu, BodyKeyGpu, SimParams};
use crate::gpu::{shader, storage_buffer, uniform_buffer, GpuContext, Kernel, Module, Named};
use crate::scene::Scene;
use crate::sim::obstacle::{Obstacles, SolidKind, KIND_BOX, KIND_CYLINDER, KIND_SPHERE};

/// Contact of a dynamic body with the domain walls: restitution of the normal velocity and
/// Coulomb friction coefficient of the tangential one (docs/physics.md, "Rigid bodies").
pub const WALL_RESTITUTION: f32 = 0.1;
pub const WALL_FRICTION: f32 = 0.3;

fn quat(m: Mat3) -> [f32; 4] {
    Quat::from_mat3(&m).normalize().to_array()
}

/// The bodies of a scene's moving obstacles, their keyframes and the boundary particles' local
/// positions and owners; None when no obstacle moves. `boundary` is the setup's list (walls,
/// then each obstacle's `obstacles.boundary_counts[k]` particles).
pub fn build(scene: &Scene, obstacles: &Obstacles, boundary: &[[f32; 4]]) -> Option<Bodies> {
    if !scene.obstacle.iter().any(|o| o.moves()) {
        return None;
    }
    let total: u64 = obstacles.boundary_counts.iter().sum();
    let mut start = boundary.len() - total as usize;
    let mut local = boundary.to_vec();
    let mut owner = vec![NO_BODY; boundary.len()];
    let (mut list, mut keys, mut phase) = (Vec::new(), Vec::new(), Vec::new());
    let mut dynamic = 0;
    for (k, o) in scene.obstacle.iter().enumerate() {
        let count = obstacles.boundary_counts[k] as usize;
        let range = (start, start + count);
        start += count;
        if !o.moves() {
            continue;
        }
        let so = &obstacles.solids[k];
        let (rot, trans) = (so.rot, so.trans);
        let id = list.len() as u32;
        let rt = rot.transpose();
        for i in range.0..range.1 {
            let x = glam::Vec3::new(boundary[i][0], boundary[i][1], boundary[i][2]);
            let l = rt * (x - trans);
            local[i] = [l.x, l.y, l.z, boundary[i][3]];
            owner[i] = id;
        }
        let q = quat(rot);
        let z = [0.0f32; 4];
        let mut b = BodyGpu {
            x: [trans.x, trans.y, trans.z, 0.0],
            q,
            v: z,
            w: z,
            x0: [trans.x, trans.y, trans.z, 0.0],
            q0: q,
            sine: z,
            clock: z,
            inv_mass: z,
            half: z,
            pivot: z,
            info: [0, 0, 0, k as u32],
            range: [range.0 as u32, range.1 as u32, 0, 0],
        };
        let mut ph = None;
        if let Some(m) = &o.motion {
            let a = m.unit_axis();
            let amp = f64::from(m.amplitude);
            b.info[0] = MODE_SINE;
            b.sine = [(a[0] * amp) as f32, (a[1] * amp) as f32, (a[2] * amp) as f32, m.omega() as f32];
            ph = Some((f64::from(m.phase_deg).to_radians(), m.omega()));
        } else if let Some(hg) = &o.hinge {
            let a = hg.axis.map(f64::from);
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            let amp = f64::from(hg.amplitude_deg).to_radians() / n;
            let pv = hg.pivot.unwrap_or(o.translation);
            b.info[0] = MODE_HINGE;
            b.sine = [(a[0] * amp) as f32, (a[1] * amp) as f32, (a[2] * amp) as f32, hg.omega() as f32];
            b.pivot = [pv[0], pv[1], pv[2], 0.0];
            ph = Some((f64::from(hg.phase_deg).to_radians(), hg.omega()));
        } else if !o.keyframe.is_empty() {
            b.info = [MODE_KEYS, keys.len() as u32, o.keyframe.len() as u32, k as u32];
            let poses: Vec<(glam::Vec3, DQuat)> = o
                .keyframe
                .iter()
                .map(|key| {
                    let (t, r) = o.key_pose(key);
                    (t, DQuat::from_mat3(&r.as_dmat3()).normalize())
                })
                .collect();
            // Each key's quaternion on the same side as the previous one (the shorter arc).
            let mut qs: Vec<DQuat> = Vec::new();
            for (_, q) in &poses {
                let q = match qs.last() {
                    Some(p) if p.dot(*q) < 0.0 => -*q,
                    _ => *q,
                };
                qs.push(q);
            }
            for (j, key) in o.keyframe.iter().enumerate() {
                let (t, _) = poses[j];
                let q = qs[j];
                let (inv, seg) = match o.keyframe.get(j + 1) {
                    Some(next) => {
                        let rel = (qs[j + 1] * q.inverse()).normalize();
                        let (axis, angle) = rel.to_axis_angle();
                        let angle = if angle > std::f64::consts::PI { angle - std::f64::consts::TAU } else { angle };
                        let s = if angle.abs() > 0.0 { axis * angle } else { glam::DVec3::ZERO };
                        ((1.0 / (f64::from(next.time) - f64::from(key.time))) as f32, [s.x as f32, s.y as f32, s.z as f32, 0.0])
                    }
                    None => (0.0, [0.0; 4]),
                };
                let qf = q.as_quat().to_array();
                keys.push(BodyKeyGpu { t: [key.time, inv, 0.0, 0.0], x: [t.x, t.y, t.z, 0.0], q: qf, seg });
            }
        } else {
            // Dynamic: mass and inertia of the shape (uniform density), about its centre.
            dynamic = 1;
            b.info[0] = MODE_DYNAMIC;
            let rho = f64::from(o.density.unwrap_or(1000.0));
            let (vol, inertia, half, kind) = match &so.kind {
                SolidKind::Box { half } => {
                    let e = half.as_dvec3() * 2.0;
                    let m = rho * e.x * e.y * e.z;
                    let i = [m / 12.0 * (e.y * e.y + e.z * e.z), m / 12.0 * (e.x * e.x + e.z * e.z), m / 12.0 * (e.x * e.x + e.y * e.y)];
                    (e.x * e.y * e.z, i, [half.x, half.y, half.z], KIND_BOX)
                }
                SolidKind::Sphere { radius } => {
                    let r = f64::from(*radius);
                    let vol = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
                    let i = 0.4 * rho * vol * r * r;
                    (vol, [i; 3], [*radius; 3], KIND_SPHERE)
                }
                SolidKind::Cylinder { radius, half_height } => {
                    let (r, l) = (f64::from(*radius), 2.0 * f64::from(*half_height));
                    let vol = std::f64::consts::PI * r * r * l;
                    let m = rho * vol;
                    let ix = m * (3.0 * r * r + l * l) / 12.0;
                    (vol, [ix, 0.5 * m * r * r, ix], [*radius, *half_height, *radius], KIND_CYLINDER)
                }
                SolidKind::Mesh(_) => (1.0, [1.0; 3], [0.0; 3], 0),
            };
            let m = rho * vol;
            b.inv_mass = [(1.0 / m) as f32, (1.0 / inertia[0]) as f32, (1.0 / inertia[1]) as f32, (1.0 / inertia[2]) as f32];
            b.half = [half[0], half[1], half[2], 0.0];
            b.range[2] = kind;
        }
        list.push(b);
        phase.push(ph);
    }
    let cfg = BodyCfg {
        num_bodies: list.len() as u32,
        num_boundary: boundary.len() as u32,
        dynamic,
        _pad0: 0,
        restitution: WALL_RESTITUTION,
        friction: WALL_FRICTION,
        _pad1: 0.0,
        _pad2: 0.0,
    };
    let mut bodies = Bodies { cfg, list, keys, local, owner, world: Vec::new(), wvel: Vec::new(), phase };
    bodies.set_clock(0.0);
    bodies.place();
    Some(bodies)
}

/// The motion stage on the GPU: the bodies' buffers, the boundary's own sort buffers, and the
/// kernels.
pub struct Motion {
    pub body_cfg: wgpu::Buffer,
    pub bodies: wgpu::Buffer,
    pub body_keys: wgpu::Buffer,
    pub bnd_local: wgpu::Buffer,
    pub bnd_owner: wgpu::Buffer,
    pub bnd_world: wgpu::Buffer,
    pub bnd_wvel: wgpu::Buffer,
    bnd_count: wgpu::Buffer,
    bnd_cursor: wgpu::Buffer,
    _keep: Vec<wgpu::Buffer>,
    _levels: Vec<ScanBuffers>,
    pose: Kernel,
    place: Kernel,
    cells: Kernel,
    sort: super::sort::Sort,
    ranges: Kernel,
    pub rigid: Option<super::rigid::Rigid>,
    pub contact: Option<super::contact::Contact>,
    nb: u32,
    num_bodies: u32,
    num_cells: u32,
}

impl Motion {
    pub fn new(ctx: &GpuContext, b: &Buffers, p: &SimParams, bodies: &Bodies, solids: &crate::sim::obstacle::Solids) -> Result<Motion> {
        let nb = bodies.cfg.num_boundary;
        let n = u64::from(nb);
        let cells = u64::from(p.grid_dims[3]);
        let init = |label: &str, bytes: &[u8]| {
            let buf = storage_buffer(ctx, label, bytes.len() as u64);
            ctx.queue.write_buffer(&buf, 0, bytes);
            buf
        };
        let body_cfg = uniform_buffer(ctx, "tidal.body_cfg", bytemuck::bytes_of(&bodies.cfg));
        let list = init("tidal.bodies", bytemuck::cast_slice(&bodies.list));
        let keys = if bodies.keys.is_empty() { vec![<BodyKeyGpu as bytemuck::Zeroable>::zeroed()] } else { bodies.keys.clone() };
        let body_keys = init("tidal.body_keys", bytemuck::cast_slice(&keys));
        let bnd_local = init("tidal.bnd_local", bytemuck::cast_slice(&bodies.local));
        let bnd_owner = init("tidal.bnd_owner", bytemuck::cast_slice(&bodies.owner));
        let bnd_world = init("tidal.bnd_world", bytemuck::cast_slice(&bodies.world));
        let bnd_wvel = init("tidal.bnd_wvel", bytemuck::cast_slice(&bodies.wvel));
        let ids: Vec<u32> = (0..nb).collect();
        let bnd_ids = init("tidal.bnd_ids", bytemuck::cast_slice(&ids));
        let bp = SimParams { num_particles: nb, ..*p };
        let bnd_params = uniform_buffer(ctx, "tidal.bnd_params", bytemuck::bytes_of(&bp));
        let sb = |label: &str, size: u64| storage_buffer(ctx, label, size);
        let (bnd_keys, bnd_keys_s, bnd_ids_s) = (sb("tidal.bnd_keys", n * 4), sb("tidal.bnd_keys_s", n * 4), sb("tidal.bnd_ids_s", n * 4));
        let (bnd_perm, bnd_perm_tmp) = (sb("tidal.bnd_perm", n * 4), sb("tidal.bnd_perm_tmp", n * 4));
        let (bnd_count, bnd_offset, bnd_cursor) = (sb("tidal.bnd_count", cells * 4), sb("tidal.bnd_offset", cells * 4), sb("tidal.bnd_cursor", cells * 4));
        let levels = scan_buffers(ctx, p.grid_dims[3], shader::SCAN_WORKGROUP_SIZE);
        let remap = Named(vec![
            ("params", bnd_params.as_entire_binding()),
            ("pos", bnd_world.as_entire_binding()),
            ("vel", bnd_wvel.as_entire_binding()),
            ("ids", bnd_ids.as_entire_binding()),
            ("keys", bnd_keys.as_entire_binding()),
            ("count", bnd_count.as_entire_binding()),
            ("offset", bnd_offset.as_entire_binding()),
            ("cursor", bnd_cursor.as_entire_binding()),
            ("perm", bnd_perm.as_entire_binding()),
            ("perm_tmp", bnd_perm_tmp.as_entire_binding()),
            ("pos_s", b.bnd_pos.as_entire_binding()),
            ("vel_s", b.bnd_vel.as_entire_binding()),
            ("ids_s", bnd_ids_s.as_entire_binding()),
            ("keys_s", bnd_keys_s.as_entire_binding()),
            ("ranges", b.bnd_ranges.as_entire_binding()),
        ]);
        let chain = Chain(&[&remap, b]);
        let own = Named(vec![
            ("body_cfg", body_cfg.as_entire_binding()),
            ("bodies", list.as_entire_binding()),
            ("body_keys", body_keys.as_entire_binding()),
            ("bnd_local", bnd_local.as_entire_binding()),
            ("bnd_owner", bnd_owner.as_entire_binding()),
            ("bnd_world", bnd_world.as_entire_binding()),
            ("bnd_wvel", bnd_wvel.as_entire_binding()),
        ]);
        let mine = Chain(&[&own, b]);
        let m = Module::load(ctx, "sim/motion")?;
        let pose = Kernel::new(ctx, &m, "pose", &mine)?;
        let place = Kernel::new(ctx, &m, "place", &mine)?;
        let cells_k = Kernel::new(ctx, &Module::load(ctx, "sim/cells")?, "main", &chain)?;
        let ranges = Kernel::new(ctx, &Module::load(ctx, "sim/ranges")?, "main", &chain)?;
        let sort = super::sort::Sort::with(ctx, &chain, &bnd_count, &bnd_offset, &levels)?;
        let rigid = if bodies.cfg.dynamic != 0 { Some(super::rigid::Rigid::new(ctx, &mine)?) } else { None };
        let contact = if crate::cpu::contact::needed(bodies, solids) { Some(super::contact::Contact::new(ctx, &mine)?) } else { None };
        Ok(Motion {
            body_cfg,
            bodies: list,
            body_keys,
            bnd_local,
            bnd_owner,
            bnd_world,
            bnd_wvel,
            bnd_count,
            bnd_cursor,
            _keep: vec![bnd_ids, bnd_params, bnd_keys, bnd_keys_s, bnd_ids_s, bnd_perm, bnd_perm_tmp, bnd_offset],
            _levels: levels,
            pose,
            place,
            cells: cells_k,
            sort,
            ranges,
            rigid,
            contact,
            nb,
            num_bodies: bodies.cfg.num_bodies,
            num_cells: p.grid_dims[3],
        })
    }

    /// Writes the bodies' clocks for the frame starting at `t` s (`Bodies::set_clock` on the host
    /// copy `twin`, whose clock fields are uploaded).
    pub fn write_clock(&self, ctx: &GpuContext, twin: &mut Bodies, t: f64) {
        twin.set_clock(t);
        let off = std::mem::offset_of!(BodyGpu, clock) as u64;
        for (i, b) in twin.list.iter().enumerate() {
            ctx.queue.write_buffer(&self.bodies, i as u64 * std::mem::size_of::<BodyGpu>() as u64 + off, bytemuck::bytes_of(&b.clock));
        }
    }

    /// Records the stage (the timed pass `motion`): pose, place, and the boundary's cells, sort
    /// and ranges. A substep past the frame's end poses and places nothing, and sorting the same
    /// boundary again gives the same order.
    pub fn encode(&self, rec: &mut crate::gpu::timer::Recorder) -> Result<()> {
        let enc = rec.encoder();
        enc.clear_buffer(&self.bnd_count, 0, None);
        enc.clear_buffer(&self.bnd_cursor, 0, None);
        rec.pass("motion", |pass| {
            self.pose.dispatch(pass, self.num_bodies);
            self.place.dispatch(pass, self.nb);
            self.cells.dispatch(pass, self.nb);
            self.sort.encode(pass, self.nb);
            self.ranges.dispatch(pass, self.num_cells);
        })
    }
}
