//! The `smooth` pass: the raw fluid depth smoothed by one of three filters (per-pixel compute
//! kernels in one timed compute pass), ping-ponging between two R32Float targets:
//! - narrow-range (Truong and Yuksel 2018): horizontal, vertical, then a small 2D pass;
//! - bilateral: horizontal then vertical, depth-difference weighted;
//! - curvature flow (van der Laan et al. 2009, sec. 4): `iterations` explicit steps.
//!
//! Every filter leaves background pixels as they are and never mixes them in.

use super::{checked, next, per_pixel, timed, DepthSrc, Shared, Targets, LINEAR_DEPTH_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};
use crate::scene::Smoothing;

pub(crate) struct Smooth {
    narrow_h: wgpu::ComputePipeline,
    narrow_v: wgpu::ComputePipeline,
    narrow_2d: wgpu::ComputePipeline,
    bilateral_h: wgpu::ComputePipeline,
    bilateral_v: wgpu::ComputePipeline,
    curvature: wgpu::ComputePipeline,
    /// Bind groups reading raw, A and B (indexed by `DepthSrc`), each storing into `next(src)`.
    from: [wgpu::BindGroup; 3],
}

impl Smooth {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets) -> Result<Smooth> {
        let narrow = shader::find("smooth_narrow")?.module(ctx)?;
        let bilateral = shader::find("smooth_bilateral")?.module(ctx)?;
        let curvature = shader::find("curvature_flow")?.module(ctx)?;
        let f = LINEAR_DEPTH_FORMAT;
        checked(ctx, "smooth", || -> Result<Smooth> {
            let bind = |s: DepthSrc| shared.bind(ctx, "tidal.fluid.smooth", [Some(t.depth_src(s)), None, None, None, None], t.depth_dst(s));
            Ok(Smooth {
                narrow_h: shared.pipeline(ctx, &narrow, "tidal.fluid.narrow_h", "narrow_h", f)?,
                narrow_v: shared.pipeline(ctx, &narrow, "tidal.fluid.narrow_v", "narrow_v", f)?,
                narrow_2d: shared.pipeline(ctx, &narrow, "tidal.fluid.narrow_2d", "narrow_2d", f)?,
                bilateral_h: shared.pipeline(ctx, &bilateral, "tidal.fluid.bilateral_h", "bilateral_h", f)?,
                bilateral_v: shared.pipeline(ctx, &bilateral, "tidal.fluid.bilateral_v", "bilateral_v", f)?,
                curvature: shared.pipeline(ctx, &curvature, "tidal.fluid.curvature_flow", "main", f)?,
                from: [bind(DepthSrc::Raw)?, bind(DepthSrc::A)?, bind(DepthSrc::B)?],
            })
        })?
    }

    /// Records the filter; returns where the smoothed depth is.
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        size: (u32, u32),
        method: Smoothing,
        iterations: u32,
        timer: &mut Option<&mut GpuTimer>,
    ) -> DepthSrc {
        let mut out = DepthSrc::Raw;
        timed(enc, "smooth", timer, |pass| {
            let mut step = |pipeline: &wgpu::ComputePipeline, src: DepthSrc| {
                per_pixel(pass, pipeline, &self.from[src as usize], size);
                next(src)
            };
            out = match method {
                Smoothing::NarrowRange => {
                    let a = step(&self.narrow_h, DepthSrc::Raw);
                    let b = step(&self.narrow_v, a);
                    step(&self.narrow_2d, b)
                }
                Smoothing::Bilateral => {
                    let a = step(&self.bilateral_h, DepthSrc::Raw);
                    step(&self.bilateral_v, a)
                }
                Smoothing::CurvatureFlow => {
                    let mut src = DepthSrc::Raw;
                    for _ in 0..iterations.max(1) {
                        src = step(&self.curvature, src);
                    }
                    src
                }
            };
        });
        out
    }
}
