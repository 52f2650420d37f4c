//! DFSPH stage `factor`: density `rho_i = sum_j m W_ij + sum_b m W_ib` (cubic kernel, self
//! included; boundary mass m, see `cpu::dfsph`) and the factor
//! `alpha_i = 1 / (|sum_j V grad W_ij + sum_b V grad W_ib|^2 + sum_j |V grad W_ij|^2)` (m^2),
//! V = m / rho0, 0 where the sum is below 1e-6 / h^2 (no neighbours). Bender and Koschier 2017, eq. 11.

use crate::cpu::cubic;
use crate::cpu::dfsph::{grad_w, Boundary};
use crate::cpu::dot3;
use crate::cpu::{collect_flagged, for_each_neighbour, xyz, FLAG_DENSITY};
use crate::gpu::types::SimParams;

/// `(rho, alpha)` per sorted slot (kg/m^3, m^2) and the flag word; non-finite values become `(rho0, 0)`.
pub fn factor(p: &SimParams, pos_s: &[[f32; 4]], ranges: &[[u32; 2]], bnd: &Boundary) -> (Vec<[f32; 2]>, u32) {
    let vol = p.mass / p.rest_density;
    collect_flagged(pos_s.len(), FLAG_DENSITY, [p.rest_density, 0.0], |i| {
        let xi = xyz(pos_s[i]);
        let mut rho = 0.0f32;
        let mut gi = [0.0f32; 3];
        let mut sum2 = 0.0f32;
        for_each_neighbour(p, pos_s, ranges, xi, |j, rij, r2| {
            rho += p.mass * cubic::w(p.h, p.cubic_k, r2.sqrt());
            if j == i {
                return;
            }
            let g = grad_w(p, rij, r2);
            let gv = [vol * g[0], vol * g[1], vol * g[2]];
            for a in 0..3 {
                gi[a] += gv[a];
            }
            sum2 += dot3(gv, gv);
        });
        let mut rb = 0.0f32;
        bnd.for_each(p, xi, |_, rib, r2| {
            rb += p.mass * cubic::w(p.h, p.cubic_k, r2.sqrt());
            let g = grad_w(p, rib, r2);
            for a in 0..3 {
                gi[a] += vol * g[a];
            }
        });
        rho += rb;
        let s = dot3(gi, gi) + sum2;
        let alpha = if s > 1.0e-6 / (p.h * p.h) { 1.0 / s } else { 0.0 };
        (rho.is_finite() && alpha.is_finite()).then_some([rho, alpha])
    })
}
