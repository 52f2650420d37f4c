//! The `shade` pass (van der Laan et al. 2009, sec. 3.4): Schlick Fresnel between the reflected
//! procedural sky and the refracted background (displaced along the normal by the thickness),
//! Beer-Lambert absorption exp(-absorption * thickness), a specular highlight from one
//! directional light, over the background image; or one of the debug views (depth, thickness,
//! smoothed depth, normals). Writes the Rgba8UnormSrgb frame.

use super::{checked, fullscreen, DepthSrc, Shared, Targets};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};
use crate::render::COLOR_FORMAT;

pub(crate) struct Shade {
    pipeline: wgpu::RenderPipeline,
    from: [wgpu::BindGroup; 3],
}

impl Shade {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets) -> Result<Shade> {
        let module = shader::find("shade")?.module(ctx)?;
        checked(ctx, "shade", || Shade {
            pipeline: shared.pipeline(ctx, &module, "tidal.fluid.shade", "fs_main", COLOR_FORMAT),
            from: [DepthSrc::Raw, DepthSrc::A, DepthSrc::B].map(|s| {
                shared.bind(
                    ctx,
                    "tidal.fluid.shade",
                    [Some(&t.normals), Some(t.depth_src(s)), Some(&t.thick[0]), Some(&t.background), Some(&t.depth_raw)],
                )
            }),
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, t: &Targets, src: DepthSrc, timer: &mut Option<&mut GpuTimer>) {
        fullscreen(enc, "shade", "shade", &t.out, &self.pipeline, &self.from[src as usize], timer);
    }
}
