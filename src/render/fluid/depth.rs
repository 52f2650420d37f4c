//! The `fluid-depth` pass (van der Laan et al. 2009, sec. 3.1) by compute splatting: one thread
//! per particle walks its sphere's screen footprint and keeps the linear eye-space depth of the
//! sphere's front surface per pixel in an atomic u32 buffer (`atomicMax` of inverted f32 bits,
//! cleared to 0 = no particle). That buffer is the front-most-surface depth buffer of the pass
//! (there is no z-buffer) and its result does not depend on the order the atomics land; a
//! per-pixel kernel resolves it into the R32Float linear depth (`BACKGROUND_DEPTH` elsewhere).

use super::Targets;
use crate::error::Result;
use crate::gpu::timer::Recorder;
use crate::gpu::{Chain, GpuContext, Kernel, Module, Named};
use crate::sim::Simulation;

/// A splat kernel and its resolve, shared by the depth and thickness passes: `splat` (per
/// particle, into the atomic buffer) and `resolve` (per pixel, into the output texture).
pub(crate) struct Splat {
    splat: Kernel,
    resolve: Kernel,
}

impl Splat {
    /// The `splat` and `resolve` entry points of `render/<name>`, bound to the targets' uniforms,
    /// the particles and `own` (the atomic buffer and the output texture, by their WGSL names).
    pub fn new(ctx: &GpuContext, t: &Targets, sim: &Simulation, name: &str, own: Named<'_>) -> Result<Splat> {
        let module = Module::load(ctx, &format!("render/{name}"))?;
        let uniforms = t.with(Vec::new());
        let res = &Chain(&[&uniforms, &own, &sim.buffers]);
        Ok(Splat { splat: Kernel::new(ctx, &module, "splat", res)?, resolve: Kernel::new(ctx, &module, "resolve", res)? })
    }

    /// Records the splat over `particles` threads, then the resolve over the image.
    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, particles: u32, size: (u32, u32)) {
        self.splat.dispatch(pass, particles);
        self.resolve.dispatch_pixels(pass, size);
    }
}

pub(crate) struct Depth {
    splat: Splat,
}

impl Depth {
    pub fn new(ctx: &GpuContext, t: &Targets, sim: &Simulation) -> Result<Depth> {
        let own = Named(vec![("depth_key", t.depth_key.as_entire_binding()), ("depth_out", t.depth_raw.bind())]);
        Ok(Depth { splat: Splat::new(ctx, t, sim, "depth", own)? })
    }

    /// Records the pass with the sphere splat, or with `ellipsoids` (render/depth_aniso) when given.
    pub fn encode(&self, rec: &mut Recorder, t: &Targets, size: (u32, u32), particles: u32, ellipsoids: Option<&Splat>) -> Result<()> {
        rec.encoder().clear_buffer(&t.depth_key, 0, None);
        let splat = ellipsoids.unwrap_or(&self.splat);
        rec.pass("fluid-depth", |pass| splat.record(pass, particles, size))
    }
}
