//! Offscreen rendering of the simulation's particle buffers (never copied to the host).
//!
//! How it works: one render pass draws every particle as a camera-facing quad (6 vertices per
//! instance, positions pulled from the storage buffer); the fragment shader turns the quad
//! into a lit sphere with a correct depth (`frag_depth`) against a Depth32Float buffer and
//! colours it by the selected visualisation. The colour target is copied into a row-padded
//! staging buffer and unpadded on the host.

pub mod camera;
pub mod fluid;

use crate::error::{Result, TidalError};
use crate::gpu::timer::GpuTimer;
use crate::gpu::types::ViewUniform;
use crate::gpu::{readback, shader, uniform_buffer, GpuContext};
use crate::output::Image;
use crate::sim::Simulation;
pub use camera::Camera;
pub use fluid::{FluidPass, FluidRenderer, FluidView};

pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// How particles are coloured by the sphere pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorMode {
    /// Paper eq. (6): abs(normalize(n)).
    Normals = 0,
    /// Paper Figure 7: surface blue, interior yellow, spray red.
    Surface = 1,
    /// 0.5 normalize(n) + 0.5, which, unlike eq. (6), shows the sign.
    NormalsSigned = 2,
}

/// Everything about a frame's look that is not particle data.
#[derive(Clone, Copy, Debug)]
pub struct FrameView {
    pub camera: Camera,
    pub mode: ColorMode,
    /// Sphere radius, m.
    pub particle_radius: f32,
    /// Linear RGB.
    pub background: [f32; 3],
    /// Settings of the screen-space fluid passes; None for the sphere passes.
    pub fluid: Option<FluidView>,
}

/// Errors unless `width` x `height` fits this device's textures.
pub fn check_size(ctx: &GpuContext, width: u32, height: u32) -> Result<()> {
    let max = ctx.limits.max_texture_dimension_2d;
    if width == 0 || height == 0 || width > max || height > max {
        return Err(TidalError::Usage(format!(
            "image size {width}x{height} is outside this device's range 1..={max} per side"
        )));
    }
    Ok(())
}

/// The renderer a frame view asks for: sphere impostors or the screen-space fluid passes.
/// `run` and `bench` call `encode` and `read_frame` on it without caring which.
pub enum FrameRenderer {
    Spheres(Renderer),
    Fluid(Box<FluidRenderer>),
}

impl FrameRenderer {
    pub fn new(ctx: &GpuContext, sim: &Simulation, width: u32, height: u32, view: &FrameView) -> Result<FrameRenderer> {
        check_size(ctx, width, height)?;
        Ok(match view.fluid {
            Some(_) => FrameRenderer::Fluid(Box::new(FluidRenderer::new(ctx, sim, width, height)?)),
            None => FrameRenderer::Spheres(Renderer::new(ctx, sim, width, height)?),
        })
    }

    /// Records the frame and its copy into the staging buffer.
    pub fn encode(
        &self,
        ctx: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        sim: &Simulation,
        view: &FrameView,
        timer: Option<&mut GpuTimer>,
    ) -> Result<()> {
        match (self, view.fluid.as_ref()) {
            (FrameRenderer::Spheres(r), None) => {
                r.encode(ctx, enc, sim, view, timer);
                Ok(())
            }
            (FrameRenderer::Fluid(r), Some(fv)) => {
                r.encode(ctx, enc, sim, view, fv, timer);
                Ok(())
            }
            _ => Err(TidalError::Other(
                "internal: the frame view's pass needs the other renderer (sphere vs fluid); build the renderer from this view".into(),
            )),
        }
    }

    /// Maps the frame after the encoder from `encode` was submitted.
    pub fn read_frame(&self, ctx: &GpuContext) -> Result<Image> {
        match self {
            FrameRenderer::Spheres(r) => r.read_frame(ctx),
            FrameRenderer::Fluid(r) => r.read_frame(ctx),
        }
    }

    pub fn size(&self) -> (u32, u32) {
        match self {
            FrameRenderer::Spheres(r) => (r.width, r.height),
            FrameRenderer::Fluid(r) => (r.width, r.height),
        }
    }
}

pub struct Renderer {
    pub width: u32,
    pub height: u32,
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    view_buf: wgpu::Buffer,
    color: wgpu::Texture,
    depth: wgpu::Texture,
    staging: wgpu::Buffer,
}

impl Renderer {
    pub fn new(ctx: &GpuContext, sim: &Simulation, width: u32, height: u32) -> Result<Renderer> {
        check_size(ctx, width, height)?;
        let src = shader::find("spheres")?;
        let module = src.module(ctx)?;
        let view_buf = uniform_buffer(ctx, "tidal.view", bytemuck::bytes_of(&ViewUniform::zeroed_default()));
        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("tidal.spheres"),
            layout: None,
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::TriangleList, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOR_FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let b = &sim.buffers;
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tidal.spheres"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: view_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: b.pos.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: b.normal.as_entire_binding() },
            ],
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(TidalError::Shader { name: "spheres".into(), msg: e.to_string() });
        }
        let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let color = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("tidal.color"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOR_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let depth = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("tidal.depth"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tidal.frame.staging"),
            size: readback::padded_bytes_per_row(width, 4) as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(Renderer { width, height, pipeline, bind_group, view_buf, color, depth, staging })
    }

    /// The uniform for `view` at this renderer's size.
    pub fn view_uniform(&self, view: &FrameView) -> ViewUniform {
        let aspect = self.width as f32 / self.height as f32;
        let light = glam::Vec3::new(0.4, 1.0, 0.6).normalize();
        let bg = view.background;
        ViewUniform {
            proj: view.camera.proj(aspect).to_cols_array_2d(),
            view: view.camera.view().to_cols_array_2d(),
            eye: [view.camera.eye.x, view.camera.eye.y, view.camera.eye.z, 1.0],
            light_dir: [light.x, light.y, light.z, 0.0],
            sky_top: [bg[0], bg[1], bg[2], 1.0],
            sky_bottom: [bg[0], bg[1], bg[2], 1.0],
            particle_radius: view.particle_radius,
            mode: view.mode as u32,
            proj_scale_y: 2.0 * (view.camera.fov_deg.to_radians() * 0.5).tan(),
            aspect,
        }
    }

    /// Records the sphere pass and the copy of the frame into the staging buffer.
    pub fn encode(
        &self,
        ctx: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        sim: &Simulation,
        view: &FrameView,
        timer: Option<&mut GpuTimer>,
    ) {
        ctx.queue.write_buffer(&self.view_buf, 0, bytemuck::bytes_of(&self.view_uniform(view)));
        let color_view = self.color.create_view(&Default::default());
        let depth_view = self.depth.create_view(&Default::default());
        let bg = view.background;
        {
            let timestamp_writes = timer.and_then(|t| t.render_writes("spheres"));
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("spheres"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r: bg[0] as f64, g: bg[1] as f64, b: bg[2] as f64, a: 1.0 }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                    stencil_ops: None,
                }),
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.draw(0..6, 0..sim.num_particles());
        }
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.staging,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(readback::padded_bytes_per_row(self.width, 4)),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 },
        );
    }

    /// Maps the staging buffer after the encoder from `encode` was submitted.
    pub fn read_frame(&self, ctx: &GpuContext) -> Result<Image> {
        readback::map_blocking(ctx, &self.staging)?;
        let rgba = {
            let data = self.staging.slice(..).get_mapped_range().map_err(|e| TidalError::Device(format!("mapped range: {e}")))?;
            readback::unpad_rows(&data, self.width, self.height, 4)
        };
        self.staging.unmap();
        Ok(Image { width: self.width, height: self.height, rgba })
    }
}

impl ViewUniform {
    fn zeroed_default() -> ViewUniform {
        bytemuck::Zeroable::zeroed()
    }
}
