// DFSPH stage `divergence`: the divergence-free solve (Bender and Koschier 2017, Algorithm 2,
// relaxed Jacobi; twin: src/cpu/dfsph/divergence.rs). Source `src_i = max(0, dt D_i(v0))` for
// particles with at least div_neighbours neighbours (else 0), residual
// `r_i = src_i + (dt D_i(v) - dt D_i(v0))`, error `max(r_i, 0)` over those particles; warm start
// half of the last step's summed kappa_v where src_i > 0. v0 is the sorted velocity (the factor
// stage copies it into dfsph_v0); `finish` leaves the corrected velocity in dfsph_v and the sum
// in kappa_v.
#import common/dfsph_solve

// (dt D_i(v0), 1 if enough neighbours else 0).
@group(0) @binding(14) var<storage, read_write> dfsph_src: array<vec2<f32>>;
// The warm start (last step's kappa_v, gathered into this step's order by the factor stage).
@group(0) @binding(15) var<storage, read> dfsph_kvw: array<f32>;
@group(0) @binding(16) var<storage, read_write> kappa_v: array<f32>;

// The walls' hydrostatic term in Adami's boundary pressure (`boundary`).
fn solve_gravity() -> vec3<f32> {
    return vec3<f32>(0.0);
}

fn solve_eta() -> f32 {
    return params.max_divergence_error;
}

fn on_reset(run: bool) {}

fn on_stop(it: u32, error: f32) {
    dfsph_stats.divergence_iterations += it;
    dfsph_stats.divergence_max = max(dfsph_stats.divergence_max, it);
    dfsph_stats.divergence_error = error;
}

fn source(s: vec2<f32>) -> f32 {
    if (s.y > 0.5) {
        return max(s.x, 0.0);
    }
    return 0.0;
}

@compute @workgroup_size(WG)
fn init(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles) {
        return;
    }
    let d = density_rate(i, true);
    let s = vec2<f32>(time_step() * d.x, select(0.0, 1.0, u32(d.y) >= params.div_neighbours));
    dfsph_src[i] = s;
    var k = 0.0;
    if (source(s) > 0.0) {
        k = 0.5 * max(dfsph_kvw[i], 0.0);
    }
    dfsph_k[i] = k;
}

@compute @workgroup_size(WG)
fn residual(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
            @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    var e = 0.0;
    if (i < params.num_particles) {
        let s = dfsph_src[i];
        let d = time_step() * density_rate(i, false).x;
        let r = source(s) + (d - s.x);
        if (s.y > 0.5) {
            e = max(r, 0.0);
        }
        relax(i, r);
    }
    store_partial(e, wid, lid, nwg);
}

@compute @workgroup_size(WG)
fn finish(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
          @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles) {
        return;
    }
    dfsph_v[i] = vec4<f32>(solve_update(i), 0.0);
    kappa_v[i] = dfsph_k[i];
}
