//! CPU twin of the drain stage (`shaders/sim/drain.wgsl`): keeps, in order, the particles
//! outside every drain box.

use crate::scene::Drain;

/// Whether a particle at `p` is inside a drain (the WGSL `drained`).
pub fn drained(drains: &[Drain], p: [f32; 4]) -> bool {
    drains.iter().any(|d| d.contains([p[0], p[1], p[2]]))
}

/// Removes the drained particles from the parallel arrays; returns how many.
pub fn drain(drains: &[Drain], pos: &mut Vec<[f32; 4]>, vel: &mut Vec<[f32; 4]>, id: &mut Vec<u32>, kappa: &mut Vec<f32>, kappa_v: &mut Vec<f32>) -> u32 {
    let keep: Vec<bool> = pos.iter().map(|p| !drained(drains, *p)).collect();
    let n0 = pos.len();
    fn retain_t<T>(keep: &[bool], v: &mut Vec<T>) {
        let mut k = keep.iter();
        v.retain(|_| *k.next().unwrap_or(&true));
    }
    retain_t(&keep, pos);
    retain_t(&keep, vel);
    retain_t(&keep, id);
    if kappa.len() == n0 {
        retain_t(&keep, kappa);
        retain_t(&keep, kappa_v);
    }
    (n0 - pos.len()) as u32
}
