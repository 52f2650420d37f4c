//! Dynamic rigid bodies (`dynamic = true`, src/sim/rigid.rs; Akinci et al. 2012 two-way
//! coupling, the pressure taken along the body's surface normals): a light box floats at its
//! Archimedes draft, a heavy one sinks to the floor, and the rigid stage on the GPU follows its
//! CPU twin.
//!
//! Measurement and tolerances. A box of density rho_b in water of density rho0 floats with the
//! fraction f = rho_b / rho0 of its height L submerged (Archimedes). The water level it is
//! measured against is the hydrostatic one: the fluid's volume at rest density, N m / rho0, plus
//! the submerged volume f a^2 L, over the pool's area A, so `f = (N m / (rho0 A) - y_bottom) /
//! (L - a^2 L / A)`, a the box's width. (The particles' top layer sits about 0.8 spacings below
//! that level, by the SPH free surface's packing, as in a pool without a box, so the particle
//! surface is not the reference.) The box is settled when its height varies by under 1.5 mm (1.2 %
//! of its height) over the last 0.5 s of 1.25 s; f is the mean over those 0.5 s, within 5 % of 0.5 as the issue asks
//! (0.475 to 0.525). The heavy box ends on the floor: its bottom within half a spacing of it. GPU against twin: the rigid stage
//! sums forces from the solves' kappas, which the GPU matches to 1e-3 of their magnitude
//! (tests/dfsph_gpu.rs), so the bodies' velocities are held to 1e-3 of their magnitude (plus
//! 1e-6 m/s) and their positions to 1e-6 m after a few substeps.

mod common;

use common::ctx;
use tidal::gpu::readback::read_buffer;
use tidal::gpu::types::SolidGpu;
use tidal::scene::Scene;
use tidal::sim::{SimSetup, Simulation};

/// A 0.35 m pool, 0.25 m of water, spacing 2.5 cm, and a 0.15 m box of `density` whose centre
/// starts at `y0`.
fn pool(density: f32, y0: f32, backend: &str) -> Scene {
    let text = format!(
        "name = \"float\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.35, 0.45, 0.35]\n\
         [[fluid]]\nmin = [0, 0, 0]\nmax = [0.35, 0.25, 0.35]\n\
         [[obstacle]]\nshape = \"box\"\nsize = [0.15, 0.15, 0.15]\ntranslation = [0.175, {y0}, 0.175]\ndynamic = true\ndensity = {density}\n\
         [simulation]\nspacing = 0.025\nbackend = \"{backend}\"\n[output]\nfps = 20\n"
    );
    Scene::from_toml_str(&text, "test", &[]).expect("scene")
}

fn solid(ctx: &tidal::gpu::GpuContext, sim: &Simulation) -> SolidGpu {
    read_buffer::<SolidGpu>(ctx, &sim.buffers.solids, 1).unwrap()[0]
}

/// Archimedes: a flat box of density 500 (0.2 x 0.125 x 0.2 m: ten spacings high at s =
/// 1.25 cm) floats with half its height submerged. The pool is 0.3 m square and 0.15 m deep
/// (the box's centre starts at the water's top); after 1.25 s the box is settled (its height
/// varies by under 1.5 mm over the last 0.5 s, about one heave period: measured 1.1 mm, the heave
/// still decaying) and upright, and its mean
/// submerged fraction over those 0.5 s is 0.5 within 5 % (measured: 0.514).
///
/// Resolution: at five spacings of height (s = 2.5 cm) the draft is 0.41 of the height, the
/// free surface's layer and the kernel's reach round the bottom edges being half the draft
/// (docs/physics.md, "Buoyancy"). Without `surface_normal_part` the ten-spacing box floats at
/// 0.47. FLOAT_SPACING (m) and FLOAT_BACKEND (`cpu` or `gpu`) run the same pool at another
/// spacing or on the GPU stages, for a resolution study on the GPU machine.
///
/// A floating cube of density 500 is unstable upright (negative metacentric height: it rolls onto
/// an edge), so the floating box is a flat one (metacentric height +2 cm).
#[test]
fn a_box_of_density_500_floats_half_submerged() {
    let ctx = ctx();
    let spacing = std::env::var("FLOAT_SPACING").unwrap_or_else(|_| "0.0125".into());
    let backend = std::env::var("FLOAT_BACKEND").unwrap_or_else(|_| "cpu".into());
    let (w, fill, l, side) = (0.3f32, 0.15f32, 0.125f32, 0.2f32);
    let text = format!(
        "name = \"float\"\n[domain]\nmin = [0, 0, 0]\nmax = [{w}, 0.3, {w}]\n\
         [[fluid]]\nmin = [0, 0, 0]\nmax = [{w}, {fill}, {w}]\n\
         [[obstacle]]\nshape = \"box\"\nsize = [{side}, {l}, {side}]\ntranslation = [{c}, {fill}, {c}]\ndynamic = true\ndensity = 500\n\
         [simulation]\nspacing = {spacing}\nbackend = \"{backend}\"\n[output]\nfps = 20\n",
        c = 0.5 * w
    );
    let scene = Scene::from_toml_str(&text, "test", &[]).expect("scene");
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let p = setup.params;
    let area = w * w;
    let level = p.num_particles as f32 * p.mass / p.rest_density / area;
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let (mut fractions, mut heights) = (Vec::new(), Vec::new());
    for f in 1..=25u32 {
        sim.advance_frame(&ctx).unwrap();
        sim.check_flags(&ctx, f, 0).unwrap();
        let s = solid(&ctx, &sim);
        let frac = (level - (s.trans[1] - 0.5 * l)) / (l - side * side * l / area);
        eprintln!("t {:.2} s: box y {:.4} m, v {:.4} m/s, submerged fraction {frac:.3}", f as f32 / 20.0, s.trans[1], s.vel[1]);
        if f > 15 {
            fractions.push(frac);
            heights.push(s.trans[1]);
        }
        // Upright: no wall contact or torque tips a symmetric box in a symmetric pool.
        assert!(s.m1[1] > 0.99, "frame {f}: the box tipped: {:?}", s.m1);
    }
    let mean = fractions.iter().sum::<f32>() / fractions.len() as f32;
    let range = heights.iter().cloned().fold(f32::MIN, f32::max) - heights.iter().cloned().fold(f32::MAX, f32::min);
    eprintln!("spacing {spacing} m, {backend}, {} particles: hydrostatic level {level} m; submerged fraction {mean}, height range {range} m", p.num_particles);
    assert!(range < 1.5e-3, "not settled: the box's height varies by {range} m over the last 0.5 s");
    assert!((mean - 0.5).abs() <= 0.025, "submerged fraction {mean}, want 0.5 within 5 %");
}

#[test]
fn a_box_of_density_2000_sinks_to_the_floor() {
    let ctx = ctx();
    let scene = pool(2000.0, 0.2, "cpu");
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let mut last = 1.0f32;
    for f in 1..=14u32 {
        sim.advance_frame(&ctx).unwrap();
        sim.check_flags(&ctx, f, 0).unwrap();
        let s = solid(&ctx, &sim);
        last = s.trans[1] - 0.075;
        eprintln!("t {:.2} s: bottom {last:.4} m, v {:.4} m/s", f as f32 / 20.0, s.vel[1]);
        assert!(last > -1e-4, "frame {f}: the box went through the floor: bottom at {last} m");
    }
    assert!(last < 0.5 * setup.spacing, "the box's bottom is at {last} m, not on the floor");
}

/// The rigid stage on the GPU against its twin: three substeps of the floating box.
#[test]
fn rigid_gpu_follows_twin() {
    let ctx = ctx();
    let run = |backend: &str| {
        let setup = SimSetup::from_scene(&pool(500.0, 0.3, backend), ctx.max_binding()).unwrap();
        let mut sim = Simulation::new(&ctx, &setup).unwrap();
        assert_eq!(sim.on_cpu(), backend == "cpu");
        sim.begin_frame(&ctx).unwrap();
        for _ in 0..4 {
            sim.substep(&ctx).unwrap();
        }
        solid(&ctx, &sim)
    };
    let (g, c) = (run("gpu"), run("cpu"));
    eprintln!("gpu {g:?}\ncpu {c:?}");
    assert!(c.vel[1] < -0.01, "the box falls: {:?}", c.vel);
    for k in 0..3 {
        assert!((g.trans[k] - c.trans[k]).abs() <= 1e-6, "position {k}: {} vs {}", g.trans[k], c.trans[k]);
        let vm = c.vel[k].abs().max(c.vel[1].abs());
        assert!((g.vel[k] - c.vel[k]).abs() <= 1e-3 * vm + 1e-6, "velocity {k}: {} vs {}", g.vel[k], c.vel[k]);
        assert!((g.omega[k] - c.omega[k]).abs() <= 1e-3 * vm + 1e-6, "angular velocity {k}: {} vs {}", g.omega[k], c.omega[k]);
    }
}

/// The pressure force a body takes from a boundary particle keeps only its components along the
/// normals of the faces fluid reaches it through (s = 2.5 cm, h = 5 cm): a box's bottom particle
/// only the vertical one, a side particle within h - s/2 of the bottom the vertical and the
/// side's, one higher up only the side's, a corner's all three; a sphere's the radial one; a
/// cylinder's side the radial one in its cross section, its cap's the axial one; in a turned body
/// the same in its own frame.
#[test]
fn a_body_takes_the_pressure_force_along_its_surface_normals() {
    use bytemuck::Zeroable;
    use tidal::cpu::motion::quat_mat;
    use tidal::cpu::rigid::surface_normal_part;
    use tidal::sim::obstacle::{KIND_BOX, KIND_CYLINDER, KIND_SPHERE};
    let mut p = tidal::gpu::types::SimParams::zeroed();
    p.spacing = 0.025;
    p.h = 0.05;
    let body = |kind: u32, half: [f32; 3], q: [f32; 4]| {
        let mut b = tidal::gpu::types::BodyGpu::zeroed();
        b.x = [1.0, 2.0, 3.0, 0.0];
        b.q = q;
        b.half = [half[0], half[1], half[2], 0.0];
        b.range[2] = kind;
        b
    };
    let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6);
    let f = [1.0f32, 2.0, 3.0];
    // The force at offset r (world axes) from the body's origin.
    let part = |b: &tidal::gpu::types::BodyGpu, r: [f32; 3]| surface_normal_part(&p, b, &quat_mat(b.q), r, f);
    let one = [0.0, 0.0, 0.0, 1.0];
    let b = body(KIND_BOX, [0.1, 0.05, 0.1], one);
    for (l, want) in [
        ([0.02, -0.0375, 0.01], [0.0, 2.0, 0.0]),
        ([0.02, -0.0125, 0.01], [0.0, 2.0, 0.0]),
        ([0.0875, -0.0375, 0.0], [1.0, 2.0, 0.0]),
        ([0.0875, -0.025, 0.0], [1.0, 2.0, 0.0]),
        ([0.0875, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ([-0.0875, 0.0375, 0.0875], f),
    ] {
        let got = part(&b, l);
        assert!(close(got, want), "box at {l:?}: {got:?}, want {want:?}");
    }
    let got = part(&body(KIND_SPHERE, [0.1, 0.1, 0.1], one), [0.0, 0.0, -0.09]);
    assert!(close(got, [0.0, 0.0, 3.0]), "sphere: {got:?}");
    let cyl = body(KIND_CYLINDER, [0.1, 0.2, 0.1], one);
    let got = part(&cyl, [0.06, 0.0, 0.06]);
    assert!(close(got, [2.0, 0.0, 2.0]), "cylinder side: {got:?}");
    let got = part(&cyl, [0.0, 0.19, 0.0]);
    assert!(close(got, [0.0, 2.0, 0.0]), "cylinder cap: {got:?}");
    // Turned a quarter about z: the box's local y is the world's -x.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let turned = body(KIND_BOX, [0.1, 0.05, 0.1], [0.0, 0.0, h, h]);
    let got = part(&turned, [0.0375, 0.02, 0.01]);
    assert!(close(got, [1.0, 0.0, 0.0]), "turned box: {got:?}");
}

/// A checkpoint holds the bodies: substeps after a restore repeat those after the save, bit for
/// bit (both backends).
#[test]
fn a_checkpoint_restores_the_bodies() {
    let ctx = ctx();
    for backend in ["cpu", "gpu"] {
        let setup = SimSetup::from_scene(&pool(500.0, 0.3, backend), ctx.max_binding()).unwrap();
        let mut sim = Simulation::new(&ctx, &setup).unwrap();
        sim.begin_frame(&ctx).unwrap();
        for _ in 0..2 {
            sim.substep(&ctx).unwrap();
        }
        let saved = sim.save_state(&ctx).unwrap();
        assert!(saved.iter().any(|(n, _)| n.ends_with("bodies")), "{backend}: no bodies section");
        let after = |sim: &mut Simulation| {
            for _ in 0..2 {
                sim.substep(&ctx).unwrap();
            }
            (solid(&ctx, sim), sim.read_state(&ctx).unwrap().pos)
        };
        let a = after(&mut sim);
        sim.restore_state(&ctx, &saved, 2).unwrap();
        let b = after(&mut sim);
        assert_eq!(a.0, b.0, "{backend}: the body after the restore");
        assert_eq!(a.1, b.1, "{backend}: the particles after the restore");
        assert!(a.0.vel[1] < 0.0, "{backend}: the box falls");
    }
}
