//! CPU twin of the fluid passes' `anisotropy` stage (shaders/render/anisotropy.wgsl): Yu and
//! Turk 2013, "Reconstructing surfaces of particle-based fluids using anisotropic kernels".
//! Per particle: the Laplacian-smoothed centre x_i + lambda (x_w - x_i) (eq. 6), the weighted
//! covariance of the neighbours within r with w = 1 - (d / r)^3 (eqs. 9-11), its eigenvalues by
//! cyclic Jacobi sweeps (same rotations as the shader), clamped as in eq. 15 (k_r, k_n, N_eps)
//! and scaled to the volume of the sphere of radius R (the paper's k_s instead scales by the
//! covariance's size; at a flat surface that leaves disks of radius R that do not overlap).

use glam::{Mat3, Vec3};
use rayon::prelude::*;

/// Neighbour radius r in lattice spacings (the paper's r = 2h with h about 1.5 spacings).
pub const RADIUS_SPACINGS: f32 = 3.0;
/// Laplacian smoothing weight (paper: 0.9 to 1).
pub const LAMBDA: f32 = 0.9;
/// Largest ratio of the principal axes (paper: k_r = 4).
pub const K_R: f32 = 4.0;
/// Axis of a particle with N_eps or fewer neighbours, in R (paper: k_n = 0.5).
pub const K_N: f32 = 0.5;
/// Neighbour count above which a particle is anisotropic (paper: 25).
pub const N_EPS: u32 = 25;
/// Longest semi-axis, in R (bounds the splat footprint; not in the paper).
pub const MAX_SCALE: f32 = 2.5;
/// Jacobi sweeps (three rotations each).
pub const SWEEPS: usize = 6;

/// The stage's settings, as the shader's `Aniso` uniform holds them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnisoParams {
    /// Neighbour radius r, m.
    pub radius: f32,
    /// Sphere radius R of the isotropic splat, m.
    pub particle_radius: f32,
    pub lambda: f32,
    pub k_r: f32,
    pub k_n: f32,
    pub max_scale: f32,
    pub n_eps: u32,
}

impl AnisoParams {
    /// The paper's settings for a lattice of `spacing` (m) drawn with spheres of `particle_radius`.
    pub fn new(spacing: f32, particle_radius: f32) -> AnisoParams {
        let radius = RADIUS_SPACINGS * spacing;
        AnisoParams {
            radius,
            particle_radius,
            lambda: LAMBDA,
            k_r: K_R,
            k_n: K_N,
            max_scale: MAX_SCALE,
            n_eps: N_EPS,
        }
    }
}

/// One particle's ellipsoid, laid out like the shader's `ell_c` and `ell_m` entries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipsoid {
    /// Smoothed centre (m) and largest semi-axis (m).
    pub centre: [f32; 4],
    /// (m00, m01, m02, m11), (m12, m22, a1 a2 a3 / R^3, neighbours): points p with
    /// (p - c)^T M (p - c) <= 1, M in 1/m^2.
    pub m: [[f32; 4]; 2],
}

impl Ellipsoid {
    pub fn matrix(&self) -> Mat3 {
        let [a, b] = self.m;
        Mat3::from_cols(Vec3::new(a[0], a[1], a[2]), Vec3::new(a[1], a[3], b[0]), Vec3::new(a[2], b[0], b[1]))
    }

    /// Semi-axes, m, from the matrix's eigenvalues (largest first).
    pub fn axes(&self) -> [f32; 3] {
        let (ev, _) = eigen(self.matrix());
        let mut a = ev.map(|l| 1.0 / l.max(1e-30).sqrt());
        a.sort_by(|x, y| y.total_cmp(x));
        a
    }

    pub fn neighbours(&self) -> u32 {
        self.m[1][3] as u32
    }
}

/// The Jacobi rotation zeroing a's (p, q) entry, p < q (shader: `jacobi_rotation`).
fn jacobi_rotation(a: Mat3, p: usize, q: usize) -> Mat3 {
    let mut j = Mat3::IDENTITY;
    let apq = a.col(q)[p];
    if apq.abs() <= 1e-30 {
        return j;
    }
    let theta = (a.col(q)[q] - a.col(p)[p]) / (2.0 * apq);
    let mut t = 1.0 / (theta.abs() + (theta * theta + 1.0).sqrt());
    if theta < 0.0 {
        t = -t;
    }
    let c = 1.0 / (t * t + 1.0).sqrt();
    let s = t * c;
    j.col_mut(p)[p] = c;
    j.col_mut(q)[q] = c;
    j.col_mut(q)[p] = s;
    j.col_mut(p)[q] = -s;
    j
}

/// Eigenvalues (unsorted) and eigenvectors (columns) of a symmetric matrix by cyclic Jacobi.
pub fn eigen(mut a: Mat3) -> ([f32; 3], Mat3) {
    let mut v = Mat3::IDENTITY;
    for _ in 0..SWEEPS {
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let j = jacobi_rotation(a, p, q);
            a = j.transpose() * a * j;
            v *= j;
        }
    }
    ([a.x_axis.x, a.y_axis.y, a.z_axis.z], v)
}

/// Every particle's ellipsoid (`pos` xyz in m; w ignored), by a uniform grid of cell r.
pub fn ellipsoids(pos: &[[f32; 4]], p: &AnisoParams) -> Vec<Ellipsoid> {
    let r = p.radius;
    let key = |x: Vec3| ((x / r).floor().as_ivec3()).to_array();
    let mut grid: std::collections::HashMap<[i32; 3], Vec<u32>> = std::collections::HashMap::new();
    for (i, x) in pos.iter().enumerate() {
        grid.entry(key(Vec3::new(x[0], x[1], x[2]))).or_default().push(i as u32);
    }
    pos.par_iter()
        .enumerate()
        .map(|(i, x)| {
            let xi = Vec3::new(x[0], x[1], x[2]);
            let c = key(xi);
            let (mut sw, mut sd, mut sxx, mut sxy, mut nb) = (0.0f32, Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, 0u32);
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else { continue };
                        for &j in list {
                            let q = &pos[j as usize];
                            let e = Vec3::new(q[0], q[1], q[2]) - xi;
                            let d = e.length() / r;
                            if d >= 1.0 {
                                continue;
                            }
                            let w = 1.0 - d * d * d;
                            sw += w;
                            sd += w * e;
                            sxx += w * e * e;
                            sxy += w * Vec3::new(e.x * e.y, e.x * e.z, e.y * e.z);
                            if j as usize != i {
                                nb += 1;
                            }
                        }
                    }
                }
            }
            ellipsoid(xi, sw, sd, sxx, sxy, nb, p)
        })
        .collect()
}

/// The ellipsoid from one particle's weighted sums (relative to its position `xi`).
fn ellipsoid(xi: Vec3, sw: f32, sd: Vec3, sxx: Vec3, sxy: Vec3, nb: u32, p: &AnisoParams) -> Ellipsoid {
    let m = sd / sw;
    let dia = sxx / sw - m * m;
    let off = sxy / sw - Vec3::new(m.x * m.y, m.x * m.z, m.y * m.z);
    let centre = xi + p.lambda * m;
    let cov = Mat3::from_cols(Vec3::new(dia.x, off.x, off.y), Vec3::new(off.x, dia.y, off.z), Vec3::new(off.y, off.z, dia.z));
    let (ev, v) = eigen(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| ev[b].total_cmp(&ev[a]));
    let mut ax = Vec3::splat(p.k_n);
    if nb > p.n_eps {
        let s1 = ev[order[0]].max(0.0);
        let sig = Vec3::new(s1, ev[order[1]].max(s1 / p.k_r), ev[order[2]].max(s1 / p.k_r));
        ax = (sig / (sig.x * sig.y * sig.z).max(1e-30).powf(1.0 / 3.0)).clamp(Vec3::splat(1e-3), Vec3::splat(p.max_scale));
    }
    let rr = p.particle_radius;
    let inv = Vec3::ONE / (ax * ax * rr * rr);
    let e = order.map(|k| v.col(k));
    let mut mm = Mat3::ZERO;
    for k in 0..3 {
        mm += Mat3::from_cols(e[k] * e[k].x, e[k] * e[k].y, e[k] * e[k].z) * inv[k];
    }
    Ellipsoid {
        centre: [centre.x, centre.y, centre.z, ax.max_element() * rr],
        m: [[mm.x_axis.x, mm.x_axis.y, mm.x_axis.z, mm.y_axis.y], [mm.y_axis.z, mm.z_axis.z, ax.x * ax.y * ax.z, nb as f32]],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_diagonalises() {
        let a = Mat3::from_cols(Vec3::new(4.0, 1.0, 0.5), Vec3::new(1.0, 3.0, 0.2), Vec3::new(0.5, 0.2, 1.0));
        let (ev, v) = eigen(a);
        for (k, l) in ev.iter().enumerate() {
            let r = a * v.col(k) - *l * v.col(k);
            assert!(r.length() < 1e-5, "{r}");
        }
    }

    #[test]
    fn inside_a_lattice_the_ellipsoid_is_the_sphere_and_at_the_surface_it_flattens() {
        let s = 0.1;
        let mut pos = Vec::new();
        for z in 0..12 {
            for y in 0..12 {
                for x in 0..12 {
                    pos.push([x as f32 * s, y as f32 * s, z as f32 * s, 0.0]);
                }
            }
        }
        let p = AnisoParams::new(s, 0.5 * s);
        let e = ellipsoids(&pos, &p);
        let at = |x: usize, y: usize, z: usize| e[x + 12 * (y + 12 * z)];
        let inner = at(6, 6, 6);
        for a in inner.axes() {
            assert!((a / (0.5 * s) - 1.0).abs() < 1e-3, "{:?}", inner.axes());
        }
        // Top face: two long axes in the plane, a short one along y.
        let top = at(6, 11, 6);
        let ax = top.axes();
        assert!(ax[2] < 0.6 * ax[0], "{ax:?}");
        let m = top.matrix();
        assert!(m.y_axis.y > 2.0 * m.x_axis.x, "{m}");
        // The smoothed centre moves inward (down) at the surface.
        assert!(top.centre[1] < 11.0 * s - 0.2 * s);
    }
}
