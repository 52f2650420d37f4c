//! DFSPH stage `nonpressure`: viscosity, Akinci surface tension (its normals first), gravity and
//! XSPH into the predicted velocity. CPU twin: `crate::cpu::dfsph::nonpressure`.

use super::{buffers::Buffers, Stage};
use crate::error::Result;
use crate::gpu::types::{SimParams, ST_AKINCI};
use crate::gpu::{GpuContext, Kernel, Module};

pub struct Nonpressure {
    /// Akinci's normals, dispatched only with `st_model = ST_AKINCI` (as the twin computes them).
    st_normals: Option<Kernel>,
    main: Kernel,
}

impl Nonpressure {
    pub fn new(ctx: &GpuContext, b: &Buffers, p: &SimParams) -> Result<Nonpressure> {
        let m = Module::load(ctx, &format!("sim/{}", Stage::Nonpressure.name()))?;
        let st_normals = if p.st_model == ST_AKINCI { Some(Kernel::new(ctx, &m, "st_normals", b)?) } else { None };
        Ok(Nonpressure { st_normals, main: Kernel::new(ctx, &m, "main", b)? })
    }

    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, n: u32) {
        if let Some(k) = &self.st_normals {
            k.dispatch(pass, n);
        }
        self.main.dispatch(pass, n);
    }

    pub fn dispatch_indirect(&self, pass: &mut wgpu::ComputePass<'_>, args: &wgpu::Buffer, offset: u64) {
        if let Some(k) = &self.st_normals {
            k.dispatch_indirect(pass, args, offset);
        }
        self.main.dispatch_indirect(pass, args, offset);
    }
}
