// Full-screen passes of the fluid renderer: one triangle covering the target, inputs read
// texel by texel (no filtering). What t0..t4 hold is stated by each pass.
@group(0) @binding(1) var t0: texture_2d<f32>;
@group(0) @binding(2) var t1: texture_2d<f32>;
@group(0) @binding(3) var t2: texture_2d<f32>;
@group(0) @binding(4) var t3: texture_2d<f32>;
@group(0) @binding(5) var t4: texture_2d<f32>;

@vertex
fn vs_full(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    let x = f32((vi << 1u) & 2u);
    let y = f32(vi & 2u);
    return vec4<f32>(x * 2.0 - 1.0, y * 2.0 - 1.0, 0.0, 1.0);
}

fn clamp_px(p: vec2<i32>) -> vec2<i32> {
    return clamp(p, vec2<i32>(0), vec2<i32>(u.size) - vec2<i32>(1));
}

fn inside(p: vec2<i32>) -> bool {
    return all(p >= vec2<i32>(0)) && all(p < vec2<i32>(u.size));
}

fn load0(p: vec2<i32>) -> vec4<f32> { return textureLoad(t0, clamp_px(p), 0); }
fn load1(p: vec2<i32>) -> vec4<f32> { return textureLoad(t1, clamp_px(p), 0); }
fn load2(p: vec2<i32>) -> vec4<f32> { return textureLoad(t2, clamp_px(p), 0); }
fn load3(p: vec2<i32>) -> vec4<f32> { return textureLoad(t3, clamp_px(p), 0); }
fn load4(p: vec2<i32>) -> vec4<f32> { return textureLoad(t4, clamp_px(p), 0); }

// Depth at p from t0, background outside the image.
fn depth0(p: vec2<i32>) -> f32 {
    if (!inside(p)) {
        return BG_DEPTH;
    }
    return textureLoad(t0, p, 0).r;
}
