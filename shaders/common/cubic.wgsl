// The cubic spline kernel of DFSPH (Monaghan 1992, support-radius form; twin: src/cpu/cubic.rs,
// the same f32 expressions). q = r / h; k = 8 / (pi h^3), l = 48 / (pi h^3) (params.cubic_k, cubic_l).
#import common/params

// W(r) (1/m^3).
fn cubic_w(r: f32) -> f32 {
    let q = r / params.h;
    if (q > 1.0) {
        return 0.0;
    }
    if (q <= 0.5) {
        let q2 = q * q;
        return params.cubic_k * (6.0 * q2 * q - 6.0 * q2 + 1.0);
    }
    let d = 1.0 - q;
    return params.cubic_k * (2.0 * d * d * d);
}

// The scalar g with grad W(x) = g x (1/m^5) at r = |x|; 0 at r = 0 and beyond h.
fn cubic_grad_factor(r: f32) -> f32 {
    let h = params.h;
    let q = r / h;
    if (r <= 1.0e-9 * h || q > 1.0) {
        return 0.0;
    }
    if (q <= 0.5) {
        return params.cubic_l * q * (3.0 * q - 2.0) / (r * h);
    }
    let d = 1.0 - q;
    return -params.cubic_l * d * d / (r * h);
}

// grad W(r_ij) given r_ij and r^2 (twin: cpu::dfsph::grad_w).
fn grad_w(rij: vec3<f32>, r2: f32) -> vec3<f32> {
    let g = cubic_grad_factor(sqrt(r2));
    return vec3<f32>(g * rij.x, g * rij.y, g * rij.z);
}

// a . b in the twin's order (x, then y, then z).
fn dot3(a: vec3<f32>, b: vec3<f32>) -> f32 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
