// Fluid shading (van der Laan et al. 2009, sec. 3.4): a Schlick-Fresnel mix of the reflected
// environment and the refracted background (offset along the normal by the thickness), tinted
// by Beer-Lambert absorption exp(-absorption * thickness), plus one directional light's
// specular highlight, over the background image. Also writes the debug views.
// t0: normals (world, w = fluid), t1: smoothed depth, t2: thickness, t3: background (linear),
// t4: raw depth. u.mode: 0 fluid, 1 depth, 2 thickness, 3 smoothed depth, 4 normals.
// out: Rgba8Unorm holding sRGB-encoded values (encoded here; storage textures cannot be sRGB).
@group(0) @binding(6) var out_tex: texture_storage_2d<rgba8unorm, write>;
// Screen-space displacement of the refracted background per metre of thickness.
const REFRACTION: f32 = 0.08;

fn grey_depth(d: f32) -> vec4<f32> {
    if (!is_fluid(d)) {
        return vec4<f32>(1.0);
    }
    let g = clamp((d - u.view_lo) / max(u.view_hi - u.view_lo, 1e-6), 0.0, 1.0);
    return vec4<f32>(g, g, g, 1.0);
}

fn shade(fc: vec2<f32>) -> vec4<f32> {
    let p = vec2<i32>(fc);
    switch u.mode {
        case 1u: {
            return grey_depth(load4(p).r);
        }
        case 2u: {
            let g = clamp(load2(p).r / u.thick_ref, 0.0, 1.0);
            return vec4<f32>(g, g, g, 1.0);
        }
        case 3u: {
            return grey_depth(load1(p).r);
        }
        case 4u: {
            let n = load0(p);
            if (n.w < 0.5) {
                return vec4<f32>(0.0, 0.0, 0.0, 1.0);
            }
            return vec4<f32>(0.5 * n.xyz + vec3<f32>(0.5), 1.0);
        }
        default: {}
    }
    let bg = load3(p).rgb;
    let d = load1(p).r;
    let nw = load0(p);
    if (!is_fluid(d) || nw.w < 0.5) {
        return vec4<f32>(bg, 1.0);
    }
    let n = normalize(nw.xyz);
    let ray = normalize(to_world_dir(view_dir(fc)));
    let v = -ray;
    let t = load2(p).r;
    let cos_v = clamp(dot(n, v), 0.0, 1.0);
    let fresnel = 0.02 + 0.98 * pow(1.0 - cos_v, 5.0);
    let reflected = sky(reflect(ray, n));
    // Refraction: look up the background displaced along the view-space normal by a small
    // fraction of the thickness (a thin-lens approximation), projected at this depth.
    let n_view = (u.view * vec4<f32>(n, 0.0)).xyz;
    let offset = vec2<f32>(n_view.x, -n_view.y) * REFRACTION * t * px_per_m(d);
    let q = vec2<i32>(round(fc + offset));
    let transmit = exp(-u.absorption.rgb * t);
    let refracted = load3(q).rgb * transmit;
    let l = normalize(u.light_dir.xyz);
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 400.0) * 4.0;
    let c = mix(refracted, reflected, fresnel) + vec3<f32>(1.0, 0.95, 0.85) * spec;
    return vec4<f32>(c, 1.0);
}

@compute @workgroup_size(8, 8)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (!in_image(gid)) {
        return;
    }
    let c = shade(pixel_centre(gid));
    textureStore(out_tex, gid.xy, vec4<f32>(srgb(c.r), srgb(c.g), srgb(c.b), clamp(c.a, 0.0, 1.0)));
}
