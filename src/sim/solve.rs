//! The host side of DFSPH's two solves (`sim::divergence`, `sim::pressure`): the kernels of
//! `shaders/common/dfsph_solve.wgsl` and the stage's own, recorded as reset, init, then
//! `max_iterations` iteration slots (boundary, update, residual, check), then boundary and
//! finish. The GPU decides when a solve has converged (`check` turns the iterations' indirect
//! arguments off), so the host never waits on an iteration.

use super::buffers::Buffers;
use super::Stage;
use crate::error::{Result, TidalError};
use crate::gpu::{GpuContext, Kernel, Module};

/// Byte offsets of `dfsph_args`' slots: the substep's (init, finish) and the iterations' over
/// the particles, the iterations' and the substep's over the boundary particles (`boundary`).
pub const SLOT_SOLVE: u64 = 0;
pub const SLOT_ITERATION: u64 = 12;
pub const SLOT_BOUNDARY_ITERATION: u64 = 24;
pub const SLOT_BOUNDARY_SOLVE: u64 = 36;

/// One solve's kernels.
pub struct Solve {
    reset: Kernel,
    init: Kernel,
    boundary: Kernel,
    update: Kernel,
    residual: Kernel,
    check: Kernel,
    finish: Kernel,
}

impl Solve {
    pub fn new(ctx: &GpuContext, stage: Stage, b: &Buffers) -> Result<Solve> {
        let m = Module::load(ctx, &format!("sim/{}", stage.name()))?;
        let k = |e: &str| Kernel::new(ctx, &m, e, b);
        let s = Solve {
            reset: k("reset")?,
            init: k("init")?,
            boundary: k("boundary")?,
            update: k("update")?,
            residual: k("residual")?,
            check: k("check")?,
            finish: k("finish")?,
        };
        let wg = crate::cpu::dfsph::REDUCE_WG as u32;
        if s.residual.args(wg) != [1, 1, 1] || s.residual.args(wg + 1) != [2, 1, 1] {
            return Err(TidalError::Other(format!("internal: {} residual is not {wg} threads wide", stage.name())));
        }
        Ok(s)
    }

    /// The indirect arguments of this solve's per-particle kernels for `n` particles (x, y, z, 0).
    pub fn args_on(&self, n: u32) -> [u32; 4] {
        let a = self.residual.args(n);
        [a[0], a[1], a[2], 0]
    }

    /// The indirect arguments of the `boundary` kernel for `nb` boundary particles (x, y, z, 0),
    /// the second half of `dfsph_args_on`; none for `nb = 0`.
    pub fn boundary_args_on(&self, nb: u32) -> [u32; 4] {
        if nb == 0 {
            return [0, 1, 1, 0];
        }
        let a = self.boundary.args(nb);
        [a[0], a[1], a[2], 0]
    }

    /// Records the whole solve with `iterations` iteration slots into `pass`.
    pub fn encode(&self, pass: &mut wgpu::ComputePass<'_>, b: &Buffers, iterations: u32) {
        self.reset.dispatch(pass, 1);
        self.init.dispatch_indirect(pass, &b.dfsph_args, SLOT_SOLVE);
        for _ in 0..iterations.max(1) {
            self.boundary.dispatch_indirect(pass, &b.dfsph_args, SLOT_BOUNDARY_ITERATION);
            self.update.dispatch_indirect(pass, &b.dfsph_args, SLOT_ITERATION);
            self.residual.dispatch_indirect(pass, &b.dfsph_args, SLOT_ITERATION);
            self.check.dispatch(pass, 1);
        }
        self.boundary.dispatch_indirect(pass, &b.dfsph_args, SLOT_BOUNDARY_SOLVE);
        self.finish.dispatch_indirect(pass, &b.dfsph_args, SLOT_SOLVE);
    }
}
