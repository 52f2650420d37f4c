// Emitter stage (issue 10): writes the layers of new fluid the host planned at a frame's end
// (`sim::emitter::Flow::due`) into the slots after the live particles. Workgroup row y is
// layer y; thread x of it is the layer's point x (its offset in `emit_pts`, world frame): the
// particle goes to slot `first_slot + x` with id `first_id + x`, at the layer's origin plus the
// offset, with the layer's velocity, and no warm start. CPU twin: cpu::emitter::emit.
#import common/thread
#import common/params

// One layer. Twin of `EmitLayer` in src/sim/emitter.rs.
struct EmitLayer {
    // xyz: where the opening's centre has carried the layer by the frame's end, m.
    origin: vec4<f32>,
    // xyz: the layer's velocity then, m/s.
    vel: vec4<f32>,
    // x: first slot, y: first id, z: first point in `emit_pts`, w: points.
    slots: vec4<u32>,
}

@group(0) @binding(1) var<storage, read> emit_layers: array<EmitLayer>;
@group(0) @binding(2) var<storage, read> emit_pts: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> ids: array<u32>;
@group(0) @binding(6) var<storage, read_write> kappa: array<f32>;
@group(0) @binding(7) var<storage, read_write> kappa_v: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let layer = emit_layers[wid.y];
    let q = wid.x * WG + lid.x;
    if (q >= layer.slots.w) {
        return;
    }
    let slot = layer.slots.x + q;
    pos[slot] = vec4<f32>(layer.origin.xyz + emit_pts[layer.slots.z + q].xyz, 1.0);
    vel[slot] = vec4<f32>(layer.vel.xyz, 0.0);
    ids[slot] = layer.slots.y + q;
    kappa[slot] = 0.0;
    kappa_v[slot] = 0.0;
}
