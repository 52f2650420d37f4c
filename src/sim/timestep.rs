//! Stage 0, timestep: the substep controller on the GPU (`shaders/sim/timestep.wgsl`, CPU twin
//! `crate::cpu::timestep`). Each substep starts with a max-reduction of |v| and |a| over the
//! particles and one thread that picks dt and writes the indirect dispatch arguments of the
//! substep's stages, (0, 1, 1) once the frame's end time is reached. The host records substeps
//! in bounded chunks and learns through the readback belt whether the frame is done, so the
//! GPU decides and the host only streams.
//!
//! Time within a frame is kept as f32 seconds since the frame's start (`StepState::t_frame`),
//! and the frame index by the host: simulated time is k / fps + t_frame, so it does not drift
//! over long runs, and every frame ends exactly at k / fps (its last substep is shortened).

use super::buffers::Buffers;
use crate::error::{Result, TidalError};
use crate::gpu::types::{SimParams, StepCfg, StepState};
use crate::gpu::{GpuContext, Kernel, Module};

/// Most substeps recorded into one command buffer. A WCSPH substep records about 20 dispatches
/// in 8 passes; a DFSPH substep about 20 plus 3 per iteration slot of each solve (606 more at
/// `max_iterations` = 100, `sim::solve`). 32 of them keep a chunk's command buffer to a few MB
/// at most, and the host waits for a chunk before recording the one after next, so memory does
/// not grow with substeps.
pub const MAX_CHUNK: u32 = 32;

/// Indirect-argument slots (three u32 each): 0 the next `reduce`, 1 the per-particle stages,
/// 2 the per-cell stages, 3.. one per scan level of the sort.
pub const SLOT_REDUCE: u64 = 0;
pub const SLOT_PARTICLES: u64 = 1;
pub const SLOT_CELLS: u64 = 2;
pub const SLOT_LEVELS: u64 = 3;

/// u32 words of indirect arguments for a sort with `levels` scan levels.
pub fn args_words(levels: usize) -> usize {
    3 * (SLOT_LEVELS as usize + levels)
}

/// Byte offset of an argument slot.
pub fn slot_offset(slot: u64) -> u64 {
    slot * 12
}

/// A plan of `substeps` substeps of `params.dt` per frame (the paper's fixed step).
pub fn fixed_cfg(params: &SimParams, substeps: u32) -> StepCfg {
    StepCfg {
        adaptive: 0,
        substeps: substeps.max(1),
        dt_fixed: params.dt,
        frame_len: params.dt * substeps.max(1) as f32,
        cfl: 0.0,
        dt_min: params.dt,
        dt_cap: params.dt,
        spacing: params.spacing,
        h: params.h,
        gravity: 0.0,
        num_args: 0,
        _pad0: 0,
    }
}

/// The controller's state before the first frame: dt = `params.dt`, so stages recorded on
/// their own (tests, the start-up analysis) use the fixed plan's step.
pub fn initial_state(params: &SimParams) -> StepState {
    StepState {
        dt: params.dt,
        t_frame: 0.0,
        substeps: 0,
        done: 0,
        dt_lo: params.dt,
        dt_hi: params.dt,
        dt_last: params.dt,
        v_max: 0.0,
        a_max: 0.0,
        _pad0: 0,
        _pad1: 0,
        _pad2: 0,
    }
}

/// How many substeps to record next: the estimate of what is left of the frame with a 1/16
/// margin plus one (a substep recorded past the frame's end is skipped on the GPU), capped by
/// `cap` (usually `MAX_CHUNK`) and by `left`.
pub fn chunk_size(estimate: u64, left: u64, cap: u32) -> u32 {
    let want = estimate.saturating_add(estimate / 16).saturating_add(1);
    want.min(u64::from(cap.max(1))).min(left).max(1) as u32
}

/// Substeps still needed after `s`, estimated from the last controller step.
pub fn remaining_estimate(cfg: &StepCfg, s: &StepState) -> u64 {
    if s.done != 0 {
        return 0;
    }
    let left = f64::from(cfg.frame_len) - f64::from(s.t_frame);
    let dt = f64::from(if s.dt_last > 0.0 { s.dt_last } else { cfg.dt_cap }).max(f64::from(cfg.dt_min)).max(1e-30);
    (left / dt).ceil().clamp(1.0, 1e12) as u64
}

/// The controller's kernels.
pub struct Timestep {
    reduce: Kernel,
    begin: Kernel,
    decide: Kernel,
    clear: Kernel,
    /// Byte offsets of the scan levels' argument slots.
    pub level_offsets: Vec<u64>,
}

impl Timestep {
    /// Builds the kernels and uploads the running arguments of every slot for `n` particles; `particles`,
    /// `cells` and `levels` are what the stages' kernels dispatch for this simulation.
    pub fn new(ctx: &GpuContext, b: &Buffers, n: u32, particles: [u32; 3], cells: [u32; 3], levels: &[[u32; 3]]) -> Result<Timestep> {
        let m = Module::load(ctx, "sim/timestep")?;
        let res = crate::gpu::Named(vec![("step_rw", b.step_state.as_entire_binding())]);
        let chain = crate::gpu::Chain(&[&res, b]);
        let t = Timestep {
            reduce: Kernel::new(ctx, &m, "reduce", &chain)?,
            begin: Kernel::new(ctx, &m, "begin", &chain)?,
            decide: Kernel::new(ctx, &m, "decide", &chain)?,
            clear: Kernel::new(ctx, &m, "clear_cells", &chain)?,
            level_offsets: (0..levels.len() as u64).map(|i| slot_offset(SLOT_LEVELS + i)).collect(),
        };
        if t.reduce.args(n) != particles {
            return Err(TidalError::Other(format!("internal: the timestep reduction dispatches {:?}, the stages {particles:?}", t.reduce.args(n))));
        }
        let mut words: Vec<u32> = Vec::with_capacity(args_words(levels.len()));
        for a in [particles, particles, cells].iter().chain(levels) {
            words.extend_from_slice(a);
        }
        ctx.queue.write_buffer(&b.step_args_on, 0, bytemuck::cast_slice(&words));
        // Until a controller runs, every slot is on (stages recorded on their own).
        ctx.queue.write_buffer(&b.step_args, 0, bytemuck::cast_slice(&words));
        Ok(t)
    }

    /// Records the opening of a frame (one thread).
    pub fn encode_begin(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_pipeline(&self.begin.pipeline);
        pass.set_bind_group(0, &self.begin.bind_group, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }

    /// Records the controller of one substep: the reduction, sized by the reduce slot (0 once
    /// the frame is done), then the decision.
    pub fn encode(&self, pass: &mut wgpu::ComputePass<'_>, args: &wgpu::Buffer) {
        self.reduce.dispatch_indirect(pass, args, slot_offset(SLOT_REDUCE));
        pass.set_pipeline(&self.decide.pipeline);
        pass.set_bind_group(0, &self.decide.bind_group, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }

    /// The controller with a direct reduction over `n` particles (a stage recorded on its own).
    pub fn encode_direct(&self, pass: &mut wgpu::ComputePass<'_>, n: u32) {
        self.reduce.dispatch(pass, n);
        pass.set_pipeline(&self.decide.pipeline);
        pass.set_bind_group(0, &self.decide.bind_group, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }

    /// Records the clear of the sort's per-cell counters, sized by the cell slot.
    pub fn encode_clear(&self, pass: &mut wgpu::ComputePass<'_>, args: &wgpu::Buffer) {
        self.clear.dispatch_indirect(pass, args, slot_offset(SLOT_CELLS));
    }
}
