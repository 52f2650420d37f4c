//! The `thickness` pass (van der Laan et al. 2009, sec. 3.2) by compute splatting: every
//! particle adds the length of the view ray's chord through its sphere per pixel of its
//! footprint (cut by the obstacles' depth, otherwise no depth test) into an atomic u32 buffer as fixed-point micrometres (integer
//! sums, so the result does not depend on the order), scaled so a filled lattice sums to the
//! fluid's thickness; a per-pixel kernel resolves it into the R32Float thickness in metres,
//! then a separable Gaussian blur (horizontal into the scratch target, vertical back). One
//! timed compute pass.

use super::depth::Splat;
use super::Targets;
use crate::error::Result;
use crate::gpu::timer::Recorder;
use crate::gpu::{GpuContext, Kernel, Module, Named};
use crate::sim::Simulation;

pub(crate) struct Thickness {
    splat: Splat,
    blur_h: Kernel,
    blur_v: Kernel,
}

impl Thickness {
    pub fn new(ctx: &GpuContext, t: &Targets, sim: &Simulation, obstacles: &super::obstacles::ObstacleLayer) -> Result<Thickness> {
        let mut own = vec![("thick_key", t.thick_key.as_entire_binding()), ("thick_out", t.thick[0].bind())];
        own.extend(obstacles.bindings());
        let own = Named(own);
        let splat = Splat::new(ctx, t, sim, "thickness", own)?;
        let blur = Module::load(ctx, "render/thickness_blur")?;
        // Horizontal: thick[0] into thick[1]; vertical: back into thick[0].
        let h = t.with(vec![("thick_in", t.thick[0].bind()), ("thick_out", t.thick[1].bind())]);
        let v = t.with(vec![("thick_in", t.thick[1].bind()), ("thick_out", t.thick[0].bind())]);
        Ok(Thickness { splat, blur_h: Kernel::new(ctx, &blur, "blur_h", &h)?, blur_v: Kernel::new(ctx, &blur, "blur_v", &v)? })
    }

    /// Records the pass with the sphere splat, or with `ellipsoids` (render/thickness_aniso) when given.
    pub fn encode(&self, rec: &mut Recorder, t: &Targets, size: (u32, u32), particles: u32, ellipsoids: Option<&Splat>) -> Result<()> {
        rec.encoder().clear_buffer(&t.thick_key, 0, None);
        let splat = ellipsoids.unwrap_or(&self.splat);
        rec.pass("thickness", |pass| {
            splat.record(pass, particles, size);
            self.blur_h.dispatch_pixels(pass, size);
            self.blur_v.dispatch_pixels(pass, size);
        })
    }
}
