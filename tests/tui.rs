//! Tests of the render watcher: the TUI drawn into ratatui's TestBackend, the timing table,
//! the half-block preview, the xterm-256 quantiser, key handling and the plain printer.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::widgets::Widget;
use ratatui::Terminal;

use tidal::progress::{Clock, Command, Event, FrameStats, Health, Preview, RunInfo, StageTiming, Summary};
use tidal::tui::app::{App, StageStats};
use tidal::tui::plain::{progress_line, stage_table_text, summary_line, PlainPrinter};
use tidal::tui::ui::{self, preview_cells, stage_table, xterm256, PreviewWidget, HALF_BLOCK};
use tidal::tui::{ProgressMode, WatchOutcome};

fn info() -> RunInfo {
    RunInfo {
        scene: "cube_drop".into(),
        adapter: "llvmpipe".into(),
        backend: "Vulkan".into(),
        particles: 32768,
        width: 640,
        height: 360,
        pass: "normals".into(),
        out_dir: PathBuf::from("out/cube_drop/normals"),
        frames: 60,
        fps: 30.0,
        substeps: 8,
        dt: 0.000_5,
        hashing: "gpu".into(),
    }
}

fn t(name: &str, ms: f64, gpu: bool) -> StageTiming {
    StageTiming {
        name: name.into(),
        ms,
        clock: if gpu { Clock::Gpu } else { Clock::Host },
    }
}

fn stats(frame: u32, elapsed_ms: u64) -> FrameStats {
    FrameStats {
        frame,
        frames_total: 60,
        sim_time: f64::from(frame + 1) / 30.0,
        steps: u64::from(frame + 1) * 8,
        elapsed: Duration::from_millis(elapsed_ms),
        timings: vec![
            t("cells", 1.0, true),
            t("density", 3.0, true),
            t("forces", 4.0, true),
            t("png", 2.0, false),
        ],
        health: Some(Health {
            dt: 0.000_5,
            max_speed: 2.5,
            cfl: 1.5,
            density_err_max: 0.05,
            density_err_mean: 0.01,
            surface: 1200,
            spray: 7,
            ..Default::default()
        }),
        step: None,
        solver: None,
    }
}

/// A 4x4 image whose every pixel has a distinct colour.
fn image4() -> Preview {
    let mut rgba = Vec::new();
    for y in 0..4u8 {
        for x in 0..4u8 {
            rgba.extend_from_slice(&[x * 60 + 10, y * 60 + 20, 200 - x * 10 - y * 30, 255]);
        }
    }
    Preview {
        width: 4,
        height: 4,
        rgba,
    }
}

fn px(img: &Preview, x: usize, y: usize) -> Color {
    let o = (y * img.width as usize + x) * 4;
    Color::Rgb(img.rgba[o], img.rgba[o + 1], img.rgba[o + 2])
}

fn buffer_text(buf: &Buffer) -> String {
    let mut s = String::new();
    for y in 0..buf.area.height {
        for x in 0..buf.area.width {
            s.push_str(buf[(x, y)].symbol());
        }
        s.push('\n');
    }
    s
}

fn key(code: KeyCode) -> KeyEvent {
    KeyEvent::new(code, KeyModifiers::NONE)
}

fn fed_app() -> App {
    let mut app = App::new(true);
    app.on_event(Event::Started(info()));
    for f in 0..12 {
        app.on_event(Event::Progress(stats(f, u64::from(f + 1) * 500)));
        let preview = (f == 11).then(image4);
        app.on_event(Event::FrameWritten {
            frame: f,
            path: PathBuf::from(format!("f{f:04}.png")),
            preview,
        });
    }
    app.on_event(Event::Log("stage timing via timestamp queries".into()));
    app
}

#[test]
fn tui_screen_shows_run_stages_gauge_eta_and_preview() {
    let app = fed_app();
    let mut term = Terminal::new(TestBackend::new(120, 40)).unwrap();
    term.draw(|f| ui::draw(f, &app)).unwrap();
    let buf = term.backend().buffer().clone();
    let text = buffer_text(&buf);
    for needle in [
        "cube_drop",
        "llvmpipe (Vulkan)",
        "32768",
        "640x360",
        "normals",
        "cells",
        "density",
        "forces",
        "png",
    ] {
        assert!(text.contains(needle), "screen lacks {needle:?}:\n{text}");
    }
    // 12 of 60 frames in 6 s: 20 %, 2 fps, 48 frames left -> 24 s.
    assert!(text.contains("12/60 frames  20%"), "{text}");
    assert!(text.contains("eta 24s"), "{text}");
    assert!(text.contains("2.00 fps"), "{text}");
    assert!(text.contains("steps 96"), "{text}");
    assert!(
        text.contains("stage timing via timestamp queries"),
        "{text}"
    );
    assert!(!text.contains("PAUSED"));

    // The preview: a square block of half-block cells, two image rows per cell row.
    let img = image4();
    let cells: Vec<(u16, u16)> = (0..40)
        .flat_map(|y| (0..120).map(move |x| (x, y)))
        .filter(|&(x, y)| buf[(x, y)].symbol() == HALF_BLOCK)
        .collect();
    assert!(!cells.is_empty(), "no preview cells:\n{text}");
    let (x0, y0) = (
        cells.iter().map(|c| c.0).min().unwrap(),
        cells.iter().map(|c| c.1).min().unwrap(),
    );
    let (x1, y1) = (
        cells.iter().map(|c| c.0).max().unwrap(),
        cells.iter().map(|c| c.1).max().unwrap(),
    );
    let (w, h) = (x1 - x0 + 1, y1 - y0 + 1);
    assert_eq!(
        cells.len(),
        usize::from(w) * usize::from(h),
        "preview is not a rectangle"
    );
    assert_eq!(w % 4, 0, "4 columns scale by a whole factor here");
    assert_eq!(2 * h, w, "aspect kept: {w}x{h} cells for a square image");
    assert_eq!(buf[(x0, y0)].fg, px(&img, 0, 0));
    assert_eq!(buf[(x0, y0)].bg, px(&img, 0, 0));
    assert_eq!(buf[(x1, y1)].fg, px(&img, 3, 3));
    assert_eq!(buf[(x1, y1)].bg, px(&img, 3, 3));
    assert_eq!(buf[(x1, y0)].fg, px(&img, 3, 0));
    assert_eq!(buf[(x0, y1)].bg, px(&img, 0, 3));
    // Health: CFL 1.5 is red, density error 5 % is yellow.
    let find = |s: &str| {
        text.lines()
            .enumerate()
            .find_map(|(y, l)| l.find(s).map(|x| (l[..x].chars().count() as u16, y as u16)))
    };
    let (cx, cy) = find("1.500").expect("CFL value shown");
    assert_eq!(buf[(cx, cy)].fg, Color::Red);
    let (dx, dy) = find("5.00%").expect("density error shown");
    assert_eq!(buf[(dx, dy)].fg, Color::Yellow);
}

#[test]
fn tui_shows_paused_stopping_and_help() {
    let mut app = fed_app();
    let mut term = Terminal::new(TestBackend::new(120, 40)).unwrap();
    assert_eq!(app.on_key(key(KeyCode::Char('p'))), Some(Command::Pause));
    term.draw(|f| ui::draw(f, &app)).unwrap();
    assert!(buffer_text(term.backend().buffer()).contains("PAUSED"));
    assert_eq!(app.on_key(key(KeyCode::Char('?'))), None);
    term.draw(|f| ui::draw(f, &app)).unwrap();
    assert!(buffer_text(term.backend().buffer()).contains("pause / resume"));
    assert_eq!(
        app.on_key(key(KeyCode::Esc)),
        None,
        "Esc closes the help first"
    );
    assert!(!app.show_help);
    assert_eq!(app.on_key(key(KeyCode::Char('q'))), Some(Command::Stop));
    term.draw(|f| ui::draw(f, &app)).unwrap();
    assert!(buffer_text(term.backend().buffer()).contains("stopping after the frame in flight…"));
}

#[test]
fn keys_stop_once_and_toggle_pause() {
    let mut app = App::new(false);
    assert_eq!(app.on_key(key(KeyCode::Char('p'))), Some(Command::Pause));
    assert!(app.paused);
    assert_eq!(app.on_key(key(KeyCode::Char('p'))), Some(Command::Resume));
    assert!(!app.paused);
    assert_eq!(app.on_key(key(KeyCode::Char('x'))), None);
    let mut release = key(KeyCode::Char('q'));
    release.kind = KeyEventKind::Release;
    assert_eq!(app.on_key(release), None, "key releases are ignored");
    assert_eq!(app.on_key(key(KeyCode::Char('q'))), Some(Command::Stop));
    assert_eq!(app.on_key(key(KeyCode::Char('q'))), None);
    assert_eq!(
        app.on_key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)),
        None
    );
    assert_eq!(app.on_key(key(KeyCode::Esc)), None);
    assert_eq!(
        app.on_key(key(KeyCode::Char('p'))),
        None,
        "no pausing once stopping"
    );

    let mut a = App::new(false);
    assert_eq!(
        a.on_key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)),
        Some(Command::Stop)
    );
    let mut b = App::new(false);
    assert_eq!(b.on_key(key(KeyCode::Esc)), Some(Command::Stop));
}

#[test]
fn finished_and_failed_set_the_outcome() {
    let mut app = App::new(false);
    assert!(app.outcome.is_none());
    app.on_event(Event::Finished(Summary {
        frames_written: 3,
        ..Summary::default()
    }));
    assert!(matches!(app.outcome, Some(WatchOutcome::Finished(ref s)) if s.frames_written == 3));
    let mut app = App::new(false);
    app.on_event(Event::Failed("boom".into()));
    assert!(matches!(app.outcome, Some(WatchOutcome::Failed(ref m)) if m == "boom"));
}

#[test]
fn stage_table_renders_exactly() {
    let mut s = StageStats::default();
    s.record(&[t("cells", 1.0, true), t("png", 3.0, false)]);
    s.record(&[
        t("cells", 3.0, true),
        t("png", 3.0, false),
        t("sort", 2.0, true),
    ]);
    // means: cells 2, png 3, sort 1 (ran in one of two frames); shares of 12 ms total.
    assert_eq!(
        s.rows.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(),
        ["cells", "png", "sort"]
    );
    let area = Rect::new(0, 0, 43, 4);
    let mut buf = Buffer::empty(area);
    stage_table(&s).render(area, &mut buf);
    let mut expected = Buffer::with_lines([
        "stage        on       last      mean share%",
        "cells        gpu     3.000     2.000   33.3",
        "png          cpu     3.000     3.000   50.0",
        "sort         gpu     2.000     1.000   16.7",
    ]);
    expected.set_style(
        Rect::new(0, 0, 43, 1),
        Style::default().add_modifier(Modifier::BOLD),
    );
    assert_eq!(buf, expected);
}

#[test]
fn preview_cells_map_two_rows_per_cell() {
    let img = image4();
    let pc = preview_cells(&img, 4, 2, true);
    assert_eq!((pc.width, pc.height), (4, 2));
    for cy in 0..2 {
        for x in 0..4 {
            let (fg, bg) = pc.cells[cy * 4 + x];
            assert_eq!(fg, px(&img, x, 2 * cy), "fg at {x},{cy}");
            assert_eq!(bg, px(&img, x, 2 * cy + 1), "bg at {x},{cy}");
        }
    }
    // Wider panel: aspect kept (4x4 image -> 4 columns x 2 rows), not stretched.
    let pc = preview_cells(&img, 30, 2, true);
    assert_eq!((pc.width, pc.height), (4, 2));
    // Box filter: 2x2 averaging down to 2x2 pixels, one cell.
    let pc = preview_cells(&img, 2, 1, true);
    assert_eq!((pc.width, pc.height), (2, 1));
    // top-left 2x2 block: r = (10+70+10+70)/4 = 40, g = (20+20+80+80)/4 = 50, b = (200+190+170+160)/4 = 180
    assert_eq!(pc.cells[0].0, Color::Rgb(40, 50, 180));
    // 256 colours: same geometry, indexed colours.
    let pc = preview_cells(&img, 4, 2, false);
    assert_eq!(pc.cells[0].0, Color::Indexed(xterm256(10, 20, 200)));
    // Odd number of pixel rows: the last cell row has no lower pixel.
    let tall = Preview {
        width: 1,
        height: 3,
        rgba: vec![255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255],
    };
    let pc = preview_cells(&tall, 1, 2, true);
    assert_eq!(
        pc.cells,
        vec![
            (Color::Rgb(255, 0, 0), Color::Rgb(0, 255, 0)),
            (Color::Rgb(0, 0, 255), Color::Reset)
        ]
    );
    // A wrong byte count gives nothing instead of a panic.
    let bad = Preview {
        width: 4,
        height: 4,
        rgba: vec![0; 10],
    };
    assert!(preview_cells(&bad, 10, 10, true).cells.is_empty());
    let mut buf = Buffer::empty(Rect::new(0, 0, 40, 2));
    PreviewWidget {
        preview: Some(&bad),
        truecolor: true,
    }
    .render(buf.area, &mut buf);
    assert!(buffer_text(&buf).contains("preview unavailable"));
}

#[test]
fn xterm256_quantiser_known_colours() {
    assert_eq!(xterm256(0, 0, 0), 16);
    assert_eq!(xterm256(255, 255, 255), 231);
    assert_eq!(xterm256(255, 0, 0), 196);
    assert_eq!(xterm256(0, 255, 0), 46);
    assert_eq!(xterm256(0, 0, 255), 21);
    assert_eq!(xterm256(95, 135, 175), 67);
    assert_eq!(xterm256(128, 128, 128), 244);
    assert_eq!(xterm256(8, 8, 8), 232);
    assert_eq!(xterm256(238, 238, 238), 255);
    assert_eq!(xterm256(100, 101, 99), 241); // grey 98 is nearer than cube 95
    assert_eq!(xterm256(250, 130, 10), 208); // (255, 135, 0)
    assert!(ui::truecolor_from_env(Some("truecolor")));
    assert!(ui::truecolor_from_env(Some("24bit")));
    assert!(!ui::truecolor_from_env(Some("256")));
    assert!(!ui::truecolor_from_env(None));
}

#[test]
fn progress_mode_parses_and_resolves() {
    assert_eq!("auto".parse::<ProgressMode>().unwrap(), ProgressMode::Auto);
    assert_eq!("TUI".parse::<ProgressMode>().unwrap(), ProgressMode::Tui);
    assert_eq!(
        "plain".parse::<ProgressMode>().unwrap(),
        ProgressMode::Plain
    );
    assert_eq!("none".parse::<ProgressMode>().unwrap(), ProgressMode::None);
    let err = "fancy".parse::<ProgressMode>().unwrap_err().to_string();
    assert!(
        err.contains("fancy") && err.contains("auto, tui, plain, none"),
        "{err}"
    );
    assert_eq!(
        ProgressMode::Auto.resolve_with(true, Some("xterm-256color")),
        ProgressMode::Tui
    );
    assert_eq!(
        ProgressMode::Auto.resolve_with(true, Some("dumb")),
        ProgressMode::Plain
    );
    assert_eq!(
        ProgressMode::Auto.resolve_with(false, Some("xterm")),
        ProgressMode::Plain
    );
    assert_eq!(
        ProgressMode::None.resolve_with(true, None),
        ProgressMode::None
    );
}

#[test]
fn plain_printer_rate_limits_and_writes_no_escape() {
    let mut p = PlainPrinter::new(Vec::new(), Vec::new());
    let t0 = Instant::now();
    p.on_event(&Event::Started(info()), t0).unwrap();
    // 60 frames, 0.25 s apart: a line at 0 s, 1 s, ..., 14 s, plus the last frame at 14.75 s.
    for f in 0..60u32 {
        let now = t0 + Duration::from_millis(250 * u64::from(f));
        let mut s = stats(f, 250 * u64::from(f + 1));
        s.frames_total = 60;
        p.on_event(&Event::Progress(s), now).unwrap();
        p.on_event(
            &Event::FrameWritten {
                frame: f,
                path: "x.png".into(),
                preview: Some(image4()),
            },
            now,
        )
        .unwrap();
    }
    p.on_event(
        &Event::Log("warn: \x1b[31mred\x1b[0m text".into()),
        t0 + Duration::from_secs(15),
    )
    .unwrap();
    let summary = Summary {
        frames_written: 12,
        frames_total: 60,
        out_dir: "out/cube_drop/normals".into(),
        elapsed: Duration::from_millis(3200),
        stopped_early: true,
        timings: vec![t("cells", 1.0, true), t("png", 3.0, false)],
        notes: vec!["video: out/cube_drop/normals.mp4".into()],
        step: None,
    };
    p.on_event(&Event::Finished(summary), t0 + Duration::from_secs(16))
        .unwrap();
    let (out, err) = p.into_inner();
    assert!(
        !out.contains(&0x1b) && !err.contains(&0x1b),
        "escape byte in plain output"
    );
    let err = String::from_utf8(err).unwrap();
    let out = String::from_utf8(out).unwrap();
    let progress: Vec<&str> = err.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(progress.len(), 16, "{err}");
    assert!(progress[0].starts_with("frame 1/60  2%"), "{}", progress[0]);
    assert!(progress[1].starts_with("frame 5/60  8%"), "{}", progress[1]);
    assert_eq!(
        progress[15],
        "frame 60/60  100%  4.00 fps  eta 0s  sim t=2.000s  steps 480"
    );
    assert!(err.contains("warn: [31mred[0m text"), "{err}");
    assert!(err
        .lines()
        .next()
        .unwrap()
        .contains("cube_drop on llvmpipe (Vulkan)"));
    let mut lines = out.lines();
    assert_eq!(
        lines.next(),
        Some("tidal: wrote 12/60 frames to out/cube_drop/normals in 3.2 s (3.75 fps) (stopped)")
    );
    assert_eq!(lines.next(), Some("  video: out/cube_drop/normals.mp4"));
    assert!(out.contains("cells  gpu        1.000   25.0%"), "{out}");
    assert!(out.contains("png    cpu        3.000   75.0%"), "{out}");
    assert!(out.contains("total             4.000  100.0%"), "{out}");
}

#[test]
fn plain_formatters() {
    let s = stats(11, 6000);
    assert_eq!(
        progress_line(&s),
        "frame 12/60  20%  2.00 fps  eta 24s  sim t=0.400s  steps 96"
    );
    let sum = Summary {
        frames_written: 60,
        frames_total: 60,
        out_dir: "o".into(),
        elapsed: Duration::ZERO,
        ..Summary::default()
    };
    assert_eq!(
        summary_line(&sum),
        "tidal: wrote 60/60 frames to o in 0.0 s"
    );
    assert!(stage_table_text(&[]).contains("total"));
}

#[test]
fn watch_none_and_plain_drain_until_finished() {
    for mode in [ProgressMode::None, ProgressMode::Plain] {
        let (etx, erx) = crossbeam_channel::unbounded();
        let (ctx, _crx) = crossbeam_channel::unbounded();
        etx.send(Event::Log("hello".into())).unwrap();
        etx.send(Event::Progress(stats(0, 100))).unwrap();
        etx.send(Event::Failed("device lost".into())).unwrap();
        etx.send(Event::Log("after".into())).unwrap();
        match tidal::tui::watch(mode, erx, ctx) {
            WatchOutcome::Failed(m) => assert_eq!(m, "device lost"),
            other => panic!("{mode:?}: {other:?}"),
        }
        let (etx, erx) = crossbeam_channel::unbounded::<Event>();
        let (ctx, _crx) = crossbeam_channel::unbounded();
        let worker = std::thread::spawn(move || {
            etx.send(Event::Started(info())).unwrap();
            std::thread::sleep(Duration::from_millis(20));
            etx.send(Event::Finished(Summary {
                frames_written: 2,
                ..Summary::default()
            }))
            .unwrap();
        });
        assert!(
            matches!(tidal::tui::watch(mode, erx, ctx), WatchOutcome::Finished(s) if s.frames_written == 2)
        );
        worker.join().unwrap();
        let (etx, erx) = crossbeam_channel::unbounded::<Event>();
        let (ctx, _crx) = crossbeam_channel::unbounded();
        drop(etx);
        assert!(matches!(
            tidal::tui::watch(mode, erx, ctx),
            WatchOutcome::Disconnected
        ));
    }
}
