//! What a simulated second costs (`tidal bench dambreak`): the `dam_break` built-in run for a
//! fixed simulated time with each solver, reporting wall seconds per simulated second,
//! substeps, and the average density error the solver held (mean over interior particles and
//! frames, `GpuState::health`).

use serde::Serialize;

use super::runner::simulate;
use crate::chart::{Axis, BarChart};
use crate::error::Result;
use crate::gpu::GpuContext;
use crate::scene::Scene;

/// One solver's run.
#[derive(Clone, Debug, Serialize)]
pub struct CostRow {
    /// The `--set` overrides that distinguish this run (solver, speed of sound, ...).
    pub label: String,
    pub particles: u32,
    pub simulated_s: f64,
    pub wall_s: f64,
    pub wall_per_simulated_s: f64,
    pub substeps: u64,
    /// DFSPH: mean constant-density and divergence iterations per substep (0 for WCSPH).
    pub pressure_iterations_mean: f64,
    pub divergence_iterations_mean: f64,
    /// Mean over frames of the mean |rho - rho0| / rho0 of interior particles.
    pub density_error_mean: f64,
    /// Largest per-frame mean density error.
    pub density_error_max: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct CostReport {
    pub device: String,
    pub rows: Vec<CostRow>,
}

/// Runs the dam break once per entry of `runs` (each a list of `--set` overrides).
pub fn run(ctx: &GpuContext, particles: u32, seconds: f64, runs: &[Vec<String>], progress: &mut dyn FnMut(&str)) -> Result<CostReport> {
    let src = Scene::builtin_source("dam_break").unwrap_or_default();
    let mut rows = Vec::new();
    for sets in runs {
        let label = if sets.is_empty() { "scene defaults".to_string() } else { sets.join(" ") };
        progress(&label);
        // The solver's cost: spray, foam and bubbles (drawn, not felt by the fluid) off, unless asked for.
        let mut all = vec!["diffuse.enabled=false".to_string()];
        all.extend(sets.iter().cloned());
        all.push(format!("simulation.particles={particles}"));
        let scene = Scene::from_toml_str(src, "bench:dambreak", &all)?;
        let frames = (seconds * f64::from(scene.output.fps)).round().max(1.0) as u32 + 1;
        let (mut sum, mut max, mut n) = (0.0f64, 0.0f64, 0u32);
        let info = simulate(ctx, &scene, frames, |f, _, info, st| {
            if f > 0 {
                let e = f64::from(st.health(&info.params, info.params.dt).density_err_mean);
                sum += e;
                max = max.max(e);
                n += 1;
            }
            Ok(())
        })?;
        let simulated = f64::from(frames - 1) / f64::from(info.fps);
        rows.push(CostRow {
            label,
            particles: info.particles,
            simulated_s: simulated,
            wall_s: info.sim_wall_s,
            wall_per_simulated_s: info.sim_wall_s / simulated,
            substeps: info.substeps,
            pressure_iterations_mean: info.pressure_iterations_mean(),
            divergence_iterations_mean: info.divergence_iterations as f64 / info.substeps.max(1) as f64,
            density_error_mean: sum / f64::from(n.max(1)),
            density_error_max: max,
        });
    }
    Ok(CostReport { device: ctx.info.name.clone(), rows })
}

pub fn table(r: &CostReport) -> String {
    let mut s = format!("dam_break on {}: wall time per simulated second\n", r.device);
    s += &format!(
        "{:<44} {:>9} {:>8} {:>9} {:>10} {:>9} {:>11} {:>11} {:>11}\n",
        "run", "particles", "sim s", "wall s", "wall/sim s", "substeps", "p iter/step", "div iter", "rho err"
    );
    for row in &r.rows {
        s += &format!(
            "{:<44} {:>9} {:>8.3} {:>9.2} {:>10.2} {:>9} {:>11.2} {:>11.2} {:>10.3}%\n",
            row.label,
            row.particles,
            row.simulated_s,
            row.wall_s,
            row.wall_per_simulated_s,
            row.substeps,
            row.pressure_iterations_mean,
            row.divergence_iterations_mean,
            100.0 * row.density_error_mean
        );
    }
    s
}

pub fn chart(r: &CostReport) -> Result<image::RgbImage> {
    let cats: Vec<String> = r.rows.iter().map(|row| row.label.clone()).collect();
    BarChart::horizontal("dam_break: wall seconds per simulated second", Axis::linear("wall s / simulated s").from_zero(), cats)
        .subtitle(format!("{}, {} particles", r.device, r.rows.first().map(|x| x.particles).unwrap_or(0)))
        .group("wall / simulated s", r.rows.iter().map(|x| x.wall_per_simulated_s).collect())
        .value_labels("")
        .render(960, 120 + 60 * r.rows.len() as u32)
}
