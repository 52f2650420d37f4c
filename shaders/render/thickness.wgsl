// Fluid thickness pass (van der Laan et al. 2009, sec. 3.2): every sphere adds the length of
// the view ray's chord through it (largest at the centre, zero at the rim), additively, with
// no depth test; scaled so that a filled lattice sums to roughly the fluid's thickness in m.
@fragment
fn fs_main(in: SplatOut) -> @location(0) vec4<f32> {
    let r2 = dot(in.uv, in.uv);
    if (r2 > 1.0) {
        discard;
    }
    let t = 2.0 * u.radius * sqrt(1.0 - r2) * u.thickness_scale;
    return vec4<f32>(t, 0.0, 0.0, 1.0);
}
