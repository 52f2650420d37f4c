//! Stage 5, surface normals and classes by the paper's eq. (4), volume variant:
//! `n_i = h^2 sum_{j != i} (m / rho_j) r_ij / max(r, 0.25 h)^3 W(r_ij) + walls sum_w B(d_w) n_w`,
//! class spray (2) without neighbours, surface (1) if `|n| > surface_threshold`, else interior (0).

use crate::cpu::kernel::{wall_terms, poly6};
use crate::cpu::{collect_flagged_with, for_each_neighbour, xyz, FLAG_NORMALS};
use crate::gpu::types::{SimParams, WALL_TABLE_LEN};

/// Class value stored in `normal[k].w` for interior particles.
pub const CLASS_INTERIOR: f32 = 0.0;
/// Class value for surface particles.
pub const CLASS_SURFACE: f32 = 1.0;
/// Class value for spray (no other particle within h).
pub const CLASS_SPRAY: f32 = 2.0;
/// The normal given to spray particles (the paper: larger than any real |n|).
pub const SPRAY_NORMAL: [f32; 3] = [0.0, -1.0e9, 0.0];

/// `(n.x, n.y, n.z, class)` per sorted slot (n dimensionless); a non-finite n becomes 0 (then
/// classified, so interior unless spray).
/// Per neighbour and component the term is `(m / rho_j) * r_ij / (rm * rm * rm) * W`,
/// `rm = max(r, 0.25 h)`; then `n = sum * (h * h)`, then `n += B * n_w` in wall order. The
/// finiteness check comes before the spray rule, as in `normals.wgsl`.
pub fn normals(
    p: &SimParams,
    table: &[[f32; 4]; WALL_TABLE_LEN],
    pos_s: &[[f32; 4]],
    dens: &[[f32; 2]],
    ranges: &[[u32; 2]],
) -> Vec<[f32; 4]> {
    normals_checked(p, table, pos_s, dens, ranges).0
}

/// `normals` plus its flag word (`FLAG_NORMALS` if any value was non-finite, else 0).
pub fn normals_checked(
    p: &SimParams,
    table: &[[f32; 4]; WALL_TABLE_LEN],
    pos_s: &[[f32; 4]],
    dens: &[[f32; 2]],
    ranges: &[[u32; 2]],
) -> (Vec<[f32; 4]>, u32) {
    collect_flagged_with(pos_s.len(), FLAG_NORMALS, |i| {
        let xi = xyz(pos_s[i]);
        let rmin = 0.25 * p.h;
        let mut acc = [0.0f32; 3];
        let mut others = 0u32;
        for_each_neighbour(p, pos_s, ranges, xi, |j, rij, r2| {
            if j == i {
                return;
            }
            others += 1;
            let rm = r2.sqrt().max(rmin);
            let vol = p.mass / dens[j][0];
            let (r3, w) = (rm * rm * rm, poly6(p, r2));
            for a in 0..3 {
                acc[a] += vol * rij[a] / r3 * w;
            }
        });
        let h2 = p.h * p.h;
        let mut n = [acc[0] * h2, acc[1] * h2, acc[2] * h2];
        if p.walls != 0 {
            let w = wall_terms(p, table, xi);
            for a in 0..3 {
                n[a] += w.normal[a];
            }
        }
        let finite = n.iter().all(|v| v.is_finite());
        if !finite {
            n = [0.0; 3];
        }
        let out = if others == 0 {
            [SPRAY_NORMAL[0], SPRAY_NORMAL[1], SPRAY_NORMAL[2], CLASS_SPRAY]
        } else {
            let mag = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let class = if mag > p.surface_threshold { CLASS_SURFACE } else { CLASS_INTERIOR };
            [n[0], n[1], n[2], class]
        };
        (out, finite)
    })
}
