//! Shared helpers for the GPU tests: a context on whatever adapter is present (lavapipe in CI),
//! seeded random particles and parameters built the way `SimSetup` builds them.
#![allow(dead_code)]

use tidal::cpu::kernel::{self, kernel_consts, lattice_mass};
use tidal::gpu::types::{SimParams, WALL_TABLE_LEN};
use tidal::gpu::GpuContext;
use tidal::sim::setup::{grid_dims, time_step};
use tidal::sim::SimSetup;

pub fn ctx() -> GpuContext {
    GpuContext::new().expect("a GPU adapter (on CI: mesa-vulkan-drivers / lavapipe)")
}

/// splitmix64: a tiny deterministic generator for test inputs.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    pub fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f32()
    }
    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
}

/// Whether `program -version` runs; on CI (CI=true) a missing one is a failure, not a skip.
pub fn have(program: &str) -> bool {
    let ok = std::process::Command::new(program).arg("-version").output().is_ok_and(|o| o.status.success());
    if !ok && std::env::var("CI").as_deref() == Ok("true") {
        panic!("{program} is required on CI");
    }
    ok
}

pub struct Config {
    pub min: [f32; 3],
    pub max: [f32; 3],
    pub spacing: f32,
    pub smoothing_ratio: f32,
    pub speed_of_sound: f32,
    pub viscosity: f32,
    pub surface_tension: f32,
    pub gravity: [f32; 3],
    pub walls: bool,
    pub fps: f32,
    pub threshold: f32,
    /// Grid cells per smoothing radius (1 or 2).
    pub cells_per_h: u32,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            min: [0.0; 3],
            max: [1.0; 3],
            spacing: 0.05,
            smoothing_ratio: 2.0,
            speed_of_sound: 20.0,
            viscosity: 0.002,
            surface_tension: 2.0,
            gravity: [0.0, -9.81, 0.0],
            walls: true,
            fps: 30.0,
            threshold: 0.35,
            cells_per_h: 1,
        }
    }
}

pub fn params(c: &Config, n: usize) -> (SimParams, [[f32; 4]; WALL_TABLE_LEN], u32) {
    let h = c.smoothing_ratio * c.spacing;
    let kc = kernel::kernel_consts(h);
    let (dt, substeps) = time_step(h, c.speed_of_sound, 0.4, c.viscosity, 0.002, c.fps);
    let p = SimParams {
        domain_min: [c.min[0], c.min[1], c.min[2], 0.0],
        domain_max: [c.max[0], c.max[1], c.max[2], 0.0],
        gravity: [c.gravity[0], c.gravity[1], c.gravity[2], 0.0],
        grid_dims: grid_dims(c.min, c.max, h / c.cells_per_h as f32),
        h,
        mass: kernel::lattice_mass(1000.0, c.spacing, h),
        rest_density: 1000.0,
        stiffness: c.speed_of_sound * c.speed_of_sound,
        viscosity: c.viscosity,
        surface_tension: c.surface_tension,
        dt,
        num_particles: n as u32,
        surface_threshold: c.threshold,
        restitution: 0.0,
        poly6: kc.poly6,
        spiky_grad: kc.spiky_grad,
        visc_lap: kc.visc_lap,
        walls: c.walls as u32,
        cell_size: h / c.cells_per_h as f32,
        cell_reach: c.cells_per_h,
        spacing: c.spacing,
        artificial_viscosity: 0.0,
        tank_phase: 0.0,
        jacobi_omega: 0.0,
        ..bytemuck::Zeroable::zeroed()
    };
    (p, kernel::wall_table(&p), substeps)
}

pub fn setup(c: &Config, pos: Vec<[f32; 4]>, vel: Vec<[f32; 4]>) -> SimSetup {
    let (params, table, substeps) = params(c, pos.len());
    let step = tidal::sim::timestep::fixed_cfg(&params, substeps);
    SimSetup { params, table, pos, vel, boundary: Vec::new(), obstacles: Default::default(), bodies: None, substeps, step, spacing: c.spacing, backend: tidal::scene::Backend::Gpu, tank: None, diffuse: None, flow: None, capacity: 0 }
}

/// A lattice block of particles at `spacing`, cell centres from `lo` to `hi`.
pub fn lattice(lo: [f32; 3], hi: [f32; 3], s: f32) -> Vec<[f32; 4]> {
    let n: Vec<usize> = (0..3).map(|a| (((hi[a] - lo[a]) / s) + 1e-4).floor() as usize).collect();
    let mut out = Vec::new();
    for y in 0..n[1] {
        for z in 0..n[2] {
            for x in 0..n[0] {
                out.push([
                    lo[0] + (x as f32 + 0.5) * s,
                    lo[1] + (y as f32 + 0.5) * s,
                    lo[2] + (z as f32 + 0.5) * s,
                    1.0,
                ]);
            }
        }
    }
    out
}

/// Random particles in the domain; every 50th is put exactly on a wall or corner.
pub fn random_particles(c: &Config, n: usize, seed: u64) -> (Vec<[f32; 4]>, Vec<[f32; 4]>) {
    let mut rng = Rng(seed);
    let mut pos = Vec::with_capacity(n);
    let mut vel = Vec::with_capacity(n);
    for i in 0..n {
        let mut p = [0.0f32; 4];
        for a in 0..3 {
            p[a] = rng.range(c.min[a], c.max[a]);
        }
        p[3] = 1.0;
        if i % 50 == 0 {
            for a in 0..3 {
                if rng.f32() < 0.5 {
                    p[a] = if rng.f32() < 0.5 { c.min[a] } else { c.max[a] };
                }
            }
        }
        pos.push(p);
        vel.push([rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), 0.0]);
    }
    (pos, vel)
}

/// max |a - b| over all components, and max |b|.
pub fn max_diff4(a: &[[f32; 4]], b: &[[f32; 4]], comps: usize) -> (f32, f32) {
    let mut d = 0.0f32;
    let mut m = 0.0f32;
    for (x, y) in a.iter().zip(b) {
        for k in 0..comps {
            d = d.max((x[k] - y[k]).abs());
            m = m.max(y[k].abs());
        }
    }
    (d, m)
}

/// SimParams for a box domain sampled at `spacing` with `h = ratio * spacing` (water-like values).
pub fn box_params(min: [f32; 3], max: [f32; 3], spacing: f32, ratio: f32, walls: bool) -> SimParams {
    let h = ratio * spacing;
    let mut dims = [0u32; 4];
    for a in 0..3 {
        dims[a] = (((max[a] - min[a]) / h).ceil() as u32).max(1);
    }
    dims[3] = dims[0] * dims[1] * dims[2];
    let k = kernel_consts(h);
    let (rho0, c, nu, cfl, dt_max, fps) = (1000.0f32, 20.0f32, 1.0e-3f32, 0.4f32, 1.0e-3f32, 60.0f32);
    let dt = dt_max.min(cfl * h / c).min(0.125 * h * h / nu);
    let substeps = ((1.0 / fps) / dt).ceil();
    SimParams {
        domain_min: [min[0], min[1], min[2], 0.0],
        domain_max: [max[0], max[1], max[2], 0.0],
        gravity: [0.0, -9.81, 0.0, 0.0],
        grid_dims: dims,
        h,
        mass: lattice_mass(rho0, spacing, h),
        rest_density: rho0,
        stiffness: c * c,
        viscosity: nu,
        surface_tension: 0.0,
        dt: 1.0 / (fps * substeps),
        num_particles: 0,
        surface_threshold: 0.35,
        restitution: 0.5,
        poly6: k.poly6,
        spiky_grad: k.spiky_grad,
        visc_lap: k.visc_lap,
        walls: u32::from(walls),
        cell_size: h,
        cell_reach: 1,
        spacing,
        artificial_viscosity: 0.0,
        tank_phase: 0.0,
        jacobi_omega: 0.0,
        ..bytemuck::Zeroable::zeroed()
    }
}

/// Every `tests/fixtures/<prefix>*.toml` is one of `cases` (name after the prefix, the field the
/// error names, what it says), and `tidal render` refuses each with exit code 2, naming the file
/// and the field, without a panic.
pub fn assert_bad_fixtures(prefix: &str, cases: &[(&str, &str, &str)]) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let found: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with(prefix) && n.ends_with(".toml"))
        .collect();
    assert_eq!(found.len(), cases.len(), "every {prefix}*.toml fixture is a case: {found:?}");
    let tmp = tempfile::tempdir().unwrap();
    for (name, field, says) in cases {
        let file = dir.join(format!("{prefix}{name}.toml"));
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_tidal"))
            .args(["render", &file.to_string_lossy(), "--progress", "none", "--frames", "1", "--out"])
            .arg(tmp.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(err.contains(&format!("{}: field `{field}`: ", file.display())), "{name}: names the file and {field}: {err}");
        assert!(err.contains(says), "{name}: says {says:?}: {err}");
    }
}

/// DFSPH's iteration cap (`simulation.max_iterations`, default 100) for tests on the GPU stages.
/// Each substep records every iteration slot up to the cap and a converged solve skips the rest
/// (`sim::solve`), but lavapipe still pays for each skipped dispatch: half the substep of a
/// small scene. The test scenes' solves take at most 7 iterations; while they stay below the cap
/// (`assert_below_cap`) it cuts no solve, and the results equal the default cap's bit for bit.
pub const MAX_ITERATIONS: u32 = 20;

/// The DFSPH solves of `s` (a frame's or a run's statistics) stayed below `MAX_ITERATIONS`.
pub fn assert_below_cap(s: Option<tidal::progress::SolverStats>, what: &str) {
    let s = s.unwrap_or_else(|| panic!("{what}: DFSPH statistics"));
    let most = s.pressure_iterations_max.max(s.divergence_iterations_max);
    assert!(most < MAX_ITERATIONS, "{what}: a solve took {most} iterations: the test's cap simulation.max_iterations = {MAX_ITERATIONS} may have cut it ({s:?})");
}

/// The same from a run's summary line (`dfsph: pressure ... (max N) ...; divergence ... (max M)`).
pub fn assert_summary_below_cap(text: &str, what: &str) {
    let line = text.lines().find(|l| l.contains("dfsph: pressure")).unwrap_or_else(|| panic!("{what}: no solver line in {text}"));
    let maxes: Vec<u32> = line.split("(max ").skip(1).map(|s| s.split(')').next().and_then(|n| n.trim().parse().ok()).expect("a count")).collect();
    assert_eq!(maxes.len(), 2, "{what}: {line}");
    assert!(maxes.iter().all(|&m| m < MAX_ITERATIONS), "{what}: a solve reached the test's cap simulation.max_iterations = {MAX_ITERATIONS}: {line}");
}
