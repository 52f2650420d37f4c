// Particle splatting of the fluid renderer by compute, straight from the simulation's position
// buffer (never copied to the host): one thread per particle walks the pixels of its sphere's
// screen footprint (the camera-facing square of 1.15 radii the raster version drew) and
// evaluates the sphere where the pixel's ray meets the sphere's billboard plane, which is what
// perspective-correct interpolation over that square gave. Per-pixel results go to u32
// storage buffers by atomics, so they do not depend on the order the threads run.
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;

const WG: u32 = @WG@u;
// Largest splat footprint per side, pixels (a sphere nearer than that is clipped to it).
const MAX_SPLAT: i32 = 1024;
const QUAD: f32 = 1.15;

fn particle_index(wid: vec3<u32>, lid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return (wid.y * nwg.x + wid.x) * WG + lid.x;
}

fn to_pixel(p: vec3<f32>) -> vec2<f32> {
    let clip = u.proj * vec4<f32>(p, 1.0);
    let ndc = clip.xy / clip.w;
    return vec2<f32>((ndc.x * 0.5 + 0.5) * u.size.x, (0.5 - ndc.y * 0.5) * u.size.y);
}

// Where the ray through the centre of pixel (x, y) meets the billboard plane of the sphere
// centred at c (view space), in radii from the centre.
fn disk_uv(c: vec3<f32>, x: i32, y: i32) -> vec2<f32> {
    let q = view_dir(vec2<f32>(f32(x), f32(y)) + vec2<f32>(0.5)) * (-c.z);
    return (q.xy - c.xy) / u.radius;
}

struct Footprint {
    lo: vec2<i32>,
    hi: vec2<i32>,
    ok: bool,
}

// The pixel rectangle the sphere's square covers, clipped to the image; not ok when the
// square's plane lies outside the near..far range (the rasteriser clipped the whole quad then).
fn footprint(c: vec3<f32>) -> Footprint {
    var f: Footprint;
    let cc = u.proj * vec4<f32>(c, 1.0);
    f.ok = cc.w > 0.0 && cc.z >= 0.0 && cc.z <= cc.w;
    if (!f.ok) {
        return f;
    }
    let r = u.radius * QUAD;
    let a = to_pixel(c + vec3<f32>(-r, r, 0.0));
    let b = to_pixel(c + vec3<f32>(r, -r, 0.0));
    let size = vec2<i32>(u.size);
    // Conservative bounds; the disk test per pixel decides coverage.
    f.lo = clamp(vec2<i32>(floor(min(a, b))), vec2<i32>(0), size);
    f.hi = clamp(vec2<i32>(ceil(max(a, b))), vec2<i32>(0), size);
    f.hi = min(f.hi, f.lo + vec2<i32>(MAX_SPLAT));
    f.ok = all(f.lo < f.hi);
    return f;
}

fn pixel_index(x: i32, y: i32) -> u32 {
    return u32(y) * u32(u.size.x) + u32(x);
}
