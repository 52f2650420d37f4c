//! The simulation's GPU buffers, sized once from the particle and cell counts.

use crate::gpu::types::{SimParams, WALL_TABLE_LEN};
use crate::gpu::{storage_buffer, uniform_buffer, GpuContext};

/// One level of the multi-level prefix sum: `n` elements scanned in blocks of the scan
/// workgroup size; block totals go to `sums`, whose scan lands in `scanned`.
pub struct ScanLevel {
    pub n: u32,
    pub uniform: wgpu::Buffer,
    pub sums: wgpu::Buffer,
    pub scanned: wgpu::Buffer,
}

pub struct Buffers {
    pub params: wgpu::Buffer,
    pub wall_table: wgpu::Buffer,
    /// Current state (after integrate), vec4 per particle.
    pub pos: wgpu::Buffer,
    pub vel: wgpu::Buffer,
    pub ids: wgpu::Buffer,
    pub keys: wgpu::Buffer,
    /// Per cell.
    pub count: wgpu::Buffer,
    pub offset: wgpu::Buffer,
    pub cursor: wgpu::Buffer,
    pub ranges: wgpu::Buffer,
    /// Sorted slot -> particle index (current order), and the scatter's unordered version.
    pub perm: wgpu::Buffer,
    pub perm_tmp: wgpu::Buffer,
    /// Sorted copies.
    pub pos_s: wgpu::Buffer,
    pub vel_s: wgpu::Buffer,
    pub ids_s: wgpu::Buffer,
    pub keys_s: wgpu::Buffer,
    /// Per sorted slot: (rho, p), (n, class), (a, 0).
    pub dens: wgpu::Buffer,
    pub normal: wgpu::Buffer,
    pub accel: wgpu::Buffer,
    /// Non-finite flags (docs/physics.md).
    pub flags: wgpu::Buffer,
    pub scan_levels: Vec<ScanLevel>,
}

impl Buffers {
    pub fn new(ctx: &GpuContext, params: &SimParams, table: &[[f32; 4]; WALL_TABLE_LEN], scan_wg: u32) -> Buffers {
        let n = params.num_particles as u64;
        let cells = params.grid_dims[3] as u64;
        let table_buf = storage_buffer(ctx, "tidal.wall_table", (WALL_TABLE_LEN * 16) as u64);
        ctx.queue.write_buffer(&table_buf, 0, bytemuck::cast_slice(table));
        let mut scan_levels = Vec::new();
        let mut len = cells as u32;
        loop {
            let blocks = len.div_ceil(scan_wg).max(1);
            scan_levels.push(ScanLevel {
                n: len,
                uniform: uniform_buffer(ctx, "tidal.scan.level", bytemuck::cast_slice(&[len, 0, 0, 0])),
                sums: storage_buffer(ctx, "tidal.scan.sums", blocks as u64 * 4),
                scanned: storage_buffer(ctx, "tidal.scan.scanned", blocks as u64 * 4),
            });
            if blocks == 1 {
                break;
            }
            len = blocks;
        }
        Buffers {
            params: uniform_buffer(ctx, "tidal.params", bytemuck::bytes_of(params)),
            wall_table: table_buf,
            pos: storage_buffer(ctx, "tidal.pos", n * 16),
            vel: storage_buffer(ctx, "tidal.vel", n * 16),
            ids: storage_buffer(ctx, "tidal.ids", n * 4),
            keys: storage_buffer(ctx, "tidal.keys", n * 4),
            count: storage_buffer(ctx, "tidal.count", cells * 4),
            offset: storage_buffer(ctx, "tidal.offset", cells * 4),
            cursor: storage_buffer(ctx, "tidal.cursor", cells * 4),
            ranges: storage_buffer(ctx, "tidal.ranges", cells * 8),
            perm: storage_buffer(ctx, "tidal.perm", n * 4),
            perm_tmp: storage_buffer(ctx, "tidal.perm_tmp", n * 4),
            pos_s: storage_buffer(ctx, "tidal.pos_s", n * 16),
            vel_s: storage_buffer(ctx, "tidal.vel_s", n * 16),
            ids_s: storage_buffer(ctx, "tidal.ids_s", n * 4),
            keys_s: storage_buffer(ctx, "tidal.keys_s", n * 4),
            dens: storage_buffer(ctx, "tidal.dens", n * 8),
            normal: storage_buffer(ctx, "tidal.normal", n * 16),
            accel: storage_buffer(ctx, "tidal.accel", n * 16),
            flags: storage_buffer(ctx, "tidal.flags", 16),
            scan_levels,
        }
    }
}
