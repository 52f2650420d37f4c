//! Energy of the WCSPH step (docs/physics.md "Energy", docs/notes/energy.md).
//!
//! The lab (`lab` below, `#[ignore]`d experiments) is a copy of the CPU twin's density, forces
//! and integrate stages in which each suspected energy source can be switched on its own; its
//! `Lab::PAPER` configuration reproduces the original step bit for bit.
//! Run the experiments with `cargo test --release --test energy -- --ignored --nocapture`.

mod common;

use rayon::prelude::*;
use tidal::cpu::energy::{energy_of, internal_energy, Energy};
use tidal::cpu::kernel::wall_terms;
use tidal::cpu::normals::CLASS_SPRAY;
use tidal::cpu::{cells, for_each_neighbour, normals, ranges, sort, CpuSim};
use tidal::gpu::types::{SimParams, WALL_TABLE_LEN};
use tidal::scene::Scene;
use tidal::sim::SimSetup;

/// The large column: a square 0.64 m column of 48 x 48 x 2 particles (4,608) at the
/// back wall of a 7-column-long channel two spacings thick, every other key at its default.
pub fn column_scene(width: f32, nx: u32, nz: u32, overrides: &[String]) -> SimSetup {
    let s = width / nx as f32;
    let text = format!(
        "name = \"column\"\n[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [{}, {}, {}]\n\
         [[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [{width}, {width}, {}]\n[simulation]\nspacing = {s}\n",
        7.0 * width,
        2.0 * width,
        nz as f32 * s,
        nz as f32 * s
    );
    // These are WCSPH's energy tests: pin the solver and the paper's viscosity they were
    // written at (the defaults are now DFSPH and water's 1e-6); `overrides` come after and win.
    let mut all = vec!["simulation.solver=\"wcsph\"".to_string(), "material.viscosity=0.002".to_string()];
    all.extend(overrides.iter().cloned());
    let scene = Scene::from_toml_str(&text, "column", &all).expect("column scene");
    let setup = SimSetup::from_scene(&scene, u64::MAX).expect("column setup");
    assert_eq!(setup.pos.len() as u32, nx * nx * nz, "lattice count");
    setup
}

/// Diagnostics of one state.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sample {
    pub t: f64,
    pub e: Energy,
    pub max_speed: f32,
    pub max_up: f32,
    /// Mean density over all particles / rho0.
    pub mean_rho: f64,
    /// Surge front: the 99th percentile of x, m.
    pub front: f32,
    /// Largest density / rho0.
    pub max_rho: f32,
    /// Smallest distance between two particles / h (lab runs only, else 0).
    pub min_r: f32,
    /// Fraction of particles with another within 0.2 h (lab runs only).
    pub paired: f32,
}

pub fn sample_of(p: &SimParams, t: f64, pos: &[[f32; 4]], vel: &[[f32; 4]], dens: &[[f32; 2]]) -> Sample {
    let e = energy_of(p, pos, vel, dens);
    let mut s = Sample { t, e, ..Default::default() };
    for v in vel {
        s.max_speed = s.max_speed.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
        s.max_up = s.max_up.max(v[1]);
    }
    let mut xs: Vec<f32> = pos.iter().map(|x| x[0]).collect();
    xs.sort_by(f32::total_cmp);
    s.front = xs[(xs.len() * 99) / 100];
    s.max_rho = dens.iter().fold(0.0f32, |m, d| m.max(d[0])) / p.rest_density;
    s.mean_rho = dens.iter().map(|d| f64::from(d[0])).sum::<f64>() / dens.len() as f64 / f64::from(p.rest_density);
    s
}

pub fn print_table(name: &str, rows: &[Sample]) {
    let e0 = rows[0].e.total();
    println!("{name}");
    println!("   t [s]  E/E0    (K+P)/E0  K/E0   P/E0   U/E0    vmax   vup   rho/rho0  front  rhomax  rmin/h  paired");
    for r in rows {
        println!(
            "  {:6.3}  {:6.3}  {:6.3}  {:6.3} {:6.3} {:7.4}  {:5.2}  {:5.2}  {:5.3}  {:5.3}  {:5.3}  {:5.3}  {:5.3}",
            r.t,
            r.e.total() / e0,
            (r.e.kinetic + r.e.potential) / e0,
            r.e.kinetic / e0,
            r.e.potential / e0,
            r.e.internal / e0,
            r.max_speed,
            r.max_up,
            r.mean_rho,
            r.front,
            r.max_rho,
            r.min_r,
            r.paired
        );
    }
}

pub mod lab {
    //! A switchable copy of the CPU twin's density, forces and integrate (same arithmetic and
    //! order as src/cpu at the commit that added it, so `Lab::PAPER` is the original step).

    use super::*;
    use std::f64::consts::PI;

    #[derive(Clone, Copy, Debug, PartialEq)]
    pub enum Kern {
        Poly6,
        Spiky,
    }

    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Lab {
        /// Kernel of the density sum (and of the wall's density share D).
        pub density: Kern,
        /// Kernel whose gradient the pair pressure force uses.
        pub pressure: Kern,
        /// Walls add rho0 D to the density.
        pub wall_density: bool,
        /// Kernel whose plane integral A the wall push uses (None: no push).
        pub wall_push: Option<Kern>,
        /// Factor on the wall push (the paper's mirrored pressure: 2).
        pub wall_factor: f32,
        /// No-slip wall viscosity.
        pub wall_visc: bool,
        /// p = max(0, k (rho - rho0)) (else unclamped).
        pub eos_clamp: bool,
        /// Monaghan's artificial viscosity alpha (0: off; the scene's
        /// `simulation.artificial_viscosity` is ignored by the lab).
        pub alpha: f32,
        /// Walls as the missing lattice layers (planes at d + (k + 1/2) s, continuous in-plane:
        /// `cpu::kernel::wall_table`) instead of a continuum from the wall plane.
        pub layered: bool,
    }

    impl Lab {
        /// The step as the paper's solver had it.
        pub const PAPER: Lab = Lab {
            density: Kern::Poly6,
            pressure: Kern::Spiky,
            wall_density: true,
            wall_push: Some(Kern::Spiky),
            wall_factor: 2.0,
            wall_visc: true,
            eos_clamp: true,
            alpha: 0.0,
            layered: false,
        };

        /// The step as fixed: density from the spiky kernel whose gradient the pressure uses,
        /// wall push from the same kernel with factor 1, walls as the missing lattice layers,
        /// artificial viscosity at its default 0.01.
        pub const FIXED: Lab = Lab { density: Kern::Spiky, wall_factor: 1.0, layered: true, alpha: 0.01, ..Lab::PAPER };
    }

    /// Kernel value (1/m^3) for r^2 < h^2.
    pub fn w(p: &SimParams, k: Kern, r2: f32) -> f32 {
        let h2 = p.h * p.h;
        if r2 >= h2 {
            return 0.0;
        }
        match k {
            Kern::Poly6 => {
                let d = h2 - r2;
                p.poly6 * d * d * d
            }
            Kern::Spiky => {
                let d = p.h - r2.sqrt();
                p.spiky_grad * (1.0 / 3.0) * d * d * d
            }
        }
    }

    /// |grad W| (1/m^4) at 0 < r < h; the gradient at x_i is `-mag r_ij / r`.
    pub fn grad_mag(p: &SimParams, k: Kern, r: f32) -> f32 {
        if !(r > 0.0 && r < p.h) {
            return 0.0;
        }
        match k {
            Kern::Poly6 => {
                let d = p.h * p.h - r * r;
                6.0 * p.poly6 * r * d * d
            }
            Kern::Spiky => {
                let d = p.h - r;
                p.spiky_grad * d * d
            }
        }
    }

    /// Half-space integral of the kernel beyond a wall at distance u h.
    pub fn d_exact(k: Kern, u: f64) -> f64 {
        match k {
            Kern::Poly6 => {
                let g = |z: f64| {
                    let z2 = z * z;
                    z * (1.0 + z2 * (-4.0 / 3.0 + z2 * (6.0 / 5.0 + z2 * (-4.0 / 7.0 + z2 / 9.0))))
                };
                315.0 / 256.0 * (g(1.0) - g(u))
            }
            Kern::Spiky => {
                let e = 1.0 - u;
                1.5 * e.powi(5) - e.powi(6)
            }
        }
    }

    /// Plane integral of the kernel at distance u h (1/m) = -dD/dd.
    pub fn a_exact(k: Kern, u: f64, h: f64) -> f64 {
        match k {
            Kern::Poly6 => 315.0 / (256.0 * h) * (1.0 - u * u).powi(4),
            Kern::Spiky => tidal::cpu::kernel::wall_a_exact(u, h),
        }
    }

    /// The wall table for a configuration: (D of the density kernel, A of the push kernel times
    /// the factor, B, L), read by `cpu::kernel::wall_terms`.
    pub fn table(p: &SimParams, lab: &Lab, spacing: f32) -> [[f32; 4]; WALL_TABLE_LEN] {
        let mut t = [[0.0f32; 4]; WALL_TABLE_LEN];
        let last = (WALL_TABLE_LEN - 1) as f64;
        let h = f64::from(p.h);
        for (i, e) in t.iter_mut().enumerate() {
            let u = i as f64 / last;
            *e = [
                d_exact(lab.density, u) as f32,
                tidal::cpu::kernel::wall_a_exact(u, h) as f32,
                tidal::cpu::kernel::wall_b_exact(u) as f32,
                tidal::cpu::kernel::wall_l_exact(u, h) as f32,
            ];
            if lab.layered {
                assert_eq!(lab.density, Kern::Spiky, "layered walls are built for the spiky density");
                let mut q = *p;
                q.spacing = spacing;
                *e = tidal::cpu::kernel::wall_table(&q)[i];
                e[1] *= if lab.wall_push.is_some() { 1.0 } else { 0.0 };
                continue;
            }
            e[1] = match lab.wall_push {
                Some(k) if k != Kern::Spiky => a_exact(k, u, f64::from(p.h)) as f32,
                Some(_) => e[1],
                None => 0.0,
            };
        }
        t
    }

    /// rho0 / (lattice sum of the kernel), summed as `cpu::kernel::lattice_mass` does.
    pub fn lattice_mass(p: &SimParams, k: Kern, rho0: f32, s: f32) -> f32 {
        let (s, h) = (f64::from(s), f64::from(p.h));
        let h2 = h * h;
        let n = (h / s).ceil() as i64;
        let mut sum = 0.0f64;
        for a in -n..=n {
            for b in -n..=n {
                for c in -n..=n {
                    let r2 = s * s * (a * a + b * b + c * c) as f64;
                    if r2 < h2 {
                        sum += match k {
                            Kern::Poly6 => 315.0 / (64.0 * PI * h.powi(9)) * (h2 - r2).powi(3),
                            Kern::Spiky => 15.0 / (PI * h.powi(6)) * (h - r2.sqrt()).powi(3),
                        };
                    }
                }
            }
        }
        (f64::from(rho0) / sum) as f32
    }

    pub struct LabSim {
        pub p: SimParams,
        pub lab: Lab,
        pub table: [[f32; 4]; WALL_TABLE_LEN],
        pub pos: Vec<[f32; 4]>,
        pub vel: Vec<[f32; 4]>,
        pub id: Vec<u32>,
        pub speed_of_sound: f32,
        pub spacing: f32,
    }

    impl LabSim {
        pub fn new(setup: &SimSetup, lab: Lab) -> LabSim {
            let mut p = setup.params;
            p.mass = lattice_mass(&p, lab.density, p.rest_density, setup.spacing);
            let n = setup.pos.len();
            LabSim {
                table: table(&p, &lab, setup.spacing),
                spacing: setup.spacing,
                speed_of_sound: p.stiffness.sqrt(),
                p,
                lab,
                pos: setup.pos.clone(),
                vel: setup.vel.clone(),
                id: (0..n as u32).collect(),
            }
        }

        pub fn density(&self, pos_s: &[[f32; 4]], ranges: &[[u32; 2]]) -> Vec<[f32; 2]> {
            let (p, lab) = (&self.p, &self.lab);
            (0..pos_s.len())
                .into_par_iter()
                .map(|i| {
                    let xi = [pos_s[i][0], pos_s[i][1], pos_s[i][2]];
                    let mut rho = 0.0f32;
                    for_each_neighbour(p, pos_s, ranges, xi, |_, _, r2| rho += p.mass * w(p, lab.density, r2));
                    if p.walls != 0 && lab.wall_density {
                        rho += p.rest_density * wall_terms(p, &self.table, xi).density;
                    }
                    let mut pr = p.stiffness * (rho - p.rest_density);
                    if lab.eos_clamp {
                        pr = pr.max(0.0);
                    }
                    [rho, pr]
                })
                .collect()
        }

        fn forces(&self, pos_s: &[[f32; 4]], vel_s: &[[f32; 4]], dens: &[[f32; 2]], normal: &[[f32; 4]], ranges: &[[u32; 2]]) -> Vec<[f32; 4]> {
            self.forces_cfg(&self.p, &self.lab, &self.table, pos_s, vel_s, dens, normal, ranges)
        }

        /// The forces stage for configuration `lab` with parameters `p` and wall table `table`
        /// (the density is whatever `dens` holds).
        #[allow(clippy::too_many_arguments)]
        pub fn forces_cfg(
            &self,
            p: &SimParams,
            lab: &Lab,
            table: &[[f32; 4]; WALL_TABLE_LEN],
            pos_s: &[[f32; 4]],
            vel_s: &[[f32; 4]],
            dens: &[[f32; 2]],
            normal: &[[f32; 4]],
            ranges: &[[u32; 2]],
        ) -> Vec<[f32; 4]> {
            // As `SimSetup` computes SimParams::artificial_viscosity: alpha c h.
            let av_coef = lab.alpha * self.speed_of_sound * p.h;
            (0..pos_s.len())
                .into_par_iter()
                .map(|i| {
                    let xi = [pos_s[i][0], pos_s[i][1], pos_s[i][2]];
                    let vi = [vel_s[i][0], vel_s[i][1], vel_s[i][2]];
                    let [rho_i, p_i] = dens[i];
                    let pi_term = p_i / (rho_i * rho_i);
                    let m = p.mass;
                    let (mut fp, mut fv, mut fs) = ([0.0f32; 3], [0.0f32; 3], [0.0f32; 3]);
                    for_each_neighbour(p, pos_s, ranges, xi, |j, rij, r2| {
                        let [rho_j, p_j] = dens[j];
                        let nj = normal[j];
                        if p.surface_tension != 0.0 && nj[3] != CLASS_SPRAY {
                            let (vol, ww) = (m / rho_j, tidal::cpu::kernel::poly6(p, r2));
                            for a in 0..3 {
                                fs[a] += vol * nj[a] * ww;
                            }
                        }
                        if j == i {
                            return;
                        }
                        let r = r2.sqrt();
                        if r > 0.0 {
                            let mag = grad_mag(p, lab.pressure, r);
                            let mut av = 0.0f32;
                            if av_coef > 0.0 {
                                let vj = vel_s[j];
                                let vr = (vi[0] - vj[0]) * rij[0] + (vi[1] - vj[1]) * rij[1] + (vi[2] - vj[2]) * rij[2];
                                if vr < 0.0 {
                                    av = -av_coef * vr / ((r2 + 0.01 * (p.h * p.h)) * (0.5 * (rho_i + rho_j)));
                                }
                            }
                            let g = m * (pi_term + p_j / (rho_j * rho_j) + av) * mag;
                            for a in 0..3 {
                                fp[a] += g * rij[a] / r;
                            }
                        }
                        let vj = vel_s[j];
                        let (c, l) = (2.0 / (rho_i + rho_j), tidal::cpu::kernel::visc_lap(p, r));
                        for a in 0..3 {
                            fv[a] += m * (vj[a] - vi[a]) * c * l;
                        }
                    });
                    let mut acc = [0.0f32; 4];
                    for a in 0..3 {
                        acc[a] = fp[a] + p.viscosity * fv[a] - p.surface_tension * fs[a];
                    }
                    if p.walls != 0 {
                        let c = lab.wall_factor * pi_term;
                        let wt = wall_terms(p, table, xi);
                        let damp = if lab.wall_visc {
                            p.viscosity * (2.0 / (rho_i + p.rest_density)) * p.rest_density * wt.viscosity
                        } else {
                            0.0
                        };
                        for a in 0..3 {
                            acc[a] += wt.push[a] * (c * p.rest_density);
                            acc[a] -= damp * vi[a];
                        }
                    }
                    for (a, g) in acc.iter_mut().zip(&p.gravity).take(3) {
                        *a += g;
                    }
                    acc
                })
                .collect()
        }

        /// cells, sort, ranges and density of the current state: (sorted, ranges, dens).
        pub fn analyse(&self) -> (sort::Sorted, Vec<[u32; 2]>, Vec<[f32; 2]>) {
            let keys = cells::cells(&self.p, &self.pos);
            let s = sort::sort(&self.p, &keys, &self.pos, &self.vel, &self.id);
            let r = ranges::ranges(&self.p, &s.count, &s.offset);
            let d = self.density(&s.pos_s, &r);
            (s, r, d)
        }

        pub fn sample(&self, t: f64) -> Sample {
            let (s, r, d) = self.analyse();
            let mut out = sample_of(&self.p, t, &s.pos_s, &s.vel_s, &d);
            let p = &self.p;
            let min_r2 = (0..s.pos_s.len())
                .into_par_iter()
                .map(|i| {
                    let xi = [s.pos_s[i][0], s.pos_s[i][1], s.pos_s[i][2]];
                    let mut m = p.h * p.h;
                    for_each_neighbour(p, &s.pos_s, &r, xi, |j, _, r2| if j != i { m = m.min(r2) });
                    m
                })
                .collect::<Vec<f32>>();
            out.min_r = min_r2.iter().fold(f32::MAX, |a, &b| a.min(b)).sqrt() / p.h;
            out.paired = min_r2.iter().filter(|&&r2| r2 < 0.04 * p.h * p.h).count() as f32 / min_r2.len() as f32;
            out
        }

        /// Total potential energy (gravity + internal) of positions `pos` (for -grad checks).
        pub fn potential(&self, pos: &[[f32; 4]]) -> f64 {
            let keys = cells::cells(&self.p, pos);
            let ids: Vec<u32> = (0..pos.len() as u32).collect();
            let zero = vec![[0.0f32; 4]; pos.len()];
            let s = sort::sort(&self.p, &keys, pos, &zero, &ids);
            let r = ranges::ranges(&self.p, &s.count, &s.offset);
            let d = self.density(&s.pos_s, &r);
            let e = energy_of(&self.p, &s.pos_s, &s.vel_s, &d);
            e.potential + e.internal
        }

        /// Accelerations of the current state in the input order (viscosity and surface
        /// tension as configured).
        pub fn accelerations(&self) -> Vec<[f32; 4]> {
            let (s, r, d) = self.analyse();
            let normal = normals::normals(&self.p, &self.table, &s.pos_s, &d, &r);
            let a = self.forces(&s.pos_s, &s.vel_s, &d, &normal, &r);
            let mut out = vec![[0.0f32; 4]; a.len()];
            for (k, &i) in s.perm.iter().enumerate() {
                out[i as usize] = a[k];
            }
            out
        }

        /// One step that also returns the work (J) done during it by: the pair pressure force's
        /// part that is not -grad E (`pair`), the wall push's part that is not -grad E
        /// (`wall`), and viscosity, surface tension and artificial viscosity (`diss`), each as
        /// `sum m (a_part . v') dt` with v' the velocity after the step.
        pub fn step_budget(&mut self) -> [f64; 4] {
            let (s, r, d) = self.analyse();
            let normal = if self.p.surface_tension != 0.0 {
                normals::normals(&self.p, &self.table, &s.pos_s, &d, &r)
            } else {
                vec![[0.0; 4]; d.len()]
            };
            let accel = self.forces(&s.pos_s, &s.vel_s, &d, &normal, &r);
            // Pressure and walls only, as configured; then with a conservative pair, then with
            // conservative pair and walls (both from the density kernel, wall factor 1).
            let mut q = self.p;
            q.viscosity = 0.0;
            q.surface_tension = 0.0;
            let bare = Lab { alpha: 0.0, wall_visc: false, ..self.lab };
            let cons_pair = Lab { pressure: self.lab.density, ..bare };
            let cons = Lab { wall_push: Some(self.lab.density), wall_factor: 1.0, ..cons_pair };
            let cons_table = table(&q, &cons, self.spacing);
            let a_bare = self.forces_cfg(&q, &bare, &self.table, &s.pos_s, &s.vel_s, &d, &normal, &r);
            let a_pair = self.forces_cfg(&q, &cons_pair, &self.table, &s.pos_s, &s.vel_s, &d, &normal, &r);
            let a_cons = self.forces_cfg(&q, &cons, &cons_table, &s.pos_s, &s.vel_s, &d, &normal, &r);
            let mut q_st = q;
            q_st.surface_tension = self.p.surface_tension;
            let a_st = self.forces_cfg(&q_st, &bare, &self.table, &s.pos_s, &s.vel_s, &d, &normal, &r);
            let next = tidal::cpu::integrate::integrate(&self.p, &s.pos_s, &s.vel_s, &accel, &s.id_s);
            let (m, dt) = (f64::from(self.p.mass), f64::from(self.p.dt));
            let mut w = [0.0f64; 4];
            for k in 0..d.len() {
                for a in 0..3 {
                    let v = f64::from(next.vel[k][a]) * m * dt;
                    w[0] += f64::from(a_bare[k][a] - a_pair[k][a]) * v;
                    w[1] += f64::from(a_pair[k][a] - a_cons[k][a]) * v;
                    w[2] += f64::from(a_st[k][a] - a_bare[k][a]) * v;
                    w[3] += f64::from(accel[k][a] - a_st[k][a]) * v;
                }
            }
            self.pos = next.pos;
            self.vel = next.vel;
            self.id = next.id;
            w
        }

        pub fn step(&mut self) {
            let (s, r, d) = self.analyse();
            let normal = if self.p.surface_tension != 0.0 {
                normals::normals(&self.p, &self.table, &s.pos_s, &d, &r)
            } else {
                vec![[0.0; 4]; d.len()]
            };
            let accel = self.forces(&s.pos_s, &s.vel_s, &d, &normal, &r);
            let next = tidal::cpu::integrate::integrate(&self.p, &s.pos_s, &s.vel_s, &accel, &s.id_s);
            self.pos = next.pos;
            self.vel = next.vel;
            self.id = next.id;
        }
    }

    /// Runs `frames` frames of `substeps` steps, sampling every frame.
    pub fn run(sim: &mut LabSim, frames: u32, substeps: u32) -> Vec<Sample> {
        let frame_dt = f64::from(sim.p.dt) * f64::from(substeps);
        let mut rows = vec![sim.sample(0.0)];
        for f in 1..=frames {
            for _ in 0..substeps {
                sim.step();
            }
            rows.push(sim.sample(f64::from(f) * frame_dt));
        }
        rows
    }
}

use lab::{Kern, Lab, LabSim};

/// `TIDAL_LAB_GRID=NXxNZ` (default 24x8): the column's lattice, NX x NX x NZ.
fn grid() -> (u32, u32) {
    let g = std::env::var("TIDAL_LAB_GRID").unwrap_or_else(|_| "24x8".into());
    let (a, b) = g.split_once('x').expect("TIDAL_LAB_GRID=NXxNZ");
    (a.parse().expect("NX"), b.parse().expect("NZ"))
}

fn ov(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[test]
fn internal_energy_derivative_is_p_over_rho_squared() {
    let setup = column_scene(0.64, 24, 8, &[]);
    let p = setup.params;
    let rho0 = f64::from(p.rest_density);
    assert_eq!(internal_energy(&p, rho0), 0.0);
    assert_eq!(internal_energy(&p, 0.9 * rho0), 0.0, "no energy below rest (p clamped at 0)");
    for x in [1e-4, 1e-3, 0.01, 0.1, 0.5] {
        let rho = rho0 * (1.0 + x);
        let dr = 1e-6 * rho;
        let de = (internal_energy(&p, rho + dr) - internal_energy(&p, rho - dr)) / (2.0 * dr);
        let pr = f64::from(p.stiffness) * (rho - rho0);
        assert!((de - pr / (rho * rho)).abs() < 1e-6 * pr / (rho * rho), "de/drho {de} vs p/rho^2 at x = {x}");
    }
}

/// The lab's FIXED configuration is the CPU twin: same bits after 20 steps (`Lab::PAPER` matched
/// the twin the same way before the fix, at commit bbed28b).
#[test]
fn lab_matches_cpu_twin() {
    let setup = column_scene(0.64, 12, 4, &[]);
    let mut lab = LabSim::new(&setup, Lab::FIXED);
    let mut cpu = CpuSim::new(setup.params, setup.pos.clone(), setup.vel.clone());
    assert_eq!(lab.p.mass, cpu.params.mass, "mass");
    assert!(lab.table == cpu.table, "table {:?} {:?}", &lab.table[..3], &cpu.table[..3]);
    for _ in 0..20 {
        lab.step();
        cpu.step();
    }
    assert!((&lab.pos, &lab.vel, &lab.id) == (&cpu.pos, &cpu.vel, &cpu.id), "the lab's FIXED step is not the CPU twin's");
}

/// Largest `E(t) / E(0) - 1` over a run (E = kinetic + potential + internal).
fn largest_rise(rows: &[Sample]) -> f64 {
    let e0 = rows[0].e.total();
    rows.iter().map(|r| r.e.total() / e0 - 1.0).fold(f64::MIN, f64::max)
}

/// The dam break at the test size: a 0.64 m square column of 12 x 12 x 4 particles (576)
/// in the 7-column channel, every key at its default but water's viscosity, 0.4 s (12 frames).
fn test_column() -> SimSetup {
    column_scene(0.64, 12, 4, &ov(&["material.viscosity=1e-6"]))
}

/// A dam break may only lose energy. Tolerance: 1 % of the initial energy (potential measured from
/// the floor, so E(0) is what the collapse can release). The step's forces are the exact
/// gradient of potential + internal energy (`forces_are_minus_the_energy_gradient`), viscosity
/// and artificial viscosity only remove energy, so only the time integration can raise E:
/// symplectic Euler keeps it in an O(dt) band. Measured here: never above E(0) (to 0.001 %); the
/// largest rise in any run of the fixed step in docs/notes/energy.md is +0.2 % (continuum walls,
/// whose stored pressure is released violently at t = 0). The paper's step as it was gains +192 %
/// on this run (`lab_paper_step_fails_the_energy_test`).
fn check_no_gain(name: &str, rows: &[Sample]) {
    print_table(name, rows);
    let rise = largest_rise(rows);
    println!("{name}: largest rise {:+.3} %", 100.0 * rise);
    let last = rows.last().expect("rows");
    let e0 = rows[0].e.total();
    assert!(rise < 0.01, "{name}: energy rose {:.2} % above its initial value", 100.0 * rise);
    // The column did collapse: the front ran more than a column width and a third of the energy
    // is kinetic, so the run exercised the violent phase where the old step gained energy.
    assert!(last.front > 1.3 && last.e.kinetic > 0.3 * e0, "{name}: the column did not collapse: front {} m", last.front);
}

#[test]
fn dam_break_never_gains_energy_on_the_gpu() {
    let ctx = common::ctx();
    check_no_gain("GPU dam break", &run_gpu(&ctx, &test_column(), 12));
}

#[test]
fn dam_break_never_gains_energy_on_the_cpu_twin() {
    check_no_gain("CPU twin dam break", &run_cpu(&test_column(), 12));
}

/// The energy test can fail: the paper's step as it was (`Lab::PAPER`) gains far more than 1 %
/// on the same run.
#[test]
fn lab_paper_step_fails_the_energy_test() {
    let setup = test_column();
    let rows = lab::run(&mut LabSim::new(&setup, Lab::PAPER), 12, setup.substeps);
    let rise = largest_rise(&rows);
    print_table("lab PAPER dam break", &rows);
    println!("lab PAPER dam break: largest rise {:+.1} %", 100.0 * rise);
    assert!(rise > 0.5, "the old step gained only {:.1} %", 100.0 * rise);
}

/// Experiment: E(t) of the large column for one configuration per line of `docs/notes/energy.md`.
#[test]
#[ignore]
fn ablation() {
    let which = std::env::var("TIDAL_LAB").unwrap_or_else(|_| "paper".into());
    let frames: u32 = std::env::var("TIDAL_LAB_FRAMES").ok().and_then(|v| v.parse().ok()).unwrap_or(10);
    let extra: Vec<String> = std::env::var("TIDAL_LAB_SET").map(|s| s.split(',').filter(|x| !x.is_empty()).map(String::from).collect()).unwrap_or_default();
    let (nx, nz) = grid();
    let width: f32 = std::env::var("TIDAL_LAB_WIDTH").ok().and_then(|v| v.parse().ok()).unwrap_or(0.64);
    let setup = match std::env::var("TIDAL_LAB_SCENE") {
        Ok(name) => SimSetup::from_scene(&Scene::load(&name, &extra).expect("scene"), u64::MAX).expect("setup"),
        Err(_) => column_scene(width, nx, nz, &extra),
    };
    let mut l = Lab::PAPER;
    for part in which.split('+') {
        match part {
            "paper" => {}
            "fixed" => l = Lab::FIXED,
            "poly6grad" => l.pressure = Kern::Poly6,
            "spikydens" => l.density = Kern::Spiky,
            "push1" => l.wall_factor = 1.0,
            "pushpoly6" => l.wall_push = Some(Kern::Poly6),
            "pushdens" => l.wall_push = Some(l.density),
            "nopush" => l.wall_push = None,
            "nowalldens" => l.wall_density = false,
            "nowallvisc" => l.wall_visc = false,
            "noclamp" => l.eos_clamp = false,
            "layered" => l.layered = true,
            a if a.starts_with("alpha") => l.alpha = a[5..].parse().expect("alphaX"),
            other => panic!("unknown lab switch {other}"),
        }
    }
    let mut sim = LabSim::new(&setup, l);
    if std::env::var("TIDAL_LAB_BUDGET").is_ok() {
        let s0 = sim.sample(0.0);
        let e0 = s0.e.total();
        let mut prev = e0;
        let mut acc = [0.0f64; 4];
        let scale = if e0 > 0.0 { e0 } else { 1.0 };
        println!("lab budget {which} {extra:?} grid {nx}x{nx}x{nz}: per frame, / E0 = {e0} J (J if E0 = 0)");
        println!("   t [s]  E/E0    dE    W_pair  W_wall  W_st    W_visc  rest");
        for f in 1..=frames {
            let mut w = [0.0f64; 4];
            for _ in 0..setup.substeps {
                let s = sim.step_budget();
                for a in 0..4 {
                    w[a] += s[a];
                    acc[a] += s[a];
                }
            }
            let e = sim.sample(0.0).e.total();
            let de = e - prev;
            println!(
                "  {:6.3}  {:6.3}  {:+6.3}  {:+6.3}  {:+6.3}  {:+6.3}  {:+6.3}  {:+6.3}",
                f64::from(f) * f64::from(setup.params.dt) * f64::from(setup.substeps),
                e / scale,
                de / scale,
                w[0] / scale,
                w[1] / scale,
                w[2] / scale,
                w[3] / scale,
                (de - w[0] - w[1] - w[2] - w[3]) / scale
            );
            prev = e;
        }
        println!(
            "  total: W_pair {:+.4}  W_wall {:+.4}  W_st {:+.4}  W_visc {:+.4}  rest {:+.4}",
            acc[0] / scale,
            acc[1] / scale,
            acc[2] / scale,
            acc[3] / scale,
            (prev - e0 - acc.iter().sum::<f64>()) / scale
        );
        return;
    }
    let rows = lab::run(&mut sim, frames, setup.substeps);
    print_table(&format!("lab {which} {extra:?} grid {nx}x{nx}x{nz} dt {}", setup.params.dt), &rows);
}

/// A compressed, jittered 5 x 5 x 4 block in the corner of the column's box (within h of three
/// walls), no viscosity or surface tension: positions, and the parameters of the scene.
fn corner_block(overrides: &[&str]) -> (SimSetup, Vec<[f32; 4]>) {
    let mut set = ov(&["material.viscosity=0", "material.surface_tension=0"]);
    set.extend(ov(overrides));
    let mut setup = column_scene(0.64, 12, 4, &set);
    let s = setup.spacing;
    let mut rng = common::Rng(11);
    let mut pos = Vec::new();
    for k in 0..4 {
        for j in 0..5 {
            for i in 0..5 {
                let q = [i, j, k].map(|c| (0.3 + 0.9 * c as f32) * s);
                pos.push([q[0] + rng.range(-0.1, 0.1) * s, q[1] + rng.range(-0.1, 0.1) * s, q[2] + rng.range(-0.1, 0.1) * s, 1.0]);
            }
        }
    }
    setup.params.num_particles = pos.len() as u32;
    setup.pos = pos.clone();
    setup.vel = vec![[0.0; 4]; pos.len()];
    (setup, pos)
}

/// max over the block of |a - (-grad E / m)| / max |a - g|, by central differences of the
/// potential + internal energy.
fn gradient_mismatch(sim: &LabSim, pos: &[[f32; 4]]) -> f64 {
    let acc = sim.accelerations();
    let m = f64::from(sim.p.mass);
    let delta = std::env::var("TIDAL_LAB_DELTA").ok().and_then(|v| v.parse().ok()).unwrap_or(1e-3) * sim.p.h;
    let (mut worst, mut scale) = (0.0f64, 0.0f64);
    for i in 0..pos.len() {
        for a in 0..3 {
            let mut plus = pos.to_vec();
            let mut minus = pos.to_vec();
            plus[i][a] += delta;
            minus[i][a] -= delta;
            let dx = f64::from(plus[i][a]) - f64::from(minus[i][a]);
            let grad = (sim.potential(&plus) - sim.potential(&minus)) / dx;
            let want = -grad / m;
            let got = f64::from(acc[i][a]);
            worst = worst.max((got - want).abs());
            scale = scale.max((got - f64::from(sim.p.gravity[a])).abs());
        }
    }
    worst / scale
}

/// The CPU twin's accelerations (viscosity and surface tension off) against central differences
/// of its potential + internal energy, `-grad (P + U) / m`: relative to the largest |a - g|.
fn twin_gradient_mismatch(setup: &SimSetup, pos: &[[f32; 4]], delta: f32) -> f64 {
    use tidal::cpu::energy::energy;
    let p = &setup.params;
    let table = &setup.table;
    let zero = vec![[0.0f32; 4]; pos.len()];
    let ids: Vec<u32> = (0..pos.len() as u32).collect();
    let keys = cells::cells(p, pos);
    let s = sort::sort(p, &keys, pos, &zero, &ids);
    let r = ranges::ranges(p, &s.count, &s.offset);
    let d = tidal::cpu::density::density(p, table, &s.pos_s, &r);
    let n = normals::normals(p, table, &s.pos_s, &d, &r);
    let acc_s = tidal::cpu::forces::forces(p, table, &s.pos_s, &s.vel_s, &d, &n, &r);
    let mut acc = vec![[0.0f32; 4]; pos.len()];
    for (k, &i) in s.perm.iter().enumerate() {
        acc[i as usize] = acc_s[k];
    }
    let pot = |x: &[[f32; 4]]| {
        let e = energy(p, table, x, &zero);
        e.potential + e.internal
    };
    let (m, delta) = (f64::from(p.mass), delta * p.h);
    let (mut worst, mut scale) = (0.0f64, 0.0f64);
    for i in 0..pos.len() {
        for a in 0..3 {
            let (mut plus, mut minus) = (pos.to_vec(), pos.to_vec());
            plus[i][a] += delta;
            minus[i][a] -= delta;
            let dx = f64::from(plus[i][a]) - f64::from(minus[i][a]);
            let want = -(pot(&plus) - pot(&minus)) / dx / m;
            worst = worst.max((f64::from(acc[i][a]) - want).abs());
            scale = scale.max((f64::from(acc[i][a]) - f64::from(p.gravity[a])).abs());
        }
    }
    worst / scale
}

/// The step's pressure and wall forces are -grad of potential + internal energy. Without walls
/// only f32 rounding remains (measured 2.8e-4 of the largest force; the paper's step as it was:
/// 0.38). With walls, D and A are interpolated separately from the 64-entry table, so the push
/// differs from the slope of the interpolated D by up to ~1 % inside a table cell (measured 1.7e-3
/// with a difference step of h/100, which spans most of a cell; the old step: 0.60). The energy
/// error this allows is bounded by the interpolation error of D (below 1e-4 of rho0 per particle);
/// it does not accumulate.
#[test]
fn forces_are_minus_the_energy_gradient() {
    let (setup, pos) = corner_block(&["simulation.walls=false"]);
    let free = twin_gradient_mismatch(&setup, &pos, 1e-3);
    let (setup, pos) = corner_block(&[]);
    let walls = twin_gradient_mismatch(&setup, &pos, 1e-2);
    println!("max |a + grad E / m| / max |a - g|: no walls {free:.2e}, walls {walls:.2e}");
    assert!(free < 1e-3, "pair pressure force is not -grad U: {free:.2e}");
    assert!(walls < 5e-3, "wall push is not -grad U: {walls:.2e}");
}

/// Which forces are -grad of (potential + internal energy): checked by finite differences.
#[test]
#[ignore]
fn lab_forces_against_energy_gradient() {
    let set: Vec<String> = std::env::var("TIDAL_LAB_SET").map(|s| s.split(',').filter(|x| !x.is_empty()).map(String::from).collect()).unwrap_or_default();
    let set: Vec<&str> = set.iter().map(|s| s.as_str()).collect();
    let (setup, pos) = corner_block(&set);
    for (name, lab) in [
        ("paper: spiky pair, poly6 density, wall 2 A_spiky", Lab::PAPER),
        ("wall factor 1 (pair still spiky/poly6)", Lab { wall_factor: 1.0, ..Lab::PAPER }),
        ("poly6 pair, wall 2 A_poly6", Lab { pressure: Kern::Poly6, wall_push: Some(Kern::Poly6), ..Lab::PAPER }),
        ("poly6 pair, wall 1 A_poly6", Lab { pressure: Kern::Poly6, wall_push: Some(Kern::Poly6), wall_factor: 1.0, ..Lab::PAPER }),
        ("spiky density, spiky pair, wall 2 A_spiky", Lab { density: Kern::Spiky, ..Lab::PAPER }),
        ("spiky density, spiky pair, wall 1 A_spiky", Lab { density: Kern::Spiky, wall_factor: 1.0, ..Lab::PAPER }),
        ("fixed: as above, layered walls", Lab { alpha: 0.0, ..Lab::FIXED }),
    ] {
        let mut sim = LabSim::new(&setup, lab);
        sim.pos = pos.clone();
        println!("{name:48}: max |a + grad E / m| / max |a - g| = {:.2e}", gradient_mismatch(&sim, &pos));
    }
}

/// The real GPU pipeline on `setup` for `frames` frames: a sample after every frame (the
/// analysis stages re-run so densities belong to the positions).
pub fn run_gpu(ctx: &tidal::gpu::GpuContext, setup: &SimSetup, frames: u32) -> Vec<Sample> {
    use tidal::sim::Simulation;
    // The GPU stages themselves, also on a CPU adapter (where `auto` would take the twins).
    let mut on_gpu = setup.clone();
    on_gpu.backend = tidal::scene::Backend::Gpu;
    let mut sim = Simulation::new(ctx, &on_gpu).expect("simulation");
    let p = sim.params;
    let frame_dt = f64::from(p.dt) * f64::from(setup.substeps);
    let read = |sim: &mut Simulation, t: f64| {
        let mut rec = tidal::gpu::timer::Recorder::untimed(ctx, "test");
        sim.encode_analyse(&mut rec).expect("analyse");
        rec.submit();
        ctx.wait().expect("analyse");
        let st = sim.read_state(ctx).expect("read state");
        sample_of(&p, t, &st.pos, &st.vel, &st.dens)
    };
    let mut rows = vec![read(&mut sim, 0.0)];
    for f in 1..=frames {
        sim.advance(ctx, setup.substeps).expect("advance");
        sim.check_flags(ctx, f, 0).expect("finite");
        rows.push(read(&mut sim, f64::from(f) * frame_dt));
    }
    rows
}

/// The CPU twin (`CpuSim`) on `setup`, sampled like `run_gpu`.
pub fn run_cpu(setup: &SimSetup, frames: u32) -> Vec<Sample> {
    let mut sim = CpuSim::new(setup.params, setup.pos.clone(), setup.vel.clone());
    let p = sim.params;
    let frame_dt = f64::from(p.dt) * f64::from(setup.substeps);
    let read = |sim: &CpuSim, t: f64| {
        let keys = cells::cells(&p, &sim.pos);
        let s = sort::sort(&p, &keys, &sim.pos, &sim.vel, &sim.id);
        let r = ranges::ranges(&p, &s.count, &s.offset);
        let d = tidal::cpu::density::density(&p, &sim.table, &s.pos_s, &r);
        sample_of(&p, t, &s.pos_s, &s.vel_s, &d)
    };
    let mut rows = vec![read(&mut sim, 0.0)];
    for f in 1..=frames {
        for _ in 0..setup.substeps {
            sim.step();
        }
        assert_eq!(sim.flags, 0, "non-finite values");
        rows.push(read(&mut sim, f64::from(f) * frame_dt));
    }
    rows
}

/// Experiment: E(t) of the column through the real GPU pipeline and the CPU twin
/// (`TIDAL_LAB_GRID`, `TIDAL_LAB_SET`, `TIDAL_LAB_FRAMES`, `TIDAL_LAB_WIDTH` as in `ablation`).
#[test]
#[ignore]
fn pipeline_energy() {
    let frames: u32 = std::env::var("TIDAL_LAB_FRAMES").ok().and_then(|v| v.parse().ok()).unwrap_or(10);
    let extra: Vec<String> = std::env::var("TIDAL_LAB_SET").map(|s| s.split(',').filter(|x| !x.is_empty()).map(String::from).collect()).unwrap_or_default();
    let (nx, nz) = grid();
    let width: f32 = std::env::var("TIDAL_LAB_WIDTH").ok().and_then(|v| v.parse().ok()).unwrap_or(0.64);
    let setup = match std::env::var("TIDAL_LAB_SCENE") {
        Ok(name) => SimSetup::from_scene(&Scene::load(&name, &extra).expect("scene"), u64::MAX).expect("setup"),
        Err(_) => column_scene(width, nx, nz, &extra),
    };
    let ctx = common::ctx();
    let t0 = std::time::Instant::now();
    let gpu = run_gpu(&ctx, &setup, frames);
    let t1 = std::time::Instant::now();
    let cpu = run_cpu(&setup, frames);
    let t2 = std::time::Instant::now();
    print_table(&format!("GPU ({}) {extra:?} grid {nx}x{nx}x{nz} dt {} ({:.1} s)", ctx.info.name, setup.params.dt, (t1 - t0).as_secs_f64()), &gpu);
    print_table(&format!("CPU twin {extra:?} grid {nx}x{nx}x{nz} ({:.1} s)", (t2 - t1).as_secs_f64()), &cpu);
}

/// Experiment: tests/physics.rs's settled column (0.3 m cube of 3,375 particles, c = 20 m/s,
/// nu = 0.05, 1500 steps) on the lab's PAPER and FIXED steps: mean speed, interior density error
/// and the hydrostatic slope of p against depth (expected rho0 g).
#[test]
#[ignore]
fn lab_settled_column() {
    use common::{lattice, setup, Config};
    let c = Config {
        min: [0.0; 3],
        max: [0.3, 0.5, 0.3],
        spacing: 0.02,
        speed_of_sound: 20.0,
        viscosity: 0.05,
        surface_tension: 0.0,
        ..Default::default()
    };
    let pos = lattice([0.0; 3], [0.3, 0.3, 0.3], c.spacing);
    let vel = vec![[0.0f32; 4]; pos.len()];
    let s = setup(&c, pos, vel);
    for (name, l) in [("PAPER", Lab::PAPER), ("FIXED", Lab::FIXED)] {
        let mut sim = LabSim::new(&s, l);
        for _ in 0..1500 {
            sim.step();
        }
        let (st, r, d) = sim.analyse();
        let nrm = normals::normals(&sim.p, &sim.table, &st.pos_s, &d, &r);
        let top = st.pos_s.iter().map(|x| x[1]).fold(f32::MIN, f32::max);
        let n = st.pos_s.len();
        let mean_speed = st.vel_s.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).sum::<f32>() / n as f32;
        let (mut errs, mut dp) = (Vec::new(), Vec::new());
        for i in 0..n {
            if nrm[i][3] > 0.5 || st.pos_s[i][1] > top - sim.p.h {
                continue;
            }
            errs.push(((d[i][0] - sim.p.rest_density) / sim.p.rest_density).abs());
            dp.push((f64::from(top - st.pos_s[i][1]), f64::from(d[i][1])));
        }
        let k = dp.len() as f64;
        let (mx, my) = (dp.iter().map(|q| q.0).sum::<f64>() / k, dp.iter().map(|q| q.1).sum::<f64>() / k);
        let sxy: f64 = dp.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
        let sxx: f64 = dp.iter().map(|q| (q.0 - mx) * (q.0 - mx)).sum();
        let mean = errs.iter().sum::<f32>() / errs.len() as f32;
        let max = errs.iter().cloned().fold(0.0f32, f32::max);
        println!(
            "{name}: mean speed {:.4} m/s, interior density error mean {:.3} % max {:.3} %, slope {:.0} Pa/m (rho0 g = 9810)",
            mean_speed,
            100.0 * mean,
            100.0 * max,
            sxy / sxx
        );
    }
}

/// The forces stage with artificial viscosity on, GPU against the CPU twin on the GPU's own
/// sorted state, densities and normals (tolerance as in tests/gpu_stages.rs: 1e-4 of the
/// largest |a|, from fused multiply-adds).
#[test]
fn forces_with_artificial_viscosity_match_cpu_twin() {
    use tidal::gpu::readback::read_buffer;
    use tidal::sim::{Simulation, Stage};
    let ctx = common::ctx();
    let c = common::Config { spacing: 0.06, ..Default::default() };
    let n = 3000;
    let (pos, vel) = common::random_particles(&c, n, 7);
    let mut s = common::setup(&c, pos.clone(), vel.clone());
    s.params.artificial_viscosity = 0.05 * c.speed_of_sound * s.params.h;
    let p = s.params;
    let sim = Simulation::new(&ctx, &s).expect("simulation");
    sim.upload(&ctx, &pos, &vel);
    let mut rec = tidal::gpu::timer::Recorder::untimed(&ctx, "test");
    for stage in [Stage::Cells, Stage::Sort, Stage::Ranges, Stage::Density, Stage::Normals, Stage::Forces] {
        sim.encode_stage(&mut rec, stage).expect("stage");
    }
    rec.submit();
    ctx.wait().expect("stages");
    let b = &sim.buffers;
    let cells = p.grid_dims[3] as usize;
    let pos_s: Vec<[f32; 4]> = read_buffer(&ctx, &b.pos_s, n).unwrap();
    let vel_s: Vec<[f32; 4]> = read_buffer(&ctx, &b.vel_s, n).unwrap();
    let ranges: Vec<[u32; 2]> = read_buffer(&ctx, &b.ranges, cells).unwrap();
    let dens: Vec<[f32; 2]> = read_buffer(&ctx, &b.dens, n).unwrap();
    let normal: Vec<[f32; 4]> = read_buffer(&ctx, &b.normal, n).unwrap();
    let accel: Vec<[f32; 4]> = read_buffer(&ctx, &b.accel, n).unwrap();
    let cpu_accel = tidal::cpu::forces::forces(&p, &s.table, &pos_s, &vel_s, &dens, &normal, &ranges);
    let (d, m) = common::max_diff4(&accel, &cpu_accel, 3);
    assert!(d <= 1e-4 * m, "forces: max diff {d}, max |a| {m}");
    // The term acts: it changes the accelerations by far more than the GPU and CPU differ.
    let mut q = p;
    q.artificial_viscosity = 0.0;
    let plain = tidal::cpu::forces::forces(&q, &s.table, &pos_s, &vel_s, &dens, &normal, &ranges);
    let (d0, _) = common::max_diff4(&plain, &cpu_accel, 3);
    println!("GPU vs CPU {d:.3e}, with vs without artificial viscosity {d0:.3e} (max |a| {m:.3e})");
    assert!(d0 > 100.0 * d.max(1e-6 * m), "artificial viscosity changed the accelerations by only {d0}");
}

/// `simulation.artificial_viscosity`: default 0.01, becomes alpha c h in SimParams, and a bad
/// value is a scene error naming the field, the value and the range.
#[test]
fn artificial_viscosity_key() {
    let s = column_scene(0.64, 12, 4, &[]);
    let want = 0.01 * 30.0 * s.params.h;
    assert!((s.params.artificial_viscosity - want).abs() <= 1e-6 * want, "{} vs {want}", s.params.artificial_viscosity);
    let off = column_scene(0.64, 12, 4, &ov(&["simulation.artificial_viscosity=0"]));
    assert_eq!(off.params.artificial_viscosity, 0.0);
    for bad in ["-0.1", "1.5", "nan", "\"a\""] {
        let text = "[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n[[fluid]]\nmin = [0, 0, 0]\nmax = [0.5, 0.5, 0.5]\n[simulation]\nspacing = 0.1\n";
        let err = Scene::from_toml_str(text, "x.toml", &[format!("simulation.artificial_viscosity={bad}")]).expect_err(bad).to_string();
        assert!(err.contains("simulation.artificial_viscosity"), "{bad}: {err}");
        println!("{bad}: {err}");
    }
}
