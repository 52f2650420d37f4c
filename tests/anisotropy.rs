//! The fluid passes' anisotropic surfaces (Yu and Turk 2013): the GPU `anisotropy` stage
//! against its CPU twin on a seeded particle set, and what it fixes: a flat resting pool seen
//! at a grazing angle renders with normals near vertical over most of its top.

use tidal::cpu::anisotropy::{ellipsoids, AnisoParams};
use tidal::gpu::timer::Recorder;
use tidal::gpu::GpuContext;
use tidal::render::fluid::{FluidRenderer, FluidTarget};
use tidal::render::FrameView;
use tidal::run::frame_view;
use tidal::scene::Scene;
use tidal::sim::{SimSetup, Simulation};

fn ctx() -> GpuContext {
    GpuContext::new().expect("a GPU adapter (on CI: mesa-vulkan-drivers / lavapipe)")
}

fn scene(block: ([f32; 3], [f32; 3]), spacing: f32, pass: &str, extra: &str) -> Scene {
    let (lo, hi) = block;
    let text = format!(
        "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n[[fluid]]\nmin = {lo:?}\nmax = {hi:?}\n\
         [simulation]\nspacing = {spacing}\n[render]\npass = \"{pass}\"\n{extra}"
    );
    Scene::from_toml_str(&text, "test", &[]).unwrap()
}

fn sim_for(ctx: &GpuContext, scene: &Scene, pos: Option<&[[f32; 4]]>) -> (Simulation, FrameView) {
    let mut setup = SimSetup::from_scene(scene, ctx.max_binding()).unwrap();
    if let Some(p) = pos {
        setup.pos = p.to_vec();
        setup.vel = vec![[0.0; 4]; p.len()];
        setup.params.num_particles = p.len() as u32;
    }
    let view = frame_view(scene, setup.spacing).unwrap();
    (Simulation::new(ctx, &setup).unwrap(), view)
}

fn render(ctx: &GpuContext, sim: &Simulation, view: &FrameView, w: u32, h: u32) -> FluidRenderer {
    let r = FluidRenderer::new(ctx, sim, w, h).unwrap();
    let mut rec = Recorder::untimed(ctx, "test");
    r.encode(&mut rec, sim, view, view.fluid.as_ref().unwrap()).unwrap();
    rec.submit();
    r
}

/// A jittered 10^3 lattice of spacing 0.05 m plus a few isolated particles (seeded LCG).
fn seeded_particles() -> Vec<[f32; 4]> {
    let mut state = 0x2545_f491_u64;
    let mut rnd = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 40) as f32 / (1u64 << 24) as f32) - 0.5
    };
    let s = 0.05;
    let mut pos = Vec::new();
    for z in 0..10 {
        for y in 0..10 {
            for x in 0..10 {
                let j = [rnd(), rnd(), rnd()].map(|v| 0.5 * s * v);
                pos.push([0.25 + x as f32 * s + j[0], 0.1 + y as f32 * s + j[1], 0.25 + z as f32 * s + j[2], 1.0]);
            }
        }
    }
    for k in 0..5 {
        pos.push([0.1 + 0.2 * k as f32, 0.9, 0.1 + 0.02 * rnd(), 1.0]);
    }
    pos
}

/// GPU vs CPU: same neighbour counts (but for particles with a neighbour within f32 rounding
/// of the radius), centres within 1e-5 m (0.02 % of the spacing; sums of ~100 f32 terms in a
/// different order), and matrices within 1e-3 of their largest entry (the Jacobi rotations in
/// f32 on both sides; the matrix, unlike the eigenvectors, is continuous where eigenvalues meet).
#[test]
fn gpu_anisotropy_matches_the_cpu_twin() {
    let ctx = ctx();
    let pos = seeded_particles();
    let s = scene(([0.2, 0.1, 0.2], [0.7, 0.6, 0.7]), 0.05, "depth", "width = 64\nheight = 64\n");
    let (sim, view) = sim_for(&ctx, &s, Some(&pos));
    assert!(view.fluid.unwrap().anisotropic, "render.anisotropic is on by default");
    let r = render(&ctx, &sim, &view, 64, 64);
    let gpu = r.read_ellipsoids(&ctx, pos.len()).unwrap().expect("the anisotropic depth pass ran the stage");
    let p = AnisoParams::new(view.fluid.unwrap().spacing, view.particle_radius);
    // The simulation sorted the particles on upload: the twin takes them in the GPU's order.
    let pos = sim.read_state(&ctx).unwrap().pos;
    let cpu = ellipsoids(&pos, &p);
    let mut count_mismatch = 0;
    let (mut worst_c, mut worst_m) = (0.0f32, 0.0f32);
    let mut flat = 0;
    for (i, (g, c)) in gpu.iter().zip(&cpu).enumerate() {
        if g.neighbours() != c.neighbours() {
            count_mismatch += 1;
            continue;
        }
        for k in 0..4 {
            let d = (g.centre[k] - c.centre[k]).abs();
            worst_c = worst_c.max(d);
            assert!(d < 1e-5, "particle {i}: centre {:?} vs {:?}", g.centre, c.centre);
        }
        let scale = c.m.iter().flatten().take(6).fold(0.0f32, |a, v| a.max(v.abs()));
        for (a, b) in g.m.iter().flatten().zip(c.m.iter().flatten()) {
            let d = (a - b).abs() / scale.max(1e-30);
            worst_m = worst_m.max(d);
        }
        let ax = c.axes();
        if ax[2] < 0.7 * ax[0] {
            flat += 1;
        }
    }
    println!("worst centre difference {worst_c:e} m, worst matrix difference {worst_m:e} (relative), {count_mismatch} count mismatches, {flat} flattened");
    assert!(worst_m < 1e-3, "matrix difference {worst_m}");
    assert!(count_mismatch <= 2, "{count_mismatch} particles with different neighbour counts");
    // The test exercises both branches: the block's faces flatten, the isolated particles are k_n spheres.
    assert!(flat > 100, "{flat} flattened ellipsoids");
    let isolated: Vec<_> = cpu.iter().filter(|c| c.centre[1] > 0.85).collect();
    assert_eq!(isolated.len(), 5);
    for c in isolated {
        assert_eq!(c.neighbours(), 0);
        for a in c.axes() {
            assert!((a / view.particle_radius - p.k_n).abs() < 1e-3);
        }
    }
}

/// The fraction of the pool's top-surface pixels whose fluid-normals normal lies within 5
/// degrees of vertical.
fn flat_fraction(anisotropic: bool, degrees: f32) -> (f64, usize) {
    let ctx = ctx();
    let (w, h) = (256u32, 256u32);
    let extra = format!(
        "width = {w}\nheight = {h}\nanisotropic = {anisotropic}\n[camera]\nposition = [0.5, 0.5, 1.6]\ntarget = [0.5, 0.2, 0.5]\nfov_deg = 40.0\n"
    );
    let s = scene(([0.05, 0.0, 0.05], [0.95, 0.25, 0.95]), 0.04, "fluid-normals", &extra);
    // A resting SPH pool is not a perfect lattice (a perfect one renders flat with spheres too):
    // the scene's lattice with a seeded jitter of up to +-0.2 spacings per axis.
    let setup = SimSetup::from_scene(&s, ctx.max_binding()).unwrap();
    let mut state = 0x9e37_79b9_u64;
    let mut rnd = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 40) as f32 / (1u64 << 24) as f32) - 0.5
    };
    let pos: Vec<[f32; 4]> = setup.pos.iter().map(|p| [p[0] + 0.016 * rnd(), p[1] + 0.016 * rnd(), p[2] + 0.016 * rnd(), p[3]]).collect();
    let (sim, view) = sim_for(&ctx, &s, Some(&pos));
    let r = render(&ctx, &sim, &view, w, h);
    let n = r.read_target(&ctx, FluidTarget::Normals).unwrap();
    // The top face's pixels: between the back and front top edges, inside its middle x range.
    let px = |p: [f32; 3]| {
        let c = view.camera.proj(w as f32 / h as f32) * view.camera.view() * glam::Vec4::new(p[0], p[1], p[2], 1.0);
        let ndc = c / c.w;
        ((ndc.x * 0.5 + 0.5) * w as f32, (0.5 - ndc.y * 0.5) * h as f32)
    };
    // Rows that see the top whether it lies at the block's top or, with the smoothed centres,
    // up to one spacing lower (eq. 6 pulls the surface layer inward).
    let top = 0.25;
    // The middle of the top, away from the front edge, which the depth smoothing rounds.
    // (Laplacian smoothing rounds the pool's edges over about one neighbour radius, 0.12 m.)
    let (x0, y_front) = px([0.3, top, 0.7]);
    let (x1, _) = px([0.7, top, 0.7]);
    let (_, y_back) = px([0.5, top - 0.04, 0.3]);
    let cos5 = degrees.to_radians().cos();
    let (mut within, mut total) = (0usize, 0usize);
    for y in (y_back.ceil() as usize + 1)..(y_front.floor() as usize).saturating_sub(1) {
        for x in x0.ceil() as usize..x1.floor() as usize {
            let q = &n[(y * w as usize + x) * 4..(y * w as usize + x) * 4 + 4];
            if q[3] < 0.5 {
                continue;
            }
            total += 1;
            if q[1] >= cos5 {
                within += 1;
            }
        }
    }
    (within as f64 / total.max(1) as f64, total)
}

#[test]
fn a_flat_pool_at_a_grazing_angle_renders_flat_with_anisotropic_kernels() {
    // (threshold in degrees, least fraction with anisotropic kernels, least gain over spheres)
    for (deg, least, gain) in [(5.0, 0.98, 0.02), (2.0, 0.8, 0.3)] {
        let (before, n0) = flat_fraction(false, deg);
        let (after, n1) = flat_fraction(true, deg);
        println!("pixels within {deg} degrees of vertical: spheres {:.1}% of {n0}, anisotropic {:.1}% of {n1}", 100.0 * before, 100.0 * after);
        assert!(n0 > 1000 && n1 > 1000, "the top face covers {n0} / {n1} pixels");
        assert!(after >= least, "{deg} degrees: anisotropic {after}");
        assert!(after >= before + gain, "{deg} degrees: spheres {before}, anisotropic {after}");
    }
}
