//! Screen-space fluid rendering (van der Laan, Green, Sainz 2009, "Screen Space Fluid Rendering
//! with Curvature Flow"), drawn straight from the simulation's position buffer.
//!
//! With `anisotropic` set, the `anisotropy` stage (Yu and Turk 2013, src/render/anisotropy.rs)
//! runs first and the depth and thickness splats draw its ellipsoids instead of spheres.
//!
//! Every stage is compute (on the target GPU fragment shading measured far slower than compute
//! for the same arithmetic), one timed compute pass per GPU timer row, in order: `background`
//! (sky, checker floor and box edges, ray-cast per pixel), `fluid-depth` (per-particle sphere
//! splats into an atomic depth buffer, resolved to linear depth), `thickness` (per-particle
//! additive fixed-point chord splats, resolved, then a separable blur), `smooth` (narrow-range,
//! bilateral or curvature flow), `fluid-normals` (from the smoothed depth) and `shade`
//! (Fresnel, refraction, absorption, specular; or one of the debug views).
//!
//! There is no z-buffer: the depth pass's atomic buffer (`atomicMax` of inverted f32 bits of
//! the linear eye depth) is the front-most-surface depth buffer, order-independent like the
//! sphere passes' (src/render/mod.rs). The per-pixel kernels run one thread per pixel in 8x8
//! workgroups, read their inputs with `textureLoad` (unfilterable float textures) and
//! `textureStore` their result into a storage texture; every kernel binds by name what its
//! WGSL declares (the camera, the `fluid` uniform, the particles, the targets below). The
//! frame is Rgba8Unorm holding sRGB values encoded by `shade` (storage textures cannot be sRGB).

mod background;
mod depth;
mod diffuse;
mod normals;
pub mod obstacles;
mod shade;
mod smooth;
mod thickness;

use std::cell::{Cell, RefCell};

use crate::error::Result;
use crate::gpu::timer::Recorder;
use crate::gpu::types::{CameraUniform, FluidUniform};
use crate::cpu::anisotropy::AnisoParams;
use crate::gpu::{readback, storage_buffer, GpuContext, Named};
use crate::render::anisotropy::Anisotropy;
use crate::output::Image;
use crate::render::{camera_uniform, check_binding, uniform_of, FrameView};
use crate::scene::{Pass, Smoothing};
use crate::sim::Simulation;

/// Linear depth written where no particle is (`BG_DEPTH` in the shaders' prelude), m.
pub use crate::gpu::shader::BACKGROUND_DEPTH;
/// Largest smoothing / blur radius, pixels.
pub const MAX_FILTER_PX: f32 = 32.0;
/// Smoothing filter radius in units of the projected particle radius.
pub const FILTER_SCALE: f32 = 3.0;
/// Filter depth range (and silhouette threshold) in particle radii (Truong and Yuksel 2018).
pub const DEPTH_RANGE_RADII: f32 = 10.0;

pub(crate) const LINEAR_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
/// R32Float: R16Float is not a storage format.
pub(crate) const THICKNESS_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
pub(crate) const NORMAL_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
pub(crate) const BACKGROUND_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// The frame: sRGB-encoded by `shade` into a linear-format storage texture.
pub(crate) const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// Which image the fluid renderer writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FluidPass {
    /// The shaded water over the background scene.
    Fluid = 0,
    /// Raw linear depth as grey over the domain's depth range (background white).
    Depth = 1,
    /// Blurred thickness as grey (white at half the domain's largest extent).
    Thickness = 2,
    /// Smoothed depth as grey, like `Depth`.
    SmoothedDepth = 3,
    /// World-space normals as 0.5 n + 0.5 (background black).
    Normals = 4,
}

impl FluidPass {
    /// The fluid pass for a scene pass, None for the sphere passes.
    pub fn from_pass(p: Pass) -> Option<FluidPass> {
        match p {
            Pass::Fluid => Some(FluidPass::Fluid),
            Pass::Depth => Some(FluidPass::Depth),
            Pass::Thickness => Some(FluidPass::Thickness),
            Pass::SmoothedDepth => Some(FluidPass::SmoothedDepth),
            Pass::FluidNormals => Some(FluidPass::Normals),
            Pass::Normals | Pass::Surface | Pass::NormalsSigned => None,
        }
    }
}

/// The fluid passes' settings for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidView {
    pub pass: FluidPass,
    pub smoothing: Smoothing,
    /// Curvature-flow iterations (>= 1).
    pub iterations: u32,
    /// Dimensionless curvature-flow step.
    pub curvature_dt: f32,
    /// Beer-Lambert coefficients (already times the strength), 1/m, linear RGB.
    pub absorption: [f32; 3],
    /// Lattice spacing, m (thickness calibration).
    pub spacing: f32,
    /// Domain corners, m (floor, box edges, depth range of the debug views).
    pub domain_min: [f32; 3],
    pub domain_max: [f32; 3],
    /// Draw each particle as its anisotropic ellipsoid (Yu and Turk 2013) instead of a sphere.
    pub anisotropic: bool,
}

/// An intermediate image of the last encoded frame, for tests and inspection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FluidTarget {
    /// Linear depth, m (`BACKGROUND_DEPTH` off the fluid); 1 value per pixel.
    RawDepth,
    /// The smoothing's result, same units; 1 value per pixel.
    SmoothedDepth,
    /// Blurred thickness, m; 1 value per pixel.
    Thickness,
    /// World normal xyz and a fluid flag w; 4 values per pixel.
    Normals,
    /// The background scene, linear RGBA; 4 values per pixel.
    Background,
}

/// Which texture holds the smoothed depth.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum DepthSrc {
    Raw = 0,
    A = 1,
    B = 2,
}

fn texture(ctx: &GpuContext, label: &str, w: u32, h: u32, format: wgpu::TextureFormat) -> wgpu::Texture {
    texture_with(ctx, label, w, h, format, wgpu::TextureUsages::STORAGE_BINDING)
}

/// A 2D image that can also be sampled and copied out, with the extra `usage` (storage for the
/// compute passes, render attachment for the obstacles).
pub(crate) fn texture_with(ctx: &GpuContext, label: &str, w: u32, h: u32, format: wgpu::TextureFormat, usage: wgpu::TextureUsages) -> wgpu::Texture {
    ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: usage | wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    })
}

/// A target texture and the view its kernels bind.
pub(crate) struct Target {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
}

impl Target {
    fn new(ctx: &GpuContext, label: &str, w: u32, h: u32, format: wgpu::TextureFormat) -> Target {
        let texture = texture(ctx, label, w, h, format);
        let view = texture.create_view(&Default::default());
        Target { texture, view }
    }

    pub fn bind(&self) -> wgpu::BindingResource<'_> {
        wgpu::BindingResource::TextureView(&self.view)
    }
}

/// Every image of the fluid renderer, the splat passes' per-pixel atomic buffers, and the two
/// uniforms (camera, `fluid`) every pass binds.
pub(crate) struct Targets {
    pub camera: wgpu::Buffer,
    pub fluid: wgpu::Buffer,
    /// Inverted f32 bits of the nearest linear depth per pixel, 0 = no particle.
    pub depth_key: wgpu::Buffer,
    /// Summed chord lengths per pixel, micrometres.
    pub thick_key: wgpu::Buffer,
    pub depth_raw: Target,
    pub smooth: [Target; 2],
    pub thick: [Target; 2],
    pub normals: Target,
    pub background: Target,
    pub out: Target,
    /// Spray/foam and bubble coverage (`diffuse`), 1x1 when `[diffuse]` is off.
    pub diffuse: Target,
}

impl Targets {
    fn new(ctx: &GpuContext, w: u32, h: u32, diffuse: bool) -> Targets {
        let pixels = w as u64 * h as u64;
        Targets {
            camera: uniform_of::<CameraUniform>(ctx, "tidal.camera"),
            fluid: uniform_of::<FluidUniform>(ctx, "tidal.fluid.uniform"),
            depth_key: storage_buffer(ctx, "tidal.fluid.depth_key", pixels * 4),
            thick_key: storage_buffer(ctx, "tidal.fluid.thickness_key", pixels * 4),
            depth_raw: Target::new(ctx, "tidal.fluid.depth", w, h, LINEAR_DEPTH_FORMAT),
            smooth: [
                Target::new(ctx, "tidal.fluid.smooth_a", w, h, LINEAR_DEPTH_FORMAT),
                Target::new(ctx, "tidal.fluid.smooth_b", w, h, LINEAR_DEPTH_FORMAT),
            ],
            thick: [
                Target::new(ctx, "tidal.fluid.thickness", w, h, THICKNESS_FORMAT),
                Target::new(ctx, "tidal.fluid.thickness_tmp", w, h, THICKNESS_FORMAT),
            ],
            normals: Target::new(ctx, "tidal.fluid.normals", w, h, NORMAL_FORMAT),
            background: Target::new(ctx, "tidal.fluid.background", w, h, BACKGROUND_FORMAT),
            out: Target::new(ctx, "tidal.fluid.color", w, h, COLOR_FORMAT),
            diffuse: if diffuse { Target::new(ctx, "tidal.fluid.diffuse", w, h, diffuse::DIFFUSE_FORMAT) } else { Target::new(ctx, "tidal.fluid.diffuse", 1, 1, diffuse::DIFFUSE_FORMAT) },
        }
    }

    /// The uniforms, named as the shaders bind them, plus `more`.
    pub fn with<'a>(&'a self, more: Vec<(&'a str, wgpu::BindingResource<'a>)>) -> Named<'a> {
        let mut v = vec![("camera", self.camera.as_entire_binding()), ("fluid", self.fluid.as_entire_binding())];
        v.extend(more);
        Named(v)
    }

    /// Where a smoothing step reading `s` writes (Raw -> A -> B -> A ...).
    pub fn depth_dst(&self, s: DepthSrc) -> &Target {
        self.depth_src(next(s))
    }

    pub fn depth_src(&self, s: DepthSrc) -> &Target {
        match s {
            DepthSrc::Raw => &self.depth_raw,
            DepthSrc::A => &self.smooth[0],
            DepthSrc::B => &self.smooth[1],
        }
    }
}

/// The smoothing target after `s`: raw and B go to A, A to B.
pub(crate) fn next(s: DepthSrc) -> DepthSrc {
    if s == DepthSrc::A {
        DepthSrc::B
    } else {
        DepthSrc::A
    }
}

/// The screen-space fluid renderer: owns its targets and pipelines; reads `sim.buffers.pos`.
pub struct FluidRenderer {
    pub width: u32,
    pub height: u32,
    targets: Targets,
    background: background::Background,
    depth: depth::Depth,
    thickness: thickness::Thickness,
    smooth: smooth::Smooth,
    normals: normals::Normals,
    shade: shade::Shade,
    obstacles: obstacles::ObstacleLayer,
    /// Where the last encoded frame's smoothed depth is.
    last_smoothed: Cell<DepthSrc>,
    /// The anisotropy stage and the ellipsoid splats, built on the first anisotropic frame
    /// (their grid depends on the view's domain and spacing).
    aniso: RefCell<Option<AnisoPasses>>,
    /// Spray, foam and bubbles (`[diffuse]`), None when off.
    diffuse: Option<diffuse::DiffuseSplat>,
}

/// The `anisotropy` stage and the depth and thickness splats that draw its ellipsoids.
struct AnisoPasses {
    key: ([f32; 3], [f32; 3], f32),
    stage: Anisotropy,
    depth: depth::Splat,
    thickness: depth::Splat,
}

impl AnisoPasses {
    fn new(ctx: &GpuContext, t: &Targets, sim: &Simulation, fv: &FluidView, obstacles: &obstacles::ObstacleLayer) -> Result<AnisoPasses> {
        let stage = Anisotropy::new(ctx, sim, fv.domain_min, fv.domain_max, fv.spacing)?;
        let ell = || vec![("ell_c", stage.ell_c.as_entire_binding()), ("ell_m", stage.ell_m.as_entire_binding())];
        let mut d = vec![("depth_key", t.depth_key.as_entire_binding()), ("depth_out", t.depth_raw.bind())];
        d.extend(ell());
        let mut th = vec![("thick_key", t.thick_key.as_entire_binding()), ("thick_out", t.thick[0].bind())];
        th.extend(ell());
        th.extend(obstacles.bindings());
        let depth = depth::Splat::new(ctx, t, sim, "depth_aniso", Named(d))?;
        let thickness = depth::Splat::new(ctx, t, sim, "thickness_aniso", Named(th))?;
        Ok(AnisoPasses { key: (fv.domain_min, fv.domain_max, fv.spacing), stage, depth, thickness })
    }
}

impl FluidRenderer {
    /// Builds every pass for `width` x `height` (checked against the device by the caller).
    pub fn new(ctx: &GpuContext, sim: &Simulation, width: u32, height: u32) -> Result<FluidRenderer> {
        check_binding(ctx, width, height, "splat buffer")?;
        let targets = Targets::new(ctx, width, height, sim.diffuse.is_some());
        let obstacles = obstacles::ObstacleLayer::of_sim(ctx, &targets.camera, sim, width, height)?;
        Ok(FluidRenderer {
            width,
            height,
            background: background::Background::new(ctx, &targets)?,
            depth: depth::Depth::new(ctx, &targets, sim)?,
            thickness: thickness::Thickness::new(ctx, &targets, sim, &obstacles)?,
            smooth: smooth::Smooth::new(ctx, &targets)?,
            normals: normals::Normals::new(ctx, &targets)?,
            shade: shade::Shade::new(ctx, &targets, &obstacles)?,
            diffuse: diffuse::DiffuseSplat::new(ctx, &targets, sim, width, height)?,
            obstacles,
            targets,
            last_smoothed: Cell::new(DepthSrc::Raw),
            aniso: RefCell::new(None),
        })
    }

    /// The `fluid` uniform for one frame.
    pub fn uniform(&self, view: &FrameView, fv: &FluidView) -> FluidUniform {
        let cam = &view.camera;
        let v = cam.view();
        let tan_half = (cam.fov_deg.to_radians() * 0.5).tan();
        let r = view.particle_radius.max(1e-9);
        let (lo, hi) = (glam::Vec3::from(fv.domain_min), glam::Vec3::from(fv.domain_max));
        let mut view_lo = f32::INFINITY;
        let mut view_hi = 0.0f32;
        for i in 0..8 {
            let c = glam::Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            let d = -(v.transform_point3(c)).z;
            view_lo = view_lo.min(d);
            view_hi = view_hi.max(d);
        }
        let view_lo = view_lo.max(cam.near);
        let extent = (hi - lo).max_element();
        let dist = (cam.eye - cam.target).length().max(1e-6);
        let sphere = 4.0 / 3.0 * std::f32::consts::PI * r * r * r;
        let px_per_m = self.height as f32 / (2.0 * tan_half * dist);
        let a = fv.absorption;
        FluidUniform {
            domain_min: [lo.x, lo.y, lo.z, 0.0],
            domain_max: [hi.x, hi.y, hi.z, 0.0],
            absorption: [a[0], a[1], a[2], 0.0],
            thickness_scale: fv.spacing.powi(3) / sphere,
            depth_range: DEPTH_RANGE_RADII * r,
            max_filter_px: MAX_FILTER_PX,
            filter_scale: FILTER_SCALE,
            curvature_dt: fv.curvature_dt,
            view_lo,
            view_hi: view_hi.max(view_lo + 1e-3),
            thick_ref: 0.5 * extent,
            blur_px: (r * px_per_m).clamp(1.0, MAX_FILTER_PX),
            mode: fv.pass as u32,
            _pad0: 0,
            _pad1: 0,
        }
    }

    /// Records the passes `fv.pass` needs (not the frame's readback: `FrameRenderer::copy_frame`).
    pub fn encode(&self, rec: &mut Recorder, sim: &Simulation, view: &FrameView, fv: &FluidView) -> Result<()> {
        let ctx = rec.ctx();
        let n = sim.num_particles();
        let cam = camera_uniform(&view.camera, self.width, self.height, view.particle_radius.max(1e-9), n);
        ctx.queue.write_buffer(&self.targets.camera, 0, bytemuck::bytes_of(&cam));
        ctx.queue.write_buffer(&self.targets.fluid, 0, bytemuck::bytes_of(&self.uniform(view, fv)));
        let t = &self.targets;
        let size = (self.width, self.height);
        let needs_depth = fv.pass != FluidPass::Thickness;
        let needs_smooth = matches!(fv.pass, FluidPass::Fluid | FluidPass::SmoothedDepth | FluidPass::Normals);
        let needs_normals = matches!(fv.pass, FluidPass::Fluid | FluidPass::Normals);
        let needs_thickness = matches!(fv.pass, FluidPass::Fluid | FluidPass::Thickness);
        if fv.pass == FluidPass::Fluid {
            self.background.encode(rec, size)?;
        }
        self.obstacles.encode(rec)?;
        let mut aniso = self.aniso.borrow_mut();
        if fv.anisotropic && (needs_depth || needs_thickness) {
            let key = (fv.domain_min, fv.domain_max, fv.spacing);
            if aniso.as_ref().map(|a| a.key) != Some(key) {
                *aniso = Some(AnisoPasses::new(ctx, t, sim, fv, &self.obstacles)?);
            }
            if let Some(a) = aniso.as_ref() {
                a.stage.encode(rec, &AnisoParams::new(fv.spacing, view.particle_radius.max(1e-9)), n)?;
            }
        }
        let ell = aniso.as_ref().filter(|_| fv.anisotropic);
        if needs_depth {
            self.depth.encode(rec, t, size, n, ell.map(|a| &a.depth))?;
        }
        if needs_thickness {
            self.thickness.encode(rec, t, size, n, ell.map(|a| &a.thickness))?;
        }
        let src = if needs_smooth { self.smooth.encode(rec, size, fv.smoothing, fv.iterations)? } else { DepthSrc::Raw };
        self.last_smoothed.set(src);
        if needs_normals {
            self.normals.encode(rec, size, src)?;
        }
        if let (FluidPass::Fluid, Some(d)) = (fv.pass, &self.diffuse) {
            d.encode(rec, size)?;
        }
        self.shade.encode(rec, size, src)
    }

    /// The frame texture (Rgba8Unorm, sRGB-encoded).
    pub(crate) fn frame_texture(&self) -> &wgpu::Texture {
        &self.targets.out.texture
    }

    /// Reads the ellipsoids of the last anisotropic frame (tests): `ell_c` and `ell_m` as
    /// `cpu::anisotropy::Ellipsoid`s; None before the first anisotropic frame.
    pub fn read_ellipsoids(&self, ctx: &GpuContext, n: usize) -> Result<Option<Vec<crate::cpu::anisotropy::Ellipsoid>>> {
        let aniso = self.aniso.borrow();
        let Some(a) = aniso.as_ref() else { return Ok(None) };
        let c: Vec<[f32; 4]> = readback::read_buffer(ctx, &a.stage.ell_c, n)?;
        let m: Vec<[[f32; 4]; 2]> = readback::read_buffer(ctx, &a.stage.ell_m, n)?;
        Ok(Some(c.into_iter().zip(m).map(|(centre, m)| crate::cpu::anisotropy::Ellipsoid { centre, m }).collect()))
    }

    /// Reads the last submitted frame back, waiting for it.
    pub fn read_frame(&self, ctx: &GpuContext) -> Result<Image> {
        let rgba = readback::read_texture(ctx, self.frame_texture(), 4)?;
        Ok(Image { width: self.width, height: self.height, rgba })
    }

    /// Reads an intermediate image of the last submitted frame as f32 values, row by row.
    pub fn read_target(&self, ctx: &GpuContext, which: FluidTarget) -> Result<Vec<f32>> {
        let t = &self.targets;
        let (tex, bpp) = match which {
            FluidTarget::RawDepth => (&t.depth_raw.texture, 4),
            FluidTarget::SmoothedDepth => (&t.depth_src(self.last_smoothed.get()).texture, 4),
            FluidTarget::Thickness => (&t.thick[0].texture, 4),
            FluidTarget::Normals => (&t.normals.texture, 8),
            FluidTarget::Background => (&t.background.texture, 8),
        };
        let bytes = readback::read_texture(ctx, tex, bpp)?;
        Ok(if bpp == 4 {
            bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
        } else {
            bytes.chunks_exact(2).map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32()).collect()
        })
    }
}
