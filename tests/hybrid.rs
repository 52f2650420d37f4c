//! Hybrid CPU/GPU hashing gives the same particle state and frames as GPU-only hashing, and
//! `auto` reports the two measured frame times it chose between.

mod common;

use std::process::Command;

/// DFSPH capped at `common::MAX_ITERATIONS` (the tiny scene's solves take 2 iterations; the
/// summary's largest counts are checked below the cap).
fn render(mode: &str, dir: &std::path::Path) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_tidal"))
        // Hybrid hashing runs the GPU stages: every mode is pinned to them, so the modes differ only in hashing.
        .args(["render", "tiny", "--progress", "plain", "--frames", "6", "--export", "ply", "--hashing", mode])
        .args(["--set", "simulation.backend=\"gpu\"", "--set", &format!("simulation.max_iterations={}", common::MAX_ITERATIONS), "--out"])
        .arg(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{mode}: {}", String::from_utf8_lossy(&o.stderr));
    let log = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    common::assert_summary_below_cap(&log, mode);
    log
}

/// The three runs side by side (lavapipe keeps about one core busy per process); which mode
/// `auto` picks under that load does not matter, as every mode must give the same bits.
#[test]
fn hybrid_and_auto_match_gpu_bit_for_bit() {
    let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    let logs: Vec<String> = std::thread::scope(|s| {
        let runs: Vec<_> = ["gpu", "hybrid", "auto"].iter().zip(&dirs).map(|(m, d)| s.spawn(move || render(m, d.path()))).collect();
        runs.into_iter().map(|r| r.join().expect("a run")).collect()
    });
    for f in 0..6 {
        for sub in ["tiny/normals", "tiny/particles"] {
            let ext = if sub.ends_with("normals") { "png" } else { "ply" };
            let name = format!("{sub}/frame_{f:05}.{ext}");
            let a = std::fs::read(dirs[0].path().join(&name)).unwrap();
            for d in &dirs[1..] {
                assert_eq!(a, std::fs::read(d.path().join(&name)).unwrap(), "{name} differs between hashing modes");
            }
        }
    }
    assert!(logs[1].contains("cpu-cells"), "hybrid reports a cpu-cells timing row: {}", logs[1]);
    assert!(logs[1].contains("ran while the frame's render was in flight"), "{}", logs[1]);
    assert!(logs[2].contains("hashing auto: gpu") && logs[2].contains("ms/frame"), "auto explains its choice: {}", logs[2]);
}
