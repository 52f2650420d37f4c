//! Every expanded shader parses and validates with naga, and the WGSL twins of the Rust
//! uniform structs have the same size.

use tidal::gpu::shader;
use tidal::gpu::types::{SimParams, ViewUniform};

fn validate(name: &str, src: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    module
}

fn struct_size(module: &naga::Module, name: &str) -> Option<u32> {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)).map(|(h, _)| layouter[h].size)
}

#[test]
fn all_shaders_validate() {
    let all = shader::all();
    assert!(all.len() >= 10);
    for s in all {
        validate(s.name, &s.expanded());
    }
}

#[test]
fn uniform_structs_match_wgsl() {
    let density = shader::find("density").unwrap();
    let m = validate("density", &density.expanded());
    assert_eq!(struct_size(&m, "Params"), Some(std::mem::size_of::<SimParams>() as u32));
    let spheres = shader::find("spheres").unwrap();
    let m = validate("spheres", &spheres.expanded());
    assert_eq!(struct_size(&m, "View"), Some(std::mem::size_of::<ViewUniform>() as u32));
}

#[test]
fn workgroup_size_agrees() {
    for s in shader::all() {
        let text = s.expanded();
        assert!(!text.contains("@WG@"), "{}: unexpanded workgroup size", s.name);
        if text.contains("const WG: u32") {
            assert!(text.contains(&format!("const WG: u32 = {}u;", s.workgroup_size)), "{}", s.name);
        }
    }
}

#[test]
fn fluid_uniform_matches_wgsl() {
    for name in ["depth", "thickness", "thickness_blur", "smooth_narrow", "smooth_bilateral", "curvature_flow", "fluid_normals", "shade", "background"] {
        let s = shader::find(name).unwrap();
        let m = validate(name, &s.expanded());
        assert_eq!(struct_size(&m, "Fluid"), Some(std::mem::size_of::<tidal::gpu::types::FluidUniform>() as u32), "{name}");
    }
}
