//! Watchers of a `tidal render` run: a full-screen terminal UI (ratatui + crossterm), plain
//! progress lines, or nothing. The run itself happens on a worker thread that owns the GPU and
//! talks to the watcher only through `progress::Event` / `progress::Command` channels.

pub mod app;
pub mod plain;
pub mod ui;

use std::io::{IsTerminal, Write};
use std::panic::PanicHookInfo;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError};
use crossterm::event::{self as term_event, Event as TermEvent};
use crossterm::terminal::{
    disable_raw_mode, enable_raw_mode, EnterAlternateScreen, LeaveAlternateScreen,
};
use crossterm::{cursor, execute};
use ratatui::backend::CrosstermBackend;
use ratatui::Terminal;

pub use app::{App, WatchOutcome};
pub use plain::PlainPrinter;

use crate::error::TidalError;
use crate::progress::{Command, Event};

/// How long one input poll waits, so keys are answered quickly even when frames take seconds.
pub const INPUT_POLL: Duration = Duration::from_millis(100);
/// Least time between two redraws (at most ~10 per second).
pub const REDRAW_INTERVAL: Duration = Duration::from_millis(100);
/// Redraw at least this often so the elapsed clock keeps moving.
const IDLE_REDRAW: Duration = Duration::from_millis(500);
/// Events handled per loop turn before input is looked at again.
const EVENTS_PER_TURN: usize = 256;

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// `Tui` when stdout is a terminal (and TERM is not "dumb"), else `Plain`.
    Auto,
    Tui,
    Plain,
    None,
}

impl FromStr for ProgressMode {
    type Err = TidalError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" => Ok(ProgressMode::Auto),
            "tui" => Ok(ProgressMode::Tui),
            "plain" => Ok(ProgressMode::Plain),
            "none" => Ok(ProgressMode::None),
            _ => Err(TidalError::Usage(format!(
                "invalid progress mode {s:?}; allowed values: auto, tui, plain, none"
            ))),
        }
    }
}

impl ProgressMode {
    /// Resolves `Auto` from this process's stdout and `TERM`; other modes are returned as-is.
    pub fn resolve(self) -> ProgressMode {
        let term = std::env::var("TERM").ok();
        self.resolve_with(std::io::stdout().is_terminal(), term.as_deref())
    }

    /// `resolve` with the facts given: `Auto` becomes `Tui` when `stdout_is_tty` and `term` is
    /// not "dumb", else `Plain`.
    pub fn resolve_with(self, stdout_is_tty: bool, term: Option<&str>) -> ProgressMode {
        match self {
            ProgressMode::Auto if stdout_is_tty && term != Some("dumb") => ProgressMode::Tui,
            ProgressMode::Auto => ProgressMode::Plain,
            m => m,
        }
    }
}

/// Runs the watcher on the current thread until the worker sends `Finished` or `Failed` (or the
/// channel closes) and returns how the run ended. `Tui` takes the terminal (alternate screen,
/// raw mode) and restores it in every case, then prints the summary line to stdout; if the
/// terminal cannot be set up it falls back to plain output. `Auto` is resolved first. The
/// failure message of `Failed` is never printed here: the caller reports it.
pub fn watch(
    mode: ProgressMode,
    events: Receiver<Event>,
    commands: Sender<Command>,
) -> WatchOutcome {
    match mode.resolve() {
        ProgressMode::Tui => watch_tui(&events, &commands),
        ProgressMode::Plain | ProgressMode::Auto => watch_plain(&events),
        ProgressMode::None => drain(&events),
    }
}

/// Receives until the run ends, showing nothing.
fn drain(events: &Receiver<Event>) -> WatchOutcome {
    for ev in events.iter() {
        match ev {
            Event::Finished(s) => return WatchOutcome::Finished(s),
            Event::Failed(m) => return WatchOutcome::Failed(m),
            _ => {}
        }
    }
    WatchOutcome::Disconnected
}

/// Plain lines to stdout/stderr; if writing fails (closed pipe) it keeps draining silently.
fn watch_plain(events: &Receiver<Event>) -> WatchOutcome {
    let mut printer = PlainPrinter::new(std::io::stdout(), std::io::stderr());
    let mut printing = true;
    for ev in events.iter() {
        if printing && printer.on_event(&ev, Instant::now()).is_err() {
            printing = false;
        }
        match ev {
            Event::Finished(s) => return WatchOutcome::Finished(s),
            Event::Failed(m) => return WatchOutcome::Failed(m),
            _ => {}
        }
    }
    WatchOutcome::Disconnected
}

/// True while this process has the terminal in raw mode / alternate screen.
static TERMINAL_TAKEN: AtomicBool = AtomicBool::new(false);

/// Leaves raw mode and the alternate screen and shows the cursor; does nothing when the
/// terminal is not taken, so it is safe to call from the guard, the panic hook and error paths.
fn restore_terminal() {
    if TERMINAL_TAKEN.swap(false, Ordering::SeqCst) {
        let _ = disable_raw_mode();
        let _ = execute!(std::io::stdout(), LeaveAlternateScreen, cursor::Show);
    }
}

type PanicHook = Arc<dyn Fn(&PanicHookInfo<'_>) + Send + Sync + 'static>;

/// Owns the terminal while the TUI runs: restores it on drop and puts the previous panic hook
/// back.
struct TerminalGuard {
    previous_hook: PanicHook,
}

impl TerminalGuard {
    fn take() -> std::io::Result<TerminalGuard> {
        let previous_hook: PanicHook = Arc::from(std::panic::take_hook());
        let chained = previous_hook.clone();
        std::panic::set_hook(Box::new(move |info| {
            restore_terminal();
            chained(info);
        }));
        let guard = TerminalGuard { previous_hook };
        TERMINAL_TAKEN.store(true, Ordering::SeqCst);
        enable_raw_mode()?;
        execute!(std::io::stdout(), EnterAlternateScreen, cursor::Hide)?;
        Ok(guard)
    }
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        restore_terminal();
        if !std::thread::panicking() {
            let _ours = std::panic::take_hook();
            let previous = self.previous_hook.clone();
            std::panic::set_hook(Box::new(move |info| previous(info)));
        }
    }
}

fn watch_tui(events: &Receiver<Event>, commands: &Sender<Command>) -> WatchOutcome {
    let truecolor = ui::truecolor_from_env(std::env::var("COLORTERM").ok().as_deref());
    let mut app = App::new(truecolor);
    let result = {
        match TerminalGuard::take() {
            Ok(guard) => {
                let r = run_tui(&mut app, events, commands);
                drop(guard);
                r
            }
            Err(e) => {
                restore_terminal();
                Err(e)
            }
        }
    };
    let outcome = match result {
        Ok(Some(outcome)) => outcome,
        // A panic hook already gave the terminal back and printed the panic; keep draining.
        Ok(None) => watch_plain(events),
        Err(e) => {
            eprintln!("tidal: terminal UI failed ({e}); continuing with plain progress");
            match app.outcome.take() {
                Some(o) => o,
                None => watch_plain(events),
            }
        }
    };
    if let WatchOutcome::Finished(s) = &outcome {
        let mut out = std::io::stdout();
        let _ = writeln!(out, "{}", plain::summary_line(s));
        for note in &s.notes {
            let _ = writeln!(out, "  {}", app::sanitize(note));
        }
        let _ = out.flush();
    }
    outcome
}

/// The TUI loop: handle pending events, redraw when due, poll keys for up to `INPUT_POLL`.
/// `Ok(None)` when a panic hook restored the terminal under it.
fn run_tui(
    app: &mut App,
    events: &Receiver<Event>,
    commands: &Sender<Command>,
) -> std::io::Result<Option<WatchOutcome>> {
    let mut terminal = Terminal::new(CrosstermBackend::new(std::io::stdout()))?;
    terminal.clear()?;
    let mut last_draw: Option<Instant> = None;
    let mut dirty = true;
    loop {
        app.tick(Instant::now());
        for _ in 0..EVENTS_PER_TURN {
            match events.try_recv() {
                Ok(ev) => {
                    app.on_event(ev);
                    dirty = true;
                    if let Some(outcome) = app.outcome.take() {
                        return Ok(Some(outcome));
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return Ok(Some(WatchOutcome::Disconnected)),
            }
        }
        if !TERMINAL_TAKEN.load(Ordering::SeqCst) {
            // A panic hook gave the terminal back (a panicking thread): stop drawing.
            return Ok(None);
        }
        let now = Instant::now();
        let since = last_draw.map(|t| now.saturating_duration_since(t));
        let due = match since {
            None => true,
            Some(s) => (dirty && s >= REDRAW_INTERVAL) || s >= IDLE_REDRAW,
        };
        if due {
            app.tick(now);
            terminal.draw(|f| ui::draw(f, app))?;
            last_draw = Some(now);
            dirty = false;
        }
        let wait = if events.is_empty() {
            INPUT_POLL
        } else {
            Duration::ZERO
        };
        if term_event::poll(wait)? {
            match term_event::read()? {
                TermEvent::Key(key) => {
                    if let Some(cmd) = app.on_key(key) {
                        // A worker that already ended cannot take commands; its events still drain.
                        let _ = commands.send(cmd);
                    }
                    dirty = true;
                }
                TermEvent::Resize(_, _) => {
                    terminal.autoresize()?;
                    dirty = true;
                }
                _ => {}
            }
        }
    }
}
