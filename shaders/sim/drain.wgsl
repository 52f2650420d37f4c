// Drain stage (issue 10): removes the particles inside any `[[drain]]` box at a frame's end by a
// stable compaction without atomics. `mark` writes keep flags over the whole capacity (into
// `keys`, free between steps), sim/scan turns them into an exclusive prefix sum (into `perm`),
// `scatter` moves every survivor to its rank in the scratch copies (positions, velocities, ids
// into the sorted copies, the DFSPH warm starts into the gathered ones; the host copies them
// back), and `finish` writes the new count. CPU twin: cpu::drain::drain.
#import common/thread
#import common/params

// A box, m (w unused). Twin of `DrainBox` in src/sim/drain.rs.
struct DrainBox {
    lo: vec4<f32>,
    hi: vec4<f32>,
}

// Twin of `DrainCfg` in src/sim/drain.rs.
struct DrainCfg {
    num_drains: u32,
    capacity: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(1) var<uniform> drain_cfg: DrainCfg;
@group(0) @binding(2) var<storage, read> drain_boxes: array<DrainBox>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> ids: array<u32>;
@group(0) @binding(6) var<storage, read> kappa: array<f32>;
@group(0) @binding(7) var<storage, read> kappa_v: array<f32>;
// Keep flags and their exclusive prefix sum.
@group(0) @binding(8) var<storage, read_write> keys: array<u32>;
@group(0) @binding(9) var<storage, read_write> perm: array<u32>;
@group(0) @binding(10) var<storage, read_write> pos_s: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read_write> vel_s: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read_write> ids_s: array<u32>;
@group(0) @binding(13) var<storage, read_write> dfsph_kw: array<f32>;
@group(0) @binding(14) var<storage, read_write> dfsph_kvw: array<f32>;
// x: the live count after the drain.
@group(0) @binding(15) var<storage, read_write> drain_count: array<u32>;

fn drained(p: vec3<f32>) -> bool {
    for (var d = 0u; d < drain_cfg.num_drains; d++) {
        let b = drain_boxes[d];
        if (all(p >= b.lo.xyz) && all(p <= b.hi.xyz)) {
            return true;
        }
    }
    return false;
}

@compute @workgroup_size(WG)
fn mark(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= drain_cfg.capacity) {
        return;
    }
    var keep = 0u;
    if (i < params.num_particles && !drained(pos[i].xyz)) {
        keep = 1u;
    }
    keys[i] = keep;
}

@compute @workgroup_size(WG)
fn scatter(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
           @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles || keys[i] == 0u) {
        return;
    }
    let s = perm[i];
    pos_s[s] = pos[i];
    vel_s[s] = vel[i];
    ids_s[s] = ids[i];
    dfsph_kw[s] = kappa[i];
    dfsph_kvw[s] = kappa_v[i];
}

@compute @workgroup_size(1)
fn finish() {
    let c = drain_cfg.capacity;
    drain_count[0] = perm[c - 1u] + keys[c - 1u];
}
