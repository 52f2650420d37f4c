//! Stage 1, cells: each particle's grid cell and key (paper eq. 3, docs/physics.md "Grid").

use rayon::prelude::*;

use crate::gpu::types::SimParams;

/// Cell of position `x` (m): `clamp(floor((x - domain_min) / h), 0, dims - 1)` per axis (the clamp
/// is done in f32 before the integer conversion, so NaN lands in cell 0).
#[inline]
pub fn cell_coord(p: &SimParams, x: [f32; 3]) -> [i32; 3] {
    let mut c = [0i32; 3];
    for a in 0..3 {
        let f = ((x[a] - p.domain_min[a]) / p.cell_size).floor();
        let top = p.grid_dims[a].max(1) - 1;
        c[a] = f.max(0.0).min(top as f32) as i32;
    }
    c
}

/// Key of an in-grid cell: `cx + nx * (cy + ny * cz)`.
#[inline]
pub fn cell_key(p: &SimParams, c: [i32; 3]) -> u32 {
    c[0] as u32 + p.grid_dims[0] * (c[1] as u32 + p.grid_dims[1] * c[2] as u32)
}

/// `key[i]` of every particle, in the order given (positions in m, w ignored).
pub fn cells(p: &SimParams, pos: &[[f32; 4]]) -> Vec<u32> {
    pos.par_iter().map(|x| cell_key(p, cell_coord(p, [x[0], x[1], x[2]]))).collect()
}
