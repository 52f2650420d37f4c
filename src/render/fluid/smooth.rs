//! The `smooth` pass: the raw fluid depth smoothed by one of three filters, ping-ponging
//! between two R32Float targets:
//! - narrow-range (Truong and Yuksel 2018): horizontal, vertical, then a small 2D pass;
//! - bilateral: horizontal then vertical, depth-difference weighted;
//! - curvature flow (van der Laan et al. 2009, sec. 4): `iterations` explicit steps.
//!
//! Every filter leaves background pixels as they are and never mixes them in.

use super::{checked, fullscreen, DepthSrc, Shared, Targets, LINEAR_DEPTH_FORMAT};
use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::{shader, GpuContext};
use crate::scene::Smoothing;

pub(crate) struct Smooth {
    narrow_h: wgpu::RenderPipeline,
    narrow_v: wgpu::RenderPipeline,
    narrow_2d: wgpu::RenderPipeline,
    bilateral_h: wgpu::RenderPipeline,
    bilateral_v: wgpu::RenderPipeline,
    curvature: wgpu::RenderPipeline,
    /// Bind groups reading raw, A and B (indexed by `DepthSrc`).
    from: [wgpu::BindGroup; 3],
}

impl Smooth {
    pub fn new(ctx: &GpuContext, shared: &Shared, t: &Targets) -> Result<Smooth> {
        let narrow = shader::find("smooth_narrow")?.module(ctx)?;
        let bilateral = shader::find("smooth_bilateral")?.module(ctx)?;
        let curvature = shader::find("curvature_flow")?.module(ctx)?;
        let f = LINEAR_DEPTH_FORMAT;
        checked(ctx, "smooth", || Smooth {
            narrow_h: shared.pipeline(ctx, &narrow, "tidal.fluid.narrow_h", "fs_h", f),
            narrow_v: shared.pipeline(ctx, &narrow, "tidal.fluid.narrow_v", "fs_v", f),
            narrow_2d: shared.pipeline(ctx, &narrow, "tidal.fluid.narrow_2d", "fs_2d", f),
            bilateral_h: shared.pipeline(ctx, &bilateral, "tidal.fluid.bilateral_h", "fs_h", f),
            bilateral_v: shared.pipeline(ctx, &bilateral, "tidal.fluid.bilateral_v", "fs_v", f),
            curvature: shared.pipeline(ctx, &curvature, "tidal.fluid.curvature_flow", "fs_main", f),
            from: [DepthSrc::Raw, DepthSrc::A, DepthSrc::B]
                .map(|s| shared.bind(ctx, "tidal.fluid.smooth", [Some(t.depth_src(s)), None, None, None, None])),
        })
    }

    /// Records the filter; returns where the smoothed depth is.
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        t: &Targets,
        method: Smoothing,
        iterations: u32,
        timer: &mut Option<&mut GpuTimer>,
    ) -> DepthSrc {
        let mut step = |label: &str, pipeline: &wgpu::RenderPipeline, src: DepthSrc, dst: DepthSrc| {
            fullscreen(enc, label, "smooth", t.depth_src(dst), pipeline, &self.from[src as usize], timer);
            dst
        };
        match method {
            Smoothing::NarrowRange => {
                step("smooth-narrow-h", &self.narrow_h, DepthSrc::Raw, DepthSrc::A);
                step("smooth-narrow-v", &self.narrow_v, DepthSrc::A, DepthSrc::B);
                step("smooth-narrow-2d", &self.narrow_2d, DepthSrc::B, DepthSrc::A)
            }
            Smoothing::Bilateral => {
                step("smooth-bilateral-h", &self.bilateral_h, DepthSrc::Raw, DepthSrc::A);
                step("smooth-bilateral-v", &self.bilateral_v, DepthSrc::A, DepthSrc::B)
            }
            Smoothing::CurvatureFlow => {
                let mut src = DepthSrc::Raw;
                for _ in 0..iterations.max(1) {
                    let dst = if src == DepthSrc::A { DepthSrc::B } else { DepthSrc::A };
                    src = step("smooth-curvature-flow", &self.curvature, src, dst);
                }
                src
            }
        }
    }
}
