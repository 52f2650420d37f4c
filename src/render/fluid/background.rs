//! The `background` pass: the scene behind the water, ray-cast per pixel in a full-screen pass
//! (procedural sky and sun, a checker floor at y = domain.min.y, the domain's 12 box edges as
//! lines), so that the refraction in `shade` has something to bend (van der Laan et al. 2009,
//! sec. 3.4 composites the fluid over the scene the same way).

use super::{checked, fullscreen, Shared, Targets, BACKGROUND_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};

pub(crate) struct Background {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
}

impl Background {
    pub fn new(ctx: &GpuContext, shared: &Shared) -> Result<Background> {
        let module = shader::find("background")?.module(ctx)?;
        checked(ctx, "background", || Background {
            pipeline: shared.pipeline(ctx, &module, "tidal.fluid.background", "fs_main", BACKGROUND_FORMAT),
            bind_group: shared.bind(ctx, "tidal.fluid.background", [None; 5]),
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, t: &Targets, timer: &mut Option<&mut GpuTimer>) {
        fullscreen(enc, "background", "background", &t.background, &self.pipeline, &self.bind_group, timer);
    }
}
