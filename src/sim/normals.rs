//! Stage 5, surface normals by the paper's eq. (4), spray rule and surface classes. CPU twin: `crate::cpu::normals`.

use super::{buffers::Buffers, stage_kernel, Stage};
use crate::error::Result;
use crate::gpu::{GpuContext, Kernel};

pub fn build(ctx: &GpuContext, b: &Buffers) -> Result<Kernel> {
    stage_kernel(ctx, Stage::Normals, &[(0, &b.params), (1, &b.wall_table), (2, &b.pos_s), (3, &b.ranges), (4, &b.dens), (5, &b.normal), (6, &b.flags)])
}
