// Obstacles (src/render/fluid/obstacles.rs): every obstacle's triangles, tessellated once at
// setup, rasterised with a depth buffer into a linear-RGB colour target and a linear eye-depth
// target (BG_DEPTH where none). The fluid's `shade` uses them as the opaque scene behind and
// inside the water (refracted, depth-tested against the fluid); the sphere passes' `resolve`
// depth-tests its spheres against them.
#import common/camera

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) depth: f32,
    @location(2) world: vec3<f32>,
}

// The pose of a moving obstacle at the rendered frame (the layout of `Solid`: rows of the
// world-to-local rotation, i.e. the columns of the local-to-world one, and the translation).
struct Pose {
    m0: vec4<f32>,
    m1: vec4<f32>,
    m2: vec4<f32>,
    trans: vec4<f32>,
    rest: array<vec4<f32>, 6>,
}

@group(0) @binding(1) var<uniform> poses: array<Pose, 64>;

// `solid`: the obstacle of a moving obstacle's vertex (given in its local frame), or
// 0xffffffff for a static one's (world space, drawn as given).
@vertex
fn vs(@location(0) local: vec3<f32>, @location(1) local_n: vec3<f32>, @location(2) solid: u32) -> VsOut {
    var pos = local;
    var normal = local_n;
    if (solid != 0xffffffffu) {
        let e = poses[solid];
        pos = e.m0.xyz * local.x + e.m1.xyz * local.y + e.m2.xyz * local.z + e.trans.xyz;
        normal = e.m0.xyz * local_n.x + e.m1.xyz * local_n.y + e.m2.xyz * local_n.z;
    }
    let v = camera.view * vec4<f32>(pos, 1.0);
    var o: VsOut;
    o.clip = camera.proj * v;
    o.normal = normal;
    o.depth = -v.z;
    o.world = pos;
    return o;
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @location(1) depth: vec4<f32>,
}

// Base colour of the obstacles: a light warm grey stone, linear RGB.
const OBSTACLE_ALBEDO: vec3<f32> = vec3<f32>(0.62, 0.58, 0.52);

@fragment
fn fs(i: VsOut, @builtin(front_facing) front: bool) -> FsOut {
    var n = normalize(i.normal);
    if (!front) {
        n = -n;
    }
    let l = normalize(camera.light_dir.xyz);
    let v = normalize(camera.eye.xyz - i.world);
    let diffuse = max(dot(n, l), 0.0);
    // Hemisphere ambient: more from the sky above than from the floor below.
    let ambient = mix(0.18, 0.32, 0.5 + 0.5 * n.y);
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 32.0) * 0.15;
    var o: FsOut;
    o.color = vec4<f32>(OBSTACLE_ALBEDO * (ambient + 0.75 * diffuse) + vec3<f32>(spec), 1.0);
    o.depth = vec4<f32>(i.depth, 0.0, 0.0, 1.0);
    return o;
}
