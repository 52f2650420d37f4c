// Simulation constants, bound at 0 in every simulation stage. Twin of `SimParams` in
// src/gpu/types.rs (the field layout is checked by tests/shaders.rs).
struct Params {
    domain_min: vec4<f32>,
    domain_max: vec4<f32>,
    gravity: vec4<f32>,
    grid_dims: vec4<u32>,
    h: f32,
    mass: f32,
    rest_density: f32,
    stiffness: f32,
    viscosity: f32,
    surface_tension: f32,
    dt: f32,
    num_particles: u32,
    surface_threshold: f32,
    restitution: f32,
    poly6: f32,
    spiky_grad: f32,
    visc_lap: f32,
    walls: u32,
    cell_size: f32,
    cell_reach: u32,
    spacing: f32,
    artificial_viscosity: f32,
    _pad1: f32,
    _pad2: f32,
    solver: u32,
    st_model: u32,
    no_slip: u32,
    num_boundary: u32,
    cubic_k: f32,
    cubic_l: f32,
    max_density_error: f32,
    max_divergence_error: f32,
    min_iterations: u32,
    max_iterations: u32,
    div_neighbours: u32,
    _pad4: u32,
}

@group(0) @binding(0) var<uniform> params: Params;

// The time step of the current substep (s). Every stage reads dt through this function, so the
// adaptive step can move it from the uniform into GPU-written state in one place.
fn time_step() -> f32 {
    return params.dt;
}

// Whether x is neither infinite nor NaN (stages flag what they cannot store: FLAG_* in the prelude).
fn finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn finite3(v: vec3<f32>) -> bool {
    return finite(v.x) && finite(v.y) && finite(v.z);
}
