//! Per-stage GPU timings from timestamp queries: each timed pass writes a begin and an end
//! timestamp; after the frame the pairs are resolved, read back and summed per stage name.

use crate::error::Result;
use crate::gpu::{readback, GpuContext};

/// Most queries in one frame (pairs of begin/end).
pub const MAX_QUERIES: u32 = 4096;

pub struct GpuTimer {
    query_set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    /// Stage name of each recorded pair, in order.
    labels: Vec<&'static str>,
    period_ns: f32,
}

impl GpuTimer {
    /// None when the adapter has no timestamp queries.
    pub fn new(ctx: &GpuContext) -> Option<GpuTimer> {
        if !ctx.timestamps {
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
    pub fn compute_writes(&mut self, stage: &'static str) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let i = self.next(stage)?;
        Some(wgpu::ComputePassTimestampWrites {
            query_set: &self.query_set,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    pub fn render_writes(&mut self, stage: &'static str) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        let i = self.next(stage)?;
        Some(wgpu::RenderPassTimestampWrites {
            query_set: &self.query_set,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    fn next(&mut self, stage: &'static str) -> Option<u32> {
        let i = self.labels.len() as u32;
        if 2 * i + 2 > MAX_QUERIES {
            return None;
        }
        self.labels.push(stage);
        Some(i)
    }

    /// Records the resolve of everything written since the last `finish`.
    pub fn resolve(&self, encoder: &mut wgpu::CommandEncoder) {
        let n = 2 * self.labels.len() as u32;
        if n > 0 {
            encoder.resolve_query_set(&self.query_set, 0..n, &self.resolve, 0);
        }
    }

    /// Reads the resolved timestamps (after the encoder from `resolve` was submitted) and
    /// returns (stage, milliseconds) summed per stage in first-seen order; then starts over.
    pub fn finish(&mut self, ctx: &GpuContext) -> Result<Vec<(&'static str, f64)>> {
        let n = self.labels.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let raw: Vec<u64> = readback::read_buffer(ctx, &self.resolve, 2 * n)?;
        let mut out: Vec<(&'static str, f64)> = Vec::new();
        for (i, label) in self.labels.iter().enumerate() {
            let dt = raw[2 * i + 1].saturating_sub(raw[2 * i]) as f64 * self.period_ns as f64 * 1e-6;
            match out.iter_mut().find(|(l, _)| l == label) {
                Some(e) => e.1 += dt,
                None => out.push((label, dt)),
            }
        }
        self.labels.clear();
        Ok(out)
    }
}
