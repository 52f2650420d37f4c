//! One `tidal render` run: simulate, render and write every frame, reporting progress as
//! events. Runs on a worker thread that owns the GPU; watchers only see the events.

use std::path::PathBuf;
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender};

use crate::driver::{FrameDriver, FrameRequest, FrameResult};
use crate::error::{Result, TidalError};
use crate::gpu::GpuContext;
use crate::output::list::{self, RunEnd};
use crate::output::{FrameData, FrameInfo, FrameName, Image, OutputOptions, Outputs, ParticleFrame, RunStart};
use crate::progress::{Command, Event, FrameStats, Preview, RunInfo, StageStats, Summary};
use crate::render::{Camera, ColorMode, FluidPass, FluidView, FrameView};
use crate::scene::{Pass, Scene};
use crate::sim::SimSetup;

/// What to run: a validated scene (with command-line overrides applied) and its outputs.
pub struct RenderJob {
    pub scene: Scene,
    /// Every output of the run (PNG frames, video, particle caches), checked and locked.
    pub outputs: Outputs,
}

impl RenderJob {
    /// A job for `scene` with the outputs its `[output]` section asks for. Fails, before any
    /// simulation, when an output cannot be written or its folder is taken (see `Outputs`).
    pub fn new(scene: Scene, opts: &OutputOptions) -> Result<RenderJob> {
        let outputs = Outputs::from_scene(&scene, opts)?;
        Ok(RenderJob { scene, outputs })
    }

    /// `<out_root>/<scene>/<pass>`.
    pub fn pass_dir(&self) -> PathBuf {
        list::pass_dir(&self.scene)
    }
}

/// The sphere pass colour mode for a pass; None for the fluid passes.
pub fn color_mode(pass: Pass) -> Option<ColorMode> {
    match pass {
        Pass::Normals => Some(ColorMode::Normals),
        Pass::Surface => Some(ColorMode::Surface),
        Pass::NormalsSigned => Some(ColorMode::NormalsSigned),
        Pass::Fluid | Pass::Depth | Pass::Thickness | Pass::SmoothedDepth | Pass::FluidNormals => None,
    }
}

/// The fluid-pass settings a scene asks for; None for the sphere passes.
pub fn fluid_view(scene: &Scene, spacing: f32) -> Option<FluidView> {
    let pass = FluidPass::from_pass(scene.render.pass)?;
    let m = &scene.material;
    let r = &scene.render;
    Some(FluidView {
        pass,
        smoothing: r.smoothing,
        iterations: r.smoothing_iterations,
        curvature_dt: r.curvature_dt,
        absorption: m.absorption.map(|a| a * m.absorption_strength),
        spacing,
        domain_min: scene.domain.min,
        domain_max: scene.domain.max,
    })
}

/// The frame view (camera, colouring) a scene asks for.
pub fn frame_view(scene: &Scene, spacing: f32) -> Result<FrameView> {
    let (eye, target) = scene.camera.resolved(&scene.domain);
    let d = &scene.domain;
    let extent = (0..3).map(|a| d.max[a] - d.min[a]).fold(0.0f32, f32::max);
    Ok(FrameView {
        camera: Camera::new(eye, target, scene.camera.up, scene.camera.fov_deg, extent),
        mode: color_mode(scene.render.pass).unwrap_or(ColorMode::Normals),
        particle_radius: 0.5 * spacing * scene.render.particle_scale,
        background: scene.render.background,
        fluid: fluid_view(scene, spacing),
    })
}

/// A preview at most `max` pixels wide/high (nearest neighbour), for the TUI.
pub fn preview(image: &Image, max: u32) -> Preview {
    let scale = (image.width.max(image.height) as f32 / max as f32).max(1.0);
    let w = ((image.width as f32 / scale) as u32).max(1);
    let h = ((image.height as f32 / scale) as u32).max(1);
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        let sy = ((y as f32 * scale) as u32).min(image.height - 1);
        for x in 0..w {
            let sx = ((x as f32 * scale) as u32).min(image.width - 1);
            let i = ((sy * image.width + sx) * 4) as usize;
            rgba.extend_from_slice(&image.rgba[i..i + 4]);
        }
    }
    Preview { width: w, height: h, rgba }
}

/// DFSPH's iterations and errors summed over the frames of a run.
#[derive(Default)]
struct SolverRun {
    frames: u32,
    substeps: u64,
    pressure: f64,
    divergence: f64,
    last: Option<crate::progress::SolverStats>,
    pressure_max: u32,
    divergence_max: u32,
}

impl SolverRun {
    fn add(&mut self, s: &crate::progress::SolverStats) {
        self.frames += 1;
        self.substeps += u64::from(s.substeps);
        self.pressure += f64::from(s.pressure_iterations_mean) * f64::from(s.substeps);
        self.divergence += f64::from(s.divergence_iterations_mean) * f64::from(s.substeps);
        self.pressure_max = self.pressure_max.max(s.pressure_iterations_max);
        self.divergence_max = self.divergence_max.max(s.divergence_iterations_max);
        self.last = Some(*s);
    }

    /// The summary's line: the run's mean iterations per substep, largest, and the last errors.
    fn note(&self) -> Option<String> {
        let last = self.last?;
        let n = self.substeps.max(1) as f64;
        let run = crate::progress::SolverStats {
            substeps: self.substeps.min(u64::from(u32::MAX)) as u32,
            pressure_iterations_mean: (self.pressure / n) as f32,
            pressure_iterations_max: self.pressure_max,
            divergence_iterations_mean: (self.divergence / n) as f32,
            divergence_iterations_max: self.divergence_max,
            density_error: last.density_error,
            divergence_error: last.divergence_error,
        };
        Some(format!("{} (over {} substeps; errors of the last)", run.line(), self.substeps))
    }
}

/// A run in progress: the driver, the outputs and what the summary needs.
struct Running<'a, 'c> {
    scene: &'a Scene,
    outputs: &'a mut Outputs,
    driver: FrameDriver<'c>,
    pass_dir: PathBuf,
    events: &'a Sender<Event>,
    start: Instant,
    stats: StageStats,
    last_health: Option<Instant>,
    /// DFSPH's statistics over the run (the summary's solver line).
    solver: SolverRun,
    notes_sent: usize,
    written: u32,
}

impl Running<'_, '_> {
    /// What frame `f` asks of the driver: particle data leaves the GPU only for frames an
    /// output wants it for and, at most once a second, for the health numbers (and on the last
    /// frame).
    fn request(&mut self, f: u32, substeps: u32) -> FrameRequest {
        let frames = self.scene.output.frames;
        let health = self.last_health.is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0) || f + 1 == frames;
        if health {
            self.last_health = Some(Instant::now());
        }
        let state = health || self.outputs.wants_particles(f);
        FrameRequest { frame: f, substeps: if f > 0 { substeps } else { 0 }, image: true, state, more: f + 1 < frames }
    }

    /// Writes a finished frame to every output and reports it.
    fn deliver(&mut self, r: FrameResult) -> Result<()> {
        let f = r.frame;
        let image = r.image.ok_or_else(|| TidalError::Other("internal: a frame came back without its image".into()))?;
        let mut timings = r.timings;
        let sim_time = r.steps as f64 * self.driver.sim.params.dt as f64;
        let health = r.state.as_ref().map(|s| s.health(&self.driver.sim.params));
        let particles = match &r.state {
            Some(state) if self.outputs.wants_particles(f) => Some(particle_frame(state, f, sim_time)),
            _ => None,
        };
        let info = FrameInfo { frame: f, time: sim_time, solver: r.solver };
        if let Some(s) = r.solver {
            self.solver.add(&s);
        }
        self.outputs.frame(&FrameData { info: &info, image: &image, particles: particles.as_ref() })?;
        for t in self.outputs.take_timings() {
            timings.add(&t.name, t.ms, t.clock);
        }
        self.written = f + 1;
        self.stats.record(&timings.0);
        for note in &self.driver.hashing.notes[self.notes_sent..] {
            let _ = self.events.send(Event::Log(note.clone()));
        }
        self.notes_sent = self.driver.hashing.notes.len();
        let path = FrameName::png(f).path_in(&self.pass_dir);
        let _ = self.events.send(Event::FrameWritten { frame: f, path, preview: Some(preview(&image, 160)) });
        let _ = self.events.send(Event::Progress(FrameStats {
            frame: f,
            frames_total: self.scene.output.frames,
            sim_time,
            steps: r.steps,
            elapsed: self.start.elapsed(),
            timings: timings.0,
            health,
            solver: r.solver,
        }));
        Ok(())
    }

    /// Collects the frame in flight and writes it.
    fn drain(&mut self) -> Result<()> {
        for r in self.driver.finish()? {
            self.deliver(r)?;
        }
        Ok(())
    }

    /// Simulates, renders and writes every frame, until the end or a `Stop`; returns whether
    /// it stopped early.
    fn frames(&mut self, commands: &Receiver<Command>, substeps: u32) -> Result<bool> {
        let mut paused = false;
        for f in 0..self.scene.output.frames {
            // Commands: stop after the frame in flight, pause between frames.
            loop {
                let cmd = if paused { Some(commands.recv().unwrap_or(Command::Stop)) } else { commands.try_recv().ok() };
                match cmd {
                    Some(Command::Stop) => {
                        // Stop after the frame in flight: it is collected and written whole.
                        // (Checkpoint hook: the state at the start of frame f belongs here,
                        // recorded with `outputs.record_checkpoint`.)
                        self.drain()?;
                        return Ok(true);
                    }
                    Some(Command::Pause) => {
                        paused = true;
                        self.drain()?;
                    }
                    Some(Command::Resume) => paused = false,
                    None => break,
                }
            }
            let req = self.request(f, substeps);
            for r in self.driver.submit(req)? {
                self.deliver(r)?;
            }
        }
        self.drain()?;
        Ok(false)
    }
}

/// What a run is, for the `Started` event.
fn run_info(ctx: &GpuContext, scene: &Scene, setup: &SimSetup, pass_dir: PathBuf) -> RunInfo {
    RunInfo {
        scene: scene.name.clone(),
        adapter: ctx.info.name.clone(),
        backend: format!("{:?}", ctx.info.backend),
        particles: setup.params.num_particles,
        width: scene.render.width,
        height: scene.render.height,
        pass: scene.render.pass.as_str().to_string(),
        out_dir: pass_dir,
        frames: scene.output.frames,
        fps: scene.output.fps,
        substeps: setup.substeps,
        dt: setup.params.dt,
        hashing: scene.simulation.hashing.as_str().into(),
    }
}

/// Runs the job to the end (or until `Stop`), sending events; returns the summary.
pub fn run(ctx: &GpuContext, mut job: RenderJob, events: &Sender<Event>, commands: &Receiver<Command>) -> Result<Summary> {
    let start = Instant::now();
    let pass_dir = job.pass_dir();
    let scene = &job.scene;
    let setup = SimSetup::from_scene(scene, ctx.max_binding())?;
    let view = frame_view(scene, setup.spacing)?;
    let frames = scene.output.frames;
    let _ = events.send(Event::Started(run_info(ctx, scene, &setup, pass_dir.clone())));
    let outputs = &mut job.outputs;
    let driver = match FrameDriver::new(ctx, &setup, view, scene.render.width, scene.render.height, scene.simulation.hashing) {
        Ok(d) => d,
        Err(e) => {
            let _ = outputs.finish(RunEnd::Failed);
            return Err(e);
        }
    };
    if let Err(e) = outputs.begin(&RunStart { scene, first_frame: 0, frames, adapter: &ctx.info.name }) {
        let _ = outputs.finish(RunEnd::Failed);
        return Err(e);
    }
    let mut r = Running {
        scene,
        outputs,
        driver,
        pass_dir: pass_dir.clone(),
        events,
        start,
        stats: StageStats::default(),
        last_health: None,
        notes_sent: 0,
        solver: SolverRun::default(),
        written: 0,
    };
    let result = r.frames(commands, setup.substeps);
    let mut notes = r.driver.hashing.notes.clone();
    notes.extend(r.solver.note());
    notes.extend(r.driver.hashing.overlap_note());
    let (written, stats) = (r.written, std::mem::take(&mut r.stats));
    // Finish every output even after an error, so frames already written stay whole.
    // (Checkpoint hook: the final checkpoint of a stopped run is written before this.)
    let end = match &result {
        Err(_) => RunEnd::Failed,
        Ok(true) => RunEnd::Stopped,
        Ok(false) => RunEnd::Finished,
    };
    let (finished, output_notes) = job.outputs.finish(end);
    notes.extend(output_notes);
    let stopped = result?;
    finished?;
    Ok(Summary {
        frames_written: written,
        frames_total: frames,
        out_dir: pass_dir,
        elapsed: start.elapsed(),
        stopped_early: stopped,
        timings: stats.means(),
        notes,
    })
}

/// Converts a read-back GPU state into an exported frame (current buffer order, with ids).
pub fn particle_frame(state: &crate::sim::GpuState, frame: u32, time: f64) -> ParticleFrame {
    ParticleFrame {
        frame,
        time,
        id: state.ids.clone(),
        pos: state.pos.iter().map(|p| [p[0], p[1], p[2]]).collect(),
        vel: state.vel.iter().map(|v| [v[0], v[1], v[2]]).collect(),
        density: state.dens.iter().map(|d| d[0]).collect(),
        pressure: state.dens.iter().map(|d| d[1]).collect(),
        normal: state.normal.iter().map(|n| [n[0], n[1], n[2]]).collect(),
        class: state.normal.iter().map(|n| n[3] as u8).collect(),
    }
}
