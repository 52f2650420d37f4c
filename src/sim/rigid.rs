//! Stage `rigid`: dynamic bodies moved by the fluid (Akinci et al. 2012 two-way coupling) and
//! gravity, one workgroup per body, after the pressure solve (shaders/sim/rigid.wgsl). CPU twin:
//! `crate::cpu::rigid`.

use crate::error::Result;
use crate::gpu::kernel::Resources;
use crate::gpu::{GpuContext, Kernel, Module};

pub struct Rigid {
    kernel: Kernel,
}

impl Rigid {
    pub fn new(ctx: &GpuContext, res: &dyn Resources) -> Result<Rigid> {
        Ok(Rigid { kernel: Kernel::new(ctx, &Module::load(ctx, "sim/rigid")?, "main", res)? })
    }

    /// Records the stage as the timed pass `rigid`: one workgroup per body.
    pub fn encode(&self, rec: &mut crate::gpu::timer::Recorder, num_bodies: u32) -> Result<()> {
        rec.pass("rigid", |pass| self.kernel.dispatch(pass, num_bodies * crate::cpu::rigid::RIGID_WG as u32))
    }
}
