// Shared by the screen-space fluid passes (van der Laan, Green, Sainz 2009, "Screen Space Fluid
// Rendering with Curvature Flow"). Twin of `FluidUniform` in src/gpu/types.rs (keep in sync).
struct Fluid {
    proj: mat4x4<f32>,
    view: mat4x4<f32>,
    inv_view: mat4x4<f32>,
    eye: vec4<f32>,
    light_dir: vec4<f32>,
    domain_min: vec4<f32>,
    domain_max: vec4<f32>,
    absorption: vec4<f32>,
    size: vec2<f32>,
    tan_half: f32,
    aspect: f32,
    radius: f32,
    thickness_scale: f32,
    depth_range: f32,
    max_filter_px: f32,
    filter_scale: f32,
    curvature_dt: f32,
    view_lo: f32,
    view_hi: f32,
    thick_ref: f32,
    blur_px: f32,
    mode: u32,
    num_particles: u32,
}

@group(0) @binding(0) var<uniform> u: Fluid;

// Linear depth of pixels no particle covers ("far"); mirrored by `BACKGROUND_DEPTH` in Rust.
const BG_DEPTH: f32 = 1.0e6;

fn is_fluid(d: f32) -> bool {
    return d < 0.5 * BG_DEPTH;
}

// View-space direction through a pixel position (x right, y down, pixel centres at +0.5),
// scaled so that its z is -1: the view position at linear depth d is view_dir(px) * d.
fn view_dir(px: vec2<f32>) -> vec3<f32> {
    let ndc = vec2<f32>(px.x / u.size.x * 2.0 - 1.0, 1.0 - px.y / u.size.y * 2.0);
    return vec3<f32>(ndc.x * u.aspect * u.tan_half, ndc.y * u.tan_half, -1.0);
}

fn to_world_dir(v: vec3<f32>) -> vec3<f32> {
    return (u.inv_view * vec4<f32>(v, 0.0)).xyz;
}

// Pixels per metre at linear depth d.
fn px_per_m(d: f32) -> f32 {
    return u.size.y / (2.0 * u.tan_half * max(d, 1e-6));
}

// Filter radius in pixels: the projected particle radius times filter_scale, capped.
fn filter_radius_px(d: f32) -> i32 {
    return i32(clamp(u.filter_scale * u.radius * px_per_m(d), 1.0, u.max_filter_px));
}

// Procedural environment: ground below the horizon, a horizon-to-zenith gradient and a sun.
fn sky(dir: vec3<f32>) -> vec3<f32> {
    let l = normalize(u.light_dir.xyz);
    let y = dir.y;
    var c = mix(vec3<f32>(0.78, 0.84, 0.92), vec3<f32>(0.22, 0.42, 0.78), clamp(y, 0.0, 1.0));
    if (y < 0.0) {
        c = mix(vec3<f32>(0.62, 0.64, 0.66), vec3<f32>(0.28, 0.27, 0.26), clamp(-y * 4.0, 0.0, 1.0));
    }
    let s = max(dot(dir, l), 0.0);
    return c + vec3<f32>(1.0, 0.9, 0.7) * (pow(s, 900.0) * 12.0 + pow(s, 12.0) * 0.15);
}
