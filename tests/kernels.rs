//! Property tests of the SPH kernels, the lattice mass and the wall-boundary table
//! (docs/physics.md "Kernels", "Particle mass", "Walls").

mod common;

use common::box_params;
use tidal::cpu::kernel::{
    poly6, spiky_grad_mag, visc_lap, wall_a_exact, wall_b_exact,
    wall_d_exact, wall_sample, wall_table,
};
use tidal::cpu::CpuSim;
use tidal::gpu::types::{SimParams, WALL_TABLE_LEN};


/// Params whose only use is evaluating kernels of radius h.
fn kernel_params(h: f32) -> SimParams {
    box_params([0.0; 3], [4.0 * h; 3], 0.5 * h, 2.0, false)
}

/// Composite Simpson rule of f over [a, b] with n (even) intervals.
fn simpson(a: f64, b: f64, n: usize, f: impl Fn(f64) -> f64) -> f64 {
    let dx = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + i as f64 * dx) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * dx / 3.0
}

/// Lattice block `nx * ny * nz` at `origin + spacing * (i, j, k)`, x fastest.
fn lattice(origin: [f32; 3], n: [usize; 3], s: f32) -> Vec<[f32; 4]> {
    let mut v = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                v.push([
                    origin[0] + s * i as f32,
                    origin[1] + s * j as f32,
                    origin[2] + s * k as f32,
                    0.0,
                ]);
            }
        }
    }
    v
}

/// Density of the particle with id `want` after `analyse`.
fn density_of(p: SimParams, pos: Vec<[f32; 4]>, want: u32) -> f32 {
    let n = pos.len();
    let mut sim = CpuSim::new(p, pos, vec![[0.0; 4]; n]);
    sim.analyse();
    assert_eq!(sim.flags, 0);
    let k = sim.id.iter().position(|&i| i == want).expect("id present after analyse");
    sim.dens[k][0]
}

#[test]
fn poly6_integrates_to_one() {
    for h in [0.05f32, 1.3] {
        let p = kernel_params(h);
        let hd = f64::from(h);
        // Radial integral of 4 pi r^2 W(r), W evaluated in f32: error from f32 rounding only.
        let radial = simpson(0.0, hd, 4000, |r| {
            4.0 * std::f64::consts::PI * r * r * f64::from(poly6(&p, (r * r) as f32))
        });
        assert!((radial - 1.0).abs() < 1e-4, "h={h}: radial integral {radial}");
        // Lattice sum at spacing h/10: sum W s^3 (a midpoint-like 3D rule).
        let s = hd / 10.0;
        let mut sum = 0.0f64;
        for k in -10i32..=10 {
            for j in -10i32..=10 {
                for i in -10i32..=10 {
                    let r2 = s * s * f64::from(i * i + j * j + k * k);
                    sum += f64::from(poly6(&p, r2 as f32)) * s * s * s;
                }
            }
        }
        assert!((sum - 1.0).abs() < 1e-3, "h={h}: lattice sum {sum}");
    }
}

#[test]
fn spiky_gradient_sums_to_zero_on_a_lattice() {
    let s = 0.025f32;
    let p = kernel_params(2.0 * s);
    // An interior lattice particle away from the origin, so r_ij carries f32 rounding.
    let xi = [0.3137f32, 0.5512, 0.9071];
    let (mut sum, mut mag_sum) = ([0.0f64; 3], 0.0f64);
    for k in -3i32..=3 {
        for j in -3i32..=3 {
            for i in -3i32..=3 {
                let xj = [xi[0] + s * i as f32, xi[1] + s * j as f32, xi[2] + s * k as f32];
                let rij = [xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2]];
                let r = (rij[0] * rij[0] + rij[1] * rij[1] + rij[2] * rij[2]).sqrt();
                let g = spiky_grad_mag(&p, r);
                if g == 0.0 {
                    continue;
                }
                for a in 0..3 {
                    sum[a] += f64::from(-g * rij[a] / r);
                }
                mag_sum += f64::from(g);
            }
        }
    }
    let len = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
    assert!(mag_sum > 0.0);
    assert!(len < 1e-6 * mag_sum, "|sum| = {len}, sum of magnitudes = {mag_sum}");
}

#[test]
fn viscosity_laplacian_positive_inside_h() {
    for h in [0.05f32, 1.3] {
        let p = kernel_params(h);
        for i in 0..1000 {
            let r = h * i as f32 / 1000.0;
            assert!(visc_lap(&p, r) > 0.0, "h={h} r={r}");
        }
    }
}

#[test]
fn kernels_vanish_at_and_beyond_h() {
    for h in [0.05f32, 0.0371, 1.3] {
        let p = kernel_params(h);
        for r in [h, h * 1.0001, 1.5 * h, 2.0 * h, 100.0 * h] {
            assert_eq!(poly6(&p, r * r), 0.0, "poly6 h={h} r={r}");
            assert_eq!(spiky_grad_mag(&p, r), 0.0, "spiky h={h} r={r}");
            assert_eq!(visc_lap(&p, r), 0.0, "visc h={h} r={r}");
        }
        assert_eq!(poly6(&p, p.h * p.h), 0.0);
        assert!(poly6(&p, 0.0) > 0.0 && spiky_grad_mag(&p, 0.5 * h) > 0.0);
    }
}

#[test]
fn lattice_mass_gives_rest_density_inside_a_lattice() {
    for (s, ratio) in [(0.02f32, 2.0f32), (0.013, 1.6), (0.05, 2.5)] {
        let n = 11usize;
        let origin = [0.5f32, 0.5, 0.5];
        let p = box_params([0.0; 3], [1.0 + 12.0 * s; 3], s, ratio, false);
        let centre = (5 + n * (5 + n * 5)) as u32;
        let rho = density_of(p, lattice(origin, [n; 3], s), centre);
        let rel = (rho - p.rest_density).abs() / p.rest_density;
        assert!(rel < 1e-5, "s={s} ratio={ratio}: rho={rho}");
    }
}

#[test]
fn wall_table_shape() {
    let h = 0.04f32;
    // Continuum limit (spacing 0): D(0) = 1/2, A(0) = 1.5 / h.
    let mut p = kernel_params(h);
    p.spacing = 0.0;
    let t = wall_table(&p);
    assert!((t[0][0] - 0.5).abs() < 1e-4, "D(0) = {}", t[0][0]);
    assert!((t[0][1] - 1.5 / h).abs() < 1e-5 * (1.5 / h), "A(0) = {}", t[0][1]);
    assert!((t[0][2] - 2.25).abs() < 1e-5, "B(0) = {}", t[0][2]);
    assert_eq!(t[WALL_TABLE_LEN - 1], [0.0; 4]);
    for i in 0..WALL_TABLE_LEN - 1 {
        for c in 0..4 {
            assert!(t[i][c] > t[i + 1][c], "column {c} not decreasing at {i}: {:?} {:?}", t[i], t[i + 1]);
        }
    }
    assert!((t[0][3] - 7.5 / (h * h)).abs() < 1e-5 * 7.5 / (h * h), "L(0) = {}", t[0][3]);
    // Layered walls (s = h / 2): planes at d + s/2 and d + 3s/2; D and A are non-increasing,
    // zero once no plane is within h (d >= h - s/2), B and L as in the continuum.
    let p = kernel_params(h);
    let tl = wall_table(&p);
    let c = f64::from(p.mass) / (f64::from(p.rest_density) * f64::from(p.spacing).powi(2));
    let hd = f64::from(h);
    let d0 = c * (wall_a_exact(0.25, hd) + wall_a_exact(0.75, hd));
    assert!((f64::from(tl[0][0]) - d0).abs() < 1e-6, "layered D(0) = {} vs {d0}", tl[0][0]);
    for i in 0..WALL_TABLE_LEN - 1 {
        assert!(tl[i][0] >= tl[i + 1][0] && tl[i][1] >= tl[i + 1][1], "layered D or A increases at {i}");
        assert_eq!((tl[i][2], tl[i][3]), (t[i][2], t[i][3]));
        let d = h * i as f32 / 63.0;
        assert_eq!(tl[i][0] == 0.0, d >= h - 0.5 * p.spacing, "D at d = {d}");
    }
}

/// The layered walls' A is -dD/dd: central differences of the D column.
#[test]
fn layered_wall_push_is_the_slope_of_its_density_share() {
    let h = 0.04f32;
    let t = wall_table(&kernel_params(h));
    let dd = f64::from(h) / 63.0;
    for i in 1..40 {
        let slope = -(f64::from(t[i + 1][0]) - f64::from(t[i - 1][0])) / (2.0 * dd);
        let a = f64::from(t[i][1]);
        assert!((slope - a).abs() < 2e-3 * f64::from(t[1][1]), "i = {i}: -dD/dd {slope} vs A {a}");
    }
}

/// L(d), the viscosity Laplacian over the half-space beyond a wall, against a direct 3D
/// midpoint quadrature of 45/(pi h^6)(h - r) over that half-space (1e-3 relative).
#[test]
fn wall_viscosity_column_matches_quadrature() {
    use std::f64::consts::PI;
    let h = 0.05f64;
    let c = 45.0 / (PI * h.powi(6));
    for &u in &[0.0f64, 0.3, 0.7] {
        let d = u * h;
        let n = 400;
        let mut sum = 0.0;
        // Cylindrical coordinates: z beyond the wall from d to h, radius rho up to sqrt(h^2 - z^2).
        for iz in 0..n {
            let z = d + (h - d) * (iz as f64 + 0.5) / n as f64;
            let rmax = (h * h - z * z).max(0.0).sqrt();
            for ir in 0..n {
                let rho = rmax * (ir as f64 + 0.5) / n as f64;
                let r = (rho * rho + z * z).sqrt();
                if r < h {
                    sum += c * (h - r) * 2.0 * PI * rho * (rmax / n as f64) * ((h - d) / n as f64);
                }
            }
        }
        let exact = tidal::cpu::kernel::wall_l_exact(u, h);
        assert!((sum - exact).abs() < 1e-3 * exact, "L({u}): quadrature {sum}, closed form {exact}");
    }
}

#[test]
fn wall_closed_forms_match_quadrature() {
    use std::f64::consts::PI;
    let h = 0.04f64;
    let c = 315.0 / (64.0 * PI * h.powi(9));
    let ws = |r: f64| if r < h { 15.0 / (PI * h.powi(6)) * (h - r).powi(3) } else { 0.0 };
    for u in [0.0, 0.1, 0.25, 0.5, 0.8, 0.97] {
        let d = u * h;
        // D: the density (spiky) kernel over the half-space, both integrals numerical.
        let dn = simpson(d, h, 400, |z| {
            let rho_max = (h * h - z * z).max(0.0).sqrt();
            simpson(0.0, rho_max, 4000, |q| ws((z * z + q * q).sqrt()) * 2.0 * PI * q)
        });
        assert!((dn - wall_d_exact(u)).abs() < 1e-8, "D({u}): {dn} vs {}", wall_d_exact(u));
        // A: spiky kernel over the plane at distance d (= -dD/dd).
        let an = simpson(0.0, (h * h - d * d).sqrt(), 4000, |q| ws((d * d + q * q).sqrt()) * 2.0 * PI * q);
        let ae = wall_a_exact(u, h);
        assert!((an - ae).abs() < 1e-8 * ae.max(1.0), "A({u}): {an} vs {ae}");
        // B: outer Simpson (4000 intervals) with the inner integral in closed form.
        let prim = |s: f64| -h.powi(6) / s - 3.0 * h.powi(4) * s + h * h * s.powi(3) - s.powi(5) / 5.0;
        let bn = h * h * c * 2.0 * PI * simpson(d, h, 4000, |z| {
            if z == 0.0 {
                h.powi(6)
            } else {
                z * (prim(h) - prim(z))
            }
        });
        assert!((bn - wall_b_exact(u)).abs() < 1e-9, "B({u}): {bn} vs {}", wall_b_exact(u));
    }
}

#[test]
fn wall_sample_interpolates() {
    let h = 0.04f32;
    let mut p = kernel_params(h);
    p.spacing = 0.0;
    let t = wall_table(&p);
    for i in [0usize, 1, 17, 62] {
        let d = h * i as f32 / 63.0;
        let s = wall_sample(&t, d, h);
        for c in 0..3 {
            assert!((s[c] - t[i][c]).abs() <= 1e-6 * t[i][c].abs().max(1.0), "node {i} col {c}");
        }
    }
    let d = h * 10.5 / 63.0;
    let s = wall_sample(&t, d, h);
    for c in 0..3 {
        let mid = 0.5 * (t[10][c] + t[11][c]);
        assert!((s[c] - mid).abs() <= 1e-5 * mid, "midpoint col {c}: {} vs {mid}", s[c]);
    }
    assert_eq!(wall_sample(&t, h, h), [0.0; 4]);
    assert_eq!(wall_sample(&t, 2.0 * h, h), [0.0; 4]);
    assert_eq!(wall_sample(&t, f32::NAN, h), [0.0; 4]);
    assert_eq!(wall_sample(&t, -0.01, h), t[0]);
    let near_h = wall_sample(&t, h * 0.99999, h);
    assert!(near_h.iter().all(|v| *v >= 0.0 && *v < 1e-3 * t[0][1]));
}

/// Density of the centre column's particles in layer `j` of a 15 x 6 x 15 lattice whose first
/// layer sits `offset * s` above the floor, with and without the wall term.
fn floor_density(offset: f32, layer: usize, walls: bool) -> f32 {
    let s = 0.02f32;
    let n = [15usize, 6, 15];
    // Side walls and ceiling are more than h away from every particle.
    let p = box_params([0.0, 0.0, 0.0], [0.5, 0.5, 0.5], s, 2.0, walls);
    let pos = lattice([0.1, offset * s, 0.1], n, s);
    let want = (7 + n[0] * (layer + n[1] * 7)) as u32;
    density_of(p, pos, want)
}

#[test]
fn wall_model_replaces_the_missing_lattice() {
    // Measured (s = 0.02, h = 2 s, first lattice layer at offset * s above the floor, density
    // from the spiky kernel):
    //   offset  layer 0 walls on / off   layer 1 walls on / off
    //   0.5     1000.0 / 886.5           1000.0 / 1000.0
    // Without walls layer 0 lacks the lattice layer within h below it (11 % of rho0). The wall
    // model is that missing lattice (planes at s/2 + k s behind the wall, smeared in-plane):
    // the in-plane smearing is what remains of the difference. The continuum of the same kernel
    // from the wall plane (spacing 0) overshoots by 6.5 %.
    let on0 = floor_density(0.5, 0, true);
    let off0 = floor_density(0.5, 0, false);
    let on1 = floor_density(0.5, 1, true);
    println!("first layer at s/2: layer 0 walls on {on0} off {off0}; layer 1 walls on {on1}");
    assert!((on0 - 1000.0).abs() < 2.0, "layer 0 at s/2 with walls: rho = {on0}");
    assert!((on1 - 1000.0).abs() < 2.0, "layer 1 at 3s/2 with walls: rho = {on1}");
    assert!(off0 < 900.0, "layer 0 without walls: rho = {off0}");
}
