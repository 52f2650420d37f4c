//! `tidal bench`: GPU-timestamped per-stage timings (the paper's Figure 3) and frame rate
//! against particle count (the paper's Figure 9). A "frame" here is what the paper timed:
//! one simulation step plus one render of the normal pass.

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::error::{Result, TidalError};
use crate::gpu::timer::GpuTimer;
use crate::gpu::GpuContext;
use crate::render::FrameRenderer;
use crate::scene::{Pass, Scene};
use crate::sim::{SimSetup, Simulation};

pub struct BenchOptions {
    /// "stages" or "figure9".
    pub what: String,
    pub particles: u32,
    pub max_particles: Option<u32>,
    pub frames: u32,
    pub width: u32,
    pub height: u32,
    pub json: Option<PathBuf>,
    pub chart: Option<PathBuf>,
}

#[derive(Clone, Debug, Serialize)]
pub struct StageRow {
    pub stage: String,
    /// Mean GPU time per frame, ms.
    pub ms: f64,
    /// Share of the frame's GPU time, 0..1.
    pub share: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct SizeResult {
    pub particles: u32,
    pub mode: String,
    /// Mean wall-clock time of one frame (step + render, waited for), ms.
    pub frame_ms: f64,
    pub fps: f64,
    /// Mean GPU time of the simulation step (cells through integrate), ms; None without timestamps.
    pub step_gpu_ms: Option<f64>,
    /// Mean GPU time of the render passes, ms.
    pub render_gpu_ms: Option<f64>,
    pub stages: Vec<StageRow>,
}

#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub adapter: String,
    pub backend: String,
    pub what: String,
    pub width: u32,
    pub height: u32,
    pub frames: u32,
    pub results: Vec<SizeResult>,
}

/// The cube_drop scene at `n` particles (a paper-like falling cube).
fn bench_scene(n: u32, width: u32, height: u32) -> Result<Scene> {
    let mut scene = Scene::load("cube_drop", &[])?;
    scene.set_particle_target(n);
    scene.render.width = width;
    scene.render.height = height;
    scene.render.pass = Pass::Normals;
    scene.validate()?;
    Ok(scene)
}

/// Times `frames` frames of one step + render at `n` particles after a short warm-up.
pub fn measure(ctx: &GpuContext, n: u32, frames: u32, width: u32, height: u32) -> Result<SizeResult> {
    let scene = bench_scene(n, width, height)?;
    let setup = SimSetup::from_scene(&scene, ctx.max_binding())?;
    let view = crate::run::frame_view(&scene, setup.spacing)?;
    let mut sim = Simulation::new(ctx, &setup)?;
    let renderer = FrameRenderer::new(ctx, &sim, width, height, &view)?;
    let mut timer = GpuTimer::new(ctx);
    let warmup = 3;
    let mut wall = 0.0f64;
    let mut totals: Vec<(String, f64)> = Vec::new();
    for f in 0..warmup + frames {
        let t0 = Instant::now();
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        sim.encode_steps(&mut enc, 1, timer.as_mut());
        renderer.encode(ctx, &mut enc, &sim, &view, timer.as_mut())?;
        if let Some(t) = timer.as_ref() {
            t.resolve(&mut enc);
        }
        ctx.queue.submit([enc.finish()]);
        ctx.wait()?;
        let dt = t0.elapsed().as_secs_f64() * 1e3;
        let stages = match timer.as_mut() {
            Some(t) => t.finish(ctx)?,
            None => Vec::new(),
        };
        if f >= warmup {
            wall += dt;
            for (name, ms) in stages {
                match totals.iter_mut().find(|(s, _)| s == name) {
                    Some(e) => e.1 += ms,
                    None => totals.push((name.to_string(), ms)),
                }
            }
        }
    }
    sim.check_flags(ctx, 0, 0)?;
    let nf = frames.max(1) as f64;
    let total_gpu: f64 = totals.iter().map(|(_, ms)| ms).sum::<f64>() / nf;
    let stages: Vec<StageRow> = totals
        .iter()
        .map(|(s, ms)| StageRow { stage: s.clone(), ms: ms / nf, share: if total_gpu > 0.0 { ms / nf / total_gpu } else { 0.0 } })
        .collect();
    let sim_names: Vec<&str> = crate::sim::Stage::ALL.iter().map(|s| s.name()).collect();
    let have = !stages.is_empty();
    let step: f64 = stages.iter().filter(|r| sim_names.contains(&r.stage.as_str())).map(|r| r.ms).sum();
    let render: f64 = stages.iter().filter(|r| !sim_names.contains(&r.stage.as_str())).map(|r| r.ms).sum();
    let frame_ms = wall / nf;
    Ok(SizeResult {
        particles: sim.num_particles(),
        mode: "gpu".into(),
        frame_ms,
        fps: 1e3 / frame_ms,
        step_gpu_ms: have.then_some(step),
        render_gpu_ms: have.then_some(render),
        stages,
    })
}

/// Fixed-width table of the results.
pub fn table(report: &BenchReport) -> String {
    let mut s = format!(
        "tidal bench {} on {} ({}), {}x{}, {} frames per size\n",
        report.what, report.adapter, report.backend, report.width, report.height, report.frames
    );
    s.push_str(&format!(
        "{:>10} {:>7} {:>10} {:>8} {:>12} {:>12}\n",
        "particles", "mode", "frame ms", "fps", "step GPU ms", "render GPU"
    ));
    for r in &report.results {
        let f = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "{:>10} {:>7} {:>10.3} {:>8.1} {:>12} {:>12}\n",
            r.particles,
            r.mode,
            r.frame_ms,
            r.fps,
            f(r.step_gpu_ms),
            f(r.render_gpu_ms)
        ));
    }
    if report.what == "stages" {
        for r in &report.results {
            s.push_str(&format!("\nper stage at {} particles (GPU timestamps, ms per frame):\n", r.particles));
            for row in &r.stages {
                s.push_str(&format!("  {:<10} {:>9.4} {:>6.1}%\n", row.stage, row.ms, 100.0 * row.share));
            }
        }
    }
    s
}

pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    let ctx = GpuContext::new()?;
    let sizes: Vec<u32> = match opts.what.as_str() {
        "stages" => vec![opts.particles],
        "figure9" => {
            let mut v: Vec<u32> = (1..=8).map(|i| 16384 * i).collect();
            if let Some(m) = opts.max_particles {
                for extra in [262_144u32, 1 << 20, 4 << 20, 10_000_000] {
                    if extra <= m {
                        v.push(extra);
                    }
                }
            }
            v
        }
        other => return Err(TidalError::Usage(format!("tidal bench {other:?}: allowed: stages, figure9"))),
    };
    let mut results = Vec::new();
    for n in sizes {
        let r = measure(&ctx, n, opts.frames, opts.width, opts.height)?;
        eprintln!("bench: {} particles: {:.3} ms per frame", r.particles, r.frame_ms);
        results.push(r);
    }
    let report = BenchReport {
        adapter: ctx.info.name.clone(),
        backend: format!("{:?}", ctx.info.backend),
        what: opts.what.clone(),
        width: opts.width,
        height: opts.height,
        frames: opts.frames,
        results,
    };
    print!("{}", table(&report));
    if let Some(p) = &opts.json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| TidalError::Other(e.to_string()))?;
        std::fs::write(p, text).map_err(|e| TidalError::io(p, e))?;
    }
    Ok(report)
}
