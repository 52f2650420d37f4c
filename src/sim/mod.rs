//! The SPH simulation on the GPU. `Simulation::step` records one time step in the paper's
//! order (Figure 1): cells, sort, ranges, density, normals, forces, integrate. The particle
//! buffers stay on the GPU; the renderer binds them directly.

pub mod boundary;
pub mod buffers;
pub mod cells;
pub mod density;
pub mod forces;
pub mod hybrid;
pub mod integrate;
pub mod normals;
pub mod ranges;
pub mod setup;
pub mod sort;

use crate::error::{Result, TidalError};
use crate::gpu::timer::Recorder;
use crate::gpu::types::{SimParams, WALL_TABLE_LEN};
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
}

impl Stage {
    pub const ALL: [Stage; 7] =
        [Stage::Cells, Stage::Sort, Stage::Ranges, Stage::Density, Stage::Normals, Stage::Forces, Stage::Integrate];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Cells => "cells",
            Stage::Sort => "sort",
            Stage::Ranges => "ranges",
            Stage::Density => "density",
            Stage::Normals => "normals",
            Stage::Forces => "forces",
            Stage::Integrate => "integrate",
        }
    }
}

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
}

/// Where the steps run: the GPU stages, or their CPU twins (whose state is uploaded into the
/// same buffers after every batch of steps, so the renderer and readbacks do not care).
enum Engine {
    Gpu(Box<GpuStages>),
    Cpu(Box<CpuSim>),
}

pub struct Simulation {
    pub params: SimParams,
    pub table: [[f32; 4]; WALL_TABLE_LEN],
    pub buffers: Buffers,
    /// Substeps taken so far.
    pub steps: u64,
    engine: Engine,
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
        let buffers = Buffers::new(ctx, &setup.params, &setup.table, shader::SCAN_WORKGROUP_SIZE);
        let ids: Vec<u32> = (0..n as u32).collect();
        ctx.queue.write_buffer(&buffers.pos, 0, bytemuck::cast_slice(&setup.pos));
        ctx.queue.write_buffer(&buffers.vel, 0, bytemuck::cast_slice(&setup.vel));
        ctx.queue.write_buffer(&buffers.ids, 0, bytemuck::cast_slice(&ids));
        let b = &buffers;
        let cpu = match setup.backend {
            Backend::Cpu => true,
            Backend::Gpu => false,
            Backend::Auto => ctx.info.device_type == wgpu::DeviceType::Cpu,
        };
        // DFSPH's GPU stages are not written yet: it runs on its CPU twins on every adapter.
        let cpu = cpu || setup.params.solver == crate::gpu::types::SOLVER_DFSPH;
        let engine = if cpu {
            let mut twin = CpuSim::new(setup.params, setup.pos.clone(), setup.vel.clone()).with_boundary(&setup.boundary);
            twin.table = setup.table;
            Engine::Cpu(Box::new(twin))
        } else {
            Engine::Gpu(Box::new(GpuStages {
                cells: cells::build(ctx, b)?,
                sort: sort::Sort::new(ctx, b)?,
                ranges: ranges::build(ctx, b)?,
                density: density::build(ctx, b)?,
                normals: normals::build(ctx, b)?,
                forces: forces::build(ctx, b)?,
                integrate: integrate::build(ctx, b)?,
            }))
        };
        let mut sim = Simulation { params: setup.params, table: setup.table, steps: 0, buffers, engine };
        let mut rec = Recorder::untimed(ctx, "tidal.analyse");
        sim.encode_analyse(&mut rec)?;
        rec.submit();
        ctx.wait()?;
        Ok(sim)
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
        let n = self.params.num_particles;
        let cells = self.params.grid_dims[3];
        if stage == Stage::Sort {
            k.sort.encode_clears(rec.encoder(), &self.buffers);
        }
        rec.pass(stage.name(), |pass| match stage {
            Stage::Cells => k.cells.dispatch(pass, n),
            Stage::Sort => k.sort.encode(pass, n),
            Stage::Ranges => k.ranges.dispatch(pass, cells),
            Stage::Density => k.density.dispatch(pass, n),
            Stage::Normals => k.normals.dispatch(pass, n),
            Stage::Forces => k.forces.dispatch(pass, n),
            Stage::Integrate => k.integrate.dispatch(pass, n),
        })
    }

    /// Records one full time step, stage by stage in the paper's order.
    pub fn encode_step(&self, rec: &mut Recorder) -> Result<()> {
        self.encode_stage(rec, Stage::Cells)?;
        self.encode_stage(rec, Stage::Sort)?;
        self.encode_stage(rec, Stage::Ranges)?;
        self.encode_stage(rec, Stage::Density)?;
        self.encode_stage(rec, Stage::Normals)?;
        self.encode_stage(rec, Stage::Forces)?;
        self.encode_stage(rec, Stage::Integrate)
    }

    /// Records cells through normals on the current state and copies the sorted state back,
    /// without advancing time: afterwards every buffer describes the same particle per slot.
    pub fn encode_analyse(&mut self, rec: &mut Recorder) -> Result<()> {
        if let Engine::Cpu(twin) = &mut self.engine {
            twin.analyse();
            upload_twin(rec.ctx(), &self.buffers, twin);
            return Ok(());
        }
        for stage in [Stage::Cells, Stage::Sort, Stage::Ranges, Stage::Density, Stage::Normals] {
            self.encode_stage(rec, stage)?;
        }
        let b = &self.buffers;
        let n = self.params.num_particles as u64;
        let enc = rec.encoder();
        enc.copy_buffer_to_buffer(&b.pos_s, 0, &b.pos, 0, n * 16);
        enc.copy_buffer_to_buffer(&b.vel_s, 0, &b.vel, 0, n * 16);
        enc.copy_buffer_to_buffer(&b.ids_s, 0, &b.ids, 0, n * 4);
        Ok(())
    }

    /// Records `substeps` time steps; with `keys_uploaded` the first step skips the cells stage
    /// because the cell ids were computed on the CPU and uploaded (hybrid hashing).
    pub fn encode_steps(&mut self, rec: &mut Recorder, substeps: u32, keys_uploaded: bool) -> Result<()> {
        if let Engine::Cpu(twin) = &mut self.engine {
            for _ in 0..substeps {
                twin.step_timed(&mut |stage, ms| rec.host.add(stage, ms, Clock::Host));
            }
            upload_twin(rec.ctx(), &self.buffers, twin);
            self.steps += substeps as u64;
            return Ok(());
        }
        for k in 0..substeps {
            if !(k == 0 && keys_uploaded) {
                self.encode_stage(rec, Stage::Cells)?;
            }
            for stage in &Stage::ALL[1..] {
                self.encode_stage(rec, *stage)?;
            }
        }
        self.steps += substeps as u64;
        Ok(())
    }

    /// Runs `substeps` time steps and waits for them.
    pub fn advance(&mut self, ctx: &GpuContext, substeps: u32) -> Result<()> {
        let mut rec = Recorder::untimed(ctx, "tidal.advance");
        self.encode_steps(&mut rec, substeps, false)?;
        rec.submit();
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

    /// Replaces positions and velocities (current order) and resets ids to 0..n. For tests.
    pub fn upload(&self, ctx: &GpuContext, pos: &[[f32; 4]], vel: &[[f32; 4]]) {
        let ids: Vec<u32> = (0..pos.len() as u32).collect();
        ctx.queue.write_buffer(&self.buffers.pos, 0, bytemuck::cast_slice(pos));
        ctx.queue.write_buffer(&self.buffers.vel, 0, bytemuck::cast_slice(vel));
        ctx.queue.write_buffer(&self.buffers.ids, 0, bytemuck::cast_slice(&ids));
    }
}

/// The particle state on its way back through the belt.
pub struct StateReadback {
    pos: Ticket,
    vel: Ticket,
    ids: Ticket,
    dens: Ticket,
    normal: Ticket,
}

impl StateReadback {
    pub fn take(self, ctx: &GpuContext, belt: &mut ReadbackBelt) -> Result<GpuState> {
        Ok(GpuState {
            pos: belt.take_as(ctx, self.pos)?,
            vel: belt.take_as(ctx, self.vel)?,
            ids: belt.take_as(ctx, self.ids)?,
            dens: belt.take_as(ctx, self.dens)?,
            normal: belt.take_as(ctx, self.normal)?,
        })
    }
}

impl GpuState {
    /// Health numbers of this state (see `progress::Health`).
    pub fn health(&self, params: &SimParams) -> crate::progress::Health {
        let mut h = crate::progress::Health { dt: params.dt, ..Default::default() };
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
        h.cfl = h.max_speed * params.dt / params.h;
        h
    }
}
