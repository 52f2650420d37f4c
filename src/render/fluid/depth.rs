//! The `fluid-depth` pass (van der Laan et al. 2009, sec. 3.1) by compute splatting: one thread
//! per particle walks its sphere's screen footprint and keeps the linear eye-space depth of the
//! sphere's front surface per pixel in an atomic u32 buffer (`atomicMax` of inverted f32 bits,
//! cleared to 0 = no particle). That buffer is the front-most-surface depth buffer of the pass
//! (there is no z-buffer) and its result does not depend on the order the atomics land; a
//! per-pixel kernel resolves it into the R32Float linear depth (`BACKGROUND_DEPTH` elsewhere).

use super::{per_pixel, timed, view_of, Shared, Targets};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext, Kernel};
use crate::sim::Simulation;

/// A splat kernel and its resolve, shared by the depth and thickness passes: `splat` (uniform,
/// positions, the atomic buffer) and `resolve` (uniform, the atomic buffer, the output texture).
pub(crate) struct Splat {
    splat: Kernel,
    resolve: Kernel,
    max_dim: u32,
}

impl Splat {
    pub fn new(ctx: &GpuContext, shared: &Shared, sim: &Simulation, name: &str, key: &wgpu::Buffer, out: &wgpu::Texture) -> Result<Splat> {
        let src = shader::find(name)?;
        let module = src.module(ctx)?;
        let out_view = view_of(out);
        let splat = Kernel::with_entries(
            ctx,
            &module,
            &format!("tidal.fluid.{name}.splat"),
            "splat",
            src.workgroup_size,
            &[
                wgpu::BindGroupEntry { binding: 0, resource: shared.uniform.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: sim.buffers.pos.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: key.as_entire_binding() },
            ],
        )?;
        let resolve = Kernel::with_entries(
            ctx,
            &module,
            &format!("tidal.fluid.{name}.resolve"),
            "resolve",
            8,
            &[
                wgpu::BindGroupEntry { binding: 0, resource: shared.uniform.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: key.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: wgpu::BindingResource::TextureView(&out_view) },
            ],
        )?;
        Ok(Splat { splat, resolve, max_dim: ctx.limits.max_compute_workgroups_per_dimension })
    }

    /// Records the splat over `particles` threads, then the resolve over the image.
    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, particles: u32, size: (u32, u32)) {
        self.splat.dispatch(pass, particles, self.max_dim);
        per_pixel(pass, &self.resolve.pipeline, &self.resolve.bind_group, size);
    }
}

pub(crate) struct Depth {
    splat: Splat,
}

impl Depth {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets, sim: &Simulation) -> Result<Depth> {
        Ok(Depth { splat: Splat::new(ctx, shared, sim, "depth", &t.depth_key, &t.depth_raw)? })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, t: &Targets, size: (u32, u32), particles: u32, timer: &mut Option<&mut GpuTimer>) {
        enc.clear_buffer(&t.depth_key, 0, None);
        timed(enc, "fluid-depth", timer, |pass| self.splat.record(pass, particles, size));
    }
}
