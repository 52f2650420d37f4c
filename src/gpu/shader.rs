//! WGSL sources embedded at build time, with a tiny import step: a stage is the concatenation of
//! the shared files it needs and its own file, with `@WG@` replaced by its workgroup size.

use crate::error::{Result, TidalError};
use crate::gpu::GpuContext;

pub const PARAMS: &str = include_str!("../../shaders/common/params.wgsl");
pub const GRID: &str = include_str!("../../shaders/common/grid.wgsl");
pub const KERNEL: &str = include_str!("../../shaders/common/kernel.wgsl");
pub const NEIGHBOURS: &str = include_str!("../../shaders/common/neighbours.wgsl");
pub const COLOR: &str = include_str!("../../shaders/common/color.wgsl");
/// The fluid renderer's uniform, helpers and environment (shaders/render/fluid_common.wgsl).
pub const FLUID_COMMON: &str = include_str!("../../shaders/render/fluid_common.wgsl");
/// Texture bindings and per-pixel helpers of the fluid post kernels (compute, 8x8 per group).
pub const FLUID_POST: &str = include_str!("../../shaders/render/fluid_post.wgsl");
/// Per-particle footprint helpers of the fluid compute splat kernels (depth, thickness).
pub const FLUID_SPLAT: &str = include_str!("../../shaders/render/fluid_splat.wgsl");

/// Default workgroup size of the per-particle and per-cell kernels.
pub const WORKGROUP_SIZE: u32 = 128;

/// The per-particle workgroup size in use: `TIDAL_WORKGROUP_SIZE` (32, 64, 128 or 256, a
/// tuning knob for `tidal bench`) or `WORKGROUP_SIZE`. Results do not depend on it.
pub fn workgroup_size() -> u32 {
    static WG: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
    *WG.get_or_init(|| {
        std::env::var("TIDAL_WORKGROUP_SIZE")
            .ok()
            .and_then(|v| v.parse().ok())
            .filter(|v| [32, 64, 128, 256].contains(v))
            .unwrap_or(WORKGROUP_SIZE)
    })
}
/// Workgroup size (elements per block) of the prefix sum.
pub const SCAN_WORKGROUP_SIZE: u32 = 256;

/// A named shader: its imports, its own source and its workgroup size.
pub struct ShaderSource {
    pub name: &'static str,
    pub imports: &'static [&'static str],
    pub body: &'static str,
    pub workgroup_size: u32,
}

macro_rules! sim_shader {
    ($name:literal, $file:literal, [$($imp:expr),*], $wg:expr) => {
        ShaderSource { name: $name, imports: &[$($imp),*], body: include_str!(concat!("../../shaders/", $file)), workgroup_size: $wg }
    };
}

/// Every shader tidal builds; `tests/shaders.rs` validates each expanded source with naga.
pub fn all() -> Vec<ShaderSource> {
    vec![
        sim_shader!("cells", "sim/cells.wgsl", [PARAMS, GRID], workgroup_size()),
        sim_shader!("sort", "sim/sort.wgsl", [PARAMS, GRID], workgroup_size()),
        sim_shader!("scan", "sim/scan.wgsl", [], SCAN_WORKGROUP_SIZE),
        sim_shader!("scan_add", "sim/scan_add.wgsl", [], SCAN_WORKGROUP_SIZE),
        sim_shader!("ranges", "sim/ranges.wgsl", [PARAMS, GRID], workgroup_size()),
        sim_shader!("density", "sim/density.wgsl", [PARAMS, GRID, KERNEL, NEIGHBOURS], workgroup_size()),
        sim_shader!("normals", "sim/normals.wgsl", [PARAMS, GRID, KERNEL, NEIGHBOURS], workgroup_size()),
        sim_shader!("forces", "sim/forces.wgsl", [PARAMS, GRID, KERNEL, NEIGHBOURS], workgroup_size()),
        sim_shader!("integrate", "sim/integrate.wgsl", [PARAMS, GRID], workgroup_size()),
        sim_shader!("spheres", "render/spheres.wgsl", [COLOR], workgroup_size()),
        sim_shader!("background", "render/background.wgsl", [FLUID_COMMON, FLUID_POST], workgroup_size()),
        sim_shader!("depth", "render/depth.wgsl", [FLUID_COMMON, FLUID_SPLAT], workgroup_size()),
        sim_shader!("thickness", "render/thickness.wgsl", [FLUID_COMMON, FLUID_SPLAT], workgroup_size()),
        sim_shader!("thickness_blur", "render/thickness_blur.wgsl", [FLUID_COMMON, FLUID_POST], workgroup_size()),
        sim_shader!("smooth_narrow", "render/smooth_narrow.wgsl", [FLUID_COMMON, FLUID_POST], workgroup_size()),
        sim_shader!("smooth_bilateral", "render/smooth_bilateral.wgsl", [FLUID_COMMON, FLUID_POST], workgroup_size()),
        sim_shader!("curvature_flow", "render/curvature_flow.wgsl", [FLUID_COMMON, FLUID_POST], workgroup_size()),
        sim_shader!("fluid_normals", "render/fluid_normals.wgsl", [FLUID_COMMON, FLUID_POST], workgroup_size()),
        sim_shader!("shade", "render/shade.wgsl", [FLUID_COMMON, FLUID_POST, COLOR], workgroup_size()),
    ]
}

pub fn find(name: &str) -> Result<ShaderSource> {
    all().into_iter().find(|s| s.name == name).ok_or_else(|| TidalError::Shader {
        name: name.to_string(),
        msg: "no such shader".into(),
    })
}

impl ShaderSource {
    /// The full WGSL text after imports and substitutions.
    pub fn expanded(&self) -> String {
        let mut s = String::new();
        for imp in self.imports {
            s.push_str(imp);
            s.push('\n');
        }
        s.push_str(self.body);
        s.replace("@WG@", &self.workgroup_size.to_string())
    }

    pub fn module(&self, ctx: &GpuContext) -> Result<wgpu::ShaderModule> {
        let src = self.expanded();
        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(self.name),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(TidalError::Shader { name: self.name.to_string(), msg: e.to_string() });
        }
        Ok(module)
    }
}
