//! The diffuse stages on the GPU: spray, foam and bubbles (Ihmsen, Akinci, Akinci and Teschner
//! 2012, "Unified spray, foam and bubbles for particle-based fluids"), run once per frame after
//! its substeps on the fluid's last substep (its sorted `pos_s`, `vel_s`, `normal`, `ids_s`
//! and cell `ranges`), with the frame's elapsed time as the step (`step_state.t_frame`): per
//! frame rather than per substep because diffuse particles do not act on the fluid, so the
//! paper's equations integrate them as well at the frame's step (spray is ballistic, foam
//! follows the fluid, bubble drag is a blend) for a tenth to a hundredth of the cost.
//!
//! Four timed passes, no atomics: `diffuse_potential` (spawn counts per fluid slot),
//! `diffuse_spawn` (exclusive prefix sum of the counts with sim/scan, so new particles get
//! deterministic slots; clamped to the capacity), `diffuse_advect` (class, motion, lifetime,
//! keep flags) and `diffuse_compact` (prefix sum of the keep flags, stable scatter into the
//! second buffers, copied back). CPU twin: src/cpu/diffuse.rs.

use bytemuck::{Pod, Zeroable};

use super::buffers::{Buffers, ScanBuffers};
use super::Stage;
use crate::error::Result;
use crate::gpu::timer::Recorder;
use crate::gpu::types::{GpuStruct, ScanLevel};
use crate::gpu::{shader, storage_buffer, uniform_buffer, GpuContext, Kernel, Module, Named};
use crate::scene::Scene;

/// Spawn counts above this per fluid particle and frame are cut (keeps a wild potential from
/// flooding the buffer from one particle).
pub const MAX_PER_PARTICLE: u32 = 64;

/// The diffuse stages' settings (`[diffuse]` and the spawn radius). Twin of `DiffuseParams` in
/// shaders/sim/diffuse_common.wgsl (layout checked by tests/diffuse.rs).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct DiffuseParams {
    /// Thresholds [min, max]: m/s, dimensionless, J/kg.
    pub trapped_air: [f32; 2],
    pub wave_crest: [f32; 2],
    pub kinetic_energy: [f32; 2],
    /// Initial lifetime range, s.
    pub lifetime: [f32; 2],
    /// Particles per second at full potential.
    pub k_ta: f32,
    pub k_wc: f32,
    /// Bubble buoyancy k_b and drag k_d.
    pub buoyancy: f32,
    pub drag: f32,
    /// Neighbour counts below which a particle is spray, above which a bubble.
    pub spray_neighbours: u32,
    pub bubble_neighbours: u32,
    pub seed: u32,
    /// Buffer capacity, particles.
    pub capacity: u32,
    /// Radius of the spawn cylinder, m (the particle radius, spacing / 2).
    pub radius: f32,
    pub max_per_particle: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}
const _: () = assert!(std::mem::size_of::<DiffuseParams>() == 80);

impl GpuStruct for DiffuseParams {
    const WGSL_NAME: &'static str = "DiffuseParams";
    const WGSL_FILE: &'static str = "sim/diffuse_common";
    fn fields() -> Vec<(&'static str, usize, usize)> {
        macro_rules! f {
            ($($n:ident),*) => { vec![$((stringify!($n), std::mem::offset_of!(DiffuseParams, $n), std::mem::size_of_val(&DiffuseParams::zeroed().$n))),*] };
        }
        f!(trapped_air, wave_crest, kinetic_energy, lifetime, k_ta, k_wc, buoyancy, drag, spray_neighbours, bubble_neighbours, seed, capacity, radius, max_per_particle, _pad0, _pad1)
    }
}

impl DiffuseParams {
    /// The scene's `[diffuse]` settings, None when off.
    pub fn from_scene(scene: &Scene) -> Option<DiffuseParams> {
        let d = &scene.diffuse;
        d.enabled.then(|| DiffuseParams {
            trapped_air: d.trapped_air,
            wave_crest: d.wave_crest,
            kinetic_energy: d.kinetic_energy,
            lifetime: d.lifetime,
            k_ta: d.k_ta,
            k_wc: d.k_wc,
            buoyancy: d.buoyancy,
            drag: d.drag,
            spray_neighbours: d.spray_neighbours,
            bubble_neighbours: d.bubble_neighbours,
            seed: d.seed,
            capacity: d.max_particles,
            radius: 0.5 * scene.spacing(),
            max_per_particle: MAX_PER_PARTICLE,
            _pad0: 0,
            _pad1: 0,
        })
    }

    /// GPU bytes of the diffuse buffers at this capacity for `n` fluid particles: positions and
    /// velocities twice (16 bytes each), keep flags and their offsets, spawn counts and offsets.
    pub fn bytes(&self, n: u64) -> u64 {
        let c = u64::from(self.capacity);
        c * (4 * 16 + 2 * 4) + n * 2 * 4
    }
}

/// A multi-level exclusive prefix sum of `n` u32 from `input` into `output` (sim/scan).
pub(crate) struct Scan {
    blocks: Vec<Kernel>,
    adds: Vec<Kernel>,
    ns: Vec<u32>,
    _levels: Vec<ScanBuffers>,
}

impl Scan {
    pub(crate) fn new(ctx: &GpuContext, input: &wgpu::Buffer, output: &wgpu::Buffer, n: u32) -> Result<Scan> {
        let m = Module::load(ctx, "sim/scan")?;
        let wg = shader::SCAN_WORKGROUP_SIZE;
        let mut levels = Vec::new();
        let mut len = n.max(1);
        loop {
            let blocks = len.div_ceil(wg).max(1);
            let level = ScanLevel { n: len, _pad0: 0, _pad1: 0, _pad2: 0 };
            levels.push(ScanBuffers {
                n: len,
                level: uniform_buffer(ctx, "tidal.diffuse.scan.level", bytemuck::bytes_of(&level)),
                sums: storage_buffer(ctx, "tidal.diffuse.scan.sums", u64::from(blocks) * 4),
                scanned: storage_buffer(ctx, "tidal.diffuse.scan.scanned", u64::from(blocks) * 4),
            });
            if blocks == 1 {
                break;
            }
            len = blocks;
        }
        let (mut blocks, mut adds) = (Vec::new(), Vec::new());
        for (i, lvl) in levels.iter().enumerate() {
            let (inp, out) = if i == 0 { (input, output) } else { (&levels[i - 1].sums, &levels[i - 1].scanned) };
            let res = Named(vec![
                ("level", lvl.level.as_entire_binding()),
                ("input", inp.as_entire_binding()),
                ("output", out.as_entire_binding()),
                ("sums", lvl.sums.as_entire_binding()),
            ]);
            blocks.push(Kernel::new(ctx, &m, "scan_blocks", &res)?);
            if i > 0 {
                let target = if i == 1 { output } else { &levels[i - 2].scanned };
                let res = Named(vec![
                    ("level", levels[i - 1].level.as_entire_binding()),
                    ("block_offsets", levels[i - 1].scanned.as_entire_binding()),
                    ("output", target.as_entire_binding()),
                ]);
                adds.push(Kernel::new(ctx, &m, "add_offsets", &res)?);
            }
        }
        Ok(Scan { blocks, adds, ns: levels.iter().map(|l| l.n).collect(), _levels: levels })
    }

    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>) {
        for (k, n) in self.blocks.iter().zip(&self.ns) {
            k.dispatch(pass, *n);
        }
        for (i, k) in self.adds.iter().enumerate().rev() {
            k.dispatch(pass, self.ns[i]);
        }
    }
}

/// The diffuse stages' kernels and scans.
pub struct DiffuseStages {
    pub params: DiffuseParams,
    potential: Kernel,
    spawn_scan: Scan,
    spawn: Kernel,
    total: Kernel,
    advect: Kernel,
    keep_scan: Scan,
    scatter: Kernel,
    finish: Kernel,
    n: u32,
}

impl DiffuseStages {
    pub fn new(ctx: &GpuContext, b: &Buffers, params: DiffuseParams, n: u32) -> Result<DiffuseStages> {
        let load = |s: Stage| Module::load(ctx, &format!("sim/{}", s.name()));
        let (pot, spawn, advect, compact) = (load(Stage::DiffusePotential)?, load(Stage::DiffuseSpawn)?, load(Stage::DiffuseAdvect)?, load(Stage::DiffuseCompact)?);
        Ok(DiffuseStages {
            params,
            potential: Kernel::new(ctx, &pot, "main", b)?,
            spawn_scan: Scan::new(ctx, &b.dspawn, &b.doff, n)?,
            spawn: Kernel::new(ctx, &spawn, "spawn", b)?,
            total: Kernel::new(ctx, &spawn, "total", b)?,
            advect: Kernel::new(ctx, &advect, "main", b)?,
            keep_scan: Scan::new(ctx, &b.dkeep, &b.dkoff, params.capacity)?,
            scatter: Kernel::new(ctx, &compact, "scatter", b)?,
            finish: Kernel::new(ctx, &compact, "finish", b)?,
            n,
        })
    }

    /// Records the four stages, each its own timed pass, and the copy back of the compacted
    /// particles. Reads the frame's elapsed time from the controller's state.
    pub fn encode(&self, rec: &mut Recorder, b: &Buffers) -> Result<()> {
        let (n, cap) = (self.n, self.params.capacity);
        rec.pass(Stage::DiffusePotential.name(), |pass| self.potential.dispatch(pass, n))?;
        rec.pass(Stage::DiffuseSpawn.name(), |pass| {
            self.spawn_scan.encode(pass);
            self.spawn.dispatch(pass, n);
            self.total.dispatch(pass, 1);
        })?;
        rec.pass(Stage::DiffuseAdvect.name(), |pass| self.advect.dispatch(pass, cap))?;
        rec.pass(Stage::DiffuseCompact.name(), |pass| {
            self.keep_scan.encode(pass);
            self.scatter.dispatch(pass, cap);
            self.finish.dispatch(pass, 1);
        })?;
        let bytes = u64::from(cap) * 16;
        let enc = rec.encoder();
        enc.copy_buffer_to_buffer(&b.dpos_b, 0, &b.dpos, 0, bytes);
        enc.copy_buffer_to_buffer(&b.dvel_b, 0, &b.dvel, 0, bytes);
        Ok(())
    }
}

/// Writes a CPU twin's diffuse particles and counters into the buffers the renderer and the
/// readbacks use.
pub fn upload_state(ctx: &GpuContext, b: &Buffers, s: &crate::cpu::diffuse::DiffuseState) {
    ctx.queue.write_buffer(&b.dstate, 0, bytemuck::cast_slice(&s.words()));
    if !s.pos.is_empty() {
        ctx.queue.write_buffer(&b.dpos, 0, bytemuck::cast_slice(&s.pos));
        ctx.queue.write_buffer(&b.dvel, 0, bytemuck::cast_slice(&s.vel));
    }
}

/// The diffuse particles from the counters and the first `count` slots of `dpos`, `dvel`.
fn state_of(words: &[u32], pos: Vec<[f32; 4]>, vel: Vec<[f32; 4]>) -> Result<crate::cpu::diffuse::DiffuseState> {
    let w: [u32; 4] = words.try_into().map_err(|_| crate::error::TidalError::Device("internal: diffuse counters readback".into()))?;
    let count = (w[0] as usize).min(pos.len());
    let (mut pos, mut vel) = (pos, vel);
    pos.truncate(count);
    vel.truncate(count);
    Ok(crate::cpu::diffuse::DiffuseState { pos, vel, frame: w[1], wanted: w[2], made: w[3] })
}

/// Reads the diffuse particles back, waiting for the GPU.
pub fn read_state(ctx: &GpuContext, b: &Buffers) -> Result<crate::cpu::diffuse::DiffuseState> {
    use crate::gpu::readback::read_buffer;
    let words: Vec<u32> = read_buffer(ctx, &b.dstate, 4)?;
    let count = words.first().copied().unwrap_or(0) as usize;
    let count = count.min((b.dpos.size() / 16) as usize);
    state_of(&words, read_buffer(ctx, &b.dpos, count)?, read_buffer(ctx, &b.dvel, count)?)
}

/// The diffuse particles on their way back through the belt (the whole capacity: the count
/// is known only once they are back).
pub struct DiffuseReadback {
    words: crate::gpu::readback::Ticket,
    pos: crate::gpu::readback::Ticket,
    vel: crate::gpu::readback::Ticket,
}

pub fn copy_state(ctx: &GpuContext, enc: &mut wgpu::CommandEncoder, belt: &mut crate::gpu::readback::ReadbackBelt, b: &Buffers, cap: u32) -> DiffuseReadback {
    let bytes = u64::from(cap) * 16;
    DiffuseReadback { words: belt.copy_buffer(ctx, enc, &b.dstate, 16), pos: belt.copy_buffer(ctx, enc, &b.dpos, bytes), vel: belt.copy_buffer(ctx, enc, &b.dvel, bytes) }
}

impl DiffuseReadback {
    pub fn take(self, ctx: &GpuContext, belt: &mut crate::gpu::readback::ReadbackBelt) -> Result<crate::cpu::diffuse::DiffuseState> {
        let words: Vec<u32> = belt.take_as(ctx, self.words)?;
        state_of(&words, belt.take_as(ctx, self.pos)?, belt.take_as(ctx, self.vel)?)
    }
}
