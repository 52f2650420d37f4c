//! The `thickness` pass (van der Laan et al. 2009, sec. 3.2) by compute splatting: every
//! particle adds the length of the view ray's chord through its sphere per pixel of its
//! footprint (no depth test) into an atomic u32 buffer as fixed-point micrometres (integer
//! sums, so the result does not depend on the order), scaled so a filled lattice sums to the
//! fluid's thickness; a per-pixel kernel resolves it into the R32Float thickness in metres,
//! then a separable Gaussian blur (horizontal into the scratch target, vertical back). One
//! timed compute pass.

use super::depth::Splat;
use super::{checked, per_pixel, timed, Shared, Targets, THICKNESS_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};
use crate::sim::Simulation;

pub(crate) struct Thickness {
    splat: Splat,
    blur_h: wgpu::ComputePipeline,
    blur_v: wgpu::ComputePipeline,
    /// Reads thick[0] into thick[1], and thick[1] into thick[0].
    group_h: wgpu::BindGroup,
    group_v: wgpu::BindGroup,
}

impl Thickness {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets, sim: &Simulation) -> Result<Thickness> {
        let splat = Splat::new(ctx, shared, sim, "thickness", &t.thick_key, &t.thick[0])?;
        let blur = shader::find("thickness_blur")?.module(ctx)?;
        checked(ctx, "thickness_blur", || -> Result<Thickness> {
            Ok(Thickness {
                splat,
                blur_h: shared.pipeline(ctx, &blur, "tidal.fluid.thickness_blur_h", "blur_h", THICKNESS_FORMAT)?,
                blur_v: shared.pipeline(ctx, &blur, "tidal.fluid.thickness_blur_v", "blur_v", THICKNESS_FORMAT)?,
                group_h: shared.bind(ctx, "tidal.fluid.thickness_blur_h", [Some(&t.thick[0]), None, None, None, None], &t.thick[1])?,
                group_v: shared.bind(ctx, "tidal.fluid.thickness_blur_v", [Some(&t.thick[1]), None, None, None, None], &t.thick[0])?,
            })
        })?
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, t: &Targets, size: (u32, u32), particles: u32, timer: &mut Option<&mut GpuTimer>) {
        enc.clear_buffer(&t.thick_key, 0, None);
        timed(enc, "thickness", timer, |pass| {
            self.splat.record(pass, particles, size);
            per_pixel(pass, &self.blur_h, &self.group_h, size);
            per_pixel(pass, &self.blur_v, &self.group_v, size);
        });
    }
}
