//! Moving obstacles (`[obstacle.motion]`, `[[obstacle.keyframe]]`, src/sim/motion.rs): bad inputs
//! refused through the binary; the motion stage on the GPU bit for bit against its CPU twin; a
//! piston wave maker's wave travels at the shallow-water speed and no particle ever ends inside
//! the moving paddle.
//!
//! Tolerances. The crest speed of a long wave of height A on depth d is sqrt(g (d + A)) (the
//! solitary wave's speed, Boussinesq/Russell); the measured speed is a least-squares slope of the
//! crest's position over frames, within 10% (the bound: the wave is short and only ten
//! particle layers deep, so dispersion and the coarse surface take some percent). Inside the
//! paddle: after integrate's projection a particle lies on or outside the paddle's surface at
//! the substep's end pose, up to the rounding of the projection (1e-6 m, as tests/obstacles.rs).

mod common;

use common::ctx;
use tidal::gpu::readback::read_buffer;
use tidal::scene::Scene;
use tidal::sim::{SimSetup, Simulation};

/// Every `tests/fixtures/moving_*.toml` is refused with exit code 2, naming the file, the field
/// and what is wrong.
#[test]
fn bad_moving_obstacles_are_refused_naming_file_and_field() {
    let cases: &[(&str, &str, &str)] = &[
        ("mesh", "obstacle[0].shape", "\"mesh\" cannot be a dynamic obstacle"),
        ("keyframe_order", "obstacle[0].keyframe[1].time", "keyframe times must be strictly increasing"),
        ("zero_period", "obstacle[0].motion.period", "must be > 0"),
        ("motion_and_keyframe", "obstacle[0].motion", "not both"),
        ("dynamic_no_density", "obstacle[0].density", "a dynamic obstacle requires `density`"),
        ("dynamic_density_range", "obstacle[0].density", "must be > 0"),
        ("density_static", "obstacle[0].density", "is only used by a dynamic obstacle"),
    ];
    common::assert_bad_fixtures("moving_", cases);
}

/// A small tank with a paddle moved by translation keyframes (and a static wall beside it), on
/// `backend`.
fn keyed_scene(backend: &str) -> Scene {
    let text = format!(
        "name = \"keyed\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.4, 0.3, 0.1]\n\
         [[fluid]]\nmin = [0.1, 0, 0]\nmax = [0.4, 0.1, 0.1]\n\
         [[obstacle]]\nshape = \"box\"\nsize = [0.04, 0.3, 0.1]\ntranslation = [0.06, 0.15, 0.05]\n\
         [[obstacle.keyframe]]\ntime = 0.0\n[[obstacle.keyframe]]\ntime = 0.2\ntranslation = [0.12, 0.15, 0.05]\n\
         [[obstacle]]\nshape = \"box\"\nsize = [0.04, 0.04, 0.1]\ntranslation = [0.3, 0.02, 0.05]\n\
         [simulation]\nspacing = 0.02\nbackend = \"{backend}\"\n[output]\nfps = 50\n"
    );
    Scene::from_toml_str(&text, "test", &[]).expect("scene")
}

/// The motion stage on the GPU equals its twin bit for bit (the bodies' poses, the solids, the
/// re-binned boundary's positions, velocities and cell ranges); over six substeps of a paddle
/// pushing water the GPU and CPU runs agree to rounding (tests/dfsph_gpu.rs's bounds: the GPU may
/// fuse multiply-adds in the solves).
#[test]
fn motion_gpu_matches_twin() {
    let ctx = ctx();
    let setup = |backend: &str| SimSetup::from_scene(&keyed_scene(backend), ctx.max_binding()).unwrap();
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
    let bits = |v: &[[f32; 4]]| v.iter().flat_map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&read_buffer::<[f32; 4]>(&ctx, &b.bnd_pos, nb).unwrap()), bits(&twin.pos), "boundary positions");
    assert_eq!(bits(&read_buffer::<[f32; 4]>(&ctx, &b.bnd_vel, nb).unwrap()), bits(&twin.vel), "boundary velocities");
    assert_eq!(read_buffer::<[u32; 2]>(&ctx, &b.bnd_ranges, p.grid_dims[3] as usize).unwrap(), twin.ranges, "boundary ranges");
    let gsol: Vec<tidal::gpu::types::SolidGpu> = read_buffer(&ctx, &b.solids, 2).unwrap();
    assert_eq!(gsol, solids.list, "the solids' poses");
    assert!(gsol[0].trans[0] > 0.06 && gsol[0].vel[0] > 0.29, "the paddle moves at 0.3 m/s: {:?}", gsol[0]);
    assert_eq!((gsol[0].moving, gsol[1].moving), (1, 0));
    assert!(twin.vel.iter().filter(|v| v[0] > 0.29).count() as u64 == gs.obstacles.boundary_counts[0], "every paddle particle moves");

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
    let vm = cs.vel.iter().map(|v| v[0].abs().max(v[1].abs()).max(v[2].abs())).fold(0.0f32, f32::max);
    let dv = gs.vel.iter().zip(&cs.vel).map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0f32, f32::max)).fold(0.0f32, f32::max);
    assert!(dv <= 1e-3 * vm, "velocities differ by {dv} (max {vm})");
    // The paddle pushed the water.
    assert!(cs.vel.iter().any(|v| v[0] > 0.05), "no particle was pushed");
}

/// A piston stroke in a 1 m tank with 0.1 m of water: the wave's crest travels at about
/// sqrt(g (d + A)) (within 10%), and no particle is inside the paddle at any frame.
///
/// The tank is a plane slice two particles thick (z 0 .. 0.02 m) with free-slip walls, as the
/// sloshing tank in tests/sloshing.rs: the long wave is a plane flow, and free-slip front and back
/// walls add no friction the theory lacks (the paddle spans the slice, so it pushes every particle
/// column alike). Measured: 1.011 m/s against 1.046 m/s (3.4% slow), in 1/4 of the time of the
/// former slice of four particles with no-slip walls (0.999 against 1.060 m/s, 5.8% slow).
#[test]
fn piston_wave_travels_at_the_shallow_water_speed() {
    let ctx = ctx();
    let (d, stroke, t_stroke) = (0.1f32, 0.05f32, 0.25f32);
    let text = format!(
        "name = \"piston\"\n[domain]\nmin = [0, 0, 0]\nmax = [1.2, 0.3, 0.02]\nslip = \"free-slip\"\n\
         [[fluid]]\nmin = [0.08, 0, 0]\nmax = [1.2, {d}, 0.02]\n\
         [[obstacle]]\nshape = \"box\"\nsize = [0.04, 0.3, 0.02]\ntranslation = [0.06, 0.15, 0.01]\nslip = \"free-slip\"\n\
         [[obstacle.keyframe]]\ntime = 0.0\n[[obstacle.keyframe]]\ntime = {t_stroke}\ntranslation = [{}, 0.15, 0.01]\n\
         [simulation]\nspacing = 0.01\nbackend = \"cpu\"\n[output]\nfps = 20\n",
        0.06 + stroke
    );
    let scene = Scene::from_toml_str(&text, "test", &[]).expect("scene");
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let mut crests: Vec<(f32, f32, f32)> = Vec::new();
    for f in 1..=20u32 {
        sim.advance_frame(&ctx).unwrap();
        sim.check_flags(&ctx, f, 0).unwrap();
        let t = f as f32 / 20.0;
        let s = sim.read_state(&ctx).unwrap();
        // The paddle's x extent at t (keyframes: linear, then held).
        let cx = 0.06 + stroke * (t / t_stroke).min(1.0);
        for p in &s.pos {
            let inside = (p[0] - cx).abs() < 0.02 - 1e-6 && p[1] < 0.3 - 1e-6;
            assert!(!inside, "frame {f}: a particle at {p:?} is inside the paddle (x {cx} +- 0.02)");
        }
        // Surface height per 2 cm column beyond the paddle: the highest particle.
        let mut h = [0.0f32; 60];
        for p in &s.pos {
            let k = ((p[0] / 0.02) as usize).min(59);
            h[k] = h[k].max(p[1]);
        }
        let (k, top) = (12..58).map(|k| (k, h[k])).fold((0, 0.0f32), |a, b| if b.1 > a.1 { b } else { a });
        crests.push((t, 0.02 * (k as f32 + 0.5), top));
    }
    // The crest once clear of the paddle and before the far wall: x in 0.35 .. 1.0 m.
    let pts: Vec<&(f32, f32, f32)> = crests.iter().filter(|c| c.1 > 0.35 && c.1 < 1.0).collect();
    assert!(pts.len() >= 4, "crest track too short: {crests:?}");
    let n = pts.len() as f32;
    let (mt, mx) = (pts.iter().map(|c| c.0).sum::<f32>() / n, pts.iter().map(|c| c.1).sum::<f32>() / n);
    let speed = pts.iter().map(|c| (c.0 - mt) * (c.1 - mx)).sum::<f32>() / pts.iter().map(|c| (c.0 - mt) * (c.0 - mt)).sum::<f32>();
    // The top particle's centre is half a spacing below the surface.
    let amp = pts.iter().map(|c| c.2).sum::<f32>() / n + 0.005 - d;
    let want = (9.81 * (d + amp)).sqrt();
    eprintln!("crest track {crests:?}; speed {speed} m/s, amplitude {amp} m, sqrt(g (d + A)) = {want} m/s");
    assert!(amp > 0.005, "no wave: amplitude {amp}");
    assert!((speed - want).abs() < 0.1 * want, "crest speed {speed} m/s, want {want} m/s within 10%");
}

/// The cube [-1, 1]^3 as an OBJ (quads, triangulated by tobj).
const CUBE_OBJ: &str = "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
                        f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n";

/// A tank with a paddle pushed and turned by keyframes (0.12 m along x and 20 degrees about z
/// in 0.2 s): a box, or the same box as a cube mesh scaled to its size (written to `dir`).
fn turning_paddle(dir: &std::path::Path, mesh: bool, backend: &str) -> Scene {
    std::fs::write(dir.join("cube.obj"), CUBE_OBJ).unwrap();
    let shape = if mesh { "shape = \"mesh\"\nmesh = \"cube.obj\"\nscale = [0.02, 0.1, 0.05]\n" } else { "shape = \"box\"\nsize = [0.04, 0.2, 0.1]\n" };
    let text = format!(
        "name = \"turning\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.4, 0.3, 0.1]\n\
         [[fluid]]\nmin = [0.1, 0, 0]\nmax = [0.4, 0.1, 0.1]\n\
         [[obstacle]]\n{shape}translation = [0.06, 0.12, 0.05]\n\
         [[obstacle.keyframe]]\ntime = 0.0\n[[obstacle.keyframe]]\ntime = 0.2\ntranslation = [0.18, 0.12, 0.05]\nrotation = [0, 0, -20]\n\
         [simulation]\nspacing = 0.02\nbackend = \"{backend}\"\n[output]\nfps = 50\n"
    );
    let path = dir.join(if mesh { "mesh.toml" } else { "box.toml" });
    std::fs::write(&path, text).unwrap();
    Scene::load(&path.to_string_lossy(), &[]).expect("scene")
}

/// A mesh can move: a cube mesh paddle scaled to a box's size and moved by the same keyframes
/// (translation and rotation) is sampled on its own lattice like the moving box (the same
/// boundary particles to 1e-6 m), follows the same poses, pushes the water as the box does (the
/// particles agree to 1e-4 m after ten substeps: the projection reads the mesh's distance grid
/// instead of the box's formula) and no particle is ever inside it (its distance grid read in
/// its frame at the substep's end pose, as integrate projects, 1e-6 m). On the GPU the mesh
/// paddle follows its CPU twin (tests/dfsph_gpu.rs's bounds, as `motion_gpu_matches_twin`).
#[test]
fn a_mesh_paddle_moves_like_the_box_paddle() {
    let ctx = ctx();
    let dir = tempfile::tempdir().unwrap();
    let setup = |mesh: bool, backend: &str| SimSetup::from_scene(&turning_paddle(dir.path(), mesh, backend), ctx.max_binding()).unwrap();
    let (ms, bs) = (setup(true, "cpu"), setup(false, "cpu"));
    assert_eq!(ms.obstacles.boundary_counts, bs.obstacles.boundary_counts, "boundary particles per obstacle");
    assert!(ms.obstacles.boundary_counts[0] >= 100, "{:?}", ms.obstacles.boundary_counts);
    let db = common::max_diff4(&ms.boundary, &bs.boundary, 3).0;
    assert!(db <= 1e-6, "the mesh's boundary particles lie {db} m from the box's");
    assert_eq!(ms.pos.len(), bs.pos.len(), "the same fluid is cut out");
    let (mut m, mut b) = (Simulation::new(&ctx, &ms).unwrap(), Simulation::new(&ctx, &bs).unwrap());
    let inside = |sim: &Simulation, setup: &SimSetup, what: &str| {
        let e: Vec<tidal::gpu::types::SolidGpu> = read_buffer(&ctx, &sim.buffers.solids, 1).unwrap();
        let e = e[0];
        let s = sim.read_state(&ctx).unwrap();
        for x in &s.pos {
            let dx = [x[0] - e.trans[0], x[1] - e.trans[1], x[2] - e.trans[2]];
            let p = [e.m0, e.m1, e.m2].map(|r| r[0] * dx[0] + r[1] * dx[1] + r[2] * dx[2]);
            let d = tidal::cpu::integrate::solid_distance(&e, &setup.obstacles.packed.sdf, p).0;
            assert!(d >= -1e-6, "{what}: a particle at {x:?} is {} m inside the mesh paddle", -d);
        }
        (e, s)
    };
    m.begin_frame(&ctx).unwrap();
    b.begin_frame(&ctx).unwrap();
    for _ in 0..10 {
        m.substep(&ctx).unwrap();
        b.substep(&ctx).unwrap();
        inside(&m, &ms, "cpu");
    }
    let (em, sm) = inside(&m, &ms, "cpu");
    let eb: Vec<tidal::gpu::types::SolidGpu> = read_buffer(&ctx, &b.buffers.solids, 1).unwrap();
    for k in 0..3 {
        assert!((em.trans[k] - eb[0].trans[k]).abs() <= 1e-6 && (em.m0[k] - eb[0].m0[k]).abs() <= 1e-6, "the poses differ: {em:?} vs {:?}", eb[0]);
    }
    assert!(em.trans[0] > 0.07 && em.m0[1].abs() > 0.01, "the paddle moved and turned: {em:?}");
    let sb = b.read_state(&ctx).unwrap();
    assert_eq!(sm.ids, sb.ids);
    let dx = common::max_diff4(&sm.pos, &sb.pos, 3).0;
    eprintln!("boundary {:?}, mesh vs box water {dx} m, pose {:?}", ms.obstacles.boundary_counts, em.trans);
    assert!(dx <= 1e-4, "mesh and box paddles' water differs by {dx} m");
    assert!(sm.vel.iter().any(|v| v[0] > 0.05), "no particle was pushed");

    let gs = setup(true, "gpu");
    let mut g = Simulation::new(&ctx, &gs).unwrap();
    assert!(!g.on_cpu());
    g.begin_frame(&ctx).unwrap();
    for _ in 0..10 {
        g.substep(&ctx).unwrap();
        inside(&g, &gs, "gpu");
    }
    let sg = g.read_state(&ctx).unwrap();
    assert_eq!(sg.ids, sm.ids);
    let dx = common::max_diff4(&sg.pos, &sm.pos, 3).0;
    eprintln!("gpu vs cpu mesh water {dx} m");
    assert!(dx <= 1e-5, "GPU and CPU mesh paddles' water differs by {dx} m");
}
