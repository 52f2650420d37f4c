//! Memory is bounded and known before the run: the binary under an address-space limit
//! (`prlimit --as`, i.e. `ulimit -v`), against the largest particle count this device's
//! buffers allow, ends with a scene error naming the key, not an out-of-memory kill; and a run
//! with hundreds of substeps per frame stays inside a limit that holds a normal run, showing
//! its progress within each frame.

use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Output};

fn limited(limit_bytes: u64, args: &[&str]) -> Option<Output> {
    let bin = env!("CARGO_BIN_EXE_tidal");
    let probe = Command::new("prlimit").arg("--version").output();
    if probe.is_err() {
        eprintln!("prlimit (util-linux) not found: skipped");
        return None;
    }
    Some(Command::new("prlimit").arg(format!("--as={limit_bytes}")).arg(bin).args(args).output().expect("prlimit runs"))
}

/// A limit that holds a small run with the Vulkan driver loaded (lavapipe maps about 1 GB at
/// start-up), but not the 2.6 GB the large scene below would need.
const LIMIT: u64 = 2_500_000_000;

#[test]
fn the_worst_allowed_particle_count_under_a_memory_limit_is_a_clear_scene_error() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().to_str().unwrap();
    // The whole 1 m box filled: 7 million particles, the most whose 16-byte buffers fit
    // lavapipe's 128 MiB binding limit.
    let Some(o) = limited(
        LIMIT,
        &[
            "render", "tiny", "--progress", "none", "--frames", "2", "--out", dir, "--set", "simulation.particles=7000000", "--set",
            "fluid[0].min=[0,0,0]", "--set", "fluid[0].max=[1,1,1]",
        ],
    ) else {
        return;
    };
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.signal(), None, "killed by a signal: {err}");
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("field `simulation.particles`") && err.contains("host memory") && err.contains("ulimit -v"), "{err}");
    assert!(!err.contains("panicked") && !err.contains("memory allocation of"), "{err}");
    // Nothing was written.
    assert!(!out.path().join("tiny/normals/frame_00000.png").exists());
}

#[test]
fn many_substeps_per_frame_run_in_bounded_memory_with_progress_within_frames() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().to_str().unwrap();
    // 300 particles at 2 fps under WCSPH (its sound-speed bound): about 420 substeps per frame,
    // streamed in chunks of 32.
    let Some(o) = limited(
        LIMIT,
        &[
            "render", "tiny", "--progress", "plain", "--frames", "2", "--out", dir, "--set", "simulation.particles=300", "--set", "output.fps=2",
            "--set", "simulation.solver=\"wcsph\"",
        ],
    ) else {
        return;
    };
    let err = String::from_utf8_lossy(&o.stderr);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("memory estimate: GPU"), "{err}");
    assert!(err.contains("frame 1: substep 32/~"), "no progress within the frame: {err}");
    let line = stdout.lines().find(|l| l.contains("time step: dt")).unwrap_or_else(|| panic!("no time step in the summary: {stdout}"));
    let n: u32 = line.split("ms), ").nth(1).and_then(|r| r.split("..").next()).and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("{line}"));
    assert!(n > 300, "{line}");
    assert!(out.path().join("tiny/normals/frame_00001.png").exists());
}
