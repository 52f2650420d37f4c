//! The paper's CPU/GPU hybrid grid hashing (section 4, Figure 5): after the last integration
//! of a frame, positions are copied to host memory while the GPU renders; the CPU computes every
//! particle's cell id (eq. 3) with rayon in that window, and the ids go back to the GPU, so
//! the next step starts at the sort. The CPU ids are bit-identical to the GPU's (same f32
//! arithmetic), so both modes give the same particle state.

use std::time::Instant;

use crate::error::{Result, TidalError};
use crate::gpu::{readback, GpuContext};
use crate::sim::Simulation;

/// Host-side timing of one hybrid hand-over, all relative to the same clock.
#[derive(Clone, Copy, Debug, Default)]
pub struct HybridTiming {
    /// Waiting for the position copy to land (the steps before it included), ms.
    pub wait_ms: f64,
    /// The CPU cell computation, ms.
    pub cpu_cells_ms: f64,
    /// Start and end of the CPU cell computation, seconds since the frame's render submit.
    pub cpu_start_s: f64,
    pub cpu_end_s: f64,
}

pub struct HybridHasher {
    staging: wgpu::Buffer,
    n: usize,
}

impl HybridHasher {
    pub fn new(ctx: &GpuContext, sim: &Simulation) -> HybridHasher {
        let n = sim.num_particles() as usize;
        let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tidal.hybrid.positions"),
            size: (n as u64 * 16).max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        HybridHasher { staging, n }
    }

    /// Records the copy of the current positions into host-visible memory.
    pub fn encode_copy(&self, enc: &mut wgpu::CommandEncoder, sim: &Simulation) {
        enc.copy_buffer_to_buffer(&sim.buffers.pos, 0, &self.staging, 0, self.n as u64 * 16);
    }

    /// Waits for submission `copy` (which holds `encode_copy`) only, computes the cell ids on
    /// the CPU while later submissions (the render) run, and queues their upload. `render_submit`
    /// is when the render was submitted, for the overlap report.
    pub fn hash_on_cpu(
        &self,
        ctx: &GpuContext,
        sim: &Simulation,
        copy: wgpu::SubmissionIndex,
        render_submit: Instant,
    ) -> Result<HybridTiming> {
        let t0 = Instant::now();
        let (tx, rx) = std::sync::mpsc::channel();
        self.staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        ctx.device
            .poll(wgpu::PollType::Wait { submission_index: Some(copy), timeout: None })
            .map_err(|e| TidalError::Device(format!("poll: {e}")))?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(TidalError::Device(format!("hybrid position map failed: {e}"))),
            Err(_) => return Err(TidalError::Device("hybrid position map never completed".into())),
        }
        let wait_ms = t0.elapsed().as_secs_f64() * 1e3;
        let c0 = Instant::now();
        let keys = {
            let view = self
                .staging
                .slice(..)
                .get_mapped_range()
                .map_err(|e| TidalError::Device(format!("mapped range: {e}")))?;
            let pos: &[[f32; 4]] = bytemuck::cast_slice(&view);
            crate::cpu::cells::cells(&sim.params, &pos[..self.n])
        };
        self.staging.unmap();
        let c1 = Instant::now();
        ctx.queue.write_buffer(&sim.buffers.keys, 0, bytemuck::cast_slice(&keys));
        Ok(HybridTiming {
            wait_ms,
            cpu_cells_ms: (c1 - c0).as_secs_f64() * 1e3,
            cpu_start_s: c0.saturating_duration_since(render_submit).as_secs_f64(),
            cpu_end_s: c1.saturating_duration_since(render_submit).as_secs_f64(),
        })
    }
}

/// Reads the keys buffer (tests).
pub fn read_keys(ctx: &GpuContext, sim: &Simulation) -> Result<Vec<u32>> {
    readback::read_buffer(ctx, &sim.buffers.keys, sim.num_particles() as usize)
}
