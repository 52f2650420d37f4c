//! One `tidal render` run: simulate, render and write every frame, reporting progress as
//! events. Runs on a worker thread that owns the GPU; watchers only see the events.

use std::path::PathBuf;
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender};

use crate::error::Result;
use crate::gpu::timer::GpuTimer;
use crate::gpu::GpuContext;
use crate::output::png::PngSequence;
use crate::output::{FrameSink, Image};
use crate::progress::{Command, Event, FrameStats, Preview, RunInfo, StageTiming, Summary};
use crate::render::{Camera, ColorMode, FluidPass, FluidView, FrameRenderer, FrameView};
use crate::scene::{Pass, Scene};
use crate::sim::{SimSetup, Simulation};

/// What to run: a validated scene (with command-line overrides applied) and output choices.
pub struct RenderJob {
    pub scene: Scene,
    /// Frames go to `<out_root>/<scene>/<pass>/`.
    pub out_root: PathBuf,
    /// Skip the PNG sequence (only other sinks write).
    pub no_frames: bool,
    /// Extra outputs (video, ...), initialised in the run's folder.
    pub extra_sinks: Vec<Box<dyn FrameSink>>,
}

impl RenderJob {
    pub fn new(scene: Scene) -> RenderJob {
        let out_root = scene.output.dir.clone();
        RenderJob { scene, out_root, no_frames: false, extra_sinks: Vec::new() }
    }

    /// `<out_root>/<scene>/<pass>`.
    pub fn pass_dir(&self) -> PathBuf {
        self.out_root.join(&self.scene.name).join(self.scene.render.pass.as_str())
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

/// Sums per-stage timings into running totals (first-seen order).
fn accumulate(total: &mut Vec<StageTiming>, frame: &[StageTiming]) {
    for t in frame {
        match total.iter_mut().find(|s| s.name == t.name) {
            Some(s) => s.ms += t.ms,
            None => total.push(t.clone()),
        }
    }
}

/// Runs the job to the end (or until `Stop`), sending events; returns the summary.
pub fn run(ctx: &GpuContext, mut job: RenderJob, events: &Sender<Event>, commands: &Receiver<Command>) -> Result<Summary> {
    let start = Instant::now();
    let scene = &job.scene;
    let setup = SimSetup::from_scene(scene, ctx.max_binding())?;
    let view = frame_view(scene, setup.spacing)?;
    let frames = scene.output.frames;
    let pass_dir = job.pass_dir();
    let info = RunInfo {
        scene: scene.name.clone(),
        adapter: ctx.info.name.clone(),
        backend: format!("{:?}", ctx.info.backend),
        particles: setup.params.num_particles,
        width: scene.render.width,
        height: scene.render.height,
        pass: scene.render.pass.as_str().to_string(),
        out_dir: pass_dir.clone(),
        frames,
        fps: scene.output.fps,
        substeps: setup.substeps,
        dt: setup.params.dt,
        hashing: "gpu".into(),
    };
    let _ = events.send(Event::Started(info));
    let mut sim = Simulation::new(ctx, &setup)?;
    let renderer = FrameRenderer::new(ctx, &sim, scene.render.width, scene.render.height, &view)?;
    let mut timer = GpuTimer::new(ctx);
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2).clamp(1, 8);
    let mut png = if job.no_frames { None } else { Some(PngSequence::new(pass_dir.clone(), threads)) };
    if let Some(p) = png.as_mut() {
        p.init(&pass_dir)?;
    }
    for s in job.extra_sinks.iter_mut() {
        s.init(&pass_dir)?;
    }
    let mut totals: Vec<StageTiming> = Vec::new();
    let mut written = 0u32;
    let mut stopped = false;
    let mut paused = false;
    let result = (|| -> Result<()> {
        for f in 0..frames {
            // Commands: stop after the frame in flight, pause between frames.
            loop {
                let cmd = if paused { Some(commands.recv().unwrap_or(Command::Stop)) } else { commands.try_recv().ok() };
                match cmd {
                    Some(Command::Stop) => {
                        stopped = true;
                        return Ok(());
                    }
                    Some(Command::Pause) => paused = true,
                    Some(Command::Resume) => paused = false,
                    None => break,
                }
            }
            let first_step = sim.steps;
            let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("tidal.frame") });
            if f > 0 {
                sim.encode_steps(&mut enc, setup.substeps, timer.as_mut());
            }
            renderer.encode(ctx, &mut enc, &sim, &view, timer.as_mut())?;
            if let Some(t) = timer.as_ref() {
                t.resolve(&mut enc);
            }
            let t0 = Instant::now();
            ctx.queue.submit([enc.finish()]);
            let image = renderer.read_frame(ctx)?;
            let gpu_wait_ms = t0.elapsed().as_secs_f64() * 1e3;
            sim.check_flags(ctx, f, first_step)?;
            let mut timings: Vec<StageTiming> = match timer.as_mut() {
                Some(t) => t.finish(ctx)?.into_iter().map(|(n, ms)| StageTiming { name: n.into(), ms, gpu: true }).collect(),
                None => vec![StageTiming { name: "gpu-frame".into(), ms: gpu_wait_ms, gpu: false }],
            };
            let t1 = Instant::now();
            let state = sim.read_state(ctx)?;
            let health = state.health(&sim.params);
            timings.push(StageTiming { name: "readback".into(), ms: t1.elapsed().as_secs_f64() * 1e3, gpu: false });
            if let Some(p) = png.as_mut() {
                p.write_frame(f, &image)?;
                timings.push(StageTiming { name: "png".into(), ms: p.take_encode_ms(), gpu: false });
            }
            for s in job.extra_sinks.iter_mut() {
                s.write_frame(f, &image)?;
            }
            written = f + 1;
            accumulate(&mut totals, &timings);
            let path = pass_dir.join(format!("frame_{f:05}.png"));
            let _ = events.send(Event::FrameWritten { frame: f, path, preview: Some(preview(&image, 160)) });
            let _ = events.send(Event::Progress(FrameStats {
                frame: f,
                frames_total: frames,
                sim_time: sim.steps as f64 * sim.params.dt as f64,
                steps: sim.steps,
                elapsed: start.elapsed(),
                timings,
                health: Some(health),
            }));
        }
        Ok(())
    })();
    // Finish every sink even after an error, so frames already written stay whole.
    let mut finish_err = None;
    if let Some(mut p) = png {
        if let Err(e) = p.finish() {
            finish_err.get_or_insert(e);
        }
    }
    for s in job.extra_sinks.iter_mut() {
        if let Err(e) = s.finish() {
            finish_err.get_or_insert(e);
        }
    }
    result?;
    if let Some(e) = finish_err {
        return Err(e);
    }
    let n = written.max(1) as f64;
    for t in totals.iter_mut() {
        t.ms /= n;
    }
    Ok(Summary {
        frames_written: written,
        frames_total: frames,
        out_dir: pass_dir,
        elapsed: start.elapsed(),
        stopped_early: stopped,
        timings: totals,
        notes: Vec::new(),
    })
}
