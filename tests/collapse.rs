//! Collapse detection on the real binary: a scene whose bulk is crushed (a speed of sound far
//! below the flow's speed: Mach about 25) stops with exit 1 and a message naming what collapsed
//! and the keys that usually cause it, with the frames before it whole; healthy built-in scenes
//! never trip it. Plus `collapse::assess` on hand-made states.

use std::process::{Command, Output};

use tidal::collapse::{assess, Watch};
use tidal::progress::CollapseLevel;

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn render(scene: &str, out: &std::path::Path, extra: &[&str]) -> Output {
    tidal()
        .args(["render", scene, "--size", "32x32", "--progress", "plain", "--export", "ply", "--checkpoint-every", "never", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("tidal runs")
}

#[test]
fn a_crushed_fluid_stops_with_exit_1_naming_the_cause() {
    let out = tempfile::tempdir().unwrap();
    let o = render("tiny", out.path(), &["--frames", "40", "--set", "simulation.solver=\"wcsph\"", "--set", "simulation.speed_of_sound=0.1"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    for needle in ["the particles collapsed", "compressed far beyond the rest density", "occupancy", "simulation.speed_of_sound", "material.surface_tension"] {
        assert!(t.contains(needle), "`{needle}` in {t}");
    }
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("tiny/normals/manifest.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "failed");
    let n = m["frames"]["next_frame"].as_u64().unwrap();
    assert!((5..40).contains(&n), "stopped part-way, frames before the collapse kept ({n})");
    for f in 0..n {
        image::open(out.path().join(format!("tiny/normals/frame_{f:05}.png"))).expect("whole frames");
    }
}

#[test]
fn a_low_speed_of_sound_is_warned_about_at_the_start() {
    let out = tempfile::tempdir().unwrap();
    let o = render("tiny", out.path(), &["--frames", "2", "--set", "simulation.solver=\"wcsph\"", "--set", "simulation.speed_of_sound=3"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    // Free fall over the 1 m box: sqrt(2 * 9.81 * 1) = 4.43 m/s, Mach 1.48 at c = 3 m/s.
    for needle in ["warning: simulation.speed_of_sound = 3 m/s", "about 4.429 m/s", "Mach 1.48", "at least 44.29"] {
        assert!(t.contains(needle), "`{needle}` in {t}");
    }
    // DFSPH has no speed of sound: the same key gives no warning there.
    let out2 = tempfile::tempdir().unwrap();
    let o = render("tiny", out2.path(), &["--frames", "1", "--set", "simulation.speed_of_sound=3"]);
    let t = text(&o);
    assert!(o.status.success() && !t.contains("speed_of_sound"), "{t}");
}

#[test]
fn healthy_scenes_never_trip_it() {
    // 20 frames at 30 fps cover the cube's impact on the floor (t = 0.27 s), the most
    // compressed moment of these scenes. The runs go side by side (one process each keeps about
    // one core busy).
    let scenes = ["tiny", "pool", "droplet", "cube_drop", "dam_break"];
    let outs: Vec<_> = scenes.iter().map(|_| tempfile::tempdir().unwrap()).collect();
    let runs: Vec<Output> = std::thread::scope(|s| {
        // Every frame is read back (the PLY export), so every frame is assessed.
        let runs: Vec<_> = scenes.iter().zip(&outs).map(|(scene, out)| s.spawn(move || render(scene, out.path(), &["--particles", "1000", "--frames", "20"]))).collect();
        runs.into_iter().map(|r| r.join().expect("a run")).collect()
    });
    for (scene, o) in scenes.iter().zip(&runs) {
        let t = text(o);
        assert!(o.status.success(), "{scene}: {t}");
        assert!(!t.contains("crowded") && !t.contains("collapsed") && !t.contains("Mach"), "{scene}: {t}");
    }
}

/// A 10x10x10 lattice at spacing 0.1 m.
fn lattice() -> (Vec<[f32; 4]>, Vec<[f32; 2]>) {
    let mut pos = Vec::new();
    for z in 0..10 {
        for y in 0..10 {
            for x in 0..10 {
                pos.push([0.05 + 0.1 * x as f32, 0.05 + 0.1 * y as f32, 0.05 + 0.1 * z as f32, 0.0]);
            }
        }
    }
    let dens = vec![[1000.0, 0.0]; pos.len()];
    (pos, dens)
}

#[test]
fn assess_tells_a_lattice_from_a_pile() {
    let (pos, dens) = lattice();
    let s = assess(&pos, &dens, 0.1, 1000.0);
    assert_eq!(s.cells, 125, "cells of edge 2 s");
    assert!((s.occupancy - 1.0).abs() < 1e-6);
    assert_eq!(s.level, CollapseLevel::Healthy);
    // Every particle on one of the 8 box corners (the surface-tension case).
    let corners: Vec<[f32; 4]> = pos.iter().map(|p| [if p[0] < 0.5 { 0.01 } else { 0.99 }, if p[1] < 0.5 { 0.01 } else { 0.99 }, if p[2] < 0.5 { 0.01 } else { 0.99 }, 0.0]).collect();
    let s = assess(&corners, &dens, 0.1, 1000.0);
    assert_eq!(s.cells, 8);
    assert_eq!(s.level, CollapseLevel::Collapsed);
    // One strike is a flag, two in a row stop.
    let mut w = Watch::default();
    assert!(w.observe(3, &s).is_ok());
    assert!(w.note().is_some_and(|n| n.contains("frame 3")));
    let e = w.observe(4, &s).unwrap_err().to_string();
    assert!(e.contains("frame 4") && e.contains("piled onto a few points"), "{e}");
    assert!(e.contains("speed_of_sound"), "WCSPH's message names its speed of sound: {e}");
    // DFSPH has no speed of sound: its message names the solves' iterations instead.
    let mut w = Watch::new(true);
    assert!(w.observe(3, &s).is_ok());
    let e = w.observe(4, &s).unwrap_err().to_string();
    assert!(e.contains("max_iterations") && !e.contains("speed_of_sound"), "{e}");
    // Compression of the bulk without crowding: suspect at 1.5x, collapsed at 4x.
    let s = assess(&pos, &vec![[1500.0, 0.0]; 1000], 0.1, 1000.0);
    assert_eq!(s.level, CollapseLevel::Suspect);
    let s = assess(&pos, &vec![[4000.0, 0.0]; 1000], 0.1, 1000.0);
    assert_eq!(s.level, CollapseLevel::Collapsed);
    // A healthy readback in between resets the count.
    let mut w = Watch::default();
    let bad = assess(&corners, &dens, 0.1, 1000.0);
    let good = assess(&pos, &dens, 0.1, 1000.0);
    assert!(w.observe(1, &bad).is_ok() && w.observe(2, &good).is_ok() && w.observe(3, &bad).is_ok());
}
