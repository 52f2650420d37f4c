//! The `shade` pass (van der Laan et al. 2009, sec. 3.4), a per-pixel compute kernel: Schlick
//! Fresnel between the reflected procedural sky and the refracted background (displaced along
//! the normal by the thickness), Beer-Lambert absorption exp(-absorption * thickness), a
//! specular highlight from one directional light, over the background image; or one of the
//! debug views (depth, thickness, smoothed depth, normals). Writes the frame as sRGB-encoded
//! Rgba8Unorm (encoded in the kernel).

use super::{checked, per_pixel, timed, DepthSrc, Shared, Targets, COLOR_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};

pub(crate) struct Shade {
    pipeline: wgpu::ComputePipeline,
    from: [wgpu::BindGroup; 3],
}

impl Shade {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets) -> Result<Shade> {
        let module = shader::find("shade")?.module(ctx)?;
        checked(ctx, "shade", || -> Result<Shade> {
            let bind = |s: DepthSrc| {
                shared.bind(
                    ctx,
                    "tidal.fluid.shade",
                    [Some(&t.normals), Some(t.depth_src(s)), Some(&t.thick[0]), Some(&t.background), Some(&t.depth_raw)],
                    &t.out,
                )
            };
            Ok(Shade {
                pipeline: shared.pipeline(ctx, &module, "tidal.fluid.shade", "main", COLOR_FORMAT)?,
                from: [bind(DepthSrc::Raw)?, bind(DepthSrc::A)?, bind(DepthSrc::B)?],
            })
        })?
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, size: (u32, u32), src: DepthSrc, timer: &mut Option<&mut GpuTimer>) {
        timed(enc, "shade", timer, |pass| per_pixel(pass, &self.pipeline, &self.from[src as usize], size));
    }
}
