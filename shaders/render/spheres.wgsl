// Lit sphere impostors read straight from the simulation's buffers, coloured by the paper's
// visualisations: eq. (6) abs(normalize(n)), Figure 7's surface classes, or 0.5 n + 0.5.
// Twin of `ViewUniform` in src/gpu/types.rs (keep in sync).
struct View {
    proj: mat4x4<f32>,
    view: mat4x4<f32>,
    eye: vec4<f32>,
    light_dir: vec4<f32>,
    sky_top: vec4<f32>,
    sky_bottom: vec4<f32>,
    particle_radius: f32,
    mode: u32,
    proj_scale_y: f32,
    aspect: f32,
}

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> normal: array<vec4<f32>>;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) center_view: vec3<f32>,
    @location(2) @interpolate(flat) color: vec3<f32>,
}

fn particle_color(n: vec4<f32>) -> vec3<f32> {
    if (view.mode == 1u) {
        if (n.w > 1.5) {
            return vec3<f32>(0.85, 0.1, 0.1);   // spray: red
        }
        if (n.w > 0.5) {
            return vec3<f32>(0.1, 0.3, 1.0);    // surface: blue
        }
        return vec3<f32>(1.0, 0.8, 0.1);        // interior: yellow
    }
    let len = length(n.xyz);
    var d = vec3<f32>(0.0, 0.0, 0.0);
    if (len > 0.0) {
        d = n.xyz / len;
    }
    if (view.mode == 2u) {
        return 0.5 * d + vec3<f32>(0.5);
    }
    return abs(d);
}

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> VsOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0));
    let uv = corners[vi];
    let c = (view.view * vec4<f32>(pos[ii].xyz, 1.0)).xyz;
    // Grow the quad slightly so the perspective-projected sphere is never clipped.
    let corner = c + vec3<f32>(uv * view.particle_radius * 1.15, 0.0);
    var out: VsOut;
    out.clip = view_to_clip(corner);
    out.uv = uv * 1.15;
    out.center_view = c;
    out.color = particle_color(normal[ii]);
    return out;
}

fn view_to_clip(p: vec3<f32>) -> vec4<f32> {
    return view.proj * vec4<f32>(p, 1.0);
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs_main(in: VsOut) -> FsOut {
    let r2 = dot(in.uv, in.uv);
    if (r2 > 1.0) {
        discard;
    }
    let nz = sqrt(1.0 - r2);
    let n_view = vec3<f32>(in.uv, nz);
    let p_view = in.center_view + n_view * view.particle_radius;
    let clip = view_to_clip(p_view);
    let l = normalize((view.view * vec4<f32>(view.light_dir.xyz, 0.0)).xyz);
    let diffuse = max(dot(n_view, l), 0.0);
    let h = normalize(l + vec3<f32>(0.0, 0.0, 1.0));
    let spec = pow(max(dot(n_view, h), 0.0), 48.0);
    let c = in.color * (0.3 + 0.7 * diffuse) + vec3<f32>(0.25 * spec);
    var out: FsOut;
    out.color = vec4<f32>(c, 1.0);
    out.depth = clip.z / clip.w;
    return out;
}
