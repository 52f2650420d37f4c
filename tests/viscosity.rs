//! The viscosity discretisation (DFSPH's `2(d+2)` Laplacian, SPlisHSPlasH's standard form, with
//! Morris et al. 1997's no-slip walls) against analytical flows in a long closed channel, 10
//! layers across, measured per layer over the middle half of the channel (2.5 H from either end
//! wall):
//! - plane Couette flow: floor and lid slide at -U/2 and +U/2 (their boundary particles move), so
//!   the steady profile `u = U (y/H - 1/2)` carries no net flux by symmetry and needs no pressure
//!   gradient; within 5 % of U (the tolerance);
//! - its start-up from rest: the slowest transient, `(U / pi) sin(2 pi y / H) exp(-4 pi^2 nu t / H^2)`,
//!   decays at the rate the viscosity sets: the measured rate gives the discretisation's
//!   effective viscosity;
//! - a lid sliding over a resting floor at the explicit step's bound stays stable.
//!
//! The kinematic viscosity is 1e-3 m^2/s, so the steady state comes within a few hundred steps.

use tidal::cpu::CpuSim;
use tidal::scene::Scene;
use tidal::sim::SimSetup;

const U: f32 = 0.02;
const H: f32 = 0.02;
const S: f32 = 0.002;
/// Channel length, m (10 H: the measured middle half is 2.5 H from either end wall).
const L: f32 = 0.2;
const NU: f32 = 1e-3;
/// Simulated time of the Couette run in viscous time scales H^2 / nu: its slowest transient
/// decays as exp(-4 pi^2 nu t / H^2), so after 0.5 of them it is below 1e-9 of U; the profile is
/// averaged over every step of the last 0.05 (the particle-scale noise of single steps is a few
/// tenths of a percent of U).
const STEADY: f32 = 0.5;
const AVERAGE: f32 = 0.05;

fn setup() -> SimSetup {
    let text = format!(
        "name = \"channel\"\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{L}, {H}, {z}]\n\
         slip = \"free-slip\"\nface_slip = {{ y_min = \"no-slip\", y_max = \"no-slip\" }}\n\
         [[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [{L}, {H}, {z}]\n\
         [material]\nviscosity = {NU}\nsurface_tension_model = \"none\"\n\
         [simulation]\nspacing = {S}\ngravity = [0.0, 0.0, 0.0]\nadaptive = false\n",
        z = 3.0 * S
    );
    let scene = Scene::from_toml_str(&text, "test", &[]).expect("scene");
    SimSetup::from_scene(&scene, u64::MAX).expect("setup")
}

/// Mean x velocity of each lattice layer (y bins of one spacing) over the middle half of the
/// channel (x in [L/4, 3L/4]), at the layer centres `(k + 1/2) s`.
fn profile(t: &CpuSim) -> Vec<(f32, f32)> {
    let layers = (H / S).round() as usize;
    let mut sum = vec![(0.0f64, 0u32); layers];
    for (x, v) in t.pos.iter().zip(&t.vel) {
        if x[0] < 0.25 * L || x[0] > 0.75 * L {
            continue;
        }
        let k = ((x[1] / S) as usize).min(layers - 1);
        sum[k].0 += f64::from(v[0]);
        sum[k].1 += 1;
    }
    sum.iter().enumerate().map(|(k, &(s, n))| ((k as f32 + 0.5) * S, (s / f64::from(n.max(1))) as f32)).collect()
}

/// Plane Couette flow between walls at -U/2 and +U/2.
fn couette(y: f32) -> f32 {
    U * (y / H - 0.5)
}

/// The channel with the lid (face bit 8) sliding at `lid` and the floor (4) at `floor` (m/s along
/// x), no-slip floor and lid, free slip on the end and side walls (a plane flow: the thin slab's
/// z walls must not add friction).
fn channel(floor: f32, lid: f32) -> CpuSim {
    let setup = setup();
    let mut twin = CpuSim::new(setup.params, setup.pos.clone(), setup.vel.clone()).with_boundary(&setup.boundary);
    twin.table = setup.table;
    // From the scene's `domain.slip` and `domain.face_slip`.
    assert_eq!(twin.params.no_slip, 4 | 8, "no-slip walls");
    for (p, v) in twin.boundary.pos.iter().zip(twin.boundary.vel.iter_mut()) {
        if (p[3] as u32) & 8 != 0 {
            *v = [lid, 0.0, 0.0, 0.0];
        }
        if (p[3] as u32) & 4 != 0 {
            *v = [floor, 0.0, 0.0, 0.0];
        }
    }
    // The step is the fixed plan's viscosity bound h^2 / (32 nu) (0.5 ms here).
    assert!(twin.dt() <= tidal::sim::setup::dfsph_viscous_dt(setup.params.h, NU) * 1.0001, "dt {}", twin.dt());
    twin
}

fn run(twin: &mut CpuSim, seconds: f32) {
    let steps = (seconds / twin.dt()).ceil() as u32;
    for i in 0..steps {
        twin.step();
        assert_eq!(twin.flags, 0, "non-finite values at step {i}");
    }
}

/// At DFSPH's viscosity bound the explicit Laplacian is stable: no particle ever moves faster
/// than the lid (5 % margin), and the shear has reached into the channel with the back-flow
/// below and the forward flow under the lid. At 4x the step (0.125 h^2 / nu, the bound before)
/// the fastest particle reached 37 m/s, 1,900 times the lid's speed, within 20 steps.
#[test]
fn sliding_lid_channel_is_stable_at_the_viscosity_bound() {
    let mut twin = channel(0.0, U);
    run(&mut twin, 0.1 * H * H / NU);
    let vmax = twin.vel.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0f32, f32::max);
    assert!(vmax <= 1.05 * U, "fastest particle {vmax} m/s, the lid {U} m/s");
    let prof = profile(&twin);
    assert!(prof.last().unwrap().1 > 0.25 * U, "no shear under the lid: {prof:?}");
}

/// The criterion: the steady Couette profile within 5 % of U, per layer (the mean of
/// `u - U (y/H - 1/2)` at each particle's own height, over the middle half and the last
/// `AVERAGE` viscous times). Measured: 0.21 % at worst. Before Morris's factor (the boundary
/// particles entering at the wall's velocity) the walls slipped: the profile's slope was 7.6 %
/// short (3.45 % of U at the layers next to the walls; the no-slip plane sat about 0.4 s inside
/// each wall), and Morris's own clip at beta = 1.5 left 1.24 %. (The earlier lid-over-floor test
/// of this criterion, plane Couette-Poiseuille with zero net flux, needs a back-flow pressure
/// gradient along the closed channel; DFSPH clamps negative pressure and its lattice start melts
/// to a packing below rest density, so a quarter to a third of the particles carried none, the
/// flux through the middle half swung by up to 14 % of U from step to step, and the profile
/// followed the flux, not the viscosity: 6.9 % to 13 % off.)
///
/// And the start-up: the amplitude of the slowest transient, `a(t) = 2 <(u - u_s) sin(2 pi y / H)>`
/// over the middle particles, is fitted by `ln a = c - k t` every step for t in [0.01, 0.08] H^2 / nu
/// (a from 0.21 U down to 0.013 U; the next transient mode is orthogonal to the sine and 4x
/// faster); `k H^2 / (4 pi^2)` is the viscosity the discretisation has. Measured: 0.698 nu. That is
/// the `2(d+2)` operator's own factor for a shear along a lattice axis at `h = 2 s`
/// (`lattice_shear_factor`, 0.698; 0.94 at `h = 3 s`): the sheared channel keeps its lattice, and
/// on it the discrete sum is anisotropic (for `u_x = x^2 / 2` it gives 1.19 times the
/// continuum's). Asserted within 3 % of that factor: the viscosity term is the documented
/// operator, and its magnitude is a property of the kernel at this support (docs/physics.md).
#[test]
fn couette_channel_reaches_the_analytical_profile() {
    let mut twin = channel(-0.5 * U, 0.5 * U);
    let dt = twin.dt();
    let steps = (STEADY * H * H / NU / dt).ceil() as u32;
    let avg_from = steps - (AVERAGE * H * H / NU / dt).ceil() as u32;
    let layers = (H / S).round() as usize;
    let mut acc = vec![(0.0f64, 0u64); layers];
    let mut fit = Vec::new();
    for i in 0..steps {
        twin.step();
        assert_eq!(twin.flags, 0, "non-finite values at step {i}");
        let t = (i + 1) as f32 * dt * NU / (H * H);
        let middle = || twin.pos.iter().zip(&twin.vel).filter(|(x, _)| x[0] >= 0.25 * L && x[0] <= 0.75 * L);
        if (0.01..=0.08).contains(&t) {
            let (mut a, mut n) = (0.0f64, 0.0f64);
            for (x, v) in middle() {
                a += f64::from(v[0] - couette(x[1])) * (2.0 * std::f64::consts::PI * f64::from(x[1] / H)).sin();
                n += 1.0;
            }
            fit.push((f64::from(t), (2.0 * a / n).ln()));
        }
        if i >= avg_from {
            for (x, v) in middle() {
                let k = ((x[1] / S) as usize).min(layers - 1);
                acc[k].0 += f64::from(v[0] - couette(x[1]));
                acc[k].1 += 1;
            }
        }
    }
    let mut worst = 0.0f64;
    for (k, &(e, n)) in acc.iter().enumerate() {
        let e = e / n.max(1) as f64 / f64::from(U);
        println!("layer {k}: u - U (y/H - 1/2) = {:+.2} % of U", 100.0 * e);
        worst = worst.max(e.abs());
    }
    let n = fit.len() as f64;
    let (mt, ma) = (fit.iter().map(|p| p.0).sum::<f64>() / n, fit.iter().map(|p| p.1).sum::<f64>() / n);
    let rate = -fit.iter().map(|p| (p.0 - mt) * (p.1 - ma)).sum::<f64>() / fit.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    let nu_eff = rate / (4.0 * std::f64::consts::PI.powi(2));
    println!("worst layer {:.2} % of U; start-up decay: effective viscosity {:.4} nu ({} steps fitted)", 100.0 * worst, nu_eff, fit.len());
    assert!(worst <= 0.05, "profile off the analytical one by {:.1} % of U at worst", 100.0 * worst);
    let lattice = lattice_shear_factor(&twin.params);
    println!("the operator's factor on the lattice: {lattice:.4}");
    assert!((nu_eff / lattice - 1.0).abs() <= 0.03, "the start-up decays at {nu_eff:.3} nu, the lattice's operator at {lattice:.3} nu");
}

/// The `2(d+2)` operator of `cpu::dfsph::nonpressure` applied to the shear field `u_x = y^2 / 2`
/// (whose Laplacian is 1) at a particle of the scene's cubic lattice: the ratio of the
/// discretisation's viscosity to nu for a shear along a lattice axis.
fn lattice_shear_factor(p: &tidal::gpu::types::SimParams) -> f64 {
    use tidal::cpu::cubic;
    let (s, h) = (f64::from(p.spacing), f64::from(p.h));
    let (_, l) = cubic::cubic_consts(p.h);
    let vol = f64::from(p.mass / p.rest_density);
    let reach = (h / s).ceil() as i32 + 1;
    let mut sum = 0.0f64;
    for i in -reach..=reach {
        for j in -reach..=reach {
            for m in -reach..=reach {
                let (x, y, z) = (f64::from(i) * s, f64::from(j) * s, f64::from(m) * s);
                let r2 = x * x + y * y + z * z;
                if r2 == 0.0 || r2 >= h * h {
                    continue;
                }
                // v_ij . x_ij = (-y^2 / 2) (-x); grad W_ij = g(r) (-x, -y, -z).
                let g = f64::from(cubic::grad_factor(p.h, l, r2.sqrt() as f32));
                sum += 10.0 * vol * (0.5 * y * y * x) / (r2 + 0.01 * h * h) * g * (-x);
            }
        }
    }
    sum
}
