// Fluid depth pass (van der Laan et al. 2009, sec. 3.1) by compute splatting: every particle's
// sphere writes the linear eye-space depth of its front surface into the atomic depth buffer
// `depth_key` as inverted f32 bits by atomicMax (the nearest surface wins whatever the order;
// 0 = no particle, as cleared), which is the front-most-surface depth buffer of the pass; then
// `resolve` turns it into the R32Float linear depth image (BG_DEPTH where no particle is).
@group(0) @binding(2) var<storage, read_write> depth_key: array<atomic<u32>>;
@group(0) @binding(3) var out_tex: texture_storage_2d<r32float, write>;

@compute @workgroup_size(WG)
fn splat(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
         @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = particle_index(wid, lid, nwg);
    if (i >= u.num_particles) {
        return;
    }
    let c = (u.view * vec4<f32>(pos[i].xyz, 1.0)).xyz;
    let f = footprint(c);
    if (!f.ok) {
        return;
    }
    for (var y = f.lo.y; y < f.hi.y; y++) {
        for (var x = f.lo.x; x < f.hi.x; x++) {
            let uv = disk_uv(c, x, y);
            let r2 = dot(uv, uv);
            if (r2 <= 1.0) {
                let p = c + vec3<f32>(uv, sqrt(1.0 - r2)) * u.radius;
                atomicMax(&depth_key[pixel_index(x, y)], ~bitcast<u32>(max(-p.z, 0.0)));
            }
        }
    }
}

// Per pixel: the nearest surface's linear depth, or BG_DEPTH.
@compute @workgroup_size(8, 8)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (f32(gid.x) >= u.size.x || f32(gid.y) >= u.size.y) {
        return;
    }
    let k = atomicLoad(&depth_key[gid.y * u32(u.size.x) + gid.x]);
    var d = BG_DEPTH;
    if (k != 0u) {
        d = bitcast<f32>(~k);
    }
    textureStore(out_tex, gid.xy, vec4<f32>(d, 0.0, 0.0, 1.0));
}
