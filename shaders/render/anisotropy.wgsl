// The `anisotropy` stage of the fluid passes (Yu and Turk 2013, "Reconstructing surfaces of
// particle-based fluids using anisotropic kernels", sec. 3-4): per particle a Laplacian-smoothed
// centre (eq. 6) and an ellipsoid from the weighted PCA of its neighbours (eqs. 7-15), read
// straight from the simulation's `pos` buffer. The renderer builds its own neighbour grid over
// `pos` (the simulation's sorted copies are not current on every backend nor for loaded caches):
// `count` (cell counts by atomicAdd), `scan` (one workgroup, serial chunks, exclusive offsets),
// `scatter`, then `order` sorts each cell's list by particle index, so the neighbour sums run in
// a fixed order whatever order the atomics landed in. `ellipsoids` then writes, per particle,
// `ell_c` = (centre, largest semi-axis) and `ell_m` = the ellipsoid matrix M (points p with
// (p - c)^T M (p - c) <= 1) as (m00, m01, m02, m11), (m12, m22, a1 a2 a3 / R^3, neighbours).
// Twin: src/cpu/anisotropy.rs.
#import common/thread

struct Aniso {
    // Grid origin (xyz) and cell edge (w, = radius), m.
    origin: vec4<f32>,
    // Cells per axis and in all.
    dims: vec4<u32>,
    // Neighbour radius r, m.
    radius: f32,
    // Sphere radius R of the isotropic splat, m.
    particle_radius: f32,
    // Laplacian smoothing weight.
    lambda: f32,
    // Largest ratio of the principal axes.
    k_r: f32,
    // Axis of a particle with few neighbours, in R.
    k_n: f32,
    // Longest axis, in R.
    max_scale: f32,
    // Neighbour count above which a particle is anisotropic.
    n_eps: u32,
    num_particles: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    _pad3: u32,
}

@group(0) @binding(0) var<uniform> aniso: Aniso;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> an_key: array<u32>;
@group(0) @binding(3) var<storage, read_write> an_count: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> an_start: array<u32>;
@group(0) @binding(5) var<storage, read_write> an_cursor: array<atomic<u32>>;
@group(0) @binding(6) var<storage, read_write> an_list: array<u32>;
@group(0) @binding(7) var<storage, read_write> ell_c: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> ell_m: array<vec4<f32>>;

fn an_cell(x: vec3<f32>) -> vec3<i32> {
    let d = vec3<i32>(aniso.dims.xyz);
    let c = vec3<i32>(floor((x - aniso.origin.xyz) / aniso.origin.w));
    return clamp(c, vec3<i32>(0), d - vec3<i32>(1));
}

fn an_cell_key(c: vec3<i32>) -> u32 {
    return u32(c.x) + aniso.dims.x * (u32(c.y) + aniso.dims.y * u32(c.z));
}

@compute @workgroup_size(WG)
fn count(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
         @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= aniso.num_particles) {
        return;
    }
    let k = an_cell_key(an_cell(pos[i].xyz));
    an_key[i] = k;
    atomicAdd(&an_count[k], 1u);
}

var<workgroup> chunk_sum: array<u32, WG>;

// One workgroup: thread t sums cells [t * chunk, (t + 1) * chunk), thread 0 scans the WG
// totals, then every thread writes its chunk's exclusive offsets.
@compute @workgroup_size(WG)
fn scan(@builtin(local_invocation_id) lid: vec3<u32>) {
    let total = aniso.dims.w;
    let chunk = (total + WG - 1u) / WG;
    let lo = min(lid.x * chunk, total);
    let hi = min(lo + chunk, total);
    var s = 0u;
    for (var c = lo; c < hi; c++) {
        s += atomicLoad(&an_count[c]);
    }
    chunk_sum[lid.x] = s;
    workgroupBarrier();
    if (lid.x == 0u) {
        var acc = 0u;
        for (var t = 0u; t < WG; t++) {
            let v = chunk_sum[t];
            chunk_sum[t] = acc;
            acc += v;
        }
    }
    workgroupBarrier();
    var off = chunk_sum[lid.x];
    for (var c = lo; c < hi; c++) {
        an_start[c] = off;
        off += atomicLoad(&an_count[c]);
    }
}

@compute @workgroup_size(WG)
fn scatter(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
           @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= aniso.num_particles) {
        return;
    }
    let k = an_key[i];
    an_list[an_start[k] + atomicAdd(&an_cursor[k], 1u)] = i;
}

// Per cell: insertion sort of its particle indices, ascending.
@compute @workgroup_size(WG)
fn order(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
         @builtin(num_workgroups) nwg: vec3<u32>) {
    let c = thread_index(wid, lid, nwg);
    if (c >= aniso.dims.w) {
        return;
    }
    let lo = an_start[c];
    let hi = lo + atomicLoad(&an_count[c]);
    for (var a = lo + 1u; a < hi; a++) {
        let v = an_list[a];
        var b = a;
        while (b > lo && an_list[b - 1u] > v) {
            an_list[b] = an_list[b - 1u];
            b--;
        }
        an_list[b] = v;
    }
}

// The Jacobi rotation of a symmetric matrix zeroing its (p, q) entry (p < q); returns J.
fn outer(a: vec3<f32>, b: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(a * b.x, a * b.y, a * b.z);
}

fn jacobi_rotation(a: mat3x3<f32>, p: u32, q: u32) -> mat3x3<f32> {
    var j = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    let apq = a[q][p];
    if (abs(apq) <= 1e-30) {
        return j;
    }
    let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
    var t = 1.0 / (abs(theta) + sqrt(theta * theta + 1.0));
    if (theta < 0.0) {
        t = -t;
    }
    let c = 1.0 / sqrt(t * t + 1.0);
    let s = t * c;
    j[p][p] = c;
    j[q][q] = c;
    j[q][p] = s;
    j[p][q] = -s;
    return j;
}

@compute @workgroup_size(WG)
fn ellipsoids(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
              @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= aniso.num_particles) {
        return;
    }
    let xi = pos[i].xyz;
    let r = aniso.radius;
    let ci = an_cell(xi);
    let d = vec3<i32>(aniso.dims.xyz);
    // Sums of w, w (xj - xi) and w (xj - xi)(xj - xi)^T over j with |xj - xi| < r, self included.
    var sw = 0.0;
    var sd = vec3<f32>(0.0);
    var sxx = vec3<f32>(0.0);
    var sxy = vec3<f32>(0.0);
    var nb = 0u;
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            for (var dx = -1; dx <= 1; dx++) {
                let cc = ci + vec3<i32>(dx, dy, dz);
                if (any(cc < vec3<i32>(0)) || any(cc >= d)) {
                    continue;
                }
                let k = an_cell_key(cc);
                let lo = an_start[k];
                let hi = lo + atomicLoad(&an_count[k]);
                for (var s = lo; s < hi; s++) {
                    let j = an_list[s];
                    let e = pos[j].xyz - xi;
                    let q = length(e) / r;
                    if (q >= 1.0) {
                        continue;
                    }
                    // Paper eq. (11): w = 1 - (|e| / r)^3.
                    let w = 1.0 - q * q * q;
                    sw += w;
                    sd += w * e;
                    sxx += w * e * e;
                    sxy += w * vec3<f32>(e.x * e.y, e.x * e.z, e.y * e.z);
                    if (j != i) {
                        nb++;
                    }
                }
            }
        }
    }
    // Weighted mean (eq. 10) and covariance (eq. 9), relative to xi.
    let m = sd / sw;
    let dia = sxx / sw - m * m;
    let off = sxy / sw - vec3<f32>(m.x * m.y, m.x * m.z, m.y * m.z);
    // Smoothed centre (eq. 6).
    let centre = xi + aniso.lambda * m;
    var a = mat3x3<f32>(vec3<f32>(dia.x, off.x, off.y), vec3<f32>(off.x, dia.y, off.z), vec3<f32>(off.y, off.z, dia.z));
    var v = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    for (var sweep = 0; sweep < 6; sweep++) {
        for (var pq = 0u; pq < 3u; pq++) {
            let p = select(0u, 1u, pq == 2u);
            let q = select(pq + 1u, 2u, pq == 2u);
            let j = jacobi_rotation(a, p, q);
            a = transpose(j) * a * j;
            v = v * j;
        }
    }
    // Eigenvalues, largest first, with their vectors.
    var ev = vec3<f32>(a[0][0], a[1][1], a[2][2]);
    var e0 = v[0];
    var e1 = v[1];
    var e2 = v[2];
    if (ev.y > ev.x) { ev = ev.yxz; let t = e0; e0 = e1; e1 = t; }
    if (ev.z > ev.x) { ev = ev.zyx; let t = e0; e0 = e2; e2 = t; }
    if (ev.z > ev.y) { ev = ev.xzy; let t = e1; e1 = e2; e2 = t; }
    // Clamped axes (eq. 15), in R: a particle with N_eps or fewer neighbours is a sphere of k_n R.
    var ax = vec3<f32>(aniso.k_n);
    if (nb > aniso.n_eps) {
        let s1 = max(ev.x, 0.0);
        let sig = vec3<f32>(s1, max(ev.y, s1 / aniso.k_r), max(ev.z, s1 / aniso.k_r));
        // Axes proportional to the clamped eigenvalues, with the sphere's volume.
        ax = clamp(sig / pow(max(sig.x * sig.y * sig.z, 1e-30), 1.0 / 3.0), vec3<f32>(1e-3), vec3<f32>(aniso.max_scale));
    }
    let rr = aniso.particle_radius;
    let inv = 1.0 / (ax * ax * rr * rr);
    let mm = inv.x * outer(e0, e0) + inv.y * outer(e1, e1) + inv.z * outer(e2, e2);
    ell_c[i] = vec4<f32>(centre, max(ax.x, max(ax.y, ax.z)) * rr);
    ell_m[2u * i] = vec4<f32>(mm[0][0], mm[0][1], mm[0][2], mm[1][1]);
    ell_m[2u * i + 1u] = vec4<f32>(mm[1][2], mm[2][2], ax.x * ax.y * ax.z, f32(nb));
}
