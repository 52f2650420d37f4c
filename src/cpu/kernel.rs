//! SPH smoothing kernels (Mueller, Charypar, Gross 2003), the lattice calibration of the particle
//! mass and the wall-boundary table, as written in docs/physics.md ("Kernels", "Particle mass",
//! "Walls"). The density is summed with the spiky kernel, whose gradient is the pressure force's,
//! so the pressure force is the gradient of the equation of state's energy (docs/physics.md
//! "Energy"). The f32 expressions here are the ones the WGSL twins (`shaders/common/kernel.wgsl`)
//! evaluate.

use std::f64::consts::PI;

use crate::gpu::types::{SimParams, WALL_TABLE_LEN};

/// Kernel normalisations for one smoothing radius (stored in `SimParams`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelConsts {
    /// 315 / (64 pi h^9), 1/m^9.
    pub poly6: f32,
    /// 45 / (pi h^6), 1/m^6.
    pub spiky_grad: f32,
    /// 45 / (pi h^6), 1/m^6.
    pub visc_lap: f32,
}

/// Kernel normalisations for smoothing radius `h` (m), computed in f64 and rounded once.
pub fn kernel_consts(h: f32) -> KernelConsts {
    let h = f64::from(h);
    KernelConsts {
        poly6: (315.0 / (64.0 * PI * h.powi(9))) as f32,
        spiky_grad: (45.0 / (PI * h.powi(6))) as f32,
        visc_lap: (45.0 / (PI * h.powi(6))) as f32,
    }
}

/// poly6 `W(r)` (1/m^3) given `r2 = r^2` (m^2): `poly6 * d * d * d` with `d = h*h - r2`, for
/// `r2 < h*h`, else 0. Every neighbour test in the CPU twin is this `r2 < h*h` in f32.
#[inline]
pub fn poly6(p: &SimParams, r2: f32) -> f32 {
    let h2 = p.h * p.h;
    if r2 < h2 {
        let d = h2 - r2;
        p.poly6 * d * d * d
    } else {
        0.0
    }
}

/// Spiky kernel `W(r)` (1/m^3), the density kernel, given `r2 = r^2` (m^2):
/// `spiky_grad * (1/3) * d * d * d` with `d = h - sqrt(r2)` (`15 / (pi h^6) (h - r)^3`), for
/// `r2 < h*h`, else 0.
#[inline]
pub fn spiky(p: &SimParams, r2: f32) -> f32 {
    if r2 < p.h * p.h {
        let d = p.h - r2.sqrt();
        p.spiky_grad * (1.0 / 3.0) * d * d * d
    } else {
        0.0
    }
}

/// Magnitude of the spiky gradient, `spiky_grad * d * d` with `d = h - r` (1/m^4), for
/// `0 < r < h`, else 0. The vector is `-mag * r_ij / r`.
#[inline]
pub fn spiky_grad_mag(p: &SimParams, r: f32) -> f32 {
    if r > 0.0 && r < p.h {
        let d = p.h - r;
        p.spiky_grad * d * d
    } else {
        0.0
    }
}

/// Viscosity Laplacian `visc_lap * (h - r)` (1/m^5) for `r < h`, else 0.
#[inline]
pub fn visc_lap(p: &SimParams, r: f32) -> f32 {
    if r < p.h {
        p.visc_lap * (p.h - r)
    } else {
        0.0
    }
}

/// Particle mass (kg) giving rest density `rest_density` (kg/m^3) to a particle inside an
/// infinite cubic lattice of `spacing` (m): `rho0 / sum_{|x_j| < h} W(|x_j|)` with W the
/// density (spiky) kernel, self included, summed in f64. Returns NaN unless `spacing` and `h`
/// are positive and finite (callers validate).
pub fn lattice_mass(rest_density: f32, spacing: f32, h: f32) -> f32 {
    let (s, h) = (f64::from(spacing), f64::from(h));
    if !(s > 0.0 && h > 0.0 && s.is_finite() && h.is_finite() && h / s < 1.0e3) {
        return f32::NAN;
    }
    let c = 15.0 / (PI * h.powi(6));
    let h2 = h * h;
    let n = (h / s).ceil() as i64;
    let mut sum = 0.0f64;
    for k in -n..=n {
        for j in -n..=n {
            for i in -n..=n {
                let r2 = s * s * (i * i + j * j + k * k) as f64;
                if r2 < h2 {
                    sum += c * (h - r2.sqrt()).powi(3);
                }
            }
        }
    }
    (f64::from(rest_density) / sum) as f32
}

/// `D(u)`: the density (spiky) kernel integrated over the half-space beyond a wall at distance
/// `u h` (dimensionless): `integral_u^1 h A(v) dv = 3/2 (1-u)^5 - (1-u)^6` (0.5 at u = 0).
pub fn wall_d_exact(u: f64) -> f64 {
    if u >= 1.0 {
        return 0.0;
    }
    let e = 1.0 - u.max(0.0);
    1.5 * e.powi(5) - e.powi(6)
}

/// `A(u)` (1/m): spiky kernel `15/(pi h^6) (h - r)^3` integrated over the plane at distance `u h`,
/// `30/h ((1-u)^4/4 - (1-u)^5/5)`; `A = -dD/dd`, so the wall push `p/rho^2 rho0 A` is the
/// gradient of the wall's share of the internal energy.
pub fn wall_a_exact(u: f64, h: f64) -> f64 {
    let e = 1.0 - u;
    30.0 / h * (e.powi(4) / 4.0 - e.powi(5) / 5.0)
}

/// `B(u)`: `h^2` times the half-space integral of `(z / r^3) W` (dimensionless). The inner
/// integral over the plane at height z is `2 pi (P(h) - P(z))`, `P(s) = -h^6/s - 3h^4 s + h^2 s^3
/// - s^5/5`; `z (P(h) - P(z))` is a polynomial, so the outer integral is closed too:
/// `315/32 * (Q(1) - Q(u))`, `Q(v) = v - 8/5 v^2 + v^3 - v^5/5 + v^7/35`.
pub fn wall_b_exact(u: f64) -> f64 {
    let q = |v: f64| v - 1.6 * v * v + v.powi(3) - v.powi(5) / 5.0 + v.powi(7) / 35.0;
    315.0 / 32.0 * (q(1.0) - q(u))
}

/// The wall table: `table[i] = (D, A, B, L)` at `d = i h / 63`, computed in f64.
///
/// D and A model the wall as the fluid's missing lattice: planes of particles at distances
/// `z_k = d + (k + 1/2) s` beyond the particle (`s = p.spacing`, k = 0, 1, ... while `z_k < h`),
/// each smeared over its plane with the lattice's areal density `1 / s^2` and mass `m`:
/// `D(d) = m / (rho0 s^2) sum_k A_plane(z_k)` and `A(d) = -dD/dd = m / (rho0 s^2) sum_k 2 pi z_k W(z_k)`,
/// with `A_plane = wall_a_exact` the plane integral of the density kernel W (spiky). A lattice
/// block whose first layer lies `s/2` from the wall then has its rest density there, as if the
/// lattice went on behind the wall. `spacing <= 0` (or non-finite) gives the continuum limit
/// `D = wall_d_exact`, `A = wall_a_exact`. B and L are the continuum's (`wall_b_exact`, `wall_l_exact`).
pub fn wall_table(p: &SimParams) -> [[f32; 4]; WALL_TABLE_LEN] {
    let h = f64::from(p.h);
    let s = f64::from(p.spacing);
    let layered = s > 0.0 && s.is_finite();
    let c = f64::from(p.mass) / (f64::from(p.rest_density) * s * s);
    let last = (WALL_TABLE_LEN - 1) as f64;
    let mut t = [[0.0f32; 4]; WALL_TABLE_LEN];
    for (i, e) in t.iter_mut().enumerate() {
        let u = i as f64 / last;
        let (mut dl, mut al) = (0.0f64, 0.0f64);
        if layered {
            let mut z = u * h + 0.5 * s;
            while z < h {
                dl += c * wall_a_exact(z / h, h);
                al += c * 2.0 * PI * z * (15.0 / (PI * h.powi(6)) * (h - z).powi(3));
                z += s;
            }
        } else {
            dl = wall_d_exact(u);
            al = wall_a_exact(u, h);
        }
        *e = [dl as f32, al as f32, wall_b_exact(u) as f32, wall_l_exact(u, h) as f32];
    }
    t
}

/// `(D, A, B)` at wall distance `d` (m) by linear interpolation: `f = d / h * 63`,
/// `i0 = min(floor f, 62)`, `t = f - i0`, `a * (1 - t) + b * t` (WGSL `mix`). `d < 0` counts as 0;
/// `d >= h` (or NaN) gives 0.
pub fn wall_sample(table: &[[f32; 4]; WALL_TABLE_LEN], d: f32, h: f32) -> [f32; 4] {
    if d.is_nan() || d >= h {
        return [0.0; 4];
    }
    let last = (WALL_TABLE_LEN - 1) as f32;
    let f = d.max(0.0) / h * last;
    let i0 = (f.floor() as usize).min(WALL_TABLE_LEN - 2);
    let t = f - i0 as f32;
    let (a, b) = (table[i0], table[i0 + 1]);
    [
        a[0] * (1.0 - t) + b[0] * t,
        a[1] * (1.0 - t) + b[1] * t,
        a[2] * (1.0 - t) + b[2] * t,
        a[3] * (1.0 - t) + b[3] * t,
    ]
}

/// `L(u)`, u = d / h: the viscosity Laplacian integrated over the half-space beyond a wall at
/// distance d, `45/(pi h^6) * 2 pi int_d^h int_t^h (h - s) s ds dt = 7.5/h^2 (1 - 2u + 2u^3 - u^4)` (1/m^2).
pub fn wall_l_exact(u: f64, h: f64) -> f64 {
    if u >= 1.0 {
        return 0.0;
    }
    let u = u.max(0.0);
    7.5 / (h * h) * (1.0 - 2.0 * u + 2.0 * u.powi(3) - u.powi(4))
}

/// The six walls' combined contribution at `x` (docs/physics.md, "Walls"). Per axis a,
/// `f_a = 1 - D(d_lo) - D(d_hi)` is the share of the kernel inside the domain along a; the
/// walls' density share is `1 - f_x f_y f_z` and each axis' push (A) and normal (B) terms are
/// scaled by the other two axes' `f`, so edges and corners do not count the region beyond two
/// walls twice. Exact for a single wall. Same arithmetic order as `wall_terms` in kernel.wgsl.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallTerms {
    /// Share of the kernel's mass beyond the walls (dimensionless).
    pub density: f32,
    /// Sum of n_w A(d_w), 1/m.
    pub push: [f32; 3],
    /// Sum of n_w B(d_w), dimensionless.
    pub normal: [f32; 3],
    /// Sum of L(d_w) (the viscosity Laplacian over the walls), 1/m^2.
    pub viscosity: f32,
}

pub fn wall_terms(p: &SimParams, table: &[[f32; 4]; WALL_TABLE_LEN], x: [f32; 3]) -> WallTerms {
    let mut f = [0.0f32; 3];
    let mut ga = [0.0f32; 3];
    let mut gb = [0.0f32; 3];
    let mut gl = [0.0f32; 3];
    for a in 0..3 {
        let lo = wall_sample(table, x[a] - p.domain_min[a], p.h);
        let hi = wall_sample(table, p.domain_max[a] - x[a], p.h);
        f[a] = (1.0 - lo[0]) - hi[0];
        ga[a] = lo[1] - hi[1];
        gb[a] = lo[2] - hi[2];
        gl[a] = lo[3] + hi[3];
    }
    let others = [f[1] * f[2], f[0] * f[2], f[0] * f[1]];
    WallTerms {
        density: 1.0 - (f[0] * f[1]) * f[2],
        push: [ga[0] * others[0], ga[1] * others[1], ga[2] * others[2]],
        normal: [gb[0] * others[0], gb[1] * others[1], gb[2] * others[2]],
        viscosity: (gl[0] * others[0] + gl[1] * others[1]) + gl[2] * others[2],
    }
}
