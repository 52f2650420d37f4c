//! Stage 2, sort: deterministic counting sort by cell (histogram, prefix sum, scatter, each
//! particle's rank in its cell by index) and the gather of particle data into sorted order.
//! CPU twin: `crate::cpu::sort`.

use super::buffers::{Buffers, ScanBuffers};
use crate::error::Result;
use crate::gpu::kernel::Resources;
use crate::gpu::{GpuContext, Kernel, Module, Named};

pub struct Sort {
    histogram: Kernel,
    scan_blocks: Vec<Kernel>,
    scan_add: Vec<Kernel>,
    scatter: Kernel,
    rank: Kernel,
    reorder: Kernel,
    scan_n: Vec<u32>,
}

impl Sort {
    pub fn new(ctx: &GpuContext, b: &Buffers) -> Result<Sort> {
        Sort::with(ctx, b, &b.count, &b.offset, &b.scan_levels)
    }

    /// The sort with its per-particle kernels bound from `res` and its prefix sum over `count`
    /// into `offset` through `levels` (the moving boundary's own sort, `sim::motion`).
    pub fn with(ctx: &GpuContext, res: &dyn Resources, count: &wgpu::Buffer, offset: &wgpu::Buffer, levels: &[ScanBuffers]) -> Result<Sort> {
        let m = Module::load(ctx, "sim/sort")?;
        let scan = Module::load(ctx, "sim/scan")?;
        let mut scan_blocks = Vec::new();
        let mut scan_add = Vec::new();
        for (i, lvl) in levels.iter().enumerate() {
            // Level 0 scans the cell counts into the offsets; level i > 0 scans the block totals
            // of level i - 1 into that level's `scanned`.
            let (input, output) = if i == 0 { (count, offset) } else { (&levels[i - 1].sums, &levels[i - 1].scanned) };
            let res = Named(vec![
                ("level", lvl.level.as_entire_binding()),
                ("input", input.as_entire_binding()),
                ("output", output.as_entire_binding()),
                ("sums", lvl.sums.as_entire_binding()),
            ]);
            scan_blocks.push(Kernel::new(ctx, &scan, "scan_blocks", &res)?);
            if i > 0 {
                // Adds level i's scanned block offsets (level i-1's `scanned`) into level i-1's output.
                let target = if i == 1 { offset } else { &levels[i - 2].scanned };
                let res = Named(vec![
                    ("level", levels[i - 1].level.as_entire_binding()),
                    ("block_offsets", levels[i - 1].scanned.as_entire_binding()),
                    ("output", target.as_entire_binding()),
                ]);
                scan_add.push(Kernel::new(ctx, &scan, "add_offsets", &res)?);
            }
        }
        Ok(Sort {
            histogram: Kernel::new(ctx, &m, "histogram", res)?,
            scatter: Kernel::new(ctx, &m, "scatter", res)?,
            rank: Kernel::new(ctx, &m, "rank", res)?,
            reorder: Kernel::new(ctx, &m, "reorder", res)?,
            scan_blocks,
            scan_add,
            scan_n: levels.iter().map(|l| l.n).collect(),
        })
    }

    /// Clears the per-cell counters; must be recorded before the sort pass.
    pub fn encode_clears(&self, enc: &mut wgpu::CommandEncoder, b: &Buffers) {
        enc.clear_buffer(&b.count, 0, None);
        enc.clear_buffer(&b.cursor, 0, None);
    }

    /// The dispatch sizes of `encode`: the per-particle kernels' for `n`, and each scan level's
    /// (its block scan and its add-back dispatch the same count with the same workgroup).
    pub fn args(&self, n: u32) -> ([u32; 3], Vec<[u32; 3]>) {
        (self.histogram.args(n), self.scan_blocks.iter().zip(&self.scan_n).map(|(k, n)| k.args(*n)).collect())
    }

    /// `encode` with every dispatch's size read from `args`: the per-particle kernels' at
    /// byte offset `particles`, scan level i's at `levels[i]` (the timestep stage writes them).
    pub fn encode_indirect(&self, pass: &mut wgpu::ComputePass<'_>, args: &wgpu::Buffer, particles: u64, levels: &[u64]) {
        self.histogram.dispatch_indirect(pass, args, particles);
        for (k, off) in self.scan_blocks.iter().zip(levels) {
            k.dispatch_indirect(pass, args, *off);
        }
        for (i, k) in self.scan_add.iter().enumerate().rev() {
            k.dispatch_indirect(pass, args, levels[i]);
        }
        self.scatter.dispatch_indirect(pass, args, particles);
        self.rank.dispatch_indirect(pass, args, particles);
        self.reorder.dispatch_indirect(pass, args, particles);
    }

    pub fn encode(&self, pass: &mut wgpu::ComputePass<'_>, n: u32) {
        self.histogram.dispatch(pass, n);
        for (k, n) in self.scan_blocks.iter().zip(&self.scan_n) {
            k.dispatch(pass, *n);
        }
        // Add back from the top level down.
        for (i, k) in self.scan_add.iter().enumerate().rev() {
            k.dispatch(pass, self.scan_n[i]);
        }
        self.scatter.dispatch(pass, n);
        self.rank.dispatch(pass, n);
        self.reorder.dispatch(pass, n);
    }
}
