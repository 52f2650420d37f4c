//! The adaptive time step (`timestep` stage): frames end exactly at k / fps on both backends,
//! dt follows the fastest particle within [dt_min, dt_max], the GPU controller matches its CPU
//! twin, chunking the substeps does not change a bit of the result, and a scene over the
//! substep bound is a scene error naming its keys.
//!
//! Tolerances: the frame's substep lengths are summed in f64; each is an f32 and the frame's
//! last one is 1/fps - t_frame in f32, so the sum differs from the f32 frame length by at most
//! about one f32 rounding of t_frame per substep (n * 2^-24 * 1/fps); we allow 2n ulps. The
//! controller's dt depends on |v|^2 = x*x + y*y + z*z, which the GPU may fuse into
//! multiply-adds (one ulp per term), and on a square root and a division: 1e-5 relative
//! between GPU and CPU leaves two orders of margin.

mod common;

use std::process::Command;

use tidal::driver::{FrameDriver, FrameRequest};
use tidal::gpu::types::StepState;
use tidal::scene::{Backend, Scene};
use tidal::sim::{SimSetup, Simulation, Stage};

fn tidal() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tidal"))
}

/// A 0.4 m block, 512 particles, in free fall down an 8 m shaft at 10 fps. A low speed of
/// sound (the block does not compress in free fall) puts the sound bound at dt_max = 5 ms, so
/// the CFL bound cfl spacing / v = 0.02 / v takes over above 4 m/s, after 0.4 s of fall.
const FALLING: &str = r#"
name = "falling"
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 8.0, 1.0]
[[fluid]]
min = [0.3, 7.2, 0.3]
max = [0.7, 7.6, 0.7]
[simulation]
spacing = 0.05
speed_of_sound = 2.0
dt_max = 0.005
hashing = "gpu"
[material]
surface_tension = 0.0
viscosity = 1e-6
[output]
fps = 10.0
frames = 12
[render]
width = 32
height = 32
"#;

/// The falling block with `sets`, and DFSPH's iteration cap of the GPU tests
/// (`common::MAX_ITERATIONS`: its solves take 2 iterations, `follow` and `driven` check it).
fn falling(sets: &[&str]) -> Scene {
    let mut sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    sets.push(format!("simulation.max_iterations={}", common::MAX_ITERATIONS));
    Scene::from_toml_str(FALLING, "falling.toml", &sets).expect("valid scene")
}

fn setup_for(ctx: &tidal::gpu::GpuContext, scene: &Scene, backend: Backend) -> SimSetup {
    let mut setup = SimSetup::from_scene(scene, ctx.max_binding()).unwrap();
    setup.backend = backend;
    setup
}

/// Every substep's state of `frames` frames, substep by substep.
fn follow(ctx: &tidal::gpu::GpuContext, sim: &mut Simulation, frames: u32) -> Vec<Vec<StepState>> {
    let mut out = Vec::new();
    for _ in 0..frames {
        sim.begin_frame(ctx).unwrap();
        let mut steps = Vec::new();
        loop {
            let s = sim.substep(ctx).unwrap();
            steps.push(s);
            if s.done != 0 {
                break;
            }
            assert!(steps.len() < 10_000, "the frame never ends");
        }
        // A substep past the end changes nothing.
        let after = sim.substep(ctx).unwrap();
        assert_eq!(after, *steps.last().unwrap(), "a substep after the frame's end must be skipped");
        common::assert_below_cap(sim.take_solver_stats_now(ctx).unwrap(), &format!("frame {}", out.len()));
        out.push(steps);
    }
    out
}

fn check_frames(what: &str, scene: &Scene, frames: &[Vec<StepState>]) {
    let fps = scene.output.fps;
    let frame_len = 1.0f32 / fps;
    let (dt_min, dt_max) = (scene.simulation.dt_min, scene.simulation.dt_max);
    let mut first_late: Option<f32> = None;
    for (f, steps) in frames.iter().enumerate() {
        let sum: f64 = steps.iter().map(|s| f64::from(s.dt)).sum();
        let n = steps.len() as f64;
        let tol = 2.0 * n * f64::from(frame_len) * f64::EPSILON.max(f64::from(f32::EPSILON) / 2.0);
        assert!((sum - f64::from(frame_len)).abs() <= tol, "{what} frame {f}: substeps sum to {sum} s, not 1/fps = {frame_len} (tol {tol})");
        assert_eq!(steps.last().unwrap().t_frame, frame_len, "{what} frame {f}: the frame ends at its end time");
        for (i, s) in steps.iter().enumerate() {
            // The controller's choice stays in bounds; the frame's last substeps only get shorter.
            assert!(s.dt_last >= dt_min && s.dt_last <= dt_max, "{what} frame {f} substep {i}: dt {} outside [{dt_min}, {dt_max}]", s.dt_last);
            assert!(s.dt > 0.0 && s.dt <= s.dt_last * 1.0001, "{what} frame {f} substep {i}: dt {} vs the controller's {}", s.dt, s.dt_last);
            let expect = (scene.simulation.cfl * scene.spacing() / s.v_max).clamp(dt_min, dt_max);
            let bound = expect.min(0.25 * (scene.smoothing_radius() / s.a_max).sqrt()).max(dt_min);
            assert!((s.dt_last - bound).abs() <= 1e-5 * bound, "{what} frame {f} substep {i}: dt {} but v_max {} gives {bound}", s.dt_last, s.v_max);
        }
        if f >= 6 && first_late.is_none() {
            first_late = Some(steps[0].dt_last);
        }
    }
    // Free fall: the block speeds up, so the step shrinks frame after frame once the CFL bound
    // takes over (after 0.4 s).
    let firsts: Vec<f32> = frames.iter().map(|s| s[0].dt_last).collect();
    assert_eq!(firsts[0], dt_max, "{what}: at rest the step is dt_max: {firsts:?}");
    for w in firsts[5..].windows(2) {
        assert!(w[1] <= w[0], "{what}: dt grows while the block speeds up: {firsts:?}");
    }
    assert!(*firsts.last().unwrap() < 0.6 * dt_max, "{what}: dt did not follow v_max: {firsts:?}");
}

#[test]
fn frames_end_at_k_over_fps_and_dt_follows_v_max_on_both_backends() {
    let ctx = common::ctx();
    let scene = falling(&[]);
    let mut per_backend = Vec::new();
    for backend in [Backend::Gpu, Backend::Cpu] {
        let mut sim = Simulation::new(&ctx, &setup_for(&ctx, &scene, backend)).unwrap();
        let frames = follow(&ctx, &mut sim, 10);
        check_frames(&format!("{backend:?}"), &scene, &frames);
        per_backend.push(frames.iter().map(|f| f.len()).collect::<Vec<_>>());
    }
    // Same physics, same counts (the controllers differ by rounding only).
    assert_eq!(per_backend[0], per_backend[1], "substeps per frame, GPU vs CPU");
}

#[test]
fn dt_never_goes_below_dt_min() {
    let ctx = common::ctx();
    // The block starts at 8 m/s downwards (as after 0.8 s of the free fall), so its second frame
    // runs at about 9 m/s throughout.
    let scene = falling(&["simulation.dt_min=0.004", "fluid[0].velocity=[0, -8, 0]"]);
    let mut sim = Simulation::new(&ctx, &setup_for(&ctx, &scene, Backend::Gpu)).unwrap();
    let frames = follow(&ctx, &mut sim, 2);
    let last = frames.last().unwrap();
    // At 9 m/s the CFL bound would be 2.2 ms; the floor holds it at 4 ms.
    assert!(last[0].v_max > 8.0, "v_max {}", last[0].v_max);
    for s in last {
        assert_eq!(s.dt_last, 0.004, "controller step {s:?}");
    }
    let sum: f64 = last.iter().map(|s| f64::from(s.dt)).sum();
    assert!((sum - 0.1).abs() < 1e-6, "{sum}");
}

#[test]
fn gpu_timestep_stage_matches_cpu_twin() {
    let ctx = common::ctx();
    let c = common::Config { spacing: 0.06, ..Default::default() };
    let n = 3000;
    let (pos, vel) = common::random_particles(&c, n, 11);
    let mut setup = common::setup(&c, pos.clone(), vel.clone());
    // An adaptive plan whose bounds do not hide the speeds: cap 1 s, floor 1e-9 s.
    setup.step.adaptive = 1;
    setup.step.cfl = 0.4;
    setup.step.dt_cap = 1.0;
    setup.step.dt_min = 1e-9;
    setup.step.frame_len = 10.0;
    setup.step.gravity = 9.81;
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    sim.upload(&ctx, &pos, &vel);
    let mut rng = common::Rng(5);
    let accel: Vec<[f32; 4]> = (0..n).map(|_| [rng.range(-200.0, 200.0), rng.range(-200.0, 200.0), rng.range(-200.0, 200.0), 0.0]).collect();
    ctx.queue.write_buffer(&sim.buffers.accel, 0, bytemuck::cast_slice(&accel));
    sim.begin_frame(&ctx).unwrap();
    let mut rec = tidal::gpu::timer::Recorder::untimed(&ctx, "test");
    sim.encode_stage(&mut rec, Stage::Timestep).unwrap();
    rec.submit();
    let gpu = sim.read_step_state(&ctx).unwrap();

    let mut cpu = tidal::sim::timestep::initial_state(&setup.params);
    tidal::cpu::timestep::begin(&mut cpu);
    let v2 = tidal::cpu::timestep::max_norm2(&vel);
    let a2 = tidal::cpu::timestep::max_norm2(&accel);
    assert!(tidal::cpu::timestep::decide(&sim.step_cfg, &mut cpu, v2, a2));
    let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * b.abs();
    assert!(close(gpu.v_max, cpu.v_max) && close(gpu.a_max, cpu.a_max), "gpu {gpu:?}\ncpu {cpu:?}");
    assert!(close(gpu.dt, cpu.dt) && close(gpu.t_frame, cpu.t_frame), "gpu {gpu:?}\ncpu {cpu:?}");
    assert_eq!((gpu.substeps, gpu.done), (cpu.substeps, cpu.done));
    // The step is the CFL bound of the fastest particle here (speeds up to ~1.7 m/s, spacing 0.06).
    assert!(close(cpu.dt, 0.4 * 0.06 / cpu.v_max) || close(cpu.dt, 0.25 * (setup.params.h / cpu.a_max).sqrt()), "{cpu:?}");

    // While the frame runs every slot holds its dispatch size; once it is done, (0, 1, 1).
    let words = sim.step_cfg.num_args as usize;
    let on: Vec<u32> = tidal::gpu::readback::read_buffer(&ctx, &sim.buffers.step_args_on, words).unwrap();
    let live: Vec<u32> = tidal::gpu::readback::read_buffer(&ctx, &sim.buffers.step_args, words).unwrap();
    assert_eq!(live, on);
    assert!(on[3] > 0 && on[6] > 0, "{on:?}");
    // A frame shorter than the step ends at once; the next decision skips everything.
    sim.step_cfg.frame_len = 1e-7;
    ctx.queue.write_buffer(&sim.buffers.step_cfg, 0, bytemuck::bytes_of(&sim.step_cfg));
    sim.begin_frame(&ctx).unwrap();
    for k in 0..2 {
        let mut rec = tidal::gpu::timer::Recorder::untimed(&ctx, "test");
        sim.encode_stage(&mut rec, Stage::Timestep).unwrap();
        rec.submit();
        let s = sim.read_step_state(&ctx).unwrap();
        assert_eq!((s.done, s.substeps, s.dt), (1, 1, 1e-7), "decision {k}: {s:?}");
        let live: Vec<u32> = tidal::gpu::readback::read_buffer(&ctx, &sim.buffers.step_args, words).unwrap();
        let off: Vec<u32> = (0..words).map(|i| if i % 3 == 0 { 0 } else { 1 }).collect();
        if k == 0 {
            assert_eq!(&live[..3], &off[..3], "the last substep's stages run, the next reduction does not");
            assert_eq!(&live[3..], &on[3..]);
        } else {
            assert_eq!(live, off, "after the frame's end every dispatch is skipped");
        }
    }
}

/// Positions, velocities and substeps of one frame.
type Frame = (Vec<[f32; 4]>, Vec<[f32; 4]>, u32);

/// Frames of the falling block through the frame driver with at most `chunk` substeps per
/// command buffer; the particle state of every frame.
fn driven(ctx: &tidal::gpu::GpuContext, scene: &Scene, chunk: u32, frames: u32) -> Vec<Frame> {
    let setup = setup_for(ctx, scene, Backend::Gpu);
    let view = tidal::run::frame_view(scene, setup.spacing).unwrap();
    let mut d = FrameDriver::new(ctx, &setup, view, 32, 32, scene.simulation.hashing).unwrap();
    d.chunk = chunk;
    let mut out = Vec::new();
    for f in 0..frames {
        let req = FrameRequest { frame: f, substeps: if f > 0 { u32::MAX } else { 0 }, image: false, state: true, more: f + 1 < frames };
        for r in d.submit(req).unwrap().into_iter().chain(if f + 1 == frames { d.finish().unwrap() } else { Vec::new() }) {
            if r.frame > 0 {
                common::assert_below_cap(r.solver, &format!("chunk {chunk}, frame {}", r.frame));
            }
            let s = r.state.unwrap();
            out.push((s.pos, s.vel, r.step.map_or(0, |s| s.substeps)));
        }
    }
    out
}

/// Frame 0 is the initial state; then two simulated frames: the first, whose chunks are sized with
/// no frame before it, and one sized from the frame before (the block's later frames until 0.4 s
/// are alike: 20 substeps at dt_max each).
#[test]
fn substep_chunks_give_the_same_frames_bit_for_bit() {
    let ctx = common::ctx();
    let scene = falling(&[]);
    let big = driven(&ctx, &scene, 1000, 3);
    let small = driven(&ctx, &scene, 3, 3);
    assert_eq!(big.len(), 3);
    assert!(big[1].2 > 3 && big[2].2 > 3, "frames must need several chunks: {} {}", big[1].2, big[2].2);
    for (f, (a, b)) in big.iter().zip(&small).enumerate() {
        assert_eq!(a.2, b.2, "frame {f}: substeps");
        assert!(a.0 == b.0 && a.1 == b.1, "frame {f}: chunked state differs");
    }
    // Hybrid hashing (cell ids from the CPU for each frame's first substep) as well.
    let hybrid = falling(&["simulation.hashing=hybrid"]);
    let a = driven(&ctx, &hybrid, 1000, 3);
    let b = driven(&ctx, &hybrid, 2, 3);
    for (f, (a, b)) in a.iter().zip(&b).enumerate() {
        assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2, "hybrid frame {f}: chunked state differs");
    }
}

#[test]
fn a_scene_over_the_substep_bound_is_a_scene_error_naming_the_keys() {
    let o = tidal().args(["render", "tiny", "--progress", "none", "--set", "simulation.dt_min=1e-8"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("simulation.dt_min") && err.contains("3,333,334 substeps") && err.contains("1,000,000"), "{err}");
    // The fixed step names its own keys.
    let o = tidal()
        .args(["render", "tiny", "--progress", "none", "--set", "simulation.adaptive=false", "--set", "simulation.dt_max=1e-8"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("simulation.dt_max") && err.contains("substeps"), "{err}");
}

fn screen(app: &tidal::tui::App) -> String {
    let mut term = ratatui::Terminal::new(ratatui::backend::TestBackend::new(120, 40)).unwrap();
    term.draw(|f| tidal::tui::ui::draw(f, app)).unwrap();
    let buf = term.backend().buffer().clone();
    let area = buf.area;
    (0..area.height).map(|y| (0..area.width).map(|x| buf[(x, y)].symbol().to_string()).collect::<String>() + "\n").collect()
}

#[test]
fn the_tui_and_the_summary_show_the_time_step_and_progress_within_a_frame() {
    use tidal::progress::{Event, FrameStats, StepStats, StepSummary, SubstepProgress, Summary};
    let mut app = tidal::tui::App::new(false);
    let step = StepStats { dt_min: 0.000_25, dt_max: 0.000_5, dt_last: 0.000_3, substeps: 270 };
    app.on_event(Event::Progress(FrameStats { frame: 3, frames_total: 10, step: Some(step), ..Default::default() }));
    app.on_event(Event::Substeps(SubstepProgress { frame: 4, done: 96, total: 280 }));
    let text = screen(&app);
    assert!(text.contains("time step") && text.contains("0.2500..0.5000 ms") && text.contains("last 0.3000 ms"), "{text}");
    assert!(text.contains("frame 4 substep 96/~280  (last frame 270)"), "{text}");
    // The frame's end clears the within-frame progress.
    app.on_event(Event::Progress(FrameStats { frame: 4, frames_total: 10, step: Some(step), ..Default::default() }));
    let text = screen(&app);
    assert!(!text.contains("substep 96") && text.contains("substeps 270 in the last frame"), "{text}");

    let mut s = StepSummary::default();
    s.record(&step);
    s.record(&StepStats { dt_min: 0.000_1, dt_max: 0.000_4, dt_last: 0.000_2, substeps: 300 });
    assert_eq!((s.dt_min, s.dt_max, s.dt_last, s.substeps_min, s.substeps_max, s.substeps_mean), (0.000_1, 0.000_5, 0.000_2, 270, 300, 285.0));
    let mut p = tidal::tui::PlainPrinter::new(Vec::new(), Vec::new());
    let now = std::time::Instant::now();
    p.on_event(&Event::Substeps(SubstepProgress { frame: 4, done: 96, total: 280 }), now).unwrap();
    p.on_event(&Event::Finished(Summary { frames_written: 2, frames_total: 2, step: Some(s), ..Default::default() }), now).unwrap();
    let (out, err) = p.into_inner();
    let (out, err) = (String::from_utf8(out).unwrap(), String::from_utf8(err).unwrap());
    assert!(err.contains("frame 4: substep 96/~280"), "{err}");
    assert!(out.contains("time step: dt 0.1000..0.5000 ms (last 0.2000 ms), 270..300 substeps per frame (mean 285.0, 2 frames)"), "{out}");
}
