//! Drawing of the watcher screen: run header, progress gauge, per-stage timing table and share
//! bar chart (the paper's Figure 3, live), frame-time sparkline, health panel, half-block
//! preview of the latest frame, log lines and a help overlay. Everything here is a pure
//! function of `App` and the area it is given.

use ratatui::buffer::Buffer;
use ratatui::layout::{Alignment, Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Bar, BarChart, BarGroup, Block, Borders, Cell, Clear, Gauge, Paragraph, Row, Sparkline, Table,
    Widget,
};
use ratatui::Frame;

use super::app::{fmt_duration, App, StageStats};
use crate::progress::{Clock, CollapseLevel, Health, Preview, StepStats, SubstepProgress};

/// CFL number above which the health panel shows red (explicit integration is unstable).
pub const CFL_RED: f32 = 1.0;
/// Relative density error (fraction, max over particles) above which it shows yellow / red.
pub const DENSITY_ERR_YELLOW: f32 = 0.03;
pub const DENSITY_ERR_RED: f32 = 0.10;

/// The half block: its foreground is the upper image row, its background the lower one.
pub const HALF_BLOCK: &str = "▀";

/// Draws the whole screen.
pub fn draw(frame: &mut Frame, app: &App) {
    let area = frame.area();
    let rows = Layout::vertical([
        Constraint::Length(4),
        Constraint::Length(3),
        Constraint::Length(1),
        Constraint::Min(8),
        Constraint::Length(7),
    ])
    .split(area);
    frame.render_widget(header(app), rows[0]);
    frame.render_widget(gauge(app), rows[1]);
    frame.render_widget(status_line(app), rows[2]);

    let middle =
        Layout::horizontal([Constraint::Percentage(52), Constraint::Percentage(48)]).split(rows[3]);
    let n = app.stages.rows.len() as u16;
    let left =
        Layout::vertical([Constraint::Length(n.max(1) + 3), Constraint::Min(3)]).split(middle[0]);
    frame.render_widget(
        stage_table(&app.stages).block(
            Block::default()
                .borders(Borders::ALL)
                .title(" stages (ms per frame) "),
        ),
        left[0],
    );
    frame.render_widget(share_chart(&app.stages), left[1]);

    let solver_rows = if app.solver.is_some() { 4 } else { 0 };
    let right = Layout::vertical([Constraint::Min(4), Constraint::Length(7), Constraint::Length(4), Constraint::Length(solver_rows)]).split(middle[1]);
    let title = match &app.preview {
        Some(p) => format!(" preview {}x{} ", p.width, p.height),
        None => " preview ".to_string(),
    };
    let block = Block::default().borders(Borders::ALL).title(title);
    let inner = block.inner(right[0]);
    frame.render_widget(block, right[0]);
    frame.render_widget(
        PreviewWidget {
            preview: app.preview.as_ref(),
            truecolor: app.truecolor,
        },
        inner,
    );
    frame.render_widget(health_panel(app.health.as_ref()), right[1]);
    frame.render_widget(step_panel(app.step.as_ref(), app.substeps.as_ref()), right[2]);
    if let Some(s) = &app.solver {
        frame.render_widget(solver_panel(s), right[3]);
    }

    let bottom =
        Layout::horizontal([Constraint::Percentage(40), Constraint::Percentage(60)]).split(rows[4]);
    frame.render_widget(
        frame_time_sparkline(app, bottom[0].width.saturating_sub(2) as usize),
        bottom[0],
    );
    frame.render_widget(
        log_panel(app, bottom[1].height.saturating_sub(2) as usize),
        bottom[1],
    );

    if app.show_help {
        let popup = centered(area, 52, 12);
        frame.render_widget(Clear, popup);
        frame.render_widget(help(), popup);
    }
}

fn header(app: &App) -> Paragraph<'static> {
    let label = Style::default().fg(Color::DarkGray);
    let lines = match &app.info {
        Some(i) => vec![
            Line::from(vec![
                Span::styled("scene ", label),
                Span::styled(
                    i.scene.clone(),
                    Style::default().add_modifier(Modifier::BOLD),
                ),
                Span::styled("  adapter ", label),
                Span::raw(format!("{} ({})", i.adapter, i.backend)),
                Span::styled("  particles ", label),
                Span::raw(i.particles.to_string()),
            ]),
            Line::from(vec![
                Span::styled("image ", label),
                Span::raw(format!("{}x{}", i.width, i.height)),
                Span::styled("  pass ", label),
                Span::raw(i.pass.clone()),
                Span::styled("  out ", label),
                Span::raw(i.out_dir.display().to_string()),
                Span::styled("  hashing ", label),
                Span::raw(i.hashing.clone()),
                Span::styled("  ", label),
                Span::raw(format!(
                    "{} fps, {} substeps of {:.3} ms",
                    i.fps,
                    i.substeps,
                    i.dt * 1000.0
                )),
            ]),
        ],
        None => vec![Line::from("waiting for the run to start…")],
    };
    Paragraph::new(lines).block(
        Block::default()
            .borders(Borders::ALL)
            .title(" tidal render "),
    )
}

/// The gauge label: `12/60 frames  20%`.
pub fn gauge_label(app: &App) -> String {
    let pct = (app.ratio() * 100.0).round() as u32;
    format!(
        "{}/{} frames  {pct}%",
        app.frames_done(),
        app.frames_total()
    )
}

fn gauge(app: &App) -> Gauge<'static> {
    let color = if app.stopping {
        Color::Yellow
    } else if app.paused {
        Color::DarkGray
    } else {
        Color::Cyan
    };
    Gauge::default()
        .block(Block::default().borders(Borders::ALL).title(" progress "))
        .gauge_style(Style::default().fg(color).bg(Color::Black))
        .ratio(app.ratio())
        .label(Span::styled(
            gauge_label(app),
            Style::default()
                .fg(Color::White)
                .add_modifier(Modifier::BOLD),
        ))
}

/// The line under the gauge: elapsed, ETA, rate, simulated time, steps, PAUSED/stopping.
pub fn status_text(app: &App) -> String {
    let eta = app.eta().map(fmt_duration).unwrap_or_else(|| "--".into());
    let fps = app
        .fps()
        .map(|f| format!("{f:.2}"))
        .unwrap_or_else(|| "--".into());
    let (t, steps) = app
        .last
        .as_ref()
        .map(|s| (s.sim_time, s.steps))
        .unwrap_or((0.0, 0));
    format!(
        " elapsed {:.1} s   eta {eta}   {fps} fps   sim t={t:.3} s   steps {steps}",
        app.elapsed().as_secs_f64()
    )
}

fn status_line(app: &App) -> Paragraph<'static> {
    let mut spans = vec![Span::raw(status_text(app))];
    if app.stopping {
        spans.push(Span::styled(
            "   stopping after the frame in flight…",
            Style::default()
                .fg(Color::Yellow)
                .add_modifier(Modifier::BOLD),
        ));
    } else if app.paused {
        spans.push(Span::styled(
            "   PAUSED",
            Style::default()
                .fg(Color::Black)
                .bg(Color::Yellow)
                .add_modifier(Modifier::BOLD),
        ));
    }
    spans.push(Span::styled(
        "   ? help",
        Style::default().fg(Color::DarkGray),
    ));
    Paragraph::new(Line::from(spans))
}

/// The per-stage timing table: stage, GPU/CPU, last ms, mean ms, share %, in arrival order.
/// Header bold; no block (the caller adds one).
pub fn stage_table(stats: &StageStats) -> Table<'static> {
    let shares = stats.shares();
    let right = |s: String| Cell::from(Line::from(s).alignment(Alignment::Right));
    let rows: Vec<Row> = stats
        .rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            Row::new(vec![
                Cell::from(r.name.clone()),
                Cell::from(r.clock.as_str()),
                right(format!("{:.3}", r.last_ms)),
                right(format!("{:.3}", stats.mean_ms(i))),
                right(format!("{:.1}", shares[i])),
            ])
        })
        .collect();
    let header = Row::new(vec![
        Cell::from("stage"),
        Cell::from("on"),
        right("last".into()),
        right("mean".into()),
        right("share%".into()),
    ])
    .style(Style::default().add_modifier(Modifier::BOLD));
    Table::new(
        rows,
        [
            Constraint::Length(12),
            Constraint::Length(3),
            Constraint::Length(9),
            Constraint::Length(9),
            Constraint::Length(6),
        ],
    )
    .header(header)
    .column_spacing(1)
}

/// Horizontal bars of each stage's share of the frame, percent.
pub fn share_chart(stats: &StageStats) -> BarChart<'static> {
    let shares = stats.shares();
    let bars: Vec<Bar> = stats
        .rows
        .iter()
        .zip(&shares)
        .map(|(r, s)| {
            let color = match r.clock {
                Clock::Gpu => Color::Cyan,
                Clock::Wall => Color::Blue,
                Clock::Host => Color::Magenta,
            };
            Bar::default()
                .label(Line::from(r.name.clone()))
                .value((s * 10.0).round() as u64)
                .text_value(format!("{s:.1}%"))
                .style(Style::default().fg(color))
                .value_style(Style::default().fg(Color::Black).bg(color))
        })
        .collect();
    BarChart::default()
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" share of frame (gpu cyan, wall blue, cpu magenta) "),
        )
        .direction(Direction::Horizontal)
        .bar_width(1)
        .bar_gap(0)
        .data(BarGroup::default().bars(&bars))
}

fn frame_time_sparkline(app: &App, width: usize) -> Sparkline<'static> {
    let data: Vec<u64> = app
        .frame_ms
        .iter()
        .rev()
        .take(width.max(1))
        .rev()
        .copied()
        .collect();
    let last = data.last().copied().unwrap_or(0);
    let max = data.iter().copied().max().unwrap_or(0);
    Sparkline::default()
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(format!(" frame time: {last} ms (max {max}) ")),
        )
        .style(Style::default().fg(Color::Green))
        .data(data)
}

/// Style of a CFL number: red above `CFL_RED` or non-finite.
pub fn cfl_style(cfl: f32) -> Style {
    if !cfl.is_finite() || cfl > CFL_RED {
        Style::default().fg(Color::Red).add_modifier(Modifier::BOLD)
    } else {
        Style::default()
    }
}

/// Style of the max density error (fraction): yellow above 3 %, red above 10 % or non-finite.
pub fn density_err_style(err: f32) -> Style {
    if !err.is_finite() || err > DENSITY_ERR_RED {
        Style::default().fg(Color::Red).add_modifier(Modifier::BOLD)
    } else if err > DENSITY_ERR_YELLOW {
        Style::default().fg(Color::Yellow)
    } else {
        Style::default()
    }
}

/// The health panel (dt, max speed, CFL, density error, surface/spray counts).
pub fn health_panel(health: Option<&Health>) -> Paragraph<'static> {
    let block = Block::default().borders(Borders::ALL).title(" health ");
    let Some(h) = health else {
        return Paragraph::new("no particle readback yet").block(block);
    };
    let label = Style::default().fg(Color::DarkGray);
    let lines = vec![
        Line::from(vec![
            Span::styled("dt ", label),
            Span::raw(format!("{:.4} ms", h.dt * 1000.0)),
            Span::styled("   max speed ", label),
            Span::raw(format!("{:.3} m/s", h.max_speed)),
        ]),
        Line::from(vec![
            Span::styled("CFL ", label),
            Span::styled(format!("{:.3}", h.cfl), cfl_style(h.cfl)),
        ]),
        Line::from(vec![
            Span::styled("density error max ", label),
            Span::styled(
                format!("{:.2}%", h.density_err_max * 100.0),
                density_err_style(h.density_err_max),
            ),
            Span::styled("  mean ", label),
            Span::raw(format!("{:.2}%", h.density_err_mean * 100.0)),
        ]),
        Line::from(vec![
            Span::styled("surface ", label),
            Span::raw(h.surface.to_string()),
            Span::styled("   spray ", label),
            Span::raw(h.spray.to_string()),
            Span::styled("   particles ", label),
            Span::raw(h.particles.to_string()),
        ]),
    ];
    let mut lines = lines;
    if let Some(c) = &h.collapse {
        let (word, style) = match c.level {
            CollapseLevel::Healthy => ("ok", Style::default()),
            CollapseLevel::Suspect => ("CROWDED", Style::default().fg(Color::Yellow).add_modifier(Modifier::BOLD)),
            CollapseLevel::Collapsed => ("COLLAPSED", Style::default().fg(Color::Red).add_modifier(Modifier::BOLD)),
        };
        lines.push(Line::from(vec![
            Span::styled("packing ", label),
            Span::styled(word, style),
            Span::styled("  cells/particle ", label),
            Span::raw(format!("{:.2}", c.occupancy)),
            Span::styled("  rho max ", label),
            Span::raw(format!("{:.1}x", c.max_density)),
        ]));
    }
    Paragraph::new(lines).block(block)
}

/// The time step block: the last frame's dt range and substeps, and progress within a long frame.
pub fn step_panel(step: Option<&StepStats>, sub: Option<&SubstepProgress>) -> Paragraph<'static> {
    let block = Block::default().borders(Borders::ALL).title(" time step ");
    let label = Style::default().fg(Color::DarkGray);
    let mut lines = Vec::new();
    if let Some(s) = step {
        lines.push(Line::from(vec![
            Span::styled("dt ", label),
            Span::raw(format!("{:.4}..{:.4} ms", s.dt_min * 1e3, s.dt_max * 1e3)),
            Span::styled("  last ", label),
            Span::raw(format!("{:.4} ms", s.dt_last * 1e3)),
        ]));
    }
    // Two lines fit: within a long frame its progress replaces the last frame's count.
    match (sub, step) {
        (Some(p), _) => lines.push(Line::from(vec![
            Span::styled(format!("frame {} ", p.frame), label),
            Span::raw(format!("substep {}/~{}", p.done, p.total)),
            Span::styled(step.map_or(String::new(), |s| format!("  (last frame {})", s.substeps)), label),
        ])),
        (None, Some(s)) => lines.push(Line::from(vec![Span::styled("substeps ", label), Span::raw(format!("{} in the last frame", s.substeps))])),
        (None, None) => {}
    }
    if lines.is_empty() {
        return Paragraph::new("no frame simulated yet").block(block);
    }
    Paragraph::new(lines).block(block)
}

/// DFSPH's solver block: iterations per substep and final errors of the latest frame.
pub fn solver_panel(s: &crate::progress::SolverStats) -> Paragraph<'static> {
    let label = Style::default().fg(Color::DarkGray);
    let lines = vec![
        Line::from(vec![
            Span::styled("pressure iters ", label),
            Span::raw(format!("{:.1} (max {})", s.pressure_iterations_mean, s.pressure_iterations_max)),
            Span::styled("  density err ", label),
            Span::raw(format!("{:.3}%", s.density_error * 100.0)),
        ]),
        Line::from(vec![
            Span::styled("divergence iters ", label),
            Span::raw(format!("{:.1} (max {})", s.divergence_iterations_mean, s.divergence_iterations_max)),
            Span::styled("  err ", label),
            Span::raw(format!("{:.3}%", s.divergence_error * 100.0)),
        ]),
    ];
    Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(" dfsph "))
}

fn log_panel(app: &App, rows: usize) -> Paragraph<'static> {
    let skip = app.logs.len().saturating_sub(rows);
    let lines: Vec<Line> = app
        .logs
        .iter()
        .skip(skip)
        .map(|l| Line::from(l.clone()))
        .collect();
    Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(" log "))
}

fn help() -> Paragraph<'static> {
    let key = Style::default()
        .fg(Color::Cyan)
        .add_modifier(Modifier::BOLD);
    let lines = vec![
        Line::from(""),
        Line::from(vec![
            Span::styled("  q, Esc, Ctrl-C ", key),
            Span::raw(" stop after the frame in flight"),
        ]),
        Line::from(vec![
            Span::styled("  p, space       ", key),
            Span::raw(" pause / resume the simulation"),
        ]),
        Line::from(vec![
            Span::styled("  ?, h           ", key),
            Span::raw(" show / hide this help"),
        ]),
        Line::from(""),
        Line::from("  Frames already written stay on disk when you"),
        Line::from("  stop; the summary is printed after the screen"),
        Line::from("  closes."),
    ];
    Paragraph::new(lines).block(
        Block::default()
            .borders(Borders::ALL)
            .title(" help (Esc closes) "),
    )
}

fn centered(area: Rect, w: u16, h: u16) -> Rect {
    let w = w.min(area.width);
    let h = h.min(area.height);
    Rect {
        x: area.x + (area.width - w) / 2,
        y: area.y + (area.height - h) / 2,
        width: w,
        height: h,
    }
}

/// Nearest xterm-256 colour index (16..=255: the 6x6x6 cube or the 24-step grey ramp) of an
/// sRGB colour, by squared distance. The 16 system colours are skipped (terminals differ).
pub fn xterm256(r: u8, g: u8, b: u8) -> u8 {
    const LEVELS: [u8; 6] = [0, 95, 135, 175, 215, 255];
    let cube_index = |v: u8| -> usize {
        if v < 48 {
            0
        } else if v < 115 {
            1
        } else {
            ((usize::from(v) - 35) / 40).min(5)
        }
    };
    let dist = |a: [u8; 3], b: [u8; 3]| -> u32 {
        a.iter()
            .zip(&b)
            .map(|(x, y)| (i32::from(*x) - i32::from(*y)).pow(2) as u32)
            .sum()
    };
    let (ri, gi, bi) = (cube_index(r), cube_index(g), cube_index(b));
    let cube = [LEVELS[ri], LEVELS[gi], LEVELS[bi]];
    let cube_code = 16 + 36 * ri + 6 * gi + bi;
    let mean = (u32::from(r) + u32::from(g) + u32::from(b)) / 3;
    let grey_i = ((mean.saturating_sub(3)) / 10).min(23);
    let grey_v = (8 + 10 * grey_i) as u8;
    let grey = [grey_v, grey_v, grey_v];
    if dist([r, g, b], grey) < dist([r, g, b], cube) {
        (232 + grey_i) as u8
    } else {
        cube_code as u8
    }
}

/// A terminal colour for an sRGB pixel: `Rgb` in true colour, else the nearest xterm-256 index.
pub fn term_color(rgb: [u8; 3], truecolor: bool) -> Color {
    if truecolor {
        Color::Rgb(rgb[0], rgb[1], rgb[2])
    } else {
        Color::Indexed(xterm256(rgb[0], rgb[1], rgb[2]))
    }
}

/// Whether `COLORTERM` announces 24-bit colour ("truecolor" or "24bit").
pub fn truecolor_from_env(colorterm: Option<&str>) -> bool {
    matches!(
        colorterm.map(str::to_ascii_lowercase).as_deref(),
        Some("truecolor") | Some("24bit")
    )
}

/// A resampled preview: `width` x `height` terminal cells, row-major (fg = upper pixel,
/// bg = lower pixel; bg is `Color::Reset` below an odd last pixel row).
#[derive(Clone, Debug, PartialEq)]
pub struct PreviewCells {
    pub width: u16,
    pub height: u16,
    pub cells: Vec<(Color, Color)>,
}

/// Fits `img` into `w` x `h` cells keeping its aspect (a half-block cell is one pixel wide and
/// two tall, i.e. square pixels on a ~2:1 cell). Downscaling averages the source box of each
/// target pixel; upscaling repeats pixels. Alpha is ignored (frames are opaque). An image whose
/// `rgba` length is not `width*height*4`, or an empty panel, gives no cells.
pub fn preview_cells(img: &Preview, w: u16, h: u16, truecolor: bool) -> PreviewCells {
    let empty = PreviewCells {
        width: 0,
        height: 0,
        cells: Vec::new(),
    };
    let (iw, ih) = (img.width as usize, img.height as usize);
    if iw == 0 || ih == 0 || w == 0 || h == 0 || img.rgba.len() != iw * ih * 4 {
        return empty;
    }
    let (pw, ph) = (usize::from(w), 2 * usize::from(h));
    let scale = (pw as f64 / iw as f64).min(ph as f64 / ih as f64);
    let tw = ((iw as f64 * scale).floor() as usize).clamp(1, pw);
    let th = ((ih as f64 * scale).floor() as usize).clamp(1, ph);
    let span = |t: usize, n_src: usize, n_dst: usize| -> (usize, usize) {
        let a = t * n_src / n_dst;
        let b = ((t + 1) * n_src / n_dst).max(a + 1).min(n_src);
        (a, b)
    };
    let pixel = |tx: usize, ty: usize| -> [u8; 3] {
        let (x0, x1) = span(tx, iw, tw);
        let (y0, y1) = span(ty, ih, th);
        let mut sum = [0u64; 3];
        for y in y0..y1 {
            for x in x0..x1 {
                let o = (y * iw + x) * 4;
                for (acc, v) in sum.iter_mut().zip(&img.rgba[o..o + 3]) {
                    *acc += u64::from(*v);
                }
            }
        }
        let n = ((x1 - x0) * (y1 - y0)) as u64;
        sum.map(|s| ((s + n / 2) / n) as u8)
    };
    let rows = th.div_ceil(2);
    let mut cells = Vec::with_capacity(rows * tw);
    for cy in 0..rows {
        for x in 0..tw {
            let fg = term_color(pixel(x, 2 * cy), truecolor);
            let bg = if 2 * cy + 1 < th {
                term_color(pixel(x, 2 * cy + 1), truecolor)
            } else {
                Color::Reset
            };
            cells.push((fg, bg));
        }
    }
    PreviewCells {
        width: tw as u16,
        height: rows as u16,
        cells,
    }
}

/// Draws a `Preview` with half blocks, centred in its area.
pub struct PreviewWidget<'a> {
    pub preview: Option<&'a Preview>,
    pub truecolor: bool,
}

impl Widget for PreviewWidget<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let Some(img) = self.preview else {
            Paragraph::new("no frame yet").render(area, buf);
            return;
        };
        let pc = preview_cells(img, area.width, area.height, self.truecolor);
        if pc.cells.is_empty() {
            Paragraph::new(format!(
                "preview unavailable ({}x{}, {} bytes)",
                img.width,
                img.height,
                img.rgba.len()
            ))
            .render(area, buf);
            return;
        }
        let x0 = area.x + (area.width - pc.width) / 2;
        let y0 = area.y + (area.height - pc.height) / 2;
        for cy in 0..pc.height {
            for cx in 0..pc.width {
                let (fg, bg) = pc.cells[usize::from(cy) * usize::from(pc.width) + usize::from(cx)];
                buf[(x0 + cx, y0 + cy)]
                    .set_symbol(HALF_BLOCK)
                    .set_fg(fg)
                    .set_bg(bg);
            }
        }
    }
}
