//! The TUI in a real terminal: `tidal render` inside tmux shows the stage table, the progress
//! and the half-block preview; `q` stops it after the frame in flight, the process exits 130,
//! the terminal is restored and every frame on disk is a whole PNG.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn tmux(args: &[&str]) -> String {
    let o = Command::new("tmux").args(args).output().expect("tmux runs");
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn wait_for(what: &str, timeout: Duration, mut f: impl FnMut() -> bool) {
    let t = Instant::now();
    while !f() {
        assert!(t.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn tui_in_tmux_shows_progress_and_quits_cleanly() {
    if Command::new("tmux").arg("-V").output().is_err() {
        assert_ne!(std::env::var("CI").as_deref(), Ok("true"), "tmux is required on CI (.ci/run installs it)");
        eprintln!("skipping: tmux not installed");
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let session = format!("tidal-test-{}", std::process::id());
    let exit_file = out.path().join("exit");
    let cmd = format!(
        "{} render tiny --frames 500 --size 64x64 --progress tui --out {}; echo $? > {}",
        env!("CARGO_BIN_EXE_tidal"),
        out.path().display(),
        exit_file.display()
    );
    let status = Command::new("tmux")
        .args(["new-session", "-d", "-s", &session, "-x", "120", "-y", "40"])
        .arg(format!("env COLORTERM=truecolor sh -c '{cmd}; sleep 30'"))
        .status()
        .unwrap();
    assert!(status.success());
    let capture = || tmux(&["capture-pane", "-p", "-t", &session]);
    let mut screen = String::new();
    wait_for("the TUI to show frames", Duration::from_secs(90), || {
        screen = capture();
        screen.contains("integrate") && screen.contains("frames") && screen.contains('▀')
    });
    for stage in ["cells", "sort", "ranges", "factor", "normals", "divergence", "nonpressure", "pressure", "integrate", "spheres"] {
        assert!(screen.contains(stage), "stage {stage} on screen:\n{screen}");
    }
    assert!(screen.contains("/500"), "progress shows the frame count:\n{screen}");
    tmux(&["send-keys", "-t", &session, "q"]);
    wait_for("tidal to exit after q", Duration::from_secs(60), || exit_file.exists());
    let code = std::fs::read_to_string(&exit_file).unwrap();
    let after = capture();
    tmux(&["kill-session", "-t", &session]);
    assert_eq!(code.trim(), "130", "exit code after q: stopped before the last frame, as Ctrl-C");
    assert!(!after.contains("integrate"), "the alternate screen is gone:\n{after}");
    assert!(after.contains("tidal: wrote"), "a one-line summary is printed:\n{after}");
    let dir = out.path().join("tiny/normals");
    let frames: Vec<_> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| !p.ends_with("manifest.json")).collect();
    assert!(!frames.is_empty() && frames.len() < 500, "stopped early with some frames written ({})", frames.len());
    for f in &frames {
        assert_eq!(f.extension().and_then(|e| e.to_str()), Some("png"), "no temporary file left: {}", f.display());
        image::open(Path::new(f)).unwrap_or_else(|e| panic!("{} is not a whole PNG: {e}", f.display()));
    }
}
