// Stage contact (src/sim/contact.rs; twin src/cpu/contact.rs, the same operations in the same
// order): rigid-rigid contact after stage rigid, one thread. Every pair of primitive solids
// (a < b) of which at least one is a dynamic body: its points of contact (sphere-sphere and
// sphere-box exactly, box-box every corner of each inside the other, a cylinder as its
// bounding box); the deepest moves the bodies apart by their inverse-mass shares of its depth,
// then at each point in turn (sequential impulses) an impulse removes the approach velocity
// (restitution) and, within the Coulomb cone, the sliding one (friction). Static and kinematic
// solids have infinite mass; the domain's six walls take part as static boxes beyond their
// faces, and the pairs are passed over CONTACT_ITERATIONS times, so a stack comes to rest.
#import common/params
#import common/bodies

// Twins of `CONTACT_ITERATIONS` and `SLOP` (src/cpu/contact.rs): passes over the pairs per
// substep, and the margin (m) within which points apart count as touching.
const CONTACT_ITERATIONS: u32 = 4u;
const SLOP: f32 = 1.0e-4;

@group(0) @binding(1) var<uniform> body_cfg: BodyCfg;
@group(0) @binding(3) var<storage, read_write> bodies: array<Body>;
@group(0) @binding(4) var<storage, read_write> solids: array<Solid>;
@group(0) @binding(9) var<storage, read> step_args: array<u32>;

struct Part {
    sphere: bool,
    half: vec3<f32>,
    m: Mat,
    x: vec3<f32>,
    v: vec3<f32>,
    w: vec3<f32>,
    im: f32,
    ii: vec3<f32>,
    body: u32,
    ok: bool,
}

struct Hit {
    depth: f32,
    n: vec3<f32>,
    x: vec3<f32>,
    ok: bool,
}

fn dot3(a: vec3<f32>, b: vec3<f32>) -> f32 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

// The domain's wall k (x_min, x_max, y_min, ...) as a static box beyond its face, as deep and
// as wide as the domain is large.
fn wall(k: u32) -> Part {
    let lo = params.domain_min.xyz;
    let hi = params.domain_max.xyz;
    let ext = max(max(hi.x - lo.x, hi.y - lo.y), hi.z - lo.z);
    let a = k / 2u;
    var x = vec3<f32>(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y), 0.5 * (lo.z + hi.z));
    if (k % 2u == 0u) {
        x[a] = lo[a] - ext;
    } else {
        x[a] = hi[a] + ext;
    }
    var half = vec3<f32>(2.0 * ext);
    half[a] = ext;
    let id = Mat(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    return Part(false, half, id, x, vec3<f32>(0.0), vec3<f32>(0.0), 0.0, vec3<f32>(0.0), NO_BODY, true);
}

// Part s: solid s, or past the solids the domain's walls.
fn part(s: u32) -> Part {
    if (s >= arrayLength(&solids)) {
        return wall(s - arrayLength(&solids));
    }
    let e = solids[s];
    var p: Part;
    p.ok = true;
    p.sphere = false;
    switch e.kind {
        case KIND_BOX: {
            p.half = e.dims.xyz;
        }
        case KIND_SPHERE: {
            p.sphere = true;
            p.half = vec3<f32>(e.dims.x, e.dims.x, e.dims.x);
        }
        case KIND_CYLINDER: {
            p.half = vec3<f32>(e.dims.x, e.dims.y, e.dims.x);
        }
        default: {
            p.ok = false;
            return p;
        }
    }
    p.body = NO_BODY;
    for (var bi = 0u; bi < body_cfg.num_bodies; bi++) {
        if (bodies[bi].info.w == s && bodies[bi].info.x == MODE_DYNAMIC) {
            p.body = bi;
            break;
        }
    }
    p.m = Mat(e.m0.xyz, e.m1.xyz, e.m2.xyz);
    p.x = e.trans.xyz;
    p.v = e.vel.xyz;
    p.w = e.omega.xyz;
    p.im = 0.0;
    p.ii = vec3<f32>(0.0);
    if (p.body != NO_BODY) {
        let b = bodies[p.body];
        p.m = quat_mat(b.q);
        p.x = b.x.xyz;
        p.v = b.v.xyz;
        p.w = b.w.xyz;
        p.im = b.inv_mass.x;
        p.ii = b.inv_mass.yzw;
    }
    return p;
}

fn to_world(p: Part, l: vec3<f32>) -> vec3<f32> {
    return p.x + ((p.m.c0 * l.x + p.m.c1 * l.y) + p.m.c2 * l.z);
}

fn local_of(b: Part, x: vec3<f32>) -> vec3<f32> {
    let d = x - b.x;
    return vec3<f32>(dot3(b.m.c0, d), dot3(b.m.c1, d), dot3(b.m.c2, d));
}

fn column(m: Mat, k: u32) -> vec3<f32> {
    if (k == 0u) {
        return m.c0;
    }
    if (k == 1u) {
        return m.c1;
    }
    return m.c2;
}

fn smallest(g: vec3<f32>) -> u32 {
    var k = 0u;
    if (g.y < g[k]) {
        k = 1u;
    }
    if (g.z < g[k]) {
        k = 2u;
    }
    return k;
}

// The points of contact of the pair being resolved (hits in order: a's corners in b, then b's
// in a; or one for a sphere).
const MAX_HITS: u32 = 16u;
var<private> hits: array<Hit, MAX_HITS>;
var<private> nhits: u32;

fn push_hit(h: Hit) {
    hits[nhits] = h;
    nhits = nhits + 1u;
}

fn corners_in(a: Part, b: Part, flip: f32) {
    for (var c = 0u; c < 8u; c++) {
        let l = vec3<f32>(select(-a.half.x, a.half.x, (c & 1u) != 0u), select(-a.half.y, a.half.y, (c & 2u) != 0u), select(-a.half.z, a.half.z, (c & 4u) != 0u));
        let p = to_world(a, l);
        let q = local_of(b, p);
        let gap = vec3<f32>(b.half.x - abs(q.x), b.half.y - abs(q.y), b.half.z - abs(q.z));
        if (!(gap.x > -SLOP && gap.y > -SLOP && gap.z > -SLOP)) {
            continue;
        }
        let k = smallest(gap);
        let sgn = select(1.0, -1.0, q[k] < 0.0);
        var n = column(b.m, k) * sgn;
        if (flip < 0.0) {
            n = n * -1.0;
        }
        push_hit(Hit(gap[k], n, p, true));
    }
}

fn sphere_box(a: Part, b: Part) -> Hit {
    let r = a.half.x;
    let q = local_of(b, a.x);
    let cl = vec3<f32>(clamp(q.x, -b.half.x, b.half.x), clamp(q.y, -b.half.y, b.half.y), clamp(q.z, -b.half.z, b.half.z));
    let dv = q - cl;
    let d2 = dot3(dv, dv);
    var depth: f32;
    var nl: vec3<f32>;
    var pl: vec3<f32>;
    if (d2 > 0.0) {
        let l = sqrt(d2);
        depth = r - l;
        nl = dv * (1.0 / l);
        pl = cl;
    } else {
        let gap = vec3<f32>(b.half.x - abs(q.x), b.half.y - abs(q.y), b.half.z - abs(q.z));
        let k = smallest(gap);
        let sgn = select(1.0, -1.0, q[k] < 0.0);
        nl = vec3<f32>(0.0);
        nl[k] = sgn;
        pl = q;
        pl[k] = sgn * b.half[k];
        depth = r + gap[k];
    }
    if (!(depth > -SLOP)) {
        return Hit(0.0, vec3<f32>(0.0), vec3<f32>(0.0), false);
    }
    let n = (b.m.c0 * nl.x + b.m.c1 * nl.y) + b.m.c2 * nl.z;
    return Hit(depth, n, to_world(b, pl), true);
}

fn find_hits(a: Part, b: Part) {
    nhits = 0u;
    if (a.sphere && b.sphere) {
        let d = a.x - b.x;
        let l = sqrt(dot3(d, d));
        let depth = a.half.x + b.half.x - l;
        if (depth > -SLOP) {
            var n = vec3<f32>(0.0, 1.0, 0.0);
            if (l > 0.0) {
                n = d * (1.0 / l);
            }
            push_hit(Hit(depth, n, b.x + n * b.half.x, true));
        }
        return;
    }
    if (a.sphere) {
        let h = sphere_box(a, b);
        if (h.ok) {
            push_hit(h);
        }
        return;
    }
    if (b.sphere) {
        var h = sphere_box(b, a);
        h.n = h.n * -1.0;
        if (h.ok) {
            push_hit(h);
        }
        return;
    }
    corners_in(a, b, 1.0);
    corners_in(b, a, -1.0);
}

var<private> pa: Part;
var<private> pc: Part;

fn k_of(ra: vec3<f32>, rb: vec3<f32>, t: vec3<f32>, total: f32) -> f32 {
    let ca = cross3(ra, t);
    let cb = cross3(rb, t);
    return total + dot3(ca, world_diag(pa.m, pa.ii, ca)) + dot3(cb, world_diag(pc.m, pc.ii, cb));
}

fn resolve() {
    let total = pa.im + pc.im;
    if (!(total > 0.0)) {
        return;
    }
    var deep = hits[0];
    for (var i = 1u; i < nhits; i++) {
        if (hits[i].depth > deep.depth) {
            deep = hits[i];
        }
    }
    let xa = pa.x;
    let xb = pc.x;
    let push = max(deep.depth, 0.0);
    pa.x = pa.x + deep.n * (push * (pa.im / total));
    pc.x = pc.x - deep.n * (push * (pc.im / total));
    for (var i = 0u; i < nhits; i++) {
        let h = hits[i];
        let ra = h.x - xa;
        let rb = h.x - xb;
        let u = (pa.v + cross3(pa.w, ra)) - (pc.v + cross3(pc.w, rb));
        let un = dot3(u, h.n);
        if (!(un < 0.0)) {
            continue;
        }
        let jn = -(1.0 + body_cfg.restitution) * un / k_of(ra, rb, h.n, total);
        var j = h.n * jn;
        let ut = u - h.n * un;
        let lt = sqrt(dot3(ut, ut));
        if (lt > 0.0) {
            let tt = ut * (1.0 / lt);
            let jt = min(lt / k_of(ra, rb, tt, total), body_cfg.friction * jn);
            j = j - tt * jt;
        }
        pa.v = pa.v + j * pa.im;
        pa.w = pa.w + world_diag(pa.m, pa.ii, cross3(ra, j));
        pc.v = pc.v - j * pc.im;
        pc.w = pc.w - world_diag(pc.m, pc.ii, cross3(rb, j));
    }
}

fn store(s: u32, p: Part) {
    if (p.body == NO_BODY || s >= arrayLength(&solids)) {
        return;
    }
    var b = bodies[p.body];
    b.x = vec4<f32>(p.x, 0.0);
    b.v = vec4<f32>(p.v, 0.0);
    b.w = vec4<f32>(p.w, 0.0);
    bodies[p.body] = b;
    let m = quat_mat(b.q);
    solids[s].m0 = vec4<f32>(m.c0, 0.0);
    solids[s].m1 = vec4<f32>(m.c1, 0.0);
    solids[s].m2 = vec4<f32>(m.c2, 0.0);
    solids[s].trans = vec4<f32>(p.x, 0.0);
    solids[s].vel = vec4<f32>(p.v, 0.0);
    solids[s].omega = vec4<f32>(p.w, 0.0);
}

@compute @workgroup_size(1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x != 0u || step_args[3u * SLOT_PARTICLES] == 0u) {
        return;
    }
    let n = arrayLength(&solids) + 6u;
    for (var it = 0u; it < CONTACT_ITERATIONS; it++) {
    for (var a = 0u; a < n; a++) {
        for (var c = a + 1u; c < n; c++) {
            pa = part(a);
            pc = part(c);
            if (!pa.ok || !pc.ok || (pa.body == NO_BODY && pc.body == NO_BODY)) {
                continue;
            }
            find_hits(pa, pc);
            if (nhits == 0u) {
                continue;
            }
            resolve();
            store(a, pa);
            store(c, pc);
        }
    }
    }
}
