// Second half of the sort stage's prefix sum: adds each block's scanned offset.
const WG: u32 = @WG@u;

struct ScanLevel {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> level: ScanLevel;
@group(0) @binding(1) var<storage, read> block_offsets: array<u32>;
@group(0) @binding(2) var<storage, read_write> output: array<u32>;

@compute @workgroup_size(WG)
fn add_offsets(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
               @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = wid.y * nwg.x + wid.x;
    let i = block * WG + lid.x;
    if (i < level.n) {
        output[i] = output[i] + block_offsets[block];
    }
}
