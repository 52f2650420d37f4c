//! Energy accounting of the WCSPH step (docs/physics.md, "Energy"): kinetic, gravitational
//! potential and the equation of state's internal energy of a particle state, in joules.
//! A closed system (a dam break in a box) may only lose their sum; tests/energy.rs checks that
//! on the GPU and on this CPU twin.

use crate::cpu::{cells, density, ranges, sort};
use crate::gpu::types::{SimParams, WALL_TABLE_LEN};

/// The energies of one state, J.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// `sum_i m |v_i|^2 / 2`.
    pub kinetic: f64,
    /// `-sum_i m g . (x_i - domain_min)`: zero for a fluid lying on the floor's plane, so ratios
    /// to the initial value compare the energy a dam break can release.
    pub potential: f64,
    /// `sum_i m e(rho_i)`, `e(rho) = integral_{rho0}^{rho} p(r) / r^2 dr` (`internal_energy`).
    pub internal: f64,
    /// Energy stored in the boundary model's own degrees of freedom. The continuum walls have
    /// none (they are rigid fluid at rest density whose share of rho_i is already inside
    /// `internal`), so this is 0; a boundary with state (moving or compressible boundary
    /// particles) adds its share here.
    pub boundary: f64,
}

impl Energy {
    /// kinetic + potential + internal + boundary, J.
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential + self.internal + self.boundary
    }
}

/// Specific internal energy `e(rho)` (J/kg) of the equation of state in use,
/// `p = k (rho - rho0)` clamped at 0: `e = k (ln(rho / rho0) + rho0 / rho - 1)` for
/// `rho > rho0`, else 0. `de/drho = p / rho^2`, so a pressure force derived from
/// `sum m e(rho_i)` is `-m p_i / rho_i^2 grad rho_i`.
pub fn internal_energy(p: &SimParams, rho: f64) -> f64 {
    let (k, rho0) = (f64::from(p.stiffness), f64::from(p.rest_density));
    if rho.is_nan() || rho <= rho0 {
        return 0.0;
    }
    let x = (rho - rho0) / rho0;
    // ln(1 + x) - x / (1 + x): both terms are ~x, their difference ~x^2 / 2; ln_1p keeps it exact.
    k * (x.ln_1p() - x / (1.0 + x))
}

/// Energies of a state whose densities `dens` (`(rho, p)` per particle, as the density stage
/// writes them) belong to the positions `pos` (m) and `vel` (m/s), all in the same order.
pub fn energy_of(p: &SimParams, pos: &[[f32; 4]], vel: &[[f32; 4]], dens: &[[f32; 2]]) -> Energy {
    let m = f64::from(p.mass);
    let mut e = Energy::default();
    for ((x, v), d) in pos.iter().zip(vel).zip(dens) {
        let mut v2 = 0.0f64;
        for a in 0..3 {
            v2 += f64::from(v[a]) * f64::from(v[a]);
            e.potential -= m * f64::from(p.gravity[a]) * (f64::from(x[a]) - f64::from(p.domain_min[a]));
        }
        e.kinetic += 0.5 * m * v2;
        e.internal += m * internal_energy(p, f64::from(d[0]));
    }
    e
}

/// Energies of a state (positions in m, velocities in m/s, any order): the densities come from
/// the CPU twin's cells, sort, ranges and density stages on exactly these positions.
pub fn energy(p: &SimParams, table: &[[f32; 4]; WALL_TABLE_LEN], pos: &[[f32; 4]], vel: &[[f32; 4]]) -> Energy {
    let keys = cells::cells(p, pos);
    let ids: Vec<u32> = (0..pos.len() as u32).collect();
    let s = sort::sort(p, &keys, pos, vel, &ids);
    let r = ranges::ranges(p, &s.count, &s.offset);
    let dens = density::density(p, table, &s.pos_s, &r);
    energy_of(p, &s.pos_s, &s.vel_s, &dens)
}
