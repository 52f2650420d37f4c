//! Derives everything the simulation needs from a scene: smoothing radius, mass, grid, time
//! step and substeps (docs/physics.md), and checks the sizes against the device's limits.

use crate::cpu::{cubic, kernel};
use crate::error::Result;
use crate::gpu::types::{SimParams, StepCfg, SOLVER_DFSPH, SOLVER_WCSPH, ST_AKINCI, ST_NONE, WALL_TABLE_LEN};
use crate::scene::{Backend, Hashing, Scene, Solver, SurfaceTensionModel, WallPressure};
use crate::sim::boundary;
use crate::sim::obstacle::{Obstacles, Solid};

#[derive(Clone, Debug)]
pub struct SimSetup {
    pub params: SimParams,
    pub table: [[f32; 4]; WALL_TABLE_LEN],
    /// Initial positions (w = 1) and velocities (w = 0), m and m/s.
    pub pos: Vec<[f32; 4]>,
    pub vel: Vec<[f32; 4]>,
    /// DFSPH's boundary particles (`sim::boundary::box_particles`): position (m) and, in w, the
    /// OR of the `FACE_BITS` of the walls each lies beyond (exact in f32); empty for WCSPH.
    pub boundary: Vec<[f32; 4]>,
    /// The obstacles (`sim::obstacle`): their solids, the projection's list, the boundary
    /// particles each added to `boundary` (after the walls') and the fluid particles removed.
    pub obstacles: Obstacles,
    /// Substeps per frame of the fixed plan; `params.dt * substeps` = 1 / fps. With the
    /// adaptive step, the fewest a frame can take (at `step.dt_cap`).
    pub substeps: u32,
    /// The substep plan the GPU controller follows (`sim::timestep`).
    pub step: StepCfg,
    /// Lattice spacing, m.
    pub spacing: f32,
    /// Where the step runs (`Auto` is resolved against the adapter by `Simulation::new`).
    pub backend: Backend,
    /// A sloshing tank's motion (`domain.motion`): the phase written per frame.
    pub tank: Option<crate::scene::TankMotion>,
    /// Spray, foam and bubbles (`[diffuse]`), None when off.
    pub diffuse: Option<crate::sim::diffuse::DiffuseParams>,
    /// Emitters and drains (`sim::emitter::Flow`), None without; and the particle buffers'
    /// capacity (`Scene::max_particles`; the initial count without emitters).
    pub flow: Option<crate::sim::emitter::Flow>,
    pub capacity: u32,
    /// The moving obstacles (`sim::motion`), None when none moves.
    pub bodies: Option<crate::cpu::motion::Bodies>,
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

/// DFSPH's explicit viscosity condition, s: Monaghan's `0.125 l^2 / nu` on the cubic spline's
/// smoothing length `l = h / 2` (h is its support radius), i.e. `h^2 / (32 nu)`. The form on
/// the support radius, `0.125 h^2 / nu`, is 4x too long for the `2(d+2)` Laplacian: a sliding-lid
/// channel at nu = 1e-3 blew up at it and is stable at this one (tests/viscosity.rs).
pub fn dfsph_viscous_dt(h: f32, nu: f32) -> f32 {
    0.125 * (0.5 * h) * (0.5 * h) / nu
}

/// The state-free bound on a scene's substep, s: `dt_cap` for WCSPH; DFSPH has no speed of
/// sound, so its bound is min(dt_max, `dfsph_viscous_dt`) and the speeds set the rest.
pub fn scene_dt_cap(scene: &Scene) -> f32 {
    let (sim, h, nu) = (&scene.simulation, scene.smoothing_radius(), scene.material.viscosity);
    match sim.solver {
        Solver::Wcsph => dt_cap(h, sim.speed_of_sound, sim.cfl, nu, sim.dt_max),
        Solver::Dfsph if nu > 0.0 => sim.dt_max.min(dfsph_viscous_dt(h, nu)),
        Solver::Dfsph => sim.dt_max,
    }
}

/// The substep plan of a (validated) scene: the fixed plan, or with `simulation.adaptive` the
/// controller's bounds: dt in [min(dt_min, cap), cap] with cap = `scene_dt_cap`.
pub fn step_plan(scene: &Scene, params: &SimParams, substeps: u32) -> StepCfg {
    let sim = &scene.simulation;
    let mut cfg = crate::sim::timestep::fixed_cfg(params, substeps);
    cfg.frame_len = 1.0 / scene.output.fps;
    if sim.adaptive {
        let cap = scene_dt_cap(scene);
        cfg.adaptive = 1;
        cfg.cfl = sim.cfl;
        cfg.dt_cap = cap;
        cfg.dt_min = sim.dt_min.min(cap);
        // The force condition's floor: gravity, plus a sloshing tank's peak acceleration.
        let tank = scene.domain.motion.map(|m| m.peak_acceleration().iter().map(|a| f64::from(*a) * f64::from(*a)).sum::<f64>().sqrt()).unwrap_or(0.0);
        cfg.gravity = (sim.gravity.iter().map(|g| f64::from(*g) * f64::from(*g)).sum::<f64>().sqrt() + tank) as f32;
    }
    cfg
}

/// DFSPH's fixed plan (`simulation.adaptive = false`): `dt = min(dt_max, cfl (h / 2) / v_bound,
/// dfsph_viscous_dt)` (h / 2 is the spacing at the default smoothing ratio: the CFL
/// condition of Bender and Koschier 2017 on the particle diameter), `v_bound` from
/// `Scene::speed_bound`; the frame is then split into equal substeps as in `time_step`.
pub fn dfsph_time_step(h: f32, cfl: f32, viscosity: f32, dt_max: f32, fps: f32, v_bound: f32) -> (f32, u32) {
    let mut dt = dt_max;
    if v_bound > 0.0 {
        dt = dt.min(cfl * 0.5 * h / v_bound);
    }
    if viscosity > 0.0 {
        dt = dt.min(dfsph_viscous_dt(h, viscosity));
    }
    let substeps = substeps_for(dt, fps);
    (1.0 / fps / substeps as f32, substeps)
}

/// Largest particle count and cell count the device's buffer limits allow.
pub fn device_capacity(max_binding: u64) -> (u64, u64) {
    // The widest per-particle buffer is a vec4<f32> (16 bytes); the widest per-cell one is the
    // ranges buffer, vec2<u32> (8 bytes).
    (max_binding / 16, max_binding / 8)
}

/// A scene error when the particles or the grid do not fit the device's largest storage buffer
/// binding (`max_binding`, bytes) or 32-bit indices.
fn check_fits(scene: &Scene, max_binding: u64, cell_size: f32) -> Result<()> {
    let grid = scene.grid();
    // With emitters the buffers hold `simulation.max_particles` (its default included).
    let count = scene.max_particles().max(scene.particle_count() as u64);
    let (max_particles, max_cells) = device_capacity(max_binding);
    let field = if scene.emitter.is_empty() { scene.resolution_key() } else { "simulation.max_particles" };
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
    Ok(())
}

/// DFSPH's boundary particles of the domain box (`boundary::box_particles`): position and, in w,
/// the face bits (exact in f32).
fn boundary_particles(scene: &Scene, h: f32, spacing: f32) -> Vec<[f32; 4]> {
    let (lo, hi) = (scene.domain.min, scene.domain.max);
    boundary::box_particles(lo, hi, spacing, boundary::layers_for(h, spacing))
        .into_iter()
        .map(|(x, f)| [x[0], x[1], x[2], f as f32])
        .collect()
}

/// The obstacles of a DFSPH scene: their solids and grids, their boundary particles (appended
/// to `boundary`), and the sampled fluid with the particles inside or within s / 2 of a solid
/// removed. Errors name an obstacle that gets no boundary particle at this spacing.
fn add_obstacles(scene: &Scene, h: f32, spacing: f32, boundary: &mut Vec<[f32; 4]>, sampled: &mut crate::scene::Sampled) -> Result<Obstacles> {
    if scene.obstacle.is_empty() {
        return Ok(Obstacles::default());
    }
    let (lo, hi) = (glam::Vec3::from(scene.domain.min), glam::Vec3::from(scene.domain.max));
    let mut obst = Obstacles::build(Solid::of_scene(scene)?, lo, spacing, h);
    boundary.extend(obst.sample(lo, hi, spacing, h));
    if let Some(i) = obst.boundary_counts.iter().position(|&c| c == 0) {
        return Err(scene.error(
            &format!("obstacle[{i}]"),
            format!(
                "gets no boundary particles at the lattice spacing {spacing} m: no lattice point lies inside it and inside the domain; \
                 make it at least about two spacings thick (or refine {})",
                scene.resolution_key()
            ),
        ));
    }
    let keep: Vec<bool> = sampled.pos.iter().map(|p| !obst.blocks(glam::Vec3::from(*p), spacing)).collect();
    let n0 = sampled.pos.len();
    let mut k = keep.iter();
    sampled.pos.retain(|_| *k.next().unwrap_or(&true));
    let mut k = keep.iter();
    sampled.vel.retain(|_| *k.next().unwrap_or(&true));
    obst.removed = (n0 - sampled.pos.len()) as u64;
    if sampled.pos.is_empty() {
        return Err(scene.error("obstacle", format!("every one of the {n0} fluid particles lies inside (or within s / 2 of) an obstacle")));
    }
    Ok(obst)
}

impl SimSetup {
    /// The log line about the emitters and drains (rates, capacity); None without.
    pub fn flow_line(&self) -> Option<String> {
        self.flow.as_ref().map(|f| f.describe(self.params.num_particles))
    }

    /// The log line about the obstacles: boundary particles (walls and per obstacle) and the
    /// fluid particles removed; None without obstacles.
    pub fn obstacle_line(&self) -> Option<String> {
        let o = &self.obstacles;
        if o.solids.is_empty() {
            return None;
        }
        let total: u64 = o.boundary_counts.iter().sum();
        let each: Vec<String> = o.boundary_counts.iter().enumerate().map(|(i, c)| format!("obstacle[{i}] {}", crate::scene::fmt_count(*c))).collect();
        Some(format!(
            "obstacles: {} boundary particles ({}), {} on the domain walls; {} fluid particles inside or within s/2 of an obstacle removed",
            crate::scene::fmt_count(total),
            each.join(", "),
            crate::scene::fmt_count(self.boundary.len() as u64 - total),
            crate::scene::fmt_count(o.removed)
        ))
    }

    /// The fluid sampled, and for DFSPH the walls' and obstacles' boundary particles (obstacles
    /// remove the fluid particles they cover), the obstacles, and the moving and floating bodies
    /// among them (their solids marked moving).
    fn sample_with_solids(scene: &Scene, h: f32, spacing: f32, dfsph: bool) -> Result<(crate::scene::Sampled, Vec<[f32; 4]>, Obstacles, Option<crate::cpu::motion::Bodies>)> {
        let mut sampled = scene.sample();
        if !dfsph {
            return Ok((sampled, Vec::new(), Obstacles::default(), None));
        }
        let mut boundary = boundary_particles(scene, h, spacing);
        let mut obstacles = add_obstacles(scene, h, spacing, &mut boundary, &mut sampled)?;
        let bodies = crate::sim::motion::build(scene, &obstacles, &boundary);
        for b in bodies.iter().flat_map(|b| &b.list) {
            obstacles.packed.list[b.info[3] as usize].moving = 1;
        }
        Ok((sampled, boundary, obstacles, bodies))
    }

    /// Builds the parameters and samples the particles; `max_binding` is the device's
    /// largest storage buffer binding (bytes); a scene that does not fit is a scene error.
    pub fn from_scene(scene: &Scene, max_binding: u64) -> Result<SimSetup> {
        let spacing = scene.spacing();
        let h = scene.smoothing_radius();
        let (cells_per_h, cell_size) = (scene.simulation.cells_per_h, h / scene.simulation.cells_per_h as f32);
        let dims = scene.grid().dims_u32();
        check_fits(scene, max_binding, cell_size)?;
        let (sim, mat) = (&scene.simulation, &scene.material);
        let (dt, substeps) = scene.time_step();
        let kc = kernel::kernel_consts(h);
        let dfsph = sim.solver == Solver::Dfsph;
        // Each solver's density kernel gives the lattice its rest density exactly.
        let mass = if dfsph { cubic::lattice_mass(mat.rest_density, spacing, h) } else { kernel::lattice_mass(mat.rest_density, spacing, h) };
        let (cubic_k, cubic_l) = cubic::cubic_consts(h);
        let st_model = st_model(scene);
        let (sampled, boundary, obstacles, bodies) = Self::sample_with_solids(scene, h, spacing, dfsph)?;
        let n = sampled.pos.len() as u32;
        let capacity = capacity(scene, n);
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
            // WCSPH without surface tension is eq. (5) with K = 0.
            surface_tension: if st_model == ST_NONE { 0.0 } else { mat.surface_tension },
            dt,
            num_particles: n,
            surface_threshold: scene.render.surface_threshold,
            restitution: sim.restitution,
            poly6: kc.poly6,
            spiky_grad: kc.spiky_grad,
            visc_lap: kc.visc_lap,
            // DFSPH's walls are its boundary particles; it reads `walls` only in the normals
            // stage (the renderer's surface classes), where the continuum wall term stays.
            walls: sim.walls as u32,
            cell_size,
            cell_reach: cells_per_h,
            spacing,
            artificial_viscosity: sim.artificial_viscosity * sim.speed_of_sound * h,
            // Written per frame (`Simulation::encode_begin`).
            tank_phase: scene.domain.motion.map(|m| m.phase(0.0) as f32).unwrap_or(0.0),
            jacobi_omega: if dfsph { crate::cpu::dfsph::pressure::relaxation(sim.smoothing_ratio) } else { 0.0 },
            solver: if dfsph { SOLVER_DFSPH } else { SOLVER_WCSPH },
            st_model,
            no_slip: scene.domain.no_slip_faces() | obstacles.no_slip_bits(),
            num_boundary: boundary.len() as u32,
            cubic_k,
            cubic_l,
            max_density_error: sim.max_density_error,
            max_divergence_error: sim.max_divergence_error,
            min_iterations: sim.min_iterations,
            max_iterations: sim.max_iterations,
            div_neighbours: boundary::divergence_neighbours(h, spacing),
            xsph: sim.xsph,
            tank_accel: tank_accel(scene),
            wall_pressure: wall_pressure(sim.wall_pressure),
            ..bytemuck::Zeroable::zeroed()
        };
        Ok(SimSetup {
            step: step_plan(scene, &params, substeps),
            params,
            table: kernel::wall_table(&params),
            pos: sampled.pos.iter().map(|p| [p[0], p[1], p[2], 1.0]).collect(),
            vel: sampled.vel.iter().map(|v| [v[0], v[1], v[2], 0.0]).collect(),
            boundary,
            obstacles,
            substeps,
            spacing,
            diffuse: crate::sim::diffuse::DiffuseParams::from_scene(scene),
            backend: backend(scene),
            tank: scene.domain.motion,
            flow: crate::sim::emitter::Flow::from_scene(scene, n, capacity),
            capacity,
            bodies,
        })
    }
}

/// `SimParams::wall_pressure` of `simulation.wall_pressure`.
fn wall_pressure(w: WallPressure) -> u32 {
    match w {
        WallPressure::Mirrored => crate::cpu::dfsph::WALL_MIRRORED,
        WallPressure::Adami => crate::cpu::dfsph::WALL_ADAMI,
    }
}

/// `SimParams::st_model` of the scene's solver and surface-tension model.
fn st_model(scene: &Scene) -> u32 {
    match (scene.simulation.solver, scene.material.surface_tension_model) {
        (_, SurfaceTensionModel::None) => ST_NONE,
        (Solver::Dfsph, _) => ST_AKINCI,
        (Solver::Wcsph, _) => crate::gpu::types::ST_PAPER,
    }
}

/// `SimParams::tank_accel`: an oscillating tank's peak inertial acceleration and angular
/// frequency, zero without motion.
fn tank_accel(scene: &Scene) -> [f32; 4] {
    match scene.domain.motion {
        Some(m) => {
            let a = m.peak_acceleration();
            [a[0], a[1], a[2], m.omega() as f32]
        }
        None => [0.0; 4],
    }
}

/// The backend the run steps on: the CPU hashing hands cell ids to the GPU stages, so under
/// `auto` it needs them.
fn backend(scene: &Scene) -> Backend {
    match (scene.simulation.backend, scene.simulation.hashing) {
        (Backend::Auto, Hashing::Hybrid | Hashing::Auto) => Backend::Gpu,
        (b, _) => b,
    }
}

/// The particle capacity for `n` sampled particles: obstacles may have removed some, and the
/// emitters' share is added to the count left.
fn capacity(scene: &Scene, n: u32) -> u32 {
    (scene.max_particles() - scene.particle_count() as u64 + u64::from(n)).max(u64::from(n)).min(u64::from(u32::MAX)) as u32
}
