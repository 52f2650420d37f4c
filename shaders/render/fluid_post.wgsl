// Full-screen compute kernels of the fluid renderer: one thread per pixel in 8x8 workgroups,
// pixel centre = gid.xy + 0.5 (what @builtin(position).xy was for the fragment versions),
// inputs read texel by texel (no filtering), the result stored into `out_tex` (binding 6,
// declared by each pass with its format). What t0..t4 hold is stated by each pass.
@group(0) @binding(1) var t0: texture_2d<f32>;
@group(0) @binding(2) var t1: texture_2d<f32>;
@group(0) @binding(3) var t2: texture_2d<f32>;
@group(0) @binding(4) var t3: texture_2d<f32>;
@group(0) @binding(5) var t4: texture_2d<f32>;

// Whether a thread of the 8x8 grid is a pixel of the image (the grid rounds up).
fn in_image(gid: vec3<u32>) -> bool {
    return f32(gid.x) < u.size.x && f32(gid.y) < u.size.y;
}

fn pixel_centre(gid: vec3<u32>) -> vec2<f32> {
    return vec2<f32>(gid.xy) + vec2<f32>(0.5);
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
