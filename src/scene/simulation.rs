//! `[simulation]`: resolution, time stepping and forces, and the checks that keep a scene inside
//! what 32-bit floats and a bounded frame cost allow: the smoothing radius against the kernel's
//! range, the grid's cell count, substeps per frame, and the force time-step condition for
//! gravity.

use serde::{Deserialize, Serialize};
use smart_default::SmartDefault;

use super::check::{fmt3, fmt_approx, fmt_count, fmt_f32, fmt_magnitude, invalid, Checked, Section, AXES};
use super::{sample, Backend, Hashing, Scene, Solver, WallPressure, MAX_CELLS, MAX_PARTICLES, MAX_SUBSTEPS};

/// `[simulation]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, SmartDefault)]
#[serde(default, deny_unknown_fields)]
pub struct SimulationCfg {
    /// Lattice spacing, m (exactly one of `spacing` / `particles`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spacing: Option<f32>,
    /// Target total particle count; the spacing is derived.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub particles: Option<u32>,
    /// h / spacing, dimensionless.
    #[default = 2.0]
    pub smoothing_ratio: f32,
    /// m/s^2.
    #[default([0.0, -9.81, 0.0])]
    pub gravity: [f32; 3],
    /// c, m/s; stiffness k = c^2.
    #[default = 30.0]
    pub speed_of_sound: f32,
    /// Courant number for dt = cfl h / c.
    #[default = 0.4]
    pub cfl: f32,
    /// Upper bound on the substep, s.
    #[default = 0.002]
    pub dt_max: f32,
    /// Adaptive time step: dt = cfl spacing / v_max (and the force condition) chosen on the GPU
    /// every substep, within [dt_min, the fixed step's bound]; false: the fixed step.
    #[default = true]
    pub adaptive: bool,
    /// Lower bound on the adaptive substep, s (the worst case a frame is validated against).
    #[default = 1.0e-5]
    pub dt_min: f32,
    /// Fraction of the normal velocity kept on a wall bounce.
    pub restitution: f32,
    /// Monaghan's artificial viscosity alpha (dimensionless; 0 = off): numerical damping of
    /// approaching pairs, docs/physics.md "Numerical damping".
    #[default = 0.01]
    pub artificial_viscosity: f32,
    /// Wall boundary model on/off (docs/physics.md).
    #[default = true]
    pub walls: bool,
    pub hashing: Hashing,
    /// Where the step runs: `auto`, `gpu` or `cpu`.
    pub backend: Backend,
    /// The pressure solver: `dfsph` (incompressible, boundary particles) or `wcsph` (the paper's).
    pub solver: Solver,
    /// DFSPH: average density error (rho - rho0) / rho0 at which the constant-density solve stops.
    #[default = 0.001]
    pub max_density_error: f32,
    /// DFSPH: average density change over one substep, dt (D rho / Dt) / rho0, at which the
    /// divergence-free solve stops.
    #[default = 0.001]
    pub max_divergence_error: f32,
    /// DFSPH: fewest iterations of each solve.
    #[default = 2]
    pub min_iterations: u32,
    /// DFSPH: most iterations of each solve.
    #[default = 100]
    pub max_iterations: u32,
    /// DFSPH's numerical damping: XSPH velocity smoothing (Monaghan 1989) epsilon per substep,
    /// `v_i += eps sum_j (m / rho_j) (v_j - v_i) W_ij` (dimensionless; 0 = off).
    #[default = 0.05]
    pub xsph: f32,
    /// DFSPH's pressure at the domain walls: `mirrored` (the fluid particle's own, factor 1) or
    /// `adami` (Adami et al. 2012's extrapolation; docs/physics.md, "Wall pressure").
    pub wall_pressure: WallPressure,
    /// Grid cells per smoothing radius: 1 (cells of edge h, the paper's eq. 3) or 2 (edge h/2:
    /// 125 smaller cells searched, fewer candidates beyond h). Results are the same.
    #[default = 1]
    pub cells_per_h: u32,
    /// Capacity of the particle buffers with `[[emitter]]`s (particles); default: the initial
    /// count plus what the emitters add before they stop or the run ends. Emission stops when full.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_particles: Option<u32>,
}

/// Allowed `smoothing_ratio`.
const RATIO: (f32, f32) = (1.2, 4.0);

/// The smoothing radii, m, that keep the poly6 normalisation 315 / (64 pi h^9) within
/// 1e-34..=1e34, four decades inside the 32-bit float range on either side, so the products the
/// kernels form stay finite: about 1.75e-4..=6.3e3 m.
pub fn h_range() -> (f64, f64) {
    let c = 315.0 / (64.0 * std::f64::consts::PI);
    ((c / 1e34).powf(1.0 / 9.0), (c / 1e-34).powf(1.0 / 9.0))
}

/// The smallest domain or block extent any spacing can resolve, m: h_min over the largest
/// smoothing ratio (a spacing is at most a block's extent).
pub(crate) fn smallest_extent() -> f64 {
    h_range().0 / f64::from(RATIO.1)
}

/// The largest acceleration, m/s^2, the force time-step condition dt <= 0.25 sqrt(h / |a|)
/// (Monaghan 1992) allows at step `dt` and smoothing radius `h`: |a| dt^2 <= h / 16.
pub fn force_limit(h: f32, dt: f32) -> f64 {
    f64::from(h) / (16.0 * f64::from(dt) * f64::from(dt))
}

impl SimulationCfg {
    pub(crate) fn validate(&self, scene: &Scene) -> Checked {
        let c = Section { prefix: "simulation" };
        self.validate_resolution(scene)?;
        c.range("smoothing_ratio", self.smoothing_ratio, RATIO.0, RATIO.1, false)?;
        c.vec3("gravity", self.gravity)?;
        c.positive("speed_of_sound", self.speed_of_sound)?;
        c.range("cfl", self.cfl, 0.0, 1.0, true)?;
        c.range("dt_max", self.dt_max, 0.0, 1.0, true)?;
        c.range("dt_min", self.dt_min, 0.0, 1.0, true)?;
        c.range("restitution", self.restitution, 0.0, 1.0, false)?;
        c.range("artificial_viscosity", self.artificial_viscosity, 0.0, 1.0, false)?;
        c.range("xsph", self.xsph, 0.0, 1.0, false)?;
        c.range("max_density_error", self.max_density_error, 1e-6, 0.1, false)?;
        c.range("max_divergence_error", self.max_divergence_error, 1e-6, 0.1, false)?;
        if !(1..=1000).contains(&self.max_iterations) {
            return Err(c.err("max_iterations", format!("{} is out of range; allowed: 1..=1000", self.max_iterations)));
        }
        if self.min_iterations > self.max_iterations {
            return Err(c.err(
                "min_iterations",
                format!("{} is larger than simulation.max_iterations = {}; allowed: 0..=max_iterations", self.min_iterations, self.max_iterations),
            ));
        }
        if !(1..=2).contains(&self.cells_per_h) {
            return Err(c.err("cells_per_h", format!("{} is out of range; allowed: 1 or 2", self.cells_per_h)));
        }
        if self.backend == Backend::Cpu && self.hashing != Hashing::Gpu {
            return Err(c.err(
                "hashing",
                format!("{:?} hashing hands cell ids to the GPU stages, but simulation.backend is \"cpu\"; use backend \"gpu\" or \"auto\", or hashing \"gpu\"", self.hashing.as_str()),
            ));
        }
        validate_scale(scene)?;
        validate_grid(scene)
    }

    fn validate_resolution(&self, scene: &Scene) -> Checked {
        let c = Section { prefix: "simulation" };
        match (self.spacing, self.particles) {
            (Some(s), Some(n)) => {
                return Err(c.err(
                    "spacing",
                    format!("both simulation.spacing ({}) and simulation.particles ({n}) are given; exactly one is allowed", fmt_f32(s)),
                ))
            }
            (None, None) => {
                return Err(c.err(
                    "particles",
                    "neither simulation.spacing (m) nor simulation.particles (count) is given; exactly one is required",
                ))
            }
            (Some(s), None) => {
                c.positive("spacing", s)?;
                let limit = sample::min_extent(&scene.fluid);
                if s > limit * (1.0 + 1e-4) {
                    let (i, a) = thinnest_block(scene);
                    return Err(c.err(
                        "spacing",
                        format!(
                            "spacing {} m is larger than fluid[{i}]'s extent {} m along {}; it must be at most the smallest block extent",
                            fmt_f32(s),
                            fmt_f32(limit),
                            AXES[a]
                        ),
                    ));
                }
                let n = sample::lattice_count(&scene.fluid, s);
                if n > MAX_PARTICLES {
                    return Err(c.err(
                        "spacing",
                        format!(
                            "spacing {} m gives {} particles; at most {MAX_PARTICLES} are allowed (use a larger spacing)",
                            fmt_f32(s),
                            fmt_magnitude(sample::lattice_count_approx(&scene.fluid, s))
                        ),
                    ));
                }
            }
            (None, Some(n)) => {
                if n == 0 || u64::from(n) > MAX_PARTICLES {
                    return Err(c.err("particles", format!("{n} is out of range; allowed: 1..={MAX_PARTICLES}")));
                }
                if sample::target_spacing(&scene.fluid, u64::from(n)).is_none() {
                    return Err(c.err("particles", format!("cannot find a lattice spacing giving {n} particles in these blocks")));
                }
            }
        }
        let s = scene.spacing();
        let n = scene.particle_count() as u64;
        for (i, k) in sample::per_block_counts(&scene.fluid, s, n).into_iter().enumerate() {
            if k == 0 {
                return Err(c.err(
                    "particles",
                    format!(
                        "simulation.particles = {n} leaves fluid[{i}] without particles (spacing {} m; blocks fill in file \
                         order); ask for more particles or give simulation.spacing",
                        fmt_approx(f64::from(s))
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// (block index, axis) of the smallest block extent.
fn thinnest_block(scene: &Scene) -> (usize, usize) {
    let mut best = (0, 0, f32::INFINITY);
    for (i, b) in scene.fluid.iter().enumerate() {
        for a in 0..3 {
            let e = b.max[a] - b.min[a];
            if e < best.2 {
                best = (i, a, e);
            }
        }
    }
    (best.0, best.1)
}

/// The smoothing radius against the range the kernels can represent.
fn validate_scale(scene: &Scene) -> Checked {
    let (lo, hi) = h_range();
    let h = f64::from(scene.smoothing_radius());
    if h >= lo && h <= hi {
        return Ok(());
    }
    let ratio = scene.simulation.smoothing_ratio;
    let thinnest = sample::min_extent(&scene.fluid);
    // With a particle target the spacing follows the blocks: a block too thin for any spacing
    // to reach h_min is the key to change.
    let field = if scene.simulation.spacing.is_none() && h < lo && f64::from(thinnest * ratio) < lo {
        let (i, a) = thinnest_block(scene);
        return Err(invalid(
            format!("fluid[{i}].max"),
            format!(
                "fluid[{i}] is {} m thick along {}: a lattice spacing of at most that gives a smoothing radius below the \
                 smallest allowed h = {} m (the kernel normalisation 315 / (64 pi h^9) must fit 32-bit floats); tidal works in \
                 metres, so scale the domain and the fluid blocks",
                fmt_f32(thinnest),
                AXES[a],
                fmt_approx(lo)
            ),
        ));
    } else {
        scene.resolution_key()
    };
    let which = if h < lo { "small" } else { "large" };
    Err(invalid(
        field,
        format!(
            "the smoothing radius h = {} m (smoothing_ratio {} x spacing {} m) is too {which}: allowed h is {}..={} m, \
             where the kernel normalisation 315 / (64 pi h^9) fits 32-bit floats; tidal works in metres, so scale the \
             domain and the fluid blocks, or change the resolution",
            fmt_approx(h),
            fmt_f32(ratio),
            fmt_approx(f64::from(scene.spacing())),
            fmt_approx(lo),
            fmt_approx(hi),
        ),
    ))
}

/// The grid's cell count: the domain against the cell edge h / cells_per_h.
fn validate_grid(scene: &Scene) -> Checked {
    let g = scene.grid();
    if g.cells.is_some_and(|c| c <= MAX_CELLS) {
        return Ok(());
    }
    Err(invalid(
        "domain.max",
        format!(
            "the domain {} .. {} needs {} grid cells ({} x {} x {} cells of edge {} m = h / cells_per_h) for this \
             spacing; at most {} are allowed: use a smaller domain, a larger spacing or fewer particles",
            fmt3(scene.domain.min),
            fmt3(scene.domain.max),
            fmt_magnitude(g.approx_cells),
            fmt_magnitude(g.approx_dims[0]),
            fmt_magnitude(g.approx_dims[1]),
            fmt_magnitude(g.approx_dims[2]),
            fmt_approx(f64::from(g.cell)),
            fmt_count(MAX_CELLS),
        ),
    ))
}

/// The keys that set the smallest substep, with the advice for each.
const STEP_KEYS: [(&str, &str); 6] = [
    ("simulation.cfl", "raise simulation.cfl"),
    ("simulation.dt_max", "raise simulation.dt_max"),
    ("simulation.dt_min", "raise simulation.dt_min"),
    ("simulation.speed_of_sound", "lower simulation.speed_of_sound or raise output.fps"),
    ("material.viscosity", "lower material.viscosity"),
    ("output.fps", "raise output.fps (shorter frames need fewer substeps)"),
];

fn step_key<'s>(s: &'s mut Scene, field: &str) -> &'s mut f32 {
    match field {
        "simulation.cfl" => &mut s.simulation.cfl,
        "simulation.dt_max" => &mut s.simulation.dt_max,
        "simulation.dt_min" => &mut s.simulation.dt_min,
        "simulation.speed_of_sound" => &mut s.simulation.speed_of_sound,
        "material.viscosity" => &mut s.material.viscosity,
        _ => &mut s.output.fps,
    }
}

/// The smallest substep a frame can take (s) and the substeps per frame it means: the fixed
/// step, or with the adaptive step its floor min(dt_min, cap) (`sim::setup::step_plan`).
pub fn worst_step(scene: &Scene) -> (f32, u32) {
    let sim = &scene.simulation;
    if !sim.adaptive {
        return scene.time_step();
    }
    let dt = sim.dt_min.min(crate::sim::setup::scene_dt_cap(scene));
    (dt, crate::sim::setup::substeps_for(dt, scene.output.fps))
}

/// Substeps per frame at the smallest step against `MAX_SUBSTEPS` (naming the changed key
/// whose default would cut them most), and gravity against the force condition. Runs after
/// every section is valid on its own (the step reads material and output keys).
pub(crate) fn validate_time_step(scene: &Scene) -> Checked {
    let (dt, substeps) = worst_step(scene);
    let sim = &scene.simulation;
    let h = scene.smoothing_radius();
    if u64::from(substeps) > MAX_SUBSTEPS {
        let mut defaults = scene.clone();
        defaults.simulation = SimulationCfg { adaptive: sim.adaptive, ..SimulationCfg::default() };
        defaults.material = super::Material::default();
        defaults.output = super::OutputCfg::default();
        let keys = STEP_KEYS.iter().filter(|(f, _)| sim.adaptive || *f != "simulation.dt_min");
        // (substeps with the key at its default, key, value, default, advice) of every changed key.
        let changed: Vec<(u32, &str, f32, f32, &str)> = keys
            .filter_map(|&(f, advice)| {
                let (v, d) = (*step_key(&mut scene.clone(), f), *step_key(&mut defaults, f));
                let mut s = scene.clone();
                *step_key(&mut s, f) = d;
                (v != d).then(|| (worst_step(&s).1, f, v, d, advice))
            })
            .collect();
        let culprit = changed.iter().filter(|c| c.0 < substeps).min_by_key(|c| c.0);
        let saturated = substeps == u32::MAX;
        let count = if saturated { format!("more than {}", fmt_count(u64::from(u32::MAX) - 1)) } else { fmt_count(u64::from(substeps)) };
        let rel = if saturated { "<" } else { "=" };
        let from = if sim.adaptive { "min(dt_min, dt_max, cfl h / c, 0.125 h^2 / viscosity), the adaptive step's floor," } else { "min(dt_max, cfl h / c, 0.125 h^2 / viscosity)" };
        let why = format!(
            "a frame of 1/{} s can need {count} substeps (dt {rel} {} s from {from} with h = {} m); at most {} substeps per frame are allowed",
            fmt_f32(scene.output.fps),
            fmt_approx(f64::from(dt)),
            fmt_approx(f64::from(h)),
            fmt_count(MAX_SUBSTEPS)
        );
        let Some(&(n, field, value, default, advice)) = culprit else {
            return Err(invalid(scene.resolution_key(), format!("at this resolution {why}; use fewer particles or a larger spacing")));
        };
        let others: Vec<String> = changed
            .iter()
            .filter(|o| o.1 != field && o.0 < substeps)
            .map(|o| format!("{} = {} (its default {} gives {})", o.1, fmt_f32(o.2), fmt_f32(o.3), fmt_count(u64::from(o.0))))
            .collect();
        let also = if others.is_empty() { String::new() } else { format!("; also shortening the step: {}", others.join(", ")) };
        let why = why.replacen(" can need ", " then can need ", 1);
        return Err(invalid(
            field,
            format!("{}: {why}; {advice} (the default {} gives {}){also}", fmt_f32(value), fmt_f32(default), fmt_count(u64::from(n))),
        ));
    }
    let g = f64::from(super::check::norm(sim.gravity.map(f64::from)) as f32);
    let limit = force_limit(h, dt);
    if g > limit {
        return Err(invalid(
            "simulation.gravity",
            format!(
                "|gravity| = {} m/s^2 is too strong for the time step: with dt = {} s and h = {} m the force condition \
                 dt <= 0.25 sqrt(h / |g|) allows at most {} m/s^2; lower it or shorten the step (simulation.dt_max, simulation.cfl)",
                fmt_approx(g),
                fmt_approx(f64::from(dt)),
                fmt_approx(f64::from(h)),
                fmt_approx(limit)
            ),
        ));
    }
    Ok(())
}
