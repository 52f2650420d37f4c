//! Boundary particles: the solid beyond each domain wall sampled as layers of particles that
//! continue the fluid's lattice ("dummy" particles; the representation of Akinci et al. 2012
//! with the boundary filled to the kernel's support instead of one layer with corrected
//! volumes). Every boundary particle has the fluid particles' mass, so a fluid particle next to
//! a wall at rest sees exactly the neighbourhood of a particle inside the fluid: rest density,
//! no push. The same sampling extends to any solid (issue 10's obstacles and meshes): the
//! lattice points inside the solid within the support radius of its surface.

/// Per-face flag bits stored with each boundary particle (`w` of its velocity vector).
pub const FACE_BITS: [(&str, u32); 6] = [("x_min", 1), ("x_max", 2), ("y_min", 4), ("y_max", 8), ("z_min", 16), ("z_max", 32)];

/// Coordinates of the boundary lattice along one axis: `layers` points below `min` at
/// `min - (k + 1/2) s`, the fluid lattice inside at `min + (i + 1/2) s` (as many as the fluid
/// sampling puts there), and `layers` above `max` at `max + (k + 1/2) s`. Returns (coordinate,
/// -1 below / 0 inside / +1 above) in increasing order.
pub fn axis_coords(min: f32, max: f32, s: f32, layers: u32) -> Vec<(f32, i8)> {
    let inside = ((f64::from(max) - f64::from(min)) / f64::from(s) + 1e-4).floor().max(1.0) as u64;
    let mut v = Vec::with_capacity(inside as usize + 2 * layers as usize);
    for k in (0..layers).rev() {
        v.push(((f64::from(min) - (k as f64 + 0.5) * f64::from(s)) as f32, -1));
    }
    for i in 0..inside {
        v.push(((f64::from(min) + (i as f64 + 0.5) * f64::from(s)) as f32, 0));
    }
    for k in 0..layers {
        v.push(((f64::from(max) + (k as f64 + 0.5) * f64::from(s)) as f32, 1));
    }
    v
}

/// Number of boundary particles of a box (without allocating).
pub fn box_count(min: [f32; 3], max: [f32; 3], s: f32, layers: u32) -> u64 {
    let n: Vec<u64> = (0..3).map(|a| axis_coords(min[a], max[a], s, 0).len() as u64).collect();
    let l = 2 * layers as u64;
    (n[0] + l) * (n[1] + l) * (n[2] + l) - n[0] * n[1] * n[2]
}

/// The boundary particles of the domain box: every point of the product of the three axes'
/// coordinates that lies outside the box, x fastest, then z, then y (the fluid's order). Each
/// is `(position, faces)` with `faces` the OR of `FACE_BITS` of the walls it lies beyond.
pub fn box_particles(min: [f32; 3], max: [f32; 3], s: f32, layers: u32) -> Vec<([f32; 3], u32)> {
    let c: Vec<Vec<(f32, i8)>> = (0..3).map(|a| axis_coords(min[a], max[a], s, layers)).collect();
    let mut out = Vec::with_capacity(box_count(min, max, s, layers) as usize);
    for &(y, sy) in &c[1] {
        for &(z, sz) in &c[2] {
            for &(x, sx) in &c[0] {
                if sx == 0 && sy == 0 && sz == 0 {
                    continue;
                }
                let mut faces = 0;
                for (side, lo, hi) in [(sx, 1, 2), (sy, 4, 8), (sz, 16, 32)] {
                    faces |= match side {
                        -1 => lo,
                        1 => hi,
                        _ => 0,
                    };
                }
                out.push(([x, y, z], faces));
            }
        }
    }
    out
}

/// Layers needed so the solid reaches the support radius `h` beyond each wall: ceil(h / s).
pub fn layers_for(h: f32, s: f32) -> u32 {
    ((f64::from(h) / f64::from(s)) - 1e-6).ceil().max(1.0) as u32
}

/// Neighbours (self excluded, `r < h`) of a particle inside the cubic lattice of spacing `s`.
pub fn lattice_neighbours(h: f32, s: f32) -> u32 {
    let (hh, ss) = (f64::from(h), f64::from(s));
    if !(hh > 0.0 && ss > 0.0 && hh / ss < 1.0e3) {
        return 0;
    }
    let n = (hh / ss).ceil() as i64;
    let mut count = 0u32;
    for c in -n..=n {
        for b in -n..=n {
            for a in -n..=n {
                let r2 = ss * ss * (a * a + b * b + c * c) as f64;
                if r2 > 0.0 && r2 < hh * hh {
                    count += 1;
                }
            }
        }
    }
    count
}

/// The divergence solve's neighbour threshold: 20 of the 26 lattice neighbours at h = 2 s
/// (SPlisHSPlasH's rule), the same fraction of the lattice's count at other ratios.
pub fn divergence_neighbours(h: f32, s: f32) -> u32 {
    (lattice_neighbours(h, s) as u64 * 20 / 26) as u32
}
