// SPH kernels of Mueller, Charypar and Gross 2003 and the tabulated wall boundary
// (docs/physics.md). Needs `params` and `wall_table` bound by the including stage.
fn poly6(r2: f32) -> f32 {
    let h2 = params.h * params.h;
    if (r2 >= h2) {
        return 0.0;
    }
    let d = h2 - r2;
    return params.poly6 * d * d * d;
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

// (D, A, B) of the wall at distance d, linearly interpolated from the 64-entry table.
fn wall_sample(d_in: f32) -> vec3<f32> {
    let d = max(d_in, 0.0);
    if (d >= params.h) {
        return vec3<f32>(0.0);
    }
    let f = d / params.h * 63.0;
    let i0 = min(u32(floor(f)), 62u);
    let t = f - f32(i0);
    return mix(wall_table[i0].xyz, wall_table[i0 + 1u].xyz, t);
}

// Distance of x from wall w (0 x-min, 1 x-max, 2 y-min, ...) and that wall's inward normal.
fn wall_distance(x: vec3<f32>, w: u32) -> f32 {
    let a = w / 2u;
    if (w % 2u == 0u) {
        return x[a] - params.domain_min[a];
    }
    return params.domain_max[a] - x[a];
}

fn wall_normal(w: u32) -> vec3<f32> {
    var n = vec3<f32>(0.0);
    let a = w / 2u;
    if (w % 2u == 0u) {
        n[a] = 1.0;
    } else {
        n[a] = -1.0;
    }
    return n;
}
