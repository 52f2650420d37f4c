// SPH kernels of Mueller, Charypar and Gross 2003 and the tabulated wall boundary
// (docs/physics.md).
#import common/params

@group(0) @binding(1) var<storage, read> wall_table: array<vec4<f32>, WALL_TABLE_LEN>;

fn poly6(r2: f32) -> f32 {
    let h2 = params.h * params.h;
    if (r2 >= h2) {
        return 0.0;
    }
    let d = h2 - r2;
    return params.poly6 * d * d * d;
}

// Spiky kernel W(r) = 15 / (pi h^6) (h - r)^3, the density kernel (its gradient is the pressure
// force's, so that force is the gradient of the internal energy).
fn spiky(r2: f32) -> f32 {
    let h2 = params.h * params.h;
    if (r2 >= h2) {
        return 0.0;
    }
    let d = params.h - sqrt(r2);
    return params.spiky_grad * (1.0 / 3.0) * d * d * d;
}

// |grad W_spiky| at distance r (the vector points along -r_ij).
fn spiky_grad_mag(r: f32) -> f32 {
    if (r >= params.h) {
        return 0.0;
    }
    let d = params.h - r;
    return params.spiky_grad * d * d;
}

fn visc_lap(r: f32) -> f32 {
    if (r >= params.h) {
        return 0.0;
    }
    return params.visc_lap * (params.h - r);
}

// (D, A, B, L) of the wall at distance d, linearly interpolated from the WALL_TABLE_LEN-entry table.
fn wall_sample(d_in: f32) -> vec4<f32> {
    let d = max(d_in, 0.0);
    if (d >= params.h) {
        return vec4<f32>(0.0);
    }
    let f = d / params.h * f32(WALL_TABLE_LEN - 1u);
    let i0 = min(u32(floor(f)), WALL_TABLE_LEN - 2u);
    let t = f - f32(i0);
    return mix(wall_table[i0], wall_table[i0 + 1u], t);
}

struct WallTerms {
    density: f32,
    push: vec3<f32>,
    normal: vec3<f32>,
    viscosity: f32,
}

// The six walls' combined contribution (twin: cpu::kernel::wall_terms). Per axis a,
// f_a = 1 - D(d_lo) - D(d_hi) is the kernel's share inside the domain along a; edges and
// corners scale each axis' terms by the other axes' f so no region is counted twice.
fn wall_terms(x: vec3<f32>) -> WallTerms {
    var f = vec3<f32>(0.0);
    var ga = vec3<f32>(0.0);
    var gb = vec3<f32>(0.0);
    var gl = vec3<f32>(0.0);
    for (var a = 0u; a < 3u; a++) {
        let lo = wall_sample(x[a] - params.domain_min[a]);
        let hi = wall_sample(params.domain_max[a] - x[a]);
        f[a] = (1.0 - lo.x) - hi.x;
        ga[a] = lo.y - hi.y;
        gb[a] = lo.z - hi.z;
        gl[a] = lo.w + hi.w;
    }
    let others = vec3<f32>(f.y * f.z, f.x * f.z, f.x * f.y);
    var w: WallTerms;
    w.density = 1.0 - (f.x * f.y) * f.z;
    w.push = ga * others;
    w.normal = gb * others;
    w.viscosity = (gl.x * others.x + gl.y * others.y) + gl.z * others.z;
    return w;
}
