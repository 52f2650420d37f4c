// Stage 4, density and pressure: rho_i = sum_j m W_spiky(r_ij) (paper eq. 1 with phi = rho; the
// kernel whose gradient the pressure force uses), plus the wall continuum; p = max(0, k (rho - rho0)).
#import common/thread
#import common/kernel
#import common/neighbours

@group(0) @binding(3) var<storage, read> pos_s: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> dens: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> flags: array<atomic<u32>>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles) {
        return;
    }
    let xi = pos_s[i].xyz;
    let ci = cell_coord(xi);
    var rho = 0.0;
    let reach = i32(params.cell_reach);
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = row_slots(ci, dy, dz);
            for (var j = r.x; j < r.y; j++) {
                let d = xi - pos_s[j].xyz;
                rho += params.mass * spiky(dot(d, d));
            }
        }
    }
    if (params.walls != 0u) {
        rho += params.rest_density * wall_terms(xi).density;
    }
    let p = max(0.0, params.stiffness * (rho - params.rest_density));
    if (!finite(rho) || !finite(p)) {
        atomicOr(&flags[0], FLAG_DENSITY);
        dens[i] = vec2<f32>(params.rest_density, 0.0);
        return;
    }
    dens[i] = vec2<f32>(rho, p);
}
