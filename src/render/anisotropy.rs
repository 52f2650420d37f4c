//! The `anisotropy` stage of the fluid passes (Yu and Turk 2013; shaders/render/anisotropy.wgsl,
//! CPU twin src/cpu/anisotropy.rs): one ellipsoid per particle from the simulation's `pos`
//! buffer, bound by name, into the renderer's own `ell_c` / `ell_m` buffers, which the
//! anisotropic depth and thickness splats read. It builds its own neighbour grid (cells of the
//! neighbour radius over the domain), so it serves every backend and loaded caches alike.

use crate::cpu::anisotropy::AnisoParams;
use crate::error::Result;
use crate::gpu::timer::Recorder;
use crate::gpu::{storage_buffer, Chain, GpuContext, Kernel, Module, Named};
use crate::render::uniform_of;
use crate::sim::Simulation;

/// Most grid cells; a larger domain gets coarser cells (slower, same result).
pub const MAX_CELLS: u64 = 1 << 22;

/// Twin of the shader's `Aniso` uniform.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct AnisoUniform {
    pub origin: [f32; 4],
    pub dims: [u32; 4],
    pub radius: f32,
    pub particle_radius: f32,
    pub lambda: f32,
    pub k_r: f32,
    pub k_n: f32,
    pub max_scale: f32,
    pub n_eps: u32,
    pub num_particles: u32,
    pub _pad: [u32; 4],
}

/// The grid (cell edge, m; cells per axis) for a domain and neighbour radius.
pub fn grid(domain_min: [f32; 3], domain_max: [f32; 3], radius: f32) -> (f32, [u32; 3]) {
    let ext = glam::Vec3::from(domain_max) - glam::Vec3::from(domain_min);
    let mut cell = radius.max(1e-9);
    loop {
        let d = (ext / cell).ceil().max(glam::Vec3::ONE).as_uvec3();
        if d.x as u64 * d.y as u64 * d.z as u64 <= MAX_CELLS {
            return (cell, d.to_array());
        }
        cell *= 1.25;
    }
}

pub struct Anisotropy {
    uniform: wgpu::Buffer,
    count_buf: wgpu::Buffer,
    cursor: wgpu::Buffer,
    /// Per particle: (smoothed centre, largest semi-axis), m.
    pub ell_c: wgpu::Buffer,
    /// Per particle, two vec4: the ellipsoid matrix, volume ratio and neighbour count.
    pub ell_m: wgpu::Buffer,
    count: Kernel,
    scan: Kernel,
    scatter: Kernel,
    order: Kernel,
    ellipsoids: Kernel,
    dims: [u32; 3],
    cell: f32,
    origin: [f32; 3],
}

impl Anisotropy {
    /// Buffers and kernels for `sim`'s particles over the domain, with neighbour radius from
    /// `spacing` (m).
    pub fn new(ctx: &GpuContext, sim: &Simulation, domain_min: [f32; 3], domain_max: [f32; 3], spacing: f32) -> Result<Anisotropy> {
        let n = sim.capacity as u64; // emitters: sized for the most particles
        let (cell, dims) = grid(domain_min, domain_max, crate::cpu::anisotropy::RADIUS_SPACINGS * spacing);
        let cells = dims[0] as u64 * dims[1] as u64 * dims[2] as u64;
        let module = Module::load(ctx, "render/anisotropy")?;
        let uniform = uniform_of::<AnisoUniform>(ctx, "tidal.aniso.uniform");
        let key = storage_buffer(ctx, "tidal.aniso.key", n * 4);
        let count_buf = storage_buffer(ctx, "tidal.aniso.count", cells * 4);
        let start = storage_buffer(ctx, "tidal.aniso.start", cells * 4);
        let cursor = storage_buffer(ctx, "tidal.aniso.cursor", cells * 4);
        let list = storage_buffer(ctx, "tidal.aniso.list", n * 4);
        let ell_c = storage_buffer(ctx, "tidal.aniso.centre", n * 16);
        let ell_m = storage_buffer(ctx, "tidal.aniso.matrix", n * 32);
        let own = Named(vec![
            ("aniso", uniform.as_entire_binding()),
            ("an_key", key.as_entire_binding()),
            ("an_count", count_buf.as_entire_binding()),
            ("an_start", start.as_entire_binding()),
            ("an_cursor", cursor.as_entire_binding()),
            ("an_list", list.as_entire_binding()),
            ("ell_c", ell_c.as_entire_binding()),
            ("ell_m", ell_m.as_entire_binding()),
        ]);
        let res = &Chain(&[&own, &sim.buffers]);
        let k = |e: &str| Kernel::new(ctx, &module, e, res);
        Ok(Anisotropy {
            count: k("count")?,
            scan: k("scan")?,
            scatter: k("scatter")?,
            order: k("order")?,
            ellipsoids: k("ellipsoids")?,
            uniform,
            count_buf,
            cursor,
            ell_c,
            ell_m,
            dims,
            cell,
            origin: domain_min,
        })
    }

    /// The uniform for `p` over `n` particles.
    pub fn uniform(&self, p: &AnisoParams, n: u32) -> AnisoUniform {
        let o = self.origin;
        let d = self.dims;
        AnisoUniform {
            origin: [o[0], o[1], o[2], self.cell],
            dims: [d[0], d[1], d[2], d[0] * d[1] * d[2]],
            radius: p.radius,
            particle_radius: p.particle_radius,
            lambda: p.lambda,
            k_r: p.k_r,
            k_n: p.k_n,
            max_scale: p.max_scale,
            n_eps: p.n_eps,
            num_particles: n,
            _pad: [0; 4],
        }
    }

    /// Records the stage as the timed pass `anisotropy`.
    pub fn encode(&self, rec: &mut Recorder, p: &AnisoParams, n: u32) -> Result<()> {
        let u = self.uniform(p, n);
        rec.ctx().queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&u));
        let enc = rec.encoder();
        enc.clear_buffer(&self.count_buf, 0, None);
        enc.clear_buffer(&self.cursor, 0, None);
        let cells = u.dims[3];
        rec.pass("anisotropy", |pass| {
            self.count.dispatch(pass, n);
            self.scan.dispatch(pass, 1);
            self.scatter.dispatch(pass, n);
            self.order.dispatch(pass, cells);
            self.ellipsoids.dispatch(pass, n);
        })
    }
}
