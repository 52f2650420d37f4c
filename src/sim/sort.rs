//! Stage 2, sort: deterministic counting sort by cell (histogram, prefix sum, scatter, each
//! particle's rank in its cell by index) and the gather of particle data into sorted order.
//! CPU twin: `crate::cpu::sort`.

use super::{buffers::Buffers, Stage};
use crate::error::Result;
use crate::gpu::{shader, GpuContext, Kernel};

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
        let src = shader::find(Stage::Sort.name())?;
        let m = src.module(ctx)?;
        let wg = src.workgroup_size;
        let histogram = Kernel::new(ctx, &m, "tidal.sort.histogram", "histogram", wg, &[(0, &b.params), (1, &b.keys), (2, &b.count)])?;
        let scatter = Kernel::new(
            ctx,
            &m,
            "tidal.sort.scatter",
            "scatter",
            wg,
            &[(0, &b.params), (1, &b.keys), (3, &b.offset), (4, &b.cursor), (13, &b.perm_tmp)],
        )?;
        let rank = Kernel::new(
            ctx,
            &m,
            "tidal.sort.rank",
            "rank",
            wg,
            &[(0, &b.params), (1, &b.keys), (2, &b.count), (3, &b.offset), (5, &b.perm), (13, &b.perm_tmp)],
        )?;
        let reorder = Kernel::new(
            ctx,
            &m,
            "tidal.sort.reorder",
            "reorder",
            wg,
            &[
                (0, &b.params),
                (1, &b.keys),
                (5, &b.perm),
                (6, &b.pos),
                (7, &b.vel),
                (8, &b.ids),
                (9, &b.pos_s),
                (10, &b.vel_s),
                (11, &b.ids_s),
                (12, &b.keys_s),
            ],
        )?;
        let scan_src = shader::find("scan")?;
        let scan_m = scan_src.module(ctx)?;
        let add_src = shader::find("scan_add")?;
        let add_m = add_src.module(ctx)?;
        let mut scan_blocks = Vec::new();
        let mut scan_add = Vec::new();
        let levels = &b.scan_levels;
        for (i, lvl) in levels.iter().enumerate() {
            // Level 0 scans the cell counts into the offsets; level i > 0 scans the block totals
            // of level i - 1 into that level's `scanned`.
            let (input, output) = if i == 0 { (&b.count, &b.offset) } else { (&levels[i - 1].sums, &levels[i - 1].scanned) };
            scan_blocks.push(Kernel::new(
                ctx,
                &scan_m,
                "tidal.sort.scan",
                "scan_blocks",
                scan_src.workgroup_size,
                &[(0, &lvl.uniform), (1, input), (2, output), (3, &lvl.sums)],
            )?);
            if i > 0 {
                // Adds level i's scanned block offsets (level i-1's `scanned`) into level i-1's output.
                let target = if i == 1 { &b.offset } else { &levels[i - 2].scanned };
                scan_add.push(Kernel::new(
                    ctx,
                    &add_m,
                    "tidal.sort.scan_add",
                    "add_offsets",
                    add_src.workgroup_size,
                    &[(0, &levels[i - 1].uniform), (1, &levels[i - 1].scanned), (2, target)],
                )?);
            }
        }
        let scan_n = levels.iter().map(|l| l.n).collect();
        Ok(Sort { histogram, scan_blocks, scan_add, scatter, rank, reorder, scan_n })
    }

    /// Clears the per-cell counters; must be recorded before the sort pass.
    pub fn encode_clears(&self, enc: &mut wgpu::CommandEncoder, b: &Buffers) {
        enc.clear_buffer(&b.count, 0, None);
        enc.clear_buffer(&b.cursor, 0, None);
    }

    pub fn encode(&self, pass: &mut wgpu::ComputePass<'_>, n: u32, max_dim: u32) {
        self.histogram.dispatch(pass, n, max_dim);
        for (k, n) in self.scan_blocks.iter().zip(&self.scan_n) {
            k.dispatch(pass, *n, max_dim);
        }
        // Add back from the top level down.
        for (i, k) in self.scan_add.iter().enumerate().rev() {
            k.dispatch(pass, self.scan_n[i], max_dim);
        }
        self.scatter.dispatch(pass, n, max_dim);
        self.rank.dispatch(pass, n, max_dim);
        self.reorder.dispatch(pass, n, max_dim);
    }
}
