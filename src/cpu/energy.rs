//! Energy accounting of the WCSPH step (docs/physics.md, "Energy"): kinetic, gravitational
//! potential and the equation of state's internal energy of a particle state, in joules, and
//! the pair energy of DFSPH's Akinci cohesion (`cohesion_energy`).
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

/// `int_q^1 c(u) du` of Akinci et al. 2013's cohesion spline `c` (`C(r) = 32 / (pi h^3) c(r / h)`:
/// `(1 - q)^3 q^3` above q = 1/2, `2 (1 - q)^3 q^3 - 1/64` below), from the antiderivative
/// `F(q) = q^4 / 4 - 3 q^5 / 5 + q^6 / 2 - q^7 / 7` of `(1 - q)^3 q^3`.
fn cohesion_tail(q: f64) -> f64 {
    let f = |q: f64| q.powi(4) / 4.0 - 3.0 * q.powi(5) / 5.0 + q.powi(6) / 2.0 - q.powi(7) / 7.0;
    if q >= 0.5 {
        f(1.0) - f(q)
    } else {
        (f(1.0) - f(0.5)) + 2.0 * (f(0.5) - f(q)) - (0.5 - q) / 64.0
    }
}

/// The energy of Akinci et al. 2013's cohesion as a pair potential, J: its force on i from j,
/// `-gamma m^2 C(r) (x_i - x_j) / r` (`cpu::dfsph::nonpressure`, with the symmetrising factor
/// `2 rho0 / (rho_i + rho_j)` taken as 1, exact at rest density), is `-grad_i` of the pair
/// energy `gamma m^2 phi(r)`, `phi(r) = -int_r^h C = -(32 / (pi h^2)) int_{r/h}^1 c`. Returns
/// `sum_{i<j, r_ij < h} gamma m^2 phi(r_ij)` over the fluid particles `pos` (any order; negative
/// where the attraction dominates), 0 unless `p.st_model` is Akinci's. Akinci's curvature term
/// is not the gradient of an energy and has no share here.
pub fn cohesion_energy(p: &SimParams, pos: &[[f32; 4]]) -> f64 {
    if p.st_model != crate::gpu::types::ST_AKINCI || pos.is_empty() {
        return 0.0;
    }
    // Binned into the grid as the boundary particles are (positions only).
    let b = crate::cpu::dfsph::Boundary::new(p, pos);
    let h = f64::from(p.h);
    let c = f64::from(p.surface_tension) * f64::from(p.mass).powi(2) * 32.0 / (std::f64::consts::PI * h * h);
    // Per particle in the sorted order, then summed in that order: the same on every run.
    let per: Vec<f64> = (0..b.pos.len())
        .map(|i| {
            let mut u = 0.0f64;
            crate::cpu::for_each_neighbour(p, &b.pos, &b.ranges, crate::cpu::xyz(b.pos[i]), |j, _, r2| {
                if j != i {
                    u -= c * cohesion_tail(f64::from(r2).sqrt() / h);
                }
            });
            u
        })
        .collect();
    0.5 * per.iter().sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::cohesion_tail;
    use crate::cpu::dfsph::nonpressure::cohesion;

    /// The pair energy's slope is the cohesion force: `d phi / dr = C(r)` with
    /// `phi(r) = -(32 / (pi h^2)) cohesion_tail(r / h)`, by central differences on both branches
    /// of the spline (to 1e-5 of C's largest value: f32 `cohesion` against the f64 tail), and
    /// `phi(h) = 0`.
    #[test]
    fn cohesion_energy_is_the_potential_of_the_cohesion_force() {
        let h = 0.02f64;
        let c32 = 32.0 / (std::f64::consts::PI * h.powi(3));
        let phi = |r: f64| -(32.0 / (std::f64::consts::PI * h * h)) * cohesion_tail(r / h);
        let scale = c32 / 64.0;
        for q in [0.05, 0.2, 0.35, 0.49, 0.51, 0.6, 0.75, 0.9, 0.99] {
            let (r, e) = (q * h, 1e-7);
            let slope = (phi(r + e) - phi(r - e)) / (2.0 * e);
            let c = f64::from(cohesion(h as f32, c32 as f32, r as f32));
            assert!((slope - c).abs() <= 1e-5 * scale, "q = {q}: d phi / dr = {slope}, C = {c}");
        }
        assert!(phi(h).abs() < 1e-12 && cohesion_tail(1.0) == 0.0);
    }
}
