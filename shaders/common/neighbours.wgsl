// Neighbour rows for the 27-cell search: the three cells (cx-1..cx+1, cy+dy, cz+dz) have
// consecutive keys (x varies fastest), so their sorted slots form one contiguous range; a
// particle visits 9 ranges instead of 27, in the same order. Needs `ranges` bound by the stage.
fn row_slots(ci: vec3<i32>, dy: i32, dz: i32) -> vec2<u32> {
    let dims = vec3<i32>(params.grid_dims.xyz);
    let y = ci.y + dy;
    let z = ci.z + dz;
    if (y < 0 || y >= dims.y || z < 0 || z >= dims.z) {
        return vec2<u32>(0u, 0u);
    }
    let k0 = cell_key(vec3<i32>(max(ci.x - 1, 0), y, z));
    let k1 = cell_key(vec3<i32>(min(ci.x + 1, dims.x - 1), y, z));
    return vec2<u32>(ranges[k0].x, ranges[k1].y);
}
