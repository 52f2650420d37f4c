//! Stage 4, density and pressure: `rho_i = sum_j m W(r_ij) + walls rho0 sum_w D(d_w)` with W the
//! spiky kernel (the one whose gradient the pressure force uses), `p_i = max(0, k (rho_i - rho0))`
//! (docs/physics.md "Stages", 4; paper eq. 1).

use crate::cpu::kernel::{spiky, wall_terms};
use crate::cpu::{collect_flagged, for_each_neighbour, xyz, FLAG_DENSITY};
use crate::gpu::types::{SimParams, WALL_TABLE_LEN};

/// `(rho, p)` per sorted slot (kg/m^3, Pa); a non-finite result is written as `(rho0, 0)`.
pub fn density(
    p: &SimParams,
    table: &[[f32; 4]; WALL_TABLE_LEN],
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
) -> Vec<[f32; 2]> {
    density_checked(p, table, pos_s, ranges).0
}

/// `density` plus its flag word (`FLAG_DENSITY` if any value was non-finite, else 0).
pub fn density_checked(
    p: &SimParams,
    table: &[[f32; 4]; WALL_TABLE_LEN],
    pos_s: &[[f32; 4]],
    ranges: &[[u32; 2]],
) -> (Vec<[f32; 2]>, u32) {
    collect_flagged(pos_s.len(), FLAG_DENSITY, [p.rest_density, 0.0], |i| {
        let xi = xyz(pos_s[i]);
        let mut rho = 0.0f32;
        for_each_neighbour(p, pos_s, ranges, xi, |_, _, r2| rho += p.mass * spiky(p, r2));
        if p.walls != 0 {
            rho += p.rest_density * wall_terms(p, table, xi).density;
        }
        let pr = (p.stiffness * (rho - p.rest_density)).max(0.0);
        (rho.is_finite() && pr.is_finite()).then_some([rho, pr])
    })
}
