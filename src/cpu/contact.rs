//! CPU twin of stage `contact` (shaders/sim/contact.wgsl, the same operations in the same
//! order): rigid-rigid contact after stage `rigid`. Every pair of primitive solids of which at
//! least one is a dynamic body is tested once, in solid order (a < b). The bodies are moved
//! apart along the deepest point's normal in proportion to their inverse masses, and at every
//! point of contact in turn (sequential impulses) an impulse removes the approach velocity
//! (restitution) and, within the Coulomb cone, the sliding velocity (friction), as the wall
//! contact does. Static
//! and kinematic solids have infinite mass (a kinematic one keeps its own motion).
//!
//! The domain's six walls take part as static boxes beyond their faces, and the pairs are
//! passed over `CONTACT_ITERATIONS` times, so a stack comes to rest.
//!
//! Geometry (docs/physics.md, "Rigid-rigid contact"): sphere-sphere and sphere-box exactly;
//! box-box by the corners of each inside the other (vertex-face contacts; an edge crossing an
//! edge with no corner inside is missed); a cylinder collides as its bounding box. Meshes
//! take no part (the fluid between them still pushes).

use crate::cpu::motion::{cross3, quat_mat, set_solid, Bodies, MODE_DYNAMIC, V};
use crate::cpu::dot3;
use crate::cpu::rigid::world_diag;
use crate::gpu::types::SimParams;
use crate::sim::obstacle::{Solids, KIND_BOX, KIND_CYLINDER, KIND_SPHERE};

/// Passes over all pairs per substep (Gauss-Seidel): a stack's lower body, pushed down by the
/// one above, is stopped by what it rests on within the same substep.
pub const CONTACT_ITERATIONS: u32 = 4;

/// Contact margin, m: points up to this far apart count (their impulse stops an approach; only
/// a positive depth moves the bodies), so bodies at rest on each other stay in contact.
pub const SLOP: f32 = 1.0e-4;

fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(a: V, k: f32) -> V {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// One solid as the contact sees it: a box (half extents) or a sphere (radius in `half[0]`),
/// its pose (rotation columns `m`, centre `x`), velocities, inverse mass and inverse inertia
/// (0 for static and kinematic solids), and its dynamic body (or none).
#[derive(Clone, Copy, Debug)]
struct Part {
    sphere: bool,
    half: V,
    m: [V; 3],
    x: V,
    v: V,
    w: V,
    im: f32,
    ii: V,
    body: Option<usize>,
}

/// The domain's wall `k` (x_min, x_max, y_min, ... ) as a static box beyond its face, as deep
/// and as wide as the domain is large.
fn wall(p: &SimParams, k: usize) -> Part {
    let (lo, hi) = ([p.domain_min[0], p.domain_min[1], p.domain_min[2]], [p.domain_max[0], p.domain_max[1], p.domain_max[2]]);
    let ext = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(hi[2] - lo[2]);
    let a = k / 2;
    let mut x = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])];
    x[a] = if k.is_multiple_of(2) { lo[a] - ext } else { hi[a] + ext };
    let mut half = [2.0 * ext; 3];
    half[a] = ext;
    Part { sphere: false, half, m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], x, v: [0.0; 3], w: [0.0; 3], im: 0.0, ii: [0.0; 3], body: None }
}

/// Part `s`: solid `s`, or past the solids the domain's walls.
fn part(p: &SimParams, bodies: &Bodies, solids: &Solids, s: usize) -> Option<Part> {
    if s >= solids.list.len() {
        return Some(wall(p, s - solids.list.len()));
    }
    let e = &solids.list[s];
    let (sphere, half) = match e.kind {
        KIND_BOX => (false, [e.dims[0], e.dims[1], e.dims[2]]),
        KIND_SPHERE => (true, [e.dims[0], e.dims[0], e.dims[0]]),
        KIND_CYLINDER => (false, [e.dims[0], e.dims[1], e.dims[0]]),
        _ => return None,
    };
    let body = bodies.list.iter().position(|b| b.info[3] as usize == s && b.info[0] == MODE_DYNAMIC);
    let mut q = Part {
        sphere,
        half,
        m: [[e.m0[0], e.m0[1], e.m0[2]], [e.m1[0], e.m1[1], e.m1[2]], [e.m2[0], e.m2[1], e.m2[2]]],
        x: [e.trans[0], e.trans[1], e.trans[2]],
        v: [e.vel[0], e.vel[1], e.vel[2]],
        w: [e.omega[0], e.omega[1], e.omega[2]],
        im: 0.0,
        ii: [0.0; 3],
        body,
    };
    if let Some(bi) = body {
        let b = &bodies.list[bi];
        q.m = quat_mat(b.q);
        q.x = [b.x[0], b.x[1], b.x[2]];
        q.v = [b.v[0], b.v[1], b.v[2]];
        q.w = [b.w[0], b.w[1], b.w[2]];
        q.im = b.inv_mass[0];
        q.ii = [b.inv_mass[1], b.inv_mass[2], b.inv_mass[3]];
    }
    Some(q)
}

/// World point of the local point `l` of `p`.
fn to_world(p: &Part, l: V) -> V {
    add(p.x, add(add(scale(p.m[0], l[0]), scale(p.m[1], l[1])), scale(p.m[2], l[2])))
}

/// A contact: depth (m, > -SLOP), unit normal from b to a, and the point (world).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Hit {
    depth: f32,
    n: V,
    x: V,
}

/// Every corner of box `a` inside box `b`, in corner order: (depth, outward normal of b's
/// nearest face, corner).
fn corners_in(a: &Part, b: &Part, out: &mut Vec<Hit>) {
    for c in 0..8u32 {
        let l =
            [if c & 1 != 0 { a.half[0] } else { -a.half[0] }, if c & 2 != 0 { a.half[1] } else { -a.half[1] }, if c & 4 != 0 { a.half[2] } else { -a.half[2] }];
        let p = to_world(a, l);
        let d = sub(p, b.x);
        let q = [dot3(b.m[0], d), dot3(b.m[1], d), dot3(b.m[2], d)];
        let gap = [b.half[0] - q[0].abs(), b.half[1] - q[1].abs(), b.half[2] - q[2].abs()];
        if !(gap[0] > -SLOP && gap[1] > -SLOP && gap[2] > -SLOP) {
            continue;
        }
        let k = smallest(gap);
        let sgn = if q[k] < 0.0 { -1.0 } else { 1.0 };
        out.push(Hit { depth: gap[k], n: scale(b.m[k], sgn), x: p });
    }
}

/// The axis of the smallest of `g` (the first of equals).
fn smallest(g: V) -> usize {
    let mut k = 0;
    if g[1] < g[k] {
        k = 1;
    }
    if g[2] < g[k] {
        k = 2;
    }
    k
}

/// Sphere `a` against box `b`: normal from b to a.
fn sphere_box(a: &Part, b: &Part) -> Option<Hit> {
    let r = a.half[0];
    let d = sub(a.x, b.x);
    let q = [dot3(b.m[0], d), dot3(b.m[1], d), dot3(b.m[2], d)];
    let cl = [q[0].clamp(-b.half[0], b.half[0]), q[1].clamp(-b.half[1], b.half[1]), q[2].clamp(-b.half[2], b.half[2])];
    let dv = sub(q, cl);
    let d2 = dot3(dv, dv);
    let (depth, nl, pl) = if d2 > 0.0 {
        let l = d2.sqrt();
        (r - l, scale(dv, 1.0 / l), cl)
    } else {
        let gap = [b.half[0] - q[0].abs(), b.half[1] - q[1].abs(), b.half[2] - q[2].abs()];
        let k = smallest(gap);
        let sgn = if q[k] < 0.0 { -1.0 } else { 1.0 };
        let mut nl = [0.0f32; 3];
        nl[k] = sgn;
        let mut pl = q;
        pl[k] = sgn * b.half[k];
        (r + gap[k], nl, pl)
    };
    if !(depth > -SLOP) {
        return None;
    }
    let n = add(add(scale(b.m[0], nl[0]), scale(b.m[1], nl[1])), scale(b.m[2], nl[2]));
    Some(Hit { depth, n, x: to_world(b, pl) })
}

/// The points of contact of `a` with `b` (normals from b to a): one for a sphere, every corner
/// of either box inside the other (a's first).
fn hits(a: &Part, b: &Part) -> Vec<Hit> {
    let mut out = Vec::new();
    match (a.sphere, b.sphere) {
        (true, true) => {
            let d = sub(a.x, b.x);
            let l = dot3(d, d).sqrt();
            let depth = a.half[0] + b.half[0] - l;
            if depth > -SLOP {
                let n = if l > 0.0 { scale(d, 1.0 / l) } else { [0.0, 1.0, 0.0] };
                out.push(Hit { depth, n, x: add(b.x, scale(n, b.half[0])) });
            }
        }
        (true, false) => out.extend(sphere_box(a, b)),
        (false, true) => out.extend(sphere_box(b, a).map(|h| Hit { n: scale(h.n, -1.0), ..h })),
        (false, false) => {
            corners_in(a, b, &mut out);
            let from = out.len();
            corners_in(b, a, &mut out);
            for h in &mut out[from..] {
                h.n = scale(h.n, -1.0);
            }
        }
    }
    out
}

/// Resolves the contacts `hs` between `a` and `b` (normals from b to a): positions apart by the
/// inverse-mass shares of the deepest one's depth along its normal, then at every point in
/// order (sequential impulses, about the centres before the move) the normal impulse with
/// `restitution` and the friction impulse bounded by `friction` times it.
fn resolve(a: &mut Part, b: &mut Part, hs: &[Hit], restitution: f32, friction: f32) {
    let total = a.im + b.im;
    if !(total > 0.0) {
        return;
    }
    let mut deep = hs[0];
    for h in &hs[1..] {
        if h.depth > deep.depth {
            deep = *h;
        }
    }
    let (xa, xb) = (a.x, b.x);
    let push = deep.depth.max(0.0);
    a.x = add(a.x, scale(deep.n, push * (a.im / total)));
    b.x = sub(b.x, scale(deep.n, push * (b.im / total)));
    for h in hs {
        let ra = sub(h.x, xa);
        let rb = sub(h.x, xb);
        let u = sub(add(a.v, cross3(a.w, ra)), add(b.v, cross3(b.w, rb)));
        let un = dot3(u, h.n);
        if !(un < 0.0) {
            continue;
        }
        let k_of = |t: V| {
            let (ca, cb) = (cross3(ra, t), cross3(rb, t));
            total + dot3(ca, world_diag(&a.m, a.ii, ca)) + dot3(cb, world_diag(&b.m, b.ii, cb))
        };
        let jn = -(1.0 + restitution) * un / k_of(h.n);
        let mut j = scale(h.n, jn);
        let ut = sub(u, scale(h.n, un));
        let lt = dot3(ut, ut).sqrt();
        if lt > 0.0 {
            let tt = scale(ut, 1.0 / lt);
            let jt = (lt / k_of(tt)).min(friction * jn);
            j = sub(j, scale(tt, jt));
        }
        a.v = add(a.v, scale(j, a.im));
        a.w = add(a.w, world_diag(&a.m, a.ii, cross3(ra, j)));
        b.v = sub(b.v, scale(j, b.im));
        b.w = sub(b.w, world_diag(&b.m, b.ii, cross3(rb, j)));
    }
}

/// Writes a dynamic part back into its body and solid.
fn store(bodies: &mut Bodies, solids: &mut Solids, s: usize, p: &Part) {
    if let (Some(bi), true) = (p.body, s < solids.list.len()) {
        let b = &mut bodies.list[bi];
        b.x = [p.x[0], p.x[1], p.x[2], 0.0];
        b.v = [p.v[0], p.v[1], p.v[2], 0.0];
        b.w = [p.w[0], p.w[1], p.w[2], 0.0];
        let q = b.q;
        set_solid(solids, s, p.x, q, p.v, p.w);
    }
}

/// Whether the stage runs: a dynamic body and at least one other primitive solid.
pub fn needed(bodies: &Bodies, solids: &Solids) -> bool {
    let prim = solids.list.iter().filter(|e| matches!(e.kind, KIND_BOX | KIND_SPHERE | KIND_CYLINDER)).count();
    bodies.cfg.dynamic != 0 && prim >= 2
}

/// The whole stage.
pub fn contact(p: &SimParams, bodies: &mut Bodies, solids: &mut Solids) {
    let (e, mu) = (bodies.cfg.restitution, bodies.cfg.friction);
    let n = solids.list.len() + 6;
    for _ in 0..CONTACT_ITERATIONS {
        for a in 0..n {
            for c in a + 1..n {
                let (Some(mut pa), Some(mut pc)) = (part(p, bodies, solids, a), part(p, bodies, solids, c)) else {
                    continue;
                };
                if pa.body.is_none() && pc.body.is_none() {
                    continue;
                }
                let hs = hits(&pa, &pc);
                if hs.is_empty() {
                    continue;
                }
                resolve(&mut pa, &mut pc, &hs, e, mu);
                store(bodies, solids, a, &pa);
                store(bodies, solids, c, &pc);
            }
        }
    }
}
