//! Hinged obstacles (`[obstacle.hinge]`, a flap wave maker; src/sim/motion.rs): bad inputs refused
//! through the binary; the motion stage on the GPU against its CPU twin; a flap hinged on the floor
//! turns by exactly `A sin(2 pi t / T)` about its hinge, pushes the water, and no particle is ever
//! inside it.
//!
//! Tolerances. The pose is evaluated in f32 from the frame's phase (f64 on the host): the angle
//! read back from the solid's rotation is held to 1e-5 rad and its centre to 1e-5 m of the
//! analytic pose. GPU and twin use each platform's `sin` and `cos`, so they agree to rounding:
//! 1e-6 m in positions, 1e-5 m/s in velocities (speeds of about 0.3 m/s). Inside the flap: after
//! integrate's projection a particle lies on or outside its surface at the substep's end pose, up
//! to the projection's rounding (1e-6 m, as tests/obstacles.rs).

mod common;

use common::ctx;
use tidal::gpu::readback::read_buffer;
use tidal::gpu::types::SolidGpu;
use tidal::scene::Scene;
use tidal::sim::{SimSetup, Simulation};

/// Every `tests/fixtures/hinge_*.toml` is refused with exit code 2, naming the file, the field
/// and what is wrong.
#[test]
fn bad_hinges_are_refused_naming_file_and_field() {
    let cases: &[(&str, &str, &str)] = &[
        ("zero_axis", "obstacle[0].hinge.axis", "has length 0"),
        ("amplitude_range", "obstacle[0].hinge.amplitude_deg", "allowed: 0 < value <= 90"),
        ("zero_period", "obstacle[0].hinge.period", "must be > 0"),
        ("and_motion", "obstacle[0].motion", "not both"),
        ("dynamic", "obstacle[0].hinge", "a dynamic obstacle is moved by the fluid"),
    ];
    common::assert_bad_fixtures("hinge_", cases);
}

/// A thin tank with water 0.1 m deep beyond a 2 cm thick, 0.2 m tall flap hinged on the floor at
/// x = 0.04 m, turning about +z by `amp_deg sin(2 pi t / 0.5 s)`.
fn flap_scene(backend: &str, spacing: f32, amp_deg: f32) -> Scene {
    let text = format!(
        "name = \"flap\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.6, 0.3, 0.06]\n\
         [[fluid]]\nmin = [0.07, 0, 0]\nmax = [0.6, 0.1, 0.06]\n\
         [[obstacle]]\nshape = \"box\"\nsize = [0.02, 0.2, 0.06]\ntranslation = [0.04, 0.1, 0.03]\nslip = \"free-slip\"\n\
         [obstacle.hinge]\naxis = [0, 0, 1]\npivot = [0.04, 0, 0.03]\namplitude_deg = {amp_deg}\nperiod = 0.5\n\
         [simulation]\nspacing = {spacing}\nbackend = \"{backend}\"\n[output]\nfps = 20\n"
    );
    Scene::from_toml_str(&text, "test", &[]).expect("scene")
}

/// The hinge's angle and the flap's centre from its solid: R's first column is (cos a, sin a, 0).
fn angle_and_centre(s: &SolidGpu) -> (f32, [f32; 3]) {
    (s.m0[1].atan2(s.m0[0]), [s.trans[0], s.trans[1], s.trans[2]])
}

/// The motion stage on the GPU against its twin after one substep (the bodies' poses, the solids,
/// the re-binned boundary), and every boundary particle moving at w x (x - pivot); then six
/// substeps of the flap pushing water agree to rounding between the backends.
#[test]
fn hinge_gpu_matches_twin() {
    let ctx = ctx();
    let setup = |backend: &str| SimSetup::from_scene(&flap_scene(backend, 0.02, 20.0), ctx.max_binding()).unwrap();
    let gs = setup("gpu");
    let mut g = Simulation::new(&ctx, &gs).unwrap();
    assert!(!g.on_cpu());
    g.begin_frame(&ctx).unwrap();
    let step = g.substep(&ctx).unwrap();
    let p = gs.params;
    let b = &g.buffers;
    let nb = p.num_boundary as usize;
    let mut bodies = gs.bodies.clone().expect("a moving obstacle");
    let mut solids = gs.obstacles.packed.clone();
    bodies.set_clock(0.0);
    let twin = bodies.motion(&p, &step, &mut solids);
    let close = |a: &[[f32; 4]], b: &[[f32; 4]], tol: f32, what: &str| {
        assert_eq!(a.len(), b.len());
        let d = a.iter().zip(b).map(|(x, y)| (0..4).map(|k| (x[k] - y[k]).abs()).fold(0.0f32, f32::max)).fold(0.0f32, f32::max);
        assert!(d <= tol, "{what} differ by {d}");
    };
    close(&read_buffer::<[f32; 4]>(&ctx, &b.bnd_pos, nb).unwrap(), &twin.pos, 1e-6, "boundary positions");
    close(&read_buffer::<[f32; 4]>(&ctx, &b.bnd_vel, nb).unwrap(), &twin.vel, 1e-5, "boundary velocities");
    assert_eq!(read_buffer::<[u32; 2]>(&ctx, &b.bnd_ranges, p.grid_dims[3] as usize).unwrap(), twin.ranges, "boundary ranges");
    let gsol: Vec<SolidGpu> = read_buffer(&ctx, &b.solids, 1).unwrap();
    let (ga, gc) = angle_and_centre(&gsol[0]);
    let (ca, cc) = angle_and_centre(&solids.list[0]);
    assert!((ga - ca).abs() <= 1e-6 && (0..3).all(|k| (gc[k] - cc[k]).abs() <= 1e-6), "solid pose: gpu {ga} {gc:?}, twin {ca} {cc:?}");
    assert!(ga > 0.0 && (gsol[0].omega[2] - solids.list[0].omega[2]).abs() <= 1e-5 && gsol[0].omega[2] > 1.0, "the flap turns: {:?}", gsol[0]);
    // Every flap particle moves at w x (x - pivot) (w about z, at the substep's middle).
    let w = bodies.list[0].w[2];
    let mut flap = 0;
    for (x, v) in twin.pos.iter().zip(&twin.vel) {
        if x[3] as u32 & tidal::sim::obstacle::OBSTACLE_FREE_SLIP_BIT == 0 {
            continue;
        }
        flap += 1;
        let (rx, ry) = (x[0] - 0.04, x[1]);
        let want = [-w * ry, w * rx];
        assert!((v[0] - want[0]).abs() <= 2e-3 * w.abs() && (v[1] - want[1]).abs() <= 2e-3 * w.abs(), "flap particle at {x:?} moves at {v:?}, want {want:?}");
    }
    assert_eq!(flap as u64, gs.obstacles.boundary_counts[0], "every flap particle");

    let cs = setup("cpu");
    let mut c = Simulation::new(&ctx, &cs).unwrap();
    c.begin_frame(&ctx).unwrap();
    c.substep(&ctx).unwrap();
    for _ in 0..5 {
        g.substep(&ctx).unwrap();
        c.substep(&ctx).unwrap();
    }
    let (gs, cs) = (g.read_state(&ctx).unwrap(), c.read_state(&ctx).unwrap());
    assert_eq!(gs.ids, cs.ids);
    let dx = gs.pos.iter().zip(&cs.pos).map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0f32, f32::max)).fold(0.0f32, f32::max);
    assert!(dx <= 1e-5, "positions differ by {dx} m");
}

/// Half a period of a 10-degree flap on the CPU twin: at every frame the flap's angle and centre
/// are the analytic hinge pose, no particle is inside it, and on its way back (+x) it pushes the
/// water next to it.
#[test]
fn a_flap_turns_about_its_hinge_and_pushes_the_water() {
    let ctx = ctx();
    let (amp, period) = (10f32.to_radians(), 0.5f32);
    let setup = SimSetup::from_scene(&flap_scene("cpu", 0.01, 10.0), ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let mut pushed = 0.0f32;
    for f in 1..=10u32 {
        sim.advance_frame(&ctx).unwrap();
        sim.check_flags(&ctx, f, 0).unwrap();
        let t = f as f32 / 20.0;
        let sol: Vec<SolidGpu> = read_buffer(&ctx, &sim.buffers.solids, 1).unwrap();
        let (a, c) = angle_and_centre(&sol[0]);
        let want = amp * (std::f32::consts::TAU * t / period).sin();
        // The centre (0.04, 0.1) turned by `want` about the pivot (0.04, 0).
        let wc = [0.04 - 0.1 * want.sin(), 0.1 * want.cos()];
        assert!((a - want).abs() <= 1e-5, "frame {f}: angle {a} rad, want {want}");
        assert!((c[0] - wc[0]).abs() <= 1e-5 && (c[1] - wc[1]).abs() <= 1e-5, "frame {f}: centre {c:?}, want {wc:?}");
        let s = sim.read_state(&ctx).unwrap();
        let (ca, sa) = (a.cos(), a.sin());
        for x in &s.pos {
            // The particle in the flap's frame (R^T (x - c)).
            let (dx, dy) = (x[0] - c[0], x[1] - c[1]);
            let (lx, ly) = (ca * dx + sa * dy, -sa * dx + ca * dy);
            let inside = lx.abs() < 0.01 - 1e-6 && ly.abs() < 0.1 - 1e-6;
            assert!(!inside, "frame {f}: a particle at {x:?} is inside the flap");
        }
        if t > 0.25 * period {
            let near = s.pos.iter().zip(&s.vel).filter(|(x, _)| x[0] < 0.12).map(|(_, v)| v[0]).fold(0.0f32, f32::max);
            pushed = pushed.max(near);
        }
    }
    // The flap's face at mid-depth (y = 0.05 m) peaks at A w y = 0.11 m/s.
    assert!(pushed > 0.05, "the flap pushed the water next to it at only {pushed} m/s");
}

/// A render from the particle cache draws the flap where it was: the cache's `frames.json`
/// records each moving obstacle's pose, and every frame rendered `--from` the cache equals the
/// simulated run's byte for byte (before, the flap was drawn at its rest pose).
#[test]
fn a_cache_render_draws_the_flap_at_its_recorded_pose() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("flap.toml");
    let text = "name = \"flap\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.6, 0.3, 0.06]\n\
                [[fluid]]\nmin = [0.07, 0, 0]\nmax = [0.6, 0.1, 0.06]\n\
                [[obstacle]]\nshape = \"box\"\nsize = [0.02, 0.2, 0.06]\ntranslation = [0.04, 0.1, 0.03]\n\
                [obstacle.hinge]\naxis = [0, 0, 1]\npivot = [0.04, 0, 0.03]\namplitude_deg = 30\nperiod = 0.4\n\
                [simulation]\nspacing = 0.02\n[output]\nfps = 20\nframes = 4\n[camera]\nposition = [0.3, 0.15, 0.8]\ntarget = [0.3, 0.12, 0.03]\n";
    std::fs::write(&scene, text).unwrap();
    let run = |args: &[&str], out: &std::path::Path| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_tidal")).args(args).arg("--out").arg(out).arg(&scene).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (sim_out, cache_out) = (tmp.path().join("sim"), tmp.path().join("cache"));
    run(&["render", "--progress", "none", "--pass", "normals", "--size", "64x48", "--export", "ply"], &sim_out);
    let cache = sim_out.join("flap/particles");
    let index: serde_json::Value = serde_json::from_slice(&std::fs::read(cache.join("frames.json")).unwrap()).unwrap();
    let angles: Vec<f64> = index["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let b = &e["bodies"][0];
            assert_eq!(b["obstacle"], 0, "{e}");
            // R's first column is (cos a, sin a, 0).
            b["rotation"][1][0].as_f64().unwrap().atan2(b["rotation"][0][0].as_f64().unwrap())
        })
        .collect();
    eprintln!("recorded angles {angles:?}");
    assert_eq!(angles.len(), 4);
    for (f, a) in angles.iter().enumerate() {
        let want = 30f64.to_radians() * (std::f64::consts::TAU * f as f64 / 20.0 / 0.4).sin();
        assert!((a - want).abs() < 1e-5, "frame {f}: recorded angle {a}, want {want}");
    }
    let args = ["render", "--progress", "none", "--pass", "normals", "--size", "64x48", "--from", cache.to_str().unwrap()];
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_tidal")).args(args).arg("--out").arg(&cache_out).arg(&scene).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in 0..4 {
        let name = format!("flap/normals/frame_{f:05}.png");
        let read = |p: std::path::PathBuf| std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let (a, b) = (read(sim_out.join(&name)), read(cache_out.join(&name)));
        assert!(a == b, "frame {f} rendered from the cache differs from the simulated run's");
    }
}
