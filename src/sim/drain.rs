//! The drain stage (issue 10, `shaders/sim/drain.wgsl`, CPU twin `crate::cpu::drain`): at a
//! frame's end, the particles inside a `[[drain]]` box are removed by a stable compaction (keep
//! flags, the exclusive prefix sum of sim/scan, a scatter to each survivor's rank; no atomics,
//! so the result is deterministic), the survivors keep their order and ids, and the new count is
//! read back (`Simulation::flow_step`), a short wait only in scenes with a drain.

use bytemuck::{Pod, Zeroable};

use super::buffers::Buffers;
use super::diffuse::Scan;
use crate::error::Result;
use crate::gpu::timer::Recorder;
use crate::gpu::types::GpuStruct;
use crate::gpu::{storage_buffer, uniform_buffer, Chain, GpuContext, Kernel, Module, Named};
use crate::scene::Drain;

/// Twin of `DrainCfg` in shaders/sim/drain.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct DrainCfg {
    pub num_drains: u32,
    pub capacity: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// Twin of `DrainBox` in shaders/sim/drain.wgsl: min and max corners, m (w unused).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct DrainBox {
    pub lo: [f32; 4],
    pub hi: [f32; 4],
}

impl GpuStruct for DrainCfg {
    const WGSL_NAME: &'static str = "DrainCfg";
    const WGSL_FILE: &'static str = "sim/drain";
    fn fields() -> Vec<(&'static str, usize, usize)> {
        vec![("num_drains", 0, 4), ("capacity", 4, 4), ("_pad0", 8, 4), ("_pad1", 12, 4)]
    }
}

impl GpuStruct for DrainBox {
    const WGSL_NAME: &'static str = "DrainBox";
    const WGSL_FILE: &'static str = "sim/drain";
    fn fields() -> Vec<(&'static str, usize, usize)> {
        vec![("lo", 0, 16), ("hi", 16, 16)]
    }
}

/// The drain stage's kernels, scan and count buffer.
pub struct DrainStage {
    mark: Kernel,
    scan: Scan,
    scatter: Kernel,
    finish: Kernel,
    capacity: u32,
    /// The live count after the last drain (one u32 in 16 bytes).
    pub count: wgpu::Buffer,
    _cfg: wgpu::Buffer,
    _boxes: wgpu::Buffer,
}

impl DrainStage {
    pub fn new(ctx: &GpuContext, b: &Buffers, drains: &[Drain], capacity: u32) -> Result<DrainStage> {
        let m = Module::load(ctx, "sim/drain")?;
        let cfg = DrainCfg { num_drains: drains.len() as u32, capacity, _pad0: 0, _pad1: 0 };
        let cfg_buf = uniform_buffer(ctx, "tidal.drain_cfg", bytemuck::bytes_of(&cfg));
        let boxes: Vec<DrainBox> = drains
            .iter()
            .map(|d| DrainBox { lo: [d.min[0], d.min[1], d.min[2], 0.0], hi: [d.max[0], d.max[1], d.max[2], 0.0] })
            .collect();
        let boxes_buf = storage_buffer(ctx, "tidal.drain_boxes", (boxes.len().max(1) * 32) as u64);
        if !boxes.is_empty() {
            ctx.queue.write_buffer(&boxes_buf, 0, bytemuck::cast_slice(&boxes));
        }
        let count = storage_buffer(ctx, "tidal.drain_count", 16);
        let own = Named(vec![
            ("drain_cfg", cfg_buf.as_entire_binding()),
            ("drain_boxes", boxes_buf.as_entire_binding()),
            ("drain_count", count.as_entire_binding()),
        ]);
        let res = Chain(&[&own, b]);
        Ok(DrainStage {
            mark: Kernel::new(ctx, &m, "mark", &res)?,
            scan: Scan::new(ctx, &b.keys, &b.perm, capacity)?,
            scatter: Kernel::new(ctx, &m, "scatter", &res)?,
            finish: Kernel::new(ctx, &m, "finish", &res)?,
            capacity,
            count,
            _cfg: cfg_buf,
            _boxes: boxes_buf,
        })
    }

    /// Records the timed pass `drain` over `n` live particles and the copy back of the
    /// compacted state (positions, velocities, ids, DFSPH warm starts).
    pub fn encode(&self, rec: &mut Recorder, b: &Buffers, n: u32) -> Result<()> {
        rec.pass(super::Stage::Drain.name(), |pass| {
            self.mark.dispatch(pass, self.capacity);
            self.scan.encode(pass);
            self.scatter.dispatch(pass, n);
            self.finish.dispatch(pass, 1);
        })?;
        let n = u64::from(n);
        let enc = rec.encoder();
        enc.copy_buffer_to_buffer(&b.pos_s, 0, &b.pos, 0, n * 16);
        enc.copy_buffer_to_buffer(&b.vel_s, 0, &b.vel, 0, n * 16);
        enc.copy_buffer_to_buffer(&b.ids_s, 0, &b.ids, 0, n * 4);
        enc.copy_buffer_to_buffer(&b.dfsph_kw, 0, &b.kappa, 0, n * 4);
        enc.copy_buffer_to_buffer(&b.dfsph_kvw, 0, &b.kappa_v, 0, n * 4);
        Ok(())
    }
}
