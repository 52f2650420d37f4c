// Fluid depth pass with anisotropic particles (Yu and Turk 2013): like render/depth, but every
// particle's ellipsoid (common/ellipsoid) writes the linear depth where the pixel's ray enters
// it, as inverted f32 bits by atomicMax (the nearest surface wins whatever the order).
#import common/ellipsoid

@group(0) @binding(3) var<storage, read_write> depth_key: array<atomic<u32>>;
@group(0) @binding(4) var depth_out: texture_storage_2d<r32float, write>;

fn ellipsoid_pixel(i: u32, t0: f32, t1: f32, p: u32) {
    atomicMax(&depth_key[p], ~bitcast<u32>(max(t0, 0.0)));
}

@compute @workgroup_size(8, 8)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (!pixel_inside(gid)) {
        return;
    }
    let k = atomicLoad(&depth_key[pixel_of(gid)]);
    var d = BG_DEPTH;
    if (k != 0u) {
        d = bitcast<f32>(~k);
    }
    textureStore(depth_out, gid.xy, vec4<f32>(d, 0.0, 0.0, 1.0));
}
