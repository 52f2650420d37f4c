//! The `fluid-normals` pass (van der Laan et al. 2009, sec. 3.3): view-space positions from the
//! smoothed depth, tangents by one-sided differences taking the smaller depth step (so edges do
//! not bend the normal), normal = their cross product, stored in world space (Rgba16Float,
//! w = 1 on fluid pixels).

use super::{checked, fullscreen, DepthSrc, Shared, Targets, NORMAL_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};

pub(crate) struct Normals {
    pipeline: wgpu::RenderPipeline,
    from: [wgpu::BindGroup; 3],
}

impl Normals {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets) -> Result<Normals> {
        let module = shader::find("fluid_normals")?.module(ctx)?;
        checked(ctx, "fluid_normals", || Normals {
            pipeline: shared.pipeline(ctx, &module, "tidal.fluid.normals", "fs_main", NORMAL_FORMAT),
            from: [DepthSrc::Raw, DepthSrc::A, DepthSrc::B]
                .map(|s| shared.bind(ctx, "tidal.fluid.normals", [Some(t.depth_src(s)), None, None, None, None])),
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, t: &Targets, src: DepthSrc, timer: &mut Option<&mut GpuTimer>) {
        fullscreen(enc, "fluid-normals", "fluid-normals", &t.normals, &self.pipeline, &self.from[src as usize], timer);
    }
}
