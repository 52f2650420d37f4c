//! Spray, foam and bubbles (Ihmsen et al. 2012; src/sim/diffuse.rs, src/cpu/diffuse.rs): the
//! GPU stages against their CPU twins, determinism, the behaviour the paper describes (a resting
//! pool makes nothing, a splash makes foam and spray, bubbles rise, foam dies), the capacity
//! clamp, the drawing in the `fluid` pass and the exported caches.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;
use tidal::cpu::diffuse::{self as cd, DiffuseState};
use tidal::gpu::readback::read_buffer;
use tidal::gpu::types::{GpuStruct, StepState};
use tidal::scene::Scene;
use tidal::sim::diffuse::DiffuseParams;
use tidal::sim::{SimSetup, Simulation};

/// The tiny scene's cube thrown at the floor at 3 m/s (it lands in the third frame), WCSPH on
/// the GPU stages, diffuse particles on.
fn splash(extra: &[&str]) -> Scene {
    let mut sets: Vec<String> = [
        "diffuse.enabled=true",
        "simulation.backend=\"gpu\"",
        "simulation.solver=\"wcsph\"",
        "fluid[0].velocity=[0, -3, 0]",
        "render.width=96",
        "render.height=96",
        "render.pass=\"fluid\"",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    sets.extend(extra.iter().map(|s| s.to_string()));
    Scene::load("tiny", &sets).unwrap()
}

fn sim_of(ctx: &tidal::gpu::GpuContext, scene: &Scene) -> Simulation {
    let setup = SimSetup::from_scene(scene, ctx.max_binding()).unwrap();
    Simulation::new(ctx, &setup).unwrap()
}

/// The fluid's last substep as the diffuse stages read it.
struct Fluid {
    pos_s: Vec<[f32; 4]>,
    vel_s: Vec<[f32; 4]>,
    normal: Vec<[f32; 4]>,
    ids: Vec<u32>,
    ranges: Vec<[u32; 2]>,
    dt: f32,
}

fn fluid_of(ctx: &tidal::gpu::GpuContext, sim: &Simulation) -> Fluid {
    let b = &sim.buffers;
    let n = sim.num_particles() as usize;
    let cells = sim.params.grid_dims[3] as usize;
    let st: Vec<StepState> = read_buffer(ctx, &b.step_state, 1).unwrap();
    Fluid {
        pos_s: read_buffer(ctx, &b.pos_s, n).unwrap(),
        vel_s: read_buffer(ctx, &b.vel_s, n).unwrap(),
        normal: read_buffer(ctx, &b.normal, n).unwrap(),
        ids: read_buffer(ctx, &b.ids_s, n).unwrap(),
        ranges: read_buffer(ctx, &b.ranges, cells).unwrap(),
        dt: st[0].t_frame,
    }
}

fn diffuse_now(ctx: &tidal::gpu::GpuContext, sim: &Simulation) -> DiffuseState {
    sim.read_diffuse(ctx).unwrap().expect("diffuse is on")
}

fn kinds(s: &DiffuseState) -> [usize; 3] {
    let mut k = [0; 3];
    for v in &s.vel {
        k[v[3] as usize] += 1;
    }
    k
}

fn run_frames(ctx: &tidal::gpu::GpuContext, sim: &mut Simulation, frames: u32) {
    for _ in 0..frames {
        sim.advance_frame(ctx).unwrap();
    }
}

/// Runs one more diffuse step on the GPU from the current state and the twin's on the same
/// input; returns (state before, GPU after, CPU after).
fn one_step_both(ctx: &tidal::gpu::GpuContext, sim: &mut Simulation) -> (DiffuseState, DiffuseState, DiffuseState) {
    let before = diffuse_now(ctx, sim);
    let f = fluid_of(ctx, sim);
    assert!(f.dt > 0.0);
    let mut rec = tidal::gpu::timer::Recorder::untimed(ctx, "test");
    sim.encode_diffuse(&mut rec).unwrap();
    rec.submit();
    let gpu = diffuse_now(ctx, sim);
    let dp = sim.diffuse.unwrap();
    let mut cpu = before.clone();
    cd::step_timed(&sim.params, &dp, f.dt, &mut cpu, &f.pos_s, &f.vel_s, &f.normal, &f.ids, &f.ranges, &mut |_, _| {});
    (before, gpu, cpu)
}

/// The splash's diffuse particles after 4 frames (`before`), and one more diffuse step from there on
/// the GPU and on the CPU twin: one run shared by the tests that need this state.
struct Splash4 {
    before: DiffuseState,
    gpu: DiffuseState,
    cpu: DiffuseState,
}

fn splash4() -> &'static Splash4 {
    static SPLASH: std::sync::OnceLock<Splash4> = std::sync::OnceLock::new();
    SPLASH.get_or_init(|| {
        let ctx = ctx();
        let mut sim = sim_of(&ctx, &splash(&[]));
        run_frames(&ctx, &mut sim, 4);
        let (before, gpu, cpu) = one_step_both(&ctx, &mut sim);
        Splash4 { before, gpu, cpu }
    })
}

fn assert_close(gpu: &DiffuseState, cpu: &DiffuseState, tol: f32) {
    assert_eq!((gpu.wanted, gpu.made, gpu.frame), (cpu.wanted, cpu.made, cpu.frame), "counters");
    assert_eq!(gpu.pos.len(), cpu.pos.len(), "live particles");
    let mut worst = 0.0f32;
    for (k, (g, c)) in gpu.pos.iter().zip(&cpu.pos).enumerate() {
        for a in 0..4 {
            worst = worst.max((g[a] - c[a]).abs());
        }
        assert_eq!(gpu.vel[k][3], cpu.vel[k][3], "class of slot {k}");
    }
    eprintln!("{} particles: largest GPU - CPU difference {worst:e}", gpu.pos.len());
    assert!(worst < tol, "positions (m) and lifetimes (s) differ by {worst}");
}

/// The WGSL struct and the Rust twin agree member by member (naga's layout).
#[test]
fn params_layout_matches_the_wgsl() {
    let src = tidal::gpu::shader::expand("sim/diffuse_potential", 64).unwrap();
    let m = naga::front::wgsl::parse_str(&src).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).unwrap();
    let (h, ty) = m.types.iter().find(|(_, t)| t.name.as_deref() == Some(DiffuseParams::WGSL_NAME)).unwrap();
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("not a struct") };
    assert_eq!(*span as usize, std::mem::size_of::<DiffuseParams>());
    assert_eq!(layouter[h].size as usize, std::mem::size_of::<DiffuseParams>());
    let fields = DiffuseParams::fields();
    assert_eq!(members.len(), fields.len());
    for (m_, (name, offset, size)) in members.iter().zip(&fields) {
        assert_eq!((m_.name.as_deref(), m_.offset as usize, layouter[m_.ty].size as usize), (Some(*name), *offset, *size));
    }
}

/// One diffuse step on the GPU and on the CPU twin from the same state, a frame after the
/// splash (so spawning, every class and removal are exercised): the same counters, particle
/// count and classes, positions and lifetimes within 2e-5 (float rounding of sqrt, sin and
/// cos; a frame moves a particle about 0.05 m and its lifetime by 1/30 s).
#[test]
fn gpu_stages_match_the_cpu_twins() {
    let Splash4 { before, gpu, cpu } = splash4();
    eprintln!("before {} after {} wanted {} made {} kinds {:?}", before.pos.len(), gpu.pos.len(), gpu.wanted, gpu.made, kinds(&gpu));
    assert!(gpu.made > 20, "the step must spawn ({} made)", gpu.made);
    assert!(before.pos.len() > 20, "the step must advect existing particles ({})", before.pos.len());
    assert_close(gpu, cpu, 2e-5);
}

/// The capacity clamp: with room for 40 particles the step makes only what fits, the same on
/// the GPU and the CPU (the lowest fluid slots' particles first), and says how many it wanted.
#[test]
fn the_capacity_clamps_deterministically() {
    let ctx = ctx();
    let mut sim = sim_of(&ctx, &splash(&["diffuse.max_particles=40"]));
    run_frames(&ctx, &mut sim, 4);
    let (_, gpu, cpu) = one_step_both(&ctx, &mut sim);
    assert!(gpu.wanted > gpu.made, "the step asked for more ({}) than fit ({})", gpu.wanted, gpu.made);
    assert!(gpu.pos.len() <= 40);
    assert_close(&gpu, &cpu, 2e-5);
}

/// Two runs of the same scene give the same diffuse particles bit for bit (GPU stages): a run of
/// its own against the shared one.
#[test]
fn two_runs_are_bit_identical() {
    let ctx = ctx();
    let mut sim = sim_of(&ctx, &splash(&[]));
    run_frames(&ctx, &mut sim, 4);
    let states = [diffuse_now(&ctx, &sim), splash4().before.clone()];
    assert!(!states[0].pos.is_empty());
    let bits = |s: &DiffuseState| -> Vec<u32> { s.pos.iter().chain(&s.vel).flatten().map(|v| v.to_bits()).collect() };
    assert_eq!(bits(&states[0]), bits(&states[1]));
    assert_eq!(states[0].words(), states[1].words());
}

/// A splash makes diffuse particles of the surface kinds (after 4 frames, the shared run: the cube
/// landed in the third; 430 spray and foam particles, 792 after 5); a pool at rest makes (almost)
/// none: its kinetic energy (about 0 J/kg) is below `kinetic_energy[0]` = 0.5 J/kg.
#[test]
fn a_splash_spawns_foam_and_a_resting_pool_nothing() {
    let ctx = ctx();
    let s = &splash4().before;
    let k = kinds(s);
    eprintln!("splash: {} diffuse particles, kinds {k:?}", s.pos.len());
    assert!(k[0] + k[1] > 20, "spray and foam after the splash: {k:?}");
    let pool = Scene::load("pool", &["diffuse.enabled=true", "simulation.particles=2000", "simulation.backend=\"gpu\"", "simulation.solver=\"wcsph\""].map(String::from)).unwrap();
    let mut sim = sim_of(&ctx, &pool);
    let mut made = 0;
    for _ in 0..3 {
        sim.advance_frame(&ctx).unwrap();
        made += diffuse_now(&ctx, &sim).made;
    }
    assert!(made <= 2, "a resting pool of {} particles made {made} diffuse particles in 3 frames", sim.num_particles());
}

/// A resting block of fluid as the diffuse stages see it: a lattice, zero velocity, sorted.
struct Block {
    p: tidal::gpu::types::SimParams,
    pos_s: Vec<[f32; 4]>,
    vel_s: Vec<[f32; 4]>,
    ranges: Vec<[u32; 2]>,
}

fn block() -> Block {
    let c = Config { spacing: 0.05, ..Default::default() };
    let pos = lattice([0.1, 0.0, 0.1], [0.9, 0.5, 0.9], c.spacing);
    let (p, _, _) = params(&c, pos.len());
    let vel = vec![[0.0f32; 4]; pos.len()];
    let keys = tidal::cpu::cells::cells(&p, &pos);
    let ids: Vec<u32> = (0..pos.len() as u32).collect();
    let s = tidal::cpu::sort::sort(&p, &keys, &pos, &vel, &ids);
    let ranges = tidal::cpu::ranges::ranges(&p, &s.count, &s.offset);
    Block { p, pos_s: s.pos_s, vel_s: s.vel_s, ranges }
}

fn dparams() -> DiffuseParams {
    let s = Scene::load("tiny", &["diffuse.enabled=true".to_string()]).unwrap();
    DiffuseParams::from_scene(&s).unwrap()
}

/// Bubbles rise (buoyancy -k_b g against gravity) deep in still water, and turn into foam at
/// the surface, where the fluid neighbours thin out.
#[test]
fn bubbles_rise_and_surface_as_foam() {
    let b = block();
    let dp = dparams();
    let dt = 1.0 / 30.0;
    let mut s = DiffuseState { pos: vec![[0.5, 0.12, 0.5, 2.0]], vel: vec![[0.0; 4]], ..Default::default() };
    let mut ys = vec![];
    let mut classes = vec![];
    for _ in 0..20 {
        let keep = cd::advect(&b.p, &dp, dt, &mut s, &b.pos_s, &b.vel_s, &b.ranges);
        cd::compact(&mut s, &keep);
        if s.pos.is_empty() {
            break;
        }
        ys.push(s.pos[0][1]);
        classes.push(s.vel[0][3]);
    }
    assert_eq!(classes[0], cd::BUBBLE, "deep in the block it is a bubble");
    assert!(ys[1] > ys[0] && ys[2] > ys[1], "bubbles rise: {ys:?}");
    assert!(classes.contains(&cd::FOAM), "it reaches the surface as foam: {classes:?} at {ys:?}");
    let top = ys.iter().cloned().fold(0.0, f32::max);
    assert!((0.45..0.6).contains(&top), "it stops near the surface at y = 0.5 m (top {top})");
}

/// Foam on still water lives exactly its lifetime: alive for the frames before, removed in the
/// frame it runs out.
#[test]
fn foam_dies_after_its_lifetime() {
    let b = block();
    let dp = dparams();
    let dt = 0.1;
    let mut s = DiffuseState { pos: vec![[0.5, 0.51, 0.5, 0.45]], vel: vec![[0.0; 4]], ..Default::default() };
    let mut frames = 0;
    while !s.pos.is_empty() && frames < 100 {
        let keep = cd::advect(&b.p, &dp, dt, &mut s, &b.pos_s, &b.vel_s, &b.ranges);
        if let Some(v) = s.vel.first() {
            assert_eq!(v[3], cd::FOAM, "on the surface it is foam");
        }
        cd::compact(&mut s, &keep);
        frames += 1;
    }
    assert_eq!(frames, 5, "0.45 s of lifetime at 0.1 s a frame ends in the fifth frame");
}

/// Spray (no fluid around) falls ballistically and is removed when it leaves the domain.
#[test]
fn spray_is_ballistic_and_leaves_the_domain() {
    let b = block();
    let dp = dparams();
    let dt = 0.05;
    let mut s = DiffuseState { pos: vec![[0.5, 0.9, 0.5, 1.0]], vel: vec![[0.0, 1.0, 0.0, 0.0]], ..Default::default() };
    let keep = cd::advect(&b.p, &dp, dt, &mut s, &b.pos_s, &b.vel_s, &b.ranges);
    assert_eq!(s.vel[0][3], cd::SPRAY);
    let g = b.p.gravity[1];
    assert!((s.vel[0][1] - (1.0 + g * dt)).abs() < 1e-6 && (s.pos[0][1] - (0.9 + dt * (1.0 + g * dt))).abs() < 1e-6);
    assert!(keep[0], "spray keeps its lifetime");
    assert_eq!(s.pos[0][3], 1.0);
    let mut out = DiffuseState { pos: vec![[0.99, 0.9, 0.5, 1.0]], vel: vec![[2.0, 0.0, 0.0, 0.0]], ..Default::default() };
    let keep = cd::advect(&b.p, &dp, dt, &mut out, &b.pos_s, &b.vel_s, &b.ranges);
    assert!(!keep[0], "leaving the domain removes it");
}

fn luminance(img: &tidal::output::Image, i: usize) -> f32 {
    let p = &img.rgba[4 * i..4 * i + 3];
    0.2126 * f32::from(p[0]) + 0.7152 * f32::from(p[1]) + 0.0722 * f32::from(p[2])
}

/// The `fluid` pass draws foam in front of the water white, and bubbles inside it dimmer (the
/// water in front attenuates them), and nothing changes without diffuse particles.
#[test]
fn foam_is_drawn_white_and_bubbles_through_the_water() {
    let ctx = ctx();
    let scene = Scene::load("tiny", &["diffuse.enabled=true", "render.pass=\"fluid\"", "render.width=96", "render.height=96"].map(String::from)).unwrap();
    let setup = SimSetup::from_scene(&scene, ctx.max_binding()).unwrap();
    let sim = Simulation::new(&ctx, &setup).unwrap();
    let view = tidal::run::frame_view(&scene, setup.spacing).unwrap();
    let r = tidal::render::FrameRenderer::new(&ctx, &sim, 96, 96, &view).unwrap();
    let render = |s: &DiffuseState| {
        tidal::sim::diffuse::upload_state(&ctx, &sim.buffers, s);
        let mut rec = tidal::gpu::timer::Recorder::untimed(&ctx, "test");
        r.encode(&mut rec, &sim, &view).unwrap();
        rec.submit();
        r.read_frame(&ctx).unwrap()
    };
    // A small cloud of 64 particles around a point: in front of the cube, and at its centre.
    let centre = glam::Vec3::new(0.5, 0.45, 0.5);
    let to_eye = (view.camera.eye - centre).normalize();
    let cloud = |c: glam::Vec3| {
        let mut rng = Rng(7);
        let pos: Vec<[f32; 4]> = (0..64).map(|_| {
            let o = glam::Vec3::new(rng.range(-0.04, 0.04), rng.range(-0.04, 0.04), rng.range(-0.04, 0.04));
            let p = c + o;
            [p.x, p.y, p.z, 1.0]
        }).collect();
        DiffuseState { vel: vec![[0.0, 0.0, 0.0, 1.0]; pos.len()], pos, ..Default::default() }
    };
    let none = render(&DiffuseState::default());
    let front = render(&cloud(centre + to_eye * 0.3));
    let inside = render(&cloud(centre));
    let gain = |img: &tidal::output::Image| -> (f32, usize, usize) {
        let (mut sum, mut brighter, mut darker) = (0.0, 0, 0);
        for i in 0..(96 * 96) {
            let d = luminance(img, i) - luminance(&none, i);
            sum += d;
            brighter += usize::from(d > 2.0);
            darker += usize::from(d < -2.0);
        }
        (sum, brighter, darker)
    };
    let (f, fb, fd) = gain(&front);
    let (b, bb, bd) = gain(&inside);
    eprintln!("foam in front: +{f:.0} over {fb} px ({fd} darker); bubbles inside: +{b:.0} over {bb} px ({bd} darker)");
    assert!(fb > 30 && fd == 0, "foam makes a patch whiter and nothing darker");
    assert!(bb > 10 && bd == 0, "bubbles show through the water");
    assert!(b < 0.8 * f, "bubbles behind water are dimmer than foam in front");
    assert_eq!(render(&DiffuseState::default()).rgba, none.rgba, "no particles, no change");
}

fn tidal_cmd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

fn text(o: &std::process::Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn splash_args(out: &Path, frames: u32) -> Vec<String> {
    let mut v: Vec<String> = ["render", "tiny", "--size", "64x64", "--progress", "plain", "--pass", "fluid", "--frames"].map(String::from).to_vec();
    v.push(frames.to_string());
    for s in ["diffuse.enabled=true", "fluid[0].velocity=[0,-3,0]", "simulation.solver=\"wcsph\""] {
        v.push("--set".into());
        v.push(s.into());
    }
    v.extend(["--export", "ply", "--export", "vtk", "--out"].map(String::from));
    v.push(out.to_string_lossy().into_owned());
    v
}

/// `--export ply`/`vtk` write each frame's diffuse particles to `diffuse_NNNNN.ply|vtk`,
/// listed in `frames.json`; the PLY reads back with the summary's count, kinds and lifetimes
/// in range, positions inside the domain, and the VTK holds the same count; `--from` renders
/// the cache, diffuse particles included, as the run did.
#[test]
fn exports_write_diffuse_caches_that_read_back() {
    let out = tempfile::tempdir().unwrap();
    let o = tidal_cmd().args(splash_args(out.path(), 5)).output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("diffuse particles at frame 4"), "the summary reports them: {t}");
    let dir = out.path().join("tiny/particles");
    let index: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("frames.json")).unwrap()).unwrap();
    let last = &index["frames"][4];
    assert_eq!(last["diffuse_ply"], "diffuse_00004.ply");
    assert_eq!(last["diffuse_vtk"], "diffuse_00004.vtk");
    let d = tidal::output::diffuse::read_ply(&std::fs::read(dir.join("diffuse_00004.ply")).unwrap()).unwrap();
    assert!(d.pos.len() > 20, "{} diffuse particles", d.pos.len());
    assert!(t.contains(&format!("diffuse particles at frame 4: {} of capacity", d.pos.len())), "{t}");
    assert!(d.kind.iter().all(|k| *k <= 2) && d.lifetime.iter().all(|l| *l > 0.0 && *l <= 3.0));
    assert!(d.pos.iter().all(|p| p.iter().all(|x| (0.0..=1.0).contains(x))));
    let vtk = std::fs::read(dir.join("diffuse_00004.vtk")).unwrap();
    let head = String::from_utf8_lossy(&vtk[..200]).into_owned();
    assert!(head.contains(&format!("POINTS {} float", d.pos.len())), "{head}");
    // `--from` re-renders the cache with its diffuse particles: the same frames bit for bit.
    let again = tempfile::tempdir().unwrap();
    let o = tidal_cmd().args(["render", "--progress", "none", "--pass", "fluid", "--size", "64x64", "--out"]).arg(again.path()).arg("--from").arg(&dir).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    for f in [3, 4] {
        let name = format!("tiny/fluid/frame_{f:05}.png");
        let (got, want) = (std::fs::read(again.path().join(&name)).unwrap(), std::fs::read(out.path().join(&name)).unwrap());
        assert!(got == want, "{name} rendered from the cache differs from the run's");
    }
}

/// A run stopped after a checkpoint and resumed writes the same frames and diffuse caches byte
/// for byte as a whole run (the diffuse particles are in the checkpoint, on the CPU twins
/// lavapipe runs by default and on the GPU stages).
#[test]
fn resume_restores_the_diffuse_particles() {
    for backend in ["cpu", "gpu"] {
        let whole = tempfile::tempdir().unwrap();
        let mut a = splash_args(whole.path(), 6);
        a.extend(["--set".into(), format!("simulation.backend=\"{backend}\""), "--checkpoint-every".into(), "3".into()]);
        let o = tidal_cmd().args(&a).output().unwrap();
        assert!(o.status.success(), "{}", text(&o));
        let files = |root: &Path| -> Vec<(String, Vec<u8>)> {
            let mut v = vec![];
            for sub in ["fluid", "particles"] {
                let d = root.join("tiny").join(sub);
                let mut names: Vec<String> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
                names.sort();
                for n in names.into_iter().filter(|n| !n.starts_with('.') && n != "manifest.json") {
                    v.push((format!("{sub}/{n}"), std::fs::read(d.join(&n)).unwrap()));
                }
            }
            v
        };
        let before = files(whole.path());
        assert!(before.iter().any(|(n, _)| n == "particles/diffuse_00005.ply"));
        for f in 3..6 {
            std::fs::remove_file(whole.path().join(format!("tiny/fluid/frame_{f:05}.png"))).unwrap();
            std::fs::remove_file(whole.path().join(format!("tiny/particles/diffuse_{f:05}.ply"))).unwrap();
        }
        a.push("--resume".into());
        let o = tidal_cmd().args(&a).output().unwrap();
        assert!(o.status.success() && text(&o).contains("resuming at frame 3"), "{}", text(&o));
        let after = files(whole.path());
        assert_eq!(before.len(), after.len(), "{backend}");
        for ((n, x), (_, y)) in before.iter().zip(&after) {
            assert!(x == y, "{backend}: {n} differs after the resume");
        }
    }
}

/// Bad `[diffuse]` values are scene errors naming the key, the value and what is allowed; the
/// binary exits 2.
#[test]
fn bad_diffuse_keys_are_named_errors() {
    for (set, field, says) in [
        ("diffuse.trapped_air=[5, 1]", "diffuse.trapped_air", "the minimum must be below the maximum"),
        ("diffuse.kinetic_energy=[-1, 5]", "diffuse.kinetic_energy", "out of range"),
        ("diffuse.lifetime=[0, 2]", "diffuse.lifetime", "out of range"),
        ("diffuse.drag=1.5", "diffuse.drag", "out of range"),
        ("diffuse.max_particles=0", "diffuse.max_particles", "out of range"),
        ("diffuse.bubble_neighbours=3", "diffuse.bubble_neighbours", "at least spray_neighbours"),
    ] {
        let e = Scene::load("tiny", &[set.to_string()]).expect_err(set).to_string();
        assert!(e.contains(field) && e.contains(says), "{set}: {e}");
    }
    let o = tidal_cmd().args(["render", "tiny", "--set", "diffuse.drag=2", "--progress", "none"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("diffuse.drag"), "{}", text(&o));
}

/// The built-in dam break (at 1000 particles, on whatever backend `auto` picks) makes spray or
/// foam as the column collapses, and the summary says how many of each.
#[test]
fn the_dam_break_spawns_spray_and_foam() {
    let out = tempfile::tempdir().unwrap();
    let o = tidal_cmd()
        .args(["render", "dam_break", "--particles", "1000", "--frames", "10", "--size", "64x36", "--progress", "plain", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let line = t.lines().find(|l| l.contains("diffuse particles at frame 9")).unwrap_or_else(|| panic!("no diffuse line: {t}"));
    let num = |what: &str| -> u32 {
        let before = line.split(what).next().unwrap();
        before.rsplit(|c: char| !c.is_ascii_digit()).find(|w| !w.is_empty()).unwrap().parse().unwrap()
    };
    let (spray, foam) = (num(" spray"), num(" foam"));
    assert!(spray + foam > 0, "{line}");
}
