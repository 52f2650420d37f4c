// Stage 0, timestep: the substep controller (docs/physics.md, "Time step"). `reduce` takes the
// largest |v|^2 and |a|^2 over the particles (a max is exact and order-free, so atomicMax on the
// float bits of non-negative values is deterministic); `decide` (one thread) turns them into
// dt = max(min(cfl spacing / v_max, 0.25 sqrt(h / a_max), dt_cap), dt_min), shortens the
// last substep so the frame ends exactly at its end time (with less than two steps left, it
// takes two halves instead of a step and a sliver), and writes the indirect dispatch
// arguments of the substep's stages: (0, 1, 1) once the frame is done, so the rest of the
// frame's recorded substeps are skipped. `begin` opens a frame. CPU twin: `crate::cpu::timestep`.
#import common/thread
#import common/params

struct StepCfg {
    adaptive: u32,
    substeps: u32,
    dt_fixed: f32,
    frame_len: f32,
    cfl: f32,
    dt_min: f32,
    dt_cap: f32,
    spacing: f32,
    h: f32,
    gravity: f32,
    num_args: u32,
    _pad0: u32,
}

@group(0) @binding(1) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> accel: array<vec4<f32>>;
// Bits of max |v|^2 and max |a|^2 since the last `decide`.
@group(0) @binding(3) var<storage, read_write> step_reduce: array<atomic<u32>, 4>;
@group(0) @binding(4) var<uniform> step_cfg: StepCfg;
@group(0) @binding(5) var<storage, read_write> step_rw: StepState;
// The arguments of every slot while the frame runs (slot 0: `reduce`), and the live ones.
@group(0) @binding(6) var<storage, read> step_args_on: array<u32>;
@group(0) @binding(7) var<storage, read_write> step_args: array<u32>;
@group(0) @binding(8) var<storage, read_write> count: array<u32>;
@group(0) @binding(9) var<storage, read_write> cursor: array<u32>;

var<workgroup> tile_v: array<f32, WG>;
var<workgroup> tile_a: array<f32, WG>;

// |x|^2 in the order the CPU twin uses; non-finite values count as 0 (the stages that made
// them flag them).
fn norm2(x: vec3<f32>) -> f32 {
    let s = x.x * x.x + x.y * x.y + x.z * x.z;
    if (!finite(s)) {
        return 0.0;
    }
    return s;
}

@compute @workgroup_size(WG)
fn reduce(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
          @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = thread_index(wid, lid, nwg);
    var v2 = 0.0;
    var a2 = 0.0;
    if (k < params.num_particles) {
        v2 = norm2(vel[k].xyz);
        a2 = norm2(accel[k].xyz);
    }
    tile_v[lid.x] = v2;
    tile_a[lid.x] = a2;
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if (lid.x < s) {
            tile_v[lid.x] = max(tile_v[lid.x], tile_v[lid.x + s]);
            tile_a[lid.x] = max(tile_a[lid.x], tile_a[lid.x + s]);
        }
        workgroupBarrier();
    }
    if (lid.x == 0u) {
        atomicMax(&step_reduce[0], bitcast<u32>(tile_v[0]));
        atomicMax(&step_reduce[1], bitcast<u32>(tile_a[0]));
    }
}

// Slot `slot`'s arguments: the running ones, or (0, 1, 1) to skip.
fn set_slot(slot: u32, on: bool) {
    let i = 3u * slot;
    if (on) {
        step_args[i] = step_args_on[i];
        step_args[i + 1u] = step_args_on[i + 1u];
        step_args[i + 2u] = step_args_on[i + 2u];
    } else {
        step_args[i] = 0u;
        step_args[i + 1u] = 1u;
        step_args[i + 2u] = 1u;
    }
}

@compute @workgroup_size(1)
fn begin() {
    step_rw.t_frame = 0.0;
    step_rw.substeps = 0u;
    step_rw.done = 0u;
    step_rw.dt_lo = 3.0e38;
    step_rw.dt_hi = 0.0;
    atomicStore(&step_reduce[0], 0u);
    atomicStore(&step_reduce[1], 0u);
    set_slot(0u, true);
}

@compute @workgroup_size(1)
fn decide() {
    let v2 = bitcast<f32>(atomicLoad(&step_reduce[0]));
    let a2 = bitcast<f32>(atomicLoad(&step_reduce[1]));
    atomicStore(&step_reduce[0], 0u);
    atomicStore(&step_reduce[1], 0u);
    let slots = step_cfg.num_args / 3u;
    if (step_rw.done != 0u) {
        for (var s = 0u; s < slots; s++) {
            set_slot(s, false);
        }
        return;
    }
    let v = sqrt(v2);
    let a = max(sqrt(a2), step_cfg.gravity);
    step_rw.v_max = v;
    step_rw.a_max = a;
    var dt = step_cfg.dt_fixed;
    var t = step_rw.t_frame + dt;
    var done = step_rw.substeps + 1u >= step_cfg.substeps;
    if (step_cfg.adaptive != 0u) {
        dt = step_cfg.dt_cap;
        if (v > 0.0) {
            dt = min(dt, step_cfg.cfl * step_cfg.spacing / v);
        }
        if (a > 0.0) {
            dt = min(dt, 0.25 * sqrt(step_cfg.h / a));
        }
        dt = max(dt, step_cfg.dt_min);
        step_rw.dt_lo = min(step_rw.dt_lo, dt);
        step_rw.dt_hi = max(step_rw.dt_hi, dt);
        step_rw.dt_last = dt;
        let remaining = step_cfg.frame_len - step_rw.t_frame;
        // Within 1e-4 of a step counts as the frame's last (rounding in t_frame).
        done = remaining <= dt * 1.0001;
        if (done) {
            dt = remaining;
            t = step_cfg.frame_len;
        } else {
            // Less than two steps left: two halves, not a full step and a sliver.
            if (remaining < 2.0 * dt) {
                dt = 0.5 * remaining;
            }
            t = step_rw.t_frame + dt;
        }
    } else {
        step_rw.dt_lo = dt;
        step_rw.dt_hi = dt;
        step_rw.dt_last = dt;
        if (done) {
            t = step_cfg.frame_len;
        }
    }
    step_rw.dt = dt;
    step_rw.t_frame = t;
    step_rw.substeps = step_rw.substeps + 1u;
    step_rw.done = select(0u, 1u, done);
    // This substep's stages run; the next substep's `reduce` only if the frame goes on.
    set_slot(0u, !done);
    for (var s = 1u; s < slots; s++) {
        set_slot(s, true);
    }
}

// The sort's per-cell counters, cleared for the substep (dispatched with the cell slot).
@compute @workgroup_size(WG)
fn clear_cells(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
               @builtin(num_workgroups) nwg: vec3<u32>) {
    let c = thread_index(wid, lid, nwg);
    if (c < params.grid_dims[3]) {
        count[c] = 0u;
        cursor[c] = 0u;
    }
}
