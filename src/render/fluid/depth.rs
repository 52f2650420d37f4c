//! The `fluid-depth` pass (van der Laan et al. 2009, sec. 3.1): every particle is a sphere
//! impostor whose front surface writes its linear eye-space depth into an R32Float target
//! (not blended) while a Depth32Float buffer keeps only the front-most surface.

use super::{checked, view_of, Shared, Targets, BACKGROUND_DEPTH, LINEAR_DEPTH_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};
use crate::render::DEPTH_FORMAT;
use crate::sim::Simulation;

pub(crate) struct Depth {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
}

/// A sphere-impostor pipeline of `module` (vs_splat + fs_main) with its own layout
/// (uniform + the position buffer), shared by the depth and thickness passes.
pub(crate) fn splat_pipeline(
    ctx: &GpuContext,
    module: &wgpu::ShaderModule,
    label: &str,
    format: wgpu::TextureFormat,
    blend: Option<wgpu::BlendState>,
    depth: Option<wgpu::DepthStencilState>,
) -> wgpu::RenderPipeline {
    ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: None,
        vertex: wgpu::VertexState { module, entry_point: Some("vs_splat"), compilation_options: Default::default(), buffers: &[] },
        primitive: wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::TriangleList, ..Default::default() },
        depth_stencil: depth,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState { format, blend, write_mask: wgpu::ColorWrites::ALL })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

pub(crate) fn splat_bind_group(ctx: &GpuContext, label: &str, pipeline: &wgpu::RenderPipeline, shared: &Shared, sim: &Simulation) -> wgpu::BindGroup {
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: shared.uniform.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: sim.buffers.pos.as_entire_binding() },
        ],
    })
}

impl Depth {
    pub fn new(ctx: &GpuContext, shared: &Shared, sim: &Simulation) -> Result<Depth> {
        let module = shader::find("depth")?.module(ctx)?;
        checked(ctx, "depth", || {
            let pipeline = splat_pipeline(
                ctx,
                &module,
                "tidal.fluid.depth",
                LINEAR_DEPTH_FORMAT,
                None,
                Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
            );
            let bind_group = splat_bind_group(ctx, "tidal.fluid.depth", &pipeline, shared, sim);
            Depth { pipeline, bind_group }
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, t: &Targets, particles: u32, timer: &mut Option<&mut GpuTimer>) {
        let color = view_of(&t.depth_raw);
        let zbuf = view_of(&t.zbuf);
        let timestamp_writes = timer.as_deref_mut().and_then(|t| t.render_writes("fluid-depth"));
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("fluid-depth"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &color,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r: BACKGROUND_DEPTH as f64, g: 0.0, b: 0.0, a: 1.0 }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &zbuf,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                stencil_ops: None,
            }),
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.draw(0..6, 0..particles);
    }
}
