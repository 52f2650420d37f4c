//! The obstacles' layer (shaders/render/obstacles.wgsl): every obstacle tessellated once
//! (`sim::obstacle::triangles`) into one vertex buffer, rasterised each frame by a wgpu render
//! pipeline with a depth buffer into a linear-RGB colour image and a linear eye-depth image
//! (`BACKGROUND_DEPTH` where no obstacle is). Rasterising opaque triangles with a depth test is
//! deterministic (one draw, primitives in order). The fluid's `shade` takes the colour as the
//! scene behind the water (refracted through it) and its depth to clip the water; the sphere
//! passes' `resolve` depth-tests the spheres against it.
//!
//! Without obstacles the two images are 1 x 1, cleared once, and the shaders read nothing from
//! them (`obstacle_depth` returns the background depth when the image is not the frame's size).

use super::Target;
use crate::error::{Result, TidalError};
use crate::gpu::timer::Recorder;
use crate::gpu::{GpuContext, Module};
use crate::sim::obstacle::{triangles, Solid};

/// Linear RGB of the obstacles (A = 1 where one is).
pub(crate) const OBSTACLE_COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// Linear eye depth, m.
pub(crate) const OBSTACLE_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const ZBUFFER_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Segments around a tessellated sphere or cylinder.
pub const SEGMENTS: u32 = 48;

fn target(ctx: &GpuContext, label: &str, w: u32, h: u32, format: wgpu::TextureFormat) -> Target {
    let texture = super::texture_with(ctx, label, w, h, format, wgpu::TextureUsages::RENDER_ATTACHMENT);
    let view = texture.create_view(&Default::default());
    Target { texture, view }
}

/// The obstacles' colour and depth images of the current frame, and what draws them.
pub struct ObstacleLayer {
    pub(crate) color: Target,
    pub(crate) depth: Target,
    zbuffer: Target,
    /// (vertex buffer, vertex count, pipeline, camera bind group); None without obstacles.
    draw: Option<(wgpu::Buffer, u32, wgpu::RenderPipeline, wgpu::BindGroup)>,
    /// Moving obstacles: the simulation's solids (their poses at the frame's time, written by
    /// sim/motion and sim/rigid) and the uniform copy the vertex shader reads (`MAX_MOVING`).
    poses: Option<(wgpu::Buffer, wgpu::Buffer, u64)>,
}

/// Bytes of one pose in the vertex shader's uniform array (a `SolidGpu`).
const POSE_BYTES: u64 = std::mem::size_of::<crate::gpu::types::SolidGpu>() as u64;
/// `Vertex.solid` of a static obstacle (its vertices are in world space).
const STATIC: u32 = u32::MAX;

impl ObstacleLayer {
    /// Tessellates `solids` and builds the pipeline for `width` x `height` frames whose camera
    /// is the uniform `camera`; without solids, 1 x 1 images cleared once.
    pub fn new(ctx: &GpuContext, camera: &wgpu::Buffer, solids: &[Solid], width: u32, height: u32) -> Result<ObstacleLayer> {
        Self::posed(ctx, camera, solids, None, width, height)
    }

    /// The layer of a simulation's obstacles: a moving one is tessellated in its local frame and
    /// placed by the vertex shader at its pose of the rendered frame, read from the simulation's
    /// `solids` buffer (the pose at the end of the frame's last substep).
    pub fn of_sim(ctx: &GpuContext, camera: &wgpu::Buffer, sim: &crate::sim::Simulation, width: u32, height: u32) -> Result<ObstacleLayer> {
        let posed = sim.moving.then_some((sim.moving_solids.as_slice(), &sim.buffers.solids));
        Self::posed(ctx, camera, &sim.obstacles, posed, width, height)
    }

    fn posed(ctx: &GpuContext, camera: &wgpu::Buffer, solids: &[Solid], posed: Option<(&[bool], &wgpu::Buffer)>, width: u32, height: u32) -> Result<ObstacleLayer> {
        let moving = |k: usize| posed.is_some_and(|(m, _)| m.get(k).copied().unwrap_or(false));
        let verts = vertices(solids, moving);
        let max = crate::scene::obstacle::MAX_MOVING as u64;
        let pose_buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tidal.obstacles.poses"),
            size: max * POSE_BYTES,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let poses = posed.map(|(_, src)| (src.clone(), pose_buf.clone(), src.size().min(max * POSE_BYTES)));
        let (w, h) = if verts.is_empty() { (1, 1) } else { (width, height) };
        let layer = |draw| ObstacleLayer {
            color: target(ctx, "tidal.obstacles.color", w, h, OBSTACLE_COLOR_FORMAT),
            depth: target(ctx, "tidal.obstacles.depth", w, h, OBSTACLE_DEPTH_FORMAT),
            zbuffer: target(ctx, "tidal.obstacles.zbuffer", w, h, ZBUFFER_FORMAT),
            draw,
            poses: poses.clone(),
        };
        if verts.is_empty() {
            let l = layer(None);
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            l.pass(&mut enc, None);
            ctx.queue.submit([enc.finish()]);
            return Ok(l);
        }
        let count = u32::try_from(verts.len()).map_err(|_| TidalError::Other(format!("{} obstacle vertices do not fit 32 bits", verts.len())))?;
        let module = Module::load(ctx, "render/obstacles")?;
        let vb = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tidal.obstacles.vertices"),
            size: std::mem::size_of_val(verts.as_slice()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        ctx.queue.write_buffer(&vb, 0, bytemuck::cast_slice(&verts));
        let scope = crate::gpu::kernel::ErrorScope::validation(ctx, "tidal.obstacles");
        let (pipeline, bind) = pipeline(ctx, &module, camera, &pose_buf);
        scope.finish()?;
        Ok(layer(Some((vb, count, pipeline, bind))))
    }

    /// Whether any obstacle is drawn.
    pub fn any(&self) -> bool {
        self.draw.is_some()
    }

    /// Records the clear and the draw as the timed pass `obstacles` (after the frame's camera
    /// uniform is written); nothing without obstacles.
    pub fn encode(&self, rec: &mut Recorder) -> Result<()> {
        if self.draw.is_none() {
            return Ok(());
        }
        if let Some((src, dst, size)) = &self.poses {
            rec.encoder().copy_buffer_to_buffer(src, 0, dst, 0, *size);
        }
        rec.render_pass("obstacles", |enc, writes| self.pass(enc, writes))
    }

    fn pass(&self, enc: &mut wgpu::CommandEncoder, timestamp_writes: Option<wgpu::RenderPassTimestampWrites<'_>>) {
        let bg = crate::gpu::shader::BACKGROUND_DEPTH as f64;
        let clear = |c: wgpu::Color| wgpu::Operations { load: wgpu::LoadOp::Clear(c), store: wgpu::StoreOp::Store };
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("tidal.obstacles"),
            color_attachments: &[
                Some(wgpu::RenderPassColorAttachment {
                    view: &self.color.view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: clear(wgpu::Color::TRANSPARENT),
                }),
                Some(wgpu::RenderPassColorAttachment {
                    view: &self.depth.view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: clear(wgpu::Color { r: bg, g: 0.0, b: 0.0, a: 1.0 }),
                }),
            ],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.zbuffer.view,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                stencil_ops: None,
            }),
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if let Some((vb, count, pipeline, bind)) = &self.draw {
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.set_vertex_buffer(0, vb.slice(..));
            pass.draw(0..*count, 0..1);
        }
    }

    /// The images as the shaders bind them: `obst_color`, `obst_depth`.
    pub fn bindings(&self) -> Vec<(&'static str, wgpu::BindingResource<'_>)> {
        vec![("obst_color", self.color.bind()), ("obst_depth", self.depth.bind())]
    }
}

/// The solids' triangles as vertices (position, normal, and the pose slot as bits: the moving
/// solid's index, in its local frame, or `STATIC`, placed in world space).
fn vertices(solids: &[Solid], moving: impl Fn(usize) -> bool) -> Vec<[f32; 7]> {
    solids
        .iter()
        .enumerate()
        .flat_map(|(k, s)| {
            if moving(k) {
                let local = Solid { rot: glam::Mat3::IDENTITY, trans: glam::Vec3::ZERO, ..s.clone() };
                triangles(&local, SEGMENTS).into_iter().map(|(p, n)| [p[0], p[1], p[2], n[0], n[1], n[2], f32::from_bits(k as u32)]).collect::<Vec<_>>()
            } else {
                triangles(s, SEGMENTS).into_iter().map(|(p, n)| [p[0], p[1], p[2], n[0], n[1], n[2], f32::from_bits(STATIC)]).collect()
            }
        })
        .collect()
}

/// The obstacle pass's pipeline (depth-tested triangles into the colour and depth targets) and
/// its bind group (the camera, the poses).
fn pipeline(ctx: &GpuContext, module: &Module, camera: &wgpu::Buffer, pose_buf: &wgpu::Buffer) -> (wgpu::RenderPipeline, wgpu::BindGroup) {
    let bgl = ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("tidal.obstacles"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                count: None,
            },
        ],
    });
    let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("tidal.obstacles"),
        layout: &bgl,
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: camera.as_entire_binding() },
            wgpu::BindGroupEntry { binding: 1, resource: pose_buf.as_entire_binding() },
        ],
    });
    let layout = ctx.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("tidal.obstacles"),
        bind_group_layouts: &[Some(&bgl)],
        immediate_size: 0,
    });
    let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint32];
    let pipeline = ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("tidal.obstacles"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module.module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout { array_stride: 28, step_mode: wgpu::VertexStepMode::Vertex, attributes: &attrs })],
        },
        primitive: wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::TriangleList, cull_mode: None, ..Default::default() },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: ZBUFFER_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module.module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(OBSTACLE_COLOR_FORMAT.into()), Some(OBSTACLE_DEPTH_FORMAT.into())],
        }),
        multiview_mask: None,
        cache: None,
    });
    (pipeline, bind)
}
