//! Measurements of a particle state that experiments and analytical solutions report: the surge
//! front and residual column of a dam break, the pressure at a gauge point, and the settled
//! pool's speed, surface and bottom pressure. The procedures are the ones written down in
//! docs/validation/data/SOURCES.md ("How to compare tidal's output"); positions in m.

/// Surface class of a spray particle (no other particle within h), as the normals stage writes it.
const SPRAY: f32 = 1.5;

/// The front of a dam break along +x: among non-spray particles below `below_y`, the `nz`-th
/// largest x plus half a spacing (the water's edge; `nz` = lattice layers across the slab, so a
/// lone particle thrown ahead does not count). `None` when fewer than `nz` particles qualify.
pub fn front(pos: &[[f32; 4]], class: &[f32], below_y: f32, nz: usize, spacing: f32) -> Option<f64> {
    let mut xs: Vec<f32> = pos
        .iter()
        .zip(class)
        .filter(|(x, c)| **c < SPRAY && x[1] < below_y)
        .map(|(x, _)| x[0])
        .collect();
    if xs.len() < nz.max(1) {
        return None;
    }
    xs.sort_by(|a, b| b.total_cmp(a));
    Some(f64::from(xs[nz.max(1) - 1]) + 0.5 * f64::from(spacing))
}

/// Height of the residual column at the back wall x = `wall_x`: the largest y among non-spray
/// particles with x < `wall_x + reach`, plus half a spacing.
pub fn column_height(pos: &[[f32; 4]], class: &[f32], wall_x: f32, reach: f32, spacing: f32) -> Option<f64> {
    pos.iter()
        .zip(class)
        .filter(|(x, c)| **c < SPRAY && x[0] < wall_x + reach)
        .map(|(x, _)| f64::from(x[1]))
        .fold(None, |m: Option<f64>, y| Some(m.map_or(y, |m| m.max(y))))
        .map(|y| y + 0.5 * f64::from(spacing))
}

/// Cubic spline shape (unnormalised; Shepard ratios do not need the constant) of support `h`.
fn cubic_shape(r: f64, h: f64) -> f64 {
    let q = r / h;
    if q >= 1.0 {
        0.0
    } else if q <= 0.5 {
        6.0 * q * q * q - 6.0 * q * q + 1.0
    } else {
        2.0 * (1.0 - q).powi(3)
    }
}

/// Shepard-normalised SPH interpolation of the particles' pressure at point `x` (Pa):
/// `sum p_j W_j / rho_j / sum W_j / rho_j` over particles within `h`, with the wetted fraction
/// `m sum_j W_j / rho_j` (1 inside the fluid, about 1/2 at a wall, 0 when dry). `None` when no
/// particle is within `h`. `dens` holds `(rho, p)` per particle.
pub fn gauge(pos: &[[f32; 4]], dens: &[[f32; 2]], x: [f64; 3], h: f64, mass: f64) -> Option<(f64, f64)> {
    let k = 8.0 / (std::f64::consts::PI * h * h * h);
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (xj, d) in pos.iter().zip(dens) {
        let r = ((x[0] - f64::from(xj[0])).powi(2) + (x[1] - f64::from(xj[1])).powi(2) + (x[2] - f64::from(xj[2])).powi(2)).sqrt();
        let w = cubic_shape(r, h);
        if w > 0.0 && d[0] > 0.0 {
            num += f64::from(d[1]) * w / f64::from(d[0]);
            den += w / f64::from(d[0]);
        }
    }
    (den > 0.0).then(|| (num / den, mass * k * den))
}

/// The force (N) the fluid exerts on each boundary particle of `bnd` (in `bnd.pos`'s order):
/// the reaction of DFSPH's pressure term on the walls, `F_b = sum_i m k_ib V grad W(x_i - x_b)`
/// with `V = m / rho0` and, under Adami's wall pressure, `k_ib = kappa_i + k_b` (the extrapolated
/// `k_b` of `cpu::dfsph::wall_kappa_of`, 0 off the walls; `kappa_i` beside a body, as the solves
/// do; `cpu::dfsph::for_each_pressure_pair`), as `cpu::dfsph::wall_force` sums it for chosen
/// walls (docs/physics.md, "Bottom pressure"). It needs only a read-back state: positions and `kappa_i = p_i / rho0`,
/// the pressure DFSPH writes (the constant-density solve's kappa; the divergence solve's is not
/// read back). Summed over the boundary particles of one wall face in a band and divided by
/// the band's area it is what a pressure gauge on that wall reads.
pub fn boundary_forces(p: &crate::gpu::types::SimParams, pos: &[[f32; 4]], kappa: &[f32], bnd: &crate::cpu::dfsph::Boundary) -> Vec<[f64; 3]> {
    let vol = f64::from(p.mass / p.rest_density);
    let mut f = vec![[0.0f64; 3]; bnd.pos.len()];
    crate::cpu::dfsph::for_each_pressure_pair(p, pos, kappa, bnd, |b, kib, g| {
        for a in 0..3 {
            f[b][a] += f64::from(p.mass) * f64::from(kib) * vol * f64::from(g[a]);
        }
    });
    f
}

/// A wall load: the face it pushes (`sim::boundary::FACE_BITS`: 1 x_min, 2 x_max, 4 y_min,
/// 8 y_max, 16 z_min, 32 z_max), the height y (m) it acts at, and its push along the face's
/// outward normal (N; positive pushes the wall out of the fluid).
pub type Load = (u32, f64, f64);

/// DFSPH's wall loads: one per boundary particle that lies beyond exactly one face (so beside
/// the fluid's footprint: the edge columns beyond two faces are left out, as
/// `cpu::dfsph::wall_force`'s floor measure does), at the boundary particle's height.
pub fn boundary_loads(bpos: &[[f32; 4]], force: &[[f64; 3]]) -> Vec<Load> {
    bpos.iter()
        .zip(force)
        .filter_map(|(b, f)| {
            let face = b[3] as u32;
            let push = match face {
                1 => -f[0],
                2 => f[0],
                4 => -f[1],
                8 => f[1],
                16 => -f[2],
                32 => f[2],
                _ => return None,
            };
            Some((face, f64::from(b[1]), push))
        })
        .collect()
}

/// WCSPH's wall loads: the reaction of the continuum walls' pressure push on each fluid
/// particle, `-m rho0 (p_i / rho_i^2) P(x_i)` (`cpu::forces`, the wall term of the paper's
/// step), split by axis onto the nearer face, at the particle's height. `dens` holds
/// `(rho, p)`; zero loads when the scene's walls are off.
pub fn continuum_loads(p: &crate::gpu::types::SimParams, table: &[[f32; 4]; crate::gpu::types::WALL_TABLE_LEN], pos: &[[f32; 4]], dens: &[[f32; 2]]) -> Vec<Load> {
    if p.walls == 0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    for (x, d) in pos.iter().zip(dens) {
        if d[0] <= 0.0 {
            continue;
        }
        let w = crate::cpu::kernel::wall_terms(p, table, [x[0], x[1], x[2]]);
        let c = f64::from(p.mass) * f64::from(p.rest_density) * f64::from(d[1]) / (f64::from(d[0]) * f64::from(d[0]));
        for (a, (lo, hi)) in [(1u32, 2u32), (4, 8), (16, 32)].into_iter().enumerate() {
            let mid = 0.5 * (p.domain_min[a] + p.domain_max[a]);
            // The wall's force on the particle is c P_a, pointing away from the wall.
            let f = c * f64::from(w.push[a]);
            if f != 0.0 {
                out.push(if x[a] < mid { (lo, f64::from(x[1]), f) } else { (hi, f64::from(x[1]), -f) });
            }
        }
    }
    out
}

/// Wall pressures (Pa) of a box of floor `wx` x `wz` (m) from its loads: the floor's (face
/// `y_min`, over the floor area), and the side walls' in horizontal bands of height `band` from
/// the floor `floor_y` up to `top`: for each band `(y_centre, p)`, the four side faces' pushes
/// over the bands' total area `2 (wx + wz) band`.
pub fn wall_pressures(loads: &[Load], wx: f64, wz: f64, floor_y: f64, band: f64, top: f64) -> (f64, Vec<(f64, f64)>) {
    let nb = ((top - floor_y) / band).floor().max(0.0) as usize;
    let mut sums = vec![0.0f64; nb];
    let mut floor = 0.0;
    for &(face, y, push) in loads {
        match face {
            4 => floor += push,
            1 | 2 | 16 | 32 => {
                let k = ((y - floor_y) / band).floor();
                if k >= 0.0 && (k as usize) < nb {
                    sums[k as usize] += push;
                }
            }
            _ => {}
        }
    }
    let side = 2.0 * (wx + wz) * band;
    (floor / (wx * wz), sums.iter().enumerate().map(|(k, s)| (floor_y + (k as f64 + 0.5) * band, s / side)).collect())
}

/// The hydrostatic reference at height `y`: the weight of the fluid above it per unit floor
/// area, as a depth of fluid at rest density, `m N(y_j > y) / (rho0 A)` (m). A fluid at rest in a
/// box with vertical walls has exactly `p(y) = rho0 g d(y)`, whatever its packing.
pub fn mass_depth(pos: &[[f32; 4]], y: f64, mass: f64, rho0: f64, area: f64) -> f64 {
    pos.iter().filter(|x| f64::from(x[1]) > y).count() as f64 * mass / (rho0 * area)
}

/// Largest speed (m/s) of a state.
pub fn max_speed(vel: &[[f32; 4]]) -> f64 {
    vel.iter().map(|v| f64::from(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0, f64::max)
}

/// Free-surface height of a pool lying on y = `floor`: the median over columns of the top
/// particle's y (plus s/2) in columns of width `spacing` on the x-z lattice, and the largest
/// height any particle stands above that surface (m).
pub fn pool_surface(pos: &[[f32; 4]], floor: f32, spacing: f32) -> (f64, f64) {
    use std::collections::BTreeMap;
    let mut tops: BTreeMap<(i64, i64), f64> = BTreeMap::new();
    for x in pos {
        let key = ((f64::from(x[0]) / f64::from(spacing)).floor() as i64, (f64::from(x[2]) / f64::from(spacing)).floor() as i64);
        let y = f64::from(x[1]);
        tops.entry(key).and_modify(|t| *t = t.max(y)).or_insert(y);
    }
    let mut v: Vec<f64> = tops.values().copied().collect();
    v.sort_by(f64::total_cmp);
    let surface = v.get(v.len() / 2).copied().unwrap_or(f64::from(floor)) + 0.5 * f64::from(spacing);
    let highest = pos.iter().map(|x| f64::from(x[1]) + 0.5 * f64::from(spacing)).fold(f64::MIN, f64::max);
    (surface - f64::from(floor), (highest - surface).max(0.0))
}

/// Linear interpolation of a series (x ascending) at `x`; `None` outside its range.
pub fn interpolate(series: &[(f64, f64)], x: f64) -> Option<f64> {
    let i = series.partition_point(|p| p.0 < x);
    if i == 0 {
        return (series.first()?.0 == x).then(|| series[0].1);
    }
    let (a, b) = (series[i - 1], *series.get(i)?);
    let f = if b.0 > a.0 { (x - a.0) / (b.0 - a.0) } else { 0.0 };
    Some(a.1 + f * (b.1 - a.1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice(nx: usize, ny: usize, nz: usize, s: f32) -> Vec<[f32; 4]> {
        let mut v = Vec::new();
        for y in 0..ny {
            for z in 0..nz {
                for x in 0..nx {
                    v.push([(x as f32 + 0.5) * s, (y as f32 + 0.5) * s, (z as f32 + 0.5) * s, 1.0]);
                }
            }
        }
        v
    }

    #[test]
    fn front_of_a_block_is_its_edge_and_ignores_a_lone_drop() {
        let s = 0.01;
        let mut pos = lattice(10, 5, 4, s);
        let mut class = vec![0.0; pos.len()];
        assert!((front(&pos, &class, 1.0, 4, s).unwrap() - 0.1).abs() < 1e-6);
        // One particle far ahead (not spray-classed) is not a front spanning 4 layers.
        pos.push([0.5, 0.005, 0.005, 1.0]);
        class.push(0.0);
        assert!((front(&pos, &class, 1.0, 4, s).unwrap() - 0.1).abs() < 1e-6);
        assert!((column_height(&pos, &class, 0.0, 0.02, s).unwrap() - 0.05).abs() < 1e-6);
    }

    #[test]
    fn gauge_recovers_a_linear_pressure_field_and_wetted_fraction() {
        let s = 0.01f32;
        let pos = lattice(20, 20, 20, s);
        let rho0 = 1000.0f64;
        let dens: Vec<[f32; 2]> = pos.iter().map(|x| [1000.0, (rho0 * 9.81 * (0.2 - f64::from(x[1]))) as f32]).collect();
        let m = rho0 * f64::from(s).powi(3);
        let (p, wet) = gauge(&pos, &dens, [0.1, 0.1, 0.1], 0.02, m).unwrap();
        assert!((p - rho0 * 9.81 * 0.1).abs() < 1e-3 * p, "p = {p}");
        assert!((wet - 1.0).abs() < 0.05, "wetted fraction inside {wet}");
        let (_, wet_wall) = gauge(&pos, &dens, [0.0, 0.1, 0.1], 0.02, m).unwrap();
        assert!((wet_wall - 0.5).abs() < 0.1, "wetted fraction at a wall {wet_wall}");
    }

    #[test]
    fn pool_surface_and_interpolation() {
        let s = 0.01;
        let mut pos = lattice(8, 6, 8, s);
        let (d, above) = pool_surface(&pos, 0.0, s);
        assert!((d - 0.06).abs() < 1e-6 && above < 1e-6);
        pos.push([0.04, 0.09, 0.04, 1.0]);
        let (_, above) = pool_surface(&pos, 0.0, s);
        assert!((above - 0.035).abs() < 1e-6, "{above}");
        let series = [(0.0, 0.0), (1.0, 2.0), (2.0, 3.0)];
        assert_eq!(interpolate(&series, 0.5), Some(1.0));
        assert_eq!(interpolate(&series, 2.0), Some(3.0));
        assert_eq!(interpolate(&series, 2.5), None);
    }

    #[test]
    fn wall_loads_become_floor_and_band_pressures() {
        // Boundary particles beyond one face each, pushed outwards by 2 N; an edge particle
        // (beyond two faces) is left out.
        let bpos = [[0.05, -0.005, 0.05, 4.0], [-0.005, 0.012, 0.05, 1.0], [0.105, 0.012, 0.05, 2.0], [0.05, 0.03, -0.005, 16.0], [-0.005, -0.005, 0.05, 5.0]];
        let force = [[0.0, -2.0, 0.0], [-2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, -2.0], [-9.0, -9.0, 0.0]];
        let loads = boundary_loads(&bpos, &force);
        assert_eq!(loads.len(), 4);
        assert!(loads.iter().all(|l| (l.2 - 2.0).abs() < 1e-12), "{loads:?}");
        let (floor, bands) = wall_pressures(&loads, 0.1, 0.1, 0.0, 0.025, 0.05);
        assert!((floor - 2.0 / 0.01).abs() < 1e-9, "{floor}");
        // Two bands of 25 mm; the side walls' area per band is 4 x 0.1 x 0.025 m^2.
        assert_eq!(bands.len(), 2);
        assert!((bands[0].0 - 0.0125).abs() < 1e-12 && (bands[0].1 - 4.0 / 0.01).abs() < 1e-9, "{bands:?}");
        assert!((bands[1].0 - 0.0375).abs() < 1e-12 && (bands[1].1 - 2.0 / 0.01).abs() < 1e-9, "{bands:?}");
    }

    #[test]
    fn mass_depth_is_the_weight_above_as_a_depth() {
        let s = 0.01f32;
        let pos = lattice(4, 10, 4, s);
        let (m, rho0, area) = (1000.0 * 1e-6, 1000.0, 0.04 * 0.04);
        assert!((mass_depth(&pos, 0.0, m, rho0, area) - 0.1).abs() < 1e-9);
        assert!((mass_depth(&pos, 0.05, m, rho0, area) - 0.05).abs() < 1e-9);
        assert_eq!(mass_depth(&pos, 0.2, m, rho0, area), 0.0);
    }
}
