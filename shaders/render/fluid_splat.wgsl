// Particle splats of the fluid renderer: camera-facing quads pulled from the simulation's
// position buffer (never copied to the host), shaped into spheres in the fragment shader.
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;

struct SplatOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) center_view: vec3<f32>,
}

@vertex
fn vs_splat(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> SplatOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0));
    let uv = corners[vi] * 1.15;
    let c = (u.view * vec4<f32>(pos[ii].xyz, 1.0)).xyz;
    var out: SplatOut;
    out.clip = u.proj * vec4<f32>(c + vec3<f32>(uv * u.radius, 0.0), 1.0);
    out.uv = uv;
    out.center_view = c;
    return out;
}
