//! DFSPH stage `pressure`: the constant-density solve, converging on the GPU (`sim::solve`).
//! CPU twin: `crate::cpu::dfsph::pressure`.

use super::{buffers::Buffers, solve::Solve, Stage};
use crate::error::Result;
use crate::gpu::GpuContext;

pub fn build(ctx: &GpuContext, b: &Buffers) -> Result<Solve> {
    Solve::new(ctx, Stage::Pressure, b)
}
