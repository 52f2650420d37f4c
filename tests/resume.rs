//! Checkpoints and `--resume` on the real binary: a run of the tiny scene is killed (SIGKILL,
//! or a graceful SIGTERM) at a seeded random frame, resumed, and every frame PNG, PLY and VTK
//! cache and the particle index must equal a clean run's byte for byte; with a video the clip
//! is rebuilt with every frame. Resuming another scene or device, with no checkpoint, or with
//! bad flags is a usage error (exit 2) that says why.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const SIGKILL: i32 = 9;
const SIGTERM: i32 = 15;
const FRAMES: u32 = 24;

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

mod common;
use common::{have, Rng};

/// `tidal render tiny` with PLY and VTK caches, small and fast (120 fps: few substeps a frame).
/// The cube is thrown down at 2 m/s: it lands at frame 14 (0.12 s), and the adaptive step
/// shortens from 2 ms to 1.1 ms in the frames after (5 to 8 substeps a frame), which every
/// resumed run goes through (as the cube's landing at frame 30 of the 40 frames it fell from rest).
fn render(out: &Path, extra: &[&str]) -> Command {
    render_n(out, FRAMES, extra)
}

fn render_n(out: &Path, frames: u32, extra: &[&str]) -> Command {
    let mut cmd = tidal();
    cmd.args(["render", "tiny", "--size", "48x48", "--set", "output.fps=120", "--set", "fluid[0].velocity=[0, -2, 0]", "--progress", "plain"])
        .args(["--frames", &frames.to_string(), "--export", "ply", "--export", "vtk", "--out"])
        .arg(out)
        .args(extra);
    cmd
}

fn run(mut cmd: Command) -> Output {
    cmd.output().expect("tidal runs")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn count_pngs(dir: &Path) -> usize {
    fs::read_dir(dir).map(|r| r.filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().ends_with(".png")).count()).unwrap_or(0)
}

fn wait_for_frames(dir: &Path, n: usize, child: &mut Child) {
    let t = Instant::now();
    while count_pngs(dir) < n {
        if let Ok(Some(status)) = child.try_wait() {
            panic!("tidal ended before {n} frames: {status:?}");
        }
        assert!(t.elapsed() < Duration::from_secs(120), "{n} frames appear in {}", dir.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn kill(pid: u32, sig: i32) {
    assert!(Command::new("kill").arg(format!("-{sig}")).arg(pid.to_string()).status().unwrap().success());
}

/// The frame files and indexes of a run folder (`normals/`, `particles/`), by relative path:
/// everything but manifests, checkpoints, locks and hidden files.
fn frame_files(run_dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["normals", "particles"] {
        let d = run_dir.join(sub);
        let mut names: Vec<_> = fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        for n in names.into_iter().filter(|n| !n.starts_with('.') && n != "manifest.json") {
            out.push((Path::new(sub).join(&n), fs::read(d.join(&n)).unwrap()));
        }
    }
    out
}

fn assert_same_frames(clean: &Path, resumed: &Path, what: &str) {
    let a = frame_files(&clean.join("tiny"));
    let b = frame_files(resumed);
    let names = |v: &[(PathBuf, Vec<u8>)]| v.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "{what}: the same files");
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{what}: {} differs from the clean run's", p.display());
    }
    let pngs = a.iter().filter(|(p, _)| p.extension().is_some_and(|e| e == "png")).count();
    assert_eq!(pngs, FRAMES as usize, "{what}: every frame");
}

/// A clean run, once per test binary.
fn clean_run() -> &'static Path {
    static CLEAN: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    CLEAN
        .get_or_init(|| {
            let d = tempfile::tempdir().unwrap();
            let o = run(render(d.path(), &["--checkpoint-every", "never"]));
            assert!(o.status.success(), "clean run: {}", text(&o));
            assert!(!d.path().join("tiny/checkpoint").exists(), "--checkpoint-every never writes no checkpoint");
            d
        })
        .path()
}

/// Starts a run checkpointing every `every` frames, stops it with `sig` after a seeded random
/// number of frames, resumes it and compares with the clean run.
fn kill_and_resume(seed: u64, sig: i32) {
    let mut rng = Rng(seed);
    let every = 2 + rng.below(5) as u32;
    let stop_after = 3 + rng.below(FRAMES as u64 - 10) as usize;
    eprintln!("seed {seed}: signal {sig} after {stop_after} frames, --checkpoint-every {every}");
    let out = tempfile::tempdir().unwrap();
    let k = every.to_string();
    let mut cmd = render(out.path(), &["--checkpoint-every", &k]);
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    wait_for_frames(&out.path().join("tiny/normals"), stop_after, &mut child);
    std::thread::sleep(Duration::from_millis(rng.below(150)));
    kill(child.id(), sig);
    let stopped = child.wait_with_output().unwrap();
    let written = count_pngs(&out.path().join("tiny/normals"));
    assert!(written < FRAMES as usize, "seed {seed}: stopped before the end ({written} frames): {}", text(&stopped));
    if sig == SIGTERM {
        assert_eq!(stopped.status.code(), Some(128 + SIGTERM), "seed {seed}: {}", text(&stopped));
        assert!(text(&stopped).contains("checkpoint: frame"), "a graceful stop writes a checkpoint: {}", text(&stopped));
    }
    let o = run(render(out.path(), &["--checkpoint-every", &k, "--resume"]));
    let t = text(&o);
    assert!(o.status.success(), "seed {seed}: resume: {t}");
    assert!(t.contains("resuming at frame"), "{t}");
    let m: serde_json::Value = serde_json::from_slice(&fs::read(out.path().join("tiny/normals/manifest.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "complete");
    assert_eq!(m["frames"]["first"], 0);
    assert_eq!(m["frames"]["next_frame"], FRAMES);
    assert_same_frames(clean_run(), &out.path().join("tiny"), &format!("seed {seed}"));
}

#[test]
fn sigkill_at_a_random_frame_then_resume_is_bit_identical() {
    let seed = std::env::var("TIDAL_RESUME_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x5eed_0012);
    kill_and_resume(seed, SIGKILL);
    kill_and_resume(seed + 1, SIGKILL);
}

#[test]
fn sigterm_writes_a_checkpoint_and_resume_is_bit_identical() {
    kill_and_resume(0x7e_0001, SIGTERM);
}

/// The GPU stages (not the CPU twins lavapipe runs by default): a finished run of 6 frames with
/// a checkpoint at frame 3, resumed, rewrites frames 3..5 identically from the restored buffers.
#[test]
fn gpu_backend_resume_restores_the_checkpointed_buffers() {
    let out = tempfile::tempdir().unwrap();
    let args = ["render", "tiny", "--size", "32x32", "--frames", "6", "--set", "output.fps=120", "--set", "simulation.backend=gpu",
        "--set", "simulation.solver=\"wcsph\""];
    let mut cmd = tidal();
    cmd.args(args).args(["--progress", "plain", "--export", "ply", "--checkpoint-every", "3", "--out"]).arg(out.path());
    let o = run(cmd);
    assert!(o.status.success(), "{}", text(&o));
    let before = frame_files(&out.path().join("tiny"));
    let ck = out.path().join("tiny/checkpoint/frame_00003.ckpt");
    let c = tidal::checkpoint::read(&ck).expect("a whole checkpoint");
    assert_eq!(c.header.engine, "gpu");
    assert_eq!(c.header.frame, 3);
    let names: Vec<&str> = c.sections.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, tidal::sim::buffers::CHECKPOINT, "every listed buffer is saved");
    for f in 3..6 {
        fs::remove_file(out.path().join(format!("tiny/normals/frame_{f:05}.png"))).unwrap();
    }
    let mut cmd = tidal();
    cmd.args(args).args(["--progress", "plain", "--export", "ply", "--checkpoint-every", "3", "--resume", "--out"]).arg(out.path());
    let o = run(cmd);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("resuming at frame 3"), "{}", text(&o));
    let after = frame_files(&out.path().join("tiny"));
    assert_eq!(before.len(), after.len());
    for ((p, x), (_, y)) in before.iter().zip(&after) {
        assert!(x == y, "{} differs after the resume", p.display());
    }
}

/// With a video: the resumed run rebuilds the clip from every frame's PNG.
#[test]
fn resume_with_video_rebuilds_the_clip_with_every_frame() {
    if !(have("ffmpeg") && have("ffprobe")) {
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let clip = out.path().join("clip.mp4");
    let clip_arg = clip.to_string_lossy().into_owned();
    let mut cmd = render(out.path(), &["--checkpoint-every", "5", "--video", &clip_arg]);
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    wait_for_frames(&out.path().join("tiny/normals"), 17, &mut child);
    kill(child.id(), SIGKILL);
    let _ = child.wait_with_output().unwrap();
    assert!(!clip.exists(), "a killed run leaves no clip under the real name");
    let o = run(render(out.path(), &["--checkpoint-every", "5", "--video", &clip_arg, "--resume"]));
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("the video is rebuilt"), "{}", text(&o));
    let p = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0"])
        .arg(&clip)
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&p.stdout).trim(), FRAMES.to_string(), "the clip holds every frame");
    assert_same_frames(clean_run(), &out.path().join("tiny"), "video run");
}

fn assert_usage_error(o: &Output, needles: &[&str]) {
    let t = text(o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(!t.contains("panicked"), "{t}");
    for n in needles {
        assert!(t.contains(n), "`{n}` in: {t}");
    }
}

#[test]
fn resume_errors_are_usage_errors_that_say_why() {
    let out = tempfile::tempdir().unwrap();
    // Nothing to resume.
    assert_usage_error(&run(render(out.path(), &["--resume"])), &["--resume", "no checkpoint", "without --resume"]);
    // Bad flag values and combinations.
    assert_usage_error(&run(render(out.path(), &["--checkpoint-every", "often"])), &["--checkpoint-every", "often", "never"]);
    assert_usage_error(&run(render(out.path(), &["--resume", "--overwrite"])), &["--resume", "--overwrite"]);
    // A finished run with checkpoints at 4 and 8 (pruned to the newest).
    let o = run(render_n(out.path(), 10, &["--checkpoint-every", "4"]));
    assert!(o.status.success(), "{}", text(&o));
    let dir = out.path().join("tiny/checkpoint");
    let kept: Vec<String> = fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(kept.len() <= 2 && kept.contains(&"frame_00008.ckpt".to_string()), "the newest one or two are kept: {kept:?}");
    let _ = fs::remove_file(dir.join("frame_00004.ckpt"));
    // Another scene: refused by the folder's manifest, naming the key.
    assert_usage_error(&run(render_n(out.path(), 10, &["--resume", "--set", "material.viscosity=0.5"])), &["material.viscosity"]);
    // A checkpoint from another device: refused naming both.
    let ck = dir.join("frame_00008.ckpt");
    let bytes = fs::read(&ck).unwrap();
    let hlen = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[12..12 + hlen]).unwrap();
    header["device"] = "Some Other GPU".into();
    let json = serde_json::to_vec(&header).unwrap();
    let mut forged = bytes[..8].to_vec();
    forged.extend_from_slice(&(json.len() as u32).to_le_bytes());
    forged.extend_from_slice(&json);
    forged.extend_from_slice(&bytes[12 + hlen..]);
    fs::write(&ck, &forged).unwrap();
    assert_usage_error(&run(render_n(out.path(), 10, &["--resume"])), &["Some Other GPU", "same device"]);
    // A truncated checkpoint is skipped (and named), never restored.
    fs::write(&ck, &forged[..forged.len() - 100]).unwrap();
    assert_usage_error(&run(render_n(out.path(), 10, &["--resume"])), &["no usable checkpoint", "truncated body"]);
}

#[test]
fn the_checkpoint_policy_counts_frames_and_wall_time() {
    use tidal::checkpoint::{Policy, MAX_INTERVAL};
    let p = Policy::parse("50").unwrap();
    assert_eq!(p, Policy::default());
    assert!(!p.due(0, MAX_INTERVAL * 2), "nothing new since the last one");
    assert!(!p.due(49, Duration::from_secs(1)));
    assert!(p.due(50, Duration::from_secs(1)), "every 50 frames");
    assert!(p.due(3, MAX_INTERVAL), "or after 10 minutes, whatever the frame count");
    for off in ["0", "never", "off", " Never "] {
        let q = Policy::parse(off).unwrap();
        assert!(!q.enabled() && !q.due(1000, MAX_INTERVAL * 10), "{off}");
    }
    assert!(Policy::parse("-1").unwrap_err().contains("not a frame count"));
}

/// The simulation hash a checkpoint and a particle cache must match covers the obstacles and
/// the content of their mesh files: an edited mesh (same name) is another simulation.
#[test]
fn the_scene_hash_covers_obstacles_and_mesh_contents() {
    let dir = tempfile::tempdir().unwrap();
    let tet = |top: f32| format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 {top}\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
    fs::write(dir.path().join("tet.obj"), tet(1.0)).unwrap();
    let base = "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n[[fluid]]\nmin = [0.0, 0.5, 0.0]\nmax = [1.0, 0.9, 1.0]\n[simulation]\nparticles = 2000\n";
    let scene_file = dir.path().join("s.toml");
    let hash = |text: &str| {
        fs::write(&scene_file, text).unwrap();
        let scene = tidal::scene::Scene::load(scene_file.to_str().unwrap(), &[]).expect("scene");
        tidal::checkpoint::scene_hash(&scene).0
    };
    let empty = hash(base);
    let mesh = format!("{base}[[obstacle]]\nshape = \"mesh\"\nmesh = \"tet.obj\"\nscale = [0.4, 0.4, 0.4]\ntranslation = [0.3, 0.0, 0.3]\n");
    let with_mesh = hash(&mesh);
    assert_ne!(empty, with_mesh, "an obstacle changes the hash");
    assert_eq!(with_mesh, hash(&mesh), "the hash is a function of the scene");
    fs::write(dir.path().join("tet.obj"), tet(0.8)).unwrap();
    assert_ne!(with_mesh, hash(&mesh), "an edited mesh file changes the hash");
    let moved = mesh.replace("[0.3, 0.0, 0.3]", "[0.35, 0.0, 0.3]");
    assert_ne!(hash(&mesh), hash(&moved), "a moved obstacle changes the hash");
    // Emitters and drains too.
    let drained = format!("{base}[[drain]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.2, 0.1, 0.2]\n");
    assert_ne!(empty, hash(&drained), "a drain changes the hash");
    assert_ne!(hash(&drained), hash(&drained.replace("[0.2, 0.1, 0.2]", "[0.3, 0.1, 0.2]")), "a moved drain changes the hash");
}
