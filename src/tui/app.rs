//! State of the terminal watcher: everything the screen shows, updated from worker `Event`s and
//! key presses. Pure (no terminal, no clock of its own), so it can be driven from tests.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

use crate::progress::{Command, Event, FrameStats, Health, Preview, RunInfo, StepStats, SubstepProgress, Summary};

/// How many frame times the sparkline keeps.
pub const FRAME_TIME_HISTORY: usize = 240;
/// How many log lines are kept (the screen shows the newest that fit).
pub const LOG_HISTORY: usize = 200;

pub use crate::progress::{StageStat, StageStats};

/// How a watch ended.
#[derive(Clone, Debug)]
pub enum WatchOutcome {
    /// The worker sent `Finished`.
    Finished(Summary),
    /// The worker sent `Failed` with this message.
    Failed(String),
    /// The channel closed without `Finished` or `Failed` (the worker died).
    Disconnected,
}

/// Everything the TUI shows.
#[derive(Clone, Debug, Default)]
pub struct App {
    pub info: Option<RunInfo>,
    /// The latest `Progress` event.
    pub last: Option<FrameStats>,
    /// `FrameWritten` events received.
    pub frames_written: u32,
    pub last_path: Option<std::path::PathBuf>,
    pub stages: StageStats,
    /// Wall time between consecutive `Progress` events, ms (newest last).
    pub frame_ms: VecDeque<u64>,
    /// The latest health report (not every frame carries one).
    pub health: Option<Health>,
    /// The latest frame's time step, and progress within the frame in flight (long frames).
    pub step: Option<StepStats>,
    pub substeps: Option<SubstepProgress>,
    /// DFSPH's iterations and errors of the latest frame.
    pub solver: Option<crate::progress::SolverStats>,
    pub preview: Option<Preview>,
    pub logs: VecDeque<String>,
    pub paused: bool,
    /// `Command::Stop` was sent.
    pub stopping: bool,
    pub show_help: bool,
    /// Use 24-bit colour for the preview; else the xterm-256 palette.
    pub truecolor: bool,
    /// Set once `Finished` or `Failed` arrives.
    pub outcome: Option<WatchOutcome>,
    /// The watcher's clock, set by `tick`; `None` in tests (then elapsed is the worker's).
    pub now: Option<Instant>,
    /// `now` when the latest `Progress` arrived.
    progress_at: Option<Instant>,
}

impl App {
    pub fn new(truecolor: bool) -> Self {
        App {
            truecolor,
            ..App::default()
        }
    }

    /// Advances the watcher's clock (used only to keep the elapsed time ticking between frames).
    pub fn tick(&mut self, now: Instant) {
        self.now = Some(now);
    }

    pub fn on_event(&mut self, event: Event) {
        match event {
            Event::Started(info) => self.info = Some(info),
            Event::Progress(stats) => {
                let prev = self
                    .last
                    .as_ref()
                    .map(|s| s.elapsed)
                    .unwrap_or(Duration::ZERO);
                let dt = stats.elapsed.saturating_sub(prev);
                if self.frame_ms.len() == FRAME_TIME_HISTORY {
                    self.frame_ms.pop_front();
                }
                self.frame_ms
                    .push_back(dt.as_millis().min(u128::from(u64::MAX)) as u64);
                self.stages.record(&stats.timings);
                if let Some(h) = &stats.health {
                    self.health = Some(h.clone());
                }
                if stats.step.is_some() {
                    self.step = stats.step;
                }
                self.substeps = None;
                if stats.solver.is_some() {
                    self.solver = stats.solver;
                }
                self.progress_at = self.now;
                self.last = Some(stats);
            }
            Event::Substeps(p) => self.substeps = Some(p),
            Event::FrameWritten { path, preview, .. } => {
                self.frames_written += 1;
                self.last_path = Some(path);
                if let Some(p) = preview {
                    self.preview = Some(p);
                }
            }
            Event::Log(msg) => {
                for line in msg.lines() {
                    if self.logs.len() == LOG_HISTORY {
                        self.logs.pop_front();
                    }
                    self.logs.push_back(sanitize(line));
                }
            }
            Event::Finished(summary) => self.outcome = Some(WatchOutcome::Finished(summary)),
            Event::Failed(msg) => self.outcome = Some(WatchOutcome::Failed(msg)),
        }
    }

    /// Handles a key press; returns the command to send to the worker, if any.
    /// q, Esc and Ctrl-C stop (once; Esc first closes the help overlay), p toggles pause,
    /// ? toggles help.
    pub fn on_key(&mut self, key: KeyEvent) -> Option<Command> {
        if key.kind == KeyEventKind::Release {
            return None;
        }
        let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
        match key.code {
            KeyCode::Char('c') if ctrl => self.stop(),
            KeyCode::Esc if self.show_help => {
                self.show_help = false;
                None
            }
            KeyCode::Char('q') | KeyCode::Char('Q') | KeyCode::Esc => self.stop(),
            KeyCode::Char('p') | KeyCode::Char('P') | KeyCode::Char(' ') => {
                if self.stopping {
                    return None;
                }
                self.paused = !self.paused;
                Some(if self.paused {
                    Command::Pause
                } else {
                    Command::Resume
                })
            }
            KeyCode::Char('?') | KeyCode::Char('h') => {
                self.show_help = !self.show_help;
                None
            }
            _ => None,
        }
    }

    fn stop(&mut self) -> Option<Command> {
        if self.stopping {
            return None;
        }
        self.stopping = true;
        Some(Command::Stop)
    }

    /// Total frames of the run (from `Started`, else from the latest `Progress`).
    pub fn frames_total(&self) -> u32 {
        match (&self.info, &self.last) {
            (Some(i), _) if i.frames > 0 => i.frames,
            (_, Some(s)) => s.frames_total,
            _ => 0,
        }
    }

    /// Frames done: written frames, or simulated ones when no frame output reports writes.
    pub fn frames_done(&self) -> u32 {
        let simulated = self
            .last
            .as_ref()
            .map(|s| s.frame.saturating_add(1))
            .unwrap_or(0);
        self.frames_written.max(simulated)
    }

    /// Fraction done in [0, 1].
    pub fn ratio(&self) -> f64 {
        let total = self.frames_total();
        if total == 0 {
            0.0
        } else {
            (f64::from(self.frames_done()) / f64::from(total)).clamp(0.0, 1.0)
        }
    }

    /// Wall-clock time since the run started: the worker's at the latest frame, plus the
    /// watcher's clock since then.
    pub fn elapsed(&self) -> Duration {
        let base = self
            .last
            .as_ref()
            .map(|s| s.elapsed)
            .unwrap_or(Duration::ZERO);
        match (self.now, self.progress_at) {
            (Some(now), Some(at)) => base + now.saturating_duration_since(at),
            _ => base,
        }
    }

    /// Frames per second so far (worker's clock at the latest frame).
    pub fn fps(&self) -> Option<f64> {
        rate(self.frames_done(), self.last.as_ref()?.elapsed)
    }

    /// Estimated time to the last frame at the mean rate so far.
    pub fn eta(&self) -> Option<Duration> {
        let fps = self.fps()?;
        let left = self.frames_total().saturating_sub(self.frames_done());
        Some(Duration::from_secs_f64(f64::from(left) / fps))
    }
}

/// Frames per second, `None` until there is a frame and some time.
pub fn rate(frames: u32, elapsed: Duration) -> Option<f64> {
    let s = elapsed.as_secs_f64();
    (frames > 0 && s > 0.0).then(|| f64::from(frames) / s)
}

/// Short human duration: `19s`, `3m 05s`, `1h 02m`.
pub fn fmt_duration(d: Duration) -> String {
    let s = d.as_secs();
    if s < 60 {
        format!("{s}s")
    } else if s < 3600 {
        format!("{}m {:02}s", s / 60, s % 60)
    } else {
        format!("{}h {:02}m", s / 3600, (s % 3600) / 60)
    }
}

/// Drops control characters (escape sequences from a message must not reach the terminal).
pub fn sanitize(s: &str) -> String {
    s.chars()
        .filter(|c| !c.is_control() || *c == '\t')
        .map(|c| if c == '\t' { ' ' } else { c })
        .collect()
}
