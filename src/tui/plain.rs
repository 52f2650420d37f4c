//! Plain line output for `--progress plain` (pipes, CI logs, dumb terminals). Progress and log
//! lines go to stderr (at most one progress line per second, plus the last frame); the final
//! summary line and per-stage table go to stdout. Never writes an escape code.

use std::io::Write;
use std::time::{Duration, Instant};

use super::app::{fmt_duration, rate, sanitize};
use crate::progress::{Event, FrameStats, StageTiming, SubstepProgress, Summary};

/// Least time between two progress lines.
pub const PROGRESS_INTERVAL: Duration = Duration::from_secs(1);

/// The one-line run summary, e.g.
/// `tidal: wrote 12/60 frames to out/cube_drop/normals in 3.2 s (stopped)`.
pub fn summary_line(s: &Summary) -> String {
    let mut line = format!(
        "tidal: wrote {}/{} frames to {} in {:.1} s",
        s.frames_written,
        s.frames_total,
        s.out_dir.display(),
        s.elapsed.as_secs_f64()
    );
    if let Some(fps) = rate(s.frames_written, s.elapsed) {
        line.push_str(&format!(" ({fps:.2} fps)"));
    }
    if s.stopped_early {
        line.push_str(" (stopped)");
    }
    sanitize(&line)
}

/// The per-stage table of mean ms per frame and share of the summed stage times, with a total.
pub fn stage_table_text(timings: &[StageTiming]) -> String {
    let total: f64 = timings.iter().map(|t| t.ms).filter(|m| m.is_finite()).sum();
    let width = timings
        .iter()
        .map(|t| t.name.chars().count())
        .max()
        .unwrap_or(0)
        .max(5);
    let mut out = format!(
        "{:<width$}  on    {:>10}  {:>6}\n",
        "stage", "mean ms", "share"
    );
    for t in timings {
        let share = if total > 0.0 {
            100.0 * t.ms / total
        } else {
            0.0
        };
        out.push_str(&format!(
            "{:<width$}  {:<4}  {:>10.3}  {:>5.1}%\n",
            sanitize(&t.name),
            t.clock.as_str(),
            t.ms,
            share
        ));
    }
    out.push_str(&format!(
        "{:<width$}        {:>10.3}  {:>5.1}%\n",
        "total",
        total,
        if total > 0.0 { 100.0 } else { 0.0 }
    ));
    out
}

/// Progress within a long frame: `frame 3: substep 2400/~10000`.
pub fn substep_line(p: &SubstepProgress) -> String {
    format!("frame {}: substep {}/~{}", p.frame, p.done, p.total)
}

/// One progress line: `frame 12/60  20%  2.40 fps  eta 19s  sim t=0.400s  steps 480`.
pub fn progress_line(s: &FrameStats) -> String {
    let done = s.frame.saturating_add(1);
    let pct = if s.frames_total > 0 {
        (100.0 * f64::from(done) / f64::from(s.frames_total)).round() as u32
    } else {
        0
    };
    let fps = rate(done, s.elapsed);
    let fps_text = fps
        .map(|f| format!("{f:.2}"))
        .unwrap_or_else(|| "--".into());
    let eta = fps
        .map(|f| {
            fmt_duration(Duration::from_secs_f64(
                f64::from(s.frames_total.saturating_sub(done)) / f,
            ))
        })
        .unwrap_or_else(|| "--".into());
    format!(
        "frame {done}/{}  {pct}%  {fps_text} fps  eta {eta}  sim t={:.3}s  steps {}",
        s.frames_total, s.sim_time, s.steps
    )
}

/// Prints events as plain lines. `err` gets progress and log lines, `out` the summary.
pub struct PlainPrinter<O: Write, E: Write> {
    out: O,
    err: E,
    last_progress: Option<Instant>,
}

impl<O: Write, E: Write> PlainPrinter<O, E> {
    pub fn new(out: O, err: E) -> Self {
        PlainPrinter {
            out,
            err,
            last_progress: None,
        }
    }

    /// Handles one event at time `now` (the clock is injected so rate limiting is testable).
    /// `Failed` prints nothing: the caller reports the error.
    pub fn on_event(&mut self, event: &Event, now: Instant) -> std::io::Result<()> {
        match event {
            Event::Started(i) => writeln!(
                self.err,
                "{}",
                sanitize(&format!(
                    "tidal: {} on {} ({}), {} particles, {}x{} {} pass, {} frames at {} fps, hashing {} -> {}",
                    i.scene,
                    i.adapter,
                    i.backend,
                    i.particles,
                    i.width,
                    i.height,
                    i.pass,
                    i.frames,
                    i.fps,
                    i.hashing,
                    i.out_dir.display()
                ))
            )?,
            Event::Progress(s) => {
                let last_frame = s.frame.saturating_add(1) >= s.frames_total;
                let due = self.last_progress.is_none_or(|t| now.saturating_duration_since(t) >= PROGRESS_INTERVAL);
                if due || last_frame {
                    writeln!(self.err, "{}", progress_line(s))?;
                    self.last_progress = Some(now);
                }
            }
            Event::Substeps(p) => {
                if self.last_progress.is_none_or(|t| now.saturating_duration_since(t) >= PROGRESS_INTERVAL) {
                    writeln!(self.err, "{}", substep_line(p))?;
                    self.last_progress = Some(now);
                }
            }
            Event::FrameWritten { .. } | Event::Failed(_) => {}
            Event::Log(msg) => {
                for line in msg.lines() {
                    writeln!(self.err, "{}", sanitize(line))?;
                }
            }
            Event::Finished(s) => {
                writeln!(self.out, "{}", summary_line(s))?;
                if let Some(step) = &s.step {
                    writeln!(self.out, "  {}", step.line())?;
                }
                for note in &s.notes {
                    writeln!(self.out, "  {}", sanitize(note))?;
                }
                if !s.timings.is_empty() {
                    write!(self.out, "{}", stage_table_text(&s.timings))?;
                }
                self.out.flush()?;
            }
        }
        self.err.flush()
    }

    /// Gives the writers back (tests read what was printed).
    pub fn into_inner(self) -> (O, E) {
        (self.out, self.err)
    }
}
