//! Offscreen rendering of the simulation's particle buffers (never copied to the host).
//!
//! How it works (sphere passes): compute splatting. One thread per particle walks the pixels
//! of its sphere's screen footprint and keeps the nearest depth per pixel in an atomic depth
//! buffer (max of inverted depth bits, so the result does not depend on the order the atomics
//! land); a second walk records which particle owns each pixel (smallest index on ties); a
//! per-pixel pass lights the sphere and colours it by the selected visualisation into packed
//! RGBA8 (sRGB), copied straight into the staging buffer. Tiny, numerous spheres are cheaper
//! this way than as rasterised quads: the work is per covered pixel, not per primitive.
//! The fluid passes (`fluid`) splat their own spheres by compute the same way.

pub mod camera;
pub mod fluid;

use crate::error::{Result, TidalError};
use crate::gpu::timer::GpuTimer;
use crate::gpu::types::ViewUniform;
use crate::gpu::{readback, shader, storage_buffer, uniform_buffer, GpuContext, Kernel};
use crate::output::Image;
use crate::sim::Simulation;
pub use camera::Camera;
pub use fluid::{FluidPass, FluidRenderer, FluidView};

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
    view_buf: wgpu::Buffer,
    depth_key: wgpu::Buffer,
    index_key: wgpu::Buffer,
    color: wgpu::Buffer,
    staging: wgpu::Buffer,
    splat_depth: Kernel,
    splat_index: Kernel,
    resolve: Kernel,
    max_dim: u32,
}

impl Renderer {
    pub fn new(ctx: &GpuContext, sim: &Simulation, width: u32, height: u32) -> Result<Renderer> {
        check_size(ctx, width, height)?;
        let pixels = width as u64 * height as u64;
        if pixels * 4 > ctx.max_binding() {
            return Err(TidalError::Usage(format!(
                "image size {width}x{height} needs {} bytes per frame buffer, more than this device's {} byte limit",
                pixels * 4,
                ctx.max_binding()
            )));
        }
        let src = shader::find("spheres")?;
        let module = src.module(ctx)?;
        let view_buf = uniform_buffer(ctx, "tidal.view", bytemuck::bytes_of(&ViewUniform::zeroed_default()));
        let depth_key = storage_buffer(ctx, "tidal.spheres.depth", pixels * 4);
        let index_key = storage_buffer(ctx, "tidal.spheres.index", pixels * 4);
        let color = storage_buffer(ctx, "tidal.spheres.color", pixels * 4);
        let b = &sim.buffers;
        let wg = src.workgroup_size;
        let splat_depth = Kernel::new(
            ctx,
            &module,
            "tidal.spheres.splat_depth",
            "splat_depth",
            wg,
            &[(0, &view_buf), (1, &b.pos), (3, &depth_key)],
        )?;
        let splat_index = Kernel::new(
            ctx,
            &module,
            "tidal.spheres.splat_index",
            "splat_index",
            wg,
            &[(0, &view_buf), (1, &b.pos), (3, &depth_key), (4, &index_key)],
        )?;
        let resolve = Kernel::new(
            ctx,
            &module,
            "tidal.spheres.resolve",
            "resolve",
            wg,
            &[(0, &view_buf), (1, &b.pos), (2, &b.normal), (4, &index_key), (5, &color)],
        )?;
        let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tidal.frame.staging"),
            size: pixels * 4,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(Renderer {
            width,
            height,
            view_buf,
            depth_key,
            index_key,
            color,
            staging,
            splat_depth,
            splat_index,
            resolve,
            max_dim: ctx.limits.max_compute_workgroups_per_dimension,
        })
    }

    /// The uniform for `view` at this renderer's size.
    pub fn view_uniform(&self, view: &FrameView, num_particles: u32) -> ViewUniform {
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
            width: self.width,
            height: self.height,
            near: view.camera.near,
            num_particles,
        }
    }

    /// Records the sphere pass (as one timed compute pass) and the copy of the frame into the
    /// staging buffer.
    pub fn encode(
        &self,
        ctx: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        sim: &Simulation,
        view: &FrameView,
        timer: Option<&mut GpuTimer>,
    ) {
        let n = sim.num_particles();
        ctx.queue.write_buffer(&self.view_buf, 0, bytemuck::bytes_of(&self.view_uniform(view, n)));
        enc.clear_buffer(&self.depth_key, 0, None);
        enc.clear_buffer(&self.index_key, 0, None);
        {
            let timestamp_writes = timer.and_then(|t| t.compute_writes("spheres"));
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("spheres"), timestamp_writes });
            self.splat_depth.dispatch(&mut pass, n, self.max_dim);
            self.splat_index.dispatch(&mut pass, n, self.max_dim);
            pass.set_pipeline(&self.resolve.pipeline);
            pass.set_bind_group(0, &self.resolve.bind_group, &[]);
            pass.dispatch_workgroups(self.width.div_ceil(8), self.height.div_ceil(8), 1);
        }
        enc.copy_buffer_to_buffer(&self.color, 0, &self.staging, 0, self.width as u64 * self.height as u64 * 4);
    }

    /// Maps the staging buffer after the encoder from `encode` was submitted.
    pub fn read_frame(&self, ctx: &GpuContext) -> Result<Image> {
        let rgba = readback::with_mapped(ctx, &self.staging, |data| data.to_vec())?;
        Ok(Image { width: self.width, height: self.height, rgba })
    }
}

impl ViewUniform {
    fn zeroed_default() -> ViewUniform {
        bytemuck::Zeroable::zeroed()
    }
}
