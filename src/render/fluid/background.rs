//! The `background` pass: the scene behind the water, ray-cast per pixel by a compute kernel
//! (procedural sky and sun, a checker floor at y = domain.min.y, the domain's 12 box edges as
//! lines), so that the refraction in `shade` has something to bend (van der Laan et al. 2009,
//! sec. 3.4 composites the fluid over the scene the same way).

use super::{checked, per_pixel, timed, Shared, Targets, BACKGROUND_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};

pub(crate) struct Background {
    pipeline: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl Background {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets) -> Result<Background> {
        let module = shader::find("background")?.module(ctx)?;
        checked(ctx, "background", || -> Result<Background> {
            Ok(Background {
                pipeline: shared.pipeline(ctx, &module, "tidal.fluid.background", "main", BACKGROUND_FORMAT)?,
                bind_group: shared.bind(ctx, "tidal.fluid.background", [None; 5], &t.background)?,
            })
        })?
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, size: (u32, u32), timer: &mut Option<&mut GpuTimer>) {
        timed(enc, "background", timer, |pass| per_pixel(pass, &self.pipeline, &self.bind_group, size));
    }
}
