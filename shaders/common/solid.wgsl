// One obstacle's solid as the GPU holds it: read by integrate's projection (common/solids),
// written by the stages that move solids (common/bodies: sim/motion, sim/rigid).

// Twin of `SolidGpu` in src/gpu/types.rs (layout checked by tests/shaders.rs).
struct Solid {
    m0: vec4<f32>,
    m1: vec4<f32>,
    m2: vec4<f32>,
    trans: vec4<f32>,
    dims: vec4<f32>,
    grid_origin: vec4<f32>,
    grid: vec4<u32>,
    kind: u32,
    moving: u32,
    _pad1: u32,
    _pad2: u32,
    vel: vec4<f32>,
    omega: vec4<f32>,
}
