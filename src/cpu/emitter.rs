//! CPU twin of the emitter stage (`shaders/sim/emitter.wgsl`): appends each layer's particles,
//! point by point, with the same f32 sums.

use crate::sim::emitter::EmitLayer;

/// Appends the particles of `layers` (whose slots must continue from `pos.len()`), with zero
/// DFSPH warm starts.
pub fn emit(layers: &[EmitLayer], points: &[[f32; 4]], pos: &mut Vec<[f32; 4]>, vel: &mut Vec<[f32; 4]>, id: &mut Vec<u32>, kappa: &mut Vec<f32>, kappa_v: &mut Vec<f32>) {
    for l in layers {
        debug_assert_eq!(l.slots[0] as usize, pos.len());
        for q in 0..l.slots[3] {
            let p = points[(l.slots[2] + q) as usize];
            pos.push([l.origin[0] + p[0], l.origin[1] + p[1], l.origin[2] + p[2], 1.0]);
            vel.push([l.vel[0], l.vel[1], l.vel[2], 0.0]);
            id.push(l.slots[1] + q);
            kappa.push(0.0);
            kappa_v.push(0.0);
        }
    }
}
