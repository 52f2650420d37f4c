//! A sloshing tank (`domain.motion`): the box translates as `A sin(2 pi t / T)` along x and the
//! fluid is simulated in its frame, where the motion is the inertial acceleration
//! `A omega^2 sin(omega t)` added to gravity.
//!
//! Physics: driven well below the first sloshing mode (T = 2 s against the mode's 0.63 s for
//! this 0.2 m long, 0.05 m deep tank: omega1^2 = g k tanh(k d), k = pi / L), the free surface
//! follows the acceleration quasi-statically: it tilts to tan(theta) = a(t) / g, which moves the
//! fluid's centre of mass by `L^2 tan(theta) / (12 d)` towards the wall the box accelerates
//! away from. Linear forced-oscillation theory adds the dynamic factor 1 / (1 - (omega /
//! omega1)^2) = 1.11 for the first mode. At the peak acceleration a = 0.1 g the shift is 7.4 mm
//! (1.5 spacings); it is compared averaged over 0.6 s (12 frames, about one period of the first
//! mode, which the start excites) around each peak, against theory averaged the same way.
//! Measured: 1.9 % and 8.2 % below theory at the two peaks (at a 1 cm spacing, 9 % and 18 %: the
//! shift converges with resolution). Tolerance 15 %: the 5 mm lattice's surface steps, the
//! free mode's residue in the average and the second-order terms of the tilt.

mod common;

use tidal::scene::{Backend, Scene};
use tidal::sim::{SimSetup, Simulation};

const L: f32 = 0.2;
const D: f32 = 0.05;
const T: f32 = 2.0;
const S: f32 = 0.005;

/// The tank at lattice spacing `s` (its z extent two spacings: a plane flow), moving with
/// `amplitude` (m; 0: at rest) and `phase_deg`.
fn tank(amplitude: f32, s: f32, phase_deg: f32) -> Scene {
    let w = 2.0 * s;
    let text = format!(
        "name = \"slosh\"\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{L}, 0.12, {w}]\nslip = \"free-slip\"\n\
         [[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [{L}, {D}, {w}]\n\
         [simulation]\nspacing = {s}\n[output]\nfps = 20.0\n"
    );
    let mut sets = Vec::new();
    if amplitude > 0.0 {
        sets.push(format!("domain.motion = {{ axis = [1, 0, 0], amplitude = {amplitude}, period = {T}, phase_deg = {phase_deg} }}"));
    }
    Scene::from_toml_str(&text, "slosh.toml", &sets).expect("scene")
}

fn mean_x(pos: &[[f32; 4]]) -> f64 {
    pos.iter().map(|p| f64::from(p[0])).sum::<f64>() / pos.len() as f64
}

/// The centre of mass's x after each of `frames` frames, on `backend`; with DFSPH capped at
/// `common::MAX_ITERATIONS`, every frame's solves checked below the cap.
fn run(scene: &Scene, frames: u32, backend: Backend) -> Vec<f64> {
    let ctx = common::ctx();
    let mut setup = SimSetup::from_scene(scene, ctx.max_binding()).unwrap();
    setup.backend = backend;
    let mut sim = Simulation::new(&ctx, &setup).unwrap();
    let capped = scene.simulation.max_iterations == common::MAX_ITERATIONS;
    (0..frames)
        .map(|f| {
            sim.advance_frame(&ctx).unwrap();
            if capped {
                common::assert_below_cap(sim.take_solver_stats_now(&ctx).unwrap(), &format!("{backend:?} frame {f}"));
            }
            mean_x(&sim.read_state(&ctx).unwrap().pos)
        })
        .collect()
}

#[test]
fn a_slowly_shaken_tank_tilts_its_surface_to_the_acceleration() {
    let omega = std::f32::consts::TAU / T;
    let amplitude = 0.1 * 9.81 / (omega * omega);
    // At rest the lattice is symmetric about the tank's middle, and so is its centre of mass.
    let shaken = run(&tank(amplitude, S, 0.0), 35, Backend::Cpu);
    let k = std::f32::consts::PI / L;
    let omega1 = (9.81 * k * (k * D).tanh()).sqrt();
    let dynamic = 1.0 / (1.0 - (omega / omega1).powi(2));
    let expected = |t: f32| f64::from(L * L * 0.1 * (omega * t).sin() * dynamic / (12.0 * D));
    // Frames 8..12 (0.45 .. 0.6 s; frame f ends at (f + 1) / fps) around the quarter period
    // (0.5 s, peak acceleration +x in the fluid's frame), and 28..32 around the three-quarter one.
    for (range, sign) in [(3..15, 1.0), (23..35, -1.0)] {
        let n = range.len() as f64;
        let got: f64 = range.clone().map(|f| shaken[f] - f64::from(L) / 2.0).sum::<f64>() / n;
        let want: f64 = range.clone().map(|f| expected((f + 1) as f32 / 20.0)).sum::<f64>() / n;
        println!("frames {range:?}: centre-of-mass shift {:.5} m, quasi-static theory {:.5} m", got, want);
        assert!(want * sign > 0.005, "the test's own expectation: {want}");
        assert!((got - want).abs() <= 0.15 * want.abs(), "shift {got} m against {want} m");
    }
}

/// The GPU stages take the tank's phase per frame as the CPU twins do: the centre of mass of a
/// hard-shaken coarse tank (0.5 g peak, starting at the peak acceleration) follows the same path
/// on both backends within 1e-5 m (the GPU's `sin` and fused multiply-adds against the twin's;
/// the shaking moves it by millimetres, checked against the same tank at rest). DFSPH capped at
/// `common::MAX_ITERATIONS` for the GPU stages' sake (the solves take at most 8 iterations).
#[test]
fn gpu_and_cpu_shake_the_tank_alike() {
    let omega = std::f32::consts::TAU / T;
    let amplitude = 0.5 * 9.81 / (omega * omega);
    let scene = |a: f32| {
        let mut s = tank(a, 0.01, 90.0);
        s.simulation.max_iterations = common::MAX_ITERATIONS;
        s
    };
    let cpu = run(&scene(amplitude), 4, Backend::Cpu);
    let gpu = run(&scene(amplitude), 4, Backend::Gpu);
    let still = run(&scene(0.0), 4, Backend::Cpu);
    println!("cpu {cpu:?}\ngpu {gpu:?}\nstill {still:?}");
    for f in 0..4 {
        assert!((cpu[f] - gpu[f]).abs() < 1e-5, "frame {f}: cpu {} gpu {}", cpu[f], gpu[f]);
    }
    assert!((cpu[3] - still[3]).abs() > 1e-3, "the shaking did not move the fluid: {} vs {}", cpu[3], still[3]);
}

/// The picture: the camera stands still in the world while the tank moves, so the water is
/// drawn displaced by the tank's motion. A tank moving 0.08 m each way with a 0.8 s period at
/// 5 fps is at +A in frame 1 and at -A in frame 3: against frame 0 (t = 0, the tank at its rest
/// position: the picture of the tank at rest, whose water keeps its centroid within 0.1 px over
/// these frames, measured: 49.1, 49.2, 49.0, 49.0 px), the water's pixels (the depth pass's
/// non-white ones) lie further right (the default camera looks from +x +z, so +x is to the
/// right) in frame 1 and further left in frame 3. 0.08 m is about 5 of the 96 pixels here; at
/// least 3 px each way is required (the water also sloshes inside the tank, towards the same
/// side at these phases).
#[test]
fn the_water_is_drawn_where_the_tank_is() {
    let dir = tempfile::tempdir().unwrap();
    let centroids = |name: &str, motion: &str| -> Vec<f64> {
        let scene = dir.path().join(format!("{name}.toml"));
        std::fs::write(
            &scene,
            format!(
                "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.4, 0.3, 0.2]\n{motion}\n\
                 [[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.4, 0.1, 0.2]\n[simulation]\nspacing = 0.02\n[output]\nfps = 5.0\n"
            ),
        )
        .unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_tidal"))
            .args(["render"])
            .arg(&scene)
            .args(["--pass", "depth", "--size", "96x64", "--frames", "4", "--progress", "none", "--out"])
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        (0..4)
            .map(|f| {
                let img = image::open(dir.path().join(format!("out/{name}/depth/frame_{f:05}.png"))).unwrap().to_rgb8();
                let (mut sx, mut n) = (0.0f64, 0.0f64);
                for (x, _, p) in img.enumerate_pixels() {
                    if p.0.iter().any(|&c| c < 250) {
                        sx += f64::from(x);
                        n += 1.0;
                    }
                }
                assert!(n > 100.0, "{name} frame {f}: no water drawn");
                sx / n
            })
            .collect()
    };
    let shaken = centroids("shaken", "motion = { axis = [1, 0, 0], amplitude = 0.08, period = 0.8 }");
    let rest = shaken[0];
    println!("water centroid x (px): shaken {shaken:.1?}");
    assert!(shaken[1] - rest >= 3.0, "frame 1 (+A): {} px against {rest} px at rest", shaken[1]);
    assert!(rest - shaken[3] >= 3.0, "frame 3 (-A): {} px against {rest} px at rest", shaken[3]);
}
