//! Rigid-rigid contact (stage `contact`, src/cpu/contact.rs): a heavy box dropped on another
//! stays on it, a sphere dropped on a static pillar stays on it, two overlapping spheres part
//! without gaining energy, and the stage on the GPU follows its twin.
//!
//! The scene is dry where the bodies are (a handful of fluid particles in a far corner keep the
//! fluid stages running), so nothing but the contact keeps the bodies apart: without it the top
//! box falls through the lower one to the floor, and the sphere through the pillar. Tolerance:
//! each substep's contact moves the bodies fully apart, and gravity then pulls a resting body
//! in by g dt^2 (about 1e-5 m) before the next one; 1 mm (0.04 spacings) also covers the top
//! box's rocking on its deepest corner (one contact point per pair and substep).

mod common;

use common::ctx;
use tidal::gpu::readback::read_buffer;
use tidal::gpu::types::SolidGpu;
use tidal::scene::Scene;
use tidal::sim::{SimSetup, Simulation};

/// Box A (0.15 m, density 2000) on the floor, box B (0.1 m, density 2000) with its bottom
/// `gap` m above A's top, a static pillar (0.1 x 0.2 x 0.1 m) and a sphere (radius 0.04 m,
/// density 2000) with its bottom `gap` m above the pillar's top; 32 fluid particles in a corner.
fn scene(gap: f32, backend: &str) -> Scene {
    let b_y = 0.15 + 0.05 + gap;
    let s_y = 0.2 + 0.04 + gap;
    let text = format!(
        "name = \"stack\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.5, 0.6, 0.5]\n\
         [[fluid]]\nmin = [0, 0, 0]\nmax = [0.1, 0.05, 0.1]\n\
         [[obstacle]]\nshape = \"box\"\nsize = [0.15, 0.15, 0.15]\ntranslation = [0.3, 0.075, 0.3]\ndynamic = true\ndensity = 2000\n\
         [[obstacle]]\nshape = \"box\"\nsize = [0.1, 0.1, 0.1]\ntranslation = [0.3, {b_y}, 0.3]\ndynamic = true\ndensity = 2000\n\
         [[obstacle]]\nshape = \"box\"\nsize = [0.1, 0.2, 0.1]\ntranslation = [0.12, 0.1, 0.38]\n\
         [[obstacle]]\nshape = \"sphere\"\nradius = 0.04\ntranslation = [0.12, {s_y}, 0.38]\ndynamic = true\ndensity = 2000\n\
         [simulation]\nspacing = 0.025\nbackend = \"{backend}\"\n[output]\nfps = 20\n"
    );
    Scene::from_toml_str(&text, "test", &[]).expect("scene")
}

fn solids(ctx: &tidal::gpu::GpuContext, sim: &Simulation) -> Vec<SolidGpu> {
    read_buffer::<SolidGpu>(ctx, &sim.buffers.solids, 4).unwrap()
}

#[test]
fn bodies_dropped_on_bodies_stay_on_them() {
    let ctx = ctx();
    let setup = SimSetup::from_scene(&scene(0.05, "cpu"), ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let mut worst = (f32::MAX, f32::MAX);
    let mut last = Vec::new();
    for f in 1..=20u32 {
        sim.advance_frame(&ctx).unwrap();
        sim.check_flags(&ctx, f, 0).unwrap();
        let s = solids(&ctx, &sim);
        // B's bottom over A's top; the sphere's bottom over the pillar's top (m).
        let stack = (s[1].trans[1] - 0.05) - (s[0].trans[1] + 0.075);
        let ball = (s[3].trans[1] - 0.04) - 0.2;
        eprintln!("t {:.2} s: B over A {stack:.5} m, sphere over pillar {ball:.5} m, B v {:.4}, sphere v {:.4}", f as f32 / 20.0, s[1].vel[1], s[3].vel[1]);
        worst = (worst.0.min(stack), worst.1.min(ball));
        last = s;
    }
    assert!(worst.0 > -1e-3, "box B sank {} m into box A", -worst.0);
    assert!(worst.1 > -1e-3, "the sphere sank {} m into the pillar", -worst.1);
    let s = &last;
    assert!((s[0].trans[1] - 0.075).abs() < 1e-3, "box A left the floor: centre at {} m", s[0].trans[1]);
    let stack = (s[1].trans[1] - 0.05) - (s[0].trans[1] + 0.075);
    let ball = (s[3].trans[1] - 0.04) - 0.2;
    assert!(stack < 1e-3, "box B is not resting on box A: {stack} m above it");
    assert!(ball < 1e-3, "the sphere is not resting on the pillar: {ball} m above it");
    for k in [1usize, 3] {
        let v = (0..3).map(|a| s[k].vel[a] * s[k].vel[a]).sum::<f32>().sqrt();
        assert!(v < 0.02, "body {k} still moves at {v} m/s after 1 s");
    }
}

/// The stage on the GPU against its twin: four substeps with B and the sphere 2 mm inside what
/// they rest on, so every substep resolves contacts. The fluid's force does not reach the
/// bodies here, so the poses are compared at 1e-6 m and the velocities at 1e-5 of g dt (the
/// float noise of the impulse arithmetic).
#[test]
fn contact_gpu_follows_twin() {
    let ctx = ctx();
    let run = |backend: &str| {
        let setup = SimSetup::from_scene(&scene(-0.002, backend), ctx.max_binding()).unwrap();
        let mut sim = Simulation::new(&ctx, &setup).unwrap();
        assert_eq!(sim.on_cpu(), backend == "cpu");
        sim.begin_frame(&ctx).unwrap();
        for _ in 0..4 {
            sim.substep(&ctx).unwrap();
        }
        solids(&ctx, &sim)
    };
    let (g, c) = (run("gpu"), run("cpu"));
    for k in [0usize, 1, 3] {
        eprintln!("body {k}: gpu {:?} {:?}\n        cpu {:?} {:?}", g[k].trans, g[k].vel, c[k].trans, c[k].vel);
        for a in 0..3 {
            assert!((g[k].trans[a] - c[k].trans[a]).abs() <= 1e-6, "body {k} position {a}: {} vs {}", g[k].trans[a], c[k].trans[a]);
            assert!((g[k].vel[a] - c[k].vel[a]).abs() <= 1e-5, "body {k} velocity {a}: {} vs {}", g[k].vel[a], c[k].vel[a]);
            assert!((g[k].omega[a] - c[k].omega[a]).abs() <= 1e-4, "body {k} angular velocity {a}: {} vs {}", g[k].omega[a], c[k].omega[a]);
        }
    }
    // The contact pushed B and the sphere out: both above what they sank into.
    assert!(c[1].trans[1] - 0.05 >= c[0].trans[1] + 0.075 - 1e-4, "B still inside A: {:?} {:?}", c[1].trans, c[0].trans);
    assert!(c[3].trans[1] - 0.04 >= 0.2 - 1e-4, "the sphere still inside the pillar: {:?}", c[3].trans);
}

/// Two equal spheres (radius 0.04 m, density 1000) released 2 mm inside each other in the air:
/// the contact moves them apart by equal and opposite shares of the depth (equal masses: the
/// centre of mass stays put) and gives them no velocity along the line of centres (they were not
/// approaching: resolving an overlap adds no kinetic energy); they fall alike, and the GPU's
/// sphere-sphere path follows the twin.
#[test]
fn overlapping_spheres_part_without_gaining_energy() {
    let ctx = ctx();
    let run = |backend: &str| {
        let text = format!(
            "name = \"pair\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.5, 0.6, 0.5]\n\
             [[fluid]]\nmin = [0, 0, 0]\nmax = [0.1, 0.05, 0.1]\n\
             [[obstacle]]\nshape = \"sphere\"\nradius = 0.04\ntranslation = [0.2, 0.4, 0.3]\ndynamic = true\ndensity = 1000\n\
             [[obstacle]]\nshape = \"sphere\"\nradius = 0.04\ntranslation = [0.278, 0.4, 0.3]\ndynamic = true\ndensity = 1000\n\
             [simulation]\nspacing = 0.025\nbackend = \"{backend}\"\n[output]\nfps = 20\n"
        );
        let setup = SimSetup::from_scene(&Scene::from_toml_str(&text, "test", &[]).unwrap(), ctx.max_binding()).unwrap();
        let mut sim = Simulation::new(&ctx, &setup).unwrap();
        sim.begin_frame(&ctx).unwrap();
        for _ in 0..3 {
            sim.substep(&ctx).unwrap();
        }
        read_buffer::<SolidGpu>(&ctx, &sim.buffers.solids, 2).unwrap()
    };
    let (c, g) = (run("cpu"), run("gpu"));
    eprintln!("cpu {:?} {:?}\n    {:?} {:?}", c[0].trans, c[0].vel, c[1].trans, c[1].vel);
    let gap = (c[1].trans[0] - c[0].trans[0]) - 0.08;
    assert!(gap >= -1e-5, "the spheres still overlap by {} m", -gap);
    let centre = 0.5 * (c[0].trans[0] + c[1].trans[0]);
    assert!((centre - 0.239).abs() <= 1e-6, "the centre of mass moved along x to {centre} m");
    assert!(c[0].vel[0] == 0.0 && c[1].vel[0] == 0.0, "the overlap gave them velocity: {} and {} m/s", c[0].vel[0], c[1].vel[0]);
    assert!((c[0].vel[1] - c[1].vel[1]).abs() <= 1e-6, "both fall alike: {} vs {}", c[0].vel[1], c[1].vel[1]);
    for k in 0..2 {
        for a in 0..3 {
            assert!((g[k].trans[a] - c[k].trans[a]).abs() <= 1e-6, "sphere {k} position {a}: {} vs {}", g[k].trans[a], c[k].trans[a]);
            assert!((g[k].vel[a] - c[k].vel[a]).abs() <= 1e-5, "sphere {k} velocity {a}: {} vs {}", g[k].vel[a], c[k].vel[a]);
        }
    }
}
