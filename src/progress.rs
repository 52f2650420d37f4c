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

/// How a stage's time was measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Clock {
    /// GPU timestamp queries around the stage's compute pass.
    Gpu,
    /// The device's work timed by the host (submit, wait) on adapters whose timestamps are not
    /// trusted (CPU adapters such as lavapipe).
    Wall,
    /// Host work (PNG encoding, readback, CPU hashing).
    Host,
}

impl Clock {
    /// The short name shown in tables: `gpu`, `wall`, `cpu`.
    pub fn as_str(self) -> &'static str {
        match self {
            Clock::Gpu => "gpu",
            Clock::Wall => "wall",
            Clock::Host => "cpu",
        }
    }
}

/// One timed stage of the last frame: the same names as the code (`cells`, `density`, `png`, ...).
#[derive(Clone, Debug, PartialEq)]
pub struct StageTiming {
    pub name: String,
    /// Time spent in this stage during the last frame, milliseconds (summed over substeps).
    pub ms: f64,
    pub clock: Clock,
}

/// One frame's stage timings, one row per name in first-seen order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timings(pub Vec<StageTiming>);

impl Timings {
    /// Adds `ms` to the row `name` (a new row at the end if there is none).
    pub fn add(&mut self, name: &str, ms: f64, clock: Clock) {
        match self.0.iter_mut().find(|t| t.name == name) {
            Some(t) => t.ms += ms,
            None => self.0.push(StageTiming { name: name.to_string(), ms, clock }),
        }
    }

    /// Adds every row of `other`.
    pub fn extend(&mut self, other: &Timings) {
        for t in &other.0 {
            self.add(&t.name, t.ms, t.clock);
        }
    }

    /// The row `name`, ms.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|t| t.name == name).map(|t| t.ms)
    }

    /// Sum of the rows measured with `clock`, ms.
    pub fn total(&self, clock: Clock) -> f64 {
        self.0.iter().filter(|t| t.clock == clock).map(|t| t.ms).sum()
    }
}

/// Running statistics of one timed stage.
#[derive(Clone, Debug, PartialEq)]
pub struct StageStat {
    pub name: String,
    pub clock: Clock,
    /// Time in the last frame, ms (0 when the stage did not run in the last frame).
    pub last_ms: f64,
    /// Sum over all frames seen, ms.
    pub total_ms: f64,
}

/// Per-stage statistics over the frames seen so far: what the TUI's stage table, the run's
/// summary and `tidal bench` all report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageStats {
    pub rows: Vec<StageStat>,
    /// Frames recorded (the divisor of the means: a stage that runs every other frame has
    /// half its per-run cost as its mean per frame).
    pub frames: u32,
}

impl StageStats {
    /// Adds one frame's timings; new stage names are appended in arrival order.
    pub fn record(&mut self, timings: &[StageTiming]) {
        self.frames += 1;
        for row in &mut self.rows {
            row.last_ms = 0.0;
        }
        for t in timings {
            let ms = if t.ms.is_finite() && t.ms >= 0.0 { t.ms } else { 0.0 };
            match self.rows.iter_mut().find(|r| r.name == t.name) {
                Some(row) => {
                    row.last_ms += ms;
                    row.total_ms += ms;
                    row.clock = t.clock;
                }
                None => self.rows.push(StageStat { name: t.name.clone(), clock: t.clock, last_ms: ms, total_ms: ms }),
            }
        }
    }

    /// Mean time per frame of row `i`, ms.
    pub fn mean_ms(&self, i: usize) -> f64 {
        match self.rows.get(i) {
            Some(r) if self.frames > 0 => r.total_ms / f64::from(self.frames),
            _ => 0.0,
        }
    }

    /// Each stage's share of the summed stage means, percent (all zero before any time).
    pub fn shares(&self) -> Vec<f64> {
        let total: f64 = self.rows.iter().map(|r| r.total_ms).sum();
        self.rows.iter().map(|r| if total > 0.0 { 100.0 * r.total_ms / total } else { 0.0 }).collect()
    }

    /// The mean per frame of every stage, as timings.
    pub fn means(&self) -> Vec<StageTiming> {
        (0..self.rows.len()).map(|i| StageTiming { name: self.rows[i].name.clone(), ms: self.mean_ms(i), clock: self.rows[i].clock }).collect()
    }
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
    /// Live particles of the frame (emitters and drains change it).
    pub particles: u32,
    /// Collapse detection (`collapse::assess`), when the run measured it.
    pub collapse: Option<CollapseStats>,
}

/// How collapsed the particles look.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CollapseLevel {
    #[default]
    Healthy,
    /// Crowding or compression well beyond a weakly compressible fluid: flagged.
    Suspect,
    /// Clearly broken (see `collapse`): the run stops when it persists.
    Collapsed,
}

/// Collapse measures of one readback (`collapse::assess`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CollapseStats {
    /// 8 x distinct occupied cells of edge 2 s (s the lattice spacing) per particle: 1 or more
    /// when healthy, far below when particles pile up.
    pub occupancy: f32,
    pub cells: u64,
    pub particles: u64,
    /// Largest and median density over the rest density.
    pub max_density: f32,
    pub median_density: f32,
    pub level: CollapseLevel,
}

/// The time step of one frame (`timestep` stage): what the controller chose, s, and how many
/// substeps the frame took. `dt_min`/`dt_max`/`dt_last` are the controller's steps; the
/// frame's last substep, shortened so the frame ends exactly at k / fps, is not among them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    pub dt_min: f32,
    pub dt_max: f32,
    pub dt_last: f32,
    pub substeps: u32,
}

impl StepStats {
    /// The statistics in the controller's state at the end of a frame.
    pub fn of(s: &crate::gpu::types::StepState) -> StepStats {
        StepStats { dt_min: s.dt_lo, dt_max: s.dt_hi, dt_last: s.dt_last, substeps: s.substeps }
    }
}

/// The time step over a whole run: the range of dt and of substeps per frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepSummary {
    /// Smallest and largest controller step of the run and the last one, s.
    pub dt_min: f32,
    pub dt_max: f32,
    pub dt_last: f32,
    /// Fewest, most and mean substeps per frame, over `frames` frames that advanced.
    pub substeps_min: u32,
    pub substeps_max: u32,
    pub substeps_mean: f64,
    pub frames: u32,
}

impl StepSummary {
    pub fn record(&mut self, s: &StepStats) {
        if self.frames == 0 {
            *self = StepSummary { dt_min: s.dt_min, dt_max: s.dt_max, substeps_min: s.substeps, substeps_max: s.substeps, ..*self };
        }
        self.dt_min = self.dt_min.min(s.dt_min);
        self.dt_max = self.dt_max.max(s.dt_max);
        self.dt_last = s.dt_last;
        self.substeps_min = self.substeps_min.min(s.substeps);
        self.substeps_max = self.substeps_max.max(s.substeps);
        self.substeps_mean = (self.substeps_mean * f64::from(self.frames) + f64::from(s.substeps)) / f64::from(self.frames + 1);
        self.frames += 1;
    }

    /// One line for the summary, e.g. `time step: dt 0.12..0.40 ms (last 0.31 ms), 84..270 substeps per frame (mean 160.2)`.
    pub fn line(&self) -> String {
        format!(
            "time step: dt {:.4}..{:.4} ms (last {:.4} ms), {}..{} substeps per frame (mean {:.1}, {} frames)",
            self.dt_min * 1e3,
            self.dt_max * 1e3,
            self.dt_last * 1e3,
            self.substeps_min,
            self.substeps_max,
            self.substeps_mean,
            self.frames
        )
    }
}

/// Progress within a frame: substeps done and the estimated total (exact for the fixed step).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SubstepProgress {
    pub frame: u32,
    pub done: u64,
    pub total: u64,
}

/// DFSPH solver statistics of one frame (all its substeps).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolverStats {
    /// Substeps of the frame.
    pub substeps: u32,
    /// Iterations of the constant-density (pressure) and divergence-free solves: mean per
    /// substep and largest.
    pub pressure_iterations_mean: f32,
    pub pressure_iterations_max: u32,
    pub divergence_iterations_mean: f32,
    pub divergence_iterations_max: u32,
    /// Final average density error (rho* - rho0) / rho0 and divergence error (dt D rho / Dt / rho0)
    /// of the frame's last substep.
    pub density_error: f32,
    pub divergence_error: f32,
}

impl SolverStats {
    /// One line for logs and the summary.
    pub fn line(&self) -> String {
        format!(
            "dfsph: pressure {:.1} iterations/substep (max {}), density error {:.3}%; divergence {:.1} (max {}), error {:.3}%",
            self.pressure_iterations_mean,
            self.pressure_iterations_max,
            self.density_error * 100.0,
            self.divergence_iterations_mean,
            self.divergence_iterations_max,
            self.divergence_error * 100.0
        )
    }
}

/// DFSPH's iterations and errors summed over the frames of a run (or a benchmark).
#[derive(Clone, Debug, Default)]
pub struct SolverTotals {
    substeps: u64,
    pressure: f64,
    divergence: f64,
    pressure_max: u32,
    divergence_max: u32,
    /// The last frame that took substeps (its errors are the run's).
    last: Option<SolverStats>,
}

impl SolverTotals {
    pub fn add(&mut self, s: &SolverStats) {
        self.substeps += u64::from(s.substeps);
        self.pressure += f64::from(s.pressure_iterations_mean) * f64::from(s.substeps);
        self.divergence += f64::from(s.divergence_iterations_mean) * f64::from(s.substeps);
        self.pressure_max = self.pressure_max.max(s.pressure_iterations_max);
        self.divergence_max = self.divergence_max.max(s.divergence_iterations_max);
        if s.substeps > 0 || self.last.is_none() {
            self.last = Some(*s);
        }
    }

    /// The whole run as one `SolverStats`: mean iterations per substep, the largest, and the
    /// last frame's errors; `None` before any frame (and for WCSPH).
    pub fn total(&self) -> Option<SolverStats> {
        let last = self.last?;
        let n = self.substeps.max(1) as f64;
        Some(SolverStats {
            substeps: self.substeps.min(u64::from(u32::MAX)) as u32,
            pressure_iterations_mean: (self.pressure / n) as f32,
            pressure_iterations_max: self.pressure_max,
            divergence_iterations_mean: (self.divergence / n) as f32,
            divergence_iterations_max: self.divergence_max,
            density_error: last.density_error,
            divergence_error: last.divergence_error,
        })
    }

    /// The summary's line: the run's mean iterations per substep, largest, and the last errors.
    pub fn note(&self) -> Option<String> {
        self.total().map(|run| format!("{} (over {} substeps; errors of the last)", run.line(), self.substeps))
    }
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
    /// The frame's time step (None for a frame without substeps).
    pub step: Option<StepStats>,
    /// DFSPH's iterations and errors of this frame (None for WCSPH).
    pub solver: Option<SolverStats>,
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
    /// The time step over the run (None when no frame advanced).
    pub step: Option<StepSummary>,
}

#[derive(Clone, Debug)]
pub enum Event {
    Started(RunInfo),
    Progress(FrameStats),
    /// Within a long frame, after each chunk of substeps.
    Substeps(SubstepProgress),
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
