// Stage motion (src/sim/motion.rs; twin src/cpu/motion.rs), first after the controller in a
// substep of a scene with moving obstacles: `pose` evaluates each kinematic body's pose at the
// substep's start and its velocity at the substep's middle (the boundary's), and writes its
// solid's pose at the substep's end (integrate's projection); `place` moves every boundary
// particle of a body to its world position and velocity v + w x r. The boundary is then binned
// again by the fluid's cells, sort and ranges kernels bound to the boundary's buffers.
#import common/thread
#import common/params
#import common/bodies

@group(0) @binding(1) var<uniform> body_cfg: BodyCfg;
@group(0) @binding(2) var<storage, read_write> bodies: array<Body>;
@group(0) @binding(3) var<storage, read> body_keys: array<BodyKey>;
@group(0) @binding(4) var<storage, read_write> solids: array<Solid>;
@group(0) @binding(5) var<storage, read> bnd_local: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> bnd_owner: array<u32>;
@group(0) @binding(7) var<storage, read_write> bnd_world: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> bnd_wvel: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> step_args: array<u32>;

struct Placed {
    x: vec3<f32>,
    q: vec4<f32>,
}

// The last key at or before time t (the first key before it).
fn key_at(b: Body, t: f32) -> u32 {
    var k = b.info.y;
    for (var j = 1u; j < b.info.z; j++) {
        if (body_keys[b.info.y + j].t.x <= t) {
            k = b.info.y + j;
        }
    }
    return k;
}

// The keyframed pose at time t (s): held before the first and after the last key, else the
// translation interpolated linearly and the rotation by slerp (rot(u seg) q_k).
fn key_pose(b: Body, t: f32) -> Placed {
    let first = b.info.y;
    let count = b.info.z;
    let k = key_at(b, t);
    let a = body_keys[k];
    if (t <= a.t.x || k + 1u >= first + count) {
        return Placed(a.x.xyz, a.q);
    }
    let n = body_keys[k + 1u];
    let u = (t - a.t.x) * a.t.y;
    let x = vec3<f32>(a.x.x + (n.x.x - a.x.x) * u, a.x.y + (n.x.y - a.x.y) * u, a.x.z + (n.x.z - a.x.z) * u);
    let s = vec3<f32>(a.seg.x * u, a.seg.y * u, a.seg.z * u);
    return Placed(x, quat_normalize(quat_mul(quat_from_vec(s), a.q)));
}

// The keyframed velocities at time t: the segment's (zero before the first key and after the last).
fn key_velocity(b: Body, t: f32) -> Mat {
    let first = b.info.y;
    let count = b.info.z;
    let k = key_at(b, t);
    let a = body_keys[k];
    if (t < a.t.x || k + 1u >= first + count) {
        return Mat(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    }
    let n = body_keys[k + 1u];
    let inv = a.t.y;
    let v = vec3<f32>((n.x.x - a.x.x) * inv, (n.x.y - a.x.y) * inv, (n.x.z - a.x.z) * inv);
    return Mat(v, vec3<f32>(a.seg.x * inv, a.seg.y * inv, a.seg.z * inv), vec3<f32>(0.0));
}

// The pose at time tau (s into the frame).
fn pose_at(b: Body, tau: f32) -> Placed {
    if (b.info.x == MODE_SINE) {
        let s = sin(b.clock.y + b.sine.w * tau);
        return Placed(vec3<f32>(b.x0.x + b.sine.x * s, b.x0.y + b.sine.y * s, b.x0.z + b.sine.z * s), b.q0);
    }
    if (b.info.x == MODE_HINGE) {
        // Turned by the angle vector sine * s about the hinge line through the pivot.
        let s = sin(b.clock.y + b.sine.w * tau);
        let qr = quat_from_vec(vec3<f32>(b.sine.x * s, b.sine.y * s, b.sine.z * s));
        let d = vec3<f32>(b.x0.x - b.pivot.x, b.x0.y - b.pivot.y, b.x0.z - b.pivot.z);
        let r = mat_mul(quat_mat(qr), d);
        return Placed(vec3<f32>(b.pivot.x + r.x, b.pivot.y + r.y, b.pivot.z + r.z), quat_normalize(quat_mul(qr, b.q0)));
    }
    return key_pose(b, b.clock.x + tau);
}

fn substep_runs() -> bool {
    return step_args[3u * SLOT_PARTICLES] != 0u;
}

@compute @workgroup_size(WG)
fn pose(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= body_cfg.num_bodies || !substep_runs()) {
        return;
    }
    var b = bodies[i];
    if (b.info.x == MODE_DYNAMIC) {
        return;
    }
    let dt = step_state.dt;
    let tau0 = step_state.t_frame - dt;
    let tm = tau0 + 0.5 * dt;
    let p0 = pose_at(b, tau0);
    var v = vec3<f32>(0.0);
    var w = vec3<f32>(0.0);
    if (b.info.x == MODE_SINE) {
        let c = b.sine.w * cos(b.clock.y + b.sine.w * tm);
        v = vec3<f32>(b.sine.x * c, b.sine.y * c, b.sine.z * c);
    } else if (b.info.x == MODE_HINGE) {
        // w = the angle vector's rate; the origin's velocity w x (x_mid - pivot).
        let c = b.sine.w * cos(b.clock.y + b.sine.w * tm);
        w = vec3<f32>(b.sine.x * c, b.sine.y * c, b.sine.z * c);
        let pm = pose_at(b, tm);
        v = cross3(w, vec3<f32>(pm.x.x - b.pivot.x, pm.x.y - b.pivot.y, pm.x.z - b.pivot.z));
    } else {
        let kv = key_velocity(b, b.clock.x + tm);
        v = kv.c0;
        w = kv.c1;
    }
    b.x = vec4<f32>(p0.x, 0.0);
    b.q = p0.q;
    b.v = vec4<f32>(v, 0.0);
    b.w = vec4<f32>(w, 0.0);
    bodies[i] = b;
    let p1 = pose_at(b, step_state.t_frame);
    let m = quat_mat(p1.q);
    let s = b.info.w;
    solids[s].m0 = vec4<f32>(m.c0, 0.0);
    solids[s].m1 = vec4<f32>(m.c1, 0.0);
    solids[s].m2 = vec4<f32>(m.c2, 0.0);
    solids[s].trans = vec4<f32>(p1.x, 0.0);
    solids[s].vel = vec4<f32>(v, 0.0);
    solids[s].omega = vec4<f32>(w, 0.0);
}

@compute @workgroup_size(WG)
fn place(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
         @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= body_cfg.num_boundary || !substep_runs()) {
        return;
    }
    let o = bnd_owner[i];
    let l = bnd_local[i];
    if (o == NO_BODY) {
        bnd_world[i] = l;
        bnd_wvel[i] = vec4<f32>(0.0);
        return;
    }
    let b = bodies[o];
    let r = mat_mul(quat_mat(b.q), l.xyz);
    let wr = cross3(b.w.xyz, r);
    bnd_world[i] = vec4<f32>(b.x.x + r.x, b.x.y + r.y, b.x.z + r.z, l.w);
    bnd_wvel[i] = vec4<f32>(b.v.x + wr.x, b.v.y + wr.y, b.v.z + wr.z, 0.0);
}
