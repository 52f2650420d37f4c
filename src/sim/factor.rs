//! DFSPH stage `factor`: cubic density and the DFSPH factor alpha, fluid and boundary
//! particles; carries the warm starts through the sort. CPU twin: `crate::cpu::dfsph::factor`.

use super::{buffers::Buffers, stage_kernel, Stage};
use crate::error::Result;
use crate::gpu::{GpuContext, Kernel};

pub fn build(ctx: &GpuContext, b: &Buffers) -> Result<Kernel> {
    stage_kernel(ctx, Stage::Factor, b)
}
