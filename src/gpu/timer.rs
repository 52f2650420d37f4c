//! Per-stage timing of GPU work, one way on every device. Work is recorded through a
//! `Recorder`: each stage is one compute pass opened by `Recorder::pass`. With trusted GPU
//! timestamps the pass gets a begin/end timestamp pair; at the end of the frame the pairs are
//! resolved and read back through the readback belt (`GpuTimer::finish_frame`, redeemed a frame
//! later). On adapters whose timestamps are not trusted (CPU adapters: lavapipe's timestamps
//! account for a small, arbitrary part of the work), each pass is submitted on its own and
//! timed by the host around a wait, so `tidal render` and `tidal bench` report the same,
//! wall-clock, numbers there.

use std::time::Instant;

use crate::error::Result;
use crate::gpu::readback::{ReadbackBelt, Ticket};
use crate::gpu::GpuContext;
use crate::progress::{Clock, Timings};

/// Most queries in one frame (pairs of begin/end).
pub const MAX_QUERIES: u32 = 4096;

/// How a context's stages are timed.
pub fn clock_for(ctx: &GpuContext) -> Clock {
    if ctx.timestamps && ctx.info.device_type != wgpu::DeviceType::Cpu {
        Clock::Gpu
    } else {
        Clock::Wall
    }
}

pub struct GpuTimer {
    query_set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    /// Stage name of each recorded pair of this frame, in order.
    labels: Vec<&'static str>,
    period_ns: f32,
}

/// A frame's timestamps on their way back.
pub struct TimerReadback {
    ticket: Ticket,
    labels: Vec<&'static str>,
    period_ns: f32,
}

impl GpuTimer {
    /// None unless the adapter's timestamps are available and trusted (`clock_for`).
    pub fn new(ctx: &GpuContext) -> Option<GpuTimer> {
        if clock_for(ctx) != Clock::Gpu {
            return None;
        }
        let query_set = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("tidal.timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count: MAX_QUERIES,
        });
        let resolve = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tidal.timestamps.resolve"),
            size: MAX_QUERIES as u64 * 8,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        Some(GpuTimer { query_set, resolve, labels: Vec::new(), period_ns: ctx.queue.get_timestamp_period() })
    }

    /// Timestamp writes for the next pass of `stage`, or None when the query set is full.
    fn compute_writes(&mut self, stage: &'static str) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let i = self.labels.len() as u32;
        if 2 * i + 2 > MAX_QUERIES {
            return None;
        }
        self.labels.push(stage);
        Some(wgpu::ComputePassTimestampWrites {
            query_set: &self.query_set,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    /// Records the resolve of this frame's timestamps and their copy into the belt, and starts
    /// a new frame. None when no pass was timed.
    pub fn finish_frame(&mut self, ctx: &GpuContext, enc: &mut wgpu::CommandEncoder, belt: &mut ReadbackBelt) -> Option<TimerReadback> {
        let n = 2 * self.labels.len() as u32;
        if n == 0 {
            return None;
        }
        enc.resolve_query_set(&self.query_set, 0..n, &self.resolve, 0);
        let ticket = belt.copy_buffer(ctx, enc, &self.resolve, n as u64 * 8);
        Some(TimerReadback { ticket, labels: std::mem::take(&mut self.labels), period_ns: self.period_ns })
    }
}

impl TimerReadback {
    /// The frame's time per stage (summed over its passes), ms.
    pub fn take(self, ctx: &GpuContext, belt: &mut ReadbackBelt) -> Result<Timings> {
        let raw: Vec<u64> = belt.take_as(ctx, self.ticket)?;
        let mut out = Timings::default();
        for (i, label) in self.labels.iter().enumerate() {
            let dt = raw[2 * i + 1].saturating_sub(raw[2 * i]) as f64 * self.period_ns as f64 * 1e-6;
            out.add(label, dt, Clock::Gpu);
        }
        Ok(out)
    }
}

enum Mode<'t> {
    Untimed,
    Timestamps(&'t mut GpuTimer),
    /// Each pass submitted alone and timed around a wait, into these timings.
    Wall(&'t mut Timings),
}

/// Records GPU work stage by stage into one command encoder (or, timing by wall clock, into
/// one submission per pass). Clears and copies go through `encoder`.
pub struct Recorder<'c, 't> {
    ctx: &'c GpuContext,
    enc: wgpu::CommandEncoder,
    mode: Mode<'t>,
    /// Wall mode: whether `enc` holds commands not yet submitted.
    dirty: bool,
    /// Stages that ran on the host while recording (the CPU backend's), ms.
    pub host: Timings,
}

impl<'c, 't> Recorder<'c, 't> {
    fn with_mode(ctx: &'c GpuContext, label: &str, mode: Mode<'t>) -> Self {
        let enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        Recorder { ctx, enc, mode, dirty: false, host: Timings::default() }
    }

    /// No timing.
    pub fn untimed(ctx: &'c GpuContext, label: &str) -> Self {
        Self::with_mode(ctx, label, Mode::Untimed)
    }

    /// GPU timestamps around every pass.
    pub fn timestamps(ctx: &'c GpuContext, label: &str, timer: &'t mut GpuTimer) -> Self {
        Self::with_mode(ctx, label, Mode::Timestamps(timer))
    }

    /// Wall-clock time of every pass (one submission and wait each), added to `into`.
    pub fn wall(ctx: &'c GpuContext, label: &str, into: &'t mut Timings) -> Self {
        Self::with_mode(ctx, label, Mode::Wall(into))
    }

    /// The context this records for.
    pub fn ctx(&self) -> &'c GpuContext {
        self.ctx
    }

    /// The encoder, for clears and copies between passes.
    pub fn encoder(&mut self) -> &mut wgpu::CommandEncoder {
        self.dirty = true;
        &mut self.enc
    }

    fn flush(&mut self) -> Result<()> {
        let enc = std::mem::replace(&mut self.enc, self.ctx.device.create_command_encoder(&Default::default()));
        self.ctx.queue.submit([enc.finish()]);
        self.dirty = false;
        self.ctx.wait()
    }

    /// Records one compute pass of `stage`, its dispatches by `f`.
    pub fn pass(&mut self, stage: &'static str, f: impl FnOnce(&mut wgpu::ComputePass<'_>)) -> Result<()> {
        match &mut self.mode {
            Mode::Untimed => {
                let mut pass = self.enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(stage), timestamp_writes: None });
                f(&mut pass);
            }
            Mode::Timestamps(timer) => {
                let timestamp_writes = timer.compute_writes(stage);
                let mut pass = self.enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(stage), timestamp_writes });
                f(&mut pass);
            }
            Mode::Wall(_) => self.wall_timed(stage, |enc| {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(stage), timestamp_writes: None });
                f(&mut pass);
            })?,
        }
        self.dirty = true;
        Ok(())
    }

    /// Records one render pass of `stage`: `f` begins it on the encoder with the timestamp
    /// writes given (None when untimed) and records its draws.
    pub fn render_pass(
        &mut self,
        stage: &'static str,
        f: impl FnOnce(&mut wgpu::CommandEncoder, Option<wgpu::RenderPassTimestampWrites<'_>>),
    ) -> Result<()> {
        match &mut self.mode {
            Mode::Untimed => f(&mut self.enc, None),
            Mode::Timestamps(timer) => {
                let writes = timer.compute_writes(stage).map(|c| wgpu::RenderPassTimestampWrites {
                    query_set: c.query_set,
                    beginning_of_pass_write_index: c.beginning_of_pass_write_index,
                    end_of_pass_write_index: c.end_of_pass_write_index,
                });
                f(&mut self.enc, writes);
            }
            Mode::Wall(_) => self.wall_timed(stage, |enc| f(enc, None))?,
        }
        self.dirty = true;
        Ok(())
    }

    /// Wall-clock timing of one pass (adapters whose timestamps are not trusted): the work
    /// recorded before is submitted and waited for first, then `f`'s pass alone.
    fn wall_timed(&mut self, stage: &'static str, f: impl FnOnce(&mut wgpu::CommandEncoder)) -> Result<()> {
        if self.dirty {
            self.flush()?;
        }
        let t0 = Instant::now();
        f(&mut self.enc);
        self.flush()?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        if let Mode::Wall(t) = &mut self.mode {
            t.add(stage, ms, Clock::Wall);
        }
        Ok(())
    }

    /// Timing by timestamps: records the frame's resolve and readback (`GpuTimer::finish_frame`).
    pub fn finish_timer(&mut self, belt: &mut ReadbackBelt) -> Option<TimerReadback> {
        match &mut self.mode {
            Mode::Timestamps(t) => t.finish_frame(self.ctx, &mut self.enc, belt),
            _ => None,
        }
    }

    /// Submits what was recorded; returns the submission.
    pub fn submit(self) -> wgpu::SubmissionIndex {
        self.ctx.queue.submit([self.enc.finish()])
    }

    /// Finishes into a command buffer (to submit with others).
    pub fn finish(self) -> wgpu::CommandBuffer {
        self.enc.finish()
    }
}
