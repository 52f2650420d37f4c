// DFSPH stage `nonpressure` (twin: src/cpu/dfsph/nonpressure.rs): viscosity, surface tension and
// gravity into the predicted velocity v* = (v + eps x) + dt a (Bender and Koschier 2017,
// Algorithm 1). Viscosity: SPlisHSPlasH's 2(d + 2) = 10 form,
// a_v = 10 nu (sum_j (m / rho_j) (v_ij . x_ij) / (r^2 + 0.01 h^2) grad W_ij
//   + sum_b beta V (v_i - v_b) . x_ib / (r^2 + 0.01 h^2) grad W_ib), the boundary sum over no-slip faces
//   with Morris et al. 1997's factor beta at the domain walls (morris_beta);
// XSPH (Monaghan 1989) x = sum_j (m / rho_j) (v_j - v_i) W_ij; Akinci et al. 2013 surface tension
// from the normals n_i = h sum_j (m / rho_j) grad W_ij (entry `st_normals`, dispatched first):
// a_st = -gamma sum_j 2 rho0 / (rho_i + rho_j) (m C(r) x_ij / r + (n_i - n_j)).
// Input: the divergence solve's velocities (dfsph_v); output: v* into dfsph_v0 (the pressure
// solve's start) and a zero acceleration (DFSPH's pressure is implicit: the controller's force
// floor is gravity alone, as in the twin).
#import common/thread
#import common/dfsph

@group(0) @binding(3) var<storage, read> pos_s: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> dfsph_fa: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read> dfsph_v: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> dfsph_stn: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> dfsph_v0: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> accel: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> flags: array<atomic<u32>>;

@compute @workgroup_size(WG)
fn st_normals(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
              @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles) {
        return;
    }
    let xi = pos_s[i].xyz;
    let ci = cell_coord(xi);
    let h2 = params.h * params.h;
    let reach = i32(params.cell_reach);
    var n = vec3<f32>(0.0);
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = row_slots(ci, dy, dz);
            for (var j = r.x; j < r.y; j++) {
                if (j == i) {
                    continue;
                }
                let rij = xi - pos_s[j].xyz;
                let r2 = rij.x * rij.x + rij.y * rij.y + rij.z * rij.z;
                if (r2 < h2) {
                    let g = grad_w(rij, r2);
                    let c = params.mass / dfsph_fa[j].x;
                    n += vec3<f32>(c * g.x, c * g.y, c * g.z);
                }
            }
        }
    }
    dfsph_stn[i] = vec4<f32>(params.h * n.x, params.h * n.y, params.h * n.z, 0.0);
}

// Akinci's cohesion kernel C(r) (1/m^3); c32 = 32 / (pi h^3).
fn cohesion(c32: f32, r: f32) -> f32 {
    let q = r / params.h;
    if (q > 1.0 || q <= 0.0) {
        return 0.0;
    }
    let d = 1.0 - q;
    let t = d * d * d * (q * q * q);
    if (q > 0.5) {
        return c32 * t;
    }
    return c32 * (2.0 * t - 1.0 / 64.0);
}

// Largest Morris factor (twin: cpu::dfsph::nonpressure::MORRIS_BETA_MAX; keep in sync).
const MORRIS_BETA_MAX: f32 = 4.0;

// Morris, Fox and Zhu 1997's no-slip factor (twin: cpu::dfsph::nonpressure::morris_beta): the
// boundary particle enters at the velocity that continues the fluid's profile through the wall,
// v_i - v_b' = beta (v_i - v_w), beta = min(MORRIS_BETA_MAX, 1 + d_b / d_i), over the particle's
// no-slip domain-wall faces (bits 1..32; the largest ratio); obstacles keep beta = 1.
fn morris_beta(xi: vec3<f32>, xb: vec4<f32>) -> f32 {
    let faces = u32(xb.w) & params.no_slip & 63u;
    var ratio = 0.0;
    for (var a = 0u; a < 3u; a++) {
        if ((faces & (1u << (2u * a))) != 0u) {
            ratio = max(ratio, (params.domain_min[a] - xb[a]) / max(xi[a] - params.domain_min[a], 1e-6));
        }
        if ((faces & (2u << (2u * a))) != 0u) {
            ratio = max(ratio, (xb[a] - params.domain_max[a]) / max(params.domain_max[a] - xi[a], 1e-6));
        }
    }
    return min(1.0 + ratio, MORRIS_BETA_MAX);
}

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles) {
        return;
    }
    let vol = params.mass / params.rest_density;
    let eps = 0.01 * (params.h * params.h);
    let akinci = params.st_model == ST_AKINCI;
    let c32 = 4.0 * params.cubic_k;
    let dt = time_step();
    let xi = pos_s[i].xyz;
    let vi = dfsph_v[i].xyz;
    let rho_i = dfsph_fa[i].x;
    var ni = vec3<f32>(0.0);
    if (akinci) {
        ni = dfsph_stn[i].xyz;
    }
    let ci = cell_coord(xi);
    let h2 = params.h * params.h;
    let reach = i32(params.cell_reach);
    var av = vec3<f32>(0.0);
    var ast = vec3<f32>(0.0);
    var ax = vec3<f32>(0.0);
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = row_slots(ci, dy, dz);
            for (var j = r.x; j < r.y; j++) {
                if (j == i) {
                    continue;
                }
                let rij = xi - pos_s[j].xyz;
                let r2 = rij.x * rij.x + rij.y * rij.y + rij.z * rij.z;
                if (r2 >= h2) {
                    continue;
                }
                let vj = dfsph_v[j].xyz;
                let g = grad_w(rij, r2);
                let rho_j = dfsph_fa[j].x;
                let wx = (params.mass / rho_j) * cubic_w(sqrt(r2));
                ax += vec3<f32>(wx * (vj.x - vi.x), wx * (vj.y - vi.y), wx * (vj.z - vi.z));
                let c = (params.mass / rho_j) * dot3(vi - vj, rij) / (r2 + eps);
                av += vec3<f32>(c * g.x, c * g.y, c * g.z);
                if (akinci) {
                    let rr = sqrt(r2);
                    let k = 2.0 * params.rest_density / (rho_i + rho_j);
                    var coh = 0.0;
                    if (rr > 0.0) {
                        coh = params.mass * cohesion(c32, rr) / rr;
                    }
                    let nj = dfsph_stn[j].xyz;
                    ast += vec3<f32>(k * (coh * rij.x + (ni.x - nj.x)), k * (coh * rij.y + (ni.y - nj.y)), k * (coh * rij.z + (ni.z - nj.z)));
                }
            }
        }
    }
    var ab = vec3<f32>(0.0);
    if (params.no_slip != 0u) {
        for (var dz = -reach; dz <= reach; dz++) {
            for (var dy = -reach; dy <= reach; dy++) {
                let r = bnd_row(ci, dy, dz);
                for (var b = r.x; b < r.y; b++) {
                    let rib = xi - bnd_pos[b].xyz;
                    let r2 = rib.x * rib.x + rib.y * rib.y + rib.z * rib.z;
                    if (r2 >= h2 || (u32(bnd_pos[b].w) & params.no_slip) == 0u) {
                        continue;
                    }
                    let g = grad_w(rib, r2);
                    let beta = morris_beta(xi, bnd_pos[b]);
                    let c = beta * vol * dot3(vi - bnd_vel[b].xyz, rib) / (r2 + eps);
                    ab += vec3<f32>(c * g.x, c * g.y, c * g.z);
                }
            }
        }
    }
    var out = vec3<f32>(0.0);
    let body = body_acceleration();
    for (var a = 0u; a < 3u; a++) {
        let acc = 10.0 * params.viscosity * (av[a] + ab[a]) - params.surface_tension * ast[a] + body[a];
        out[a] = (vi[a] + params.xsph * ax[a]) + dt * acc;
    }
    accel[i] = vec4<f32>(0.0);
    if (!finite3(out)) {
        atomicOr(&flags[0], FLAG_FORCES);
        dfsph_v0[i] = vec4<f32>(vi, 0.0);
        return;
    }
    dfsph_v0[i] = vec4<f32>(out, 0.0);
}
