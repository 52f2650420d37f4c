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
    tank_phase: f32,
    jacobi_omega: f32,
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
    xsph: f32,
    tank_accel: vec4<f32>,
    wall_pressure: u32,
    _pad_w0: u32,
    _pad_w1: u32,
    _pad_w2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;

// The substep controller's state (StepState in src/gpu/types.rs), written by sim/timestep.
// Bound at a binding number no stage uses for anything else.
struct StepState {
    dt: f32,
    t_frame: f32,
    substeps: u32,
    done: u32,
    dt_lo: f32,
    dt_hi: f32,
    dt_last: f32,
    v_max: f32,
    a_max: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(40) var<storage, read> step_state: StepState;

// The time step of the current substep (s), chosen on the GPU by sim/timestep. Every stage
// reads dt through this function.
fn time_step() -> f32 {
    return step_state.dt;
}

// The fluid's body acceleration (m/s^2) over the current substep: gravity plus, in an
// oscillating tank's frame (domain.motion), the inertial acceleration at the substep's middle
// (the controller has already advanced t_frame to the substep's end). Twin:
// `CpuSim::body_acceleration`.
fn body_acceleration() -> vec3<f32> {
    let t = step_state.t_frame - 0.5 * step_state.dt;
    return params.gravity.xyz + params.tank_accel.xyz * sin(params.tank_phase + params.tank_accel.w * t);
}

// Whether x is neither infinite nor NaN (stages flag what they cannot store: FLAG_* in the prelude).
fn finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn finite3(v: vec3<f32>) -> bool {
    return finite(v.x) && finite(v.y) && finite(v.z);
}
