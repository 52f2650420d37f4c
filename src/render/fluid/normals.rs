//! The `fluid-normals` pass (van der Laan et al. 2009, sec. 3.3), a per-pixel compute kernel:
//! view-space positions from the smoothed depth, tangents by one-sided differences taking the
//! smaller depth step (so edges do not bend the normal), normal = their cross product, stored
//! in world space (Rgba16Float, w = 1 on fluid pixels).

use super::{checked, per_pixel, timed, DepthSrc, Shared, Targets, NORMAL_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};

pub(crate) struct Normals {
    pipeline: wgpu::ComputePipeline,
    from: [wgpu::BindGroup; 3],
}

impl Normals {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets) -> Result<Normals> {
        let module = shader::find("fluid_normals")?.module(ctx)?;
        checked(ctx, "fluid_normals", || -> Result<Normals> {
            let bind = |s: DepthSrc| shared.bind(ctx, "tidal.fluid.normals", [Some(t.depth_src(s)), None, None, None, None], &t.normals);
            Ok(Normals {
                pipeline: shared.pipeline(ctx, &module, "tidal.fluid.normals", "main", NORMAL_FORMAT)?,
                from: [bind(DepthSrc::Raw)?, bind(DepthSrc::A)?, bind(DepthSrc::B)?],
            })
        })?
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, size: (u32, u32), src: DepthSrc, timer: &mut Option<&mut GpuTimer>) {
        timed(enc, "fluid-normals", timer, |pass| per_pixel(pass, &self.pipeline, &self.from[src as usize], size));
    }
}
