// DFSPH stage `pressure`: the constant-density solve (Bender and Koschier 2017, Algorithm 3,
// relaxed Jacobi on the summed kappa; twin: src/cpu/dfsph/pressure.rs). Residual
// `r_i = rho_i / rho0 + dt D_i(v) - 1` under the iterate v = v* - dt a(k) (v* the nonpressure
// stage's prediction, in dfsph_v0), error `max(r_i, 0)`; warm start half of the last step's
// kappa where r_i(v*) > 0. `finish` writes the corrected velocity into vel_s (integrate's input),
// the sum into kappa and the pressure rho0 kappa into dens.
#import common/dfsph_solve

// The warm start (last step's kappa, gathered into this step's order by the factor stage).
@group(0) @binding(14) var<storage, read> dfsph_kw: array<f32>;
@group(0) @binding(15) var<storage, read_write> kappa: array<f32>;
@group(0) @binding(16) var<storage, read_write> vel_s: array<vec4<f32>>;
@group(0) @binding(17) var<storage, read_write> dens: array<vec2<f32>>;

// The walls' hydrostatic term in Adami's boundary pressure (`boundary`).
fn solve_gravity() -> vec3<f32> {
    return body_acceleration();
}

fn solve_eta() -> f32 {
    return params.max_density_error;
}

fn on_reset(run: bool) {
    if (run) {
        dfsph_stats.substeps += 1u;
    }
}

fn on_stop(it: u32, error: f32) {
    dfsph_stats.pressure_iterations += it;
    dfsph_stats.pressure_max = max(dfsph_stats.pressure_max, it);
    dfsph_stats.density_error = error;
}

fn density_residual(i: u32, start: bool) -> f32 {
    return dfsph_fa[i].x / params.rest_density + time_step() * density_rate(i, start).x - 1.0;
}

@compute @workgroup_size(WG)
fn init(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles) {
        return;
    }
    var k = 0.0;
    if (density_residual(i, true) > 0.0) {
        k = 0.5 * max(dfsph_kw[i], 0.0);
    }
    dfsph_k[i] = k;
}

@compute @workgroup_size(WG)
fn residual(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
            @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    var e = 0.0;
    if (i < params.num_particles) {
        let r = density_residual(i, false);
        e = max(r, 0.0);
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
    let k = dfsph_k[i];
    vel_s[i] = vec4<f32>(solve_update(i), 0.0);
    kappa[i] = k;
    dens[i] = vec2<f32>(dfsph_fa[i].x, params.rest_density * k);
}
