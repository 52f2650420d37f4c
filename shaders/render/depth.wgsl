// Fluid depth pass (van der Laan et al. 2009, sec. 3.1): sphere impostors write the linear
// eye-space depth of the front-most sphere surface (R32Float, not blended) and a real depth.
struct DepthOut {
    @location(0) depth: vec4<f32>,
    @builtin(frag_depth) z: f32,
}

@fragment
fn fs_main(in: SplatOut) -> DepthOut {
    let r2 = dot(in.uv, in.uv);
    if (r2 > 1.0) {
        discard;
    }
    let p = in.center_view + vec3<f32>(in.uv, sqrt(1.0 - r2)) * u.radius;
    let clip = u.proj * vec4<f32>(p, 1.0);
    var out: DepthOut;
    out.depth = vec4<f32>(-p.z, 0.0, 0.0, 1.0);
    out.z = clip.z / clip.w;
    return out;
}
