//! Stage 7, integrate: semi-implicit Euler with the domain walls. CPU twin: `crate::cpu::integrate`.

use super::{buffers::Buffers, stage_kernel, Stage};
use crate::error::Result;
use crate::gpu::{GpuContext, Kernel};

pub fn build(ctx: &GpuContext, b: &Buffers) -> Result<Kernel> {
    stage_kernel(ctx, Stage::Integrate, &[(0, &b.params), (1, &b.pos_s), (2, &b.vel_s), (3, &b.accel), (4, &b.ids_s), (5, &b.pos), (6, &b.vel), (7, &b.ids), (8, &b.flags)])
}
