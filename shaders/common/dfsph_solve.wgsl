// The relaxed Jacobi loop both DFSPH solves share (twin: cpu::dfsph::pressure::iterate), with
// the convergence decided on the GPU. A module imports this and defines `solve_eta()` (the
// error at which it stops), `on_reset(run)`, `on_stop(iterations, error)` and
// `solve_gravity()` (the walls' hydrostatic term, `wall_kappa`), and its own `init`, `residual`
// and `finish` entry points. The host records, per solve:
//   reset (1 thread), init (slot 0), then max_iterations times [boundary (slot 2),
//   update (slot 1), residual (slot 1), check (1 workgroup)], then boundary (slot 3),
//   finish (slot 0)
// where the slots are this file's indirect arguments (`dfsph_args`): slots 0 (particles) and 3
// (boundary particles) are on while the substep runs (the controller's particle slot), slots 1
// (particles) and 2 (boundary particles) while the solve iterates; `check` turns slots 1 and 2
// off once converged, so the iterations recorded past convergence cost empty dispatches. The modules are built with WG = REDUCE_WG, so a workgroup's partial sum is
// exactly a chunk of the twin's `reduce_sum`.
#import common/thread
#import common/dfsph

// Solver statistics since the frame opened (twin: `DfsphStats` in src/gpu/types.rs): substeps
// solved, iterations of each solve summed and largest, the last substep's final errors.
struct DfsphStats {
    substeps: u32,
    pressure_iterations: u32,
    pressure_max: u32,
    divergence_iterations: u32,
    divergence_max: u32,
    density_error: f32,
    divergence_error: f32,
    _pad0: u32,
}

struct SolveState {
    iterations: u32,
    running: u32,
    error: f32,
    _pad0: u32,
}

@group(0) @binding(3) var<storage, read> pos_s: array<vec4<f32>>;
// (rho, alpha) per sorted slot (the factor stage's).
@group(0) @binding(4) var<storage, read> dfsph_fa: array<vec2<f32>>;
// The solve's starting velocities v0 and the current iterate's v = v0 - dt a(k).
@group(0) @binding(5) var<storage, read_write> dfsph_v0: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> dfsph_v: array<vec4<f32>>;
// The summed kappa being solved for (m^2/s^2).
@group(0) @binding(7) var<storage, read_write> dfsph_k: array<f32>;
// One partial error sum per workgroup of `residual`.
@group(0) @binding(8) var<storage, read_write> dfsph_partials: array<f32>;
@group(0) @binding(9) var<storage, read_write> dfsph_solve: SolveState;
// Slots 0 to 3 (three u32 each), and the running arguments of the particle slots (0, 1) and
// of the boundary slots (2, 3), four u32 each.
@group(0) @binding(10) var<storage, read_write> dfsph_args: array<u32, 12>;
@group(0) @binding(11) var<storage, read> dfsph_args_on: array<u32, 8>;
// The controller's live arguments: the particle slot says whether this substep runs.
@group(0) @binding(12) var<storage, read> step_args: array<u32>;
@group(0) @binding(13) var<storage, read_write> dfsph_stats: DfsphStats;
// Adami's extrapolated kappa of every boundary particle (m^2/s^2; 0 off the domain walls).
@group(0) @binding(23) var<storage, read_write> dfsph_kb: array<f32>;

var<workgroup> tile: array<f32, REDUCE_WG>;

fn set_dfsph_slot(slot: u32, on: bool) {
    let i = 3u * slot;
    let a = select(0u, 4u, slot >= 2u);
    if (on) {
        dfsph_args[i] = dfsph_args_on[a];
        dfsph_args[i + 1u] = dfsph_args_on[a + 1u];
        dfsph_args[i + 2u] = dfsph_args_on[a + 2u];
    } else {
        dfsph_args[i] = 0u;
        dfsph_args[i + 1u] = 1u;
        dfsph_args[i + 2u] = 1u;
    }
}

// The velocity of slot j: the solve's start (v0) or the current iterate.
fn solve_vel(j: u32, start: bool) -> vec3<f32> {
    if (start) {
        return dfsph_v0[j].xyz;
    }
    return dfsph_v[j].xyz;
}

// (sum_j V (v_i - v_j) . grad W_ij + sum_b V (v_i - v_b) . grad W_ib (1/s), neighbours counted,
// fluid and boundary, self excluded) under v0 or the current iterate (cpu::dfsph::density_rate).
fn density_rate(i: u32, start: bool) -> vec2<f32> {
    let vol = params.mass / params.rest_density;
    let xi = pos_s[i].xyz;
    let vi = solve_vel(i, start);
    let ci = cell_coord(xi);
    let h2 = params.h * params.h;
    let reach = i32(params.cell_reach);
    var rate = 0.0;
    var count = 0u;
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = row_slots(ci, dy, dz);
            for (var j = r.x; j < r.y; j++) {
                if (j == i) {
                    continue;
                }
                let rij = xi - pos_s[j].xyz;
                let r2 = rij.x * rij.x + rij.y * rij.y + rij.z * rij.z;
                if (r2 < h2) {
                    let g = grad_w(rij, r2);
                    rate += vol * dot3(vi - solve_vel(j, start), g);
                    count += 1u;
                }
            }
        }
    }
    var rb = 0.0;
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = bnd_row(ci, dy, dz);
            for (var b = r.x; b < r.y; b++) {
                let rib = xi - bnd_pos[b].xyz;
                let r2 = rib.x * rib.x + rib.y * rib.y + rib.z * rib.z;
                if (r2 < h2) {
                    let g = grad_w(rib, r2);
                    rb += vol * dot3(vi - bnd_vel[b].xyz, g);
                    count += 1u;
                }
            }
        }
    }
    return vec2<f32>(rate + rb, f32(count));
}

// v_i = v0_i - dt (sum_j V (k_i + k_j) grad W_ij + boundary) (cpu::dfsph::solve_update): the
// boundary term is the mirrored `k_i sum_b V grad W_ib`, or under Adami's wall pressure
// `sum_b V (k_i + k_b) grad W_ib` where every boundary neighbour is a wall's (`k_b` from the
// `boundary` kernel; beside an obstacle or body the mirrored term).
fn solve_update(i: u32) -> vec3<f32> {
    let vol = params.mass / params.rest_density;
    let xi = pos_s[i].xyz;
    let ki = dfsph_k[i];
    let ci = cell_coord(xi);
    let h2 = params.h * params.h;
    let reach = i32(params.cell_reach);
    var d = vec3<f32>(0.0);
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = row_slots(ci, dy, dz);
            for (var j = r.x; j < r.y; j++) {
                if (j == i) {
                    continue;
                }
                let rij = xi - pos_s[j].xyz;
                let r2 = rij.x * rij.x + rij.y * rij.y + rij.z * rij.z;
                if (r2 < h2) {
                    let g = grad_w(rij, r2);
                    let c = vol * (ki + dfsph_k[j]);
                    d += vec3<f32>(c * g.x, c * g.y, c * g.z);
                }
            }
        }
    }
    // sum_b V grad W_ib (sv, the mirrored term k_i sv) and Adami's sum (sa), as the twin sums.
    var sv = vec3<f32>(0.0);
    var sa = vec3<f32>(0.0);
    var mixed = false;
    let adami = params.wall_pressure == WALL_ADAMI;
    for (var dz = -reach; dz <= reach; dz++) {
        for (var dy = -reach; dy <= reach; dy++) {
            let r = bnd_row(ci, dy, dz);
            for (var b = r.x; b < r.y; b++) {
                let xb = bnd_pos[b];
                let rib = xi - xb.xyz;
                let r2 = rib.x * rib.x + rib.y * rib.y + rib.z * rib.z;
                if (r2 < h2) {
                    let g = grad_w(rib, r2);
                    sv += vec3<f32>(vol * g.x, vol * g.y, vol * g.z);
                    if (adami) {
                        mixed = mixed || !is_wall(xb);
                        let c = vol * (ki + dfsph_kb[b]);
                        sa += vec3<f32>(c * g.x, c * g.y, c * g.z);
                    }
                }
            }
        }
    }
    var db = ki * sv;
    if (adami && !mixed) {
        db = sa;
    }
    let dt = time_step();
    return dfsph_v0[i].xyz - dt * (d + db);
}

// Adami, Hu and Adams 2012's boundary pressure at a domain wall (cpu::dfsph::wall_kappa):
// `k_b = max(0, sum_j W_bj (k_j + g . (x_b - x_j)) / sum_j W_bj)` over the boundary particle's
// fluid neighbours, `g = solve_gravity()`; 0 off the walls (obstacles and bodies) or without
// fluid neighbours.
@compute @workgroup_size(WG)
fn boundary(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
            @builtin(num_workgroups) nwg: vec3<u32>) {
    let b = thread_index(wid, lid, nwg);
    if (b >= params.num_boundary) {
        return;
    }
    let xb = bnd_pos[b];
    var kb = 0.0;
    if (is_wall(xb)) {
        let g = solve_gravity();
        let ci = cell_coord(xb.xyz);
        let h2 = params.h * params.h;
        let reach = i32(params.cell_reach);
        var num = 0.0;
        var den = 0.0;
        for (var dz = -reach; dz <= reach; dz++) {
            for (var dy = -reach; dy <= reach; dy++) {
                let r = row_slots(ci, dy, dz);
                for (var j = r.x; j < r.y; j++) {
                    let xj = pos_s[j].xyz;
                    let rbj = xb.xyz - xj;
                    let r2 = rbj.x * rbj.x + rbj.y * rbj.y + rbj.z * rbj.z;
                    if (r2 < h2) {
                        let w = cubic_w(sqrt(r2));
                        let hydro = g.x * (xb.x - xj.x) + g.y * (xb.y - xj.y) + g.z * (xb.z - xj.z);
                        num += w * (dfsph_k[j] + hydro);
                        den += w;
                    }
                }
            }
        }
        if (den > 0.0) {
            kb = max(num / den, 0.0);
        }
    }
    dfsph_kb[b] = kb;
}

// The Jacobi step of kappa for residual r: k <- max(0, k + omega r alpha / dt^2), omega
// = params.jacobi_omega (cpu::dfsph::pressure::relaxation).
fn relax(i: u32, r: f32) {
    let dt = time_step();
    let step = dfsph_fa[i].y / (dt * dt);
    dfsph_k[i] = max(dfsph_k[i] + params.jacobi_omega * r * step, 0.0);
}

// This workgroup's sum of `e` in the twin's tree order, into its partial (all threads call it).
fn store_partial(e: f32, wid: vec3<u32>, lid: vec3<u32>, nwg: vec3<u32>) {
    tile[lid.x] = e;
    workgroupBarrier();
    for (var s = REDUCE_WG / 2u; s > 0u; s = s / 2u) {
        if (lid.x < s) {
            tile[lid.x] = tile[lid.x] + tile[lid.x + s];
        }
        workgroupBarrier();
    }
    if (lid.x == 0u) {
        dfsph_partials[wid.y * nwg.x + wid.x] = tile[0];
    }
}

@compute @workgroup_size(1)
fn reset() {
    let run = step_args[3u * SLOT_PARTICLES] != 0u;
    dfsph_solve.iterations = 0u;
    dfsph_solve.running = select(0u, 1u, run);
    dfsph_solve.error = 0.0;
    set_dfsph_slot(0u, run);
    set_dfsph_slot(1u, run);
    set_dfsph_slot(2u, run);
    set_dfsph_slot(3u, run);
    on_reset(run);
}

@compute @workgroup_size(WG)
fn update(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
          @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = thread_index(wid, lid, nwg);
    if (i >= params.num_particles) {
        return;
    }
    dfsph_v[i] = vec4<f32>(solve_update(i), 0.0);
}

// One workgroup: the partials summed as `reduce_sum` does (thread t: partials t, t + WG, ...
// in order, then the tree), the average error, and the decision.
@compute @workgroup_size(REDUCE_WG)
fn check(@builtin(local_invocation_id) lid: vec3<u32>) {
    let n = params.num_particles;
    let groups = (n + REDUCE_WG - 1u) / REDUCE_WG;
    var acc = 0.0;
    for (var k = lid.x; k < groups; k += REDUCE_WG) {
        acc += dfsph_partials[k];
    }
    tile[lid.x] = acc;
    workgroupBarrier();
    for (var s = REDUCE_WG / 2u; s > 0u; s = s / 2u) {
        if (lid.x < s) {
            tile[lid.x] = tile[lid.x] + tile[lid.x + s];
        }
        workgroupBarrier();
    }
    if (lid.x != 0u || dfsph_solve.running == 0u) {
        return;
    }
    var error = 0.0;
    if (n > 0u) {
        error = tile[0] / f32(n);
    }
    let it = dfsph_solve.iterations + 1u;
    dfsph_solve.iterations = it;
    dfsph_solve.error = error;
    if ((error <= solve_eta() && it >= params.min_iterations) || it >= max(params.max_iterations, 1u)) {
        dfsph_solve.running = 0u;
        set_dfsph_slot(1u, false);
        set_dfsph_slot(2u, false);
        on_stop(it, error);
    }
}
