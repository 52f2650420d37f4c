//! DFSPH stage `nonpressure`: viscosity, surface tension and gravity into the predicted velocity
//! `v* = v + dt a` (Bender and Koschier 2017, Algorithm 1).
//!
//! Viscosity (SPlisHSPlasH's standard form, 2(d + 2) = 10 in 3D):
//! `a_v = 10 nu (sum_j (m / rho_j) (v_ij . x_ij) / (r^2 + 0.01 h^2) grad W_ij
//! + sum_b beta_ib V (v_i - v_b) . x_ib / (r^2 + 0.01 h^2) grad W_ib)`, the boundary sum over
//! no-slip walls only (`no_slip` face bits), with Morris et al. 1997's factor `beta_ib`
//! (`morris_beta`) at the domain walls, so the wall is no-slip at its plane.
//!
//! XSPH (Monaghan 1989, the numerical damping `simulation.xsph`): `v_i += eps sum_j (m / rho_j)
//! (v_j - v_i) W_ij`, so `v* = (v + eps x) + dt a`.
//!
//! Surface tension (Akinci et al. 2013, `st_model = ST_AKINCI`): normals
//! `n_i = h sum_j (m / rho_j) grad W_ij` (first pass), then
//! `a_st = -gamma sum_{j != i} K_ij (m C(r) x_ij / r + (n_i - n_j))`, `K_ij = 2 rho0 / (rho_i + rho_j)`,
//! `C(r) = 32 / (pi h^3) c(q)`, `c = (1 - q)^3 q^3` for q > 1/2, `2 (1 - q)^3 q^3 - 1/64` for
//! 0 < q <= 1/2 (the paper's `32 / (pi h^9)` form with r = q h).

use crate::cpu::dfsph::{grad_w, Boundary};
use crate::cpu::dot3;
use crate::cpu::{collect_flagged, for_each_neighbour, xyz, FLAG_FORCES};
use crate::gpu::types::{SimParams, ST_AKINCI};

/// Akinci's cohesion kernel `C(r)` (1/m^3) for support h; `c32 = 32 / (pi h^3) = 4 cubic_k`.
#[inline]
pub fn cohesion(h: f32, c32: f32, r: f32) -> f32 {
    let q = r / h;
    if q > 1.0 || q <= 0.0 {
        0.0
    } else {
        let d = 1.0 - q;
        let t = d * d * d * (q * q * q);
        if q > 0.5 {
            c32 * t
        } else {
            c32 * (2.0 * t - 1.0 / 64.0)
        }
    }
}

/// Largest factor of Morris's no-slip condition (`morris_beta`): `1 + d_b / d_i` of the
/// deepest boundary layer at `h = 2 s` seen from a first-layer fluid particle (`d_b = 3 s / 2`,
/// `d_i = s / 2`), so the lattice's own geometry is never clipped; it bounds the wall term when a
/// particle comes closer to the wall than its lattice distance.
pub const MORRIS_BETA_MAX: f32 = 4.0;

/// Morris, Fox and Zhu 1997 (J. Comput. Phys. 136, sec. 3.3, their `beta`): a boundary particle at depth `d_b`
/// beyond a no-slip wall enters the viscosity sum at the velocity that continues the fluid's
/// linear profile through the wall, `v_b' = v_w - (d_b / d_i) (v_i - v_w)`, so
/// `v_i - v_b' = beta (v_i - v_w)` with `beta = min(MORRIS_BETA_MAX, 1 + d_b / d_i)`; `d_i` is
/// the fluid particle's distance from that wall (at least 1e-6 m). Domain walls only (face bits
/// 1..32 of `xb.w` in the no-slip mask; of several, the largest ratio); obstacles (bits 64, 128)
/// have no wall plane here and keep `beta = 1`.
#[inline]
pub fn morris_beta(p: &SimParams, xi: [f32; 3], xb: [f32; 4]) -> f32 {
    let faces = (xb[3] as u32) & p.no_slip & 63;
    let mut ratio = 0.0f32;
    for a in 0..3 {
        if faces & (1 << (2 * a)) != 0 {
            ratio = ratio.max((p.domain_min[a] - xb[a]) / (xi[a] - p.domain_min[a]).max(1e-6));
        }
        if faces & (2 << (2 * a)) != 0 {
            ratio = ratio.max((xb[a] - p.domain_max[a]) / (p.domain_max[a] - xi[a]).max(1e-6));
        }
    }
    (1.0 + ratio).min(MORRIS_BETA_MAX)
}

/// Akinci's normals `(n, 0)` per sorted slot (dimensionless); `dens` holds `(rho, _)`.
pub fn st_normals(p: &SimParams, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], dens: &[[f32; 2]]) -> Vec<[f32; 4]> {
    collect_flagged(pos_s.len(), FLAG_FORCES, [0.0; 4], |i| {
        let xi = xyz(pos_s[i]);
        let mut n = [0.0f32; 3];
        for_each_neighbour(p, pos_s, ranges, xi, |j, rij, r2| {
            if j == i {
                return;
            }
            let g = grad_w(p, rij, r2);
            let c = p.mass / dens[j][0];
            for a in 0..3 {
                n[a] += c * g[a];
            }
        });
        Some([p.h * n[0], p.h * n[1], p.h * n[2], 0.0])
    })
    .0
}

/// The predicted velocities `v + dt a` per sorted slot and the flag word; `dens` holds
/// `(rho, _)`, `stn` the Akinci normals (ignored unless `st_model = ST_AKINCI`). A non-finite
/// result keeps `v` and sets `FLAG_FORCES`.
#[allow(clippy::too_many_arguments)]
pub fn nonpressure(
    p: &SimParams,
    dt: f32,
    pos_s: &[[f32; 4]],
    vel: &[[f32; 4]],
    ranges: &[[u32; 2]],
    bnd: &Boundary,
    dens: &[[f32; 2]],
    stn: &[[f32; 4]],
) -> (Vec<[f32; 4]>, u32) {
    let vol = p.mass / p.rest_density;
    let eps = 0.01 * (p.h * p.h);
    let akinci = p.st_model == ST_AKINCI;
    let c32 = 4.0 * p.cubic_k;
    let (v, flags) = collect_flagged(pos_s.len(), FLAG_FORCES, [f32::NAN; 4], |i| {
        let xi = xyz(pos_s[i]);
        let vi = xyz(vel[i]);
        let rho_i = dens[i][0];
        let ni = stn.get(i).copied().unwrap_or([0.0; 4]);
        let (mut av, mut ast, mut ax) = ([0.0f32; 3], [0.0f32; 3], [0.0f32; 3]);
        for_each_neighbour(p, pos_s, ranges, xi, |j, rij, r2| {
            if j == i {
                return;
            }
            let vj = vel[j];
            let g = grad_w(p, rij, r2);
            let rho_j = dens[j][0];
            let wx = (p.mass / rho_j) * crate::cpu::cubic::w(p.h, p.cubic_k, r2.sqrt());
            for a in 0..3 {
                ax[a] += wx * (vj[a] - vi[a]);
            }
            let c = (p.mass / rho_j) * dot3([vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]], rij) / (r2 + eps);
            for a in 0..3 {
                av[a] += c * g[a];
            }
            if akinci {
                let r = r2.sqrt();
                let k = 2.0 * p.rest_density / (rho_i + rho_j);
                let coh = if r > 0.0 { p.mass * cohesion(p.h, c32, r) / r } else { 0.0 };
                let nj = stn[j];
                for a in 0..3 {
                    ast[a] += k * (coh * rij[a] + (ni[a] - nj[a]));
                }
            }
        });
        let mut ab = [0.0f32; 3];
        if p.no_slip != 0 {
            bnd.for_each(p, xi, |b, rib, r2| {
                if (bnd.pos[b][3] as u32) & p.no_slip == 0 {
                    return;
                }
                let vb = bnd.vel[b];
                let g = grad_w(p, rib, r2);
                let beta = morris_beta(p, xi, bnd.pos[b]);
                let c = beta * vol * dot3([vi[0] - vb[0], vi[1] - vb[1], vi[2] - vb[2]], rib) / (r2 + eps);
                for a in 0..3 {
                    ab[a] += c * g[a];
                }
            });
        }
        let mut out = [0.0f32; 4];
        for a in 0..3 {
            let acc = 10.0 * p.viscosity * (av[a] + ab[a]) - p.surface_tension * ast[a] + p.gravity[a];
            out[a] = (vi[a] + p.xsph * ax[a]) + dt * acc;
        }
        (out[0].is_finite() && out[1].is_finite() && out[2].is_finite()).then_some(out)
    });
    let v = v.iter().zip(vel).map(|(n, o)| if n[0].is_nan() { *o } else { *n }).collect();
    (v, flags)
}
