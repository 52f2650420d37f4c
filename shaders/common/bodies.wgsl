// Moving obstacles (src/sim/motion.rs; twin src/cpu/motion.rs, the same operations in the same
// order): each is a body with a pose (position of its local origin, unit quaternion) at the
// substep's start and velocities over the substep, moved by a sine, a hinge's sine, keyframes, or by the
// fluid (dynamic, sim/rigid).

#import common/solid

// Twin of `BodyGpu` in src/gpu/types.rs (layout checked by tests/shaders.rs).
struct Body {
    x: vec4<f32>,
    q: vec4<f32>,
    v: vec4<f32>,
    w: vec4<f32>,
    x0: vec4<f32>,
    q0: vec4<f32>,
    sine: vec4<f32>,
    clock: vec4<f32>,
    inv_mass: vec4<f32>,
    half: vec4<f32>,
    pivot: vec4<f32>,
    info: vec4<u32>,
    range: vec4<u32>,
}

// Twin of `BodyKeyGpu`.
struct BodyKey {
    t: vec4<f32>,
    x: vec4<f32>,
    q: vec4<f32>,
    seg: vec4<f32>,
}

// Twin of `BodyCfg`.
struct BodyCfg {
    num_bodies: u32,
    num_boundary: u32,
    dynamic: u32,
    _pad0: u32,
    restitution: f32,
    friction: f32,
    _pad1: f32,
    _pad2: f32,
}

const MODE_SINE: u32 = 1u;
const MODE_KEYS: u32 = 2u;
const MODE_DYNAMIC: u32 = 3u;
const MODE_HINGE: u32 = 4u;
const NO_BODY: u32 = 0xffffffffu;

fn quat_mul(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
        a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
        a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
        a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
    );
}

fn quat_normalize(q: vec4<f32>) -> vec4<f32> {
    let l = sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    return vec4<f32>(q.x / l, q.y / l, q.z / l, q.w / l);
}

// The rotation by the vector s (a unit axis times an angle, rad).
fn quat_from_vec(s: vec3<f32>) -> vec4<f32> {
    let th = sqrt(s.x * s.x + s.y * s.y + s.z * s.z);
    if (!(th > 0.0)) {
        return vec4<f32>(0.0, 0.0, 0.0, 1.0);
    }
    let h = 0.5 * th;
    let k = sin(h) / th;
    return vec4<f32>(s.x * k, s.y * k, s.z * k, cos(h));
}

// The rotation matrix of a unit quaternion, as three columns.
struct Mat {
    c0: vec3<f32>,
    c1: vec3<f32>,
    c2: vec3<f32>,
}

fn quat_mat(q: vec4<f32>) -> Mat {
    let xx = q.x * q.x;
    let yy = q.y * q.y;
    let zz = q.z * q.z;
    let xy = q.x * q.y;
    let xz = q.x * q.z;
    let yz = q.y * q.z;
    let wx = q.w * q.x;
    let wy = q.w * q.y;
    let wz = q.w * q.z;
    return Mat(
        vec3<f32>(1.0 - 2.0 * (yy + zz), 2.0 * (xy + wz), 2.0 * (xz - wy)),
        vec3<f32>(2.0 * (xy - wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz + wx)),
        vec3<f32>(2.0 * (xz + wy), 2.0 * (yz - wx), 1.0 - 2.0 * (xx + yy)),
    );
}

fn mat_mul(m: Mat, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        m.c0.x * v.x + m.c1.x * v.y + m.c2.x * v.z,
        m.c0.y * v.x + m.c1.y * v.y + m.c2.y * v.z,
        m.c0.z * v.x + m.c1.z * v.y + m.c2.z * v.z,
    );
}

fn cross3(a: vec3<f32>, b: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

// R diag(d) R^T v for the rotation m (a world inverse inertia applied to v: sim/rigid, sim/contact).
fn world_diag(m: Mat, d: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    let l = vec3<f32>(m.c0.x * v.x + m.c0.y * v.y + m.c0.z * v.z, m.c1.x * v.x + m.c1.y * v.y + m.c1.z * v.z, m.c2.x * v.x + m.c2.y * v.y + m.c2.z * v.z);
    return mat_mul(m, vec3<f32>(d.x * l.x, d.y * l.y, d.z * l.z));
}
