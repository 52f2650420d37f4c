//! The simulation's GPU buffers, sized once from the particle and cell counts. Each field is
//! named as the WGSL variable that binds it, so kernels find their buffers by name
//! (`Resources`): the bindings are declared once, in the shaders.

use crate::gpu::kernel::Resources;
use crate::gpu::types::{ScanLevel, SimParams, StepCfg, StepState, WALL_TABLE_LEN};
use crate::gpu::{storage_buffer, uniform_buffer, GpuContext};

/// One level of the multi-level prefix sum: `n` elements scanned in blocks of the scan
/// workgroup size; block totals go to `sums`, whose scan lands in `scanned`.
pub struct ScanBuffers {
    pub n: u32,
    pub level: wgpu::Buffer,
    pub sums: wgpu::Buffer,
    pub scanned: wgpu::Buffer,
}

macro_rules! named_buffers {
    ($(#[$m:meta])* pub struct $name:ident { $($(#[$fm:meta])* $f:ident,)* } extra { $($(#[$xm:meta])* pub $x:ident : $xt:ty,)* }) => {
        $(#[$m])*
        pub struct $name {
            $($(#[$fm])* pub $f: wgpu::Buffer,)*
            $($(#[$xm])* pub $x: $xt,)*
        }
        impl $name {
            /// The buffer a WGSL variable of this name binds.
            pub fn by_name(&self, name: &str) -> Option<&wgpu::Buffer> {
                match name {
                    $(stringify!($f) => Some(&self.$f),)*
                    _ => None,
                }
            }
        }
        impl Resources for $name {
            fn resource(&self, name: &str) -> Option<wgpu::BindingResource<'_>> {
                self.by_name(name).map(|b| b.as_entire_binding())
            }
        }
    };
}

named_buffers! {
    pub struct Buffers {
        params,
        wall_table,
        /// Current state (after integrate), vec4 per particle.
        pos,
        vel,
        ids,
        keys,
        /// Per cell.
        count,
        offset,
        cursor,
        ranges,
        /// Sorted slot -> particle index (current order), and the scatter's unordered version.
        perm,
        perm_tmp,
        /// Sorted copies.
        pos_s,
        vel_s,
        ids_s,
        keys_s,
        /// Per sorted slot: (rho, p), (n, class), (a, 0).
        dens,
        normal,
        accel,
        /// Non-finite flags (docs/physics.md).
        flags,
        /// The substep controller (sim/timestep): its plan (uniform), state (`StepState`, read
        /// by every stage's `time_step()`), max-reduction words, and the indirect dispatch
        /// arguments of the substep's stages (live, and their running values).
        step_cfg,
        step_state,
        step_reduce,
        step_args,
        step_args_on,
        /// DFSPH (16 bytes each under WCSPH): the boundary particles (sorted by cell; position
        /// and face bits, velocity) and their per-cell ranges, uploaded once.
        bnd_pos,
        bnd_vel,
        bnd_ranges,
        /// DFSPH warm starts per particle, current order: the summed kappa of the
        /// constant-density and the divergence solve (m^2/s^2); checkpointed.
        kappa,
        kappa_v,
        /// DFSPH per sorted slot: (rho, alpha), the warm starts gathered into this step's
        /// order, Akinci's normals, the solves' start and current velocities, kappa being solved
        /// for, and the divergence solve's source (dt D(v0), enough neighbours).
        dfsph_fa,
        dfsph_kw,
        dfsph_kvw,
        dfsph_stn,
        dfsph_v0,
        dfsph_v,
        dfsph_k,
        dfsph_src,
        /// DFSPH per boundary particle: Adami's extrapolated kappa of the solve running.
        dfsph_kb,
        /// DFSPH's reductions: a partial error sum per workgroup, the running solve's state
        /// (iterations, running, error), its indirect arguments (slots 0 and 3: the substep's over
        /// the particles and the boundary particles, slots 1 and 2: the iterations'; indirect)
        /// and their running values (particles, boundary particles), and the frame's statistics
        /// (`DfsphStats`).
        dfsph_partials,
        dfsph_solve,
        dfsph_args,
        dfsph_args_on,
        dfsph_stats,
        /// Diffuse particles (sim/diffuse; 16 bytes each when `[diffuse]` is off): settings,
        /// counters (live, frame, wanted, made), (x, lifetime) and (v, class) with the
        /// compaction's second copies, spawn counts and offsets per fluid slot, keep flags and
        /// offsets per diffuse slot.
        dparams,
        dstate,
        dpos,
        dvel,
        dpos_b,
        dvel_b,
        dspawn,
        doff,
        dkeep,
        dkoff,
        /// The obstacles for integrate's projection (`sim::obstacle::Solids`): one `SolidGpu`
        /// each (a `KIND_NONE` entry when there are none) and the mesh grids' values.
        solids,
        solid_sdf,
    }
    extra {
        pub scan_levels: Vec<ScanBuffers>,
    }
}

impl Buffers {
    pub fn new(
        ctx: &GpuContext,
        params: &SimParams,
        table: &[[f32; 4]; WALL_TABLE_LEN],
        step: &StepCfg,
        scan_wg: u32,
        diffuse: Option<&crate::sim::diffuse::DiffuseParams>,
        solids: &crate::sim::obstacle::Solids,
    ) -> Buffers {
        let n = params.num_particles as u64;
        let (dcap, dn) = diffuse.map_or((0, 0), |d| (u64::from(d.capacity), n));
        let cells = params.grid_dims[3] as u64;
        // DFSPH's per-particle and boundary buffers; WCSPH gets the 16-byte minimum.
        let dfsph = params.solver == crate::gpu::types::SOLVER_DFSPH;
        let nd = if dfsph { n } else { 0 };
        let nb = if dfsph { params.num_boundary as u64 } else { 0 };
        let table_buf = storage_buffer(ctx, "tidal.wall_table", (WALL_TABLE_LEN * 16) as u64);
        ctx.queue.write_buffer(&table_buf, 0, bytemuck::cast_slice(table));
        let scan_levels = scan_buffers(ctx, cells as u32, scan_wg);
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
            step_cfg: uniform_buffer(ctx, "tidal.step_cfg", bytemuck::bytes_of(step)),
            step_state: {
                let b = storage_buffer(ctx, "tidal.step_state", std::mem::size_of::<StepState>() as u64);
                ctx.queue.write_buffer(&b, 0, bytemuck::bytes_of(&crate::sim::timestep::initial_state(params)));
                b
            },
            step_reduce: storage_buffer(ctx, "tidal.step_reduce", 16),
            step_args: indirect_buffer(ctx, "tidal.step_args", crate::sim::timestep::args_words(scan_levels.len()) as u64 * 4),
            step_args_on: storage_buffer(ctx, "tidal.step_args_on", crate::sim::timestep::args_words(scan_levels.len()) as u64 * 4),
            bnd_pos: storage_buffer(ctx, "tidal.bnd_pos", nb * 16),
            bnd_vel: storage_buffer(ctx, "tidal.bnd_vel", nb * 16),
            bnd_ranges: storage_buffer(ctx, "tidal.bnd_ranges", if dfsph { cells * 8 } else { 0 }),
            kappa: storage_buffer(ctx, "tidal.kappa", nd * 4),
            kappa_v: storage_buffer(ctx, "tidal.kappa_v", nd * 4),
            dfsph_fa: storage_buffer(ctx, "tidal.dfsph_fa", nd * 8),
            dfsph_kw: storage_buffer(ctx, "tidal.dfsph_kw", nd * 4),
            dfsph_kvw: storage_buffer(ctx, "tidal.dfsph_kvw", nd * 4),
            dfsph_stn: storage_buffer(ctx, "tidal.dfsph_stn", nd * 16),
            dfsph_v0: storage_buffer(ctx, "tidal.dfsph_v0", nd * 16),
            dfsph_v: storage_buffer(ctx, "tidal.dfsph_v", nd * 16),
            dfsph_k: storage_buffer(ctx, "tidal.dfsph_k", nd * 4),
            dfsph_src: storage_buffer(ctx, "tidal.dfsph_src", nd * 8),
            dfsph_partials: storage_buffer(ctx, "tidal.dfsph_partials", nd.div_ceil(crate::cpu::dfsph::REDUCE_WG as u64) * 4),
            dfsph_solve: storage_buffer(ctx, "tidal.dfsph_solve", 16),
            dfsph_kb: storage_buffer(ctx, "tidal.dfsph_kb", nb * 4),
            dfsph_args: indirect_buffer(ctx, "tidal.dfsph_args", 48),
            dfsph_args_on: storage_buffer(ctx, "tidal.dfsph_args_on", 32),
            dfsph_stats: storage_buffer(ctx, "tidal.dfsph_stats", std::mem::size_of::<crate::gpu::types::DfsphStats>() as u64),
            dparams: uniform_buffer(ctx, "tidal.dparams", &diffuse.map(|d| bytemuck::bytes_of(d).to_vec()).unwrap_or_default()),
            dstate: storage_buffer(ctx, "tidal.dstate", 16),
            dpos: storage_buffer(ctx, "tidal.dpos", dcap * 16),
            dvel: storage_buffer(ctx, "tidal.dvel", dcap * 16),
            dpos_b: storage_buffer(ctx, "tidal.dpos_b", dcap * 16),
            dvel_b: storage_buffer(ctx, "tidal.dvel_b", dcap * 16),
            dspawn: storage_buffer(ctx, "tidal.dspawn", dn * 4),
            doff: storage_buffer(ctx, "tidal.doff", dn * 4),
            dkeep: storage_buffer(ctx, "tidal.dkeep", dcap * 4),
            dkoff: storage_buffer(ctx, "tidal.dkoff", dcap * 4),
            solids: {
                let list = solids.gpu_list();
                let b = storage_buffer(ctx, "tidal.solids", std::mem::size_of_val(list.as_slice()) as u64);
                ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(&list));
                b
            },
            solid_sdf: {
                let v = solids.gpu_sdf();
                let b = storage_buffer(ctx, "tidal.solid_sdf", v.len() as u64 * 4);
                ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(&v));
                b
            },
            scan_levels,
        }
    }
}

/// The buffers a checkpoint saves and a resume restores: everything the next step (and the
/// renderer) reads before writing it. Adding state that lives across steps is one line here.
/// (Sorted copies, cell tables, permutations and accelerations are rebuilt by every step.)
/// `step_state` carries the controller's last dt into the next frame; `accel` holds the forces
/// whose largest magnitude bounds the next substep; `kappa` and `kappa_v` are DFSPH's warm starts;
/// `dstate`, `dpos` and `dvel` the diffuse particles (16 bytes each when off).
pub const CHECKPOINT: &[&str] = &["pos", "vel", "ids", "dens", "normal", "flags", "step_state", "accel", "kappa", "kappa_v", "dstate", "dpos", "dvel"];

/// The levels of a prefix sum over `cells` counters in blocks of `scan_wg`.
pub fn scan_buffers(ctx: &GpuContext, cells: u32, scan_wg: u32) -> Vec<ScanBuffers> {
    let mut scan_levels = Vec::new();
    let mut len = cells;
    loop {
        let blocks = len.div_ceil(scan_wg).max(1);
        let level = ScanLevel { n: len, _pad0: 0, _pad1: 0, _pad2: 0 };
        scan_levels.push(ScanBuffers {
            n: len,
            level: uniform_buffer(ctx, "tidal.scan.level", bytemuck::bytes_of(&level)),
            sums: storage_buffer(ctx, "tidal.scan.sums", blocks as u64 * 4),
            scanned: storage_buffer(ctx, "tidal.scan.scanned", blocks as u64 * 4),
        });
        if blocks == 1 {
            break;
        }
        len = blocks;
    }
    scan_levels
}

/// A storage buffer that also holds indirect dispatch arguments.
fn indirect_buffer(ctx: &GpuContext, label: &str, size: u64) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}
