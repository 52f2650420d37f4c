//! The PNG charts (CPU only, no GPU needed): sizes, where the series' colours land, bars,
//! titles, bad data, atomic saving, the bench report charts and `tidal bench` on the command line.
//! Set TIDAL_CHART_DIR to keep the gallery charts for looking at.

use std::process::Command;

use tidal::bench::{BenchReport, SizeResult, StageRow};
use tidal::chart::{save_png, Axis, BarChart, BarGroup, LineChart, Mark, Orientation, Series, PALETTE};

const RED: [u8; 3] = [220, 40, 40];
const BLUE: [u8; 3] = [30, 90, 200];

fn count_color(img: &image::RgbImage, c: [u8; 3]) -> usize {
    img.pixels().filter(|p| p.0 == c).count()
}

fn is_dark(p: &image::Rgb<u8>) -> bool {
    p.0.iter().all(|&v| v < 100)
}

/// Centroid (x, y) of the pixels of exactly colour `c` in columns [x0, x1).
fn centroid(img: &image::RgbImage, c: [u8; 3], x0: u32, x1: u32) -> Option<(f64, f64)> {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (x, y, p) in img.enumerate_pixels() {
        if p.0 == c && x >= x0 && x < x1 {
            sx += x as f64;
            sy += y as f64;
            n += 1.0;
        }
    }
    (n > 0.0).then(|| (sx / n, sy / n))
}

/// Runs of columns that hold colour `c`, as their centre x (the markers of a series, left to right).
fn column_blobs(img: &image::RgbImage, c: [u8; 3]) -> Vec<f64> {
    column_blobs_in(img, c, 0, img.height())
}

/// [`column_blobs`] counting only rows [y0, y1).
fn column_blobs_in(img: &image::RgbImage, c: [u8; 3], y0: u32, y1: u32) -> Vec<f64> {
    let has = |x: u32| (y0..y1).any(|y| img.get_pixel(x, y).0 == c);
    let mut out = Vec::new();
    let mut start: Option<u32> = None;
    for x in 0..=img.width() {
        match (x < img.width() && has(x), start) {
            (true, None) => start = Some(x),
            (false, Some(s)) => {
                out.push((s + x - 1) as f64 / 2.0);
                start = None;
            }
            _ => {}
        }
    }
    out
}

fn marker_chart(x: Axis, xs: &[f64]) -> LineChart {
    // Unnamed series: no legend, so the only pixels of these colours are the data's.
    let mut c = LineChart::new("markers", x, Axis::linear("y"));
    c.series.push(Series { name: String::new(), points: xs.iter().map(|&x| (x, 5.0)).collect(), color: RED, mark: Mark::Points });
    c.series.push(Series { name: String::new(), points: xs.iter().map(|&x| (x, 1.0)).collect(), color: BLUE, mark: Mark::Points });
    c
}

fn two_lines(log_x: bool) -> LineChart {
    let xs = [16384.0, 65536.0, 262144.0, 1048576.0, 4194304.0, 1e7];
    let x = if log_x { Axis::log("particles") } else { Axis::linear("particles") };
    let mut c = LineChart::new("Step time vs particles", x, Axis::linear("ms / step"));
    c.series.push(Series { name: "gpu".into(), points: xs.iter().map(|&x| (x, x / 1e5)).collect(), color: RED, mark: Mark::LinePoints });
    c.series.push(Series { name: "cpu".into(), points: xs.iter().map(|&x| (x, x / 3e4 + 2.0)).collect(), color: BLUE, mark: Mark::Line });
    c
}

fn stages() -> BarChart {
    let bars = [("cells", 4.0), ("sort", 12.3), ("density", 22.0), ("normals", 8.5), ("forces", 40.1), ("integrate", 2.0), ("spheres", 11.1)];
    let mut c = BarChart::horizontal("Frame time by stage", Axis::linear("share of frame (%)"), bars.iter().map(|b| b.0.to_string()).collect())
        .value_labels("%");
    c.groups.push(BarGroup { name: "share".into(), values: bars.iter().map(|b| b.1).collect(), color: BLUE });
    c
}

#[test]
fn images_have_requested_size() {
    for (w, h) in [(800, 500), (320, 200), (1024, 768), (2100, 2100)] {
        assert_eq!(two_lines(true).render(w, h).expect("line chart").dimensions(), (w, h));
        assert_eq!(stages().render(w, h).expect("bar chart").dimensions(), (w, h));
    }
    assert_eq!(two_lines(true).render(0, 0).expect("clamped").dimensions(), (tidal::chart::MIN_WIDTH, tidal::chart::MIN_HEIGHT));
}

#[test]
fn markers_land_where_the_data_says() {
    // Linear x: points at 1, 2 and 4 are spaced 1:2.
    let img = marker_chart(Axis::linear("x"), &[1.0, 2.0, 4.0]).render(800, 500).expect("render");
    for c in [RED, BLUE] {
        let b = column_blobs(&img, c);
        assert_eq!(b.len(), 3, "three markers of {c:?}: {b:?}");
        let ratio = (b[2] - b[1]) / (b[1] - b[0]);
        assert!((ratio - 2.0).abs() < 0.05, "linear spacing 1:2, got {ratio} from {b:?}");
    }
    // The series at y = 5 is drawn above the one at y = 1.
    let (r, b) = (centroid(&img, RED, 0, 800).unwrap(), centroid(&img, BLUE, 0, 800).unwrap());
    assert!(r.1 + 100.0 < b.1, "red (y=5) should be well above blue (y=1): {r:?} {b:?}");
    // Log x: 10, 100, 1000 are evenly spaced.
    let img = marker_chart(Axis::log("x"), &[10.0, 100.0, 1000.0]).render(800, 500).expect("render");
    let b = column_blobs(&img, RED);
    assert_eq!(b.len(), 3, "{b:?}");
    let ratio = (b[2] - b[1]) / (b[1] - b[0]);
    assert!((ratio - 1.0).abs() < 0.03, "log spacing 1:1, got {ratio} from {b:?}");
    // A fixed range clips points outside it, and a log axis drops values <= 0.
    let img = marker_chart(Axis::log("x").range(5.0, 500.0), &[-1.0, 0.0, 10.0, 100.0, 1000.0]).render(800, 500).expect("render");
    assert_eq!(column_blobs(&img, RED).len(), 2);
}

#[test]
fn lines_follow_the_data_on_either_scale() {
    for log_x in [false, true] {
        let mut chart = two_lines(log_x);
        let img = chart.render(800, 500).expect("render");
        assert!(count_color(&img, RED) > 50, "log_x={log_x}: red pixels missing");
        assert!(count_color(&img, BLUE) > 50, "log_x={log_x}: blue pixels missing");
        // Without legend entries, a rising line starts low on the left and ends high on the right,
        // and the red one (smaller values) ends below the blue one.
        for s in &mut chart.series {
            s.name.clear();
        }
        let img = chart.render(800, 500).expect("render");
        let mut ends = Vec::new();
        for c in [RED, BLUE] {
            let xs: Vec<u32> = img.enumerate_pixels().filter(|p| p.2 .0 == c).map(|p| p.0).collect();
            let (x0, x1) = (*xs.iter().min().unwrap(), *xs.iter().max().unwrap());
            let (l, r) = (centroid(&img, c, x0, x0 + 10).unwrap(), centroid(&img, c, x1 - 10, x1 + 1).unwrap());
            assert!(l.1 > r.1 + 100.0, "log_x={log_x} {c:?}: left end {l:?} should be well below right end {r:?}");
            ends.push(r.1);
        }
        assert!(ends[0] > ends[1], "log_x={log_x}: red ends at {} px, below blue at {} px", ends[0], ends[1]);
    }
}

#[test]
fn dashed_lines_have_gaps() {
    let mut c = LineChart::new("", Axis::linear("x"), Axis::linear("y"));
    c.series.push(Series { name: String::new(), points: vec![(0.0, 1.0), (10.0, 1.0)], color: RED, mark: Mark::Dashed });
    c.series.push(Series { name: String::new(), points: vec![(0.0, 2.0), (10.0, 2.0)], color: BLUE, mark: Mark::Line });
    let img = c.render(800, 500).expect("render");
    let runs = |col: [u8; 3]| {
        let y = centroid(&img, col, 0, 800).unwrap().1.round() as u32;
        let mut runs = 0;
        let mut on = false;
        for x in 0..800 {
            let hit = img.get_pixel(x, y).0 == col;
            if hit && !on {
                runs += 1;
            }
            on = hit;
        }
        runs
    };
    assert!(runs(RED) >= 10, "a dashed line is many dashes: {}", runs(RED));
    assert_eq!(runs(BLUE), 1, "a solid line is one run");
}

/// Per bar (top to bottom), the longest horizontal run of bar-coloured pixels.
fn bar_lengths(img: &image::RgbImage, c: [u8; 3]) -> Vec<u32> {
    let mut bars = Vec::new();
    let mut current: Option<u32> = None;
    for y in 0..img.height() {
        let (mut best, mut run) = (0u32, 0u32);
        for x in 0..img.width() {
            if img.get_pixel(x, y).0 == c {
                run += 1;
                best = best.max(run);
            } else {
                run = 0;
            }
        }
        match (best > 0, current) {
            (true, Some(m)) => current = Some(m.max(best)),
            (true, None) => current = Some(best),
            (false, Some(m)) => {
                bars.push(m);
                current = None;
            }
            (false, None) => {}
        }
    }
    if let Some(m) = current {
        bars.push(m);
    }
    bars
}

#[test]
fn bar_lengths_follow_values() {
    let chart = stages();
    let img = chart.render(800, 500).expect("render");
    let values = &chart.groups[0].values;
    let lens = bar_lengths(&img, BLUE);
    assert_eq!(lens.len(), values.len(), "one coloured run per bar: {lens:?}");
    let longest = *lens.iter().max().unwrap_or(&0) as f64;
    for (i, (&len, &v)) in lens.iter().zip(values).enumerate() {
        // Lengths are proportional to the values (within a pixel or two of anti-aliasing).
        let expect = longest * v / 40.1;
        assert!((len as f64 - expect).abs() <= 2.5, "bar {i} ({v}): {len} px, expected about {expect:.1}: {lens:?}");
    }
    assert!(longest > 300.0, "{lens:?}");
}

#[test]
fn vertical_groups_stand_side_by_side() {
    let mut c = BarChart::vertical("wall s per simulated s", Axis::linear("s / s"), vec!["dam break".into(), "pool".into()]).value_labels(" s");
    c.groups.push(BarGroup { name: "tidal".into(), values: vec![2.0, 1.0], color: RED });
    c.groups.push(BarGroup { name: "reference".into(), values: vec![4.0, 3.0], color: BLUE });
    let img = c.render(800, 500).expect("render");
    // Two bars of each colour (the bottom rows hold bars only); they alternate red, blue, red, blue.
    let (r, b) = (column_blobs_in(&img, RED, 300, 500), column_blobs_in(&img, BLUE, 300, 500));
    assert_eq!((r.len(), b.len()), (2, 2), "{r:?} {b:?}");
    assert!(r[0] < b[0] && b[0] < r[1] && r[1] < b[1], "{r:?} {b:?}");
    // Heights follow the values: the column of each bar's centre, measured from the image.
    let height = |x: f64, c: [u8; 3]| (0..img.height()).filter(|&y| img.get_pixel(x as u32, y).0 == c).count() as f64;
    let (h_r0, h_b0, h_r1, h_b1) = (height(r[0], RED), height(b[0], BLUE), height(r[1], RED), height(b[1], BLUE));
    assert!((h_b0 / h_r0 - 2.0).abs() < 0.03 && (h_b1 / h_r1 - 3.0).abs() < 0.05, "{h_r0} {h_b0} {h_r1} {h_b1}");
}

#[test]
fn degenerate_inputs_do_not_panic() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let series_sets: Vec<Vec<Series>> = vec![
        vec![],
        vec![Series { name: String::new(), points: vec![], color: RED, mark: Mark::Line }],
        vec![Series { name: "one".into(), points: vec![(3.0, 4.0)], color: RED, mark: Mark::LinePoints }],
        vec![Series { name: "flat".into(), points: vec![(1.0, 5.0), (2.0, 5.0), (3.0, 5.0)], color: RED, mark: Mark::Dashed }],
        vec![Series { name: "same x".into(), points: vec![(2.0, 1.0), (2.0, 3.0)], color: RED, mark: Mark::Line }],
        vec![Series {
            name: "bad".into(),
            points: vec![(nan, 1.0), (1.0, inf), (-inf, nan), (2.0, 2.0), (0.0, 1.0), (-5.0, 3.0)],
            color: RED,
            mark: Mark::LinePoints,
        }],
        vec![Series { name: "all bad".into(), points: vec![(nan, nan), (inf, -inf)], color: RED, mark: Mark::Points }],
        vec![Series { name: "huge".into(), points: vec![(-1e308, -1e308), (1e308, 1e308)], color: RED, mark: Mark::Line }],
        vec![Series { name: "tiny".into(), points: vec![(1e-300, 1e-300), (2e-300, 3e-300)], color: RED, mark: Mark::Line }],
        vec![Series { name: "x".repeat(500), points: vec![(1.0, 1.0), (1e12, 2.0)], color: BLUE, mark: Mark::Line }],
    ];
    let sizes = [(0, 0), (1, 1), (64, 48), (100, 3000), (800, 500)];
    for series in series_sets {
        for (x, y) in [(Axis::linear("x"), Axis::linear("y")), (Axis::log("x"), Axis::log("y")), (Axis::linear("x").range(3.0, 3.0), Axis::linear("y").range(nan, 1.0))] {
            let chart = LineChart { title: "t".repeat(300), subtitle: "s".repeat(300), x, y, series: series.clone() };
            for (w, h) in sizes {
                let img = chart.render(w, h).unwrap_or_else(|e| panic!("{w}x{h} {:?}: {e}", chart.series));
                assert!(img.width() >= 64 && img.height() >= 48 && img.width() >= w && img.height() >= h);
            }
        }
    }
    let bar_sets: Vec<Vec<f64>> = vec![vec![], vec![0.0], vec![5.0, 5.0], vec![-3.0, 7.0, nan, inf], vec![nan], vec![f64::MAX, -f64::MAX]];
    for values in bar_sets {
        for orientation in [Orientation::Horizontal, Orientation::Vertical] {
            for value in [Axis::linear("%"), Axis::log("s")] {
                let names: Vec<String> = (0..values.len().max(1)).map(|i| format!("stage{i}")).collect();
                let mut chart = BarChart { orientation, ..BarChart::horizontal("", value, names).value_labels("%") };
                chart.groups.push(BarGroup { name: "a".into(), values: values.clone(), color: BLUE });
                chart.groups.push(BarGroup { name: "b".into(), values: vec![1.0], color: RED });
                for (w, h) in sizes {
                    let img = chart.render(w, h).unwrap_or_else(|e| panic!("{w}x{h} {values:?}: {e}"));
                    assert!(img.width() >= 64 && img.height() >= 48);
                }
            }
        }
    }
    let many = BarChart::horizontal("many", Axis::linear("v"), (0..500).map(|i| format!("stage{i}")).collect()).group("v", (0..500).map(f64::from).collect());
    assert_eq!(many.render(800, 500).expect("500 bars").dimensions(), (800, 500));
}

#[test]
fn an_empty_chart_says_so() {
    let plot_text = |c: &LineChart| {
        let img = c.render(800, 500).expect("render");
        // Grey text pixels in the middle of the image, where the plot area is.
        let mut n = 0;
        for y in 200..300 {
            for x in 300..500 {
                let p = img.get_pixel(x, y).0;
                if p[0] < 200 && p[0] == p[1] && p[1] == p[2] {
                    n += 1;
                }
            }
        }
        n
    };
    let empty = LineChart::new("", Axis::linear("x"), Axis::linear("y"));
    assert!(plot_text(&empty) > 50, "\"no data\" missing in an empty chart");
    assert_eq!(plot_text(&empty.clone().line("", vec![(0.0, 0.0), (1.0, 0.0)])), 0, "no text over a chart with data");
}

#[test]
fn save_png_writes_decodable_file_without_temp_leftovers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("chart.png");
    let img = stages().render(640, 400).expect("render");
    save_png(&img, &path).expect("save_png");
    let back = image::open(&path).expect("decode").to_rgb8();
    assert_eq!(back.dimensions(), (640, 400));
    assert!(back == img, "decoded pixels differ");
    // Overwriting works too.
    save_png(&two_lines(false).render(320, 240).expect("render"), &path).expect("overwrite");
    let entries: Vec<_> = std::fs::read_dir(dir.path()).expect("read_dir").filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
    assert_eq!(entries, vec![std::ffi::OsString::from("chart.png")], "temp file left behind");

    let err = save_png(&img, &dir.path().join("missing-dir").join("x.png")).expect_err("missing directory must fail");
    assert!(err.to_string().contains("missing-dir"), "error should name the path: {err}");
}

#[test]
fn title_text_is_drawn_at_the_top() {
    let band = |img: &image::RgbImage| {
        let w = img.width();
        let mut dark = 0;
        for y in 0..30 {
            for x in w / 4..3 * w / 4 {
                if is_dark(img.get_pixel(x, y)) {
                    dark += 1;
                }
            }
        }
        dark
    };
    let mut chart = two_lines(false);
    assert!(band(&chart.render(800, 500).expect("render")) > 100, "title pixels missing");
    chart.title = String::new();
    assert_eq!(band(&chart.render(800, 500).expect("render")), 0, "nothing dark should be in the top band without a title");
    assert!(band(&stages().render(800, 500).expect("render")) > 100);
}

fn fig9_report() -> BenchReport {
    let mut results = Vec::new();
    for (i, n) in [16384u32, 65536, 262144, 1048576].into_iter().enumerate() {
        for (mode, fps) in [("gpu", 1600.0 - 400.0 * i as f64), ("hybrid", 1200.0 - 350.0 * i as f64)] {
            results.push(SizeResult {
                solver: None,
                particles: n,
                mode: mode.into(),
                frame_ms: 1e3 / fps,
                fps,
                step_gpu_ms: None,
                render_gpu_ms: None,
                stages: vec![StageRow { stage: "density".into(), ms: 0.1, share: 1.0, clock: "gpu".into() }],
                time_step: None,
            });
        }
    }
    BenchReport {
        adapter: "Test GPU".into(),
        backend: "Vulkan".into(),
        what: "figure9".into(),
        pass: "normals".into(),
        scene: "cube_drop".into(),
        width: 1280,
        height: 720,
        frames: 10,
        results,
    }
}

#[test]
fn bench_charts_show_the_report() {
    let img = tidal::bench::chart(&fig9_report()).expect("figure9 chart");
    assert_eq!(img.dimensions(), (960, 600));
    // GPU only (first colour) runs faster than hybrid (second) at every size, so it is drawn above it.
    let (gpu, hybrid) = (PALETTE[0], PALETTE[1]);
    for x0 in [100, 400, 700] {
        let (g, h) = (centroid(&img, gpu, x0, x0 + 150).unwrap(), centroid(&img, hybrid, x0, x0 + 150).unwrap());
        assert!(g.1 < h.1, "at x {x0}: gpu {g:?} should be above hybrid {h:?}");
    }
    let mut report = fig9_report();
    report.what = "stages".into();
    report.results.truncate(1);
    report.results[0].stages = vec![
        StageRow { stage: "density".into(), ms: 0.3, share: 0.75, clock: "gpu".into() },
        StageRow { stage: "sort".into(), ms: 0.1, share: 0.25, clock: "gpu".into() },
    ];
    let img = tidal::bench::chart(&report).expect("stages chart");
    let lens = bar_lengths(&img, PALETTE[0]);
    assert_eq!(lens.len(), 2, "{lens:?}");
    assert!((lens[0] as f64 / lens[1] as f64 - 3.0).abs() < 0.05, "{lens:?}");
    report.what = "plot".into();
    assert!(tidal::bench::chart(&report).is_err(), "an unknown report kind is an error");
}

/// The kinds of chart the validation reports need (issue 9), a few lines each.
#[test]
fn gallery_of_validation_charts() {
    let t: Vec<f64> = (0..=60).map(|i| i as f64 * 0.05).collect();
    let energies = LineChart::new("Energy of a sloshing tank", Axis::linear("time (s)"), Axis::linear("energy (J)"))
        .line("kinetic", t.iter().map(|&t| (t, 40.0 * (-t).exp() * (5.0 * t).sin().powi(2))).collect())
        .line("potential", t.iter().map(|&t| (t, 60.0 - 20.0 * (1.0 - (-t).exp()))).collect())
        .line("total", t.iter().map(|&t| (t, 100.0 - 15.0 * t / 3.0)).collect());
    let front = LineChart::new("Dam break: surge front", Axis::linear("t √(2g/L)"), Axis::linear("front position x / L"))
        .line("tidal", t.iter().map(|&t| (t * 1.2, 1.0 + 1.9 * t * 1.2)).collect())
        .points("Martin & Moyce (1952)", (1..12).map(|i| (i as f64 * 0.3, 1.0 + 0.3 * i as f64 * 1.8)).collect());
    let depth: Vec<f64> = (0..=20).map(|i| i as f64 * 0.01).collect();
    let pressure = LineChart::new("Hydrostatic pressure", Axis::linear("depth (m)"), Axis::linear("pressure (Pa)"))
        .points("simulated", depth.iter().map(|&d| (d, 1000.0 * 9.81 * d * (1.0 + 0.02 * (d * 90.0).sin()))).collect())
        .dashed("ρ g d", depth.iter().map(|&d| (d, 1000.0 * 9.81 * d)).collect());
    let z: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
    let profile = LineChart::new("Poiseuille flow", Axis::linear("u / u_max"), Axis::linear("y / H"))
        .points("simulated", z.iter().map(|&y| (4.0 * y * (1.0 - y) * 0.97, y)).collect())
        .dashed("analytic", z.iter().map(|&y| (4.0 * y * (1.0 - y), y)).collect());
    let cost = BarChart::vertical("Cost of a simulated second", Axis::linear("wall seconds per simulated second"), vec!["dam break".into(), "droplet".into(), "pool".into()])
        .group("tidal (lavapipe)", vec![310.0, 95.0, 120.0])
        .group("SPlisHSPlasH", vec![80.0, 30.0, 41.0])
        .value_labels(" s");
    let scaling = LineChart::new("Step time", Axis::log("particles"), Axis::log("ms per step"))
        .line_points("H100", (0..8).map(|i| (1e4 * 3f64.powi(i), 0.2 * 2.5f64.powi(i))).collect());
    let keep = std::env::var_os("TIDAL_CHART_DIR").map(std::path::PathBuf::from);
    let charts: Vec<(&str, image::RgbImage)> = vec![
        ("energies", energies.render(800, 500).expect("energies")),
        ("front", front.render(800, 500).expect("front")),
        ("pressure", pressure.render(800, 500).expect("pressure")),
        ("profile", profile.render(600, 600).expect("profile")),
        ("cost", cost.render(800, 500).expect("cost")),
        ("scaling", scaling.render(800, 500).expect("scaling")),
    ];
    for (name, img) in &charts {
        // Every series' colour is drawn (the palette in order).
        let n = match *name {
            "energies" => 3,
            "scaling" => 1,
            _ => 2,
        };
        for (i, c) in PALETTE.iter().take(n).enumerate() {
            assert!(count_color(img, *c) > 30, "{name}: series {i} ({c:?}) not drawn");
        }
        if let Some(dir) = &keep {
            save_png(img, &dir.join(format!("{name}.png"))).expect("save");
        }
    }
}

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

#[test]
fn bench_plot_redraws_a_saved_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let json = dir.path().join("f9.json");
    std::fs::write(&json, serde_json::to_string(&fig9_report()).expect("json")).expect("write");
    let png = dir.path().join("f9.png");
    let out = tidal().args(["bench", "plot", "--json"]).arg(&json).arg("--chart").arg(&png).output().expect("run tidal");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let img = image::open(&png).expect("decode").to_rgb8();
    assert_eq!(img.dimensions(), (960, 600));
    assert!(img == tidal::bench::chart(&fig9_report()).expect("chart"), "the CLI draws the same chart as the library");

    // A report without results is an error that names the file; nothing is written.
    let mut empty = fig9_report();
    empty.results.clear();
    let ej = dir.path().join("empty.json");
    std::fs::write(&ej, serde_json::to_string(&empty).expect("json")).expect("write");
    let epng = dir.path().join("empty.png");
    let out = tidal().args(["bench", "plot", "--json"]).arg(&ej).arg("--chart").arg(&epng).output().expect("run tidal");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("empty.json") && err.contains("no results"), "{err}");
    assert!(!epng.exists());
    // Not a report.
    std::fs::write(&ej, "{\"adapter\": 3}").expect("write");
    let out = tidal().args(["bench", "plot", "--json"]).arg(&ej).arg("--chart").arg(&epng).output().expect("run tidal");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a tidal bench JSON report"));
}

#[test]
fn bench_usage_errors_exit_2() {
    for args in [
        &["bench", "plot"][..],
        &["bench", "plot", "--json", "a.json"],
        &["bench", "figure9", "--particles", "5"],
        &["bench", "stages", "--max-particles", "5"],
        &["bench", "plot", "--json", "a.json", "--chart", "a.png", "--frames", "3"],
        &["bench", "nonsense"],
        &["bench", "stages", "--frames", "0"],
        &["bench", "--particles", "0"],
        &["bench", "figure9", "--size", "12"],
        &["bench", "stages", "--pass", "sparkles"],
    ] {
        let out = tidal().args(args).output().expect("run tidal");
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
    let out = tidal().args(["bench", "stages", "--pass", "sparkles"]).output().expect("run tidal");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--pass") && err.contains("sparkles") && err.contains("normals"), "{err}");
    let out = tidal().args(["bench", "--help"]).output().expect("run tidal");
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(help.contains("stages") && help.contains("figure9") && help.contains("plot"), "{help}");
}

/// `tidal bench stages` end to end on the test adapter, and the older form without the subcommand.
#[test]
fn bench_stages_measures_and_charts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (json, png) = (dir.path().join("s.json"), dir.path().join("s.png"));
    let out = tidal()
        .args(["bench", "stages", "--particles", "2048", "--frames", "1", "--size", "64x64", "--json"])
        .arg(&json)
        .arg("--chart")
        .arg(&png)
        .output()
        .expect("run tidal");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: BenchReport = serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse");
    assert_eq!((report.what.as_str(), report.results.len(), report.width, report.scene.as_str()), ("stages", 1, 64, "cube_drop"));
    assert!(report.results[0].frame_ms > 0.0);
    assert_eq!(image::open(&png).expect("decode").to_rgb8().dimensions(), (960, 520));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("tidal bench stages"), "{stdout}");

    let out = tidal().args(["bench", "--particles", "2048", "--frames", "1", "--size", "64x64", "--json"]).arg(&json).output().expect("run tidal");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: BenchReport = serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse");
    assert_eq!(report.what, "stages");

    // Another scene: obstacle_dam's box is drawn in the timed pass; an unknown scene is a usage error.
    let out = tidal().args(["bench", "stages", "--scene", "obstacle_dam", "--particles", "2048", "--frames", "1", "--size", "64x64", "--json"]).arg(&json).output().expect("run tidal");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: BenchReport = serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse");
    assert_eq!(report.scene, "obstacle_dam");
    assert!(report.results[0].stages.iter().any(|s| s.stage == "obstacles"), "{:?}", report.results[0].stages);
    assert!(String::from_utf8_lossy(&out.stdout).contains("stages of obstacle_dam"));
    let out = tidal().args(["bench", "stages", "--scene", "no_such_scene", "--frames", "1"]).output().expect("run tidal");
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no_such_scene"));
}
