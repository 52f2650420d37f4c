// Fluid thickness pass with anisotropic particles (Yu and Turk 2013): like render/thickness,
// but every ellipsoid (common/ellipsoid) adds the length of the view ray's path through it,
// scaled by the lattice volume over the ellipsoid's volume, as fixed-point micrometres by
// atomicAdd (integer sums: deterministic).
#import common/ellipsoid
#import common/fluid
#import common/obstacle_layer

@group(0) @binding(3) var<storage, read_write> thick_key: array<atomic<u32>>;
@group(0) @binding(4) var thick_out: texture_storage_2d<r32float, write>;

const UNITS_PER_M: f32 = 1.0e6;

fn ellipsoid_pixel(i: u32, t0: f32, t1: f32, p: u32) {
    // The ray's direction has z = -1, so its length per unit of t is |d|; the splat does not
    // keep d, so recompute it from the pixel.
    let px = vec2<f32>(f32(p % u32(camera.size.x)), f32(p / u32(camera.size.x))) + vec2<f32>(0.5);
    // An obstacle in front of the path's back end cuts it there (render/thickness).
    let o = obstacle_depth(vec2<i32>(px));
    let len = (select(t1, max(o, t0), o < t1) - t0) * length(view_dir(px));
    // thickness_scale = spacing^3 / (4/3 pi R^3); the ellipsoid's volume is that times a1 a2 a3.
    let t = len * fluid.thickness_scale / ell_m[2u * i + 1u].z;
    atomicAdd(&thick_key[p], u32(round(t * UNITS_PER_M)));
}

@compute @workgroup_size(8, 8)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (!pixel_inside(gid)) {
        return;
    }
    let k = atomicLoad(&thick_key[pixel_of(gid)]);
    textureStore(thick_out, gid.xy, vec4<f32>(f32(k) / UNITS_PER_M, 0.0, 0.0, 1.0));
}
