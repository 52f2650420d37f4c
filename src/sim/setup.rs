//! Derives everything the simulation needs from a scene: smoothing radius, mass, grid, time
//! step and substeps (docs/physics.md), and checks the sizes against the device's limits.

use crate::cpu::kernel;
use crate::error::Result;
use crate::gpu::types::{SimParams, StepCfg, WALL_TABLE_LEN};
use crate::scene::{Backend, Hashing, Scene};

#[derive(Clone, Debug)]
pub struct SimSetup {
    pub params: SimParams,
    pub table: [[f32; 4]; WALL_TABLE_LEN],
    /// Initial positions (w = 1) and velocities (w = 0), m and m/s.
    pub pos: Vec<[f32; 4]>,
    pub vel: Vec<[f32; 4]>,
    /// Substeps per frame of the fixed plan; `params.dt * substeps` = 1 / fps. With the
    /// adaptive step, the fewest a frame can take (at `step.dt_cap`).
    pub substeps: u32,
    /// The substep plan the GPU controller follows (`sim::timestep`).
    pub step: StepCfg,
    /// Lattice spacing, m.
    pub spacing: f32,
    /// Where the step runs (`Auto` is resolved against the adapter by `Simulation::new`).
    pub backend: Backend,
}

/// Grid dimensions for a domain and cell edge: ceil(extent / cell), at least 1 (checked
/// arithmetic in `scene::Grid`; saturates where a scene would fail validation).
pub fn grid_dims(min: [f32; 3], max: [f32; 3], h: f32) -> [u32; 4] {
    crate::scene::Grid::new(min, max, h).dims_u32()
}

/// The state-free bound on the substep, s: min(dt_max, cfl h / c, 0.125 h^2 / viscosity)
/// (docs/physics.md, "Time step").
pub fn dt_cap(h: f32, speed_of_sound: f32, cfl: f32, viscosity: f32, dt_max: f32) -> f32 {
    let mut dt = dt_max.min(cfl * h / speed_of_sound);
    if viscosity > 0.0 {
        dt = dt.min(0.125 * h * h / viscosity);
    }
    dt
}

/// Substeps of length `dt` a frame at `fps` needs, at least 1 (saturates at u32::MAX).
pub fn substeps_for(dt: f32, fps: f32) -> u32 {
    (((1.0 / fps) / dt).ceil() as u32).max(1)
}

/// Substep length and count for one frame of the fixed plan (docs/physics.md, "Time step").
pub fn time_step(h: f32, speed_of_sound: f32, cfl: f32, viscosity: f32, dt_max: f32, fps: f32) -> (f32, u32) {
    let dt = dt_cap(h, speed_of_sound, cfl, viscosity, dt_max);
    let frame = 1.0 / fps;
    let substeps = substeps_for(dt, fps);
    (frame / substeps as f32, substeps)
}

/// The substep plan of a (validated) scene: the fixed plan, or with `simulation.adaptive` the
/// controller's bounds: dt in [min(dt_min, cap), cap] with cap = `dt_cap`.
pub fn step_plan(scene: &Scene, params: &SimParams, substeps: u32) -> StepCfg {
    let sim = &scene.simulation;
    let mut cfg = crate::sim::timestep::fixed_cfg(params, substeps);
    cfg.frame_len = 1.0 / scene.output.fps;
    if sim.adaptive {
        let cap = dt_cap(params.h, sim.speed_of_sound, sim.cfl, scene.material.viscosity, sim.dt_max);
        cfg.adaptive = 1;
        cfg.cfl = sim.cfl;
        cfg.dt_cap = cap;
        cfg.dt_min = sim.dt_min.min(cap);
        cfg.gravity = sim.gravity.iter().map(|g| f64::from(*g) * f64::from(*g)).sum::<f64>().sqrt() as f32;
    }
    cfg
}

/// Largest particle count and cell count the device's buffer limits allow.
pub fn device_capacity(max_binding: u64) -> (u64, u64) {
    // The widest per-particle buffer is a vec4<f32> (16 bytes); the widest per-cell one is the
    // ranges buffer, vec2<u32> (8 bytes).
    (max_binding / 16, max_binding / 8)
}

impl SimSetup {
    /// Builds the parameters and samples the particles; `max_binding` is the device's
    /// largest storage buffer binding (bytes); a scene that does not fit is a scene error.
    pub fn from_scene(scene: &Scene, max_binding: u64) -> Result<SimSetup> {
        let spacing = scene.spacing();
        let h = scene.smoothing_radius();
        let cells_per_h = scene.simulation.cells_per_h;
        let cell_size = h / cells_per_h as f32;
        let grid = scene.grid();
        let dims = grid.dims_u32();
        let count = scene.particle_count() as u64;
        let (max_particles, max_cells) = device_capacity(max_binding);
        let field = scene.resolution_key();
        if count > max_particles || count > u32::MAX as u64 {
            return Err(scene.error(
                field,
                format!(
                    "{count} particles do not fit this device's storage buffer limit of {max_binding} bytes; \
                     the maximum is {} particles",
                    max_particles.min(u32::MAX as u64)
                ),
            ));
        }
        let cells = grid.cells.unwrap_or(u64::MAX);
        if cells > max_cells || cells > u32::MAX as u64 {
            return Err(scene.error(
                field,
                format!(
                    "the grid needs {cells} cells of edge {cell_size} m, more than this device's limit of {}; \
                     use fewer particles, a smaller domain or simulation.cells_per_h = 1",
                    max_cells.min(u32::MAX as u64)
                ),
            ));
        }
        let sim = &scene.simulation;
        let mat = &scene.material;
        let (dt, substeps) = time_step(h, sim.speed_of_sound, sim.cfl, mat.viscosity, sim.dt_max, scene.output.fps);
        let kc = kernel::kernel_consts(h);
        let mass = kernel::lattice_mass(mat.rest_density, spacing, h);
        let sampled = scene.sample();
        let n = sampled.pos.len() as u32;
        let params = SimParams {
            domain_min: [scene.domain.min[0], scene.domain.min[1], scene.domain.min[2], 0.0],
            domain_max: [scene.domain.max[0], scene.domain.max[1], scene.domain.max[2], 0.0],
            gravity: [sim.gravity[0], sim.gravity[1], sim.gravity[2], 0.0],
            grid_dims: dims,
            h,
            mass,
            rest_density: mat.rest_density,
            stiffness: sim.speed_of_sound * sim.speed_of_sound,
            viscosity: mat.viscosity,
            surface_tension: mat.surface_tension,
            dt,
            num_particles: n,
            surface_threshold: scene.render.surface_threshold,
            restitution: sim.restitution,
            poly6: kc.poly6,
            spiky_grad: kc.spiky_grad,
            visc_lap: kc.visc_lap,
            walls: sim.walls as u32,
            cell_size,
            cell_reach: cells_per_h,
            spacing,
            artificial_viscosity: sim.artificial_viscosity * sim.speed_of_sound * h,
            _pad1: 0.0,
            _pad2: 0.0,
        };
        Ok(SimSetup {
            step: step_plan(scene, &params, substeps),
            params,
            table: kernel::wall_table(&params),
            pos: sampled.pos.iter().map(|p| [p[0], p[1], p[2], 1.0]).collect(),
            vel: sampled.vel.iter().map(|v| [v[0], v[1], v[2], 0.0]).collect(),
            substeps,
            spacing,
            // The CPU hashing hands cell ids to the GPU stages, so it needs them.
            backend: match (scene.simulation.backend, scene.simulation.hashing) {
                (Backend::Auto, Hashing::Hybrid | Hashing::Auto) => Backend::Gpu,
                (b, _) => b,
            },
        })
    }
}
