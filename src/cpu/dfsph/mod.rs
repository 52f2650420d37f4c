//! CPU twins of the DFSPH stages (Bender and Koschier 2015/2017, Algorithm 1; the density-ratio
//! form of SPlisHSPlasH), in the order `Simulation` runs them: cells, sort, ranges (shared with
//! WCSPH), `factor` (density and the DFSPH factor alpha), `divergence` (the divergence-free
//! solve), `nonpressure` (viscosity, surface tension, gravity into the predicted velocity),
//! `pressure` (the constant-density solve), `integrate`. The walls are boundary particles
//! (`sim::boundary`) binned once on the fluid's grid (`Boundary`).
//!
//! Every boundary particle has the fluid particle's mass and the volume `V_b = m / rho0`, the
//! lattice's: Akinci's `psi_b = rho0 / sum_k W_bk` is exactly `m` for a boundary particle whose
//! support lies inside the sampled solid (the solid is the fluid's lattice continued, and the
//! lattice mass makes `sum_k m W_bk = rho0`), so a fluid particle at rest next to a wall has rest
//! density. (Akinci's formula, evaluated on the outer layers, would count their missing outer
//! neighbours as extra volume.)
//!
//! Each solve iteration's average error is summed by `reduce_sum` in the order the GPU's
//! workgroup tree reduction uses, so the CPU and GPU stop after the same iteration.

pub mod divergence;
pub mod factor;
pub mod nonpressure;
pub mod pressure;

use rayon::prelude::*;

use crate::cpu::{cells, dot3, for_each_neighbour, ranges, sort, xyz};
use crate::cpu::cubic;
use crate::gpu::types::SimParams;

/// Workgroup size of the DFSPH reductions (partial sums per workgroup).
pub const REDUCE_WG: usize = 256;

/// The static boundary particles, sorted by the fluid grid's cell key, and their cell ranges.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Boundary {
    /// Positions (m) and face bits (w), sorted by cell (stable).
    pub pos: Vec<[f32; 4]>,
    /// Velocities (m/s; 0 for the domain walls).
    pub vel: Vec<[f32; 4]>,
    /// `[start, end)` of every grid cell in `pos`.
    pub ranges: Vec<[u32; 2]>,
}

impl Boundary {
    /// Bins `bpos` (position, face bits in w) into the fluid's grid: a point beyond a wall lands
    /// in the clamped edge cell, which every fluid particle within h of it searches.
    pub fn new(p: &SimParams, bpos: &[[f32; 4]]) -> Boundary {
        let keys = cells::cells(p, bpos);
        let zero = vec![[0.0f32; 4]; bpos.len()];
        let ids: Vec<u32> = (0..bpos.len() as u32).collect();
        let s = sort::sort(p, &keys, bpos, &zero, &ids);
        let r = ranges::ranges(p, &s.count, &s.offset);
        Boundary { pos: s.pos_s, vel: s.vel_s, ranges: r }
    }

    /// `new` with the particles' velocities `bvel` (m/s; a moving boundary, `cpu::motion`).
    pub fn moving(p: &SimParams, bpos: &[[f32; 4]], bvel: &[[f32; 4]]) -> Boundary {
        let keys = cells::cells(p, bpos);
        let ids: Vec<u32> = (0..bpos.len() as u32).collect();
        let s = sort::sort(p, &keys, bpos, bvel, &ids);
        let r = ranges::ranges(p, &s.count, &s.offset);
        Boundary { pos: s.pos_s, vel: s.vel_s, ranges: r }
    }

    /// Calls `f(b, r_ib, r^2)` for every boundary particle within h of `xi`, in the fluid's order.
    #[inline]
    pub fn for_each(&self, p: &SimParams, xi: [f32; 3], f: impl FnMut(usize, [f32; 3], f32)) {
        if self.pos.is_empty() {
            return;
        }
        for_each_neighbour(p, &self.pos, &self.ranges, xi, f);
    }
}

/// `grad W(r_ij)` of the cubic kernel, given `r_ij` and `r^2` (as the neighbour loop hands them).
#[inline]
pub fn grad_w(p: &SimParams, rij: [f32; 3], r2: f32) -> [f32; 3] {
    let g = cubic::grad_factor(p.h, p.cubic_l, r2.sqrt());
    [g * rij[0], g * rij[1], g * rij[2]]
}

/// Sum of `v` in the GPU reduction's order: each workgroup of `REDUCE_WG` slots sums its values
/// by a tree (stride `REDUCE_WG / 2` down to 1, `s[t] += s[t + stride]`, zero past the end); one
/// workgroup then loads partial `t`, `t + REDUCE_WG`, ... per thread in order, and sums those by
/// the same tree.
pub fn reduce_sum(v: &[f32]) -> f32 {
    let tree = |s: &mut [f32; REDUCE_WG]| {
        let mut stride = REDUCE_WG / 2;
        while stride > 0 {
            for t in 0..stride {
                s[t] += s[t + stride];
            }
            stride /= 2;
        }
        s[0]
    };
    let partials: Vec<f32> = v
        .par_chunks(REDUCE_WG)
        .map(|c| {
            let mut s = [0.0f32; REDUCE_WG];
            s[..c.len()].copy_from_slice(c);
            tree(&mut s)
        })
        .collect();
    let mut s = [0.0f32; REDUCE_WG];
    for (k, x) in partials.iter().enumerate() {
        s[k % REDUCE_WG] += x;
    }
    tree(&mut s)
}

/// Face bits of the domain walls' boundary particles (`sim::boundary::FACE_BITS`): these carry
/// Adami's extrapolated pressure (`wall_kappa`); obstacles and bodies (bits 64, 128) the mirrored
/// factor-1 term.
pub const WALL_BITS: u32 = 63;

/// `SimParams::wall_pressure`: the pressure mirrored onto the boundary particles (factor 1).
pub const WALL_MIRRORED: u32 = 0;
/// `SimParams::wall_pressure`: Adami et al. 2012's extrapolated pressure at the domain walls.
pub const WALL_ADAMI: u32 = 1;

/// True for a boundary particle of a domain wall (`WALL_BITS` in its face bits `xb.w`).
#[inline]
pub fn is_wall(xb: [f32; 4]) -> bool {
    (xb[3] as u32) & WALL_BITS != 0
}

/// Adami, Hu and Adams 2012 (J. Comput. Phys. 231, eq. 27) in kappa form: every domain-wall
/// boundary particle's `k_b = max(0, sum_j W_bj (k_j + g . (x_b - x_j)) / sum_j W_bj)` over its
/// fluid neighbours j (0 without any), with the hydrostatic term `g . (x_b - x_j)` (`g` the
/// body acceleration, m/s^2) in the constant-density solve only (`gravity: None` in the
/// divergence solve); 0 for the other boundary particles. Per boundary slot, in the fluid
/// neighbour order (the GPU's `boundary` kernel sums alike). m^2/s^2.
pub fn wall_kappa(p: &SimParams, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], bnd: &Boundary, kappa: &[f32], gravity: Option<[f32; 3]>) -> Vec<f32> {
    let g = gravity.unwrap_or([0.0; 3]);
    (0..bnd.pos.len())
        .into_par_iter()
        .map(|b| {
            let xb = bnd.pos[b];
            if !is_wall(xb) {
                return 0.0;
            }
            let (mut num, mut den) = (0.0f32, 0.0f32);
            for_each_neighbour(p, pos_s, ranges, xyz(xb), |j, _, r2| {
                let w = cubic::w(p.h, p.cubic_k, r2.sqrt());
                let xj = pos_s[j];
                let hydro = g[0] * (xb[0] - xj[0]) + g[1] * (xb[1] - xj[1]) + g[2] * (xb[2] - xj[2]);
                num += w * (kappa[j] + hydro);
                den += w;
            });
            if den > 0.0 {
                (num / den).max(0.0)
            } else {
                0.0
            }
        })
        .collect()
}

/// `v_i -= dt (sum_j V (k_i + k_j) grad W_ij + boundary)`, V = m / rho0: the velocity update of
/// both solves, in the neighbour order, fluid then boundary. The boundary term is the pressure
/// mirrored with SPlisHSPlasH's factor 1, `k_i sum_b V grad W_ib`, or under
/// `wall_pressure = WALL_ADAMI` Adami's symmetric form `sum_b V (k_i + k_b) grad W_ib`
/// (`wall_kappa`; `k_b` = 0 off the walls) for a particle whose boundary neighbours are all
/// domain-wall particles; beside an obstacle or body the mirrored term (Adami's term on one
/// side of a particle held between a body and a wall pushed it through the body: the body
/// keeps the mirrored term, which the rigid coupling was built on). `gravity` as in
/// `wall_kappa`. Returns the new velocities.
#[allow(clippy::too_many_arguments)]
pub fn solve_update(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    kappa: &[f32],
    vel: &[[f32; 4]],
    gravity: Option<[f32; 3]>,
) -> Vec<[f32; 4]> {
    let vol = p.mass / p.rest_density;
    let adami = p.wall_pressure == WALL_ADAMI;
    let kb = if adami { wall_kappa(p, pos_s, ranges, bnd, kappa, gravity) } else { Vec::new() };
    (0..pos_s.len())
        .into_par_iter()
        .map(|i| {
            let xi = xyz(pos_s[i]);
            let ki = kappa[i];
            let mut d = [0.0f32; 3];
            for_each_neighbour(p, pos_s, ranges, xi, |j, rij, r2| {
                if j == i {
                    return;
                }
                let g = grad_w(p, rij, r2);
                let c = vol * (ki + kappa[j]);
                for a in 0..3 {
                    d[a] += c * g[a];
                }
            });
            // `sum_b V grad W_ib` (`sv`, the mirrored term `k_i sv`) and Adami's sum (`sa`).
            let (mut sv, mut sa, mut mixed) = ([0.0f32; 3], [0.0f32; 3], false);
            bnd.for_each(p, xi, |b, rib, r2| {
                let g = grad_w(p, rib, r2);
                for a in 0..3 {
                    sv[a] += vol * g[a];
                }
                if adami {
                    mixed |= !is_wall(bnd.pos[b]);
                    let c = vol * (ki + kb[b]);
                    for a in 0..3 {
                        sa[a] += c * g[a];
                    }
                }
            });
            let db = if adami && !mixed { sa } else { [ki * sv[0], ki * sv[1], ki * sv[2]] };
            let mut v = vel[i];
            for a in 0..3 {
                v[a] -= dt * (d[a] + db[a]);
            }
            v
        })
        .collect()
}

/// `sum_j V (v_i - v_j) . grad W_ij + sum_b V_b (v_i - v_b) . grad W_ib` (1/s): the rate of
/// change of rho_i / rho0 under the velocities `vel`, and the number of neighbours (fluid and
/// boundary, self excluded).
pub(crate) fn density_rate(p: &SimParams, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], bnd: &Boundary, vel: &[[f32; 4]], i: usize) -> (f32, u32) {
    let vol = p.mass / p.rest_density;
    let xi = xyz(pos_s[i]);
    let vi = xyz(vel[i]);
    let mut rate = 0.0f32;
    let mut count = 0u32;
    for_each_neighbour(p, pos_s, ranges, xi, |j, rij, r2| {
        if j == i {
            return;
        }
        let g = grad_w(p, rij, r2);
        let vj = vel[j];
        rate += vol * dot3([vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]], g);
        count += 1;
    });
    let mut rb = 0.0f32;
    bnd.for_each(p, xi, |b, rib, r2| {
        let g = grad_w(p, rib, r2);
        let vb = bnd.vel[b];
        rb += vol * dot3([vi[0] - vb[0], vi[1] - vb[1], vi[2] - vb[2]], g);
        count += 1;
    });
    (rate + rb, count)
}

/// What one solve did: iterations run (velocity updates after the warm start) and the final
/// average error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveResult {
    pub iterations: u32,
    pub error: f32,
}

/// The force (N) the fluid exerts on the boundary particles whose face bits pass `select`: the
/// reaction of the pressure term of both solves, summed over fluid-boundary pairs,
/// `sum_i sum_b m k_ib V grad W_ib` (f64 sums; `k_ib` as in `solve_update`, the wall's `k_b`
/// extrapolated from the summed kappa with the hydrostatic term, `wall_kappa_of`). `pos` and
/// `kappa` (the summed kappa of both solves, m^2/s^2) are per fluid particle in one order
/// (`for_each_pressure_pair`). Divided by a wall's area it is the pressure an experiment's gauge
/// on that wall reads.
pub fn wall_force(p: &SimParams, pos: &[[f32; 4]], kappa: &[f32], bnd: &Boundary, select: impl Fn(u32) -> bool) -> [f64; 3] {
    let vol = p.mass / p.rest_density;
    let mut f = [0.0f64; 3];
    for_each_pressure_pair(p, pos, kappa, bnd, |b, kib, g| {
        if select(bnd.pos[b][3] as u32) {
            for a in 0..3 {
                f[a] += f64::from(p.mass) * f64::from(kib) * f64::from(vol * g[a]);
            }
        }
    });
    f
}

/// Calls `f(b, k_ib, grad W_ib)` for every fluid-boundary pair, fluid particles in the order of
/// `pos`, with `k_ib` the pair's kappa as the solves apply it (`solve_update`): `kappa_i`, or
/// under Adami's wall pressure `kappa_i + k_b` (`wall_kappa_of`) unless the fluid particle is
/// `beside_body`. The reaction sums of `wall_force` and validate's `boundary_forces`.
pub fn for_each_pressure_pair(p: &SimParams, pos: &[[f32; 4]], kappa: &[f32], bnd: &Boundary, mut f: impl FnMut(usize, f32, [f32; 3])) {
    let adami = p.wall_pressure == WALL_ADAMI;
    let kb = if adami { wall_kappa_of(p, pos, kappa, bnd) } else { Vec::new() };
    for (x, &k) in pos.iter().zip(kappa) {
        let mirrored = !adami || beside_body(p, bnd, xyz(*x));
        bnd.for_each(p, xyz(*x), |b, rib, r2| {
            let kib = if mirrored { k } else { k + kb[b] };
            f(b, kib, grad_w(p, rib, r2));
        });
    }
}

/// True where a fluid particle at `xi` has an obstacle's or body's boundary particle within h:
/// `solve_update` then mirrors its pressure onto all its boundary neighbours.
pub fn beside_body(p: &SimParams, bnd: &Boundary, xi: [f32; 3]) -> bool {
    let mut mixed = false;
    bnd.for_each(p, xi, |b, _, _| mixed |= !is_wall(bnd.pos[b]));
    mixed
}

/// `wall_kappa` with the hydrostatic term for fluid particles in any order (binned here):
/// `pos` and `kappa` (m^2/s^2) per particle, as read back or held by the twin.
pub fn wall_kappa_of(p: &SimParams, pos: &[[f32; 4]], kappa: &[f32], bnd: &Boundary) -> Vec<f32> {
    let keys = cells::cells(p, pos);
    let zero = vec![[0.0f32; 4]; pos.len()];
    let ids: Vec<u32> = (0..pos.len() as u32).collect();
    let s = sort::sort(p, &keys, pos, &zero, &ids);
    let r = ranges::ranges(p, &s.count, &s.offset);
    let ks: Vec<f32> = s.perm.iter().map(|&k| kappa[k as usize]).collect();
    wall_kappa(p, &s.pos_s, &r, bnd, &ks, Some(xyz(p.gravity)))
}
