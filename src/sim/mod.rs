//! The SPH simulation on the GPU. A substep is the controller (`timestep`, which picks dt on
//! the GPU) and then the paper's stages (Figure 1): cells, sort, ranges, density, normals,
//! forces, integrate, or DFSPH's (`Stage::DFSPH`: factor, normals, divergence, nonpressure,
//! pressure in place of density and forces), all dispatched with the controller's indirect
//! arguments so the substeps recorded past the frame's end cost nothing. The particle buffers stay on the GPU; the
//! renderer binds them directly.

pub mod boundary;
pub mod buffers;
pub mod cells;
pub mod density;
pub mod diffuse;
pub mod divergence;
pub mod drain;
pub mod emitter;
pub mod factor;
pub mod forces;
pub mod hybrid;
pub mod integrate;
pub mod memory;
pub mod mesh_file;
pub mod motion;
pub mod nonpressure;
pub mod normals;
pub mod obstacle;
pub mod pressure;
pub mod ranges;
pub mod contact;
pub mod rigid;
pub mod setup;
pub mod solve;
pub mod sort;
pub mod timestep;

use crate::error::{Result, TidalError};
use crate::gpu::timer::Recorder;
use crate::gpu::types::{DfsphStats, SimParams, StepCfg, StepState, SOLVER_DFSPH, WALL_TABLE_LEN};
use crate::gpu::readback::{self, ReadbackBelt, Ticket};
use crate::gpu::{shader, GpuContext, Kernel, Module};
use crate::cpu::CpuSim;
use crate::progress::Clock;
use crate::scene::Backend;
use buffers::Buffers;
pub use setup::SimSetup;

/// The stages of one step, in the order they run. Their names are used everywhere: shader
/// files, CPU twins, timing rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Cells,
    Sort,
    Ranges,
    Density,
    Normals,
    Forces,
    Integrate,
    // The substep controller (adaptive time step), first in every substep.
    Timestep,
    // DFSPH's own stages.
    Factor,
    Divergence,
    Nonpressure,
    Pressure,
    // Spray, foam and bubbles (sim/diffuse), once per frame after its substeps.
    DiffusePotential,
    DiffuseSpawn,
    DiffuseAdvect,
    DiffuseCompact,
    // Emitters and drains (sim/emitter, sim/drain), at a frame's end when the scene has them.
    Emitter,
    Drain,
    // Moving obstacles (sim/motion), after the controller, and dynamic bodies (sim/rigid),
    // after the pressure solve; only in scenes that have them.
    Motion,
    Rigid,
    // Rigid-rigid contact (sim/contact), after `rigid`, in scenes with a dynamic body and
    // another primitive solid.
    Contact,
}

impl Stage {
    pub const ALL: [Stage; 8] =
        [Stage::Timestep, Stage::Cells, Stage::Sort, Stage::Ranges, Stage::Density, Stage::Normals, Stage::Forces, Stage::Integrate];

    /// DFSPH's substep (`DFSPH_STAGES` after the controller).
    pub const DFSPH: [Stage; 10] = [
        Stage::Timestep,
        Stage::Cells,
        Stage::Sort,
        Stage::Ranges,
        Stage::Factor,
        Stage::Normals,
        Stage::Divergence,
        Stage::Nonpressure,
        Stage::Pressure,
        Stage::Integrate,
    ];

    /// The diffuse stages, in order (`Simulation::encode_diffuse`).
    pub const DIFFUSE: [Stage; 4] = [Stage::DiffusePotential, Stage::DiffuseSpawn, Stage::DiffuseAdvect, Stage::DiffuseCompact];

    /// The substep of `solver` (`SimParams::solver`), controller first.
    pub fn of_solver(solver: u32) -> &'static [Stage] {
        if solver == SOLVER_DFSPH { &Stage::DFSPH } else { &Stage::ALL }
    }

    pub fn name(self) -> &'static str {
        match self {
            Stage::Timestep => "timestep",
            Stage::Cells => "cells",
            Stage::Sort => "sort",
            Stage::Ranges => "ranges",
            Stage::Density => "density",
            Stage::Normals => "normals",
            Stage::Forces => "forces",
            Stage::Integrate => "integrate",
            Stage::Factor => "factor",
            Stage::Divergence => "divergence",
            Stage::Nonpressure => "nonpressure",
            Stage::Pressure => "pressure",
            Stage::DiffusePotential => "diffuse_potential",
            Stage::DiffuseSpawn => "diffuse_spawn",
            Stage::DiffuseAdvect => "diffuse_advect",
            Stage::DiffuseCompact => "diffuse_compact",
            Stage::Emitter => "emitter",
            Stage::Drain => "drain",
            Stage::Motion => "motion",
            Stage::Rigid => "rigid",
            Stage::Contact => "contact",
        }
    }
}

/// The DFSPH step's stage names, in order (timing rows of the CPU twins, `cpu::dfsph`); cells,
/// sort, ranges, normals and integrate are shared with WCSPH's `Stage`s.
pub const DFSPH_STAGES: [&str; 9] = ["cells", "sort", "ranges", "factor", "normals", "divergence", "nonpressure", "pressure", "integrate"];

/// Builds the `main` entry point of a stage's shader (`shaders/sim/<stage>.wgsl`), its
/// bindings found by name in the simulation's buffers.
pub(crate) fn stage_kernel(ctx: &GpuContext, stage: Stage, b: &Buffers) -> Result<Kernel> {
    let m = Module::load(ctx, &format!("sim/{}", stage.name()))?;
    Kernel::new(ctx, &m, "main", b)
}

/// Writes a CPU twin's state into the GPU buffers (applied before the next submission).
fn upload_twin(ctx: &GpuContext, b: &Buffers, twin: &CpuSim) {
    ctx.queue.write_buffer(&b.pos, 0, bytemuck::cast_slice(&twin.pos));
    ctx.queue.write_buffer(&b.vel, 0, bytemuck::cast_slice(&twin.vel));
    ctx.queue.write_buffer(&b.ids, 0, bytemuck::cast_slice(&twin.id));
    ctx.queue.write_buffer(&b.dens, 0, bytemuck::cast_slice(&twin.dens));
    ctx.queue.write_buffer(&b.normal, 0, bytemuck::cast_slice(&twin.normal));
    ctx.queue.write_buffer(&b.flags, 0, bytemuck::bytes_of(&twin.flags));
    ctx.queue.write_buffer(&b.step_state, 0, bytemuck::bytes_of(&twin.step));
    if twin.bodies.is_some() {
        // The moving solids' poses, for the renderer.
        ctx.queue.write_buffer(&b.solids, 0, bytemuck::cast_slice(&twin.solids.gpu_list()));
    }
}

/// Particle data read back from the GPU, in the buffers' current order.
#[derive(Clone, Debug, Default)]
pub struct GpuState {
    pub pos: Vec<[f32; 4]>,
    pub vel: Vec<[f32; 4]>,
    pub ids: Vec<u32>,
    /// (rho, p) and (n, class) of the same slots.
    pub dens: Vec<[f32; 2]>,
    pub normal: Vec<[f32; 4]>,
    /// The diffuse particles (None when `[diffuse]` is off or not read back).
    pub diffuse: Option<crate::cpu::diffuse::DiffuseState>,
}

/// The seven stages' GPU kernels.
struct GpuStages {
    cells: Kernel,
    sort: sort::Sort,
    ranges: Kernel,
    density: Kernel,
    normals: Kernel,
    forces: Kernel,
    integrate: Kernel,
    timestep: timestep::Timestep,
    dfsph: Option<Box<DfsphStages>>,
}

/// DFSPH's own GPU stages.
struct DfsphStages {
    factor: Kernel,
    divergence: solve::Solve,
    nonpressure: nonpressure::Nonpressure,
    pressure: solve::Solve,
}

/// Where the steps run: the GPU stages, or their CPU twins (whose state is uploaded into the
/// same buffers after every batch of steps, so the renderer and readbacks do not care).
enum Engine {
    Gpu(Box<GpuStages>),
    Cpu(Box<CpuSim>),
}

pub struct Simulation {
    pub params: SimParams,
    /// The substep plan (fixed or adaptive) the controller follows.
    pub step_cfg: StepCfg,
    pub table: [[f32; 4]; WALL_TABLE_LEN],
    pub buffers: Buffers,
    /// Substeps taken so far (counted by the frame driver from the controller's state).
    pub steps: u64,
    /// Simulated time at the start of the next frame, s: advanced by each `encode_begin`, set
    /// by the frame driver from the frame number. A sloshing tank's phase is taken from it.
    pub frame_start: f64,
    tank: Option<crate::scene::TankMotion>,
    /// The static obstacles, for the renderers (`render::fluid::obstacles`).
    pub obstacles: Vec<obstacle::Solid>,
    engine: Engine,
    /// The diffuse stages (`[diffuse]`; None when off): their settings, and on the GPU backend
    /// their kernels (the CPU backend's twin keeps its own state).
    pub diffuse: Option<diffuse::DiffuseParams>,
    diffuse_gpu: Option<Box<diffuse::DiffuseStages>>,
    /// Emitters and drains (None without): the plan, and on the GPU backend their stages.
    pub flow: Option<emitter::Flow>,
    flow_gpu: Option<Box<FlowStages>>,
    /// The particle count at setup (checkpoints are matched on it) and the buffers' capacity.
    pub initial_particles: u32,
    pub capacity: u32,
    /// Moving obstacles (sim/motion) on the GPU backend: the stage, and the host copy of the
    /// bodies whose clocks it writes per frame (the CPU backend's twin keeps its own).
    motion: Option<(Box<motion::Motion>, crate::cpu::motion::Bodies)>,
    /// Whether any obstacle moves (`SimSetup::bodies`), and which (per obstacle).
    pub moving: bool,
    pub moving_solids: Vec<bool>,
}

/// The emitter and drain stages on the GPU.
struct FlowStages {
    emitter: emitter::EmitterStage,
    drain: Option<drain::DrainStage>,
}

/// The step's stages: the CPU twin (`Backend::Cpu`, or `Auto` on a CPU adapter), or the GPU
/// stages over `b`, DFSPH's when the scene's solver is DFSPH.
fn engine(ctx: &GpuContext, setup: &SimSetup, b: &Buffers, step_cfg: StepCfg) -> Result<Engine> {
    let n = setup.params.num_particles;
    let cpu = match setup.backend {
        Backend::Cpu => true,
        Backend::Gpu => false,
        Backend::Auto => ctx.info.device_type == wgpu::DeviceType::Cpu,
    };
    Ok(if cpu {
        let twin = CpuSim::new(setup.params, setup.pos.clone(), setup.vel.clone()).with_boundary(&setup.boundary);
        let mut twin = twin.with_bodies(setup.bodies.clone(), setup.obstacles.packed.clone());
        twin.table = setup.table;
        twin.step_cfg = step_cfg;
        twin.diffuse = setup.diffuse.map(crate::cpu::diffuse::Twin::new);
        Engine::Cpu(Box::new(twin))
    } else {
        let sort = sort::Sort::new(ctx, b)?;
        let ranges = ranges::build(ctx, b)?;
        let (particles, levels) = sort.args(n);
        let timestep = timestep::Timestep::new(ctx, b, n, particles, ranges.args(setup.params.grid_dims[3]), &levels)?;
        let dfsph = if setup.params.solver == SOLVER_DFSPH { Some(Box::new(DfsphStages::new(ctx, b, setup)?)) } else { None };
        Engine::Gpu(Box::new(GpuStages {
            cells: cells::build(ctx, b)?,
            sort,
            ranges,
            density: density::build(ctx, b)?,
            normals: normals::build(ctx, b)?,
            forces: forces::build(ctx, b)?,
            integrate: integrate::build(ctx, b)?,
            timestep,
            dfsph,
        }))
    })
}

impl Simulation {
    /// Uploads the initial particles and runs the analysis stages once, so the first frame
    /// already has densities, normals and surface classes.
    pub fn new(ctx: &GpuContext, setup: &SimSetup) -> Result<Simulation> {
        let n = setup.params.num_particles as usize;
        if setup.pos.len() != n || setup.vel.len() != n {
            return Err(TidalError::Other(format!(
                "internal: {} positions and {} velocities for {n} particles",
                setup.pos.len(),
                setup.vel.len()
            )));
        }
        let mut step_cfg = setup.step;
        let levels = scan_level_count(setup.params.grid_dims[3], shader::SCAN_WORKGROUP_SIZE);
        step_cfg.num_args = timestep::args_words(levels) as u32;
        // Per-particle buffers hold the capacity (emitters); the stages see the live count.
        let capacity = setup.capacity.max(n as u32);
        let sized = SimParams { num_particles: capacity, ..setup.params };
        let buffers = Buffers::new(ctx, &sized, &setup.table, &step_cfg, shader::SCAN_WORKGROUP_SIZE, setup.diffuse.as_ref(), &setup.obstacles.packed);
        if capacity != n as u32 {
            ctx.queue.write_buffer(&buffers.params, 0, bytemuck::bytes_of(&setup.params));
        }
        if buffers.scan_levels.len() != levels {
            return Err(TidalError::Other(format!("internal: {} scan levels, {levels} expected", buffers.scan_levels.len())));
        }
        let ids: Vec<u32> = (0..n as u32).collect();
        ctx.queue.write_buffer(&buffers.pos, 0, bytemuck::cast_slice(&setup.pos));
        ctx.queue.write_buffer(&buffers.vel, 0, bytemuck::cast_slice(&setup.vel));
        ctx.queue.write_buffer(&buffers.ids, 0, bytemuck::cast_slice(&ids));
        let engine = engine(ctx, setup, &buffers, step_cfg)?;
        let motion = match (&engine, &setup.bodies) {
            (Engine::Gpu(_), Some(bo)) => Some((Box::new(motion::Motion::new(ctx, &buffers, &setup.params, bo, &setup.obstacles.packed)?), bo.clone())),
            _ => None,
        };
        let diffuse_gpu = match (&engine, setup.diffuse) {
            (Engine::Gpu(_), Some(d)) => Some(Box::new(diffuse::DiffuseStages::new(ctx, &buffers, d, n as u32)?)),
            _ => None,
        };
        let flow_gpu = match (&engine, &setup.flow) {
            (Engine::Gpu(_), Some(f)) => Some(Box::new(FlowStages {
                emitter: emitter::EmitterStage::new(ctx, &buffers, f, f.max_layers(f64::from(step_cfg.frame_len)))?,
                drain: if f.drains.is_empty() { None } else { Some(drain::DrainStage::new(ctx, &buffers, &f.drains, capacity)?) },
            })),
            _ => None,
        };
        let mut sim = Simulation {
            flow: setup.flow.clone(),
            flow_gpu,
            initial_particles: n as u32,
            capacity,
            params: setup.params,
            step_cfg,
            table: setup.table,
            steps: 0,
            frame_start: 0.0,
            tank: setup.tank,
            obstacles: setup.obstacles.solids.clone(),
            buffers,
            engine,
            diffuse: setup.diffuse,
            diffuse_gpu,
            motion,
            moving: setup.bodies.is_some(),
            moving_solids: setup.obstacles.packed.list.iter().map(|s| s.moving != 0).collect(),
        };
        if sim.flow.is_some() {
            // The layers due at time 0, and the drains, before the first frame.
            sim.flow_step(ctx, 0.0)?;
        }
        let mut rec = Recorder::untimed(ctx, "tidal.analyse");
        sim.encode_analyse(&mut rec)?;
        rec.submit();
        ctx.wait()?;
        Ok(sim)
    }

    /// DFSPH's statistics since the last call, or None for WCSPH: the CPU twin's, or on the GPU
    /// the stats buffer (accumulated since the frame opened; read, waiting for the GPU, and
    /// cleared). The frame driver reads the GPU's through the belt instead (`copy_solver_stats`).
    pub fn take_solver_stats_now(&mut self, ctx: &GpuContext) -> Result<Option<crate::progress::SolverStats>> {
        if self.params.solver != SOLVER_DFSPH {
            return Ok(None);
        }
        if let Engine::Gpu(_) = &self.engine {
            let v: Vec<DfsphStats> = readback::read_buffer(ctx, &self.buffers.dfsph_stats, 1)?;
            ctx.queue.write_buffer(&self.buffers.dfsph_stats, 0, bytemuck::bytes_of(&<DfsphStats as bytemuck::Zeroable>::zeroed()));
            return Ok(v.first().map(solver_stats));
        }
        Ok(self.take_solver_stats())
    }

    /// The CPU twin's DFSPH statistics since the last call; None for WCSPH and on the GPU
    /// (whose statistics come back with the frame's readbacks: `copy_solver_stats`).
    pub fn take_solver_stats(&mut self) -> Option<crate::progress::SolverStats> {
        let Engine::Cpu(twin) = &mut self.engine else {
            return None;
        };
        if twin.params.solver != SOLVER_DFSPH {
            return None;
        }
        let t = twin.take_stats();
        Some(solver_stats(&DfsphStats {
            substeps: t.steps,
            pressure_iterations: t.pressure_iterations,
            pressure_max: t.pressure_max,
            divergence_iterations: t.divergence_iterations,
            divergence_max: t.divergence_max,
            density_error: t.density_error,
            divergence_error: t.divergence_error,
            _pad0: 0,
        }))
    }

    /// Records the copy of the GPU's DFSPH statistics of this frame into the belt (None for
    /// WCSPH and on the CPU backend).
    pub fn copy_solver_stats(&self, ctx: &GpuContext, enc: &mut wgpu::CommandEncoder, belt: &mut ReadbackBelt) -> Option<Ticket> {
        match &self.engine {
            Engine::Gpu(k) if k.dfsph.is_some() => {
                Some(belt.copy_buffer(ctx, enc, &self.buffers.dfsph_stats, std::mem::size_of::<DfsphStats>() as u64))
            }
            _ => None,
        }
    }

    /// Records the copy of the solids (the moving obstacles' poses at the frame's end) into the
    /// belt; None without moving obstacles.
    pub fn copy_poses(&self, ctx: &GpuContext, enc: &mut wgpu::CommandEncoder, belt: &mut ReadbackBelt) -> Option<Ticket> {
        self.moving.then(|| belt.copy_buffer(ctx, enc, &self.buffers.solids, (self.moving_solids.len() * std::mem::size_of::<crate::gpu::types::SolidGpu>()) as u64))
    }

    /// The moving obstacles' poses in a copy of the solids buffer.
    pub fn poses_of(&self, solids: &[crate::gpu::types::SolidGpu]) -> Vec<crate::output::BodyPose> {
        solids
            .iter()
            .zip(&self.moving_solids)
            .enumerate()
            .filter(|(_, (_, m))| **m)
            .map(|(k, (s, _))| {
                // The rows m_k of the world-to-local rotation are the columns of R: R[j][k] = m_k[j].
                let m = [s.m0, s.m1, s.m2];
                let rotation = [0, 1, 2].map(|j| [m[0][j], m[1][j], m[2][j]]);
                crate::output::BodyPose { obstacle: k as u32, position: [s.trans[0], s.trans[1], s.trans[2]], rotation }
            })
            .collect()
    }

    /// Places the moving obstacles at `poses` for the renderer (a frame read from a particle
    /// cache; the steps are not run).
    pub fn set_poses(&self, ctx: &GpuContext, poses: &[crate::output::BodyPose]) {
        let size = std::mem::size_of::<crate::gpu::types::SolidGpu>() as u64;
        for p in poses.iter().filter(|p| self.moving_solids.get(p.obstacle as usize) == Some(&true)) {
            let r = &p.rotation;
            let col = |k: usize| [r[0][k], r[1][k], r[2][k], 0.0];
            let rows: [[f32; 4]; 4] = [col(0), col(1), col(2), [p.position[0], p.position[1], p.position[2], 0.0]];
            ctx.queue.write_buffer(&self.buffers.solids, u64::from(p.obstacle) * size, bytemuck::cast_slice(&rows));
        }
    }

    /// Whether the steps run on the CPU twins.
    pub fn on_cpu(&self) -> bool {
        matches!(self.engine, Engine::Cpu(_))
    }


    pub fn num_particles(&self) -> u32 {
        self.params.num_particles
    }

    /// Records one stage as its own compute pass (GPU backend only).
    pub fn encode_stage(&self, rec: &mut Recorder, stage: Stage) -> Result<()> {
        let Engine::Gpu(k) = &self.engine else {
            return Err(TidalError::Other(format!("internal: stage {} recorded for the GPU on a CPU-backend simulation", stage.name())));
        };
        if Stage::DIFFUSE.contains(&stage) || matches!(stage, Stage::Emitter | Stage::Drain) {
            return Err(TidalError::Other(format!("internal: {} runs once per frame (encode_diffuse), not as a substep stage", stage.name())));
        }
        let n = self.params.num_particles;
        let cells = self.params.grid_dims[3];
        if stage == Stage::Sort {
            k.sort.encode_clears(rec.encoder(), &self.buffers);
        }
        if matches!(stage, Stage::Motion | Stage::Rigid | Stage::Contact) {
            return Err(TidalError::Other(format!("internal: {} runs in controlled substeps only (encode_substeps)", stage.name())));
        }
        let iters = self.params.max_iterations;
        let b = &self.buffers;
        let d = k.dfsph.as_deref();
        if matches!(stage, Stage::Factor | Stage::Divergence | Stage::Nonpressure | Stage::Pressure) && d.is_none() {
            return Err(TidalError::Other(format!("internal: DFSPH stage {} recorded on a WCSPH simulation", stage.name())));
        }
        rec.pass(stage.name(), |pass| match (stage, d) {
            (Stage::Factor, Some(d)) => d.factor.dispatch(pass, n),
            (Stage::Divergence, Some(d)) => d.divergence.encode(pass, b, iters),
            (Stage::Nonpressure, Some(d)) => d.nonpressure.dispatch(pass, n),
            (Stage::Pressure, Some(d)) => d.pressure.encode(pass, b, iters),
            (Stage::Factor | Stage::Divergence | Stage::Nonpressure | Stage::Pressure, None) => {}
            (stage, _) => match stage {
            Stage::Timestep => k.timestep.encode_direct(pass, n),
            Stage::Cells => k.cells.dispatch(pass, n),
            Stage::Sort => k.sort.encode(pass, n),
            Stage::Ranges => k.ranges.dispatch(pass, cells),
            Stage::Density => k.density.dispatch(pass, n),
            Stage::Normals => k.normals.dispatch(pass, n),
            Stage::Forces => k.forces.dispatch(pass, n),
            Stage::Integrate => k.integrate.dispatch(pass, n),
            Stage::Factor | Stage::Divergence | Stage::Nonpressure | Stage::Pressure => {}
            Stage::DiffusePotential | Stage::DiffuseSpawn | Stage::DiffuseAdvect | Stage::DiffuseCompact => {}
            Stage::Emitter | Stage::Drain | Stage::Motion | Stage::Rigid | Stage::Contact => {}
            },
        })
    }

    /// Records one full time step at the controller's current dt, stage by stage in the
    /// paper's order (no controller: tests and benchmarks of the stages).
    pub fn encode_step(&self, rec: &mut Recorder) -> Result<()> {
        for stage in &Stage::of_solver(self.params.solver)[1..] {
            self.encode_stage(rec, *stage)?;
        }
        Ok(())
    }

    /// Records cells through normals on the current state and copies the sorted state back,
    /// without advancing time: afterwards every buffer describes the same particle per slot.
    pub fn encode_analyse(&mut self, rec: &mut Recorder) -> Result<()> {
        if let Engine::Cpu(twin) = &mut self.engine {
            twin.analyse();
            upload_twin(rec.ctx(), &self.buffers, twin);
            return Ok(());
        }
        let dfsph = self.params.solver == SOLVER_DFSPH;
        let density = if dfsph { Stage::Factor } else { Stage::Density };
        for stage in [Stage::Cells, Stage::Sort, Stage::Ranges, density, Stage::Normals] {
            self.encode_stage(rec, stage)?;
        }
        let b = &self.buffers;
        let n = self.params.num_particles as u64;
        let enc = rec.encoder();
        enc.copy_buffer_to_buffer(&b.pos_s, 0, &b.pos, 0, n * 16);
        enc.copy_buffer_to_buffer(&b.vel_s, 0, &b.vel, 0, n * 16);
        enc.copy_buffer_to_buffer(&b.ids_s, 0, &b.ids, 0, n * 4);
        if dfsph {
            // The warm starts, gathered into the sorted order by the factor stage (the twin's `analyse`).
            enc.copy_buffer_to_buffer(&b.dfsph_kw, 0, &b.kappa, 0, n * 4);
            enc.copy_buffer_to_buffer(&b.dfsph_kvw, 0, &b.kappa_v, 0, n * 4);
        }
        Ok(())
    }

    /// Records one stage of a controlled substep, its dispatch sizes read from the
    /// controller's arguments (GPU backend only).
    fn encode_stage_indirect(&self, rec: &mut Recorder, k: &GpuStages, stage: Stage) -> Result<()> {
        let args = &self.buffers.step_args;
        let p = timestep::slot_offset(timestep::SLOT_PARTICLES);
        let c = timestep::slot_offset(timestep::SLOT_CELLS);
        let iters = self.params.max_iterations;
        let b = &self.buffers;
        let d = k.dfsph.as_deref();
        rec.pass(stage.name(), |pass| match (stage, d) {
            (Stage::Factor, Some(d)) => d.factor.dispatch_indirect(pass, args, p),
            (Stage::Divergence, Some(d)) => d.divergence.encode(pass, b, iters),
            (Stage::Nonpressure, Some(d)) => d.nonpressure.dispatch_indirect(pass, args, p),
            (Stage::Pressure, Some(d)) => d.pressure.encode(pass, b, iters),
            (Stage::Factor | Stage::Divergence | Stage::Nonpressure | Stage::Pressure, None) => {}
            (stage, _) => match stage {
            Stage::Timestep => k.timestep.encode(pass, args),
            Stage::Cells => k.cells.dispatch_indirect(pass, args, p),
            Stage::Sort => {
                k.timestep.encode_clear(pass, args);
                k.sort.encode_indirect(pass, args, p, &k.timestep.level_offsets);
            }
            Stage::Ranges => k.ranges.dispatch_indirect(pass, args, c),
            Stage::Density => k.density.dispatch_indirect(pass, args, p),
            Stage::Normals => k.normals.dispatch_indirect(pass, args, p),
            Stage::Forces => k.forces.dispatch_indirect(pass, args, p),
            Stage::Integrate => k.integrate.dispatch_indirect(pass, args, p),
            Stage::Factor | Stage::Divergence | Stage::Nonpressure | Stage::Pressure => {}
            Stage::DiffusePotential | Stage::DiffuseSpawn | Stage::DiffuseAdvect | Stage::DiffuseCompact => {}
            Stage::Emitter | Stage::Drain | Stage::Motion | Stage::Rigid | Stage::Contact => {}
            },
        })
    }

    /// Records the opening of a frame: the controller's time within the frame and its
    /// substep count go back to 0 (on the CPU backend, the twin's).
    pub fn encode_begin(&mut self, rec: &mut Recorder) -> Result<()> {
        if let Some(m) = self.tank {
            // The tank's phase at the frame's start, in f64 (an f32 time would drift).
            self.params.tank_phase = m.phase(self.frame_start) as f32;
            match &mut self.engine {
                Engine::Cpu(twin) => twin.params.tank_phase = self.params.tank_phase,
                Engine::Gpu(_) => rec.ctx().queue.write_buffer(
                    &self.buffers.params,
                    std::mem::offset_of!(SimParams, tank_phase) as u64,
                    bytemuck::bytes_of(&self.params.tank_phase),
                ),
            }
        }
        match (&mut self.motion, &mut self.engine) {
            (Some((m, host)), _) => m.write_clock(rec.ctx(), host, self.frame_start),
            (None, Engine::Cpu(twin)) => {
                if let Some(b) = &mut twin.bodies {
                    b.set_clock(self.frame_start);
                }
            }
            _ => {}
        }
        self.frame_start += f64::from(self.step_cfg.frame_len);
        match &mut self.engine {
            Engine::Cpu(twin) => {
                twin.begin_frame();
                Ok(())
            }
            Engine::Gpu(k) => {
                if k.dfsph.is_some() {
                    // The frame's solver statistics start from zero.
                    rec.encoder().clear_buffer(&self.buffers.dfsph_stats, 0, None);
                }
                rec.pass(Stage::Timestep.name(), |pass| k.timestep.encode_begin(pass))
            }
        }
    }

    /// Records `substeps` controlled substeps of the frame opened by `encode_begin`; those past
    /// the frame's end are skipped on the GPU. With `keys_uploaded` the first skips the cells
    /// stage because the cell ids were computed on the CPU and uploaded (hybrid hashing). On the
    /// CPU backend the twin runs them now, stopping at the frame's end, and uploads its state;
    /// returns how many ran there (on the GPU: how many were recorded).
    pub fn encode_substeps(&mut self, rec: &mut Recorder, substeps: u32, keys_uploaded: bool) -> Result<u32> {
        if let Engine::Cpu(twin) = &mut self.engine {
            let mut ran = 0;
            for _ in 0..substeps {
                if !twin.substep_timed(&mut |stage, ms| rec.host.add(stage, ms, Clock::Host)) {
                    break;
                }
                ran += 1;
            }
            upload_twin(rec.ctx(), &self.buffers, twin);
            return Ok(ran);
        }
        let Engine::Gpu(k) = &self.engine else { unreachable!() };
        for i in 0..substeps {
            self.encode_stage_indirect(rec, k, Stage::Timestep)?;
            if let Some((m, _)) = &self.motion {
                m.encode(rec)?;
            }
            if !(i == 0 && keys_uploaded) {
                self.encode_stage_indirect(rec, k, Stage::Cells)?;
            }
            for stage in &Stage::of_solver(self.params.solver)[2..] {
                if let (Stage::Integrate, Some((m, bo))) = (stage, &self.motion) {
                    if let Some(r) = &m.rigid {
                        r.encode(rec, bo.cfg.num_bodies)?;
                    }
                    if let Some(c) = &m.contact {
                        c.encode(rec)?;
                    }
                }
                self.encode_stage_indirect(rec, k, *stage)?;
            }
        }
        Ok(substeps)
    }

    /// Records the frame's diffuse stages (sim/diffuse) after its substeps, with the frame's
    /// elapsed time as their step; on the CPU backend the twins run now (timed as host rows) and
    /// their particles are uploaded for the renderer. Nothing when `[diffuse]` is off.
    pub fn encode_diffuse(&mut self, rec: &mut Recorder) -> Result<()> {
        if let Engine::Cpu(twin) = &mut self.engine {
            if let Some(state) = twin.diffuse_step(&mut |stage, ms| rec.host.add(stage, ms, Clock::Host)) {
                diffuse::upload_state(rec.ctx(), &self.buffers, state);
            }
            return Ok(());
        }
        match &self.diffuse_gpu {
            Some(d) => d.encode(rec, &self.buffers),
            None => Ok(()),
        }
    }

    /// Reads the diffuse particles back, waiting for the GPU (None when `[diffuse]` is off).
    pub fn read_diffuse(&self, ctx: &GpuContext) -> Result<Option<crate::cpu::diffuse::DiffuseState>> {
        if self.diffuse.is_none() {
            return Ok(None);
        }
        diffuse::read_state(ctx, &self.buffers).map(Some)
    }

    /// The CPU backend's controller state (the GPU's is read back with `copy_step_state`).
    pub fn cpu_step_state(&self) -> Option<StepState> {
        match &self.engine {
            Engine::Cpu(twin) => Some(twin.step),
            Engine::Gpu(_) => None,
        }
    }

    /// Records the copy of the controller's state into the belt.
    pub fn copy_step_state(&self, ctx: &GpuContext, enc: &mut wgpu::CommandEncoder, belt: &mut ReadbackBelt) -> Ticket {
        belt.copy_buffer(ctx, enc, &self.buffers.step_state, std::mem::size_of::<StepState>() as u64)
    }

    /// Reads the controller's state, waiting for it.
    pub fn read_step_state(&self, ctx: &GpuContext) -> Result<StepState> {
        let v: Vec<StepState> = readback::read_buffer(ctx, &self.buffers.step_state, 1)?;
        v.first().copied().ok_or_else(|| TidalError::Device("internal: empty step state readback".into()))
    }

    /// Records one controlled substep of the frame opened by `encode_begin`, waits for it and
    /// returns the controller's state after it (`done` set on the frame's last substep; a
    /// substep after that changes nothing). For tests, which follow dt substep by substep.
    pub fn substep(&mut self, ctx: &GpuContext) -> Result<StepState> {
        let mut rec = Recorder::untimed(ctx, "tidal.substep");
        self.encode_substeps(&mut rec, 1, false)?;
        rec.submit();
        match self.cpu_step_state() {
            Some(s) => Ok(s),
            None => self.read_step_state(ctx),
        }
    }

    /// `encode_begin` on its own submission.
    pub fn begin_frame(&mut self, ctx: &GpuContext) -> Result<()> {
        let mut rec = Recorder::untimed(ctx, "tidal.begin");
        self.encode_begin(&mut rec)?;
        rec.submit();
        Ok(())
    }

    /// Simulates one whole frame (1 / fps) with the controller, in chunks of at most
    /// `timestep::MAX_CHUNK` substeps, and waits for it; returns the controller's state at its end.
    pub fn advance_frame(&mut self, ctx: &GpuContext) -> Result<StepState> {
        self.begin_frame(ctx)?;
        let mut estimate = u64::from(self.step_cfg.substeps.max(1));
        loop {
            let mut rec = Recorder::untimed(ctx, "tidal.substeps");
            self.encode_substeps(&mut rec, timestep::chunk_size(estimate, u64::MAX, timestep::MAX_CHUNK), false)?;
            rec.submit();
            let s = match self.cpu_step_state() {
                Some(s) => s,
                None => self.read_step_state(ctx)?,
            };
            if s.done != 0 {
                self.steps += u64::from(s.substeps);
                if self.flow.is_some() {
                    self.flow_step(ctx, self.frame_start)?;
                }
                if self.diffuse.is_some() {
                    let mut rec = Recorder::untimed(ctx, "tidal.diffuse");
                    self.encode_diffuse(&mut rec)?;
                    rec.submit();
                    ctx.wait()?;
                }
                return Ok(s);
            }
            estimate = timestep::remaining_estimate(&self.step_cfg, &s);
        }
    }

    /// Runs `substeps` time steps at the controller's current dt (`params.dt` unless a
    /// controlled frame ran: a fixed plan) and waits for them. For tests.
    pub fn advance(&mut self, ctx: &GpuContext, substeps: u32) -> Result<()> {
        if let Engine::Cpu(twin) = &mut self.engine {
            for _ in 0..substeps {
                twin.step();
            }
            upload_twin(ctx, &self.buffers, twin);
            self.steps += substeps as u64;
            return ctx.wait();
        }
        for _ in 0..substeps {
            let mut rec = Recorder::untimed(ctx, "tidal.advance");
            self.encode_step(&mut rec)?;
            rec.submit();
        }
        self.steps += substeps as u64;
        ctx.wait()
    }

    /// Reads the non-finite flags; an error names the stage that produced the value.
    pub fn check_flags(&self, ctx: &GpuContext, frame: u32, first_step: u64) -> Result<()> {
        let flags: Vec<u32> = readback::read_buffer(ctx, &self.buffers.flags, 1)?;
        self.flags_error(flags.first().copied().unwrap_or(0), frame, first_step)
    }

    /// Records the copy of the whole particle state into the belt (exports, health).
    pub fn copy_state(&self, ctx: &GpuContext, enc: &mut wgpu::CommandEncoder, belt: &mut ReadbackBelt) -> StateReadback {
        let n = self.params.num_particles as u64;
        let b = &self.buffers;
        StateReadback {
            pos: belt.copy_buffer(ctx, enc, &b.pos, n * 16),
            vel: belt.copy_buffer(ctx, enc, &b.vel, n * 16),
            ids: belt.copy_buffer(ctx, enc, &b.ids, n * 4),
            dens: belt.copy_buffer(ctx, enc, &b.dens, n * 8),
            normal: belt.copy_buffer(ctx, enc, &b.normal, n * 16),
            diffuse: self.diffuse.map(|d| diffuse::copy_state(ctx, enc, belt, b, d.capacity)),
        }
    }

    /// Records the copy of the non-finite flags into the belt.
    pub fn copy_flags(&self, ctx: &GpuContext, enc: &mut wgpu::CommandEncoder, belt: &mut ReadbackBelt) -> Ticket {
        belt.copy_buffer(ctx, enc, &self.buffers.flags, 4)
    }

    /// An error naming the stages of a non-zero flag word, for the steps `first_step..` up to now.
    pub fn flags_error(&self, flags: u32, frame: u32, first_step: u64) -> Result<()> {
        if flags == 0 {
            return Ok(());
        }
        Err(TidalError::NonFinite { stage: shader::flag_stages(flags), frame, first_step, last_step: self.steps.max(1) - 1 })
    }

    /// Reads the whole particle state back, waiting for it (tests, start-up).
    pub fn read_state(&self, ctx: &GpuContext) -> Result<GpuState> {
        let mut belt = ReadbackBelt::new();
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let r = self.copy_state(ctx, &mut enc, &mut belt);
        let index = ctx.queue.submit([enc.finish()]);
        belt.mapped(&index);
        r.take(ctx, &mut belt)
    }

    /// Writes a whole particle state (as `read_state` returns it, or as a cache holds it) into
    /// the buffers the renderer and readbacks use, for rendering a loaded frame: positions,
    /// velocities, ids, (rho, p) and (n, class). It does not touch the step engine's own state
    /// (the CPU backend's twin), so no step may follow it.
    pub fn load_state(&mut self, ctx: &GpuContext, s: &GpuState) -> Result<()> {
        if self.flow.is_some() && s.pos.len() <= self.capacity as usize && s.pos.len() != self.params.num_particles as usize {
            // A cached frame of a scene with emitters or drains: its own count.
            self.set_count(ctx, s.pos.len() as u32);
        }
        let n = self.params.num_particles as usize;
        let lens = [s.pos.len(), s.vel.len(), s.ids.len(), s.dens.len(), s.normal.len()];
        if lens.iter().any(|&l| l != n) {
            return Err(TidalError::Other(format!("a loaded state has {lens:?} entries (pos, vel, ids, dens, normal) for {n} particles")));
        }
        let b = &self.buffers;
        ctx.queue.write_buffer(&b.pos, 0, bytemuck::cast_slice(&s.pos));
        ctx.queue.write_buffer(&b.vel, 0, bytemuck::cast_slice(&s.vel));
        ctx.queue.write_buffer(&b.ids, 0, bytemuck::cast_slice(&s.ids));
        ctx.queue.write_buffer(&b.dens, 0, bytemuck::cast_slice(&s.dens));
        ctx.queue.write_buffer(&b.normal, 0, bytemuck::cast_slice(&s.normal));
        if let (Some(d), Some(dp)) = (&s.diffuse, &self.diffuse) {
            // A cached frame's diffuse particles, up to this run's capacity.
            let mut d = d.clone();
            d.pos.truncate(dp.capacity as usize);
            d.vel.truncate(dp.capacity as usize);
            diffuse::upload_state(ctx, b, &d);
        }
        Ok(())
    }

    /// Replaces positions and velocities (current order) and resets ids to 0..n. For tests.
    pub fn upload(&self, ctx: &GpuContext, pos: &[[f32; 4]], vel: &[[f32; 4]]) {
        let ids: Vec<u32> = (0..pos.len() as u32).collect();
        ctx.queue.write_buffer(&self.buffers.pos, 0, bytemuck::cast_slice(pos));
        ctx.queue.write_buffer(&self.buffers.vel, 0, bytemuck::cast_slice(vel));
        ctx.queue.write_buffer(&self.buffers.ids, 0, bytemuck::cast_slice(&ids));
    }
}

impl DfsphStages {
    /// Builds the kernels and uploads the boundary particles (binned on the host at setup, as
    /// `cpu::dfsph::Boundary::new` does) and the solves' dispatch sizes.
    fn new(ctx: &GpuContext, b: &Buffers, setup: &SimSetup) -> Result<DfsphStages> {
        let p = &setup.params;
        let d = DfsphStages {
            factor: factor::build(ctx, b)?,
            divergence: divergence::build(ctx, b)?,
            nonpressure: nonpressure::Nonpressure::new(ctx, b, p)?,
            pressure: pressure::build(ctx, b)?,
        };
        if setup.boundary.len() != p.num_boundary as usize {
            return Err(TidalError::Other(format!("internal: {} boundary particles, params say {}", setup.boundary.len(), p.num_boundary)));
        }
        let bnd = match &setup.bodies {
            Some(bo) => crate::cpu::dfsph::Boundary::moving(p, &bo.world, &bo.wvel),
            None => crate::cpu::dfsph::Boundary::new(p, &setup.boundary),
        };
        ctx.queue.write_buffer(&b.bnd_pos, 0, bytemuck::cast_slice(&bnd.pos));
        ctx.queue.write_buffer(&b.bnd_vel, 0, bytemuck::cast_slice(&bnd.vel));
        if !bnd.ranges.is_empty() {
            ctx.queue.write_buffer(&b.bnd_ranges, 0, bytemuck::cast_slice(&bnd.ranges));
        }
        // The `boundary` kernel runs only under Adami's wall pressure (else empty dispatches).
        let nb = if p.wall_pressure == crate::cpu::dfsph::WALL_ADAMI { p.num_boundary } else { 0 };
        let on = [d.pressure.args_on(p.num_particles), d.pressure.boundary_args_on(nb)];
        if [d.divergence.args_on(p.num_particles), d.divergence.boundary_args_on(nb)] != on {
            return Err(TidalError::Other("internal: the two DFSPH solves dispatch differently".into()));
        }
        ctx.queue.write_buffer(&b.dfsph_args_on, 0, bytemuck::cast_slice(&on));
        Ok(d)
    }
}

/// `SolverStats` (means per substep) of summed DFSPH statistics.
pub fn solver_stats(t: &DfsphStats) -> crate::progress::SolverStats {
    let n = t.substeps.max(1) as f32;
    crate::progress::SolverStats {
        substeps: t.substeps,
        pressure_iterations_mean: t.pressure_iterations as f32 / n,
        pressure_iterations_max: t.pressure_max,
        divergence_iterations_mean: t.divergence_iterations as f32 / n,
        divergence_iterations_max: t.divergence_max,
        density_error: t.density_error,
        divergence_error: t.divergence_error,
    }
}

/// The particle state on its way back through the belt.
pub struct StateReadback {
    pos: Ticket,
    vel: Ticket,
    ids: Ticket,
    dens: Ticket,
    normal: Ticket,
    diffuse: Option<diffuse::DiffuseReadback>,
}

impl StateReadback {
    pub fn take(self, ctx: &GpuContext, belt: &mut ReadbackBelt) -> Result<GpuState> {
        Ok(GpuState {
            pos: belt.take_as(ctx, self.pos)?,
            vel: belt.take_as(ctx, self.vel)?,
            ids: belt.take_as(ctx, self.ids)?,
            dens: belt.take_as(ctx, self.dens)?,
            normal: belt.take_as(ctx, self.normal)?,
            diffuse: match self.diffuse {
                Some(d) => Some(d.take(ctx, belt)?),
                None => None,
            },
        })
    }
}

impl GpuState {
    /// Health numbers of this state (see `progress::Health`).
    pub fn health(&self, params: &SimParams, dt: f32) -> crate::progress::Health {
        let mut h = crate::progress::Health { dt, particles: self.pos.len() as u32, ..Default::default() };
        let mut sum = 0.0f64;
        let mut cnt = 0u32;
        for (i, v) in self.vel.iter().enumerate() {
            let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            h.max_speed = h.max_speed.max(s);
            let class = self.normal.get(i).map(|n| n[3]).unwrap_or(0.0);
            if class > 1.5 {
                h.spray += 1;
                continue;
            }
            if class > 0.5 {
                // Surface particles lack neighbours by definition; their density deficit is
                // not a compression error, so the error is measured over interior particles.
                h.surface += 1;
                continue;
            }
            let rho = self.dens.get(i).map(|d| d[0]).unwrap_or(params.rest_density);
            let e = (rho - params.rest_density).abs() / params.rest_density;
            h.density_err_max = h.density_err_max.max(e);
            sum += e as f64;
            cnt += 1;
        }
        h.density_err_mean = if cnt > 0 { (sum / cnt as f64) as f32 } else { 0.0 };
        h.cfl = h.max_speed * dt / params.h;
        h
    }
}

/// Emitters and drains (`sim::emitter`, `sim::drain`): the particle count changes at frame ends.
impl Simulation {
    /// The live count becomes `n`: the parameters' loop bound and the controller's running
    /// arguments of the per-particle stages (and DFSPH's solves'), applied before the next
    /// submission.
    pub fn set_count(&mut self, ctx: &GpuContext, n: u32) {
        self.params.num_particles = n;
        match &mut self.engine {
            Engine::Cpu(twin) => twin.params.num_particles = n,
            Engine::Gpu(k) => {
                let off = std::mem::offset_of!(SimParams, num_particles) as u64;
                ctx.queue.write_buffer(&self.buffers.params, off, bytemuck::bytes_of(&n));
                let (particles, _) = k.sort.args(n);
                let words = [particles, particles].concat();
                ctx.queue.write_buffer(&self.buffers.step_args_on, timestep::slot_offset(timestep::SLOT_REDUCE), bytemuck::cast_slice(&words));
                if let Some(d) = &k.dfsph {
                    ctx.queue.write_buffer(&self.buffers.dfsph_args_on, 0, bytemuck::cast_slice(&d.pressure.args_on(n)));
                }
            }
        }
    }

    /// Records the drain stage (GPU), or runs its twin (CPU, timed as a host row); false when
    /// the scene has no drain. The count is then `drain_count`'s.
    pub fn encode_drain(&mut self, rec: &mut Recorder) -> Result<bool> {
        let Some(flow) = &self.flow else { return Ok(false) };
        if flow.drains.is_empty() {
            return Ok(false);
        }
        match &mut self.engine {
            Engine::Cpu(twin) => {
                let t0 = std::time::Instant::now();
                crate::cpu::drain::drain(&flow.drains, &mut twin.pos, &mut twin.vel, &mut twin.id, &mut twin.kappa, &mut twin.kappa_v);
                rec.host.add(Stage::Drain.name(), t0.elapsed().as_secs_f64() * 1e3, Clock::Host);
            }
            Engine::Gpu(_) => {
                if let Some(d) = self.flow_gpu.as_ref().and_then(|f| f.drain.as_ref()) {
                    d.encode(rec, &self.buffers, self.params.num_particles)?;
                }
            }
        }
        Ok(true)
    }

    /// The live count after `encode_drain` (submitted): on the GPU read back, waiting for it.
    pub fn drain_count(&self, ctx: &GpuContext) -> Result<u32> {
        match (&self.engine, self.flow_gpu.as_ref().and_then(|f| f.drain.as_ref())) {
            (Engine::Cpu(twin), _) => Ok(twin.pos.len() as u32),
            (Engine::Gpu(_), Some(d)) => {
                let v: Vec<u32> = readback::read_buffer(ctx, &d.count, 1)?;
                v.first().copied().ok_or_else(|| TidalError::Device("internal: empty drain count readback".into()))
            }
            (Engine::Gpu(_), None) => Ok(self.params.num_particles),
        }
    }

    /// Records the layers due by time `t` (s) after a drain left `n` particles, sets the new
    /// count and, when it changed, re-analyses the state (densities, normals, sorted order) as
    /// at setup. On the CPU backend the twins run now.
    pub fn encode_emit(&mut self, rec: &mut Recorder, t: f64, n: u32) -> Result<emitter::FlowReport> {
        let Some(flow) = &mut self.flow else { return Ok(Default::default()) };
        let old = self.params.num_particles;
        let (layers, mut report) = flow.due(t, n);
        report.removed = old.saturating_sub(n);
        self.encode_emitter_stage(rec, &layers)?;
        let total = n + report.emitted;
        if total != old || report.removed > 0 {
            self.set_count(rec.ctx(), total);
            self.encode_analyse(rec)?;
        }
        Ok(report)
    }

    /// Records the emitter stage for `layers` (GPU), or runs its twin (CPU, timed as a host
    /// row); the count is left to the caller (`set_count`).
    pub fn encode_emitter_stage(&mut self, rec: &mut Recorder, layers: &[emitter::EmitLayer]) -> Result<()> {
        let Some(flow) = &self.flow else { return Ok(()) };
        if layers.is_empty() {
            return Ok(());
        }
        match &mut self.engine {
            Engine::Cpu(twin) => {
                let t0 = std::time::Instant::now();
                crate::cpu::emitter::emit(layers, &flow.points, &mut twin.pos, &mut twin.vel, &mut twin.id, &mut twin.kappa, &mut twin.kappa_v);
                rec.host.add(Stage::Emitter.name(), t0.elapsed().as_secs_f64() * 1e3, Clock::Host);
            }
            Engine::Gpu(_) => {
                if let Some(f) = self.flow_gpu.as_mut() {
                    f.emitter.encode(rec, &self.buffers, layers)?;
                }
            }
        }
        Ok(())
    }

    /// A frame end's drain and emission on their own submissions, waiting for them.
    pub fn flow_step(&mut self, ctx: &GpuContext, t: f64) -> Result<emitter::FlowReport> {
        let mut rec = Recorder::untimed(ctx, "tidal.drain");
        let drained = self.encode_drain(&mut rec)?;
        rec.submit();
        let n = if drained { self.drain_count(ctx)? } else { self.params.num_particles };
        let mut rec = Recorder::untimed(ctx, "tidal.emitter");
        let r = self.encode_emit(&mut rec, t, n)?;
        rec.submit();
        ctx.wait()?;
        Ok(r)
    }
}

/// Checkpoints (`crate::checkpoint`): the state a resumed run needs to continue bit for bit.
impl Simulation {
    /// Which engine's state a checkpoint holds: a GPU state cannot resume on the CPU twins.
    pub fn engine_name(&self) -> &'static str {
        if self.on_cpu() { "cpu" } else { "gpu" }
    }

    /// The whole simulation state as named byte sections: every buffer in
    /// `buffers::CHECKPOINT` (GPU backend) or the CPU twin's vectors (CPU backend). Waits for
    /// the GPU; call it between frames.
    pub fn save_state(&self, ctx: &GpuContext) -> Result<Vec<(String, Vec<u8>)>> {
        let flow = self.flow.as_ref().map(|f| ("flow".to_string(), bytemuck::cast_slice(&f.words(self.params.num_particles)).to_vec()));
        if let Engine::Cpu(twin) = &self.engine {
            return Ok(twin.save_state().into_iter().chain(flow).collect());
        }
        let mut out: Vec<(String, Vec<u8>)> = flow.into_iter().collect();
        for &name in buffers::CHECKPOINT {
            let buf = self.buffers.by_name(name).ok_or_else(|| TidalError::Other(format!("internal: no buffer `{name}` to checkpoint")))?;
            out.push((name.to_string(), readback::read_buffer::<u8>(ctx, buf, buf.size() as usize)?));
        }
        if let Some((m, _)) = &self.motion {
            // The moving bodies' state (a dynamic body's pose and velocities live only here).
            out.push(("bodies".into(), readback::read_buffer::<u8>(ctx, &m.bodies, m.bodies.size() as usize)?));
            out.push(("solids".into(), readback::read_buffer::<u8>(ctx, &self.buffers.solids, self.buffers.solids.size() as usize)?));
        }
        Ok(out)
    }

    /// Puts back a state from `save_state` and the step count it was taken at (applied before
    /// the next submission).
    pub fn restore_state(&mut self, ctx: &GpuContext, sections: &[(String, Vec<u8>)], steps: u64) -> Result<()> {
        if let Some(f) = &mut self.flow {
            // The live count, next id and each emitter's progress at the checkpoint.
            let bytes = section(sections, "flow")?;
            let words: Vec<u32> = bytes.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            let n = f.restore(&words)?;
            if n > self.capacity {
                return Err(TidalError::Other(format!("checkpoint: {n} particles, this run's buffers hold {}", self.capacity)));
            }
            self.set_count(ctx, n);
        }
        if let Engine::Cpu(twin) = &mut self.engine {
            twin.restore_state(sections)?;
            upload_twin(ctx, &self.buffers, twin);
            if let Some(d) = &twin.diffuse {
                diffuse::upload_state(ctx, &self.buffers, &d.state);
            }
            self.steps = steps;
            return Ok(());
        }
        for &name in buffers::CHECKPOINT {
            let buf = self.buffers.by_name(name).ok_or_else(|| TidalError::Other(format!("internal: no buffer `{name}` to restore")))?;
            let bytes = section(sections, name)?;
            if bytes.len() as u64 != buf.size() {
                return Err(TidalError::Other(format!("checkpoint: buffer `{name}` has {} bytes, the simulation's has {}", bytes.len(), buf.size())));
            }
            ctx.queue.write_buffer(buf, 0, bytes);
        }
        if let Some((m, _)) = &self.motion {
            for (name, buf) in [("bodies", &m.bodies), ("solids", &self.buffers.solids)] {
                let bytes = section(sections, name)?;
                if bytes.len() as u64 != buf.size() {
                    return Err(TidalError::Other(format!("checkpoint: `{name}` has {} bytes, the simulation's has {}", bytes.len(), buf.size())));
                }
                ctx.queue.write_buffer(buf, 0, bytes);
            }
        }
        self.steps = steps;
        Ok(())
    }
}

/// The bytes of section `name`; an error when the checkpoint lacks it.
pub fn section<'a>(sections: &'a [(String, Vec<u8>)], name: &str) -> Result<&'a [u8]> {
    sections
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, b)| b.as_slice())
        .ok_or_else(|| TidalError::Other(format!("checkpoint: no `{name}` section (written by another tidal version?)")))
}

/// Levels of the sort's prefix sum over `cells` counters in blocks of `wg` (as `Buffers::new`).
fn scan_level_count(cells: u32, wg: u32) -> usize {
    let mut len = cells;
    let mut levels = 1;
    loop {
        let blocks = len.div_ceil(wg).max(1);
        if blocks == 1 {
            return levels;
        }
        levels += 1;
        len = blocks;
    }
}
