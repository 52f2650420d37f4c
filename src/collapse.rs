//! Collapse detection: a run whose particles pile up (most of them onto a few points, or the
//! bulk compressed far beyond the rest density) writes garbage frames with exit 0 unless
//! something looks. Each health readback is assessed here; the TUI and the summary flag a
//! suspect state, and two collapsed readbacks in a row stop the run with exit 1.
//!
//! Measures: `occupancy`, the distinct cells of edge `2 s` (s the lattice spacing) occupied,
//! times 8, per particle: a fluid near rest density was sampled at one particle per `s^3`, so it
//! fills about one such cell per 8 particles (more at a ragged surface); particles piled onto a
//! few points fill far fewer. (Cells of edge `s` would be fragile: a lattice lying on the cell
//! boundaries loses half its cells per axis to sub-spacing jitter.) And the largest and median
//! density over the rest density (a weakly compressible fluid stays within a few percent).

use std::collections::HashSet;

use crate::error::{Result, TidalError};
use crate::progress::{CollapseLevel, CollapseStats};

/// Suspect below this occupancy (four times the particles per occupied cell of rest)...
pub const SUSPECT_OCCUPANCY: f32 = 0.25;
/// ...or when some particle is this many times the rest density...
pub const SUSPECT_MAX_DENSITY: f32 = 3.0;
/// ...or the median particle is compressed by more than this.
pub const SUSPECT_MEDIAN_DENSITY: f32 = 1.2;
/// Collapsed: ten times the particles per occupied cell of rest...
pub const COLLAPSED_OCCUPANCY: f32 = 0.1;
/// ...or the median particle at three times the rest density.
pub const COLLAPSED_MEDIAN_DENSITY: f32 = 3.0;
/// Collapsed readbacks in a row that stop the run.
pub const STRIKES: u32 = 2;

/// The keys that usually cause a WCSPH collapse, for the messages.
pub const USUAL_KEYS: &str = "simulation.speed_of_sound (too low for the flow: keep it at least 10x the largest speed), \
material.surface_tension or material.viscosity (too strong for the time step), simulation.gravity, or \
simulation.dt_max / simulation.cfl (too large)";

/// The same for DFSPH, which has no speed of sound: its solves must converge instead.
pub const USUAL_KEYS_DFSPH: &str = "material.surface_tension or material.viscosity (too strong for the time step), \
simulation.gravity, simulation.dt_max / simulation.cfl (too large), or simulation.max_iterations (too few for the solves \
to converge: the summary's dfsph line shows how many they used)";

/// Assesses positions (m) and `(rho, p)` of one readback, for a lattice spacing `spacing` (m)
/// and rest density `rest` (kg/m^3).
pub fn assess(pos: &[[f32; 4]], dens: &[[f32; 2]], spacing: f32, rest: f32) -> CollapseStats {
    let n = pos.len();
    if n == 0 || spacing <= 0.0 || rest <= 0.0 {
        return CollapseStats { occupancy: 1.0, max_density: 1.0, median_density: 1.0, ..Default::default() };
    }
    let inv = 0.5 / spacing as f64;
    let cells: HashSet<[i64; 3]> =
        pos.iter().map(|p| [(p[0] as f64 * inv).floor() as i64, (p[1] as f64 * inv).floor() as i64, (p[2] as f64 * inv).floor() as i64]).collect();
    let occupancy = 8.0 * cells.len() as f32 / n as f32;
    let mut rho: Vec<f32> = dens.iter().map(|d| d[0] / rest).filter(|r| r.is_finite()).collect();
    let max_density = rho.iter().copied().fold(0.0f32, f32::max);
    let median_density = if rho.is_empty() {
        0.0
    } else {
        let mid = rho.len() / 2;
        *rho.select_nth_unstable_by(mid, f32::total_cmp).1
    };
    let mut s = CollapseStats { occupancy, cells: cells.len() as u64, particles: n as u64, max_density, median_density, ..Default::default() };
    let collapsed = occupancy < COLLAPSED_OCCUPANCY || median_density > COLLAPSED_MEDIAN_DENSITY;
    let suspect = occupancy < SUSPECT_OCCUPANCY || max_density > SUSPECT_MAX_DENSITY || median_density > SUSPECT_MEDIAN_DENSITY;
    s.level = if collapsed { CollapseLevel::Collapsed } else if suspect { CollapseLevel::Suspect } else { CollapseLevel::Healthy };
    s
}

/// What a stats line says: `1500 particles in 144 cells (occupancy 0.10), density max 9.9x / median 6.6x rest`.
pub fn describe(s: &CollapseStats) -> String {
    format!(
        "{} particles in {} cells of twice the lattice spacing (occupancy {:.2}; 1 or more for a healthy fluid), density max {:.1}x / median {:.2}x the rest density",
        s.particles, s.cells, s.occupancy, s.max_density, s.median_density
    )
}

/// Follows the assessments of one run: remembers the first suspect frame for the summary and
/// fails after `STRIKES` collapsed readbacks in a row.
#[derive(Clone, Debug, Default)]
pub struct Watch {
    strikes: u32,
    /// The run uses DFSPH (the messages name its keys, `USUAL_KEYS_DFSPH`).
    pub dfsph: bool,
    /// The first frame flagged, and what was seen.
    pub flagged: Option<(u32, String)>,
}

impl Watch {
    /// A watch whose messages name the keys of `dfsph` (else WCSPH's).
    pub fn new(dfsph: bool) -> Watch {
        Watch { dfsph, ..Default::default() }
    }

    fn keys(&self) -> &'static str {
        if self.dfsph {
            USUAL_KEYS_DFSPH
        } else {
            USUAL_KEYS
        }
    }

    pub fn observe(&mut self, frame: u32, s: &CollapseStats) -> Result<()> {
        if s.level != CollapseLevel::Healthy && self.flagged.is_none() {
            self.flagged = Some((frame, describe(s)));
        }
        if s.level != CollapseLevel::Collapsed {
            self.strikes = 0;
            return Ok(());
        }
        self.strikes += 1;
        if self.strikes < STRIKES {
            return Ok(());
        }
        let what = if s.occupancy < COLLAPSED_OCCUPANCY { "piled onto a few points" } else { "compressed far beyond the rest density" };
        Err(TidalError::Other(format!(
            "frame {frame}: the particles collapsed ({what}): {}, at {STRIKES} readbacks in a row; the frames after this \
             would be garbage, so the run stops (frames before {frame} are whole). This usually comes from {}",
            describe(s),
            self.keys()
        )))
    }

    /// The summary line when some readback was flagged.
    pub fn note(&self) -> Option<String> {
        self.flagged.as_ref().map(|(f, d)| format!("health: particles crowded from frame {f} ({d}); check {}", self.keys()))
    }
}

/// Mach number above which a start-up warning is given: weakly compressible SPH keeps density
/// errors near Mach^2 (Monaghan 1994, Becker & Teschner 2007 aim at Mach 0.1, 1%); the built-in
/// scenes run near 0.15 (2%), so 0.3 (9%) is well beyond any intended setup.
pub const MACH_WARNING: f32 = 0.3;

/// A start-up warning when the scene's flow can outrun its speed of sound: the largest speed is
/// estimated as the fastest block's initial speed plus free fall over the domain's extent along
/// gravity, `sqrt(2 |g| H)`; `dt` (s) and `h` (m) give the particle CFL number it implies.
/// WCSPH only: DFSPH has no speed of sound.
pub fn compressibility_warning(scene: &crate::scene::Scene, dt: f32, h: f32) -> Option<String> {
    let sim = &scene.simulation;
    if sim.solver != crate::scene::Solver::Wcsph {
        return None;
    }
    let g = sim.gravity;
    let gl = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    let d = &scene.domain;
    let height: f32 = if gl > 0.0 { (0..3).map(|a| g[a].abs() / gl * (d.max[a] - d.min[a])).sum() } else { 0.0 };
    let v0 = scene.fluid.iter().map(|b| (b.velocity[0].powi(2) + b.velocity[1].powi(2) + b.velocity[2].powi(2)).sqrt()).fold(0.0f32, f32::max);
    let v = v0 + (2.0 * gl * height).sqrt();
    let c = sim.speed_of_sound;
    let mach = v / c;
    if mach.is_nan() || mach <= MACH_WARNING || !v.is_finite() {
        return None;
    }
    let cfl = v * dt / h;
    Some(format!(
        "warning: simulation.speed_of_sound = {c} m/s is low for this scene: particles can reach about {v:.3} m/s (initial \
         velocity {v0:.3} m/s plus free fall over the domain's {height:.3} m along gravity), Mach {mach:.2}, so densities \
         may deviate about {:.0}% from rest (weakly compressible SPH wants Mach <= 0.1) and a particle moves {cfl:.2} h per \
         substep; expect compression or a collapse. Raise simulation.speed_of_sound to at least {:.3} m/s (Mach 0.1; the time \
         step shrinks with it)",
        100.0 * mach * mach,
        10.0 * v
    ))
}
