//! What a run will hold in memory, estimated from the scene before anything large is
//! allocated, and checked against what the device and the host can give: the buffer limits,
//! and on CPU adapters (whose "device" memory is host memory) and for the host, the memory
//! available (`MemAvailable`) and the address-space limit (`ulimit -v`). Every product is
//! checked arithmetic; an overflow is reported as a size too large to hold.

use crate::error::Result;
use crate::scene::{Backend, Hashing, Scene};

/// Bytes per particle of the GPU simulation buffers: pos, vel, pos_s, vel_s, normal, accel
/// (vec4 each), dens (vec2), ids, keys, perm, perm_tmp, ids_s, keys_s (u32 each).
pub const GPU_PER_PARTICLE: u64 = 6 * 16 + 8 + 6 * 4;
/// Bytes per grid cell: count, offset, cursor (u32), ranges (vec2<u32>), plus the scan's block
/// sums (under 1 byte per cell, rounded up to 1).
pub const GPU_PER_CELL: u64 = 3 * 4 + 8 + 1;
/// DFSPH's extra bytes per particle (kappa, kappa_v, the solves' velocities and work arrays),
/// per boundary particle (position, velocity) and per grid cell (the boundary's ranges).
pub const DFSPH_PER_PARTICLE: u64 = 84;
pub const DFSPH_PER_BOUNDARY: u64 = 32;
pub const DFSPH_PER_CELL: u64 = 8;
/// Bytes per pixel of the render targets, the largest renderer (the fluid passes: two atomic
/// splat buffers, two depth, two thickness, normals, background and colour images).
pub const GPU_PER_PIXEL: u64 = 2 * 4 + 2 * 4 + 4 + 2 * 4 + 8 + 8 + 4;
/// Bytes per pixel of the obstacles' images (colour Rgba16Float, linear depth R32Float, z-buffer
/// Depth32Float), allocated only with obstacles.
pub const OBSTACLE_PER_PIXEL: u64 = 8 + 4 + 4;
/// Bytes per particle of one particle-state readback (pos, vel, normal, dens, ids).
pub const STATE_PER_PARTICLE: u64 = 3 * 16 + 8 + 4;
/// Bytes per particle of the CPU twin: its state, the sorted copies and per-step arrays.
pub const CPU_PER_PARTICLE: u64 = 2 * STATE_PER_PARTICLE + 16 + 3 * 4;
/// A chunk's command buffers: `timestep::MAX_CHUNK` substeps of at most about 100 KB each, two
/// chunks in flight.
pub const COMMAND_BYTES: u64 = 2 * super::timestep::MAX_CHUNK as u64 * 100_000;

/// The estimate, part by part, bytes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MemoryEstimate {
    /// (what, the keys that drive it, bytes) on the device.
    pub gpu: Vec<(&'static str, String, u64)>,
    /// The same on the host.
    pub host: Vec<(&'static str, String, u64)>,
    /// The device is the CPU (lavapipe): its memory is the host's.
    pub shared: bool,
}

fn mul(a: u64, b: u64) -> Option<u64> {
    a.checked_mul(b)
}

/// `n` bytes as e.g. `1.5 GiB`.
pub fn fmt_bytes(n: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{n} B")
    } else {
        format!("{v:.1} {}", units[u])
    }
}

impl MemoryEstimate {
    /// The estimate for a validated scene; `cpu_adapter`: the device is a CPU adapter (the
    /// `auto` backend then steps on the CPU twin). Err names the keys of a size that overflows.
    pub fn of(scene: &Scene, cpu_adapter: bool) -> Result<MemoryEstimate> {
        // With emitters the particle buffers hold `simulation.max_particles` (its default included).
        let (n, res) = capacity_of(scene);
        let too_big = |what: &str, field: &str| scene.error(field, format!("the {what} is too large to hold in memory (its size overflows 64 bits)"));
        let cells = scene.grid().cells.ok_or_else(|| too_big("grid", "domain.max"))?;
        let (w, h) = (u64::from(scene.render.width), u64::from(scene.render.height));
        let pixels = mul(w, h).ok_or_else(|| too_big("image", "render.width"))?;
        let threads = std::thread::available_parallelism().map_or(4, |t| t.get() as u64);
        let cpu_backend = match scene.simulation.backend {
            Backend::Cpu => true,
            Backend::Gpu => false,
            Backend::Auto => cpu_adapter && scene.simulation.hashing == Hashing::Gpu,
        };
        let particles_key = format!("{res} = {n}");
        let grid_key = format!("domain and {res} ({cells} cells)");
        let image_key = format!("render.width x render.height = {w} x {h}");
        let part = |what: &'static str, key: &str, v: Option<u64>| v.map(|b| (what, key.to_string(), b)).ok_or_else(|| too_big(what, res));
        let mut gpu = vec![
            part("particle buffers", &particles_key, mul(n, GPU_PER_PARTICLE))?,
            part("grid", &grid_key, mul(cells, GPU_PER_CELL))?,
            part("render targets", &image_key, mul(pixels, GPU_PER_PIXEL))?,
        ];
        if scene.simulation.solver == crate::scene::Solver::Dfsph {
            let s = scene.spacing();
            let d = &scene.domain;
            let walls = super::boundary::box_count(d.min, d.max, s, super::boundary::layers_for(scene.smoothing_radius(), s));
            // The obstacles' boundary particles, from each solid's shell volume (sampled at setup).
            let solids = super::obstacle::Solid::of_scene(scene)?;
            let shell: f64 = solids.iter().map(|so| so.shell_volume(scene.smoothing_radius())).sum();
            let obstacles = (shell / f64::from(s).powi(3)).ceil().min(1e18) as u64;
            let nb = walls.saturating_add(obstacles);
            let bytes = mul(n, DFSPH_PER_PARTICLE)
                .and_then(|a| mul(nb, DFSPH_PER_BOUNDARY).and_then(|b| a.checked_add(b)))
                .and_then(|a| mul(cells, DFSPH_PER_CELL).and_then(|c| a.checked_add(c)));
            let what = if solids.is_empty() { format!("{nb} boundary particles") } else { format!("{nb} boundary particles, about {obstacles} of them on obstacles") };
            gpu.push(part("DFSPH buffers", &format!("{particles_key}, {what}"), bytes)?);
            if !solids.is_empty() {
                // The obstacles' colour, depth and z-buffer images, and the meshes' distance grids
                // (their bounds plus the band h + 2 s, one f32 per lattice point).
                let band = f64::from(scene.smoothing_radius()) + 3.0 * f64::from(s);
                let grids: f64 = solids
                    .iter()
                    .filter(|so| matches!(so.kind, super::obstacle::SolidKind::Mesh(_)))
                    .map(|so| {
                        let (lo, hi) = so.aabb();
                        (0..3).map(|a| (f64::from(hi[a] - lo[a]) + 2.0 * band) / f64::from(s) + 1.0).product::<f64>() * 4.0
                    })
                    .sum();
                let bytes = mul(pixels, OBSTACLE_PER_PIXEL).and_then(|b| b.checked_add(grids.min(1e18) as u64));
                gpu.push(part("obstacle images and grids", &format!("{image_key}, {} obstacles", solids.len()), bytes)?);
            }
        }
        if scene.diffuse.enabled {
            // Spray, foam and bubbles (sim/diffuse): the capacity's buffers and the per-frame
            // spawn counts; the coverage image and its splat sums per pixel.
            let cap = u64::from(scene.diffuse.max_particles);
            let key = format!("diffuse.max_particles = {cap}, {particles_key}");
            let bytes = mul(cap, 4 * 16 + 2 * 4).and_then(|c| mul(n, 8).and_then(|p| c.checked_add(p))).and_then(|b| mul(pixels, 16).and_then(|i| b.checked_add(i)));
            gpu.push(part("diffuse buffers", &key, bytes)?);
        }
        // Staging: two frames in flight, each with its image and a particle state.
        let staging = mul(pixels, 4).and_then(|i| mul(n, STATE_PER_PARTICLE).and_then(|s| i.checked_add(s))).and_then(|b| mul(b, 2));
        // The writers' queues hold up to 3 frames per thread (two waiting, one in work).
        let queued = mul(pixels, 4).and_then(|i| mul(i, 3 * threads));
        let mut host = vec![
            part("readback staging", &format!("{particles_key}, {image_key}"), staging)?,
            part("frame writer queue", &image_key, queued)?,
            ("command buffers", format!("at most {} substeps per chunk", super::timestep::MAX_CHUNK), COMMAND_BYTES),
        ];
        if !scene.output.export.is_empty() {
            host.push(part("particle writer queue", &particles_key, mul(n, STATE_PER_PARTICLE).and_then(|b| mul(b, 3 * threads)))?);
        }
        if cpu_backend {
            host.push(part("CPU twin", &particles_key, mul(n, CPU_PER_PARTICLE).and_then(|p| mul(cells, 12).and_then(|c| p.checked_add(c))))?);
        }
        if scene.simulation.hashing != Hashing::Gpu {
            host.push(part("hybrid hashing", &particles_key, mul(n, 16 + 4))?);
        }
        Ok(MemoryEstimate { gpu, host, shared: cpu_adapter })
    }

    pub fn gpu_total(&self) -> u64 {
        self.gpu.iter().fold(0u64, |a, p| a.saturating_add(p.2))
    }

    pub fn host_total(&self) -> u64 {
        self.host.iter().fold(0u64, |a, p| a.saturating_add(p.2))
    }

    /// One line for the log: totals and the largest parts.
    pub fn line(&self) -> String {
        let parts = |v: &[(&str, String, u64)]| v.iter().map(|p| format!("{} {}", p.0, fmt_bytes(p.2))).collect::<Vec<_>>().join(", ");
        format!(
            "memory estimate: GPU {} ({}){}, host {} ({})",
            fmt_bytes(self.gpu_total()),
            parts(&self.gpu),
            if self.shared { " in host memory (CPU adapter)" } else { "" },
            fmt_bytes(self.host_total()),
            parts(&self.host)
        )
    }

    /// A scene error when the estimate does not fit: the largest GPU buffer against the
    /// device's buffer limits, and the host's share (with a CPU adapter's, the whole) against
    /// `host_available` bytes (None: unknown). Names the keys of the largest part.
    pub fn check(&self, scene: &Scene, max_buffer: u64, max_binding: u64, host_available: Option<u64>) -> Result<()> {
        let (n, res) = capacity_of(scene);
        let cells = scene.grid().cells.unwrap_or(u64::MAX);
        let pixels = u64::from(scene.render.width).saturating_mul(u64::from(scene.render.height));
        let largest = [
            (n, 16, res, "a particle buffer", "particles"),
            (cells, 8, scene.resolution_key(), "the grid's ranges buffer", "cells"),
            (pixels, 8, "render.width", "a render target", "pixels"),
            (if scene.diffuse.enabled { u64::from(scene.diffuse.max_particles) } else { 0 }, 16, "diffuse.max_particles", "a diffuse particle buffer", "diffuse particles"),
        ];
        let limit = max_buffer.min(max_binding);
        for (count, per, field, what, unit) in largest {
            let bytes = count.saturating_mul(per);
            if bytes > limit {
                return Err(scene.error(
                    field,
                    format!(
                        "{what} for {count} {unit} needs {} ({per} bytes each) but this device allows {} per buffer \
                         (max_buffer_size {}, max_storage_buffer_binding_size {}): the maximum is {} {unit}; \
                         use fewer particles, a smaller domain or a smaller image",
                        fmt_bytes(bytes),
                        fmt_bytes(limit),
                        fmt_bytes(max_buffer),
                        fmt_bytes(max_binding),
                        limit / per
                    ),
                ));
            }
        }
        let Some(avail) = host_available else { return Ok(()) };
        let need = if self.shared { self.host_total().saturating_add(self.gpu_total()) } else { self.host_total() };
        if need <= avail {
            return Ok(());
        }
        let mut parts: Vec<&(&str, String, u64)> = self.host.iter().chain(if self.shared { self.gpu.iter() } else { [].iter() }).collect();
        parts.sort_by_key(|p| std::cmp::Reverse(p.2));
        let field = match parts.first().map(|p| p.0) {
            Some("render targets" | "frame writer queue") => "render.width",
            Some("grid") => "domain.max",
            _ => scene.resolution_key(),
        };
        let list: Vec<String> = parts.iter().take(3).map(|p| format!("{} {} ({})", p.0, fmt_bytes(p.2), p.1)).collect();
        Err(scene.error(
            field,
            format!(
                "the run needs about {} of host memory{}, more than the {} available (free memory and the address-space limit, ulimit -v); \
                 largest: {}; use fewer particles, a smaller domain or a smaller image",
                fmt_bytes(need),
                if self.shared { " (the CPU adapter's device memory included)" } else { "" },
                fmt_bytes(avail),
                list.join(", ")
            ),
        ))
    }
}

/// The particle buffers' capacity and the key that sets it: the initial count and the
/// resolution key, or with emitters `simulation.max_particles`.
fn capacity_of(scene: &Scene) -> (u64, &'static str) {
    let n = scene.particle_count() as u64;
    if scene.emitter.is_empty() {
        (n, scene.resolution_key())
    } else {
        (scene.max_particles().max(n), "simulation.max_particles")
    }
}

/// Bytes the host can still give this process: MemAvailable and, if set, the address-space
/// limit less what is already mapped. None when neither is known.
pub fn host_available() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok();
    let kib = |text: &str, key: &str| {
        text.lines().find(|l| l.starts_with(key)).and_then(|l| l.split_whitespace().nth(1)).and_then(|v| v.parse::<u64>().ok()).map(|k| k.saturating_mul(1024))
    };
    let free = meminfo.as_deref().and_then(|m| kib(m, "MemAvailable:"));
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes the struct it is given.
    let ok = unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut lim) } == 0;
    let space = if ok && lim.rlim_cur != libc::RLIM_INFINITY {
        let mapped = std::fs::read_to_string("/proc/self/status").ok().and_then(|s| kib(&s, "VmSize:")).unwrap_or(0);
        Some(lim.rlim_cur.saturating_sub(mapped))
    } else {
        None
    };
    match (free, space) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Estimates the run's memory, checks it and returns the estimate (for the log).
pub fn check_scene(scene: &Scene, cpu_adapter: bool, max_buffer: u64, max_binding: u64) -> Result<MemoryEstimate> {
    let m = MemoryEstimate::of(scene, cpu_adapter)?;
    m.check(scene, max_buffer, max_binding, host_available())?;
    Ok(m)
}
