// Stage rigid (src/sim/rigid.rs; twin src/cpu/rigid.rs, the same operations in the same order):
// the two-way coupling of dynamic bodies (Akinci et al. 2012), after the pressure solves. One
// workgroup per body: each thread sums, over its share of the body's boundary particles (b =
// start + t, start + t + RIGID_WG, ...), the reaction of the solves' pressure on b,
// F_b = sum_i m (kappa_i + kappa_v_i) V grad W(x_i - x_b), its part along the normals of the
// faces fluid reaches b through (surface_normal_part), and its torque about the centre;
// a tree reduction in workgroup memory sums the threads' (no atomics); thread 0 then integrates
// the body (semi-implicit Euler with gravity, the quaternion normalised), resolves its contact
// with the domain walls, and writes its pose for the next substep and its solid's pose.
#import common/params
#import common/cubic
#import common/neighbours
#import common/bodies

const RIGID_WG: u32 = 64u;

@group(0) @binding(1) var<uniform> body_cfg: BodyCfg;
@group(0) @binding(3) var<storage, read_write> bodies: array<Body>;
@group(0) @binding(4) var<storage, read_write> solids: array<Solid>;
@group(0) @binding(5) var<storage, read> bnd_world: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> pos_s: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> kappa: array<f32>;
@group(0) @binding(8) var<storage, read> kappa_v: array<f32>;
@group(0) @binding(9) var<storage, read> step_args: array<u32>;

var<workgroup> tile_f: array<vec3<f32>, RIGID_WG>;
var<workgroup> tile_t: array<vec3<f32>, RIGID_WG>;

// The fluid's force on a boundary particle at xb (N).
fn particle_force(xb: vec3<f32>) -> vec3<f32> {
    let vol = params.mass / params.rest_density;
    let h2 = params.h * params.h;
    let ci = cell_coord(xb);
    let reach = i32(params.cell_reach);
    var f = vec3<f32>(0.0);
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = row_slots(ci, dy, dz);
            for (var j = r.x; j < r.y; j++) {
                let rbj = xb - pos_s[j].xyz;
                let r2 = rbj.x * rbj.x + rbj.y * rbj.y + rbj.z * rbj.z;
                if (r2 < h2) {
                    let g = grad_w(rbj, r2);
                    let c = params.mass * (kappa[j] + kappa_v[j]) * vol;
                    f = vec3<f32>(f.x - c * g.x, f.y - c * g.y, f.z - c * g.z);
                }
            }
        }
    }
    return f;
}

// Twin of cpu::rigid::surface_normal_part: the part of f along the normals of the body's faces
// that fluid reaches xb through: the nearest (and those within s / 2 of it) and every face nearer
// than h - s / 2 (a box's axes, a sphere's radius, a cylinder's radius in its cross section and
// its axis).
// m: the body's rotation (once per body); r: the particle's offset from its origin, world axes.
fn surface_normal_part(b: Body, m: Mat, r: vec3<f32>, f: vec3<f32>) -> vec3<f32> {
    let l = vec3<f32>(dot3(m.c0, r), dot3(m.c1, r), dot3(m.c2, r));
    let fl = vec3<f32>(dot3(m.c0, f), dot3(m.c1, f), dot3(m.c2, f));
    let tol = 0.5 * params.spacing;
    let reach = params.h - 0.5 * params.spacing;
    var out = vec3<f32>(0.0);
    if (b.range.z == KIND_SPHERE) {
        let len = sqrt(dot3(l, l));
        if (len > 0.0) {
            let c = dot3(fl, l) / (len * len);
            out = vec3<f32>(c * l.x, c * l.y, c * l.z);
        }
    } else if (b.range.z == KIND_CYLINDER) {
        let rho = sqrt(l.x * l.x + l.z * l.z);
        let side = b.half.x - rho;
        let cap = b.half.y - abs(l.y);
        let near = min(side, cap);
        if ((side <= near + tol || side < reach) && rho > 0.0) {
            let c = (fl.x * l.x + fl.z * l.z) / (rho * rho);
            out = vec3<f32>(c * l.x, 0.0, c * l.z);
        }
        if (cap <= near + tol || cap < reach) {
            out.y = fl.y;
        }
    } else {
        let e = vec3<f32>(b.half.x - abs(l.x), b.half.y - abs(l.y), b.half.z - abs(l.z));
        let near = min(min(e.x, e.y), e.z);
        for (var a = 0u; a < 3u; a++) {
            if (e[a] <= near + tol || e[a] < reach) {
                out[a] = fl[a];
            }
        }
    }
    return mat_mul(m, out);
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let bi = wid.x;
    let t = lid.x;
    var f = vec3<f32>(0.0);
    var tq = vec3<f32>(0.0);
    var live = false;
    if (bi < body_cfg.num_bodies && step_args[3u * SLOT_PARTICLES] != 0u) {
        let b = bodies[bi];
        live = b.info.x == MODE_DYNAMIC;
        if (live) {
            let m = quat_mat(b.q);
            for (var j = b.range.x + t; j < b.range.y; j += RIGID_WG) {
                let xb = bnd_world[j].xyz;
                let r = vec3<f32>(xb.x - b.x.x, xb.y - b.x.y, xb.z - b.x.z);
                let fb = surface_normal_part(b, m, r, particle_force(xb));
                let tb = cross3(r, fb);
                f = vec3<f32>(f.x + fb.x, f.y + fb.y, f.z + fb.z);
                tq = vec3<f32>(tq.x + tb.x, tq.y + tb.y, tq.z + tb.z);
            }
        }
    }
    tile_f[t] = f;
    tile_t[t] = tq;
    workgroupBarrier();
    for (var stride = RIGID_WG / 2u; stride > 0u; stride = stride / 2u) {
        if (t < stride) {
            let a = tile_f[t];
            let c = tile_f[t + stride];
            tile_f[t] = vec3<f32>(a.x + c.x, a.y + c.y, a.z + c.z);
            let d = tile_t[t];
            let e = tile_t[t + stride];
            tile_t[t] = vec3<f32>(d.x + e.x, d.y + e.y, d.z + e.z);
        }
        workgroupBarrier();
    }
    if (t != 0u || !live) {
        return;
    }
    integrate_body(bi, tile_f[0], tile_t[0]);
}

fn integrate_body(bi: u32, force: vec3<f32>, torque: vec3<f32>) {
    var b = bodies[bi];
    let dt = step_state.dt;
    let im = b.inv_mass.x;
    let ii = b.inv_mass.yzw;
    let inertia = vec3<f32>(1.0 / ii.x, 1.0 / ii.y, 1.0 / ii.z);
    let g = params.gravity.xyz;
    var v = vec3<f32>(b.v.x + dt * (force.x * im + g.x), b.v.y + dt * (force.y * im + g.y), b.v.z + dt * (force.z * im + g.z));
    let m0 = quat_mat(b.q);
    let w0 = b.w.xyz;
    let gyro = cross3(w0, world_diag(m0, inertia, w0));
    let dw = world_diag(m0, ii, vec3<f32>(torque.x - gyro.x, torque.y - gyro.y, torque.z - gyro.z));
    var w = vec3<f32>(w0.x + dt * dw.x, w0.y + dt * dw.y, w0.z + dt * dw.z);
    var x = vec3<f32>(b.x.x + dt * v.x, b.x.y + dt * v.y, b.x.z + dt * v.z);
    let hw = 0.5 * dt;
    let dq = quat_mul(vec4<f32>(w.x * hw, w.y * hw, w.z * hw, 0.0), b.q);
    let q = quat_normalize(vec4<f32>(b.q.x + dq.x, b.q.y + dq.y, b.q.z + dq.z, b.q.w + dq.w));
    let m = quat_mat(q);
    // Contact with the six walls: the deepest support point (a box's corners; a sphere's
    // extreme point; a cylinder's bounding-box corners) is moved back onto the wall, and an
    // impulse there removes its inward normal velocity (restitution) and, within the Coulomb
    // cone, its tangential velocity (friction).
    for (var face = 0u; face < 6u; face++) {
        let a = face / 2u;
        let hi = (face & 1u) == 1u;
        let sgn = select(1.0, -1.0, hi);
        var best = vec3<f32>(0.0);
        var depth = -1.0e30;
        for (var c = 0u; c < 8u; c++) {
            var l = vec3<f32>(select(-b.half.x, b.half.x, (c & 1u) != 0u), select(-b.half.y, b.half.y, (c & 2u) != 0u), select(-b.half.z, b.half.z, (c & 4u) != 0u));
            var r = mat_mul(m, l);
            if (b.range.z == KIND_SPHERE) {
                r = vec3<f32>(0.0);
                r[a] = -sgn * b.half.x;
            }
            let p = x[a] + r[a];
            let d = select(params.domain_min[a] - p, p - params.domain_max[a], hi);
            if (d > depth) {
                depth = d;
                best = r;
            }
        }
        if (!(depth > 0.0)) {
            continue;
        }
        x[a] = x[a] + sgn * depth;
        var n = vec3<f32>(0.0);
        n[a] = sgn;
        let u = v + cross3(w, best);
        let un = u.x * n.x + u.y * n.y + u.z * n.z;
        if (!(un < 0.0)) {
            continue;
        }
        let rn = cross3(best, n);
        let kn = im + dot3(rn, world_diag(m, ii, rn));
        let jn = -(1.0 + body_cfg.restitution) * un / kn;
        var jv = vec3<f32>(jn * n.x, jn * n.y, jn * n.z);
        let ut = vec3<f32>(u.x - un * n.x, u.y - un * n.y, u.z - un * n.z);
        let lt = sqrt(ut.x * ut.x + ut.y * ut.y + ut.z * ut.z);
        if (lt > 0.0) {
            let tt = vec3<f32>(ut.x / lt, ut.y / lt, ut.z / lt);
            let rt = cross3(best, tt);
            let kt = im + dot3(rt, world_diag(m, ii, rt));
            let jt = min(lt / kt, body_cfg.friction * jn);
            jv = vec3<f32>(jv.x - jt * tt.x, jv.y - jt * tt.y, jv.z - jt * tt.z);
        }
        v = vec3<f32>(v.x + jv.x * im, v.y + jv.y * im, v.z + jv.z * im);
        let dwc = world_diag(m, ii, cross3(best, jv));
        w = vec3<f32>(w.x + dwc.x, w.y + dwc.y, w.z + dwc.z);
    }
    b.x = vec4<f32>(x, 0.0);
    b.q = q;
    b.v = vec4<f32>(v, 0.0);
    b.w = vec4<f32>(w, 0.0);
    bodies[bi] = b;
    let s = b.info.w;
    solids[s].m0 = vec4<f32>(m.c0, 0.0);
    solids[s].m1 = vec4<f32>(m.c1, 0.0);
    solids[s].m2 = vec4<f32>(m.c2, 0.0);
    solids[s].trans = vec4<f32>(x, 0.0);
    solids[s].vel = vec4<f32>(v, 0.0);
    solids[s].omega = vec4<f32>(w, 0.0);
}
