//! Tests for the PNG chart renderer (CPU only, no GPU needed).

use tidal::chart::{render_bar_chart, render_line_chart, save_png, BarChart, LineChart, Series};

const RED: [u8; 3] = [220, 40, 40];
const BLUE: [u8; 3] = [30, 90, 200];

fn count_color(img: &image::RgbImage, c: [u8; 3]) -> usize {
    img.pixels().filter(|p| p.0 == c).count()
}

fn is_dark(p: &image::Rgb<u8>) -> bool {
    p.0.iter().all(|&v| v < 100)
}

fn two_series(log_x: bool) -> LineChart {
    let xs = [16384.0, 65536.0, 262144.0, 1048576.0, 4194304.0, 1e7];
    LineChart {
        title: "Step time vs particles".into(),
        x_label: "particles".into(),
        y_label: "ms / step".into(),
        series: vec![
            Series { name: "gpu".into(), points: xs.iter().map(|&x| (x, x / 1e5)).collect(), color: RED },
            Series { name: "cpu".into(), points: xs.iter().map(|&x| (x, x / 3e4 + 2.0)).collect(), color: BLUE },
        ],
        log_x,
    }
}

fn stages() -> BarChart {
    let bars = [
        ("cells", 4.0),
        ("sort", 12.3),
        ("density", 22.0),
        ("normals", 8.5),
        ("forces", 40.1),
        ("integrate", 2.0),
        ("spheres", 11.1),
    ];
    BarChart {
        title: "Frame time by stage".into(),
        y_label: "share of frame (%)".into(),
        bars: bars.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
        color: BLUE,
    }
}

#[test]
fn images_have_requested_size() {
    for (w, h) in [(800, 500), (320, 200), (1024, 768)] {
        let img = render_line_chart(&two_series(true), w, h);
        assert_eq!(img.dimensions(), (w, h));
        let img = render_bar_chart(&stages(), w, h);
        assert_eq!(img.dimensions(), (w, h));
    }
}

#[test]
fn line_chart_contains_both_series_colours() {
    for log_x in [false, true] {
        let img = render_line_chart(&two_series(log_x), 800, 500);
        assert!(count_color(&img, RED) > 50, "log_x={log_x}: red pixels missing");
        assert!(count_color(&img, BLUE) > 50, "log_x={log_x}: blue pixels missing");
    }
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
    let img = render_bar_chart(&chart, 800, 500);
    let lens = bar_lengths(&img, chart.color);
    assert_eq!(lens.len(), chart.bars.len(), "one coloured run per bar: {lens:?}");
    for i in 0..lens.len() {
        for j in 0..lens.len() {
            if chart.bars[i].1 < chart.bars[j].1 {
                assert!(
                    lens[i] < lens[j],
                    "bar {i} ({}) should be shorter than bar {j} ({}): {lens:?}",
                    chart.bars[i].1,
                    chart.bars[j].1
                );
            }
        }
    }
    // The largest bar spans a good part of the width.
    assert!(*lens.iter().max().unwrap_or(&0) > 300, "{lens:?}");
}

#[test]
fn degenerate_inputs_do_not_panic() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let series_sets: Vec<Vec<Series>> = vec![
        vec![],
        vec![Series { name: String::new(), points: vec![], color: RED }],
        vec![Series { name: "one".into(), points: vec![(3.0, 4.0)], color: RED }],
        vec![Series { name: "flat".into(), points: vec![(1.0, 5.0), (2.0, 5.0), (3.0, 5.0)], color: RED }],
        vec![Series { name: "same x".into(), points: vec![(2.0, 1.0), (2.0, 3.0)], color: RED }],
        vec![Series {
            name: "bad".into(),
            points: vec![(nan, 1.0), (1.0, inf), (-inf, nan), (2.0, 2.0), (0.0, 1.0), (-5.0, 3.0)],
            color: RED,
        }],
        vec![Series { name: "all bad".into(), points: vec![(nan, nan), (inf, -inf)], color: RED }],
        vec![Series { name: "huge".into(), points: vec![(-1e308, -1e308), (1e308, 1e308)], color: RED }],
        vec![Series { name: "tiny".into(), points: vec![(1e-300, 1e-300), (2e-300, 3e-300)], color: RED }],
        vec![Series { name: "x".repeat(500), points: vec![(1.0, 1.0), (1e12, 2.0)], color: BLUE }],
    ];
    let sizes = [(0, 0), (1, 1), (64, 48), (100, 3000), (800, 500)];
    for series in series_sets {
        for log_x in [false, true] {
            let chart = LineChart {
                title: "t".repeat(300),
                x_label: "x".into(),
                y_label: "y".into(),
                series: series.clone(),
                log_x,
            };
            for (w, h) in sizes {
                let img = render_line_chart(&chart, w, h);
                assert!(img.width() >= 64 && img.height() >= 48);
                assert!(img.width() >= w && img.height() >= h);
            }
        }
    }
    let bar_sets: Vec<Vec<(String, f64)>> = vec![
        vec![],
        vec![("only".into(), 0.0)],
        vec![("a".into(), 5.0), ("b".into(), 5.0)],
        vec![("neg".into(), -3.0), ("pos".into(), 7.0), ("nan".into(), nan), ("inf".into(), inf)],
        vec![("all nan".into(), nan)],
        vec![("huge".into(), f64::MAX), ("-huge".into(), -f64::MAX)],
        (0..500).map(|i| (format!("stage{i}"), i as f64)).collect(),
    ];
    for bars in bar_sets {
        let chart = BarChart { title: String::new(), y_label: "%".into(), bars, color: BLUE };
        for (w, h) in sizes {
            let img = render_bar_chart(&chart, w, h);
            assert!(img.width() >= 64 && img.height() >= 48);
        }
    }
    assert_eq!(render_line_chart(&two_series(true), 0, 0).dimensions(), (64, 48));
}

#[test]
fn save_png_writes_decodable_file_without_temp_leftovers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("chart.png");
    let img = render_bar_chart(&stages(), 640, 400);
    save_png(&img, &path).expect("save_png");
    let back = image::open(&path).expect("decode").to_rgb8();
    assert_eq!(back.dimensions(), (640, 400));
    assert!(back == img, "decoded pixels differ");
    // Overwriting works too.
    save_png(&render_line_chart(&two_series(false), 320, 240), &path).expect("overwrite");
    let entries: Vec<_> =
        std::fs::read_dir(dir.path()).expect("read_dir").filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
    assert_eq!(entries, vec![std::ffi::OsString::from("chart.png")], "temp file left behind");

    let err = save_png(&img, &dir.path().join("missing-dir").join("x.png")).expect_err("missing directory must fail");
    assert!(err.to_string().contains("missing-dir"), "error should name the path: {err}");
}

#[test]
fn title_text_is_drawn_at_the_top() {
    let mut chart = two_series(false);
    chart.y_label = String::new();
    let band = |img: &image::RgbImage| {
        let (w, _) = img.dimensions();
        let mut dark = 0;
        for y in 0..40 {
            for x in w / 4..3 * w / 4 {
                if is_dark(img.get_pixel(x, y)) {
                    dark += 1;
                }
            }
        }
        dark
    };
    let with_title = render_line_chart(&chart, 800, 500);
    assert!(band(&with_title) > 100, "title pixels missing");
    chart.title = String::new();
    let without = render_line_chart(&chart, 800, 500);
    assert_eq!(band(&without), 0, "nothing dark should be in the top band without a title");

    let bars = stages();
    assert!(band(&render_bar_chart(&bars, 800, 500)) > 100);
}
