//! Stage `contact`: rigid-rigid contact between dynamic bodies and the other primitive solids,
//! one thread, after stage `rigid` (shaders/sim/contact.wgsl). CPU twin: `crate::cpu::contact`.

use crate::error::Result;
use crate::gpu::kernel::Resources;
use crate::gpu::{GpuContext, Kernel, Module};

pub struct Contact {
    kernel: Kernel,
}

impl Contact {
    pub fn new(ctx: &GpuContext, res: &dyn Resources) -> Result<Contact> {
        Ok(Contact { kernel: Kernel::new(ctx, &Module::load(ctx, "sim/contact")?, "main", res)? })
    }

    /// Records the stage as the timed pass `contact`: one thread.
    pub fn encode(&self, rec: &mut crate::gpu::timer::Recorder) -> Result<()> {
        rec.pass("contact", |pass| self.kernel.dispatch(pass, 1))
    }
}
