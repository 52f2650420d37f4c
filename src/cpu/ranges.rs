//! Stage 3, ranges: the sorted slots `[start, end)` of every cell (docs/physics.md "Stages", 3).

use crate::gpu::types::SimParams;

/// `range[c] = (offset[c], offset[c] + count[c])` for the `grid_dims[3]` cells.
pub fn ranges(p: &SimParams, count: &[u32], offset: &[u32]) -> Vec<[u32; 2]> {
    let ncell = p.grid_dims[3] as usize;
    count.iter().zip(offset).take(ncell).map(|(&c, &o)| [o, o + c]).collect()
}
