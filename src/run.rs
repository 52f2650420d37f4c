//! One `tidal render` run: simulate (or load from a particle cache), render and write every
//! frame of its range, reporting progress as events. Runs on a worker thread that owns the GPU;
//! watchers only see the events. Each frame's camera comes from the frame's time.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender};

use crate::checkpoint::{self, Policy, Schedule};
use crate::driver::{FrameDriver, FrameRequest, FrameResult};
use crate::error::{Result, TidalError};
use crate::frame_source::{state_of, FramePlan, FrameRange, FrameSource, ReadAhead};
use crate::gpu::GpuContext;
use crate::output::list::{self, RunEnd};
use crate::output::{FrameData, FrameInfo, FrameName, Image, OutputOptions, Outputs, ParticleFrame, RunStart};
use crate::progress::{Clock, Command, Event, FrameStats, Preview, RunInfo, StageStats, StepSummary, Summary};
use crate::render::{scene_camera, ColorMode, FluidPass, FluidView, FrameView};
use crate::scene::{frame_time, Hashing, Pass, Scene};
use crate::sim::{GpuState, SimSetup};

/// What to run: a validated scene (with command-line overrides applied), its outputs, and which
/// frames it renders from where.
pub struct RenderJob {
    pub scene: Scene,
    /// Every output of the run (PNG frames, video, particle caches), checked and locked.
    pub outputs: Outputs,
    /// When to write checkpoints (`--checkpoint-every`), and whether to continue from the last one.
    pub checkpoints: Policy,
    pub resume: bool,
    pub plan: FramePlan,
}

impl RenderJob {
    /// A job that simulates and writes every frame of `scene`, with the outputs its `[output]`
    /// section asks for. Fails, before any simulation, when an output cannot be written or its
    /// folder is taken (see `Outputs`).
    pub fn new(scene: Scene, opts: &OutputOptions) -> Result<RenderJob> {
        RenderJob::planned(scene, opts, None, None)
    }

    /// A job for `range` of the clip (all of it when None), simulated, or loaded from the
    /// particle cache `from` (`tidal render --from DIR`). A cache run checks that `scene` is the
    /// one the cache was simulated from, and its clip is the cache's: every cached frame, at the
    /// cache's rate (see `output::cache`).
    pub fn planned(mut scene: Scene, opts: &OutputOptions, from: Option<&Path>, range: Option<&FrameRange>) -> Result<RenderJob> {
        let plan = match from {
            None => {
                let total = scene.output.frames;
                let range = FrameRange::resolve(range, total, &format!("output.frames = {total}"))?;
                FramePlan { source: FrameSource::Simulate, range }
            }
            Some(dir) => {
                let plan = FramePlan::from_cache(dir, range)?;
                if let FrameSource::Cache { cache, .. } = &plan.source {
                    cache.check_scene(&scene)?;
                    scene.output.fps = cache.clip_fps();
                    scene.output.frames = cache.clip_total();
                    let same = |a: &Path, b: &Path| a.canonicalize().ok().zip(b.canonicalize().ok()).is_some_and(|(x, y)| x == y);
                    if scene.output.export.iter().any(|f| f.is_particles()) && same(&list::particles_dir(&scene), dir) {
                        return Err(TidalError::Usage(format!(
                            "--from {}: --export would write particle caches into the cache being read; give another --out",
                            dir.display()
                        )));
                    }
                }
                plan
            }
        };
        let outputs = Outputs::from_scene(&scene, opts)?;
        Ok(RenderJob { scene, outputs, plan, checkpoints: Policy::default(), resume: false })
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
        anisotropic: r.anisotropic,
    })
}

/// The frame view (camera, colouring) a scene asks for, with the camera of time 0 (a run sets
/// each frame's camera from its time: `scene_camera`).
pub fn frame_view(scene: &Scene, spacing: f32) -> Result<FrameView> {
    Ok(FrameView {
        camera: scene_camera(scene, 0.0),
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

/// A run in progress: the driver, the outputs and what the summary needs.
struct Running<'a, 'c> {
    ctx: &'c GpuContext,
    scene: &'a Scene,
    outputs: &'a mut Outputs,
    driver: FrameDriver<'c>,
    pass_dir: PathBuf,
    events: &'a Sender<Event>,
    start: Instant,
    stats: StageStats,
    last_health: Option<Instant>,
    /// DFSPH's statistics over the run (the summary's solver line).
    solver: crate::progress::SolverTotals,
    notes_sent: usize,
    written: u32,
    /// Lattice spacing (m) and the collapse watch over the health readbacks.
    spacing: f32,
    collapse: crate::collapse::Watch,
    /// The first frame this run simulates (0, or the resumed checkpoint's).
    first: u32,
    /// The checkpoint folder and schedule, when checkpoints are on.
    checkpoints: Option<(PathBuf, Schedule)>,
    /// The summary's diffuse line, from the last state read back (`[diffuse]` on).
    diffuse_note: Option<String>,
    /// The first frame of the range, and one past its last.
    range_start: u32,
    end: u32,
    step: StepSummary,
}

/// A frame loaded from a cache, kept on the host until its image is back.
struct Loaded {
    particles: ParticleFrame,
    state: GpuState,
    /// Reading and uploading it, ms.
    read_ms: f64,
    /// The moving obstacles' poses the cache recorded for it.
    bodies: Vec<crate::output::BodyPose>,
}

impl Running<'_, '_> {
    /// What frame `f` asks of the driver: particle data leaves the GPU only for frames an
    /// output wants it for and, at most once a second, for the health numbers (and on the last
    /// frame).
    fn request(&mut self, f: u32) -> FrameRequest {
        let health = self.last_health.is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0) || f + 1 == self.end;
        if health {
            self.last_health = Some(Instant::now());
        }
        let state = health || self.outputs.wants_particles(f);
        // Every frame after the first runs its whole plan: the controller ends it at f / fps.
        FrameRequest { frame: f, substeps: if f > 0 { u32::MAX } else { 0 }, image: true, state, more: f + 1 < self.end }
    }

    /// Writes a finished frame to every output and reports it; `loaded` is its cached state.
    fn deliver(&mut self, r: FrameResult, loaded: Option<Loaded>) -> Result<()> {
        let f = r.frame;
        let image = r.image.ok_or_else(|| TidalError::Other("internal: a frame came back without its image".into()))?;
        let mut timings = r.timings;
        let bodies = match &loaded {
            Some(l) => l.bodies.clone(),
            None => r.bodies.clone(),
        };
        let (sim_time, health, particles) = match loaded {
            Some(l) => {
                timings.add("cache-read", l.read_ms, Clock::Host);
                let health = Some(l.state.health(&self.driver.sim.params, self.driver.sim.params.dt));
                (l.particles.time, health, self.outputs.wants_particles(f).then_some(l.particles))
            }
            None => {
                // Frame f ends exactly at f / fps (the controller shortens its last substep).
                let sim_time = f64::from(f) / f64::from(self.scene.output.fps);
                let dt = r.step.map_or(self.driver.sim.params.dt, |s| s.dt_last);
                let mut health = r.state.as_ref().map(|s| s.health(&self.driver.sim.params, dt));
                if let Some(s) = &r.step {
                    self.step.record(s);
                }
                self.watch_collapse(f, r.state.as_ref(), r.steps, sim_time, &mut health)?;
                if let Some(d) = r.state.as_ref().and_then(|s| s.diffuse.as_ref()) {
                    self.diffuse_note = Some(crate::cpu::diffuse::summary(d, self.scene.diffuse.max_particles, f));
                }
                let particles = match &r.state {
                    Some(state) if self.outputs.wants_particles(f) => Some(particle_frame(state, f, sim_time)),
                    _ => None,
                };
                (sim_time, health, particles)
            }
        };
        let info = FrameInfo { frame: f, time: sim_time, solver: r.solver, bodies };
        if let Some(s) = r.solver {
            self.solver.add(&s);
        }
        self.outputs.frame(&FrameData { info: &info, image: &image, particles: particles.as_ref() })?;
        for t in self.outputs.take_timings() {
            timings.add(&t.name, t.ms, t.clock);
        }
        self.written += 1;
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
            step: r.step,
            solver: r.solver,
        }));
        Ok(())
    }

    /// Writes the checkpoint of the state at the start of frame `f` (all earlier substeps are
    /// queued; the readback waits for them), records it in the manifests and prunes old ones.
    fn checkpoint(&mut self, f: u32) -> Result<Option<PathBuf>> {
        let Some((dir, sched)) = self.checkpoints.as_mut() else { return Ok(None) };
        let sim = &self.driver.sim;
        let sections = sim.save_state(self.ctx)?;
        let meta = checkpoint::Meta {
            scene: self.scene,
            particles: sim.initial_particles,
            device: &self.ctx.info.name,
            engine: sim.engine_name(),
            frame: f,
            steps: sim.steps,
            time: f64::from(f) / f64::from(self.scene.output.fps),
        };
        let path = checkpoint::write(dir, &meta, &sections)?;
        self.outputs.record_checkpoint(crate::output::manifest::Checkpoint { frame: f, path: path.clone() })?;
        // A piece of a run (--frame-range) keeps them all: other pieces may start from them.
        if !sched.policy.keep && self.range_start == 0 {
            checkpoint::prune(dir, self.outputs.recorded())?;
        }
        sched.written(f);
        Ok(Some(path))
    }

    /// Adds the collapse assessment of a simulated frame's state to its health; a clearly
    /// broken run reports the frame and stops with the collapse error.
    fn watch_collapse(&mut self, f: u32, state: Option<&GpuState>, steps: u64, sim_time: f64, health: &mut Option<crate::progress::Health>) -> Result<()> {
        let (Some(h), Some(s)) = (health.as_mut(), state) else { return Ok(()) };
        let c = crate::collapse::assess(&s.pos, &s.dens, self.spacing, self.driver.sim.params.rest_density);
        let verdict = self.collapse.observe(f, &c);
        h.collapse = Some(c);
        if let Err(e) = verdict {
            let _ = self.events.send(Event::Progress(FrameStats {
                frame: f,
                frames_total: self.scene.output.frames,
                sim_time,
                steps,
                elapsed: self.start.elapsed(),
                timings: Vec::new(),
                health: health.clone(),
                step: None,
                solver: None,
            }));
            return Err(e);
        }
        Ok(())
    }

    /// Collects the frame in flight and writes it (frames before the range are dropped).
    fn drain(&mut self, loaded: &mut Vec<(u32, Loaded)>) -> Result<()> {
        for r in self.driver.finish()? {
            self.deliver_one(r, loaded)?;
        }
        Ok(())
    }

    fn deliver_one(&mut self, r: FrameResult, loaded: &mut Vec<(u32, Loaded)>) -> Result<()> {
        if r.image.is_none() {
            return Ok(());
        }
        let l = loaded.iter().position(|(f, _)| *f == r.frame).map(|i| loaded.remove(i).1);
        self.deliver(r, l)
    }

    /// Handles the commands waiting before frame `f`: stop after the frame in flight (and
    /// checkpoint the state at the start of `f`), pause. Returns true to stop.
    fn commands(&mut self, f: u32, commands: &Receiver<Command>, paused: &mut bool, loaded: &mut Vec<(u32, Loaded)>) -> Result<bool> {
        loop {
            let cmd = if *paused { Some(commands.recv().unwrap_or(Command::Stop)) } else { commands.try_recv().ok() };
            match cmd {
                Some(Command::Stop) => {
                    // Stop after the frame in flight: it is collected and written whole,
                    // and the state at the start of frame f is checkpointed.
                    self.drain(loaded)?;
                    if let Some(p) = self.checkpoint(f)? {
                        let _ = self.events.send(Event::Log(format!("checkpoint: frame {f} in {} (--resume continues from it)", p.display())));
                    }
                    return Ok(true);
                }
                Some(Command::Pause) => {
                    *paused = true;
                    self.drain(loaded)?;
                }
                Some(Command::Resume) => *paused = false,
                None => return Ok(false),
            }
        }
    }

    /// Simulates from `first` (0, a resumed checkpoint's frame, or the checkpoint a --frame-range
    /// starts from) and renders and writes the frames of `range`, until the end or a
    /// `Stop`; returns whether it stopped early. Frames before the range go through the same
    /// steps (and the same driver calls) as in a whole run, without being read back or written.
    fn simulate(&mut self, commands: &Receiver<Command>, range: std::ops::Range<u32>) -> Result<bool> {
        let mut paused = false;
        let mut none = Vec::new();
        let fps = self.scene.output.fps;
        if range.start > self.first {
            let _ = self.events.send(Event::Log(format!(
                "simulating frames {}..{} before --frame-range {}..{} (not written)",
                self.first, range.start, range.start, range.end
            )));
        }
        for f in self.first..range.end {
            if self.commands(f, commands, &mut paused, &mut none)? {
                return Ok(true);
            }
            if self.checkpoints.as_ref().is_some_and(|(_, s)| s.due(f)) {
                self.checkpoint(f)?;
            }
            self.driver.view.camera = scene_camera(self.scene, frame_time(f, fps));
            let mut req = self.request(f);
            if f < range.start {
                req.image = false;
                req.state = false;
            }
            for r in self.driver.submit(req)? {
                self.deliver_one(r, &mut none)?;
            }
        }
        self.drain(&mut none)?;
        Ok(false)
    }

    /// Loads, renders and writes every frame of a particle cache, until the end or a `Stop`.
    fn render_cache(&mut self, commands: &Receiver<Command>, cache_fps: f32, frames: &[crate::output::cache::CachedFrame]) -> Result<bool> {
        let ctx = self.ctx;
        let mut paused = false;
        let mut loaded: Vec<(u32, Loaded)> = Vec::new();
        let mut reader = ReadAhead::start(frames.to_vec())?;
        let n = self.driver.sim.num_particles() as usize;
        for cf in frames {
            if self.commands(cf.clip_frame, commands, &mut paused, &mut loaded)? {
                return Ok(true);
            }
            let t0 = Instant::now();
            let particles = reader.next_frame()?;
            // With emitters or drains each cached frame has its own count, up to the capacity.
            let varying = self.driver.sim.flow.is_some() && particles.pos.len() <= self.driver.sim.capacity as usize;
            if particles.pos.len() != n && !varying {
                return Err(TidalError::Other(format!(
                    "{}: {} particles, but the scene has {n}",
                    cf.ply.display(),
                    particles.pos.len()
                )));
            }
            let state = state_of(&particles);
            self.driver.sim.load_state(ctx, &state)?;
            let read_ms = t0.elapsed().as_secs_f64() * 1e3;
            self.driver.view.camera = scene_camera(self.scene, frame_time(cf.sim_frame, cache_fps));
            self.driver.sim.set_poses(ctx, &cf.bodies);
            let f = cf.clip_frame;
            let req = FrameRequest { frame: f, substeps: 0, image: true, state: false, more: f + 1 < self.end };
            loaded.push((f, Loaded { particles, state, read_ms, bodies: cf.bodies.clone() }));
            for r in self.driver.submit(req)? {
                self.deliver_one(r, &mut loaded)?;
            }
        }
        self.drain(&mut loaded)?;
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

/// The time step plan, for the log.
fn step_line(setup: &SimSetup) -> String {
    let c = &setup.step;
    if c.adaptive != 0 {
        format!(
            "time step: adaptive, dt = cfl {} x spacing / v_max within {:.4}..{:.4} ms; a frame of {:.4} s takes {} to {} substeps",
            c.cfl,
            c.dt_min * 1e3,
            c.dt_cap * 1e3,
            c.frame_len,
            crate::sim::setup::substeps_for(c.dt_cap, 1.0 / c.frame_len),
            crate::sim::setup::substeps_for(c.dt_min, 1.0 / c.frame_len)
        )
    } else {
        format!("time step: fixed, {} substeps of {:.4} ms per frame", c.substeps, c.dt_fixed * 1e3)
    }
}

/// Logs what the run starts with: a compressibility warning (also returned, for the summary),
/// the memory estimate and the time step.
fn announce(events: &Sender<Event>, scene: &Scene, setup: &SimSetup, memory: &str) -> Option<String> {
    let warning = crate::collapse::compressibility_warning(scene, setup.params.dt, setup.params.h);
    for line in warning.iter().cloned().chain([memory.to_string(), step_line(setup)]).chain(setup.obstacle_line()).chain(setup.flow_line()) {
        let _ = events.send(Event::Log(line));
    }
    warning
}

/// Runs the job to the end (or until `Stop`), sending events; returns the summary.
pub fn run(ctx: &GpuContext, mut job: RenderJob, events: &Sender<Event>, commands: &Receiver<Command>) -> Result<Summary> {
    let start = Instant::now();
    let pass_dir = job.pass_dir();
    let scene = &job.scene;
    // Before anything large is allocated (the particles are sampled in `from_scene`).
    let memory = crate::sim::memory::check_scene(scene, ctx.info.device_type == wgpu::DeviceType::Cpu, ctx.limits.max_buffer_size, ctx.max_binding())?;
    let setup = SimSetup::from_scene(scene, ctx.max_binding())?;
    let view = frame_view(scene, setup.spacing)?;
    let frames = job.plan.len();
    let _ = events.send(Event::Started(run_info(ctx, scene, &setup, pass_dir.clone())));
    let warning = announce(events, scene, &setup, &memory.line());
    let outputs = &mut job.outputs;
    let ck_dir = checkpoint::dir_for(scene);
    let simulating = matches!(job.plan.source, FrameSource::Simulate);
    let use_ck = simulating && job.checkpoints.enabled() && outputs.has_folders();
    let started = open_driver(ctx, scene, &job.plan, job.resume, &setup, view, outputs, events, &ck_dir);
    let (driver, first) = match started {
        Ok(d) => d,
        Err(e) => {
            let _ = outputs.finish(RunEnd::Failed);
            return Err(e);
        }
    };
    let mut r = Running {
        ctx,
        scene,
        outputs,
        driver,
        pass_dir: pass_dir.clone(),
        events,
        start,
        stats: StageStats::default(),
        last_health: None,
        notes_sent: 0,
        solver: crate::progress::SolverTotals::default(),
        // A resumed run's earlier frames are on disk; a --frame-range run counts its own.
        written: if job.resume { first } else { 0 },
        spacing: setup.spacing,
        collapse: crate::collapse::Watch::new(setup.params.solver == crate::gpu::types::SOLVER_DFSPH),
        first,
        checkpoints: use_ck.then(|| (ck_dir.clone(), Schedule::new(job.checkpoints, first))),
        range_start: job.plan.range.start,
        end: job.plan.range.end,
        step: StepSummary::default(),
        diffuse_note: scene.diffuse.enabled.then(|| format!("diffuse particles: capacity {} (diffuse.max_particles)", scene.diffuse.max_particles)),
    };
    // Progress within long frames (more than one chunk of substeps).
    let substep_events = events.clone();
    r.driver.on_substeps = Some(Box::new(move |p| {
        if p.total > u64::from(crate::sim::timestep::MAX_CHUNK) {
            let _ = substep_events.send(Event::Substeps(p));
        }
    }));
    let result = match &job.plan.source {
        FrameSource::Simulate => r.simulate(commands, job.plan.range.clone()),
        FrameSource::Cache { cache, frames } => r.render_cache(commands, cache.sim_fps, frames),
    };
    let step = (r.step.frames > 0).then_some(r.step);
    let mut notes = r.driver.hashing.notes.clone();
    notes.extend(r.solver.note());
    notes.extend(r.driver.hashing.overlap_note());
    notes.extend(r.collapse.note());
    notes.extend(r.diffuse_note.clone());
    notes.extend(warning);
    notes.extend(setup.obstacle_line());
    notes.extend(setup.flow_line().map(|l| format!("{l}; {} at the end", crate::scene::fmt_count(u64::from(r.driver.sim.num_particles())))));
    let (written, stats) = (r.written, std::mem::take(&mut r.stats));
    // Finish every output even after an error, so frames already written stay whole.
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
        step,
    })
}

/// Opens the frame driver (CPU hashing only when the run simulates), restores the checkpoint of
/// a `--resume`, begins every output, and clears the older checkpoints of a fresh run; returns
/// the driver and the first frame to simulate.
#[allow(clippy::too_many_arguments)]
fn open_driver<'c>(
    ctx: &'c GpuContext,
    scene: &Scene,
    plan: &FramePlan,
    resuming: bool,
    setup: &SimSetup,
    view: FrameView,
    outputs: &mut Outputs,
    events: &Sender<Event>,
    ck_dir: &Path,
) -> Result<(FrameDriver<'c>, u32)> {
    let simulating = matches!(plan.source, FrameSource::Simulate);
    // A cache run never steps, so it needs no CPU hashing.
    let hashing = if simulating { scene.simulation.hashing } else { Hashing::Gpu };
    let mut driver = FrameDriver::new(ctx, setup, view, scene.render.width, scene.render.height, hashing)?;
    let mut first = 0;
    if resuming {
        if !simulating {
            return Err(TidalError::Usage("--resume continues a simulation; a --from cache run has nothing to resume".into()));
        }
        first = resume(ctx, scene, &mut driver, outputs, events)?;
    } else if simulating && plan.range.start > 0 {
        first = start_of_range(ctx, scene, &mut driver, plan.range.start, events)?;
    }
    let first_frame = if resuming { first } else { plan.range.start };
    outputs.begin(&RunStart { scene, first_frame, frames: scene.output.frames, adapter: &ctx.info.name })?;
    if !resuming && simulating && outputs.has_folders() && plan.range.start == 0 {
        // A fresh run of the scene starts over: older checkpoints are not of its frames.
        // (Only under the run folder's lock, which a video-only run does not take.)
        checkpoint::clear(ck_dir)?;
    }
    Ok((driver, first))
}

/// `--frame-range A..B` by simulating: restores the newest checkpoint of this scene at or before
/// A (one written with --keep-checkpoints, or the last of an earlier run) and returns its frame,
/// or 0 (simulate from the start) when there is none, saying which it chose and why.
fn start_of_range(ctx: &GpuContext, scene: &Scene, driver: &mut FrameDriver<'_>, start: u32, events: &Sender<Event>) -> Result<u32> {
    let sim = &mut driver.sim;
    let (ck, skipped) = checkpoint::find_before(scene, &ctx.info.name, sim.engine_name(), sim.initial_particles, start);
    let passed = if skipped.is_empty() { String::new() } else { format!(" (passed over: {})", skipped.join("; ")) };
    let Some(ck) = ck else {
        let _ = events.send(Event::Log(format!(
            "--frame-range: no checkpoint of this scene at or before frame {start} in {}{passed}; simulating from frame 0",
            checkpoint::dir_for(scene).display()
        )));
        return Ok(0);
    };
    sim.restore_state(ctx, &ck.sections, ck.header.steps)?;
    let f = ck.header.frame;
    let _ = events.send(Event::Log(format!("--frame-range: simulating from the checkpoint of frame {f}, {}{passed}", ck.path.display())));
    Ok(f)
}

/// `--resume`: restores the newest checkpoint whose earlier frames are on disk in every output
/// folder; returns the frame to continue at. Checked before anything is written.
fn resume(ctx: &GpuContext, scene: &Scene, driver: &mut FrameDriver<'_>, outputs: &Outputs, events: &Sender<Event>) -> Result<u32> {
    if !outputs.has_folders() {
        return Err(TidalError::Usage(
            "--resume needs an output folder to continue (PNG frames or particle caches); this run writes only a video".into(),
        ));
    }
    if scene.output.video.is_some() && !scene.output.png {
        return Err(TidalError::Usage(
            "--resume with --video needs the PNG frames (output.png = true, no --no-frames): the video is rebuilt from them".into(),
        ));
    }
    let sim = &mut driver.sim;
    let ck = checkpoint::find_for_resume(scene, &ctx.info.name, sim.engine_name(), sim.initial_particles, outputs.resume_limit())?;
    sim.restore_state(ctx, &ck.sections, ck.header.steps)?;
    let f = ck.header.frame;
    let _ = events.send(Event::Log(format!(
        "resuming at frame {f} from {} (frames 0..{f} kept{})",
        ck.path.display(),
        if scene.output.video.is_some() { "; the video is rebuilt from them" } else { "" }
    )));
    Ok(f)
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
        diffuse: state.diffuse.as_ref().map(crate::output::diffuse::DiffuseFrame::of_state),
    }
}
