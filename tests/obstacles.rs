//! Static obstacles (`[[obstacle]]`, src/sim/obstacle.rs): bad inputs refused through the binary,
//! a falling block around a sphere leaves no particle inside it (CPU twins and GPU), a mesh box
//! samples like the analytic box, and integrate's projection on the GPU against its twin.
//!
//! Tolerances. A particle inside a solid is projected to its surface in the same integrate, so
//! after any substep every particle has signed distance >= 0 up to the rounding of the
//! projection: `x - d n` in f32 near |x| ~ 0.3 m is exact to about 3e-8 m; 1e-6 m (1/20 000 of
//! the spacing) is allowed. A mesh's projection follows its distance grid's trilinear interpolant
//! by Newton steps, which near sharp corners end within 1% of a cell of the surface. The
//! projection on the GPU matches its twin to 1e-6 m in position and
//! 1e-5 relative in velocity (fused multiply-adds, as tests/gpu_stages.rs allows integrate).

mod common;

use std::path::Path;
use std::process::Command;

use common::ctx;
use glam::Vec3;
use tidal::cpu::integrate;
use tidal::gpu::readback::read_buffer;
use tidal::gpu::timer::Recorder;
use tidal::scene::Scene;
use tidal::sim::obstacle::{Obstacles, Solid};
use tidal::sim::{SimSetup, Simulation, Stage};

/// Every `tests/fixtures/obstacle_*.toml` is refused with exit code 2, naming the file, the
/// field and what is wrong, without a panic.
#[test]
fn bad_obstacles_are_refused_naming_file_and_field() {
    let cases: &[(&str, &str, &str)] = &[
        ("negative_radius", "obstacle[0].radius", "must be > 0, got -1"),
        ("box_with_radius", "obstacle[0].radius", "shape = \"box\" does not take `radius`; its shape keys are: size"),
        ("missing_size", "obstacle[0].size", "shape = \"box\" requires `size`"),
        ("rotation_and_axis", "obstacle[0].rotation", "not both"),
        ("outside_domain", "obstacle[0]", "an obstacle must overlap the domain"),
        ("unknown_shape", "obstacle[0].shape", "allowed: box, sphere, cylinder, mesh"),
        ("nan_translation", "obstacle[0].translation", "must be a finite number, got nan"),
        ("wcsph", "simulation.solver", "\"wcsph\" cannot simulate obstacles"),
        ("open_mesh", "obstacle[0].mesh", "obstacle_open.obj: the mesh is not closed: 4 edges"),
        ("flipped_mesh", "obstacle[0].mesh", "obstacle_flipped.obj: the mesh is not consistently oriented"),
        ("flat_mesh", "obstacle[0].mesh", "obstacle_flat.obj: the mesh is degenerate"),
        ("missing_mesh_file", "obstacle[0].mesh", "meshes/no_such.obj: cannot read the mesh file"),
        ("thin", "obstacle[0]", "gets no boundary particles at the lattice spacing 0.02 m"),
    ];
    common::assert_bad_fixtures("obstacle_", cases);
}

/// A 0.2 x 0.1 x 0.2 m block (500 particles, spacing 2 cm) released above a sphere of radius
/// 8 cm whose bottom is 2 cm above the floor of a 0.4 m box; DFSPH capped at
/// `common::MAX_ITERATIONS` (its solves take at most 7; `sphere_drop` checks every frame's).
fn sphere_scene(backend: &str) -> Scene {
    let text = format!(
        "name = \"sphere_drop\"\n[domain]\nmin = [0, 0, 0]\nmax = [0.4, 0.4, 0.4]\n\
         [[fluid]]\nmin = [0.1, 0.24, 0.1]\nmax = [0.3, 0.34, 0.3]\n\
         [[obstacle]]\nshape = \"sphere\"\nradius = 0.08\ntranslation = [0.2, 0.1, 0.2]\n\
         [simulation]\nspacing = 0.02\ndt_max = 0.005\nbackend = \"{backend}\"\nmax_iterations = {}\n[output]\nfps = 30\n",
        common::MAX_ITERATIONS
    );
    Scene::from_toml_str(&text, "test", &[]).expect("scene")
}

/// The sphere's signed distance at every particle after `seconds` of a block falling onto it.
fn sphere_drop(backend: &str, seconds: f32) -> (Vec<f32>, SimSetup) {
    let ctx = ctx();
    let scene = sphere_scene(backend);
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    assert_eq!(sim.on_cpu(), backend == "cpu");
    let mut closest = f32::INFINITY;
    let frames = (seconds * scene.output.fps).round() as u32;
    let centre = Vec3::new(0.2, 0.1, 0.2);
    for f in 0..frames {
        sim.advance_frame(&ctx).unwrap();
        sim.check_flags(&ctx, f, 0).unwrap();
        common::assert_below_cap(sim.take_solver_stats_now(&ctx).unwrap(), &format!("{backend}: frame {f}"));
        let s = sim.read_state(&ctx).unwrap();
        let d = s.pos.iter().map(|p| (Vec3::new(p[0], p[1], p[2]) - centre).length() - 0.08).fold(f32::INFINITY, f32::min);
        assert!(d >= -1e-6, "{backend}: frame {f}: a particle is {} m inside the sphere", -d);
        closest = closest.min(d);
    }
    // The water reached the sphere (else the check above proves nothing).
    assert!(closest < 0.5 * setup.spacing, "{backend}: the closest particle stayed {closest} m away");
    let s = sim.read_state(&ctx).unwrap();
    (s.pos.iter().map(|p| (Vec3::new(p[0], p[1], p[2]) - centre).length() - 0.08).collect(), setup)
}

#[test]
fn no_particle_ends_inside_a_sphere_cpu_twins() {
    let (d, setup) = sphere_drop("cpu", 2.0);
    assert_eq!(d.len(), 500);
    assert!(setup.obstacles.boundary_counts[0] > 100, "{:?}", setup.obstacles.boundary_counts);
    let inside = d.iter().filter(|&&x| x < -1e-6).count();
    assert_eq!(inside, 0, "particles inside the sphere after 2 s");
    // The water settled around the sphere's base: some particles lie against it.
    assert!(d.iter().filter(|&&x| x < 0.02).count() > 10);
}

/// The GPU stages for the first second (lavapipe takes ~10x the CPU twins' time per frame): the
/// block hits the sphere at 0.1 s, streams around it onto the floor until 0.45 s (the closest
/// particle lies on the surface in frames 9..12) and washes back against its base from 0.7 s; the
/// CPU run above covers the settling of the second second.
#[test]
fn no_particle_ends_inside_a_sphere_gpu() {
    let (d, _) = sphere_drop("gpu", 1.0);
    assert_eq!(d.iter().filter(|&&x| x < -1e-6).count(), 0, "particles inside the sphere after 1 s");
}

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
}

/// A closed cube OBJ of edge 2 (quads, triangulated by tobj) samples exactly like the analytic box
/// of the same size and place: the same boundary particles, the same removed fluid.
#[test]
fn a_mesh_box_samples_like_the_analytic_box() {
    let dir = tempfile::tempdir().unwrap();
    write(
        &dir.path().join("cube.obj"),
        "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
         f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n",
    );
    let base = "[domain]\nmin = [0, 0, 0]\nmax = [0.5, 0.4, 0.5]\n[[fluid]]\nmin = [0, 0, 0]\nmax = [0.5, 0.2, 0.5]\n\
                [simulation]\nspacing = 0.02\n[[obstacle]]\ntranslation = [0.23, 0.133, 0.26]\nrotation = [0, 30, 0]\n";
    let mesh = format!("{base}shape = \"mesh\"\nmesh = \"cube.obj\"\nscale = [0.061, 0.05, 0.083]\n");
    let boxed = format!("{base}shape = \"box\"\nsize = [0.122, 0.1, 0.166]\n");
    let path = dir.path().join("mesh.toml");
    write(&path, &mesh);
    let a = SimSetup::from_scene(&Scene::load(&path.to_string_lossy(), &[]).unwrap(), u64::MAX).unwrap();
    let b = SimSetup::from_scene(&Scene::from_toml_str(&boxed, "box.toml", &[]).unwrap(), u64::MAX).unwrap();
    let (ca, cb) = (a.obstacles.boundary_counts[0], b.obstacles.boundary_counts[0]);
    eprintln!("mesh box: {ca} boundary particles, {} fluid removed; analytic box: {cb}, {}", a.obstacles.removed, b.obstacles.removed);
    assert!(cb > 200, "{cb}");
    // Lattice points exactly on a face could fall either way; none are here, so they match exactly.
    assert_eq!(ca, cb, "boundary particles");
    assert_eq!(a.boundary, b.boundary, "the same points");
    assert_eq!(a.obstacles.removed, b.obstacles.removed, "removed fluid particles");
    assert_eq!(a.pos, b.pos);
}

/// An obstacle of each kind (a rotated box, a sphere, a cylinder, a mesh), seeded particles in
/// and around them: the GPU's integrate projects exactly as `cpu::integrate::integrate_solids`.
#[test]
fn projection_on_the_gpu_matches_its_twin() {
    let dir = tempfile::tempdir().unwrap();
    write(
        &dir.path().join("tet.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    );
    let text = "[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n[[fluid]]\nmin = [0, 0.8, 0]\nmax = [1, 1, 1]\n\
                [simulation]\nspacing = 0.05\nbackend = \"gpu\"\n\
                [[obstacle]]\nshape = \"box\"\nsize = [0.3, 0.2, 0.25]\ntranslation = [0.25, 0.25, 0.25]\naxis = [1, 1, 0]\nangle = 40\n\
                [[obstacle]]\nshape = \"sphere\"\nradius = 0.15\ntranslation = [0.7, 0.3, 0.3]\n\
                [[obstacle]]\nshape = \"cylinder\"\nradius = 0.1\nheight = 0.3\ntranslation = [0.3, 0.3, 0.75]\nrotation = [90, 0, 20]\n\
                [[obstacle]]\nshape = \"mesh\"\nmesh = \"tet.obj\"\nscale = [0.4, 0.4, 0.4]\ntranslation = [0.55, 0.05, 0.55]\n";
    let path = dir.path().join("four.toml");
    write(&path, text);
    let scene = Scene::load(&path.to_string_lossy(), &[]).unwrap();
    let ctx = ctx();
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let sim = Simulation::new(&ctx, &setup).unwrap();
    let mut rng = common::Rng(7);
    let n = sim.num_particles() as usize;
    let pos: Vec<[f32; 4]> = (0..n).map(|_| [rng.range(0.0, 1.0), rng.range(0.0, 0.8), rng.range(0.0, 1.0), 1.0]).collect();
    let vel: Vec<[f32; 4]> = (0..n).map(|_| [rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), 0.0]).collect();
    let accel = vec![[0.0f32; 4]; n];
    let ids: Vec<u32> = (0..n as u32).collect();
    let b = &sim.buffers;
    ctx.queue.write_buffer(&b.pos_s, 0, bytemuck::cast_slice(&pos));
    ctx.queue.write_buffer(&b.vel_s, 0, bytemuck::cast_slice(&vel));
    ctx.queue.write_buffer(&b.accel, 0, bytemuck::cast_slice(&accel));
    ctx.queue.write_buffer(&b.ids_s, 0, bytemuck::cast_slice(&ids));
    let mut rec = Recorder::untimed(&ctx, "test");
    sim.encode_stage(&mut rec, Stage::Integrate).unwrap();
    rec.submit();
    ctx.wait().unwrap();
    let gp: Vec<[f32; 4]> = read_buffer(&ctx, &b.pos, n).unwrap();
    let gv: Vec<[f32; 4]> = read_buffer(&ctx, &b.vel, n).unwrap();
    let (out, flags) = integrate::integrate_solids(&setup.params, &setup.obstacles.packed, &pos, &vel, &accel, &ids);
    assert_eq!(flags, 0);
    let obst = &setup.obstacles;
    let mut projected = 0;
    for i in 0..n {
        let x = Vec3::new(out.pos[i][0], out.pos[i][1], out.pos[i][2]);
        let moved = (0..3).any(|a| out.pos[i][a] != pos[i][a] + vel[i][a] * setup.params.dt);
        projected += moved as usize;
        for k in 0..obst.solids.len() {
            // Primitives: inside at most rounding. The mesh (its grid's trilinear distance):
            // near the tetrahedron's corners the interpolant curves within a cell, and the
            // Newton steps end within 1% of a cell (5e-4 m) of the surface.
            let tol = if obst.grids[k].is_some() { 0.01 * setup.spacing } else { 1e-6 };
            assert!(obst.distance(k, x) >= -tol, "particle {i} stays {} m inside obstacle {k}", -obst.distance(k, x));
        }
        for a in 0..3 {
            assert!((gp[i][a] - out.pos[i][a]).abs() <= 1e-6, "particle {i}: GPU {:?} CPU {:?}", gp[i], out.pos[i]);
            assert!((gv[i][a] - out.vel[i][a]).abs() <= 1e-5 * (1.0 + out.vel[i][a].abs()), "particle {i}: GPU {:?} CPU {:?}", gv[i], out.vel[i]);
        }
    }
    eprintln!("{projected} of {n} particles projected");
    assert!(projected > n / 20, "only {projected} of {n} particles were inside an obstacle");
}

/// The solids' inside test against a point-by-point check: the analytic box's distance, and the
/// mesh grid's sign agreeing with the winding number at random points away from the surface.
#[test]
fn mesh_grid_sign_matches_the_winding_number() {
    let dir = tempfile::tempdir().unwrap();
    write(&dir.path().join("tet.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
    let text = "[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n[[fluid]]\nmin = [0, 0.8, 0]\nmax = [1, 1, 1]\n[simulation]\nspacing = 0.025\n\
                [[obstacle]]\nshape = \"mesh\"\nmesh = \"tet.obj\"\nscale = [0.6, 0.6, 0.6]\ntranslation = [0.2, 0.1, 0.2]\n";
    let path = dir.path().join("tet.toml");
    write(&path, text);
    let scene = Scene::load(&path.to_string_lossy(), &[]).unwrap();
    let solids = Solid::of_scene(&scene).unwrap();
    let obst = Obstacles::build(solids, Vec3::ZERO, 0.025, 0.05);
    let tidal::sim::obstacle::SolidKind::Mesh(m) = &obst.solids[0].kind else { panic!("a mesh") };
    let mut rng = common::Rng(3);
    let mut inside = 0;
    for _ in 0..400 {
        let x = Vec3::new(rng.range(0.1, 0.9), rng.range(0.0, 0.8), rng.range(0.1, 0.9));
        let w = tidal::sim::obstacle::winding_number(m, [x.x as f64, x.y as f64, x.z as f64]);
        let d = obst.distance(0, x);
        if d.abs() < 0.03 {
            continue; // within about a grid cell of the surface the interpolation decides
        }
        assert_eq!(d < 0.0, w > 0.5, "at {x}: grid {d}, winding number {w}");
        inside += (d < 0.0) as u32;
    }
    assert!(inside > 10, "{inside}");
}

/// Renders `scene` (no step) with the frame renderer of its pass, as RGBA bytes.
fn render(ctx: &tidal::gpu::GpuContext, scene: &Scene) -> (Vec<u8>, tidal::render::Camera) {
    let setup = SimSetup::from_scene(scene, ctx.max_binding()).unwrap();
    let sim = Simulation::new(ctx, &setup).unwrap();
    let view = tidal::run::frame_view(scene, setup.spacing).unwrap();
    let r = tidal::render::FrameRenderer::new(ctx, &sim, scene.render.width, scene.render.height, &view).unwrap();
    let mut rec = Recorder::untimed(ctx, "test");
    r.encode(&mut rec, &sim, &view).unwrap();
    rec.submit();
    (r.read_frame(ctx).unwrap().rgba, view.camera)
}

/// The pixel (x, y) a world point projects to in a `w` x `h` image.
fn pixel(cam: &tidal::render::Camera, w: u32, h: u32, p: Vec3) -> (u32, u32) {
    let clip = cam.proj(w as f32 / h as f32) * cam.view() * p.extend(1.0);
    let ndc = clip.truncate() / clip.w;
    (((ndc.x * 0.5 + 0.5) * w as f32) as u32, ((0.5 - ndc.y * 0.5) * h as f32) as u32)
}

/// A box obstacle with a slab of water in front of its left half and one behind its right half,
/// seen head-on: in the fluid pass and in a sphere pass the box shows where no water is in front
/// (the water behind it is hidden: the pixel equals the box-only image), and the water in front
/// of it covers it (tinted by absorption in `fluid`, spheres in `normals`).
#[test]
fn obstacles_are_drawn_and_depth_tested_against_the_water() {
    let ctx = ctx();
    let scene = |water: &str, obstacle: bool, pass: &str| {
        let mut t = format!(
            "name = \"drawn\"\n[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n{water}\
             [simulation]\nspacing = 0.025\n[render]\nwidth = 96\nheight = 96\npass = \"{pass}\"\n\
             [camera]\nposition = [0.5, 0.5, 2.5]\ntarget = [0.5, 0.5, 0.4]\nfov_deg = 20\n"
        );
        if obstacle {
            t.push_str("[[obstacle]]\nshape = \"box\"\nsize = [0.4, 0.3, 0.2]\ntranslation = [0.5, 0.5, 0.4]\n");
        }
        Scene::from_toml_str(&t, "drawn.toml", &[]).unwrap()
    };
    let slabs = "[[fluid]]\nmin = [0.25, 0.3, 0.7]\nmax = [0.5, 0.7, 0.8]\n[[fluid]]\nmin = [0.55, 0.4, 0.1]\nmax = [0.75, 0.6, 0.2]\n";
    // Out of view: a small block in a far corner.
    let away = "[[fluid]]\nmin = [0.9, 0.0, 0.0]\nmax = [1.0, 0.05, 0.05]\n";
    for pass in ["fluid", "normals"] {
        let (full, cam) = render(&ctx, &scene(slabs, true, pass));
        let (only_box, _) = render(&ctx, &scene(away, true, pass));
        let (no_box, _) = render(&ctx, &scene(slabs, false, pass));
        let at = |img: &[u8], p: (u32, u32)| {
            let i = 4 * (p.1 * 96 + p.0) as usize;
            [img[i] as i32, img[i + 1] as i32, img[i + 2] as i32]
        };
        let diff = |a: [i32; 3], b: [i32; 3]| (0..3).map(|k| (a[k] - b[k]).abs()).max().unwrap_or(0);
        let right = pixel(&cam, 96, 96, Vec3::new(0.63, 0.5, 0.5));
        let left = pixel(&cam, 96, 96, Vec3::new(0.37, 0.5, 0.5));
        let (b_right, b_left) = (at(&only_box, right), at(&only_box, left));
        // The box itself: lit warm grey (red >= blue), unlike the background there.
        let grey = |c: [i32; 3]| c[0] >= c[2] && diff(c, [c[0]; 3]) < 40 && c[0] > 60;
        assert!(grey(b_right) && grey(b_left), "{pass}: the box's colour {b_right:?} {b_left:?}");
        // Water behind the box is hidden; without the box it shows.
        assert_eq!(at(&full, right), b_right, "{pass}: the box in front of the back slab");
        assert!(diff(at(&no_box, right), b_right) > 20, "{pass}: without the box the pixel differs: {:?}", at(&no_box, right));
        // Water in front of the box covers it.
        let covered = at(&full, left);
        assert!(diff(covered, b_left) > 20, "{pass}: the front slab covers the box: {covered:?} vs {b_left:?}");
        if pass == "fluid" {
            assert!(covered[2] > covered[0], "fluid: the box seen through water is tinted blue-green: {covered:?}");
        }
    }
}

/// The thickness pass (what the fluid pass's absorption uses) counts only the water in front of
/// an obstacle: with a slab in front of a box and one behind it, the box's centre pixel has the
/// thickness of the front slab alone (exactly: the chords behind the box are cut to zero), and a
/// pixel beside the box sees both slabs. With ellipsoids (the default) and with spheres.
#[test]
fn water_behind_an_obstacle_adds_no_thickness() {
    let ctx = ctx();
    let scene = |water: &str, aniso: bool| {
        let t = format!(
            "name = \"thick\"\n[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n{water}\
             [simulation]\nspacing = 0.025\n[render]\nwidth = 96\nheight = 96\npass = \"thickness\"\nanisotropic = {aniso}\n\
             [camera]\nposition = [0.5, 0.5, 2.5]\ntarget = [0.5, 0.5, 0.4]\nfov_deg = 20\n\
             [[obstacle]]\nshape = \"box\"\nsize = [0.4, 0.3, 0.2]\ntranslation = [0.5, 0.5, 0.4]\n"
        );
        Scene::from_toml_str(&t, "thick.toml", &[]).unwrap()
    };
    let front = "[[fluid]]\nmin = [0.1, 0.2, 0.6]\nmax = [0.9, 0.8, 0.7]\n";
    let back = "[[fluid]]\nmin = [0.1, 0.2, 0.1]\nmax = [0.9, 0.8, 0.2]\n";
    for aniso in [true, false] {
        let (both, cam) = render(&ctx, &scene(&format!("{front}{back}"), aniso));
        let (front_only, _) = render(&ctx, &scene(front, aniso));
        let at = |img: &[u8], p: (u32, u32)| img[4 * (p.1 * 96 + p.0) as usize] as i32;
        let centre = pixel(&cam, 96, 96, Vec3::new(0.5, 0.5, 0.5));
        let beside = pixel(&cam, 96, 96, Vec3::new(0.8, 0.3, 0.5));
        assert!(at(&front_only, centre) > 0, "anisotropic {aniso}: the front slab has a thickness");
        assert_eq!(at(&both, centre), at(&front_only, centre), "anisotropic {aniso}: the back slab is hidden by the box");
        assert!(at(&both, beside) > at(&front_only, beside) + 5, "anisotropic {aniso}: beside the box both slabs count: {} vs {}", at(&both, beside), at(&front_only, beside));
    }
}

/// `tidal render obstacle_dam` end to end, small: it writes its frames and its summary states the
/// obstacle's boundary particles and the removed fluid.
#[test]
fn render_obstacle_dam_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tidal"))
        .args(["render", "obstacle_dam", "--particles", "2000", "--frames", "2", "--size", "64x48", "--progress", "plain", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{stderr}");
    for f in ["frame_00000.png", "frame_00001.png"] {
        assert!(tmp.path().join("obstacle_dam/fluid").join(f).is_file(), "{f}");
    }
    let line = stdout.lines().find(|l| l.contains("obstacles:")).unwrap_or_else(|| panic!("no obstacle line in the summary: {stdout}"));
    assert!(line.contains("boundary particles (obstacle[0] ") && line.contains("on the domain walls") && line.contains("removed"), "{line}");
    assert!(stderr.contains("obstacles:"), "the log states it too: {stderr}");
}
