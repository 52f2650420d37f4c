//! The screen-space fluid passes on small fixed particle sets (lavapipe-friendly sizes):
//! depth, thickness, the three smoothings, normals, shading, the debug views, a 4K frame and
//! determinism. Each check is a property the pass must have, not a pixel-exact image.

use tidal::gpu::timer::Recorder;
use tidal::gpu::GpuContext;
use tidal::output::Image;
use tidal::render::fluid::{FluidRenderer, FluidTarget, BACKGROUND_DEPTH};
use tidal::render::{FrameRenderer, FrameView};
use tidal::run::frame_view;
use tidal::scene::{Scene, Smoothing};
use tidal::sim::{SimSetup, Simulation};

fn ctx() -> GpuContext {
    GpuContext::new().expect("a GPU adapter (on CI: mesa-vulkan-drivers / lavapipe)")
}

/// A 1 m box with one fluid block; `extra` adds TOML keys (sections after [render]).
fn scene(block: ([f32; 3], [f32; 3]), spacing: f32, pass: &str, extra: &str) -> Scene {
    let (lo, hi) = block;
    let text = format!(
        "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n[[fluid]]\nmin = {lo:?}\nmax = {hi:?}\n\
         [simulation]\nspacing = {spacing}\n[render]\nwidth = 128\nheight = 128\npass = \"{pass}\"\n{extra}"
    );
    Scene::from_toml_str(&text, "test", &[]).unwrap()
}

/// The simulation for `scene`, with the particles replaced by `pos` when given.
fn sim_for(ctx: &GpuContext, scene: &Scene, pos: Option<&[[f32; 3]]>) -> (Simulation, FrameView) {
    let mut setup = SimSetup::from_scene(scene, ctx.max_binding()).unwrap();
    if let Some(p) = pos {
        setup.pos = p.iter().map(|q| [q[0], q[1], q[2], 1.0]).collect();
        setup.vel = vec![[0.0; 4]; p.len()];
        setup.params.num_particles = p.len() as u32;
    }
    let view = frame_view(scene, setup.spacing).unwrap();
    (Simulation::new(ctx, &setup).unwrap(), view)
}

fn render(ctx: &GpuContext, sim: &Simulation, view: &FrameView, w: u32, h: u32) -> (FluidRenderer, Image) {
    let r = FluidRenderer::new(ctx, sim, w, h).unwrap();
    let mut rec = Recorder::untimed(ctx, "test");
    r.encode(&mut rec, sim, view, view.fluid.as_ref().unwrap()).unwrap();
    rec.submit();
    let img = r.read_frame(ctx).unwrap();
    (r, img)
}

/// Pixel (x, y) of a world point.
fn pixel_of(view: &FrameView, w: u32, h: u32, p: [f32; 3]) -> (usize, usize) {
    let c = view.camera.proj(w as f32 / h as f32) * view.camera.view() * glam::Vec4::new(p[0], p[1], p[2], 1.0);
    let ndc = c / c.w;
    (((ndc.x * 0.5 + 0.5) * w as f32) as usize, ((0.5 - ndc.y * 0.5) * h as f32) as usize)
}

fn is_fluid(d: f32) -> bool {
    d < 0.5 * BACKGROUND_DEPTH
}

const FRONT: &str = "[camera]\nposition = [0.5, 0.5, 2.0]\ntarget = [0.5, 0.5, 0.5]\n";

#[test]
fn depth_pass_background_far_and_sphere_centre_nearest() {
    let ctx = ctx();
    let s = scene(([0.4, 0.4, 0.4], [0.6, 0.6, 0.6]), 0.05, "depth", &format!("particle_scale = 4.0\nanisotropic = false\n{FRONT}"));
    let (sim, view) = sim_for(&ctx, &s, Some(&[[0.5, 0.5, 0.5]]));
    let (r, img) = render(&ctx, &sim, &view, 128, 128);
    let d = r.read_target(&ctx, FluidTarget::RawDepth).unwrap();
    assert_eq!(d[0], BACKGROUND_DEPTH, "a corner is background");
    let (cx, cy) = pixel_of(&view, 128, 128, [0.5, 0.5, 0.5]);
    let centre = d[cy * 128 + cx];
    let rim = d[cy * 128 + cx + 9];
    assert!(is_fluid(centre) && is_fluid(rim), "centre {centre}, rim {rim}");
    let (near, far) = (view.camera.near, view.camera.far);
    assert!(centre > near && rim < far, "{near} < {centre}, {rim} < {far}");
    assert!((centre - 1.4).abs() < 0.01, "front of the sphere is 1.5 - 0.1 m away: {centre}");
    assert!(centre < rim - 0.02, "centre {centre} nearer than rim {rim}");
    // Debug view: background white, the sphere darker.
    let px = |x: usize, y: usize| img.rgba[(y * 128 + x) * 4];
    assert_eq!(px(0, 0), 255);
    assert!(px(cx, cy) < 250);
}

#[test]
fn thickness_grows_where_particles_overlap() {
    let ctx = ctx();
    let s = scene(([0.4, 0.4, 0.4], [0.6, 0.6, 0.6]), 0.05, "thickness", &format!("particle_scale = 2.0\n{FRONT}"));
    let stacked = [[0.6, 0.5, 0.5], [0.6, 0.5, 0.45], [0.6, 0.5, 0.4], [0.3, 0.5, 0.5]];
    let (sim, view) = sim_for(&ctx, &s, Some(&stacked));
    let (r, img) = render(&ctx, &sim, &view, 128, 128);
    let t = r.read_target(&ctx, FluidTarget::Thickness).unwrap();
    let (ax, ay) = pixel_of(&view, 128, 128, [0.6, 0.5, 0.5]);
    let (bx, by) = pixel_of(&view, 128, 128, [0.3, 0.5, 0.5]);
    let (ta, tb) = (t[ay * 128 + ax], t[by * 128 + bx]);
    assert!(tb > 0.0 && ta > 2.0 * tb, "three stacked {ta} vs one {tb}");
    assert_eq!(t[0], 0.0);
    assert!(img.rgba[(ay * 128 + ax) * 4] > img.rgba[(by * 128 + bx) * 4]);
}

fn laplacian_roughness(d: &[f32], w: usize, h: usize, range: f32) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let c = d[y * w + x];
            let nb = [d[y * w + x - 1], d[y * w + x + 1], d[(y - 1) * w + x], d[(y + 1) * w + x]];
            if is_fluid(c) && nb.iter().all(|&z| is_fluid(z) && (z - c).abs() < range) {
                sum += (nb.iter().sum::<f32>() - 4.0 * c).abs() as f64;
                n += 1;
            }
        }
    }
    sum / n.max(1) as f64
}

#[test]
fn every_smoothing_smooths_without_bleeding() {
    let ctx = ctx();
    for m in [Smoothing::NarrowRange, Smoothing::Bilateral, Smoothing::CurvatureFlow] {
        let s = scene(([0.2, 0.3, 0.2], [0.8, 0.45, 0.8]), 0.05, "smoothed-depth", &format!("smoothing = \"{}\"\n", m.as_str()));
        let (sim, view) = sim_for(&ctx, &s, None);
        let (r, img) = render(&ctx, &sim, &view, 128, 128);
        let raw = r.read_target(&ctx, FluidTarget::RawDepth).unwrap();
        let sm = r.read_target(&ctx, FluidTarget::SmoothedDepth).unwrap();
        let mut changed = 0;
        for (a, b) in raw.iter().zip(&sm) {
            assert_eq!(is_fluid(*a), is_fluid(*b), "{m}: silhouettes stay put (raw {a}, smoothed {b})");
            if !is_fluid(*a) {
                assert_eq!(*b, BACKGROUND_DEPTH, "{m}: background is never mixed in");
            } else if (a - b).abs() > 1e-5 {
                changed += 1;
            }
        }
        let fluid = raw.iter().filter(|d| is_fluid(**d)).count();
        assert!(fluid > 500, "{m}: the slab covers the image ({fluid} px)");
        assert!(changed > fluid / 4, "{m}: smoothing changes the inside ({changed} of {fluid})");
        let range = 10.0 * view.particle_radius;
        let (before, after) = (laplacian_roughness(&raw, 128, 128, range), laplacian_roughness(&sm, 128, 128, range));
        assert!(after < 0.8 * before, "{m}: roughness {before} -> {after}");
        let first = &img.rgba[..4];
        assert!(img.rgba.chunks(4).any(|p| p != first), "{m}: the debug view is not one colour");
    }
}

#[test]
fn normals_of_a_flat_slab_seen_from_above_point_up() {
    let ctx = ctx();
    let cam = "particle_scale = 1.6\n[camera]\nposition = [0.5, 2.0, 0.5]\ntarget = [0.5, 0.35, 0.5]\nup = [0.0, 0.0, -1.0]\n";
    let s = scene(([0.1, 0.3, 0.1], [0.9, 0.4, 0.9]), 0.05, "fluid-normals", cam);
    let (sim, view) = sim_for(&ctx, &s, None);
    let (r, img) = render(&ctx, &sim, &view, 96, 96);
    let n = r.read_target(&ctx, FluidTarget::Normals).unwrap();
    let (cx, cy) = pixel_of(&view, 96, 96, [0.5, 0.4, 0.5]);
    let (mut up, mut total) = (0.0f32, 0);
    for y in cy - 15..cy + 15 {
        for x in cx - 15..cx + 15 {
            let p = &n[(y * 96 + x) * 4..(y * 96 + x) * 4 + 4];
            assert!(p[3] > 0.5, "({x}, {y}) is fluid");
            up += p[1];
            total += 1;
        }
    }
    let mean = up / total as f32;
    assert!(mean > 0.9, "mean n.y {mean}");
    let i = (cy * 96 + cx) * 4;
    assert!(img.rgba[i + 1] > 200, "debug view: 0.5 n + 0.5 is green-ish up: {:?}", &img.rgba[i..i + 4]);
}

fn srgb8(x: f32) -> i32 {
    let c = x.clamp(0.0, 1.0);
    let s = if c <= 0.0031308 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0).round() as i32
}

#[test]
fn fluid_image_shows_water_over_the_background() {
    let ctx = ctx();
    let s = scene(([0.3, 0.0, 0.3], [0.7, 0.35, 0.7]), 0.04, "fluid", "");
    let (sim, view) = sim_for(&ctx, &s, None);
    let (r, img) = render(&ctx, &sim, &view, 128, 128);
    let first = &img.rgba[..4];
    let distinct = img.rgba.chunks(4).filter(|p| *p != first).count();
    assert!(distinct > 2000, "not one colour ({distinct})");
    let raw = r.read_target(&ctx, FluidTarget::RawDepth).unwrap();
    let bg = r.read_target(&ctx, FluidTarget::Background).unwrap();
    let (mut water, mut water_diff, mut dry_diff) = (0, 0, 0);
    for i in 0..128 * 128 {
        let diff = (0..3).map(|c| (img.rgba[i * 4 + c] as i32 - srgb8(bg[i * 4 + c])).abs()).max().unwrap_or(0);
        if is_fluid(raw[i]) {
            water += 1;
            water_diff += (diff > 3) as usize;
        } else {
            dry_diff += (diff > 1) as usize;
        }
    }
    assert!(water > 500, "water covers part of the image ({water} px)");
    assert!(water_diff > water * 3 / 4, "{water_diff} of {water} water pixels differ from the background");
    assert_eq!(dry_diff, 0, "pixels without water show the background unchanged");
    // The background itself has a floor and edges: not one colour.
    let b0 = srgb8(bg[0]);
    assert!((0..128 * 128).any(|i| (srgb8(bg[i * 4]) - b0).abs() > 20));
}

#[test]
fn every_pass_renders_deterministically_through_frame_renderer() {
    let ctx = ctx();
    for pass in ["fluid", "depth", "thickness", "smoothed-depth", "fluid-normals", "normals-signed", "normals"] {
        let s = scene(([0.3, 0.0, 0.3], [0.6, 0.3, 0.6]), 0.05, pass, "smoothing = \"curvature-flow\"\nsmoothing_iterations = 8\n");
        let (sim, view) = sim_for(&ctx, &s, None);
        let mut frames = Vec::new();
        for _ in 0..2 {
            let r = FrameRenderer::new(&ctx, &sim, 64, 48, &view).unwrap();
            let mut rec = Recorder::untimed(&ctx, "test");
            r.encode(&mut rec, &sim, &view).unwrap();
            rec.submit();
            frames.push(r.read_frame(&ctx).unwrap());
        }
        assert_eq!((frames[0].width, frames[0].height), (64, 48));
        assert!(frames[0].rgba == frames[1].rgba, "{pass}: same input, same bytes");
        let first = &frames[0].rgba[..4];
        assert!(frames[0].rgba.chunks(4).any(|p| p != first), "{pass}: not one colour");
    }
}

#[test]
fn renders_a_few_particles_at_4k() {
    let ctx = ctx();
    let s = scene(([0.4, 0.4, 0.4], [0.6, 0.6, 0.6]), 0.05, "fluid", "");
    let (sim, view) = sim_for(&ctx, &s, Some(&[[0.5, 0.5, 0.5], [0.55, 0.5, 0.5], [0.5, 0.2, 0.6]]));
    let (_, img) = render(&ctx, &sim, &view, 3840, 2160);
    assert_eq!((img.width, img.height), (3840, 2160));
    assert_eq!(img.rgba.len(), 3840 * 2160 * 4);
}

#[test]
fn fluid_scene_keys_have_defaults_and_checked_ranges() {
    let s = Scene::load("tiny", &[]).unwrap();
    assert_eq!(s.render.smoothing, Smoothing::NarrowRange);
    assert_eq!(s.render.smoothing_iterations, 40);
    assert_eq!(s.render.curvature_dt, 0.25);
    assert_eq!(s.material.absorption, [8.0, 3.0, 1.2]);
    assert_eq!(s.material.absorption_strength, 1.0);
    let s = Scene::load("tiny", &["render.smoothing=curvature-flow".into(), "render.smoothing_iterations=7".into()]).unwrap();
    assert_eq!((s.render.smoothing, s.render.smoothing_iterations), (Smoothing::CurvatureFlow, 7));
    for (set, field) in [
        ("render.smoothing=gauss", "render.smoothing"),
        ("render.smoothing_iterations=0", "render.smoothing_iterations"),
        ("render.curvature_dt=0.6", "render.curvature_dt"),
        ("material.absorption=[1,-1,0]", "material.absorption"),
        ("material.absorption_strength=-1", "material.absorption_strength"),
    ] {
        let e = Scene::load("tiny", &[set.to_string()]).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("--set"), "{set}: {e}");
    }
}
