//! One `tidal render` run: simulate, render and write every frame, reporting progress as
//! events. Runs on a worker thread that owns the GPU; watchers only see the events.

use std::path::PathBuf;
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender};

use crate::checkpoint::{self, Policy, Schedule};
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
    /// When to write checkpoints (`--checkpoint-every`), and whether to continue from the last one.
    pub checkpoints: Policy,
    pub resume: bool,
}

impl RenderJob {
    /// A job for `scene` with the outputs its `[output]` section asks for. Fails, before any
    /// simulation, when an output cannot be written or its folder is taken (see `Outputs`).
    pub fn new(scene: Scene, opts: &OutputOptions) -> Result<RenderJob> {
        let outputs = Outputs::from_scene(&scene, opts)?;
        Ok(RenderJob { scene, outputs, checkpoints: Policy::default(), resume: false })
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
    notes_sent: usize,
    written: u32,
    /// Lattice spacing (m) and the collapse watch over the health readbacks.
    spacing: f32,
    collapse: crate::collapse::Watch,
    /// The first frame this run simulates (0, or the resumed checkpoint's).
    first: u32,
    /// The checkpoint folder and schedule, when checkpoints are on.
    checkpoints: Option<(PathBuf, Schedule)>,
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
        let mut health = r.state.as_ref().map(|s| s.health(&self.driver.sim.params));
        if let (Some(h), Some(s)) = (health.as_mut(), r.state.as_ref()) {
            let c = crate::collapse::assess(&s.pos, &s.dens, self.spacing, self.driver.sim.params.rest_density);
            let verdict = self.collapse.observe(f, &c);
            h.collapse = Some(c);
            if let Err(e) = verdict {
                let _ = self.events.send(Event::Progress(FrameStats {
                    frame: f,
                    frames_total: self.scene.output.frames,
                    sim_time,
                    steps: r.steps,
                    elapsed: self.start.elapsed(),
                    timings: Vec::new(),
                    health,
                }));
                return Err(e);
            }
        }
        let particles = match &r.state {
            Some(state) if self.outputs.wants_particles(f) => Some(particle_frame(state, f, sim_time)),
            _ => None,
        };
        let info = FrameInfo { frame: f, time: sim_time };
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
            particles: sim.num_particles(),
            device: &self.ctx.info.name,
            engine: sim.engine_name(),
            frame: f,
            steps: sim.steps,
            time: sim.steps as f64 * sim.params.dt as f64,
        };
        let path = checkpoint::write(dir, &meta, &sections)?;
        self.outputs.record_checkpoint(crate::output::manifest::Checkpoint { frame: f, path: path.clone() })?;
        checkpoint::prune(dir, self.outputs.recorded())?;
        sched.written(f);
        Ok(Some(path))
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
        for f in self.first..self.scene.output.frames {
            // Commands: stop after the frame in flight, pause between frames.
            loop {
                let cmd = if paused { Some(commands.recv().unwrap_or(Command::Stop)) } else { commands.try_recv().ok() };
                match cmd {
                    Some(Command::Stop) => {
                        // Stop after the frame in flight: it is collected and written whole,
                        // and the state at the start of frame f is checkpointed.
                        self.drain()?;
                        if let Some(p) = self.checkpoint(f)? {
                            let _ = self.events.send(Event::Log(format!("checkpoint: frame {f} in {} (--resume continues from it)", p.display())));
                        }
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
            if self.checkpoints.as_ref().is_some_and(|(_, s)| s.due(f)) {
                self.checkpoint(f)?;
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
    let warning = crate::collapse::compressibility_warning(scene, setup.params.dt, setup.params.h);
    if let Some(w) = &warning {
        let _ = events.send(Event::Log(w.clone()));
    }
    let outputs = &mut job.outputs;
    let ck_dir = checkpoint::dir_for(scene);
    let use_ck = job.checkpoints.enabled() && outputs.has_folders();
    let started = (|| {
        let mut driver = FrameDriver::new(ctx, &setup, view, scene.render.width, scene.render.height, scene.simulation.hashing)?;
        let mut first = 0;
        if job.resume {
            first = resume(ctx, scene, &mut driver, outputs, events)?;
        }
        outputs.begin(&RunStart { scene, first_frame: first, frames, adapter: &ctx.info.name })?;
        if !job.resume && outputs.has_folders() {
            // A fresh run of the scene starts over: older checkpoints are not of its frames.
            // (Only under the run folder's lock, which a video-only run does not take.)
            checkpoint::clear(&ck_dir)?;
        }
        Ok((driver, first))
    })();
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
        written: first,
        spacing: setup.spacing,
        collapse: Default::default(),
        first,
        checkpoints: use_ck.then(|| (ck_dir.clone(), Schedule::new(job.checkpoints, first))),
    };
    let result = r.frames(commands, setup.substeps);
    let mut notes = r.driver.hashing.notes.clone();
    notes.extend(r.driver.hashing.overlap_note());
    notes.extend(r.collapse.note());
    notes.extend(warning);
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
    })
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
    let ck = checkpoint::find_for_resume(scene, &ctx.info.name, sim.engine_name(), sim.num_particles(), outputs.resume_limit())?;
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
    }
}
