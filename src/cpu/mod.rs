//! The CPU reference twin of every SPH stage (docs/physics.md): one file per stage with the
//! same name and loop order as `shaders/sim/*.wgsl`, f32 sums in the documented order, so tests
//! can compare GPU and CPU stage by stage. Each particle's sums run on one rayon thread, so the
//! results do not depend on the thread count.

pub mod anisotropy;
pub mod cells;
pub mod contact;
pub mod cubic;
pub mod dfsph;
pub mod density;
pub mod diffuse;
pub mod drain;
pub mod emitter;
pub mod energy;
pub mod forces;
pub mod integrate;
pub mod kernel;
pub mod motion;
pub mod normals;
pub mod ranges;
pub mod rigid;
pub mod sort;
pub mod timestep;

use rayon::prelude::*;

use crate::gpu::types::{SimParams, StepCfg, StepState, SOLVER_DFSPH, WALL_TABLE_LEN};

/// Flag bit: a non-finite density or pressure.
pub const FLAG_DENSITY: u32 = 1;
/// Flag bit: a non-finite normal.
pub const FLAG_NORMALS: u32 = 2;
/// Flag bit: a non-finite acceleration.
pub const FLAG_FORCES: u32 = 4;
/// Flag bit: a non-finite velocity or position.
pub const FLAG_INTEGRATE: u32 = 8;

#[inline]
pub(crate) fn xyz(v: [f32; 4]) -> [f32; 3] {
    [v[0], v[1], v[2]]
}

/// `a . b` of two 3-vectors, summed x, y, z in that order (the shaders' `dot3`).
#[inline]
pub(crate) fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Maps every slot in parallel; `None` (a non-finite result) writes `zero` and sets `bit`.
pub(crate) fn collect_flagged<T: Send + Copy>(
    n: usize,
    bit: u32,
    zero: T,
    f: impl Fn(usize) -> Option<T> + Sync + Send,
) -> (Vec<T>, u32) {
    let got: Vec<Option<T>> = (0..n).into_par_iter().map(f).collect();
    let flags = if got.iter().all(Option::is_some) { 0 } else { bit };
    (got.into_iter().map(|v| v.unwrap_or(zero)).collect(), flags)
}

/// Maps every slot in parallel; `f` returns the value to write and whether it was finite.
pub(crate) fn collect_flagged_with<T: Send>(
    n: usize,
    bit: u32,
    f: impl Fn(usize) -> (T, bool) + Sync + Send,
) -> (Vec<T>, u32) {
    let got: Vec<(T, bool)> = (0..n).into_par_iter().map(f).collect();
    let flags = if got.iter().all(|g| g.1) { 0 } else { bit };
    (got.into_iter().map(|g| g.0).collect(), flags)
}

/// Keys of the up to 27 cells around cell `c`, z outermost, then y, then x, offsets -1, 0, +1,
/// skipping cells outside the grid: the visit order of every neighbour loop.
pub fn neighbour_cells(p: &SimParams, c: [i32; 3]) -> impl Iterator<Item = u32> {
    let d = [p.grid_dims[0] as i32, p.grid_dims[1] as i32, p.grid_dims[2] as i32];
    let r = p.cell_reach as i32;
    (-r..=r).flat_map(move |dz| {
        (-r..=r).flat_map(move |dy| {
            (-r..=r).filter_map(move |dx| {
                let q = [c[0] + dx, c[1] + dy, c[2] + dz];
                let inside = (0..3).all(|a| q[a] >= 0 && q[a] < d[a]);
                inside.then(|| (q[0] + d[0] * (q[1] + d[1] * q[2])) as u32)
            })
        })
    })
}

/// Calls `f(j, r_ij, r^2)` for every sorted slot j with `r^2 < h*h` (self included) around
/// position `xi` (m), in the documented order: `neighbour_cells`, then slots ascending.
/// `r_ij = xi - x_j` per component and `r^2 = rx*rx + ry*ry + rz*rz`, in f32.
#[inline]
pub fn for_each_neighbour(
    p: &SimParams,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    xi: [f32; 3],
    mut f: impl FnMut(usize, [f32; 3], f32),
) {
    let h2 = p.h * p.h;
    for c in neighbour_cells(p, cells::cell_coord(p, xi)) {
        let [start, end] = ranges[c as usize];
        for (j, xj) in pos_s.iter().enumerate().take(end as usize).skip(start as usize) {
            let rij = [xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2]];
            let r2 = rij[0] * rij[0] + rij[1] * rij[1] + rij[2] * rij[2];
            if r2 < h2 {
                f(j, rij, r2);
            }
        }
    }
}

/// A whole CPU simulation stepping the documented stage order.
#[derive(Clone, Debug)]
pub struct CpuSim {
    pub params: SimParams,
    /// Wall table for `params` (`kernel::wall_table`).
    pub table: [[f32; 4]; WALL_TABLE_LEN],
    /// Positions (m), velocities (m/s) and stable ids, in the order of the last step's slots.
    pub pos: Vec<[f32; 4]>,
    pub vel: Vec<[f32; 4]>,
    pub id: Vec<u32>,
    /// `(rho, p)` and `(n, class)` of the last step, same order as `pos`.
    pub dens: Vec<[f32; 2]>,
    pub normal: Vec<[f32; 4]>,
    /// OR of the stages' non-finite flags (`FLAG_*`) since construction.
    pub flags: u32,
    /// The substep controller's plan and state (`timestep`); `step.dt` is the next substep's dt.
    pub step_cfg: StepCfg,
    pub step: StepState,
    /// Largest |a|^2 of the last substep's forces, (m/s^2)^2 (the GPU reads it from `accel`).
    pub accel_max2: f32,
    /// DFSPH: the boundary particles (empty for WCSPH).
    pub boundary: dfsph::Boundary,
    /// DFSPH warm starts, same order as `pos`: the last step's summed kappa of the
    /// constant-density solve (p / rho0, m^2/s^2) and of the divergence solve.
    pub kappa: Vec<f32>,
    pub kappa_v: Vec<f32>,
    /// DFSPH solver statistics since the last `take_stats`.
    pub stats: SolverTotals,
    /// The diffuse particles (`[diffuse]`), None when off.
    pub diffuse: Option<diffuse::Twin>,
    /// The obstacles integrate projects particles out of (`sim::obstacle::Solids`; empty: none).
    pub solids: crate::sim::obstacle::Solids,
    /// The moving obstacles (`motion`, `rigid`), None when none moves.
    pub bodies: Option<motion::Bodies>,
}

/// DFSPH iterations and errors summed over the substeps since the last `CpuSim::take_stats`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolverTotals {
    /// Substeps counted.
    pub steps: u32,
    /// Iterations of the constant-density and divergence solves, summed and largest.
    pub pressure_iterations: u32,
    pub divergence_iterations: u32,
    pub pressure_max: u32,
    pub divergence_max: u32,
    /// The last substep's final average density error and divergence error.
    pub density_error: f32,
    pub divergence_error: f32,
}

/// Outputs of stages 1-5 for the current state.
struct Analysed {
    sorted: sort::Sorted,
    ranges: Vec<[u32; 2]>,
    dens: Vec<[f32; 2]>,
    normal: Vec<[f32; 4]>,
    flags: u32,
}

impl CpuSim {
    /// A simulation of `pos.len()` particles with ids `0..n`. `vel` is matched to `pos` by
    /// index (missing entries are zero, extra ones dropped). The particle count is `pos.len()`.
    pub fn new(params: SimParams, pos: Vec<[f32; 4]>, mut vel: Vec<[f32; 4]>) -> Self {
        let n = pos.len();
        vel.resize(n, [0.0; 4]);
        CpuSim {
            table: kernel::wall_table(&params),
            params,
            pos,
            vel,
            id: (0..n as u32).collect(),
            dens: vec![[0.0; 2]; n],
            normal: vec![[0.0; 4]; n],
            flags: 0,
            step_cfg: crate::sim::timestep::fixed_cfg(&params, 1),
            step: crate::sim::timestep::initial_state(&params),
            accel_max2: 0.0,
            boundary: dfsph::Boundary::default(),
            kappa: vec![0.0; n],
            kappa_v: vec![0.0; n],
            stats: SolverTotals::default(),
            diffuse: None,
            solids: Default::default(),
            bodies: None,
        }
    }

    /// Sets DFSPH's boundary particles (position, face bits in w; `SimSetup::boundary`).
    pub fn with_boundary(mut self, bpos: &[[f32; 4]]) -> Self {
        self.boundary = dfsph::Boundary::new(&self.params, bpos);
        self
    }

    /// Sets the moving obstacles and their solids (`SimSetup::bodies`, `obstacles.packed`): the
    /// boundary is then the bodies' placed one, binned again every substep.
    pub fn with_bodies(mut self, bodies: Option<motion::Bodies>, solids: crate::sim::obstacle::Solids) -> Self {
        if let Some(b) = &bodies {
            self.boundary = dfsph::Boundary::moving(&self.params, &b.world, &b.wvel);
        }
        self.bodies = bodies;
        self.solids = solids;
        self
    }

    /// The statistics since the last call, and resets them.
    pub fn take_stats(&mut self) -> SolverTotals {
        std::mem::take(&mut self.stats)
    }

    /// The time step of the next substep (s), chosen by the controller (`timestep`); stages
    /// take it as an argument.
    pub fn dt(&self) -> f32 {
        self.step.dt
    }

    /// Gravity plus, in an oscillating tank's frame, the inertial acceleration at the middle of
    /// the substep the controller has just chosen (its `t_frame` is the substep's end), in the
    /// operation order of the WGSL `body_acceleration` (w 0).
    pub fn body_acceleration(&self) -> [f32; 4] {
        let p = &self.params;
        if p.tank_accel == [0.0; 4] {
            return p.gravity;
        }
        let t = self.step.t_frame - 0.5 * self.step.dt;
        let s = (p.tank_phase + p.tank_accel[3] * t).sin();
        [0, 1, 2, 3].map(|a| if a < 3 { p.gravity[a] + p.tank_accel[a] * s } else { p.gravity[3] })
    }

    /// Opens a frame: the controller's `begin`.
    pub fn begin_frame(&mut self) {
        timestep::begin(&mut self.step);
    }

    /// Whether the frame opened by `begin_frame` has reached its end time.
    pub fn frame_done(&self) -> bool {
        self.step.done != 0
    }

    /// One substep of the frame: the controller picks dt (timed as `timestep`), then `step`.
    /// Returns false, doing nothing, once the frame is done.
    pub fn substep_timed(&mut self, t: &mut dyn FnMut(&'static str, f64)) -> bool {
        let t0 = std::time::Instant::now();
        let v2 = timestep::max_norm2(&self.vel);
        let ran = timestep::decide(&self.step_cfg, &mut self.step, v2, self.accel_max2);
        t("timestep", t0.elapsed().as_secs_f64() * 1e3);
        if ran {
            self.step_timed(t);
        }
        ran
    }

    fn run_to_normals(&self) -> Analysed {
        let p = &self.params;
        let keys = cells::cells(p, &self.pos);
        let sorted = sort::sort(p, &keys, &self.pos, &self.vel, &self.id);
        let ranges = ranges::ranges(p, &sorted.count, &sorted.offset);
        let (dens, f1) = if p.solver == SOLVER_DFSPH {
            // DFSPH: the cubic density; the pressure is the last step's rho0 kappa.
            let (fa, f) = dfsph::factor::factor(p, &sorted.pos_s, &ranges, &self.boundary);
            let d = fa.iter().zip(&sorted.perm).map(|(d, &k)| [d[0], p.rest_density * self.kappa[k as usize]]).collect();
            (d, f)
        } else {
            density::density_checked(p, &self.table, &sorted.pos_s, &ranges)
        };
        let (normal, f2) = normals::normals_checked(p, &self.table, &sorted.pos_s, &dens, &ranges);
        Analysed { sorted, ranges, dens, normal, flags: f1 | f2 }
    }

    /// One substep: cells, sort, ranges, density, normals, forces, integrate. Afterwards every
    /// array is in the sorted order of this step.
    pub fn step(&mut self) {
        self.step_timed(&mut |_, _| {});
    }

    /// `step`, reporting each stage's wall time (stage name, ms) to `t`.
    pub fn step_timed(&mut self, t: &mut dyn FnMut(&'static str, f64)) {
        if self.params.solver == SOLVER_DFSPH {
            return self.step_dfsph(t);
        }
        // The stages read dt from their parameters: this substep's, from the controller; and
        // gravity: this substep's body acceleration.
        let params = SimParams { dt: self.dt(), gravity: self.body_acceleration(), ..self.params };
        let p = &params;
        let mut clock = std::time::Instant::now();
        let mut lap = |name: &'static str| {
            let now = std::time::Instant::now();
            t(name, (now - clock).as_secs_f64() * 1e3);
            clock = now;
        };
        let keys = cells::cells(p, &self.pos);
        lap("cells");
        let sorted = sort::sort(p, &keys, &self.pos, &self.vel, &self.id);
        lap("sort");
        let ranges = ranges::ranges(p, &sorted.count, &sorted.offset);
        lap("ranges");
        let (dens, f1) = density::density_checked(p, &self.table, &sorted.pos_s, &ranges);
        lap("density");
        let (normal, f2) = normals::normals_checked(p, &self.table, &sorted.pos_s, &dens, &ranges);
        lap("normals");
        let a = Analysed { sorted, ranges, dens, normal, flags: f1 | f2 };
        let s = &a.sorted;
        let (accel, f3) =
            forces::forces_checked(p, &self.table, &s.pos_s, &s.vel_s, &a.dens, &a.normal, &a.ranges);
        lap("forces");
        self.accel_max2 = timestep::max_norm2(&accel);
        let (next, f4) = integrate::integrate_checked(p, &s.pos_s, &s.vel_s, &accel, &s.id_s);
        lap("integrate");
        self.pos = next.pos;
        self.vel = next.vel;
        self.id = next.id;
        self.dens = a.dens;
        self.normal = a.normal;
        self.flags |= a.flags | f3 | f4;
        if let Some(d) = &mut self.diffuse {
            d.grid = Some(diffuse::LastGrid { pos_s: a.sorted.pos_s, vel_s: a.sorted.vel_s, ranges: a.ranges });
        }
    }

    /// One DFSPH substep (`cpu::dfsph`): cells, sort, ranges, factor, normals (the renderer's
    /// classes), divergence, nonpressure, pressure, integrate.
    fn step_dfsph(&mut self, t: &mut dyn FnMut(&'static str, f64)) {
        // integrate reads dt from the parameters: this substep's, from the controller;
        // nonpressure gravity: this substep's body acceleration.
        let params = SimParams { dt: self.dt(), gravity: self.body_acceleration(), ..self.params };
        let p = &params;
        let dt = p.dt;
        let mut clock = std::time::Instant::now();
        let mut lap = |name: &'static str| {
            let now = std::time::Instant::now();
            t(name, (now - clock).as_secs_f64() * 1e3);
            clock = now;
        };
        if let Some(b) = &mut self.bodies {
            self.boundary = b.motion(p, &self.step, &mut self.solids);
            lap("motion");
        }
        let keys = cells::cells(p, &self.pos);
        lap("cells");
        let s = sort::sort(p, &keys, &self.pos, &self.vel, &self.id);
        let kappa: Vec<f32> = s.perm.iter().map(|&k| self.kappa[k as usize]).collect();
        let kappa_v: Vec<f32> = s.perm.iter().map(|&k| self.kappa_v[k as usize]).collect();
        lap("sort");
        let r = ranges::ranges(p, &s.count, &s.offset);
        lap("ranges");
        let bnd = &self.boundary;
        let (fa, f1) = dfsph::factor::factor(p, &s.pos_s, &r, bnd);
        lap("factor");
        let (normal, f2) = normals::normals_checked(p, &self.table, &s.pos_s, &fa, &r);
        lap("normals");
        let (vel, kappa_v, div) = dfsph::divergence::divergence_solve(p, dt, &s.pos_s, &r, bnd, &fa, &kappa_v, s.vel_s.clone());
        lap("divergence");
        let stn = if p.st_model == crate::gpu::types::ST_AKINCI {
            dfsph::nonpressure::st_normals(p, &s.pos_s, &r, &fa)
        } else {
            Vec::new()
        };
        let (vel, f3) = dfsph::nonpressure::nonpressure(p, dt, &s.pos_s, &vel, &r, bnd, &fa, &stn);
        lap("nonpressure");
        let (vel, kappa, pre) = dfsph::pressure::pressure_solve(p, dt, &s.pos_s, &r, bnd, &fa, &kappa, vel);
        lap("pressure");
        if let Some(b) = self.bodies.as_mut().filter(|b| b.cfg.dynamic != 0) {
            rigid::rigid(p, b, &s.pos_s, &r, &kappa, &kappa_v, &mut self.solids);
            lap("rigid");
            if contact::needed(b, &self.solids) {
                contact::contact(p, b, &mut self.solids);
                lap("contact");
            }
        }
        let zero = vec![[0.0f32; 4]; vel.len()];
        let (next, f4) = integrate::integrate_solids(p, &self.solids, &s.pos_s, &vel, &zero, &s.id_s);
        lap("integrate");
        self.dens = fa.iter().zip(&kappa).map(|(d, k)| [d[0], p.rest_density * k]).collect();
        self.pos = next.pos;
        self.vel = next.vel;
        self.id = next.id;
        self.normal = normal;
        self.kappa = kappa;
        self.kappa_v = kappa_v;
        // DFSPH's pressure is implicit: the step is bounded by the CFL condition and gravity
        // only (the controller's force floor), as in Bender and Koschier 2017.
        self.accel_max2 = 0.0;
        self.flags |= f1 | f2 | f3 | f4;
        if let Some(d) = &mut self.diffuse {
            d.grid = Some(diffuse::LastGrid { pos_s: s.pos_s, vel_s: s.vel_s, ranges: r });
        }
        let st = &mut self.stats;
        st.steps += 1;
        st.pressure_iterations += pre.iterations;
        st.divergence_iterations += div.iterations;
        st.pressure_max = st.pressure_max.max(pre.iterations);
        st.divergence_max = st.divergence_max.max(div.iterations);
        st.density_error = pre.error;
        st.divergence_error = div.error;
    }

    /// Stages cells to normals without integration; pos, vel, id, dens and normal are then all
    /// in sorted order (the state the renderer sees).
    pub fn analyse(&mut self) {
        let a = self.run_to_normals();
        self.kappa = a.sorted.perm.iter().map(|&k| self.kappa[k as usize]).collect();
        self.kappa_v = a.sorted.perm.iter().map(|&k| self.kappa_v[k as usize]).collect();
        self.pos = a.sorted.pos_s;
        self.vel = a.sorted.vel_s;
        self.id = a.sorted.id_s;
        self.dens = a.dens;
        self.normal = a.normal;
        self.flags |= a.flags;
        if let Some(d) = &mut self.diffuse {
            d.grid = Some(diffuse::LastGrid { pos_s: self.pos.clone(), vel_s: self.vel.clone(), ranges: a.ranges });
        }
    }

    /// The frame's diffuse step (`cpu::diffuse`) on the last substep's grid, with the frame's
    /// elapsed time; returns the particles, or None when off (or before any step).
    pub fn diffuse_step(&mut self, t: &mut dyn FnMut(&'static str, f64)) -> Option<&diffuse::DiffuseState> {
        let d = self.diffuse.as_mut()?;
        let g = d.grid.as_ref()?;
        diffuse::step_timed(&self.params, &d.params, self.step.t_frame, &mut d.state, &g.pos_s, &g.vel_s, &self.normal, &self.id, &g.ranges, t);
        Some(&d.state)
    }
}

/// Checkpoints: the twin's whole state as named byte sections (little-endian, as in memory).
impl CpuSim {
    pub fn save_state(&self) -> Vec<(String, Vec<u8>)> {
        vec![
            ("cpu.pos".into(), bytemuck::cast_slice(&self.pos).to_vec()),
            ("cpu.vel".into(), bytemuck::cast_slice(&self.vel).to_vec()),
            ("cpu.id".into(), bytemuck::cast_slice(&self.id).to_vec()),
            ("cpu.dens".into(), bytemuck::cast_slice(&self.dens).to_vec()),
            ("cpu.normal".into(), bytemuck::cast_slice(&self.normal).to_vec()),
            ("cpu.flags".into(), self.flags.to_le_bytes().to_vec()),
            ("cpu.step".into(), bytemuck::bytes_of(&self.step).to_vec()),
            ("cpu.accel_max2".into(), self.accel_max2.to_le_bytes().to_vec()),
            ("cpu.kappa".into(), bytemuck::cast_slice(&self.kappa).to_vec()),
            ("cpu.kappa_v".into(), bytemuck::cast_slice(&self.kappa_v).to_vec()),
        ]
        .into_iter()
        .chain(self.diffuse.iter().flat_map(|d| d.save_state()))
        .chain(self.bodies.iter().flat_map(|b| {
            [("cpu.bodies".to_string(), bytemuck::cast_slice(&b.list).to_vec()), ("cpu.solids".to_string(), bytemuck::cast_slice(&self.solids.list).to_vec())]
        }))
        .collect()
    }

    /// Puts back a `save_state`; the particle count must match.
    pub fn restore_state(&mut self, sections: &[(String, Vec<u8>)]) -> crate::error::Result<()> {
        fn take<T: bytemuck::Pod>(s: &[(String, Vec<u8>)], name: &str, n: usize) -> crate::error::Result<Vec<T>> {
            let b = crate::sim::section(s, name)?;
            if b.len() != n * std::mem::size_of::<T>() {
                return Err(crate::error::TidalError::Other(format!(
                    "checkpoint: `{name}` has {} bytes, {n} particles need {}",
                    b.len(),
                    n * std::mem::size_of::<T>()
                )));
            }
            let mut v = vec![T::zeroed(); n];
            bytemuck::cast_slice_mut::<T, u8>(&mut v).copy_from_slice(b);
            Ok(v)
        }
        // The count is the checkpoint's (emitters and drains change it).
        let n = crate::sim::section(sections, "cpu.pos")?.len() / 16;
        self.params.num_particles = n as u32;
        self.pos = take(sections, "cpu.pos", n)?;
        self.vel = take(sections, "cpu.vel", n)?;
        self.id = take(sections, "cpu.id", n)?;
        self.dens = take(sections, "cpu.dens", n)?;
        self.normal = take(sections, "cpu.normal", n)?;
        self.flags = take::<u32>(sections, "cpu.flags", 1)?[0];
        self.step = take::<StepState>(sections, "cpu.step", 1)?[0];
        self.accel_max2 = take::<f32>(sections, "cpu.accel_max2", 1)?[0];
        self.kappa = take(sections, "cpu.kappa", n)?;
        self.kappa_v = take(sections, "cpu.kappa_v", n)?;
        if let Some(d) = &mut self.diffuse {
            d.restore_state(sections)?;
        }
        if let Some(b) = &mut self.bodies {
            b.list = take(sections, "cpu.bodies", b.list.len())?;
            self.solids.list = take(sections, "cpu.solids", self.solids.list.len())?;
        }
        Ok(())
    }
}
