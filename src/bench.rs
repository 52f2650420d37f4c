//! `tidal bench`: GPU-timestamped per-stage timings (the paper's Figure 3) and frame rate
//! against particle count (the paper's Figure 9). A "frame" here is what the paper timed:
//! one simulation step plus one render of the normal pass.

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::driver::{FrameDriver, FrameRequest, Mode};
use crate::error::{Result, TidalError};
use crate::gpu::GpuContext;
use crate::progress::StageStats;
use crate::scene::{Pass, Scene};
use crate::sim::SimSetup;

/// Which measurement `tidal bench` makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Benchmark {
    /// Per-stage GPU times at one particle count (the paper's Figure 3).
    Stages { particles: u32 },
    /// Frame rate from 16k to 128k particles, GPU-only and hybrid hashing (the paper's Figure 9),
    /// plus 256k, 1M, 4M and 10M where they do not exceed `max_particles`.
    Figure9 { max_particles: Option<u32> },
}

impl Benchmark {
    /// The report's `what`: "stages" or "figure9".
    pub fn name(&self) -> &'static str {
        match self {
            Benchmark::Stages { .. } => "stages",
            Benchmark::Figure9 { .. } => "figure9",
        }
    }
}

/// A measuring `tidal bench` run: what, how many frames per size, the render timed with each
/// frame, and where the report and chart go.
pub struct BenchOptions {
    pub what: Benchmark,
    pub frames: u32,
    pub width: u32,
    pub height: u32,
    pub json: Option<PathBuf>,
    pub chart: Option<PathBuf>,
    /// The render pass timed with each frame (the paper timed its normal visualisation).
    pub pass: Pass,
    /// The benchmarked scene (built-in name or file), cube_drop by default.
    pub scene: String,
    /// `--set` overrides of that scene.
    pub set: Vec<String>,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct StageRow {
    pub stage: String,
    /// Mean GPU time per frame, ms.
    pub ms: f64,
    /// Share of the frame's device time (GPU timestamps or wall clock), 0..1; 0 for host rows.
    pub share: f64,
    /// How it was measured: `gpu` (timestamps), `wall` (the device's work timed by the host,
    /// where timestamps are not trusted) or `cpu` (host work).
    #[serde(default = "default_clock")]
    pub clock: String,
}

fn default_scene() -> String {
    "cube_drop".into()
}

fn default_clock() -> String {
    "gpu".into()
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct SizeResult {
    pub particles: u32,
    pub mode: String,
    /// Mean wall-clock time of one frame (step + render, waited for), ms.
    pub frame_ms: f64,
    pub fps: f64,
    /// Mean device time of the simulation step (cells through integrate), ms.
    pub step_gpu_ms: Option<f64>,
    /// Mean device time of the render passes, ms.
    pub render_gpu_ms: Option<f64>,
    pub stages: Vec<StageRow>,
    /// DFSPH's iterations and errors over the measured frames (None for WCSPH): mean
    /// iterations per substep, largest, and the last substep's errors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<crate::progress::SolverStats>,
    /// The time step over the measured frames (one substep each): the controller's dt range
    /// and last value, s, and substeps per frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_step: Option<BenchStep>,
}

/// `progress::StepSummary` as `tidal bench` reports it.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct BenchStep {
    pub adaptive: bool,
    pub dt_min: f32,
    pub dt_max: f32,
    pub dt_last: f32,
    pub substeps_per_frame: f64,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct BenchReport {
    pub adapter: String,
    pub backend: String,
    pub what: String,
    #[serde(default)]
    pub pass: String,
    /// The benchmarked scene (reports written before it was a flag: cube_drop).
    #[serde(default = "default_scene")]
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub frames: u32,
    pub results: Vec<SizeResult>,
}

/// The benchmarked scene (cube_drop, a paper-like falling cube, by default) at `n` particles.
fn bench_scene(name: &str, n: u32, width: u32, height: u32, pass: Pass, set: &[String]) -> Result<Scene> {
    let mut scene = Scene::load(name, set)?;
    scene.set_particle_target(n);
    scene.render.width = width;
    scene.render.height = height;
    scene.render.pass = pass;
    scene.validate()?;
    Ok(scene)
}

/// Times `frames` frames of one step + render at `n` particles after a short warm-up, with
/// GPU-only or hybrid hashing (cell ids from the CPU while the GPU renders, paper Figure 5),
/// through the same frame driver as `tidal render`: frames are pipelined (frame k is read back
/// while k+1 is encoded), and the frame time is the wall time of the measured frames over
/// their count.
pub fn measure(ctx: &GpuContext, n: u32, frames: u32, width: u32, height: u32, mode: Mode, opts: &BenchOptions) -> Result<SizeResult> {
    let scene = bench_scene(&opts.scene, n, width, height, opts.pass, &opts.set)?;
    let setup = SimSetup::from_scene(&scene, ctx.max_binding())?;
    let view = crate::run::frame_view(&scene, setup.spacing)?;
    let hashing = if mode == Mode::Hybrid { crate::scene::Hashing::Hybrid } else { crate::scene::Hashing::Gpu };
    let mut driver = FrameDriver::new(ctx, &setup, view, width, height, hashing)?;
    let warmup = 3;
    let (mut stats, mut steps, mut solver) = (StageStats::default(), crate::progress::StepSummary::default(), crate::progress::SolverTotals::default());
    let mut take = |r: &crate::driver::FrameResult| {
        stats.record(&r.timings.0);
        if let Some(s) = &r.step {
            steps.record(s);
        }
        if let Some(s) = &r.solver {
            solver.add(s);
        }
    };
    let mut t0 = Instant::now();
    let total = warmup + frames;
    for f in 0..total {
        if f == warmup {
            // Everything before is warm-up: drain it, then start the clock.
            driver.finish()?;
            t0 = Instant::now();
        }
        let req = FrameRequest { frame: f, substeps: 1, image: true, state: false, more: f + 1 < total };
        driver.submit(req)?.iter().filter(|r| r.frame >= warmup).for_each(&mut take);
    }
    driver.finish()?.iter().for_each(&mut take);
    let time_step = (steps.frames > 0).then_some(BenchStep {
        adaptive: driver.sim.step_cfg.adaptive != 0,
        dt_min: steps.dt_min,
        dt_max: steps.dt_max,
        dt_last: steps.dt_last,
        substeps_per_frame: steps.substeps_mean,
    });
    let wall = t0.elapsed().as_secs_f64() * 1e3;
    let nf = frames.max(1) as f64;
    // The frame's work: the step's stages (on the device, or the CPU twins on the host) and
    // the render passes (on the device); host bookkeeping rows (cpu-cells, readback) aside.
    let device_clock = driver.clock();
    let mut sim_names: Vec<&str> = crate::sim::Stage::ALL.iter().map(|s| s.name()).collect();
    sim_names.extend(crate::sim::DFSPH_STAGES);
    // Emitters and drains (`--scene fountain`), moving and dynamic bodies (`--scene wave_tank`,
    // `--scene floating`) are step stages too.
    sim_names.extend([crate::sim::Stage::Emitter, crate::sim::Stage::Drain, crate::sim::Stage::Motion, crate::sim::Stage::Rigid, crate::sim::Stage::Contact].map(|s| s.name()));
    let means = stats.means();
    let is_step = |t: &crate::progress::StageTiming| sim_names.contains(&t.name.as_str());
    let is_render = |t: &crate::progress::StageTiming| !is_step(t) && t.clock == device_clock;
    let step: f64 = means.iter().filter(|t| is_step(t)).map(|t| t.ms).sum();
    let render: f64 = means.iter().filter(|t| is_render(t)).map(|t| t.ms).sum();
    let work = step + render;
    let stages: Vec<StageRow> = means
        .iter()
        .map(|t| StageRow {
            stage: t.name.clone(),
            ms: t.ms,
            share: if work > 0.0 && (is_step(t) || is_render(t)) { t.ms / work } else { 0.0 },
            clock: t.clock.as_str().to_string(),
        })
        .collect();
    let have = !stages.is_empty();
    let frame_ms = wall / nf;
    Ok(SizeResult {
        particles: driver.sim.num_particles(),
        mode: if mode == Mode::Hybrid { "hybrid" } else { "gpu" }.into(),
        frame_ms,
        fps: 1e3 / frame_ms,
        step_gpu_ms: have.then_some(step),
        render_gpu_ms: have.then_some(render),
        stages,
        time_step,
        solver: solver.total(),
    })
}

/// Fixed-width table of the results.
pub fn table(report: &BenchReport) -> String {
    let mut s = format!(
        "tidal bench {} of {} on {} ({}), {} pass at {}x{}, {} frames per size\n",
        report.what, report.scene, report.adapter, report.backend, report.pass, report.width, report.height, report.frames
    );
    s.push_str(&format!(
        "{:>10} {:>7} {:>10} {:>8} {:>12} {:>12}\n",
        "particles", "mode", "frame ms", "fps", "step ms", "render ms"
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
    for r in report.results.iter().filter(|r| r.solver.is_some()) {
        if let Some(sv) = &r.solver {
            s.push_str(&format!("{:>10} {:>7} {}\n", r.particles, r.mode, sv.line()));
        }
    }
    if report.what == "stages" {
        for r in &report.results {
            let how = if r.stages.iter().any(|x| x.clock == "wall") {
                "wall clock: this adapter's GPU timestamps are not trusted"
            } else {
                "GPU timestamps"
            };
            s.push_str(&format!("\nper stage at {} particles ({how}, ms per frame):\n", r.particles));
            for row in &r.stages {
                s.push_str(&format!("  {:<10} {:<4} {:>9.4} {:>6.1}%\n", row.stage, row.clock, row.ms, 100.0 * row.share));
            }
        }
    }
    s
}

/// The report as a chart: frame rate against particle count per hashing mode on a log axis
/// (figure9), or each stage's share of the GPU frame time as bars (stages, the paper's Figure 3).
pub fn chart(report: &BenchReport) -> Result<image::RgbImage> {
    use crate::chart::{Axis, BarChart, LineChart, Mark, Series, PALETTE};
    let setup = format!("{} ({}), {} pass at {}x{}, {} frames per size", report.adapter, report.backend, report.pass, report.width, report.height, report.frames);
    match report.what.as_str() {
        "figure9" => {
            let mut modes: Vec<&str> = Vec::new();
            for r in &report.results {
                if !modes.contains(&r.mode.as_str()) {
                    modes.push(&r.mode);
                }
            }
            let mut c = LineChart::new("Figure 9: frame rate of step + render", Axis::log("particles"), Axis::linear("frames per second").from_zero())
                .subtitle(setup);
            for (i, m) in modes.iter().enumerate() {
                c.series.push(Series {
                    name: if *m == "gpu" { "GPU only".into() } else { "CPU+GPU (hybrid hashing)".into() },
                    points: report.results.iter().filter(|r| r.mode == *m).map(|r| (r.particles as f64, r.fps)).collect(),
                    color: PALETTE[i % PALETTE.len()],
                    mark: Mark::LinePoints,
                });
            }
            c.render(960, 600)
        }
        "stages" => {
            let r = report.results.first();
            let stages = r.map(|r| r.stages.as_slice()).unwrap_or_default();
            let title = format!("Figure 3: GPU time per stage, {} particles", r.map(|r| crate::scene::fmt_count(u64::from(r.particles))).unwrap_or_default());
            BarChart::horizontal(title, Axis::linear("share of GPU frame time (%)"), stages.iter().map(|s| s.stage.clone()).collect())
                .subtitle(setup)
                .group("share", stages.iter().map(|s| 100.0 * s.share).collect())
                .value_labels("%")
                .render(960, 520)
        }
        other => Err(TidalError::Usage(format!("a {other:?} report has no chart; allowed: stages, figure9"))),
    }
}

/// Redraws the chart of a saved `--json` report into `out` (a PNG, written atomically).
pub fn plot(json: &std::path::Path, out: &std::path::Path) -> Result<()> {
    let text = std::fs::read_to_string(json).map_err(|e| TidalError::io(json, e))?;
    let report: BenchReport = serde_json::from_str(&text)
        .map_err(|e| TidalError::Usage(format!("{}: not a tidal bench JSON report: {e}", json.display())))?;
    if report.results.is_empty() {
        return Err(TidalError::Usage(format!("{}: the report has no results to chart", json.display())));
    }
    let img = chart(&report).map_err(|e| match e {
        TidalError::Usage(msg) => TidalError::Usage(format!("{}: {msg}", json.display())),
        e => e,
    })?;
    crate::chart::save_png(&img, out)
}

/// Measures, prints the table and writes the `--json` report and the `--chart` PNG.
pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    let ctx = GpuContext::new()?;
    let sizes: Vec<u32> = match opts.what {
        Benchmark::Stages { particles } => vec![particles],
        Benchmark::Figure9 { max_particles } => {
            let mut v: Vec<u32> = (1..=8).map(|i| 16384 * i).collect();
            if let Some(m) = max_particles {
                for extra in [262_144u32, 1 << 20, 4 << 20, 10_000_000] {
                    if extra <= m {
                        v.push(extra);
                    }
                }
            }
            v
        }
    };
    let modes: &[Mode] = if matches!(opts.what, Benchmark::Figure9 { .. }) { &[Mode::Gpu, Mode::Hybrid] } else { &[Mode::Gpu] };
    let mut results = Vec::new();
    for n in sizes {
        for &m in modes {
            let r = measure(&ctx, n, opts.frames, opts.width, opts.height, m, opts)?;
            eprintln!("bench: {} particles, {}: {:.3} ms per frame", r.particles, r.mode, r.frame_ms);
            results.push(r);
        }
    }
    let report = BenchReport {
        adapter: ctx.info.name.clone(),
        backend: format!("{:?}", ctx.info.backend),
        what: opts.what.name().to_string(),
        pass: opts.pass.as_str().to_string(),
        scene: opts.scene.clone(),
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
    if let Some(p) = &opts.chart {
        crate::chart::save_png(&chart(&report)?, p)?;
        eprintln!("tidal: chart written to {}", p.display());
    }
    Ok(report)
}
