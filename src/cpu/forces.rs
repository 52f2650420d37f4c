//! Stage 6, accelerations: pressure (spiky gradient, the gradient of the density kernel, so the
//! force is -grad of the internal energy), viscosity (Laplacian kernel), surface tension (paper
//! eq. 5, `-K sum_j (m / rho_j) n~_j W`), the wall pressure and gravity (docs/physics.md
//! "Stages", 6; paper eq. 2 divided by rho).

use crate::cpu::kernel::{wall_terms, poly6, spiky_grad_mag, visc_lap};
use crate::cpu::normals::CLASS_SPRAY;
use crate::cpu::{collect_flagged, for_each_neighbour, xyz, FLAG_FORCES};
use crate::gpu::types::{SimParams, WALL_TABLE_LEN};

/// `(a, 0)` per sorted slot (m/s^2); a non-finite a is written as 0.
///
/// In one neighbour loop (self included), per component: `fs += (m / rho_j) * n~_j * W`; for
/// `j != i` and `r > 0`: `fp += m * (pi + pj + av) * spiky * r_ij / r` with `pi = p_i / (rho_i rho_i)`
/// and Monaghan's `av = -(alpha c h) vr / ((r^2 + 0.01 h^2) (0.5 (rho_i + rho_j)))` for approaching
/// pairs (`vr = (v_i - v_j) . r_ij < 0`; else 0);
/// for `j != i`: `fv += m * (v_j - v_i) * (2 / (rho_i + rho_j)) * lap`. Then
/// `a = fp + nu * fv - K * fs`, then the wall terms (`P pi rho0`, minus the no-slip `damp v_i`), then `a += g`
/// (left to right, as in `forces.wgsl`).
pub fn forces(
    p: &SimParams,
    table: &[[f32; 4]; WALL_TABLE_LEN],
    pos_s: &[[f32; 4]],
    vel_s: &[[f32; 4]],
    dens: &[[f32; 2]],
    normal: &[[f32; 4]],
    ranges: &[[u32; 2]],
) -> Vec<[f32; 4]> {
    forces_checked(p, table, pos_s, vel_s, dens, normal, ranges).0
}

/// `forces` plus its flag word (`FLAG_FORCES` if any value was non-finite, else 0).
pub fn forces_checked(
    p: &SimParams,
    table: &[[f32; 4]; WALL_TABLE_LEN],
    pos_s: &[[f32; 4]],
    vel_s: &[[f32; 4]],
    dens: &[[f32; 2]],
    normal: &[[f32; 4]],
    ranges: &[[u32; 2]],
) -> (Vec<[f32; 4]>, u32) {
    collect_flagged(pos_s.len(), FLAG_FORCES, [0.0; 4], |i| {
        let xi = xyz(pos_s[i]);
        let vi = xyz(vel_s[i]);
        let [rho_i, p_i] = dens[i];
        let pi_term = p_i / (rho_i * rho_i);
        let m = p.mass;
        let (mut fp, mut fv, mut fs) = ([0.0f32; 3], [0.0f32; 3], [0.0f32; 3]);
        for_each_neighbour(p, pos_s, ranges, xi, |j, rij, r2| {
            let [rho_j, p_j] = dens[j];
            let nj = normal[j];
            if nj[3] != CLASS_SPRAY {
                let (vol, w) = (m / rho_j, poly6(p, r2));
                for a in 0..3 {
                    fs[a] += vol * nj[a] * w;
                }
            }
            if j == i {
                return;
            }
            let r = r2.sqrt();
            let vj = vel_s[j];
            if r > 0.0 {
                let mut av = 0.0f32;
                if p.artificial_viscosity > 0.0 {
                    let vr = (vi[0] - vj[0]) * rij[0] + (vi[1] - vj[1]) * rij[1] + (vi[2] - vj[2]) * rij[2];
                    if vr < 0.0 {
                        av = -p.artificial_viscosity * vr / ((r2 + 0.01 * (p.h * p.h)) * (0.5 * (rho_i + rho_j)));
                    }
                }
                let g = m * (pi_term + p_j / (rho_j * rho_j) + av) * spiky_grad_mag(p, r);
                for a in 0..3 {
                    fp[a] += g * rij[a] / r;
                }
            }
            let (c, l) = (2.0 / (rho_i + rho_j), visc_lap(p, r));
            for a in 0..3 {
                fv[a] += m * (vj[a] - vi[a]) * c * l;
            }
        });
        let mut acc = [0.0f32; 4];
        for a in 0..3 {
            acc[a] = fp[a] + p.viscosity * fv[a] - p.surface_tension * fs[a];
        }
        if p.walls != 0 {
            // The wall's density share rho0 D has no pressure of its own: its push is
            // -p_i / rho_i^2 grad(rho0 D) = pi rho0 P, factor 1 (docs/physics.md "Energy").
            let c = pi_term;
            let w = wall_terms(p, table, xi);
            let damp = p.viscosity * (2.0 / (rho_i + p.rest_density)) * p.rest_density * w.viscosity;
            for a in 0..3 {
                acc[a] += w.push[a] * (c * p.rest_density);
                acc[a] -= damp * vi[a];
            }
        }
        for (a, g) in acc.iter_mut().zip(&p.gravity).take(3) {
            *a += g;
        }
        (acc[0].is_finite() && acc[1].is_finite() && acc[2].is_finite()).then_some(acc)
    })
}
