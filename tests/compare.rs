//! Tests of tidal::compare: FLIP statistics, folder matching, diff files, JSON and golden checks.

use std::fs;
use std::path::Path;

use image::{Rgba, RgbaImage};
use tidal::compare::{
    compare_paths, diff_images, golden_check_with, write_png_atomic, CompareOptions,
    DEFAULT_THRESHOLD,
};
use tidal::error::TidalError;

/// A structured test picture: gradients, a disc and stripes, opaque.
fn scene(w: u32, h: u32) -> RgbaImage {
    RgbaImage::from_fn(w, h, |x, y| {
        let (fx, fy) = (x as f32 / w as f32, y as f32 / h as f32);
        let (dx, dy) = (fx - 0.5, fy - 0.5);
        let disc = dx * dx + dy * dy < 0.08;
        let stripe = (x / 4) % 2 == 0 && fy > 0.75;
        let r = if disc { 230 } else { (fx * 180.0) as u8 };
        let g = if stripe { 250 } else { (fy * 160.0) as u8 };
        let b = if disc { 40 } else { 120 };
        Rgba([r, g, b, 255])
    })
}

/// Deterministic xorshift noise of amplitude `amp` (uniform in [-amp, amp]) per channel.
fn noisy(img: &RgbaImage, amp: i32, seed: u64) -> RgbaImage {
    let mut s = seed.max(1);
    let mut out = img.clone();
    for p in out.pixels_mut() {
        for c in 0..3 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let n = (s % (2 * amp as u64 + 1)) as i32 - amp;
            p[c] = (p[c] as i32 + n).clamp(0, 255) as u8;
        }
    }
    out
}

fn shifted(img: &RgbaImage, dx: u32) -> RgbaImage {
    RgbaImage::from_fn(img.width(), img.height(), |x, y| {
        *img.get_pixel(x.saturating_sub(dx), y)
    })
}

fn save(path: &Path, img: &RgbaImage) {
    write_png_atomic(path, img).unwrap();
}

#[test]
fn identical_images_have_zero_error_and_infinite_psnr() {
    let a = scene(48, 40);
    let (d, map) = diff_images(&a, &a).unwrap();
    assert_eq!((d.mean, d.p95, d.p99, d.max), (0.0, 0.0, 0.0, 0.0));
    assert!(d.psnr.is_infinite() && d.psnr > 0.0);
    assert_eq!((d.width, d.height), (48, 40));
    assert_eq!(map.dimensions(), (48, 40));
}

#[test]
fn error_grows_with_noise_and_shift() {
    let a = scene(64, 64);
    let mut last_mean = 0.0f32;
    let mut last_psnr = f64::INFINITY;
    for amp in [1, 3, 8, 20, 50] {
        let (d, _) = diff_images(&a, &noisy(&a, amp, 7)).unwrap();
        eprintln!(
            "noise amp {amp}: mean {:.4} p95 {:.4} p99 {:.4} max {:.4} psnr {:.2}",
            d.mean, d.p95, d.p99, d.max, d.psnr
        );
        assert!(
            d.mean > last_mean,
            "amp {amp}: mean {} not above {}",
            d.mean,
            last_mean
        );
        assert!(
            d.psnr < last_psnr,
            "amp {amp}: psnr {} not below {}",
            d.psnr,
            last_psnr
        );
        assert!(d.p95 <= d.p99 && d.p99 <= d.max && d.max <= 1.0);
        last_mean = d.mean;
        last_psnr = d.psnr;
    }
    let (d1, _) = diff_images(&a, &shifted(&a, 1)).unwrap();
    let (d4, _) = diff_images(&a, &shifted(&a, 4)).unwrap();
    eprintln!(
        "shift 1: mean {:.4} p99 {:.4}; shift 4: mean {:.4} p99 {:.4}",
        d1.mean, d1.p99, d4.mean, d4.p99
    );
    assert!(d1.mean > 0.0 && d4.mean > d1.mean);
    // Faint noise passes the default threshold, strong noise fails it.
    assert!(diff_images(&a, &noisy(&a, 1, 3)).unwrap().0.mean < DEFAULT_THRESHOLD);
    assert!(diff_images(&a, &noisy(&a, 50, 3)).unwrap().0.mean > DEFAULT_THRESHOLD);
}

#[test]
fn alpha_is_composited_over_black() {
    let opaque_black = RgbaImage::from_pixel(16, 16, Rgba([0, 0, 0, 255]));
    let transparent_white = RgbaImage::from_pixel(16, 16, Rgba([255, 255, 255, 0]));
    let (d, _) = diff_images(&opaque_black, &transparent_white).unwrap();
    assert!(d.psnr.is_infinite());
}

#[test]
fn tiny_images_work() {
    let a = RgbaImage::from_pixel(1, 1, Rgba([10, 20, 30, 255]));
    let b = RgbaImage::from_pixel(1, 1, Rgba([200, 20, 30, 255]));
    let (d, map) = diff_images(&a, &b).unwrap();
    assert!(d.mean > 0.0 && d.mean == d.max && d.psnr.is_finite());
    assert_eq!(map.dimensions(), (1, 1));
    let empty = RgbaImage::new(0, 0);
    assert!(matches!(
        diff_images(&empty, &empty),
        Err(TidalError::Image { .. })
    ));
}

#[test]
fn in_memory_size_mismatch_is_an_error() {
    let err = diff_images(&scene(10, 10), &scene(12, 10)).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, TidalError::Image { .. }), "{msg}");
    assert!(msg.contains("12x10") && msg.contains("10x10"), "{msg}");
}

fn write_frames(dir: &Path, frames: &[(u32, RgbaImage)]) {
    fs::create_dir_all(dir).unwrap();
    for (i, img) in frames {
        save(&dir.join(format!("frame_{i:05}.png")), img);
    }
}

#[test]
fn folders_are_matched_by_frame_number_and_failing_frames_get_diffs() {
    let t = tempfile::tempdir().unwrap();
    let a = scene(32, 32);
    let exp = t.path().join("exp");
    let act = t.path().join("act");
    write_frames(&exp, &[(0, a.clone()), (1, a.clone()), (2, a.clone())]);
    fs::create_dir_all(&act).unwrap();
    // Different prefix and padding still match by number; stray files are skipped.
    save(&act.join("out0.png"), &a);
    save(&act.join("out001.png"), &noisy(&a, 60, 5));
    save(&act.join("out_2.png"), &noisy(&a, 1, 5));
    save(&act.join("out_1.diff.png"), &a);
    fs::write(act.join("notes.txt"), "not an image").unwrap();

    let diff_dir = t.path().join("diffs/nested");
    let opts = CompareOptions {
        diff_dir: Some(diff_dir.clone()),
        ..CompareOptions::default()
    };
    let report = compare_paths(&exp, &act, &opts).unwrap();
    assert_eq!(report.frames.len(), 3);
    assert_eq!(
        report.frames.iter().map(|f| f.frame).collect::<Vec<_>>(),
        vec![Some(0), Some(1), Some(2)]
    );
    assert_eq!(report.failed, 1);
    assert!(!report.all_passed());
    assert!(report.frames[0].passed && report.frames[2].passed && !report.frames[1].passed);
    assert_eq!(report.frames[1].name, "out001");
    let written = diff_dir.join("out001.diff.png");
    assert_eq!(
        report.frames[1].diff_path.as_deref(),
        Some(written.as_path())
    );
    assert!(written.is_file());
    let names: Vec<_> = fs::read_dir(&diff_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        names.len(),
        1,
        "only the failing frame gets a diff: {names:?}"
    );
    let map = image::open(&written).unwrap();
    assert_eq!((map.width(), map.height()), (32, 32));

    let table = report.table();
    eprintln!("{table}");
    let lines: Vec<&str> = table.lines().collect();
    assert!(
        lines[0].starts_with("frame")
            && lines[0].contains("FLIP mean")
            && lines[0].contains("PSNR dB")
    );
    assert!(lines[1].contains("inf") && lines[1].ends_with("ok"));
    assert!(lines[2].ends_with("FAIL"));
    // Columns are aligned: the status column starts at the same offset in every row.
    let col = lines[0].find("status").unwrap();
    for l in &lines[1..4] {
        assert!(
            l[col..].starts_with("ok") || l[col..].starts_with("FAIL"),
            "{l}"
        );
    }
    assert_eq!(
        *lines.last().unwrap(),
        format!("3 frames, 1 failed (threshold {DEFAULT_THRESHOLD})")
    );

    // The percentile limit makes the faintly noisy frame fail too.
    let strict = CompareOptions {
        percentile_threshold: Some(0.0),
        ..CompareOptions::default()
    };
    let report = compare_paths(&exp, &act, &strict).unwrap();
    assert_eq!(report.failed, 2);
    assert!(report.frames.iter().all(|f| f.diff_path.is_none()));
}

#[test]
fn passing_frames_get_no_diff_file() {
    let t = tempfile::tempdir().unwrap();
    let a = scene(24, 24);
    let (e, x) = (t.path().join("e.png"), t.path().join("x.png"));
    save(&e, &a);
    save(&x, &noisy(&a, 1, 9));
    let diff_dir = t.path().join("d");
    let opts = CompareOptions {
        diff_dir: Some(diff_dir.clone()),
        ..CompareOptions::default()
    };
    let report = compare_paths(&e, &x, &opts).unwrap();
    assert!(report.all_passed());
    assert_eq!(report.frames[0].name, "x");
    assert_eq!(report.frames[0].frame, None);
    assert_eq!(fs::read_dir(&diff_dir).unwrap().count(), 0);
}

#[test]
fn missing_frames_are_reported_both_ways() {
    let t = tempfile::tempdir().unwrap();
    let a = scene(8, 8);
    let (exp, act) = (t.path().join("exp"), t.path().join("act"));
    write_frames(&exp, &[(0, a.clone()), (1, a.clone()), (2, a.clone())]);
    write_frames(&act, &[(0, a.clone()), (2, a.clone()), (3, a.clone())]);
    let msg = compare_paths(&exp, &act, &CompareOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("frame_00001.png") && msg.contains("frame_00003.png"),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("missing from {}", act.display())),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("missing from {}", exp.display())),
        "{msg}"
    );
}

#[test]
fn size_mismatch_names_both_files_and_sizes() {
    let t = tempfile::tempdir().unwrap();
    let (exp, act) = (t.path().join("exp"), t.path().join("act"));
    write_frames(&exp, &[(4, scene(16, 8))]);
    write_frames(&act, &[(4, scene(16, 9))]);
    let err = compare_paths(&exp, &act, &CompareOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, TidalError::Image { .. }));
    assert!(msg.contains("16x8") && msg.contains("16x9"), "{msg}");
    assert!(
        msg.contains(&exp.join("frame_00004.png").display().to_string()),
        "{msg}"
    );
    assert!(
        msg.contains(&act.join("frame_00004.png").display().to_string()),
        "{msg}"
    );
}

#[test]
fn unreadable_files_and_bad_arguments_are_errors() {
    let t = tempfile::tempdir().unwrap();
    let good = t.path().join("good.png");
    save(&good, &scene(8, 8));
    let bad = t.path().join("bad.png");
    fs::write(&bad, b"this is not a png").unwrap();
    let err = compare_paths(&good, &bad, &CompareOptions::default()).unwrap_err();
    assert!(matches!(err, TidalError::Image { .. }));
    assert!(err.to_string().contains("bad.png"), "{err}");

    let missing = t.path().join("nope.png");
    let err = compare_paths(&good, &missing, &CompareOptions::default()).unwrap_err();
    assert!(
        matches!(err, TidalError::Io { .. }) && err.to_string().contains("nope.png"),
        "{err}"
    );

    let err = compare_paths(&good, t.path(), &CompareOptions::default()).unwrap_err();
    assert!(matches!(err, TidalError::Usage(_)), "{err}");
    assert_eq!(err.exit_code(), 2);

    let opts = CompareOptions {
        threshold: f32::NAN,
        ..CompareOptions::default()
    };
    assert!(matches!(
        compare_paths(&good, &good, &opts),
        Err(TidalError::Usage(_))
    ));

    let empty = t.path().join("empty");
    fs::create_dir_all(&empty).unwrap();
    let err = compare_paths(&empty, &empty, &CompareOptions::default()).unwrap_err();
    assert!(err.to_string().contains("no numbered PNG frames"), "{err}");
}

#[test]
fn json_report_parses_with_all_numbers() {
    let t = tempfile::tempdir().unwrap();
    let a = scene(16, 16);
    let (exp, act) = (t.path().join("exp"), t.path().join("act"));
    write_frames(&exp, &[(10, a.clone()), (11, a.clone())]);
    write_frames(&act, &[(10, a.clone()), (11, noisy(&a, 70, 2))]);
    let opts = CompareOptions {
        percentile_threshold: Some(0.5),
        ..CompareOptions::default()
    };
    let report = compare_paths(&exp, &act, &opts).unwrap();
    let v: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
    assert_eq!(
        v["threshold"].as_f64(),
        Some(0.05),
        "threshold is written in its short decimal form"
    );
    assert_eq!(v["percentile_threshold"].as_f64(), Some(0.5));
    assert_eq!(v["failed"].as_u64(), Some(1));
    assert_eq!(v["frames_total"].as_u64(), Some(2));
    assert_eq!(v["all_passed"].as_bool(), Some(false));
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 2);
    for key in [
        "name",
        "frame",
        "mean",
        "p95",
        "p99",
        "max",
        "psnr_db",
        "identical",
        "width",
        "height",
        "passed",
        "diff_path",
    ] {
        assert!(
            frames[0].get(key).is_some() && frames[1].get(key).is_some(),
            "missing key {key}"
        );
    }
    assert_eq!(frames[0]["frame"].as_u64(), Some(10));
    assert!(frames[0]["psnr_db"].is_null() && frames[0]["identical"].as_bool() == Some(true));
    assert!(frames[1]["psnr_db"].as_f64().unwrap() > 0.0);
    assert!(frames[1]["mean"].as_f64().unwrap() > DEFAULT_THRESHOLD as f64);
    assert_eq!(frames[1]["passed"].as_bool(), Some(false));
    assert_eq!(frames[1]["width"].as_u64(), Some(16));
}

#[test]
fn golden_bless_missing_and_ci() {
    let t = tempfile::tempdir().unwrap();
    let dir = t.path().join("golden");
    let a = scene(32, 32);
    let golden = dir.join("dam.png");

    // Missing golden on CI: error, nothing written.
    let err = golden_check_with("dam", &a, &dir, 0.02, 0.2, false, true).unwrap_err();
    assert!(
        err.to_string().contains("missing") && err.to_string().contains("dam.png"),
        "{err}"
    );
    assert!(!golden.exists());

    // Missing golden locally: written (optimised PNG) and passes.
    let d = golden_check_with("dam", &a, &dir, 0.02, 0.2, false, false).unwrap();
    assert_eq!(d.mean, 0.0);
    assert!(golden.is_file());
    assert_eq!(image::open(&golden).unwrap().into_rgba8(), a);

    // Same image passes; a faint change passes; a strong change fails with files written.
    assert_eq!(
        golden_check_with("dam", &a, &dir, 0.02, 0.2, false, true)
            .unwrap()
            .mean,
        0.0
    );
    assert!(golden_check_with("dam", &noisy(&a, 1, 4), &dir, 0.05, 0.5, false, true).is_ok());
    let bad = noisy(&a, 60, 4);
    let err = golden_check_with("dam", &bad, &dir, 0.02, 0.2, false, true).unwrap_err();
    let msg = err.to_string();
    let (actual_png, diff_png) = (dir.join("dam.actual.png"), dir.join("dam.diff.png"));
    assert!(actual_png.is_file() && diff_png.is_file());
    assert!(
        msg.contains("limit 0.02") && msg.contains("limit 0.2") && msg.contains("dam.diff.png"),
        "{msg}"
    );
    assert_eq!(image::open(&actual_png).unwrap().into_rgba8(), bad);

    // A later pass removes the stale outputs.
    golden_check_with("dam", &a, &dir, 0.02, 0.2, false, true).unwrap();
    assert!(!actual_png.exists() && !diff_png.exists());

    // Size change fails and leaves the actual image.
    let err = golden_check_with("dam", &scene(16, 16), &dir, 0.02, 0.2, false, false).unwrap_err();
    assert!(
        err.to_string().contains("32x32") && err.to_string().contains("16x16"),
        "{err}"
    );
    assert!(actual_png.is_file());

    // Bless overwrites the golden (even on CI) and passes; the new golden then matches.
    assert!(golden_check_with("dam", &bad, &dir, 0.02, 0.2, true, true).is_ok());
    assert_eq!(image::open(&golden).unwrap().into_rgba8(), bad);
    assert!(!actual_png.exists());
    assert_eq!(
        golden_check_with("dam", &bad, &dir, 0.02, 0.2, false, true)
            .unwrap()
            .mean,
        0.0
    );

    // Bad names and limits are usage errors.
    assert!(matches!(
        golden_check_with("../x", &a, &dir, 0.02, 0.2, false, false),
        Err(TidalError::Usage(_))
    ));
    assert!(matches!(
        golden_check_with("x", &a, &dir, -1.0, 0.2, false, false),
        Err(TidalError::Usage(_))
    ));
    // No temporary files are left behind.
    for e in fs::read_dir(&dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.contains(".tmp-"), "leftover {n}");
    }
}
