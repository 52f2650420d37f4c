//! Golden-image regression tests: every pass rendered from fixed particle data and from a few
//! simulated frames of a fixed scene, compared with FLIP against `tests/golden/*.png`.
//! `TIDAL_BLESS=1 cargo test --test golden` rewrites the goldens; a missing golden fails under
//! `CI=true`. On failure the actual and a difference image are written next to the golden.
//!
//! Thresholds: on the device that blessed them the images are bit-identical (the whole pipeline
//! is deterministic), so any real change shows. Across devices the last bits of the float
//! arithmetic differ (fused multiply-adds, transcendental functions), which moves a few pixels
//! at sphere rims and the smoothed fluid surface. Measured against these lavapipe goldens on an
//! NVIDIA H100 (and before the compute renderer, an H200): FLIP mean at most 0.0053 and 99th
//! percentile at most 0.037 over every golden. A mean limit of 0.01 and a p99 limit of 0.1
//! keep about twice that margin, well under the 0.05 mean at which faint grain becomes visible
//! (compare::DEFAULT_THRESHOLD), so anything a person would notice still fails.

mod common;

use std::path::PathBuf;

use common::*;
use tidal::compare::golden_check;
use tidal::render::FrameRenderer;
use tidal::scene::{Pass, Scene};
use tidal::sim::{SimSetup, Simulation};

const MEAN_LIMIT: f32 = 0.01;
const P99_LIMIT: f32 = 0.1;

/// `TIDAL_GOLDEN_DIR` points a prebuilt test binary at the goldens on another machine.
fn golden_dir() -> PathBuf {
    std::env::var_os("TIDAL_GOLDEN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden"))
}

/// Checks one image and prints its numbers, so cross-device runs report the measured error.
fn check(name: &str, img: &image::RgbaImage, failures: &mut Vec<String>) {
    match golden_check(name, img, &golden_dir(), MEAN_LIMIT, P99_LIMIT) {
        Ok(d) => eprintln!("golden {name}: FLIP mean {:.5} p99 {:.5} max {:.5}", d.mean, d.p99, d.max),
        Err(e) => failures.push(e.to_string()),
    }
}

fn render(ctx: &tidal::gpu::GpuContext, scene: &Scene, sim: &Simulation, spacing: f32) -> image::RgbaImage {
    let view = tidal::run::frame_view(scene, spacing).unwrap();
    let r = FrameRenderer::new(ctx, sim, scene.render.width, scene.render.height, &view).unwrap();
    let mut rec = tidal::gpu::timer::Recorder::untimed(ctx, "golden");
    r.encode(&mut rec, sim, &view).unwrap();
    rec.submit();
    let img = r.read_frame(ctx).unwrap();
    image::RgbaImage::from_raw(img.width, img.height, img.rgba).unwrap()
}

fn fixed_scene(pass: Pass) -> Scene {
    let mut s = Scene::load("tiny", &[]).unwrap();
    s.render.pass = pass;
    s.render.width = 128;
    s.render.height = 128;
    s.camera.position = Some([1.3, 1.1, 1.6]);
    s.camera.target = Some([0.5, 0.45, 0.5]);
    s
}

/// A 10x10x10 lattice cube with a lone spray particle above it.
fn fixed_particles() -> (Vec<[f32; 4]>, f32) {
    let s = 0.04;
    let mut pos = lattice([0.3, 0.25, 0.3], [0.7, 0.65, 0.7], s);
    pos.push([0.5, 0.85, 0.5, 1.0]);
    (pos, s)
}

#[test]
fn goldens_from_fixed_particles() {
    let ctx = ctx();
    let (pos, s) = fixed_particles();
    let c = Config { spacing: s, ..Default::default() };
    let vel = vec![[0.0f32; 4]; pos.len()];
    let sim = Simulation::new(&ctx, &setup(&c, pos, vel)).unwrap();
    let mut failures = Vec::new();
    for pass in Pass::ALL {
        let scene = fixed_scene(pass);
        let img = render(&ctx, &scene, &sim, s);
        check(&format!("fixed_{}", pass.as_str()), &img, &mut failures);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn goldens_from_simulated_frames() {
    let ctx = ctx();
    let scene = fixed_scene(Pass::Normals);
    let fluid = fixed_scene(Pass::Fluid);
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let mut failures = Vec::new();
    for frame in 0..3u32 {
        if frame > 0 {
            sim.advance(&ctx, setup.substeps * 3).unwrap();
        }
        for (s, name) in [(&scene, "normals"), (&fluid, "fluid")] {
            let img = render(&ctx, s, &sim, setup.spacing);
            check(&format!("tiny_{name}_{frame}"), &img, &mut failures);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The `fluid` pass with spray, foam and bubbles (`[diffuse]`) over the fixed cube: a foam sheet
/// on its top, a spray cloud above it and bubbles inside, from fixed diffuse data (no simulation,
/// so the golden holds across devices as the fixed ones do). A golden of its own, so the other
/// goldens (diffuse off) stay as they were.
#[test]
fn golden_with_diffuse_particles() {
    let ctx = ctx();
    let (pos, s) = fixed_particles();
    let c = Config { spacing: s, ..Default::default() };
    let vel = vec![[0.0f32; 4]; pos.len()];
    let mut scene = fixed_scene(Pass::Fluid);
    scene.diffuse.enabled = true;
    let mut su = setup(&c, pos, vel);
    su.diffuse = tidal::sim::diffuse::DiffuseParams::from_scene(&scene);
    let sim = Simulation::new(&ctx, &su).unwrap();
    let mut rng = Rng(0xd1ff);
    let mut d = tidal::cpu::diffuse::DiffuseState::default();
    for (count, lo, hi, kind) in [
        (400, [0.3, 0.655, 0.3], [0.7, 0.67, 0.7], 1.0),
        (120, [0.4, 0.72, 0.4], [0.6, 0.9, 0.6], 0.0),
        (200, [0.32, 0.3, 0.32], [0.68, 0.6, 0.68], 2.0),
    ] {
        for _ in 0..count {
            d.pos.push([rng.range(lo[0], hi[0]), rng.range(lo[1], hi[1]), rng.range(lo[2], hi[2]), 1.0]);
            d.vel.push([0.0, 0.0, 0.0, kind]);
        }
    }
    tidal::sim::diffuse::upload_state(&ctx, &sim.buffers, &d);
    let mut failures = Vec::new();
    let img = render(&ctx, &scene, &sim, s);
    check("fixed_fluid_diffuse", &img, &mut failures);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The obstacle built-ins (`obstacle_dam`: a box; `bunny_bath`: an OBJ mesh; `wave_tank`: a
/// piston paddle; `floating`: dynamic crates) at 3000 particles,
/// 128 x 72, after 4 simulated frames, in the fluid pass. One test each, so the test threads
/// share them out.
fn golden_of_obstacle_scene(name: &str) {
    let ctx = ctx();
    let mut failures = Vec::new();
    let sets: Vec<String> = ["simulation.particles=3000", "render.width=128", "render.height=72"].iter().map(|s| s.to_string()).collect();
    let scene = Scene::load(name, &sets).unwrap();
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    for _ in 0..4 {
        sim.advance_frame(&ctx).unwrap();
    }
    let img = render(&ctx, &scene, &sim, setup.spacing);
    check(&format!("{name}_fluid"), &img, &mut failures);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn golden_of_obstacle_dam() {
    golden_of_obstacle_scene("obstacle_dam");
}

#[test]
fn golden_of_bunny_bath() {
    golden_of_obstacle_scene("bunny_bath");
}

#[test]
fn golden_of_wave_tank() {
    golden_of_obstacle_scene("wave_tank");
}

#[test]
fn golden_of_floating() {
    golden_of_obstacle_scene("floating");
}

/// The `fountain` built-in (an emitter and a drain: the particle count changes every frame) at
/// 3000 particles, 128 x 72, after 6 simulated frames, in the fluid pass.
#[test]
fn golden_of_the_fountain() {
    let ctx = ctx();
    let sets: Vec<String> = ["simulation.particles=3000", "render.width=128", "render.height=72"].iter().map(|s| s.to_string()).collect();
    let scene = Scene::load("fountain", &sets).unwrap();
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    for _ in 0..6 {
        sim.advance_frame(&ctx).unwrap();
    }
    assert!(sim.num_particles() != setup.params.num_particles, "the count changed");
    let mut failures = Vec::new();
    let img = render(&ctx, &scene, &sim, setup.spacing);
    check("fountain_fluid", &img, &mut failures);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
