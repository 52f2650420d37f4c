//! Messages between a run (worker thread) and whatever watches it (TUI, plain log, nothing).
//! The worker owns the GPU; watchers only receive `Event`s and send `Command`s back.

use std::path::PathBuf;
use std::time::Duration;

/// What a run is, sent once when it starts.
#[derive(Clone, Debug, Default)]
pub struct RunInfo {
    pub scene: String,
    pub adapter: String,
    pub backend: String,
    pub particles: u32,
    pub width: u32,
    pub height: u32,
    pub pass: String,
    pub out_dir: PathBuf,
    pub frames: u32,
    pub fps: f32,
    /// Substeps per frame and their time step, s.
    pub substeps: u32,
    pub dt: f32,
    /// Which hashing mode runs ("gpu" or "hybrid").
    pub hashing: String,
}

/// One timed stage of the last frame: the same names as the code (`cells`, `density`, `png`, ...).
#[derive(Clone, Debug, PartialEq)]
pub struct StageTiming {
    pub name: String,
    /// Time spent in this stage during the last frame, milliseconds (summed over substeps).
    pub ms: f64,
    /// True when measured with GPU timestamp queries, false for host timers.
    pub gpu: bool,
}

/// Health of the simulation at the end of a frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Health {
    /// Time step, s.
    pub dt: f32,
    /// Largest particle speed, m/s.
    pub max_speed: f32,
    /// CFL number max_speed * dt / h.
    pub cfl: f32,
    /// max |rho - rho0| / rho0 and the mean, over interior (not surface, not spray) particles.
    pub density_err_max: f32,
    pub density_err_mean: f32,
    pub surface: u32,
    pub spray: u32,
}

/// Per-frame progress.
#[derive(Clone, Debug, Default)]
pub struct FrameStats {
    /// Index of the frame just finished (0-based) and the total.
    pub frame: u32,
    pub frames_total: u32,
    /// Simulated time at this frame, s.
    pub sim_time: f64,
    /// Substeps taken since the start.
    pub steps: u64,
    /// Wall-clock time since the run started.
    pub elapsed: Duration,
    pub timings: Vec<StageTiming>,
    /// Present when the frame's particle data was read back (not every frame).
    pub health: Option<Health>,
}

/// A small RGBA8 copy of a frame for previews.
#[derive(Clone, Debug)]
pub struct Preview {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

#[derive(Clone, Debug, Default)]
pub struct Summary {
    pub frames_written: u32,
    pub frames_total: u32,
    pub out_dir: PathBuf,
    pub elapsed: Duration,
    pub stopped_early: bool,
    /// Mean per-stage time over the run, ms per frame.
    pub timings: Vec<StageTiming>,
    /// Extra lines (e.g. video path, hashing choice).
    pub notes: Vec<String>,
}

#[derive(Clone, Debug)]
pub enum Event {
    Started(RunInfo),
    Progress(FrameStats),
    FrameWritten { frame: u32, path: PathBuf, preview: Option<Preview> },
    Log(String),
    Finished(Summary),
    Failed(String),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    Pause,
    Resume,
    Stop,
}
