//! Stage 6, forces: pressure, viscosity, surface tension (eq. 5), walls, gravity. CPU twin: `crate::cpu::forces`.

use super::{buffers::Buffers, stage_kernel, Stage};
use crate::error::Result;
use crate::gpu::{GpuContext, Kernel};

pub fn build(ctx: &GpuContext, b: &Buffers) -> Result<Kernel> {
    stage_kernel(ctx, Stage::Forces, &[(0, &b.params), (1, &b.wall_table), (2, &b.pos_s), (3, &b.vel_s), (4, &b.ranges), (5, &b.dens), (6, &b.normal), (7, &b.accel), (8, &b.flags)])
}
