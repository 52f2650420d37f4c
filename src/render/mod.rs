//! Offscreen rendering of the simulation's particle buffers (never copied to the host).
//!
//! How it works (sphere passes): compute splatting. One thread per particle walks the pixels
//! of its sphere's screen footprint and keeps the nearest depth per pixel in an atomic depth
//! buffer (max of inverted depth bits, so the result does not depend on the order the atomics
//! land); a second walk records which particle owns each pixel (smallest index on ties); a
//! per-pixel pass lights the sphere and colours it by the selected visualisation into packed
//! RGBA8 (sRGB), which the readback belt copies out. Tiny, numerous spheres are cheaper
//! this way than as rasterised quads: the work is per covered pixel, not per primitive.
//! The fluid passes (`fluid`) splat their own spheres by compute the same way.

pub mod anisotropy;
pub mod camera;
pub mod fluid;

use crate::error::{Result, TidalError};
use crate::gpu::timer::Recorder;
use crate::gpu::types::{CameraUniform, SphereUniform};
use crate::gpu::readback::{self, ReadbackBelt, Ticket};
use crate::gpu::{storage_buffer, uniform_buffer, Chain, GpuContext, Kernel, Module, Named};
use crate::output::Image;
use crate::sim::Simulation;
pub use camera::{camera_uniform, scene_camera, Camera};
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
    Spheres(Box<Renderer>),
    Fluid(Box<FluidRenderer>),
}

impl FrameRenderer {
    pub fn new(ctx: &GpuContext, sim: &Simulation, width: u32, height: u32, view: &FrameView) -> Result<FrameRenderer> {
        check_size(ctx, width, height)?;
        Ok(match view.fluid {
            Some(_) => FrameRenderer::Fluid(Box::new(FluidRenderer::new(ctx, sim, width, height)?)),
            None => FrameRenderer::Spheres(Box::new(Renderer::new(ctx, sim, width, height)?)),
        })
    }

    /// Records the frame (not its readback: see `copy_frame`).
    pub fn encode(&self, rec: &mut Recorder, sim: &Simulation, view: &FrameView) -> Result<()> {
        match (self, view.fluid.as_ref()) {
            (FrameRenderer::Spheres(r), None) => r.encode(rec, sim, view),
            (FrameRenderer::Fluid(r), Some(fv)) => r.encode(rec, sim, view, fv),
            _ => Err(TidalError::Other(
                "internal: the frame view's pass needs the other renderer (sphere vs fluid); build the renderer from this view".into(),
            )),
        }
    }

    /// Reads the last submitted frame back, waiting for it (tests; runs use `copy_frame`).
    pub fn read_frame(&self, ctx: &GpuContext) -> Result<Image> {
        match self {
            FrameRenderer::Spheres(r) => r.read_frame(ctx),
            FrameRenderer::Fluid(r) => r.read_frame(ctx),
        }
    }

    /// Records the copy of the frame into the belt, after `encode`; `image` turns the bytes
    /// taken from the ticket into the frame.
    pub fn copy_frame(&self, ctx: &GpuContext, enc: &mut wgpu::CommandEncoder, belt: &mut ReadbackBelt) -> Ticket {
        match self {
            FrameRenderer::Spheres(r) => belt.copy_buffer(ctx, enc, &r.color, r.width as u64 * r.height as u64 * 4),
            FrameRenderer::Fluid(r) => belt.copy_texture(ctx, enc, r.frame_texture(), 4),
        }
    }

    /// The frame from the bytes of a `copy_frame` ticket.
    pub fn image(&self, rgba: Vec<u8>) -> Image {
        let (width, height) = self.size();
        Image { width, height, rgba }
    }

    pub fn size(&self) -> (u32, u32) {
        match self {
            FrameRenderer::Spheres(r) => (r.width, r.height),
            FrameRenderer::Fluid(r) => (r.width, r.height),
        }
    }
}

/// A uniform buffer holding `T`, written once per frame.
pub(crate) fn uniform_of<T: bytemuck::Pod>(ctx: &GpuContext, label: &str) -> wgpu::Buffer {
    uniform_buffer(ctx, label, bytemuck::bytes_of(&<T as bytemuck::Zeroable>::zeroed()))
}

/// Fails unless an image of `width` x `height` with 4-byte pixels fits one storage binding.
pub(crate) fn check_binding(ctx: &GpuContext, width: u32, height: u32, what: &str) -> Result<()> {
    let bytes = width as u64 * height as u64 * 4;
    if bytes > ctx.max_binding() {
        return Err(TidalError::Usage(format!(
            "image size {width}x{height} needs {bytes} bytes per {what}, more than this device's {} byte limit",
            ctx.max_binding()
        )));
    }
    Ok(())
}

pub struct Renderer {
    pub width: u32,
    pub height: u32,
    camera: wgpu::Buffer,
    spheres: wgpu::Buffer,
    depth_key: wgpu::Buffer,
    index_key: wgpu::Buffer,
    color: wgpu::Buffer,
    obstacles: fluid::obstacles::ObstacleLayer,
    splat_depth: Kernel,
    splat_index: Kernel,
    resolve: Kernel,
}

impl Renderer {
    pub fn new(ctx: &GpuContext, sim: &Simulation, width: u32, height: u32) -> Result<Renderer> {
        check_size(ctx, width, height)?;
        check_binding(ctx, width, height, "frame buffer")?;
        let pixels = width as u64 * height as u64;
        let module = Module::load(ctx, "render/spheres")?;
        let camera = uniform_of::<CameraUniform>(ctx, "tidal.camera");
        // Storage, not uniform: see the note on `spheres` in spheres.wgsl (a lavapipe leak).
        let spheres = storage_buffer(ctx, "tidal.spheres", std::mem::size_of::<SphereUniform>() as u64);
        let depth_key = storage_buffer(ctx, "tidal.spheres.depth", pixels * 4);
        let index_key = storage_buffer(ctx, "tidal.spheres.index", pixels * 4);
        let color = storage_buffer(ctx, "tidal.spheres.color", pixels * 4);
        let obstacles = fluid::obstacles::ObstacleLayer::of_sim(ctx, &camera, sim, width, height)?;
        let mut own = obstacles.bindings();
        own.extend(vec![
            ("camera", camera.as_entire_binding()),
            ("spheres", spheres.as_entire_binding()),
            ("depth_key", depth_key.as_entire_binding()),
            ("index_key", index_key.as_entire_binding()),
            ("color", color.as_entire_binding()),
        ]);
        let own = Named(own);
        let res = &Chain(&[&own, &sim.buffers]);
        let splat_depth = Kernel::new(ctx, &module, "splat", res)?;
        let splat_index = Kernel::new(ctx, &module, "splat_index", res)?;
        let resolve = Kernel::new(ctx, &module, "resolve", res)?;
        Ok(Renderer { width, height, camera, spheres, depth_key, index_key, color, obstacles, splat_depth, splat_index, resolve })
    }

    /// Records the sphere pass as one timed compute pass.
    pub fn encode(&self, rec: &mut Recorder, sim: &Simulation, view: &FrameView) -> Result<()> {
        let ctx = rec.ctx();
        let n = sim.num_particles();
        let cam = camera_uniform(&view.camera, self.width, self.height, view.particle_radius, n);
        ctx.queue.write_buffer(&self.camera, 0, bytemuck::bytes_of(&cam));
        let bg = view.background;
        let spheres = SphereUniform { background: [bg[0], bg[1], bg[2], 1.0], mode: view.mode as u32, _pad0: 0, _pad1: 0, _pad2: 0 };
        ctx.queue.write_buffer(&self.spheres, 0, bytemuck::bytes_of(&spheres));
        let enc = rec.encoder();
        enc.clear_buffer(&self.depth_key, 0, None);
        enc.clear_buffer(&self.index_key, 0, None);
        self.obstacles.encode(rec)?;
        rec.pass("spheres", |pass| {
            self.splat_depth.dispatch(pass, n);
            self.splat_index.dispatch(pass, n);
            self.resolve.dispatch_pixels(pass, (self.width, self.height));
        })
    }

    /// Reads the last submitted frame back, waiting for it.
    pub fn read_frame(&self, ctx: &GpuContext) -> Result<Image> {
        let rgba = readback::read_buffer(ctx, &self.color, (self.width * self.height * 4) as usize)?;
        Ok(Image { width: self.width, height: self.height, rgba })
    }
}
