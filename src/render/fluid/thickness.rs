//! The `thickness` pass (van der Laan et al. 2009, sec. 3.2): every particle adds the length of
//! the view ray's chord through its sphere into an R16Float target (additive blending, no depth
//! test), scaled so a filled lattice sums to the fluid's thickness in metres; then a separable
//! Gaussian blur (horizontal into the scratch target, vertical back).

use super::depth::{splat_bind_group, splat_pipeline};
use super::{checked, fullscreen, view_of, Shared, Targets, THICKNESS_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};
use crate::sim::Simulation;

pub(crate) struct Thickness {
    splat: wgpu::RenderPipeline,
    splat_group: wgpu::BindGroup,
    blur_h: wgpu::RenderPipeline,
    blur_v: wgpu::RenderPipeline,
    /// Reads thick[0] (into thick[1]) and thick[1] (into thick[0]).
    group_h: wgpu::BindGroup,
    group_v: wgpu::BindGroup,
}

impl Thickness {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets, sim: &Simulation) -> Result<Thickness> {
        let module = shader::find("thickness")?.module(ctx)?;
        let blur = shader::find("thickness_blur")?.module(ctx)?;
        let add = wgpu::BlendComponent { src_factor: wgpu::BlendFactor::One, dst_factor: wgpu::BlendFactor::One, operation: wgpu::BlendOperation::Add };
        checked(ctx, "thickness", || {
            let splat = splat_pipeline(ctx, &module, "tidal.fluid.thickness", THICKNESS_FORMAT, Some(wgpu::BlendState { color: add, alpha: add }), None);
            let splat_group = splat_bind_group(ctx, "tidal.fluid.thickness", &splat, shared, sim);
            Thickness {
                splat,
                splat_group,
                blur_h: shared.pipeline(ctx, &blur, "tidal.fluid.thickness_blur_h", "fs_h", THICKNESS_FORMAT),
                blur_v: shared.pipeline(ctx, &blur, "tidal.fluid.thickness_blur_v", "fs_v", THICKNESS_FORMAT),
                group_h: shared.bind(ctx, "tidal.fluid.thickness_blur_h", [Some(&t.thick[0]), None, None, None, None]),
                group_v: shared.bind(ctx, "tidal.fluid.thickness_blur_v", [Some(&t.thick[1]), None, None, None, None]),
            }
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, t: &Targets, particles: u32, timer: &mut Option<&mut GpuTimer>) {
        {
            let view = view_of(&t.thick[0]);
            let timestamp_writes = timer.as_deref_mut().and_then(|t| t.render_writes("thickness"));
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("thickness"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT), store: wgpu::StoreOp::Store },
                })],
                depth_stencil_attachment: None,
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.splat);
            pass.set_bind_group(0, &self.splat_group, &[]);
            pass.draw(0..6, 0..particles);
        }
        fullscreen(enc, "thickness-blur-h", "thickness", &t.thick[1], &self.blur_h, &self.group_h, timer);
        fullscreen(enc, "thickness-blur-v", "thickness", &t.thick[0], &self.blur_v, &self.group_v, timer);
    }
}
