// DFSPH stage `factor` (twin: src/cpu/dfsph/factor.rs): the cubic density
// rho_i = sum_j m W_ij + sum_b m W_ib (self included) and the factor
// alpha_i = 1 / (|sum_j V grad W_ij + sum_b V grad W_ib|^2 + sum_j |V grad W_ij|^2) (m^2), 0 below
// 1e-6 / h^2 (Bender and Koschier 2017, eq. 11). It also carries the warm starts through the
// sort (kappa and kappa_v gathered by `perm`, as the twin permutes them), writes (rho, rho0 kappa)
// into `dens` (the renderer's and the normals stage's), and stages the sorted velocities as the
// divergence solve's v0.
#import common/thread
#import common/dfsph

@group(0) @binding(3) var<storage, read> pos_s: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> dfsph_fa: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> dens: array<vec2<f32>>;
@group(0) @binding(6) var<storage, read_write> flags: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read> perm: array<u32>;
@group(0) @binding(8) var<storage, read> kappa: array<f32>;
@group(0) @binding(9) var<storage, read> kappa_v: array<f32>;
@group(0) @binding(10) var<storage, read_write> dfsph_kw: array<f32>;
@group(0) @binding(11) var<storage, read_write> dfsph_kvw: array<f32>;
@group(0) @binding(12) var<storage, read> vel_s: array<vec4<f32>>;
@group(0) @binding(13) var<storage, read_write> dfsph_v0: array<vec4<f32>>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles) {
        return;
    }
    let vol = params.mass / params.rest_density;
    let xi = pos_s[i].xyz;
    let ci = cell_coord(xi);
    let h2 = params.h * params.h;
    let reach = i32(params.cell_reach);
    var rho = 0.0;
    var gi = vec3<f32>(0.0);
    var sum2 = 0.0;
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = row_slots(ci, dy, dz);
            for (var j = r.x; j < r.y; j++) {
                let rij = xi - pos_s[j].xyz;
                let r2 = rij.x * rij.x + rij.y * rij.y + rij.z * rij.z;
                if (r2 >= h2) {
                    continue;
                }
                rho += params.mass * cubic_w(sqrt(r2));
                if (j == i) {
                    continue;
                }
                let g = grad_w(rij, r2);
                let gv = vec3<f32>(vol * g.x, vol * g.y, vol * g.z);
                gi += gv;
                sum2 += dot3(gv, gv);
            }
        }
    }
    var rb = 0.0;
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = bnd_row(ci, dy, dz);
            for (var b = r.x; b < r.y; b++) {
                let rib = xi - bnd_pos[b].xyz;
                let r2 = rib.x * rib.x + rib.y * rib.y + rib.z * rib.z;
                if (r2 >= h2) {
                    continue;
                }
                rb += params.mass * cubic_w(sqrt(r2));
                let g = grad_w(rib, r2);
                gi += vec3<f32>(vol * g.x, vol * g.y, vol * g.z);
            }
        }
    }
    rho += rb;
    let s = dot3(gi, gi) + sum2;
    var alpha = 0.0;
    if (s > 1.0e-6 / h2) {
        alpha = 1.0 / s;
    }
    let j = perm[i];
    let kw = kappa[j];
    dfsph_kw[i] = kw;
    dfsph_kvw[i] = kappa_v[j];
    dfsph_v0[i] = vel_s[i];
    if (!finite(rho) || !finite(alpha)) {
        atomicOr(&flags[0], FLAG_DENSITY);
        dfsph_fa[i] = vec2<f32>(params.rest_density, 0.0);
        dens[i] = vec2<f32>(params.rest_density, params.rest_density * kw);
        return;
    }
    dfsph_fa[i] = vec2<f32>(rho, alpha);
    dens[i] = vec2<f32>(rho, params.rest_density * kw);
}
