// Ellipsoid splatting for the anisotropic fluid passes (Yu and Turk 2013): like common/splat,
// one thread per particle walks the screen footprint of its ellipsoid (the `anisotropy`
// stage's `ell_c`, `ell_m`, see shaders/render/anisotropy.wgsl), here the square bounding the
// sphere of its largest semi-axis, and intersects each pixel's view ray with the ellipsoid
// exactly. The includer defines `ellipsoid_pixel(i, t0, t1, p)`, called for every pixel p whose
// ray enters the ellipsoid at linear depth t0 and leaves at t1 (view rays have z = -1).
#import common/thread
#import common/camera

@group(0) @binding(1) var<storage, read> ell_c: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> ell_m: array<vec4<f32>>;

const MAX_SPLAT: i32 = 1024;
const QUAD: f32 = 1.15;

// Whether a thread of a per-pixel (8x8) grid is a pixel of the image, and that pixel's index.
fn pixel_inside(gid: vec3<u32>) -> bool {
    return f32(gid.x) < camera.size.x && f32(gid.y) < camera.size.y;
}

fn pixel_of(gid: vec3<u32>) -> u32 {
    return gid.y * u32(camera.size.x) + gid.x;
}

// The world-space matrix of ellipsoid i turned into view space: V M V^T.
fn view_matrix(i: u32) -> mat3x3<f32> {
    let a = ell_m[2u * i];
    let b = ell_m[2u * i + 1u];
    let m = mat3x3<f32>(vec3<f32>(a.x, a.y, a.z), vec3<f32>(a.y, a.w, b.x), vec3<f32>(a.z, b.x, b.y));
    let v = mat3x3<f32>(camera.view[0].xyz, camera.view[1].xyz, camera.view[2].xyz);
    return v * m * transpose(v);
}

fn splat_ellipsoid(i: u32) {
    let e = ell_c[i];
    let c = (camera.view * vec4<f32>(e.xyz, 1.0)).xyz;
    let cc = camera.proj * vec4<f32>(c, 1.0);
    if (!(cc.w > 0.0 && cc.z >= 0.0 && cc.z <= cc.w)) {
        return;
    }
    let r = e.w * QUAD;
    let pa = to_pixel(c + vec3<f32>(-r, r, 0.0));
    let pb = to_pixel(c + vec3<f32>(r, -r, 0.0));
    let size = vec2<i32>(camera.size);
    let lo = clamp(vec2<i32>(floor(min(pa, pb))), vec2<i32>(0), size);
    let hi = min(clamp(vec2<i32>(ceil(max(pa, pb))), vec2<i32>(0), size), lo + vec2<i32>(MAX_SPLAT));
    let m = view_matrix(i);
    let mc = m * c;
    for (var y = lo.y; y < hi.y; y++) {
        for (var x = lo.x; x < hi.x; x++) {
            let d = view_dir(vec2<f32>(f32(x), f32(y)) + vec2<f32>(0.5));
            // (t d - c)^T M (t d - c) = 1 around tm, the ray's M-nearest point to the centre:
            // with w = tm d - c, (t - tm)^2 a = 1 - w^T M w (no cancellation of large terms).
            let qa = dot(d, m * d);
            let tm = dot(d, mc) / qa;
            let w = tm * d - c;
            let h2 = (1.0 - dot(w, m * w)) / qa;
            if (h2 >= 0.0 && qa > 0.0) {
                let h = sqrt(h2);
                let t0 = tm - h;
                let t1 = tm + h;
                ellipsoid_pixel(i, t0, t1, u32(y) * u32(camera.size.x) + u32(x));
            }
        }
    }
}

@compute @workgroup_size(WG)
fn splat(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
         @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i < camera.num_particles) {
        splat_ellipsoid(i);
    }
}
