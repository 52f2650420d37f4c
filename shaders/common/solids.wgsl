// Static obstacles for integrate's projection (twin: project_solids in src/cpu/integrate.rs,
// the same operations in the same order): one Solid per obstacle (kind 0 = none, so the buffer
// is never empty), mesh grids' signed distances packed in solid_sdf (src/sim/obstacle.rs).

#import common/solid

// KIND_NONE, KIND_BOX, KIND_SPHERE, KIND_CYLINDER, KIND_GRID (the prelude): the shape kinds
// of src/sim/obstacle.rs.
// GRID_STEPS, GRID_OVERSHOOT (the prelude): Newton steps of the projection out of a grid, and
// where it aims (that fraction of a cell outside the surface).

@group(0) @binding(30) var<storage, read> solids: array<Solid>;
@group(0) @binding(31) var<storage, read> solid_sdf: array<f32>;

// Signed distance (m) and gradient (xyz, unnormalised) of a grid solid; inside = false outside
// the grid (distance: the band).
struct GridSample {
    d: f32,
    g: vec3<f32>,
}

fn sdf_at(e: Solid, b: vec3<u32>, i: u32, j: u32, k: u32) -> f32 {
    return solid_sdf[e.grid.w + (b.x + i) + e.grid.x * ((b.y + j) + e.grid.y * (b.z + k))];
}

fn grid_distance(e: Solid, x: vec3<f32>) -> GridSample {
    let cell = e.dims.x;
    var base = vec3<u32>(0u);
    var f = vec3<f32>(0.0);
    for (var a = 0u; a < 3u; a++) {
        let u = (x[a] - e.grid_origin[a]) / cell;
        let last = f32(e.grid[a] - 1u);
        if (!(u >= 0.0 && u <= last)) {
            return GridSample(e.dims.y, vec3<f32>(0.0));
        }
        let i = min(floor(u), last - 1.0);
        base[a] = u32(i);
        f[a] = u - i;
    }
    let c000 = sdf_at(e, base, 0u, 0u, 0u);
    let c100 = sdf_at(e, base, 1u, 0u, 0u);
    let c010 = sdf_at(e, base, 0u, 1u, 0u);
    let c110 = sdf_at(e, base, 1u, 1u, 0u);
    let c001 = sdf_at(e, base, 0u, 0u, 1u);
    let c101 = sdf_at(e, base, 1u, 0u, 1u);
    let c011 = sdf_at(e, base, 0u, 1u, 1u);
    let c111 = sdf_at(e, base, 1u, 1u, 1u);
    let fx = f.x;
    let fy = f.y;
    let fz = f.z;
    let x00 = c000 + (c100 - c000) * fx;
    let x10 = c010 + (c110 - c010) * fx;
    let x01 = c001 + (c101 - c001) * fx;
    let x11 = c011 + (c111 - c011) * fx;
    let y0 = x00 + (x10 - x00) * fy;
    let y1 = x01 + (x11 - x01) * fy;
    let d = y0 + (y1 - y0) * fz;
    let gx0 = (c100 - c000) + ((c110 - c010) - (c100 - c000)) * fy;
    let gx1 = (c101 - c001) + ((c111 - c011) - (c101 - c001)) * fy;
    let gx = gx0 + (gx1 - gx0) * fz;
    let gy = (x10 - x00) + ((x11 - x01) - (x10 - x00)) * fz;
    let gz = y1 - y0;
    return GridSample(d, vec3<f32>(gx, gy, gz));
}

// Inside a primitive at local point p: (d < 0, the local outward normal of the nearest face);
// d >= 0 when outside.
struct Inside {
    d: f32,
    n: vec3<f32>,
}

fn primitive_inside(e: Solid, p: vec3<f32>) -> Inside {
    let out = Inside(1.0, vec3<f32>(0.0));
    switch e.kind {
        case 1u: {
            let q = vec3<f32>(abs(p.x) - e.dims.x, abs(p.y) - e.dims.y, abs(p.z) - e.dims.z);
            if (!(q.x < 0.0 && q.y < 0.0 && q.z < 0.0)) {
                return out;
            }
            var a = 0u;
            if (q.y > q[a]) {
                a = 1u;
            }
            if (q.z > q[a]) {
                a = 2u;
            }
            var n = vec3<f32>(0.0);
            n[a] = select(1.0, -1.0, p[a] < 0.0);
            return Inside(q[a], n);
        }
        case 2u: {
            let l = sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
            let d = l - e.dims.x;
            if (!(d < 0.0)) {
                return out;
            }
            if (l > 0.0) {
                return Inside(d, vec3<f32>(p.x / l, p.y / l, p.z / l));
            }
            return Inside(d, vec3<f32>(0.0, 1.0, 0.0));
        }
        case 3u: {
            let rr = sqrt(p.x * p.x + p.z * p.z);
            let dr = rr - e.dims.x;
            let dy = abs(p.y) - e.dims.y;
            if (!(dr < 0.0 && dy < 0.0)) {
                return out;
            }
            if (dr > dy) {
                if (rr > 0.0) {
                    return Inside(dr, vec3<f32>(p.x / rr, 0.0, p.z / rr));
                }
                return Inside(dr, vec3<f32>(1.0, 0.0, 0.0));
            }
            return Inside(dy, vec3<f32>(0.0, select(1.0, -1.0, p.y < 0.0), 0.0));
        }
        default: {
            return out;
        }
    }
}

// The particle state after the projection out of every solid (in list order): moved to the
// surface along the outward normal, the inward normal velocity reflected with `restitution`.
struct Projected {
    x: vec3<f32>,
    v: vec3<f32>,
}

// A world point in a solid's local frame: R^T (x - trans), p_k = m_k . (x - trans).
fn to_local(e: Solid, x: vec3<f32>) -> vec3<f32> {
    let dx = vec3<f32>(x.x - e.trans.x, x.y - e.trans.y, x.z - e.trans.z);
    return vec3<f32>(
        e.m0.x * dx.x + e.m0.y * dx.y + e.m0.z * dx.z,
        e.m1.x * dx.x + e.m1.y * dx.y + e.m1.z * dx.z,
        e.m2.x * dx.x + e.m2.y * dx.y + e.m2.z * dx.z,
    );
}

// Local to world rotation of a solid: R v = m0 v.x + m1 v.y + m2 v.z (m_k: rows of R^T).
fn turn(e: Solid, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        e.m0.x * v.x + e.m1.x * v.y + e.m2.x * v.z,
        e.m0.y * v.x + e.m1.y * v.y + e.m2.y * v.z,
        e.m0.z * v.x + e.m1.z * v.y + e.m2.z * v.z,
    );
}

fn project_solids(x0: vec3<f32>, v0: vec3<f32>, restitution: f32) -> Projected {
    var x = x0;
    var v = v0;
    let count = arrayLength(&solids);
    for (var s = 0u; s < count; s++) {
        let e = solids[s];
        if (e.kind == KIND_NONE) {
            continue;
        }
        var d = 0.0;
        var n = vec3<f32>(0.0);
        if (e.kind == KIND_GRID) {
            // A moving mesh's grid is local: the projection runs in its frame.
            let moving = e.moving != 0u;
            var p = x;
            if (moving) {
                p = to_local(e, x);
            }
            let g = grid_distance(e, p);
            let len = sqrt(g.g.x * g.g.x + g.g.y * g.g.y + g.g.z * g.g.z);
            if (!(g.d < 0.0 && len > 0.0)) {
                continue;
            }
            n = vec3<f32>(g.g.x / len, g.g.y / len, g.g.z / len);
            let eps = GRID_OVERSHOOT * e.dims.x;
            let t = g.d - eps;
            var y = vec3<f32>(p.x - t * n.x, p.y - t * n.y, p.z - t * n.z);
            for (var it = 1u; it < GRID_STEPS; it++) {
                let g2 = grid_distance(e, y);
                let l2 = sqrt(g2.g.x * g2.g.x + g2.g.y * g2.g.y + g2.g.z * g2.g.z);
                if (!(g2.d < 0.0 && l2 > 0.0)) {
                    break;
                }
                let t2 = g2.d - eps;
                y = vec3<f32>(y.x - t2 * (g2.g.x / l2), y.y - t2 * (g2.g.y / l2), y.z - t2 * (g2.g.z / l2));
            }
            if (moving) {
                let w = turn(e, y);
                x = vec3<f32>(e.trans.x + w.x, e.trans.y + w.y, e.trans.z + w.z);
                n = turn(e, n);
            } else {
                x = y;
            }
            d = 0.0;
        } else {
            let ins = primitive_inside(e, to_local(e, x));
            if (!(ins.d < 0.0)) {
                continue;
            }
            d = ins.d;
            n = turn(e, ins.n);
        }
        x = vec3<f32>(x.x - d * n.x, x.y - d * n.y, x.z - d * n.z);
        if (e.moving != 0u) {
            // A moving solid: the inward normal part of the velocity relative to the solid's
            // surface velocity u = v_s + w x (x - c) is reflected, so the particle leaves with it.
            let r = vec3<f32>(x.x - e.trans.x, x.y - e.trans.y, x.z - e.trans.z);
            let w = e.omega.xyz;
            let u = vec3<f32>(e.vel.x + (w.y * r.z - w.z * r.y), e.vel.y + (w.z * r.x - w.x * r.z), e.vel.z + (w.x * r.y - w.y * r.x));
            let vn = (v.x - u.x) * n.x + (v.y - u.y) * n.y + (v.z - u.z) * n.z;
            if (vn < 0.0) {
                let k = (1.0 + restitution) * vn;
                v = vec3<f32>(v.x - k * n.x, v.y - k * n.y, v.z - k * n.z);
            }
            continue;
        }
        let vn = v.x * n.x + v.y * n.y + v.z * n.z;
        if (vn < 0.0) {
            let k = (1.0 + restitution) * vn;
            v = vec3<f32>(v.x - k * n.x, v.y - k * n.y, v.z - k * n.z);
        }
    }
    return Projected(x, v);
}
