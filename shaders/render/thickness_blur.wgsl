// Separable Gaussian blur of the thickness splats (van der Laan et al. 2009, sec. 3.2).
// t0: thickness.
fn blur(p: vec2<i32>, dir: vec2<i32>) -> f32 {
    let r = i32(clamp(u.blur_px, 1.0, u.max_filter_px));
    let sigma = max(f32(r) * 0.5, 0.5);
    var sum = 0.0;
    var wsum = 0.0;
    for (var i = -r; i <= r; i++) {
        let w = exp(-f32(i * i) / (2.0 * sigma * sigma));
        var v = 0.0;
        let q = p + dir * i;
        if (inside(q)) {
            v = textureLoad(t0, q, 0).r;
        }
        sum += w * v;
        wsum += w;
    }
    return sum / wsum;
}

@fragment
fn fs_h(@builtin(position) fc: vec4<f32>) -> @location(0) vec4<f32> {
    return vec4<f32>(blur(vec2<i32>(fc.xy), vec2<i32>(1, 0)), 0.0, 0.0, 1.0);
}

@fragment
fn fs_v(@builtin(position) fc: vec4<f32>) -> @location(0) vec4<f32> {
    return vec4<f32>(blur(vec2<i32>(fc.xy), vec2<i32>(0, 1)), 0.0, 0.0, 1.0);
}
