//! Runs a scene frame by frame for a validation case and hands each frame's state to a
//! measurement: the same simulation (`Simulation`, on the backend the scene selects) that
//! `tidal render` steps, without rendering.

use std::time::Instant;

use crate::error::Result;
use crate::gpu::types::SimParams;
use crate::gpu::GpuContext;
use crate::scene::Scene;
use crate::sim::{GpuState, SimSetup, Simulation};

/// What a case needs to know about the run besides the states.
#[derive(Clone, Debug)]
pub struct RunInfo {
    pub params: SimParams,
    /// Lattice spacing, m.
    pub spacing: f32,
    pub fps: f32,
    /// Particles simulated.
    pub particles: u32,
    /// Substeps taken over the whole run.
    pub substeps: u64,
    /// Wall time of the simulation alone (readbacks and measurements excluded), s.
    pub sim_wall_s: f64,
    /// DFSPH: constant-density and divergence iterations summed over the substeps (0 for WCSPH).
    pub pressure_iterations: u64,
    pub divergence_iterations: u64,
    /// DFSPH's boundary particles (position, face bits in w; `SimSetup::boundary`), empty for
    /// WCSPH's continuum walls: what a wall gauge is measured on.
    pub boundary: Vec<[f32; 4]>,
    /// WCSPH's continuum-wall table (`SimSetup::table`).
    pub table: [[f32; 4]; crate::gpu::types::WALL_TABLE_LEN],
}

impl RunInfo {
    /// Mean constant-density iterations per substep (0 for WCSPH).
    pub fn pressure_iterations_mean(&self) -> f64 {
        self.pressure_iterations as f64 / self.substeps.max(1) as f64
    }
}

/// Simulates `frames` frames of `scene` (frame 0 is the initial state) and calls
/// `measure(frame, t, info, state)` for every frame, `t` in s.
pub fn simulate(
    ctx: &GpuContext,
    scene: &Scene,
    frames: u32,
    mut measure: impl FnMut(u32, f64, &RunInfo, &GpuState) -> Result<()>,
) -> Result<RunInfo> {
    let setup = SimSetup::from_scene(scene, ctx.limits.max_storage_buffer_binding_size)?;
    let mut sim = Simulation::new(ctx, &setup)?;
    let mut info = RunInfo {
        params: setup.params,
        spacing: setup.spacing,
        fps: scene.output.fps,
        particles: setup.params.num_particles,
        substeps: 0,
        sim_wall_s: 0.0,
        pressure_iterations: 0,
        divergence_iterations: 0,
        boundary: setup.boundary.clone(),
        table: setup.table,
    };
    for frame in 0..frames {
        if frame > 0 {
            let t0 = Instant::now();
            let first = sim.steps;
            // One frame with the scene's time step plan (adaptive by default): it ends at f / fps.
            sim.advance_frame(ctx)?;
            info.sim_wall_s += t0.elapsed().as_secs_f64();
            if let Some(s) = sim.take_solver_stats() {
                info.pressure_iterations += (f64::from(s.pressure_iterations_mean) * f64::from(s.substeps)).round() as u64;
                info.divergence_iterations += (f64::from(s.divergence_iterations_mean) * f64::from(s.substeps)).round() as u64;
            }
            sim.check_flags(ctx, frame, first)?;
            info.substeps = sim.steps;
        }
        let state = sim.read_state(ctx)?;
        measure(frame, f64::from(frame) / f64::from(scene.output.fps), &info, &state)?;
    }
    Ok(info)
}
