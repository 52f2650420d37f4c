//! Physics checked against physics, on the GPU: a settled column keeps its rest density and a
//! hydrostatic pressure profile, a free-falling cube gains momentum M g t, the paper's normal
//! and surface claims hold, and surface tension rounds a weightless cube.

mod common;

use common::*;
use tidal::sim::{GpuState, Simulation};

fn run(ctx: &tidal::gpu::GpuContext, c: &Config, pos: Vec<[f32; 4]>, steps: u32) -> (Simulation, GpuState) {
    let vel = vec![[0.0f32; 4]; pos.len()];
    let s = setup(c, pos, vel);
    let mut sim = Simulation::new(ctx, &s).unwrap();
    let mut left = steps;
    while left > 0 {
        let k = left.min(100);
        sim.advance(ctx, k).unwrap();
        left -= k;
    }
    sim.check_flags(ctx, 0, 0).unwrap();
    // Re-run the analysis stages so densities and normals describe the final positions.
    let mut rec = tidal::gpu::timer::Recorder::untimed(ctx, "test");
    sim.encode_analyse(&mut rec).unwrap();
    rec.submit();
    ctx.wait().unwrap();
    let st = sim.read_state(ctx).unwrap();
    (sim, st)
}

fn inside(c: &Config, st: &GpuState) {
    for p in &st.pos {
        for a in 0..3 {
            assert!(p[a] >= c.min[a] && p[a] <= c.max[a], "particle left the domain: {p:?}");
        }
    }
    let mut ids = st.ids.clone();
    ids.sort_unstable();
    assert!(ids.iter().enumerate().all(|(i, &id)| id == i as u32), "ids are a permutation: no particle lost or duplicated");
}

/// A 0.3 m deep column, 8 particles (0.16 m) wide: the depth sets the hydrostatic compression
/// and the pressure profile; the width enters neither (the wall term makes the side layers
/// interior like the rest). Measured as 15 particles wide before: mean density error 0.48%,
/// max 1.37%, slope 11925 Pa/m; at this width 0.47%, 0.91%, 11783 Pa/m, in a third of the time.
#[test]
fn settled_column_keeps_rest_density_and_hydrostatic_pressure() {
    let ctx = ctx();
    let c = Config {
        min: [0.0; 3],
        max: [0.16, 0.5, 0.16],
        spacing: 0.02,
        speed_of_sound: 20.0,
        viscosity: 0.05,
        surface_tension: 0.0,
        ..Default::default()
    };
    let pos = lattice([0.0; 3], [0.16, 0.3, 0.16], c.spacing);
    let n = pos.len();
    let (sim, st) = run(&ctx, &c, pos, 1500);
    inside(&c, &st);
    assert_eq!(st.pos.len(), n);
    let p = &sim.params;
    let top = st.pos.iter().map(|x| x[1]).fold(f32::MIN, f32::max);
    let speeds: Vec<f32> = st.vel.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).collect();
    let mean_speed = speeds.iter().sum::<f32>() / n as f32;
    eprintln!("mean speed {mean_speed} m/s, max {}", speeds.iter().cloned().fold(0.0f32, f32::max));
    // Settled: the mean residual motion is below 2 cm/s after 1.2 s (a free fall from the
    // column's height would be 2.4 m/s); single particles at the walls still jitter.
    assert!(mean_speed < 0.02, "column still moving: mean speed {mean_speed} m/s");
    // Density of particles that have a full neighbourhood (not surface, not within h of the
    // top): weakly compressible, so the hydrostatic compression g H / c^2 = 0.74 % is expected;
    // bound the mean at 1 % and the maximum at 3 %.
    let mut errs = Vec::new();
    let mut depth_p = Vec::new();
    for i in 0..n {
        if st.normal[i][3] > 0.5 || st.pos[i][1] > top - p.h {
            continue;
        }
        let rho = st.dens[i][0];
        errs.push(((rho - p.rest_density) / p.rest_density).abs());
        depth_p.push(((top - st.pos[i][1]) as f64, st.dens[i][1] as f64));
    }
    assert!(errs.len() > n / 3, "enough interior particles ({})", errs.len());
    let mean = errs.iter().sum::<f32>() / errs.len() as f32;
    let max = errs.iter().cloned().fold(0.0f32, f32::max);
    eprintln!("rest density error: mean {:.3}%, max {:.3}%", 100.0 * mean, 100.0 * max);
    assert!(mean < 0.01, "mean density error {mean}");
    assert!(max < 0.03, "max density error {max}");
    // Hydrostatic pressure: the least-squares slope of p against depth is rho0 g within 25 %
    // (SPH pressure is noisy and the surface layer is under-dense, so the intercept is free).
    let k = depth_p.len() as f64;
    let (sx, sy) = depth_p.iter().fold((0.0, 0.0), |a, (x, y)| (a.0 + x, a.1 + y));
    let (mx, my) = (sx / k, sy / k);
    let (sxy, sxx) = depth_p.iter().fold((0.0, 0.0), |a, (x, y)| (a.0 + (x - mx) * (y - my), a.1 + (x - mx) * (x - mx)));
    let slope = sxy / sxx;
    let expect = p.rest_density as f64 * 9.81;
    eprintln!("hydrostatic slope {slope:.0} Pa/m, expected {expect:.0}");
    assert!((slope - expect).abs() < 0.25 * expect, "hydrostatic slope {slope} vs {expect}");
}

#[test]
fn free_fall_momentum_is_m_g_t() {
    let ctx = ctx();
    let c = Config { min: [0.0; 3], max: [1.0, 3.0, 1.0], spacing: 0.04, surface_tension: 0.0, ..Default::default() };
    let pos = lattice([0.3, 2.4, 0.3], [0.7, 2.8, 0.7], c.spacing);
    let n = pos.len();
    let steps = 150;
    let (sim, st) = run(&ctx, &c, pos, steps);
    let p = &sim.params;
    let t = steps as f64 * p.dt as f64;
    let fall = 0.5 * 9.81 * t * t;
    assert!(fall < 2.4 - 0.05, "the cube must not reach the floor in this test ({fall} m)");
    let mut mom = [0.0f64; 3];
    for v in &st.vel {
        for a in 0..3 {
            mom[a] += p.mass as f64 * v[a] as f64;
        }
    }
    let expect = -(n as f64) * p.mass as f64 * 9.81 * t;
    // Pressure and viscosity forces are pairwise antisymmetric, so only f32 rounding remains:
    // 1e-4 relative, and the horizontal momentum stays within 1e-4 of |M g t|.
    assert!((mom[1] - expect).abs() < 1e-4 * expect.abs(), "vertical momentum {} vs M g t {expect}", mom[1]);
    assert!(mom[0].abs() < 1e-4 * expect.abs() && mom[2].abs() < 1e-4 * expect.abs(), "horizontal momentum {mom:?}");
}

fn normal_of(st: &GpuState, i: usize) -> ([f32; 3], f32) {
    let n = st.normal[i];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    ([n[0] / len, n[1] / len, n[2] / len], len)
}

fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn initial_cube_normals_and_surface_classes() {
    let ctx = ctx();
    let c = Config { min: [0.0; 3], max: [1.0; 3], spacing: 0.04, ..Default::default() };
    let s = c.spacing;
    let m = 12usize;
    let lo = [0.26f32, 0.26, 0.26];
    let pos = lattice(lo, [lo[0] + m as f32 * s, lo[1] + m as f32 * s, lo[2] + m as f32 * s], s);
    let (_, st) = run(&ctx, &c, pos, 0);
    let mut checked_faces = 0;
    let mut checked_interior = 0;
    for i in 0..st.pos.len() {
        let idx: Vec<usize> = (0..3).map(|a| ((st.pos[i][a] - lo[a]) / s - 0.5).round() as usize).collect();
        let layer = |k: usize| k.min(m - 1 - k);
        let layers: Vec<usize> = idx.iter().map(|&k| layer(k)).collect();
        let min_layer = *layers.iter().min().unwrap();
        let (dir, len) = normal_of(&st, i);
        if min_layer >= 2 {
            assert_eq!(st.normal[i][3], 0.0, "interior particle {idx:?} classified {} (|n| = {len})", st.normal[i][3]);
            checked_interior += 1;
            continue;
        }
        // Face centres: on exactly one outer face and at least two layers from every edge.
        let on_face: Vec<usize> = (0..3).filter(|&a| layers[a] == 0).collect();
        if on_face.len() == 1 && (0..3).filter(|&a| a != on_face[0]).all(|a| layers[a] >= 2) {
            let a = on_face[0];
            let mut outward = [0.0f32; 3];
            outward[a] = if idx[a] == 0 { -1.0 } else { 1.0 };
            assert_eq!(st.normal[i][3], 1.0, "face particle {idx:?} must be surface (|n| = {len})");
            let ang = angle_deg(dir, outward);
            assert!(ang < 10.0, "face particle {idx:?}: normal {dir:?} is {ang} degrees from {outward:?}");
            checked_faces += 1;
        }
    }
    assert_eq!(checked_faces, 6 * 8 * 8);
    assert_eq!(checked_interior, 8 * 8 * 8);
}

#[test]
fn lone_particle_is_spray_and_pool_top_points_up() {
    let ctx = ctx();
    let c = Config { min: [0.0; 3], max: [0.6, 0.6, 0.6], spacing: 0.03, ..Default::default() };
    let mut pos = lattice([0.0; 3], [0.6, 0.15, 0.6], c.spacing);
    let lone = pos.len();
    pos.push([0.3, 0.5, 0.3, 1.0]);
    let (_, st) = run(&ctx, &c, pos, 0);
    let mut top_checked = 0;
    let mut bottom_interior = 0;
    let mut bottom = 0;
    for i in 0..st.pos.len() {
        if st.ids[i] as usize == lone {
            assert_eq!(st.normal[i][3], 2.0, "lone particle is spray");
            assert_eq!(st.normal[i][1], -1e9, "spray normal is (0, -m, 0)");
            continue;
        }
        let y = st.pos[i][1];
        let (dir, _) = normal_of(&st, i);
        let away_from_side = (0..3).step_by(2).all(|a| st.pos[i][a] > 2.0 * c.spacing * 2.0 && st.pos[i][a] < 0.6 - 4.0 * c.spacing);
        if y > 0.15 - c.spacing && away_from_side {
            assert_eq!(st.normal[i][3], 1.0, "top layer is surface");
            assert!(angle_deg(dir, [0.0, 1.0, 0.0]) < 10.0, "top normal {dir:?} points up");
            top_checked += 1;
        }
        if y < c.spacing && away_from_side {
            bottom += 1;
            if st.normal[i][3] == 0.0 {
                bottom_interior += 1;
            }
        }
    }
    assert!(top_checked > 50);
    // The wall term balances the missing neighbours below: the floor layer is interior.
    assert_eq!(bottom_interior, bottom, "floor-layer particles classified interior");
}

/// max distance from the centroid over the rms distance: 1.73 for a cube, 1.29 for a ball.
fn corner_ratio(st: &GpuState) -> f64 {
    let n = st.pos.len() as f64;
    let mut c = [0.0f64; 3];
    for p in &st.pos {
        for a in 0..3 {
            c[a] += p[a] as f64 / n;
        }
    }
    let d: Vec<f64> = st.pos.iter().map(|p| (0..3).map(|a| (p[a] as f64 - c[a]).powi(2)).sum::<f64>().sqrt()).collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    d.iter().cloned().fold(0.0, f64::max) / rms
}

#[test]
fn surface_tension_rounds_a_weightless_cube() {
    let ctx = ctx();
    let base = Config { min: [0.0; 3], max: [1.0; 3], spacing: 0.03, gravity: [0.0; 3], viscosity: 0.005, ..Default::default() };
    let lo = 0.5 - 5.0 * base.spacing;
    let cube = lattice([lo; 3], [lo + 10.0 * base.spacing; 3], base.spacing);
    let steps = 1000;
    let (_, st0) = run(&ctx, &base, cube.clone(), 0);
    let initial = corner_ratio(&st0);
    // K = 1 m/s^2: strong enough to round the cube in about a second, weak enough that the
    // explicit, non-conservative eq. (5) force stays stable at this viscosity.
    let with = Config { surface_tension: 1.0, ..base };
    let without = Config { surface_tension: 0.0, ..Config { gravity: [0.0; 3], ..base } };
    // The two runs are independent: one on a second device in a thread of its own (lavapipe
    // runs a device's work on one core).
    let (st_k, st_0) = std::thread::scope(|s| {
        let other = s.spawn(|| run(&common::ctx(), &without, cube.clone(), steps).1);
        let k = run(&ctx, &with, cube.clone(), steps).1;
        (k, other.join().expect("the run without surface tension"))
    });
    let (rk, r0) = (corner_ratio(&st_k), corner_ratio(&st_0));
    eprintln!("corner ratio: initial {initial:.3}, K>0 {rk:.3}, K=0 {r0:.3}");
    assert!(rk < initial - 0.15, "with surface tension the cube rounds up ({initial:.3} -> {rk:.3})");
    assert!(initial - r0 < 0.5 * (initial - rk), "without it, it rounds much less ({initial:.3} -> {r0:.3})");
}
