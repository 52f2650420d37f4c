// Lit sphere impostors splatted by compute straight from the simulation's buffers, coloured by
// the paper's visualisations: eq. (6) abs(normalize(n)), Figure 7's surface classes, or
// 0.5 n + 0.5. Three kernels: `splat_depth` (per particle, nearest depth per pixel by an
// atomic max of inverted depth bits: a depth buffer whose result does not depend on the order
// the atomics land), `splat_index` (per particle, the smallest index among the particles at
// that depth), `resolve` (per pixel, lighting and sRGB encoding into packed RGBA8).
// Twin of `ViewUniform` in src/gpu/types.rs (keep in sync).
struct View {
    proj: mat4x4<f32>,
    view: mat4x4<f32>,
    eye: vec4<f32>,
    light_dir: vec4<f32>,
    sky_top: vec4<f32>,
    sky_bottom: vec4<f32>,
    particle_radius: f32,
    mode: u32,
    proj_scale_y: f32,
    aspect: f32,
    width: u32,
    height: u32,
    near: f32,
    num_particles: u32,
}

const WG: u32 = @WG@u;
// Largest splat footprint per side, pixels (a sphere nearer than that is clipped to it).
const MAX_SPLAT: i32 = 1024;
// The quad of the raster version was 1.15 radii wide; the disk test makes the extra a margin.
const QUAD: f32 = 1.15;

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> normal: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> depth_key: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> index_key: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> color: array<u32>;

fn particle_color(n: vec4<f32>) -> vec3<f32> {
    if (view.mode == 1u) {
        if (n.w > 1.5) {
            return vec3<f32>(0.85, 0.1, 0.1);   // spray: red
        }
        if (n.w > 0.5) {
            return vec3<f32>(0.1, 0.3, 1.0);    // surface: blue
        }
        return vec3<f32>(1.0, 0.8, 0.1);        // interior: yellow
    }
    let len = length(n.xyz);
    var d = vec3<f32>(0.0, 0.0, 0.0);
    if (len > 0.0) {
        d = n.xyz / len;
    }
    if (view.mode == 2u) {
        return 0.5 * d + vec3<f32>(0.5);
    }
    return abs(d);
}

// View-space ray through the centre of pixel (x, y), scaled to z = -1 (y down in pixels).
fn view_dir(x: i32, y: i32) -> vec3<f32> {
    let tan_half = 0.5 * view.proj_scale_y;
    let ndc = vec2<f32>((f32(x) + 0.5) / f32(view.width) * 2.0 - 1.0, 1.0 - (f32(y) + 0.5) / f32(view.height) * 2.0);
    return vec3<f32>(ndc.x * view.aspect * tan_half, ndc.y * tan_half, -1.0);
}

// Where the pixel's ray meets the sphere's billboard plane, in radii from the centre.
fn disk_uv(c: vec3<f32>, x: i32, y: i32) -> vec2<f32> {
    let q = view_dir(x, y) * (-c.z);
    return (q.xy - c.xy) / view.particle_radius;
}

fn to_pixel(p: vec3<f32>) -> vec2<f32> {
    let clip = view.proj * vec4<f32>(p, 1.0);
    let ndc = clip.xy / clip.w;
    return vec2<f32>((ndc.x * 0.5 + 0.5) * f32(view.width), (0.5 - ndc.y * 0.5) * f32(view.height));
}

struct Footprint {
    lo: vec2<i32>,
    hi: vec2<i32>,
    ok: bool,
}

fn footprint(c: vec3<f32>) -> Footprint {
    var f: Footprint;
    f.ok = c.z < -view.near;
    if (!f.ok) {
        return f;
    }
    let r = view.particle_radius * QUAD;
    let a = to_pixel(c + vec3<f32>(-r, r, 0.0));
    let b = to_pixel(c + vec3<f32>(r, -r, 0.0));
    let size = vec2<i32>(i32(view.width), i32(view.height));
    f.lo = clamp(vec2<i32>(floor(min(a, b))), vec2<i32>(0), size);
    f.hi = clamp(vec2<i32>(ceil(max(a, b))), vec2<i32>(0), size);
    f.hi = min(f.hi, f.lo + vec2<i32>(MAX_SPLAT));
    f.ok = all(f.lo < f.hi);
    return f;
}

fn inverted_depth(c: vec3<f32>, uv: vec2<f32>, r2: f32) -> u32 {
    let p = c + vec3<f32>(uv, sqrt(1.0 - r2)) * view.particle_radius;
    return ~bitcast<u32>(max(-p.z, 0.0));
}

fn particle_index(wid: vec3<u32>, lid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return (wid.y * nwg.x + wid.x) * WG + lid.x;
}

@compute @workgroup_size(WG)
fn splat_depth(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
               @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = particle_index(wid, lid, nwg);
    if (i >= view.num_particles) {
        return;
    }
    let c = (view.view * vec4<f32>(pos[i].xyz, 1.0)).xyz;
    let f = footprint(c);
    if (!f.ok) {
        return;
    }
    for (var y = f.lo.y; y < f.hi.y; y++) {
        for (var x = f.lo.x; x < f.hi.x; x++) {
            let uv = disk_uv(c, x, y);
            let r2 = dot(uv, uv);
            if (r2 <= 1.0) {
                atomicMax(&depth_key[u32(y) * view.width + u32(x)], inverted_depth(c, uv, r2));
            }
        }
    }
}

@compute @workgroup_size(WG)
fn splat_index(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
               @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = particle_index(wid, lid, nwg);
    if (i >= view.num_particles) {
        return;
    }
    let c = (view.view * vec4<f32>(pos[i].xyz, 1.0)).xyz;
    let f = footprint(c);
    if (!f.ok) {
        return;
    }
    for (var y = f.lo.y; y < f.hi.y; y++) {
        for (var x = f.lo.x; x < f.hi.x; x++) {
            let uv = disk_uv(c, x, y);
            let r2 = dot(uv, uv);
            if (r2 <= 1.0) {
                let p = u32(y) * view.width + u32(x);
                if (atomicLoad(&depth_key[p]) == inverted_depth(c, uv, r2)) {
                    atomicMax(&index_key[p], ~i);
                }
            }
        }
    }
}

@compute @workgroup_size(8, 8)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x >= view.width || gid.y >= view.height) {
        return;
    }
    let p = gid.y * view.width + gid.x;
    let k = atomicLoad(&index_key[p]);
    var c = view.sky_top.xyz;
    if (k != 0u) {
        let i = ~k;
        let center = (view.view * vec4<f32>(pos[i].xyz, 1.0)).xyz;
        let uv = disk_uv(center, i32(gid.x), i32(gid.y));
        let n_view = vec3<f32>(uv, sqrt(max(1.0 - dot(uv, uv), 0.0)));
        let l = normalize((view.view * vec4<f32>(view.light_dir.xyz, 0.0)).xyz);
        let diffuse = max(dot(n_view, l), 0.0);
        let h = normalize(l + vec3<f32>(0.0, 0.0, 1.0));
        let spec = pow(max(dot(n_view, h), 0.0), 48.0);
        c = particle_color(normal[i]) * (0.3 + 0.7 * diffuse) + vec3<f32>(0.25 * spec);
    }
    color[p] = pack4x8unorm(vec4<f32>(srgb(c.x), srgb(c.y), srgb(c.z), 1.0));
}
