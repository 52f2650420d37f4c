// DFSPH's walls (twin: cpu::dfsph::Boundary): the static boundary particles of sim/boundary,
// sorted by the fluid grid's cell key on the host at setup and uploaded once with their own
// per-cell ranges, so a fluid particle finds them with the fluid's neighbour rows. Every
// boundary particle has the fluid's mass and volume V = m / rho0 (src/cpu/dfsph/mod.rs).
#import common/cubic
#import common/neighbours

// Position (m) and face bits (w, as a float), velocity (m/s), [start, end) per cell.
@group(0) @binding(20) var<storage, read> bnd_pos: array<vec4<f32>>;
@group(0) @binding(21) var<storage, read> bnd_vel: array<vec4<f32>>;
@group(0) @binding(22) var<storage, read> bnd_ranges: array<vec2<u32>>;

// The boundary slots of the neighbour row (ci.x - R .. ci.x + R, ci.y + dy, ci.z + dz).
fn bnd_row(ci: vec3<i32>, dy: i32, dz: i32) -> vec2<u32> {
    if (params.num_boundary == 0u) {
        return vec2<u32>(0u, 0u);
    }
    let dims = vec3<i32>(params.grid_dims.xyz);
    let y = ci.y + dy;
    let z = ci.z + dz;
    if (y < 0 || y >= dims.y || z < 0 || z >= dims.z) {
        return vec2<u32>(0u, 0u);
    }
    let reach = i32(params.cell_reach);
    let k0 = cell_key(vec3<i32>(max(ci.x - reach, 0), y, z));
    let k1 = cell_key(vec3<i32>(min(ci.x + reach, dims.x - 1), y, z));
    return vec2<u32>(bnd_ranges[k0].x, bnd_ranges[k1].y);
}

// The boundary's share of the pressure acceleration divided by dt: `k_i sum_b V grad W_ib`,
// the pressure mirrored onto the boundary particles (p_b = p_i, Akinci et al. 2012's form as
// in Bender and Koschier 2017). `sum_vgrad` is `sum_b V grad W_ib`. Kept in one place: the
// boundary pressure model may still change.
fn boundary_pressure(k_i: f32, sum_vgrad: vec3<f32>) -> vec3<f32> {
    return k_i * sum_vgrad;
}
