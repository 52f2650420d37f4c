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

// Face bits of the domain walls' boundary particles (cpu::dfsph::WALL_BITS), and
// `params.wall_pressure` of Adami's wall pressure (cpu::dfsph::WALL_ADAMI).
const WALL_BITS: u32 = 63u;
const WALL_ADAMI: u32 = 1u;

fn is_wall(xb: vec4<f32>) -> bool {
    return (u32(xb.w) & WALL_BITS) != 0u;
}
