//! Stage 2, sort: a stable counting sort of the particles by cell key, then the reorder of the
//! particle data into sorted slots (docs/physics.md "Stages", 2).

use crate::gpu::types::SimParams;

/// The sort's outputs; every per-particle array is indexed by sorted slot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sorted {
    /// Particles per cell (`grid_dims[3]` entries).
    pub count: Vec<u32>,
    /// Exclusive prefix sum of `count`.
    pub offset: Vec<u32>,
    /// `perm[k]`: index (in the input order) of the particle at slot k.
    pub perm: Vec<u32>,
    pub pos_s: Vec<[f32; 4]>,
    pub vel_s: Vec<[f32; 4]>,
    pub id_s: Vec<u32>,
    pub key_s: Vec<u32>,
}

/// Sorts by key, ties by particle index ascending. `keys` must come from `cells` (each below
/// `grid_dims[3]`); `pos`, `vel`, `id` have one entry per key.
pub fn sort(p: &SimParams, keys: &[u32], pos: &[[f32; 4]], vel: &[[f32; 4]], id: &[u32]) -> Sorted {
    let ncell = p.grid_dims[3] as usize;
    let mut count = vec![0u32; ncell];
    for &k in keys {
        count[k as usize] += 1;
    }
    let mut offset = vec![0u32; ncell];
    let mut run = 0u32;
    for (o, &c) in offset.iter_mut().zip(&count) {
        *o = run;
        run += c;
    }
    let mut next = offset.clone();
    let mut perm = vec![0u32; keys.len()];
    for (i, &k) in keys.iter().enumerate() {
        let slot = &mut next[k as usize];
        perm[*slot as usize] = i as u32;
        *slot += 1;
    }
    let pos_s = perm.iter().map(|&i| pos[i as usize]).collect();
    let vel_s = perm.iter().map(|&i| vel[i as usize]).collect();
    let id_s = perm.iter().map(|&i| id[i as usize]).collect();
    let key_s = perm.iter().map(|&i| keys[i as usize]).collect();
    Sorted { count, offset, perm, pos_s, vel_s, id_s, key_s }
}
