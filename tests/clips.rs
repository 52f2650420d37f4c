//! Camera moves and clips in pieces, through the CLI as a user asks for them: a keyframed move
//! is held by goldens, frames rendered with `--frame-range` (simulating, or from a particle
//! cache with `--from`) are bit-identical to the frames of one whole run, and `tidal encode`
//! joins the pieces into one clip.

use std::path::{Path, PathBuf};
use std::process::Command;

use tidal::compare::{diff_images, golden_check};
use tidal::scene::{catmull_rom, Scene};

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

fn run(args: &[&str], paths: &[&Path]) {
    let mut c = tidal();
    c.args(args);
    for p in paths {
        c.arg(p);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "tidal {args:?} {paths:?} failed: {}", String::from_utf8_lossy(&o.stderr));
}

/// `tiny`'s cube with a camera that swings from the front-left to the right and zooms in.
const MOVE_SCENE: &str = r#"
name = "move"
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 1.0, 1.0]
[[fluid]]
min = [0.35, 0.3, 0.35]
max = [0.65, 0.6, 0.65]
[simulation]
particles = 1500
[output]
frames = 4
fps = 30.0
[render]
width = 96
height = 96
pass = "normals"
[camera]
target = [0.5, 0.4, 0.5]
fov_deg = 45.0
[[camera.key]]
time = 0.0
position = [-0.8, 1.2, 2.2]
[[camera.key]]
time = 0.05
position = [0.9, 1.0, 2.3]
[[camera.key]]
time = 0.1
position = [2.2, 0.8, 1.0]
fov_deg = 30.0
"#;

fn frame(dir: &Path, f: u32) -> PathBuf {
    dir.join(format!("frame_{f:05}.png"))
}

fn png(path: &Path) -> image::RgbaImage {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgba8()
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

#[test]
fn keyframed_move_goldens_and_pieces_match_the_whole_run() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("move.toml");
    std::fs::write(&scene, MOVE_SCENE).unwrap();
    let out = |name: &str| tmp.path().join(name);
    let pass_dir = |name: &str| out(name).join("move").join("normals");

    // The whole run, with a particle cache of every frame.
    run(&["render", "--progress", "none", "--export", "ply", "--out"], &[&out("whole"), &scene]);
    let whole = pass_dir("whole");
    let mut failures = Vec::new();
    for f in [0, 3] {
        // Same thresholds as tests/golden.rs (bit-identical on the blessing device, FLIP margins across devices).
        match golden_check(&format!("camera_key_{f}"), &png(&frame(&whole, f)), &golden_dir(), 0.01, 0.1) {
            Ok(d) => eprintln!("golden camera_key_{f}: FLIP mean {:.5} p99 {:.5}", d.mean, d.p99),
            Err(e) => failures.push(e.to_string()),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The camera moved: the first and last frames are far apart, not just the cube's fall.
    let (d, _) = diff_images(&png(&frame(&whole, 0)), &png(&frame(&whole, 3))).unwrap();
    assert!(d.mean > 0.05, "frames 0 and 3 differ by FLIP mean {} only; the camera did not move", d.mean);

    // Two pieces that simulate (the second simulates frames 0..2 without writing them).
    run(&["render", "--progress", "none", "--frame-range", "0..2", "--out"], &[&out("a"), &scene]);
    run(&["render", "--progress", "none", "--frame-range", "2..4", "--out"], &[&out("b"), &scene]);
    // A piece rendered from the cache, without simulating.
    let cache = out("whole").join("move").join("particles");
    run(&["render", "--progress", "none", "--frame-range", "1..3", "--out"], &[&out("c"), Path::new("--from"), &cache]);
    for (piece, frames) in [("a", 0..2), ("b", 2..4), ("c", 1..3)] {
        for f in frames {
            let (got, want) = (std::fs::read(frame(&pass_dir(piece), f)).unwrap(), std::fs::read(frame(&whole, f)).unwrap());
            assert!(got == want, "piece {piece} frame {f} differs from the whole run's");
        }
        let extra: Vec<_> = std::fs::read_dir(pass_dir(piece)).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).filter(|n| n.to_string_lossy().ends_with(".png")).collect();
        assert_eq!(extra.len(), 2, "piece {piece} wrote {extra:?}");
    }

    // The pieces join into one clip of every frame.
    if Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success()) {
        let clip = tmp.path().join("clip.mp4");
        run(&["encode"], &[&pass_dir("a"), &pass_dir("b"), &clip]);
        let probe = Command::new("ffprobe")
            .args(["-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames,width,height", "-of", "csv=p=0"])
            .arg(&clip)
            .output()
            .unwrap();
        assert_eq!(String::from_utf8_lossy(&probe.stdout).trim(), "96,96,4");
    } else if std::env::var("CI").as_deref() == Ok("true") {
        panic!("ffmpeg is required on CI (.ci/run installs it)");
    } else {
        eprintln!("skipping the encode step: ffmpeg not installed");
    }
}

/// A piece that simulates starts from the nearest checkpoint before its first frame (kept by
/// `--keep-checkpoints`), says so, and still writes the whole run's frames bit for bit; without
/// a usable checkpoint it simulates from frame 0 and says why.
#[test]
fn a_frame_range_simulates_from_the_nearest_kept_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("move.toml");
    std::fs::write(&scene, MOVE_SCENE).unwrap();
    let out = tmp.path().join("o");
    let pass = out.join("move").join("normals");
    run(&["render", "--progress", "none", "--checkpoint-every", "2", "--keep-checkpoints", "--out"], &[&out, &scene]);
    let kept: Vec<String> = std::fs::read_dir(out.join("move/checkpoint")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(kept.iter().any(|n| n == "frame_00002.ckpt"), "checkpoints kept: {kept:?}");
    let whole: Vec<Vec<u8>> = (0..4).map(|f| std::fs::read(frame(&pass, f)).unwrap()).collect();
    let piece = |range: &str, extra: &[&str]| {
        let o = tidal()
            .args(["render", "--progress", "plain", "--frame-range", range])
            .args(extra)
            .arg("--out")
            .arg(&out)
            .arg(&scene)
            .output()
            .unwrap();
        let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert!(o.status.success(), "{text}");
        text
    };
    let text = piece("3..4", &[]);
    assert!(text.contains("--frame-range: simulating from the checkpoint of frame 2"), "{text}");
    assert!(text.contains("simulating frames 2..3 before --frame-range 3..4"), "{text}");
    for f in 0..4 {
        assert!(std::fs::read(frame(&pass, f)).unwrap() == whole[f as usize], "frame {f} differs from the whole run's");
    }
    // Another scene's checkpoints are passed over, with the reason.
    let text = piece("3..4", &["--set", "render.pass=\"surface\"", "--set", "material.viscosity=1e-5"]);
    assert!(text.contains("no checkpoint of this scene at or before frame 3") && text.contains("material.viscosity"), "{text}");
    assert!(text.contains("simulating frames 0..3"), "{text}");
}

/// The spline passes through every key with zero velocity at the ends, and an orbit keeps its
/// radius and height and comes back after one period.
#[test]
fn camera_paths_pass_through_keys_and_orbits_close() {
    let keys = [(0.0, [0.0, 1.0]), (1.0, [2.0, 0.0]), (3.0, [2.0, 4.0])];
    for (t, p) in keys {
        assert_eq!(catmull_rom(&keys, t), p);
    }
    let eps = 1e-6;
    let v = |t: f64| {
        let (a, b) = (catmull_rom(&keys, t - eps), catmull_rom(&keys, t + eps));
        [(b[0] - a[0]) / (2.0 * eps), (b[1] - a[1]) / (2.0 * eps)]
    };
    assert!(v(eps).iter().all(|x| x.abs() < 1e-3), "start velocity {:?}", v(eps));
    // Continuous velocity through an interior key: the tangent (p2 - p0) / (t2 - t0) = (2/3, 1).
    for side in [v(1.0 - 1e-4), v(1.0 + 1e-4)] {
        assert!((side[0] - 2.0 / 3.0).abs() < 1e-2 && (side[1] - 1.0).abs() < 1e-2, "velocity at key 1: {side:?}");
    }

    let scene = Scene::from_toml_str(
        "[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n[[fluid]]\nmin = [0.4, 0, 0.4]\nmax = [0.6, 0.2, 0.6]\n\
         [simulation]\nparticles = 500\n[camera]\ntarget = [0.5, 0.2, 0.5]\norbit = { period = 4.0, radius = 2.0, height = 1.0 }\n",
        "builtin:orbit",
        &[],
    )
    .unwrap();
    let pose = |t: f64| scene.camera.pose_at(&scene.domain, t);
    for t in [0.0, 0.7, 1.9, 3.3] {
        let p = pose(t);
        let (dx, dz) = (p.eye[0] - 0.5, p.eye[2] - 0.5);
        assert!(((dx * dx + dz * dz).sqrt() - 2.0).abs() < 1e-5 && (p.eye[1] - 1.2).abs() < 1e-6, "orbit eye at t={t}: {:?}", p.eye);
    }
    let (a, b, half) = (pose(0.0).eye, pose(4.0).eye, pose(2.0).eye);
    assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-5), "after one period {b:?} vs {a:?}");
    assert!(((a[0] - 0.5) + (half[0] - 0.5)).abs() < 1e-5 && ((a[2] - 0.5) + (half[2] - 0.5)).abs() < 1e-5, "half a turn: {half:?}");
}
