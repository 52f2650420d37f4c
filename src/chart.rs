//! Small self-contained PNG chart renderer for `tidal bench` results: line charts (optionally
//! with a log2/log10 x axis) and horizontal bar charts, drawn with a built-in 5x7 bitmap font.
//! No font or plotting crates; only `image` for the pixel buffer and PNG encoding.

use std::io::Write;
use std::path::{Path, PathBuf};

use image::{ImageEncoder, Rgb, RgbImage};

use crate::error::{Result, TidalError};

/// One line of a [`LineChart`]. Non-finite points (and, with `log_x`, points with `x <= 0`) are skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub color: [u8; 3],
}

/// A line chart with one polyline (plus square markers) per series and a legend on the right.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    /// Drawn horizontally above the y axis.
    pub y_label: String,
    pub series: Vec<Series>,
    /// Logarithmic x axis; ticks at powers of two (labelled with binary k/M/G suffixes, 16k = 16384)
    /// or, for ranges of three decades or more, at powers of ten (10k, 1M, 10M).
    pub log_x: bool,
}

/// A horizontal bar chart: one bar per category, top to bottom in the given order, each labelled
/// with its value. `y_label` captions the value axis; if it contains `%`, value labels get a `%` suffix.
/// Bars with non-finite values are skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    pub bars: Vec<(String, f64)>,
    pub color: [u8; 3],
}

/// Smallest image size produced; smaller requests (including zero) are clamped up to this.
pub const MIN_WIDTH: u32 = 64;
pub const MIN_HEIGHT: u32 = 48;
/// Largest image size produced (keeps a typo from allocating gigabytes).
pub const MAX_DIM: u32 = 8192;

const WHITE: [u8; 3] = [255, 255, 255];
const TEXT: [u8; 3] = [30, 30, 30];
const AXIS: [u8; 3] = [70, 70, 70];
const GRID: [u8; 3] = [228, 228, 228];
const BORDER: [u8; 3] = [160, 160, 160];

// ---------------------------------------------------------------------------------------------
// Bitmap font: 5 columns x 8 rows per glyph (rows 0..7 are the 5x7 body, row 7 is the descender),
// bit 4 = leftmost column. Cell advance is 6 columns; line height is 8 rows plus spacing.

const GLYPH_W: i64 = 5;
const ADVANCE: i64 = 6;
const GLYPH_H: i64 = 8;

#[rustfmt::skip]
const FONT: [[u8; 8]; 95] = [
    [0x00,0x00,0x00,0x00,0x00,0x00,0x00,0x00], // ' '
    [0x04,0x04,0x04,0x04,0x04,0x00,0x04,0x00], // '!'
    [0x0A,0x0A,0x0A,0x00,0x00,0x00,0x00,0x00], // '"'
    [0x0A,0x0A,0x1F,0x0A,0x1F,0x0A,0x0A,0x00], // '#'
    [0x04,0x0F,0x14,0x0E,0x05,0x1E,0x04,0x00], // '$'
    [0x18,0x19,0x02,0x04,0x08,0x13,0x03,0x00], // '%'
    [0x0C,0x12,0x14,0x08,0x15,0x12,0x0D,0x00], // '&'
    [0x0C,0x04,0x08,0x00,0x00,0x00,0x00,0x00], // '\''
    [0x02,0x04,0x08,0x08,0x08,0x04,0x02,0x00], // '('
    [0x08,0x04,0x02,0x02,0x02,0x04,0x08,0x00], // ')'
    [0x00,0x04,0x15,0x0E,0x15,0x04,0x00,0x00], // '*'
    [0x00,0x04,0x04,0x1F,0x04,0x04,0x00,0x00], // '+'
    [0x00,0x00,0x00,0x00,0x00,0x0C,0x04,0x08], // ','
    [0x00,0x00,0x00,0x1F,0x00,0x00,0x00,0x00], // '-'
    [0x00,0x00,0x00,0x00,0x00,0x0C,0x0C,0x00], // '.'
    [0x00,0x01,0x02,0x04,0x08,0x10,0x00,0x00], // '/'
    [0x0E,0x11,0x13,0x15,0x19,0x11,0x0E,0x00], // '0'
    [0x04,0x0C,0x04,0x04,0x04,0x04,0x0E,0x00], // '1'
    [0x0E,0x11,0x01,0x02,0x04,0x08,0x1F,0x00], // '2'
    [0x1F,0x02,0x04,0x02,0x01,0x11,0x0E,0x00], // '3'
    [0x02,0x06,0x0A,0x12,0x1F,0x02,0x02,0x00], // '4'
    [0x1F,0x10,0x1E,0x01,0x01,0x11,0x0E,0x00], // '5'
    [0x06,0x08,0x10,0x1E,0x11,0x11,0x0E,0x00], // '6'
    [0x1F,0x01,0x02,0x04,0x08,0x08,0x08,0x00], // '7'
    [0x0E,0x11,0x11,0x0E,0x11,0x11,0x0E,0x00], // '8'
    [0x0E,0x11,0x11,0x0F,0x01,0x02,0x0C,0x00], // '9'
    [0x00,0x0C,0x0C,0x00,0x0C,0x0C,0x00,0x00], // ':'
    [0x00,0x0C,0x0C,0x00,0x0C,0x04,0x08,0x00], // ';'
    [0x02,0x04,0x08,0x10,0x08,0x04,0x02,0x00], // '<'
    [0x00,0x00,0x1F,0x00,0x1F,0x00,0x00,0x00], // '='
    [0x08,0x04,0x02,0x01,0x02,0x04,0x08,0x00], // '>'
    [0x0E,0x11,0x01,0x02,0x04,0x00,0x04,0x00], // '?'
    [0x0E,0x11,0x01,0x0D,0x15,0x15,0x0E,0x00], // '@'
    [0x0E,0x11,0x11,0x11,0x1F,0x11,0x11,0x00], // 'A'
    [0x1E,0x11,0x11,0x1E,0x11,0x11,0x1E,0x00], // 'B'
    [0x0E,0x11,0x10,0x10,0x10,0x11,0x0E,0x00], // 'C'
    [0x1C,0x12,0x11,0x11,0x11,0x12,0x1C,0x00], // 'D'
    [0x1F,0x10,0x10,0x1E,0x10,0x10,0x1F,0x00], // 'E'
    [0x1F,0x10,0x10,0x1E,0x10,0x10,0x10,0x00], // 'F'
    [0x0E,0x11,0x10,0x17,0x11,0x11,0x0F,0x00], // 'G'
    [0x11,0x11,0x11,0x1F,0x11,0x11,0x11,0x00], // 'H'
    [0x0E,0x04,0x04,0x04,0x04,0x04,0x0E,0x00], // 'I'
    [0x07,0x02,0x02,0x02,0x02,0x12,0x0C,0x00], // 'J'
    [0x11,0x12,0x14,0x18,0x14,0x12,0x11,0x00], // 'K'
    [0x10,0x10,0x10,0x10,0x10,0x10,0x1F,0x00], // 'L'
    [0x11,0x1B,0x15,0x15,0x11,0x11,0x11,0x00], // 'M'
    [0x11,0x11,0x19,0x15,0x13,0x11,0x11,0x00], // 'N'
    [0x0E,0x11,0x11,0x11,0x11,0x11,0x0E,0x00], // 'O'
    [0x1E,0x11,0x11,0x1E,0x10,0x10,0x10,0x00], // 'P'
    [0x0E,0x11,0x11,0x11,0x15,0x12,0x0D,0x00], // 'Q'
    [0x1E,0x11,0x11,0x1E,0x14,0x12,0x11,0x00], // 'R'
    [0x0F,0x10,0x10,0x0E,0x01,0x01,0x1E,0x00], // 'S'
    [0x1F,0x04,0x04,0x04,0x04,0x04,0x04,0x00], // 'T'
    [0x11,0x11,0x11,0x11,0x11,0x11,0x0E,0x00], // 'U'
    [0x11,0x11,0x11,0x11,0x11,0x0A,0x04,0x00], // 'V'
    [0x11,0x11,0x11,0x15,0x15,0x15,0x0A,0x00], // 'W'
    [0x11,0x11,0x0A,0x04,0x0A,0x11,0x11,0x00], // 'X'
    [0x11,0x11,0x11,0x0A,0x04,0x04,0x04,0x00], // 'Y'
    [0x1F,0x01,0x02,0x04,0x08,0x10,0x1F,0x00], // 'Z'
    [0x0E,0x08,0x08,0x08,0x08,0x08,0x0E,0x00], // '['
    [0x00,0x10,0x08,0x04,0x02,0x01,0x00,0x00], // '\\'
    [0x0E,0x02,0x02,0x02,0x02,0x02,0x0E,0x00], // ']'
    [0x04,0x0A,0x11,0x00,0x00,0x00,0x00,0x00], // '^'
    [0x00,0x00,0x00,0x00,0x00,0x00,0x1F,0x00], // '_'
    [0x08,0x04,0x02,0x00,0x00,0x00,0x00,0x00], // '`'
    [0x00,0x00,0x0E,0x01,0x0F,0x11,0x0F,0x00], // 'a'
    [0x10,0x10,0x16,0x19,0x11,0x11,0x1E,0x00], // 'b'
    [0x00,0x00,0x0E,0x10,0x10,0x11,0x0E,0x00], // 'c'
    [0x01,0x01,0x0D,0x13,0x11,0x11,0x0F,0x00], // 'd'
    [0x00,0x00,0x0E,0x11,0x1F,0x10,0x0E,0x00], // 'e'
    [0x06,0x09,0x08,0x1C,0x08,0x08,0x08,0x00], // 'f'
    [0x00,0x00,0x0F,0x11,0x11,0x0F,0x01,0x0E], // 'g'
    [0x10,0x10,0x16,0x19,0x11,0x11,0x11,0x00], // 'h'
    [0x04,0x00,0x0C,0x04,0x04,0x04,0x0E,0x00], // 'i'
    [0x02,0x00,0x06,0x02,0x02,0x02,0x12,0x0C], // 'j'
    [0x10,0x10,0x12,0x14,0x18,0x14,0x12,0x00], // 'k'
    [0x0C,0x04,0x04,0x04,0x04,0x04,0x0E,0x00], // 'l'
    [0x00,0x00,0x1A,0x15,0x15,0x11,0x11,0x00], // 'm'
    [0x00,0x00,0x16,0x19,0x11,0x11,0x11,0x00], // 'n'
    [0x00,0x00,0x0E,0x11,0x11,0x11,0x0E,0x00], // 'o'
    [0x00,0x00,0x1E,0x11,0x11,0x1E,0x10,0x10], // 'p'
    [0x00,0x00,0x0D,0x13,0x11,0x0F,0x01,0x01], // 'q'
    [0x00,0x00,0x16,0x19,0x10,0x10,0x10,0x00], // 'r'
    [0x00,0x00,0x0E,0x10,0x0E,0x01,0x1E,0x00], // 's'
    [0x08,0x08,0x1C,0x08,0x08,0x09,0x06,0x00], // 't'
    [0x00,0x00,0x11,0x11,0x11,0x13,0x0D,0x00], // 'u'
    [0x00,0x00,0x11,0x11,0x11,0x0A,0x04,0x00], // 'v'
    [0x00,0x00,0x11,0x11,0x15,0x15,0x0A,0x00], // 'w'
    [0x00,0x00,0x11,0x0A,0x04,0x0A,0x11,0x00], // 'x'
    [0x00,0x00,0x11,0x11,0x11,0x0F,0x01,0x0E], // 'y'
    [0x00,0x00,0x1F,0x02,0x04,0x08,0x1F,0x00], // 'z'
    [0x02,0x04,0x04,0x08,0x04,0x04,0x02,0x00], // '{'
    [0x04,0x04,0x04,0x04,0x04,0x04,0x04,0x00], // '|'
    [0x08,0x04,0x04,0x02,0x04,0x04,0x08,0x00], // '}'
    [0x00,0x00,0x08,0x15,0x02,0x00,0x00,0x00], // '~'
];

fn glyph(c: char) -> &'static [u8; 8] {
    let code = c as u32;
    if (32..127).contains(&code) {
        &FONT[(code - 32) as usize]
    } else {
        &FONT[('?' as u32 - 32) as usize]
    }
}

/// Width in pixels of `s` drawn at `scale` (no trailing inter-character gap).
fn text_width(s: &str, scale: i64) -> i64 {
    let n = s.chars().count() as i64;
    if n == 0 {
        0
    } else {
        (n * ADVANCE - (ADVANCE - GLYPH_W)) * scale
    }
}

/// Draws `s` with its top-left corner at (x, y); pixels outside the image are dropped.
fn draw_text(img: &mut RgbImage, x: i64, y: i64, s: &str, scale: i64, color: [u8; 3]) {
    let scale = scale.max(1);
    let mut cx = x;
    for c in s.chars() {
        let g = glyph(c);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..GLYPH_W {
                if bits & (0x10 >> col) != 0 {
                    let px = cx + col * scale;
                    let py = y + row as i64 * scale;
                    fill_rect(img, px, py, px + scale, py + scale, color);
                }
            }
        }
        cx += ADVANCE * scale;
    }
}

/// Shortens `s` (with a trailing "..") so it is at most `max_w` pixels wide at `scale`.
fn fit_text(s: &str, max_w: i64, scale: i64) -> String {
    if text_width(s, scale) <= max_w {
        return s.to_string();
    }
    let max_chars = ((max_w / scale.max(1) + (ADVANCE - GLYPH_W)) / ADVANCE).max(0) as usize;
    if max_chars <= 2 {
        return s.chars().take(max_chars).collect();
    }
    let mut out: String = s.chars().take(max_chars - 2).collect();
    out.push_str("..");
    out
}

// ---------------------------------------------------------------------------------------------
// Raster primitives. All coordinates are i64/f64 and clipped, so out-of-range values never panic.

fn clamp_size(width: u32, height: u32) -> (u32, u32) {
    (width.clamp(MIN_WIDTH, MAX_DIM), height.clamp(MIN_HEIGHT, MAX_DIM))
}

/// Fills the half-open rectangle [x0, x1) x [y0, y1).
fn fill_rect(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, color: [u8; 3]) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (xa, xb) = (x0.min(x1).max(0), x0.max(x1).min(w));
    let (ya, yb) = (y0.min(y1).max(0), y0.max(y1).min(h));
    for y in ya..yb {
        for x in xa..xb {
            img.put_pixel(x as u32, y as u32, Rgb(color));
        }
    }
}

/// One-pixel rectangle outline around [x0, x1) x [y0, y1).
fn stroke_rect(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, color: [u8; 3]) {
    fill_rect(img, x0, y0, x1, y0 + 1, color);
    fill_rect(img, x0, y1 - 1, x1, y1, color);
    fill_rect(img, x0, y0, x0 + 1, y1, color);
    fill_rect(img, x1 - 1, y0, x1, y1, color);
}

fn blend(img: &mut RgbImage, x: i64, y: i64, color: [u8; 3], alpha: f64) {
    if x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 || alpha <= 0.0 {
        return;
    }
    let a = alpha.min(1.0);
    let p = img.get_pixel_mut(x as u32, y as u32);
    for (ch, &c) in p.0.iter_mut().zip(&color) {
        *ch = (*ch as f64 * (1.0 - a) + c as f64 * a).round().clamp(0.0, 255.0) as u8;
    }
}

/// Clip rectangle [x0, x1) x [y0, y1) in pixels.
#[derive(Clone, Copy, Debug)]
struct Rect {
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
}

impl Rect {
    fn w(&self) -> i64 {
        self.x1 - self.x0
    }
    fn h(&self) -> i64 {
        self.y1 - self.y0
    }
}

/// Anti-aliased line segment of the given width (pixel centres at +0.5), clipped to `clip`.
fn draw_segment(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), width: f64, color: [u8; 3], clip: Rect) {
    if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
        return;
    }
    let hw = width * 0.5;
    let pad = hw + 1.0;
    let fx0 = (a.0.min(b.0) - pad).floor().max(clip.x0 as f64);
    let fx1 = (a.0.max(b.0) + pad).ceil().min(clip.x1 as f64);
    let fy0 = (a.1.min(b.1) - pad).floor().max(clip.y0 as f64);
    let fy1 = (a.1.max(b.1) + pad).ceil().min(clip.y1 as f64);
    if fx0 >= fx1 || fy0 >= fy1 {
        return;
    }
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    for py in fy0 as i64..fy1 as i64 {
        for px in fx0 as i64..fx1 as i64 {
            let (cx, cy) = (px as f64 + 0.5, py as f64 + 0.5);
            let t = if len2 > 0.0 { (((cx - a.0) * dx + (cy - a.1) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let (qx, qy) = (a.0 + t * dx - cx, a.1 + t * dy - cy);
            let d = (qx * qx + qy * qy).sqrt();
            let cov = (hw + 0.5 - d).clamp(0.0, 1.0);
            blend(img, px, py, color, cov);
        }
    }
}

/// Solid square marker centred on (x, y), clipped to `clip`.
fn draw_marker(img: &mut RgbImage, x: f64, y: f64, half: i64, color: [u8; 3], clip: Rect) {
    if !(x.is_finite() && y.is_finite()) {
        return;
    }
    let (cx, cy) = (x.floor() as i64, y.floor() as i64);
    let x0 = (cx - half).max(clip.x0);
    let x1 = (cx + half + 1).min(clip.x1);
    let y0 = (cy - half).max(clip.y0);
    let y1 = (cy + half + 1).min(clip.y1);
    if x0 < x1 && y0 < y1 {
        fill_rect(img, x0, y0, x1, y1, color);
    }
}

// ---------------------------------------------------------------------------------------------
// Axis scaling and tick labels.

/// A 1-2-5 step close to `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let exp = raw.log10().floor();
    let base = 10f64.powf(exp);
    let f = raw / base;
    let nf = if f <= 1.0 + 1e-9 {
        1.0
    } else if f <= 2.0 + 1e-9 {
        2.0
    } else if f <= 5.0 + 1e-9 {
        5.0
    } else {
        10.0
    };
    nf * base
}

/// Multiples of a nice step inside [lo, hi], aiming for about `target` ticks.
fn linear_ticks(lo: f64, hi: f64, target: i64) -> (Vec<f64>, f64) {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return (vec![lo], 1.0);
    }
    let step = nice_step(span / target.max(1) as f64);
    let first = (lo / step - 1e-9).ceil();
    let mut ticks = Vec::new();
    if !first.is_finite() {
        return (vec![lo, hi], step);
    }
    for i in 0..200 {
        let v = (first + i as f64) * step;
        if v > hi + step * 1e-9 {
            break;
        }
        ticks.push(if v.abs() < step * 1e-9 { 0.0 } else { v });
    }
    (ticks, step)
}

/// Pads [lo, hi] a little (and widens an empty range) so points do not sit on the plot border.
fn padded_range(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return (0.0, 1.0);
    }
    let (mut lo, mut hi) = (lo, hi);
    if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()) || hi - lo == 0.0 {
        let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        lo -= pad;
        hi += pad;
    }
    let span = hi - lo;
    if !span.is_finite() {
        // Values near f64::MAX of opposite signs: halve instead of padding.
        return (lo * 0.5, hi * 0.5);
    }
    (lo - span * frac, hi + span * frac)
}

/// Formats a tick value; `mag` is the largest magnitude on the axis and `step` the tick spacing.
fn fmt_tick(v: f64, step: f64, mag: f64) -> String {
    let v = if v.abs() < step.abs() * 1e-6 { 0.0 } else { v };
    if mag >= 1e15 || (mag > 0.0 && mag < 1e-3) {
        return format!("{v:.1e}");
    }
    let (div, suffix) = if mag >= 1e9 {
        (1e9, "G")
    } else if mag >= 1e6 {
        (1e6, "M")
    } else if mag >= 1e4 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    let s = step / div;
    let decimals = if s > 0.0 && s.is_finite() { (-(s.log10()) - 1e-9).ceil().clamp(0.0, 6.0) as usize } else { 0 };
    let out = format!("{:.*}", decimals, v / div);
    let out = if out.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') { "0".to_string() } else { out };
    if out == "0" {
        out
    } else {
        format!("{out}{suffix}")
    }
}

/// Decimal count label: 10000 -> "10k", 1e6 -> "1M", 2.5e6 -> "2.5M".
fn fmt_count(v: f64) -> String {
    let a = v.abs();
    let (div, suffix) = if a >= 1e9 {
        (1e9, "G")
    } else if a >= 1e6 {
        (1e6, "M")
    } else if a >= 1e3 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    if a >= 1e15 || (a > 0.0 && a < 1e-3) {
        return format!("{v:.0e}");
    }
    let x = v / div;
    let s = if (x - x.round()).abs() < 1e-9 { format!("{:.0}", x) } else { trim_zeros(&format!("{:.2}", x)) };
    format!("{s}{suffix}")
}

/// Label for 2^e with binary suffixes: 2^14 -> "16k", 2^20 -> "1M", 2^-1 -> "0.5".
fn fmt_pow2(e: i64) -> String {
    match e {
        e if !(-20..60).contains(&e) => format!("2^{e}"),
        e if e >= 30 => format!("{}G", 1u64 << (e - 30)),
        e if e >= 20 => format!("{}M", 1u64 << (e - 20)),
        e if e >= 10 => format!("{}k", 1u64 << (e - 10)),
        e if e >= 0 => format!("{}", 1u64 << e),
        e => trim_zeros(&format!("{:.6}", 2f64.powi(e as i32))),
    }
}

fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// Value label for a bar: about three significant digits, k/M suffixes for large values.
fn fmt_value(v: f64, percent: bool) -> String {
    let a = v.abs();
    if percent && a < 1e4 {
        // Shares of a total: one decimal ("12.3%", "4.0%"), two for small non-zero shares.
        return if a >= 0.05 || a == 0.0 { format!("{v:.1}%") } else { format!("{v:.2}%") };
    }
    let body = if a >= 1e4 {
        fmt_count_sig(v)
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 || a == 0.0 {
        format!("{v:.2}")
    } else if a >= 1e-3 {
        format!("{v:.3}")
    } else {
        format!("{v:.2e}")
    };
    if percent {
        format!("{body}%")
    } else {
        body
    }
}

fn fmt_count_sig(v: f64) -> String {
    let a = v.abs();
    if a >= 1e15 {
        return format!("{v:.2e}");
    }
    let (div, suffix) = if a >= 1e9 {
        (1e9, "G")
    } else if a >= 1e6 {
        (1e6, "M")
    } else {
        (1e3, "k")
    };
    let x = v / div;
    let ax = x.abs();
    let s = if ax >= 100.0 {
        format!("{x:.0}")
    } else if ax >= 10.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.2}")
    };
    format!("{s}{suffix}")
}

/// Tick positions (in axis space) with their labels.
type Ticks = Vec<(f64, String)>;

/// Ticks for a log2-space axis range [lo, hi] (both already log2 of data values).
fn log_ticks(lo: f64, hi: f64, max_ticks: i64) -> Ticks {
    let max_ticks = max_ticks.max(2);
    let l2_10 = 10f64.log2();
    let decades = (hi - lo) / l2_10;
    let (d0, d1) = ((lo / l2_10).ceil() as i64, (hi / l2_10).floor() as i64);
    let n10 = (d1 - d0 + 1).max(0);
    let (e0, e1) = (lo.ceil() as i64, hi.floor() as i64);
    let n2 = (e1 - e0 + 1).max(0);
    let stride2 = ((n2 + max_ticks - 1) / max_ticks).max(1);
    let pow2 = |stride: i64| -> Ticks {
        (e0..=e1).filter(|e| (e - e0) % stride == 0).map(|e| (e as f64, fmt_pow2(e))).collect()
    };
    // Powers of two while they are dense enough to read (every octave or every other one);
    // powers of ten for wide ranges.
    if n2 >= 2 && stride2 <= 2 && (decades < 3.5 || n10 < 2) {
        return pow2(stride2);
    }
    if n10 >= 2 {
        let stride = ((n10 + max_ticks - 1) / max_ticks).max(1);
        return (d0..=d1)
            .filter(|e| (e - d0) % stride == 0)
            .map(|e| (e as f64 * l2_10, fmt_count(10f64.powi(e as i32))))
            .collect();
    }
    if n2 >= 2 {
        return pow2(stride2);
    }
    // Less than an octave or two: nice linear ticks in data space, placed on the log axis.
    let (a, b) = (2f64.powf(lo), 2f64.powf(hi));
    let (vals, _) = linear_ticks(a, b, max_ticks.min(5));
    let mut out: Ticks = vals.into_iter().filter(|v| *v > 0.0).map(|v| (v.log2(), fmt_count(v))).collect();
    if out.is_empty() && n2 == 1 {
        out.push((e0 as f64, fmt_pow2(e0)));
    }
    out
}

/// Maps an axis-space value to pixels: `lo` to `p0`, `hi` to `p1`.
fn map(v: f64, lo: f64, hi: f64, p0: f64, p1: f64) -> f64 {
    let span = hi - lo;
    if !(span.is_finite() && span != 0.0) {
        return (p0 + p1) * 0.5;
    }
    p0 + (v - lo) / span * (p1 - p0)
}

/// Text scale (1 or 2) and title scale for an image of this size.
fn scales(w: u32, h: u32) -> (i64, i64) {
    let s = if w >= 480 && h >= 320 { 2 } else { 1 };
    let ts = if w >= 640 && h >= 400 { 3 } else { s };
    (s, ts)
}

fn draw_title(img: &mut RgbImage, title: &str, ts: i64, pad: i64) -> i64 {
    if title.is_empty() {
        return pad;
    }
    let w = img.width() as i64;
    let t = fit_text(title, w - 2 * pad, ts);
    let x = (w - text_width(&t, ts)) / 2;
    draw_text(img, x.max(0), pad, &t, ts, TEXT);
    pad + GLYPH_H * ts + pad
}

fn draw_no_data(img: &mut RgbImage, plot: Rect, s: i64) {
    let msg = "no data";
    let tw = text_width(msg, s);
    draw_text(img, plot.x0 + (plot.w() - tw) / 2, plot.y0 + (plot.h() - 7 * s) / 2, msg, s, BORDER);
}

// ---------------------------------------------------------------------------------------------
// Line chart.

/// Renders `c` into a `width` x `height` image (clamped to at least 64x48).
pub fn render_line_chart(c: &LineChart, width: u32, height: u32) -> RgbImage {
    let (w, h) = clamp_size(width, height);
    let mut img = RgbImage::from_pixel(w, h, Rgb(WHITE));
    let (s, ts) = scales(w, h);
    let (wi, hi) = (w as i64, h as i64);
    let pad = 5 * s;
    let tick_len = 3 * s;
    let line_h = GLYPH_H * s;

    // Finite points per series, transformed to axis space and sorted by x.
    let data: Vec<Vec<(f64, f64)>> = c
        .series
        .iter()
        .map(|ser| {
            let mut pts: Vec<(f64, f64)> = ser
                .points
                .iter()
                .filter(|(x, y)| x.is_finite() && y.is_finite() && (!c.log_x || *x > 0.0))
                .map(|&(x, y)| (if c.log_x { x.log2() } else { x }, y))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            pts
        })
        .collect();
    let all = || data.iter().flatten();
    let has_data = all().next().is_some();
    let fold = |f: fn(&(f64, f64)) -> f64| -> (f64, f64) {
        all().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)))
    };
    let (xmin, xmax) = if has_data { fold(|p| p.0) } else { (0.0, 1.0) };
    let (mut ymin, ymax) = if has_data { fold(|p| p.1) } else { (0.0, 1.0) };
    if ymin > 0.0 && ymin <= 0.25 * ymax {
        ymin = 0.0;
    }

    // Vertical layout.
    let mut top = draw_title(&mut img, &c.title, ts, pad);
    if !c.y_label.is_empty() {
        let yl = fit_text(&c.y_label, wi - 2 * pad, s);
        draw_text(&mut img, pad, top, &yl, s, TEXT);
        top += line_h + pad;
    }
    top += line_h / 2;
    let mut bottom = hi - pad - line_h - 2 * s - tick_len;
    if !c.x_label.is_empty() {
        bottom -= line_h + pad;
    }
    let plot_h = (bottom - top).max(4);

    // Y ticks (fixed before the left margin can be known).
    let (ylo, yhi) = padded_range(ymin, ymax, 0.05);
    let y_target = (plot_h / (line_h * 3)).clamp(2, 10);
    let (yvals, ystep) = linear_ticks(ylo, yhi, y_target);
    let ymag = ylo.abs().max(yhi.abs());
    let yticks: Ticks = yvals.iter().map(|&v| (v, fmt_tick(v, ystep, ymag))).collect();
    let ylab_w = yticks.iter().map(|(_, l)| text_width(l, s)).max().unwrap_or(0);
    let left = pad + ylab_w + 2 * s + tick_len;

    // Legend (outside the plot, on the right).
    let swatch_w = 10 * s;
    let max_name_w = (wi * 3 / 10 - swatch_w - 3 * pad).max(0);
    let names: Vec<String> = c.series.iter().map(|ser| fit_text(&ser.name, max_name_w, s)).collect();
    let legend_w = if c.series.is_empty() {
        0
    } else {
        pad + swatch_w + pad + names.iter().map(|n| text_width(n, s)).max().unwrap_or(0) + pad
    };
    let right = if legend_w > 0 { legend_w + 2 * pad } else { pad + 3 * ADVANCE * s };
    let plot = Rect { x0: left, y0: top, x1: (wi - right).max(left + 4), y1: top + plot_h };

    // X ticks.
    let x_target = (plot.w() / (ADVANCE * s * 7)).clamp(2, 12);
    let ((xlo, xhi), xticks) = if c.log_x {
        let (lo, hi) = if has_data { (xmin, xmax) } else { (10.0, 20.0) };
        let (lo, hi) = if hi - lo < 1e-9 { (lo - 1.0, hi + 1.0) } else { (lo, hi) };
        let m = (hi - lo) * 0.04;
        let (lo, hi) = (lo - m, hi + m);
        ((lo, hi), log_ticks(lo, hi, x_target))
    } else {
        let (lo, hi) = padded_range(xmin, xmax, 0.04);
        let (vals, step) = linear_ticks(lo, hi, x_target);
        let mag = lo.abs().max(hi.abs());
        ((lo, hi), vals.iter().map(|&v| (v, fmt_tick(v, step, mag))).collect::<Ticks>())
    };
    draw_axes_and_plot(&mut img, c, &data, &names, plot, (xlo, xhi), (ylo, yhi), &xticks, &yticks, s, legend_w);
    if !has_data {
        draw_no_data(&mut img, plot, s);
    }

    if !c.x_label.is_empty() {
        let xl = fit_text(&c.x_label, wi - 2 * pad, s);
        let tw = text_width(&xl, s);
        let x = (plot.x0 + (plot.w() - tw) / 2).clamp(pad.min(wi), (wi - tw - pad).max(0));
        draw_text(&mut img, x, hi - pad - line_h, &xl, s, TEXT);
    }
    img
}

#[allow(clippy::too_many_arguments)]
fn draw_axes_and_plot(
    img: &mut RgbImage,
    c: &LineChart,
    data: &[Vec<(f64, f64)>],
    names: &[String],
    plot: Rect,
    (xlo, xhi): (f64, f64),
    (ylo, yhi): (f64, f64),
    xticks: &Ticks,
    yticks: &Ticks,
    s: i64,
    legend_w: i64,
) {
    let tick_len = 3 * s;
    let (px0, px1) = (plot.x0 as f64, (plot.x1 - 1) as f64);
    let (py0, py1) = ((plot.y1 - 1) as f64, plot.y0 as f64);
    let mx = |v: f64| map(v, xlo, xhi, px0, px1);
    let my = |v: f64| map(v, ylo, yhi, py0, py1);

    // Grid, ticks and tick labels.
    let wi = img.width() as i64;
    let mut last_label_end = i64::MIN;
    for (v, label) in xticks {
        let x = mx(*v).round() as i64;
        if x < plot.x0 || x >= plot.x1 {
            continue;
        }
        fill_rect(img, x, plot.y0, x + 1, plot.y1, GRID);
        fill_rect(img, x, plot.y1, x + 1, plot.y1 + tick_len, AXIS);
        let tw = text_width(label, s);
        let lx = (x - tw / 2).clamp(0, (wi - tw).max(0));
        if lx > last_label_end {
            draw_text(img, lx, plot.y1 + tick_len + 2 * s, label, s, TEXT);
            last_label_end = lx + tw + 2 * s;
        }
    }
    for (v, label) in yticks {
        let y = my(*v).round() as i64;
        if y < plot.y0 || y >= plot.y1 {
            continue;
        }
        fill_rect(img, plot.x0, y, plot.x1, y + 1, GRID);
        fill_rect(img, plot.x0 - tick_len, y, plot.x0, y + 1, AXIS);
        let tw = text_width(label, s);
        draw_text(img, plot.x0 - tick_len - 2 * s - tw, y - (7 * s) / 2, label, s, TEXT);
    }
    // Axes: left and bottom edges of the plot area.
    fill_rect(img, plot.x0 - 1, plot.y0, plot.x0, plot.y1 + 1, AXIS);
    fill_rect(img, plot.x0 - 1, plot.y1, plot.x1, plot.y1 + 1, AXIS);

    // Series.
    let line_w = 2.0;
    let half = s + 1;
    for (ser, pts) in c.series.iter().zip(data) {
        let pix: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (mx(x) + 0.5, my(y) + 0.5)).collect();
        for pair in pix.windows(2) {
            draw_segment(img, pair[0], pair[1], line_w, ser.color, plot);
        }
        for &(x, y) in &pix {
            draw_marker(img, x, y, half, ser.color, plot);
        }
    }

    // Legend box to the right of the plot.
    if legend_w > 0 {
        let pad = 5 * s;
        let row_h = GLYPH_H * s + 3 * s;
        let lx0 = plot.x1 + pad;
        let ly0 = plot.y0;
        let lh = pad + row_h * c.series.len() as i64 + pad - 3 * s;
        let full = Rect { x0: 0, y0: 0, x1: wi, y1: img.height() as i64 };
        fill_rect(img, lx0, ly0, lx0 + legend_w, ly0 + lh, WHITE);
        stroke_rect(img, lx0, ly0, lx0 + legend_w, ly0 + lh, BORDER);
        for (i, (ser, name)) in c.series.iter().zip(names).enumerate() {
            let ty = ly0 + pad + row_h * i as i64;
            let cy = ty as f64 + (7 * s) as f64 / 2.0;
            let sx0 = (lx0 + pad) as f64;
            let sx1 = sx0 + (10 * s) as f64;
            draw_segment(img, (sx0, cy), (sx1, cy), line_w, ser.color, full);
            draw_marker(img, (sx0 + sx1) / 2.0, cy, half, ser.color, full);
            draw_text(img, lx0 + pad + 10 * s + pad, ty, name, s, TEXT);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Bar chart.

/// Renders `c` as horizontal bars into a `width` x `height` image (clamped to at least 64x48).
pub fn render_bar_chart(c: &BarChart, width: u32, height: u32) -> RgbImage {
    let (w, h) = clamp_size(width, height);
    let mut img = RgbImage::from_pixel(w, h, Rgb(WHITE));
    let (s0, ts) = scales(w, h);
    let (wi, hi) = (w as i64, h as i64);
    let percent = c.y_label.contains('%');
    let bars: Vec<(&str, f64)> = c.bars.iter().filter(|(_, v)| v.is_finite()).map(|(n, v)| (n.as_str(), *v)).collect();

    let pad0 = 5 * s0;
    let top = draw_title(&mut img, &c.title, ts, pad0) + pad0;
    // Shrink the label font when rows get too thin for it.
    let rows_h = hi - top - (pad0 * 3 + GLYPH_H * s0 * 2);
    let n = bars.len() as i64;
    let s = if n > 0 && s0 > 1 && rows_h / n < GLYPH_H * s0 + 2 { 1 } else { s0 };
    let pad = 5 * s;
    let line_h = GLYPH_H * s;
    let tick_len = 3 * s;

    let mut bottom = hi - pad - line_h - 2 * s - tick_len;
    if !c.y_label.is_empty() {
        bottom -= line_h + pad;
    }
    let max_cat_w = wi * 35 / 100;
    let cats: Vec<String> = bars.iter().map(|(n, _)| fit_text(n, max_cat_w, s)).collect();
    let cat_w = cats.iter().map(|n| text_width(n, s)).max().unwrap_or(0);
    let labels: Vec<String> = bars.iter().map(|(_, v)| fmt_value(*v, percent)).collect();
    let val_w = labels.iter().map(|l| text_width(l, s)).max().unwrap_or(0);
    let left = pad + cat_w + pad;
    let right = pad + val_w + pad + 2 * ADVANCE * s;
    let plot = Rect { x0: left, y0: top, x1: (wi - right).max(left + 4), y1: bottom.max(top + 4) };

    let (vmin, vmax) = bars.iter().fold((0.0f64, 0.0f64), |(a, b), (_, v)| (a.min(*v), b.max(*v)));
    let (vlo, vhi) = if vmax - vmin > 0.0 && (vmax - vmin).is_finite() {
        let target = (plot.w() / (ADVANCE * s * 7)).clamp(2, 10);
        let step = nice_step((vmax - vmin) / target as f64);
        let lo = if vmin < 0.0 { (vmin / step).floor() * step } else { 0.0 };
        let hi = if vmax > 0.0 { (vmax / step).ceil() * step } else { 0.0 };
        if (hi - lo).is_finite() && hi > lo {
            (lo, hi)
        } else {
            (vmin, vmax)
        }
    } else if vmax - vmin > 0.0 {
        (vmin * 0.5, vmax * 0.5)
    } else {
        (0.0, 1.0)
    };
    let (px0, px1) = (plot.x0 as f64, (plot.x1 - 1) as f64);
    let mx = |v: f64| map(v, vlo, vhi, px0, px1).round() as i64;

    // Value axis: grid, ticks, labels.
    let target = (plot.w() / (ADVANCE * s * 7)).clamp(2, 10);
    let (vals, step) = linear_ticks(vlo, vhi, target);
    let mag = vlo.abs().max(vhi.abs());
    let mut last_end = i64::MIN;
    for v in vals {
        let x = mx(v);
        if x < plot.x0 || x >= plot.x1 {
            continue;
        }
        fill_rect(&mut img, x, plot.y0, x + 1, plot.y1, GRID);
        fill_rect(&mut img, x, plot.y1, x + 1, plot.y1 + tick_len, AXIS);
        let label = fmt_tick(v, step, mag);
        let tw = text_width(&label, s);
        let lx = (x - tw / 2).clamp(0, (wi - tw).max(0));
        if lx > last_end {
            draw_text(&mut img, lx, plot.y1 + tick_len + 2 * s, &label, s, TEXT);
            last_end = lx + tw + 2 * s;
        }
    }
    fill_rect(&mut img, plot.x0, plot.y1, plot.x1, plot.y1 + 1, AXIS);

    // Bars.
    let zero = mx(0.0).clamp(plot.x0, plot.x1 - 1);
    if n == 0 {
        draw_no_data(&mut img, plot, s);
    } else {
        let row = plot.h() as f64 / n as f64;
        let thick = ((row * 0.7).round() as i64).max(1);
        for (i, ((_, v), (cat, label))) in bars.iter().zip(cats.iter().zip(&labels)).enumerate() {
            let cy = plot.y0 + (row * (i as f64 + 0.5)).floor() as i64;
            let y0 = cy - thick / 2;
            let end = mx(*v).clamp(plot.x0, plot.x1 - 1);
            let (a, b) = if end >= zero { (zero, end + 1) } else { (end, zero + 1) };
            if *v != 0.0 {
                fill_rect(&mut img, a, y0, b, y0 + thick, c.color);
            }
            let ty = cy - (7 * s) / 2;
            draw_text(&mut img, plot.x0 - pad - text_width(cat, s), ty, cat, s, TEXT);
            let lx = if *v >= 0.0 { b + 2 * s } else { zero + 1 + 2 * s };
            draw_text(&mut img, lx, ty, label, s, TEXT);
        }
    }
    fill_rect(&mut img, zero, plot.y0, zero + 1, plot.y1 + 1, AXIS);

    if !c.y_label.is_empty() {
        let yl = fit_text(&c.y_label, wi - 2 * pad, s);
        let tw = text_width(&yl, s);
        let x = (plot.x0 + (plot.w() - tw) / 2).clamp(pad.min(wi), (wi - tw - pad).max(0));
        draw_text(&mut img, x, hi - pad - line_h, &yl, s, TEXT);
    }
    img
}

// ---------------------------------------------------------------------------------------------
// Output.

/// Writes `img` as a PNG: encodes into a temporary file next to `path`, then renames it into place,
/// so readers never see a half-written file. The temporary file is removed on failure.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<()> {
    let file_name = path.file_name().ok_or_else(|| {
        TidalError::io(path, std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file path"))
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = dir.join(tmp_name);

    let result =
        write_png_file(img, &tmp, path).and_then(|()| std::fs::rename(&tmp, path).map_err(|e| TidalError::io(path, e)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn write_png_file(img: &RgbImage, tmp: &Path, path: &Path) -> Result<()> {
    let file = std::fs::File::create(tmp).map_err(|e| TidalError::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    image::codecs::png::PngEncoder::new(&mut w)
        .write_image(img.as_raw(), img.width(), img.height(), image::ExtendedColorType::Rgb8)
        .map_err(|e| TidalError::Image { path: path.to_path_buf(), msg: e.to_string() })?;
    w.flush().map_err(|e| TidalError::io(path, e))?;
    let file = w.into_inner().map_err(|e| TidalError::io(path, e.into_error()))?;
    file.sync_all().map_err(|e| TidalError::io(path, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(0.13), 0.2);
        assert_eq!(nice_step(3.0), 5.0);
        assert_eq!(nice_step(7.0), 10.0);
        assert_eq!(nice_step(1.0), 1.0);
    }

    #[test]
    fn labels() {
        assert_eq!(fmt_pow2(14), "16k");
        assert_eq!(fmt_pow2(20), "1M");
        assert_eq!(fmt_count(1e7), "10M");
        assert_eq!(fmt_count(16000.0), "16k");
        assert_eq!(fmt_value(12.34, true), "12.3%");
        assert_eq!(fmt_value(4.0, true), "4.0%");
        assert_eq!(fmt_value(1234.6, false), "1235");
        assert_eq!(fmt_tick(1.0, 1.0, 3.0), "1");
        assert_eq!(fmt_tick(0.5, 0.5, 3.0), "0.5");
        assert_eq!(fmt_tick(2.5, 0.5, 10.0), "2.5");
        assert_eq!(fmt_tick(20000.0, 10000.0, 40000.0), "20k");
        assert_eq!(fmt_tick(-0.0, 0.5, 10.0), "0");
    }

    #[test]
    fn log_ticks_cover_particle_counts() {
        let t = log_ticks((16384f64).log2(), (1e7f64).log2(), 12);
        let labels: Vec<&str> = t.iter().map(|(_, l)| l.as_str()).collect();
        assert!(labels.contains(&"16k") && labels.contains(&"1M"), "{labels:?}");
        let t = log_ticks((1e3f64).log2(), (1e8f64).log2(), 12);
        let labels: Vec<&str> = t.iter().map(|(_, l)| l.as_str()).collect();
        assert!(labels.contains(&"10M") && labels.contains(&"1k"), "{labels:?}");
    }
}
