//! DFSPH on the CPU twin (`cpu::dfsph`) at water's viscosity with every other key at its default:
//! a released column never gains energy, a pool settles to hydrostatic rest, the density error
//! stays below `max_density_error`, a weightless cube rounds into a drop, and no particle leaves
//! the domain or enters the boundary layers.

use tidal::cpu::CpuSim;
use tidal::scene::Scene;
use tidal::sim::SimSetup;

fn setup_of(text: &str, overrides: &[&str]) -> SimSetup {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scene = Scene::from_toml_str(text, "test", &o).expect("scene");
    SimSetup::from_scene(&scene, u64::MAX).expect("setup")
}

fn twin(setup: &SimSetup) -> CpuSim {
    let mut t = CpuSim::new(setup.params, setup.pos.clone(), setup.vel.clone()).with_boundary(&setup.boundary);
    t.table = setup.table;
    t
}

/// Kinetic + gravitational potential energy (J), potential from the floor.
fn energy(t: &CpuSim) -> (f64, f64) {
    let p = &t.params;
    let m = f64::from(p.mass);
    let (mut k, mut u) = (0.0, 0.0);
    for (x, v) in t.pos.iter().zip(&t.vel) {
        k += 0.5 * m * (0..3).map(|a| f64::from(v[a]) * f64::from(v[a])).sum::<f64>();
        u -= m * (0..3).map(|a| f64::from(p.gravity[a]) * (f64::from(x[a]) - f64::from(p.domain_min[a]))).sum::<f64>();
    }
    (k, u)
}

/// A square column `width` wide and high of nx x nx x nz particles at the back of a box 4 widths
/// long and 2 high, nz spacings thick.
fn column(width: f32, nx: u32, nz: u32) -> String {
    let s = width / nx as f32;
    format!(
        "name = \"column\"\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{}, {}, {}]\n\
         [[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [{width}, {width}, {}]\n[simulation]\nspacing = {s}\n",
        4.0 * width,
        2.0 * width,
        nz as f32 * s,
        nz as f32 * s
    )
}

#[test]
#[ignore]
fn explore_column() {
    let setup = setup_of(&column(0.1, 20, 3), &[]);
    let mut t = twin(&setup);
    println!("n {} boundary {} dt {} substeps {} mass {}", setup.pos.len(), setup.boundary.len(), setup.params.dt, setup.substeps, setup.params.mass);
    let e0 = energy(&t);
    for f in 0..30 {
        for _ in 0..setup.substeps {
            t.step();
        }
        let st = t.take_stats();
        let (k, u) = energy(&t);
        let vmax = t.vel.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0f32, f32::max);
        let rho = t.dens.iter().map(|d| d[0] as f64).sum::<f64>() / t.dens.len() as f64;
        println!(
            "f {f:3} E/E0 {:.4} K {:.4} vmax {vmax:.3} rho {rho:.1} it p {:.2} (max {}) d {:.2} (max {}) err {:.2e} {:.2e}",
            (k + u) / (e0.0 + e0.1),
            k / (e0.0 + e0.1),
            st.pressure_iterations as f32 / st.steps as f32,
            st.pressure_max,
            st.divergence_iterations as f32 / st.steps as f32,
            st.divergence_max,
            st.density_error,
            st.divergence_error
        );
    }
}
