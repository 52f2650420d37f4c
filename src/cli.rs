//! Command-line interface (clap derive). Usage errors exit with code 2.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(name = "tidal", version, about = "Headless GPU SPH fluid simulator and offscreen renderer")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Simulate a scene and render its frames to PNG (and optionally video / particle caches).
    Render(RenderArgs),
    /// List the built-in scenes.
    Scenes,
    /// Print every GPU adapter and the one tidal would use.
    Info,
    /// Compare two PNG files or two frame folders with FLIP and PSNR.
    Compare(CompareArgs),
    /// Encode a folder of frame_NNNNN.png files (or several pieces of one clip) into a video with
    /// the system's ffmpeg.
    Encode(EncodeArgs),
    /// Benchmarks: per-stage timings, the paper's Figure 9, what a simulated second costs.
    Bench(BenchArgs),
    /// Check the physics against analytical results and experiments (docs/validation.md).
    Validate(ValidateArgs),
    /// Write a SPlisHSPlasH JSON scene as the equivalent tidal TOML scene (warnings list what
    /// does not carry over).
    Convert(ConvertArgs),
}

/// `tidal convert SCENE.json SCENE.toml`.
#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// The SPlisHSPlasH scene (.json).
    pub input: String,
    /// The tidal scene to write (.toml); mesh paths are written relative to its folder.
    pub output: PathBuf,
    /// Replace OUTPUT if it exists.
    #[arg(long)]
    pub force: bool,
}

/// `tidal validate [CASE...]`.
#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// Cases to run (default: all): hydrostatic, energy, dam-break.
    pub cases: Vec<String>,
    /// quick (a few thousand particles, what the tests run) or full (docs/validation.md).
    #[arg(long, default_value = "quick")]
    pub size: String,
    /// Solvers to run each case with, comma-separated.
    #[arg(long, default_value = "dfsph,wcsph")]
    pub solver: String,
    /// Folder for report.json, results.md and the charts.
    #[arg(long, default_value = "out/validation")]
    pub out: PathBuf,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// Scene file path or built-in name (see `tidal scenes`; default cube_drop, or with --from the
    /// scene the cache was simulated from).
    pub scene: Option<String>,
    /// Number of frames to render (--set output.frames=N).
    #[arg(long, conflicts_with = "from")]
    pub frames: Option<u32>,
    /// Render the particles of an exported PLY cache (a run's out/<scene>/particles folder)
    /// instead of simulating: another camera, pass, size or material.
    #[arg(long, value_name = "DIR")]
    pub from: Option<PathBuf>,
    /// Render only frames A..B of the clip (B excluded; also A..=B, A.., ..B or N). Without
    /// --from, the frames before A are simulated but not written.
    #[arg(long, value_name = "A..B")]
    pub frame_range: Option<String>,
    /// Render pass (--set render.pass=P).
    #[arg(long)]
    pub pass: Option<String>,
    /// Depth smoothing of the fluid passes: narrow-range, bilateral or curvature-flow
    /// (--set render.smoothing=S).
    #[arg(long)]
    pub smoothing: Option<String>,
    /// Output root folder (--set output.dir=OUT); frames go to OUT/<scene>/<pass>/.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Image size WxH (--set render.width=W --set render.height=H).
    #[arg(long)]
    pub size: Option<String>,
    /// Target particle count: rescales the fluid blocks' lattice spacing (--set simulation.particles=N).
    #[arg(long)]
    pub particles: Option<u32>,
    /// Override any scene key: --set section.key=value (repeatable; the flags above are applied after
    /// these and win).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Progress display: auto (TUI on a terminal, plain lines otherwise), tui, plain, none.
    #[arg(long, value_enum, ignore_case = true, default_value_t = tidal::tui::ProgressMode::Auto)]
    pub progress: tidal::tui::ProgressMode,
    /// Also encode the frames into this video file (.mp4 or .webm) with the system's ffmpeg
    /// (--set output.video=FILE).
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// Video quality (constant rate factor; lower is better; --set output.crf=N).
    #[arg(long)]
    pub crf: Option<u32>,
    /// Do not write the PNG frame sequence (with --video or --export; --set output.png=false).
    #[arg(long)]
    pub no_frames: bool,
    /// What to export each frame: a particle cache (ply, vtk) or the surface mesh (mesh; see [mesh])
    /// (repeatable; --set output.export=[...]).
    #[arg(long)]
    pub export: Vec<String>,
    /// Export particles every K frames (default 1; --set output.export_every=K).
    #[arg(long)]
    pub export_every: Option<u32>,
    /// Grid hashing: gpu, hybrid (cell ids on the CPU while the GPU renders) or auto
    /// (--set simulation.hashing=H).
    #[arg(long)]
    pub hashing: Option<String>,
    /// Delete the old frames, caches and manifests of the output folders before writing (needed
    /// to reuse a folder that holds another scene's frames).
    #[arg(long, conflicts_with = "resume")]
    pub overwrite: bool,
    /// Write a checkpoint of the simulation every K frames (and at least every 10 minutes) into
    /// OUT/<scene>/checkpoint/, and when a signal stops the run; 0 or never turns them off.
    #[arg(long, value_name = "K", default_value = "50", value_parser = tidal::checkpoint::Policy::parse)]
    pub checkpoint_every: tidal::checkpoint::Policy,
    /// Keep every checkpoint rather than only the newest a --resume needs, so that later
    /// --frame-range runs of the same scene start simulating from the nearest one before their
    /// first frame instead of from frame 0.
    #[arg(long)]
    pub keep_checkpoints: bool,
    /// Continue an interrupted run of the same scene (same --set values) from its last
    /// checkpoint: frames already written are kept, the rest are written (and a --video is
    /// rebuilt from all the frames).
    #[arg(long)]
    pub resume: bool,
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Expected PNG file or frame folder.
    pub expected: PathBuf,
    /// Actual PNG file or frame folder.
    pub actual: PathBuf,
    /// Largest FLIP mean error a frame may have.
    #[arg(long)]
    pub threshold: Option<f32>,
    /// Write a difference image for each failing frame into this folder.
    #[arg(long)]
    pub diff: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct EncodeArgs {
    /// FRAMES_DIR... OUT: folders of frame_NNNNN.png files (several: pieces of one clip rendered
    /// with --frame-range, joined in frame order), then the output video (.mp4 or .webm).
    #[arg(required = true, num_args = 2.., value_name = "FRAMES_DIR... OUT")]
    pub paths: Vec<PathBuf>,
    /// Frames per second (default: the frame rate in the folder's manifest, else 30).
    #[arg(long)]
    pub fps: Option<f32>,
    /// Constant rate factor (quality; lower is better).
    #[arg(long)]
    pub crf: Option<u32>,
}

/// `tidal bench [stages|figure9|plot]`; without a subcommand the flags are those of `stages`.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: Option<BenchCommand>,
    #[command(flatten)]
    pub stages: StagesArgs,
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Per-stage GPU timings at one particle count (the paper's Figure 3); the default.
    Stages(StagesArgs),
    /// Frame rate against particle count, GPU-only and hybrid hashing (the paper's Figure 9).
    Figure9(Figure9Args),
    /// Redraw the chart of a report saved with --json.
    Plot(PlotArgs),
    /// Wall time per simulated second of the dam_break built-in, each solver side by side.
    Dambreak(DambreakArgs),
}

#[derive(Args, Debug)]
pub struct DambreakArgs {
    /// Particle count of the dam_break scene.
    #[arg(long, default_value_t = 65536)]
    pub particles: u32,
    /// Simulated time of each run, s.
    #[arg(long, default_value_t = 0.5)]
    pub seconds: f64,
    /// A run, as comma-separated KEY=VALUE overrides (repeatable); default: one run per solver at
    /// its defaults.
    #[arg(long = "run", value_name = "KEY=VALUE,...")]
    pub runs: Vec<String>,
    /// Write the results as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write a PNG chart of the results to this file.
    #[arg(long)]
    pub chart: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct StagesArgs {
    /// Particle count (default 65536).
    #[arg(long)]
    pub particles: Option<u32>,
    #[command(flatten)]
    pub run: MeasureArgs,
}

#[derive(Args, Debug)]
pub struct Figure9Args {
    /// Also measure 256k, 1M, 4M and 10M particles, up to this count (beyond the paper's 16k..128k).
    #[arg(long)]
    pub max_particles: Option<u32>,
    #[command(flatten)]
    pub run: MeasureArgs,
}

/// The flags of a measuring benchmark.
#[derive(Args, Debug)]
pub struct MeasureArgs {
    /// Frames measured per size (after warm-up).
    #[arg(long, default_value_t = 10)]
    pub frames: u32,
    /// Image size WxH of the render timed with each frame.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Write the results as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write a PNG chart of the results to this file.
    #[arg(long)]
    pub chart: Option<PathBuf>,
    /// Render pass timed with each frame (normals, as the paper timed, or fluid, ...).
    #[arg(long, default_value = "normals")]
    pub pass: String,
    /// The benchmarked scene: a built-in name or a scene file, scaled to the particle count
    /// (cube_drop, a paper-like falling cube, by default; obstacle_dam times the boundaries).
    #[arg(long, default_value = "cube_drop")]
    pub scene: String,
    /// Override a key of the benchmarked scene (repeatable), e.g. simulation.cells_per_h=2.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// The saved report (from `tidal bench stages|figure9 --json F`).
    #[arg(long)]
    pub json: PathBuf,
    /// The PNG chart to write.
    #[arg(long)]
    pub chart: PathBuf,
}

/// What `tidal bench` was asked to do.
pub enum BenchJob {
    Measure(tidal::bench::BenchOptions),
    Plot { json: PathBuf, chart: PathBuf },
    Dambreak(DambreakArgs),
}

/// Splits `WxH` into two whole numbers (their range is checked where they are used).
pub fn split_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("--size {s:?}: expected WxH, e.g. 640x360"))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("--size {s:?}: width {w:?} is not a whole number"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("--size {s:?}: height {h:?} is not a whole number"))?;
    Ok((w, h))
}

/// Parses `WxH`, each in 16..=8192.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = split_size(s)?;
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        return Err(format!("--size {s:?}: width and height must be in 16..=8192"));
    }
    Ok((w, h))
}

impl BenchArgs {
    pub fn into_job(self) -> Result<BenchJob, String> {
        use tidal::bench::Benchmark;
        let (what, run) = match self.command.unwrap_or(BenchCommand::Stages(self.stages)) {
            BenchCommand::Stages(a) => {
                let particles = a.particles.unwrap_or(65536);
                if particles == 0 {
                    return Err("--particles 0: at least one particle is needed".into());
                }
                (Benchmark::Stages { particles }, a.run)
            }
            BenchCommand::Figure9(a) => (Benchmark::Figure9 { max_particles: a.max_particles }, a.run),
            BenchCommand::Plot(a) => return Ok(BenchJob::Plot { json: a.json, chart: a.chart }),
            BenchCommand::Dambreak(a) => {
                if a.particles == 0 || !(a.seconds > 0.0 && a.seconds <= 1000.0) {
                    return Err(format!("--particles {} --seconds {}: need at least one particle and 0 < seconds <= 1000", a.particles, a.seconds));
                }
                return Ok(BenchJob::Dambreak(a));
            }
        };
        let (width, height) = parse_size(&run.size)?;
        if run.frames == 0 {
            return Err("--frames 0: at least one frame is needed".into());
        }
        Ok(BenchJob::Measure(tidal::bench::BenchOptions {
            what,
            frames: run.frames,
            width,
            height,
            json: run.json,
            chart: run.chart,
            pass: run.pass.parse().map_err(|e: tidal::error::TidalError| format!("--pass: {e}"))?,
            scene: run.scene,
            set: run.set,
        }))
    }
}
