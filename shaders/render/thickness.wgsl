// Fluid thickness pass (van der Laan et al. 2009, sec. 3.2) by compute splatting: every sphere
// adds the length of the view ray's chord through it (largest at the centre, zero at the rim),
// cut where an obstacle is in front of its back end (water behind an obstacle is hidden),
// otherwise with no depth test, scaled so that a filled lattice sums to roughly the fluid's thickness.
// The sums are fixed-point micrometres in u32 (`atomicAdd`; integer sums do not depend on the
// order, so the pass is deterministic; they wrap past 4294 m); `resolve` writes metres into the
// R32Float thickness image.
#import common/splat
#import common/fluid
#import common/obstacle_layer

@group(0) @binding(3) var<storage, read_write> thick_key: array<atomic<u32>>;
@group(0) @binding(4) var thick_out: texture_storage_2d<r32float, write>;

// Fixed-point units per metre of thickness.
const UNITS_PER_M: f32 = 1.0e6;

fn splat_pixel(i: u32, c: vec3<f32>, uv: vec2<f32>, r2: f32, p: u32) {
    let half = camera.radius * sqrt(1.0 - r2);
    var t = 2.0 * half * fluid.thickness_scale;
    // An obstacle in front of the chord's back end cuts it there: water behind it is hidden.
    let w = u32(camera.size.x);
    let o = obstacle_depth(vec2<i32>(i32(p % w), i32(p / w)));
    if (o < -c.z + half) {
        t = max(o - (-c.z - half), 0.0) * fluid.thickness_scale;
    }
    atomicAdd(&thick_key[p], u32(round(t * UNITS_PER_M)));
}

// Per pixel: the summed chords in metres.
@compute @workgroup_size(8, 8)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (!pixel_inside(gid)) {
        return;
    }
    let k = atomicLoad(&thick_key[pixel_of(gid)]);
    textureStore(thick_out, gid.xy, vec4<f32>(f32(k) / UNITS_PER_M, 0.0, 0.0, 1.0));
}
