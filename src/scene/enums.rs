//! The scene's string enums. serde reads and writes them (kebab-case names, the variant list for
//! errors comes from serde itself); strum gives `as_str`, `Display`, `FromStr` (errors list the
//! allowed names) and `ALL`, so a name is written once, on its variant.

use serde::{Deserialize, Serialize};
use strum::{Display, EnumCount, EnumString, IntoStaticStr, VariantArray};

use crate::error::TidalError;

/// `[s[0], .., s[N-1]]`: strum's variant slice as a fixed-size array.
const fn to_array<T: Copy, const N: usize>(s: &[T]) -> [T; N] {
    let mut out = [s[0]; N];
    let mut i = 1;
    while i < N {
        out[i] = s[i];
        i += 1;
    }
    out
}

/// `ALL`, `as_str` and the `FromStr` error of each enum; `$what` names it in that error.
macro_rules! names {
    ($($t:ident: $what:literal),* $(,)?) => {$(
        impl $t {
            /// Every value, in declaration order.
            pub const ALL: [$t; <$t as EnumCount>::COUNT] = to_array(<$t as VariantArray>::VARIANTS);
            /// The name used in scene files, on the command line and in output paths.
            pub fn as_str(self) -> &'static str {
                self.into()
            }
            fn parse_error(s: &str) -> TidalError {
                let allowed: Vec<&str> = Self::ALL.iter().map(|v| v.as_str()).collect();
                TidalError::Usage(format!("unknown {} {s:?}; allowed: {}", $what, allowed.join(", ")))
            }
        }
    )*};
}

names!(Hashing: "hashing mode", Backend: "backend", Pass: "pass", Smoothing: "smoothing", ExportFormat: "export format", MeshFormat: "mesh format");
names!(Solver: "solver", SurfaceTensionModel: "surface tension model", Slip: "slip condition", WallPressure: "wall pressure");

/// Neighbour-search (hashing) mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = Hashing::parse_error)]
pub enum Hashing {
    /// Grid built and sorted on the GPU every step.
    #[default]
    Gpu,
    /// Cell ids on the CPU while the GPU renders (the paper's section 4).
    Hybrid,
    /// Times both for the first frames and keeps the faster.
    Auto,
}

/// Where the simulation step runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = Backend::parse_error)]
pub enum Backend {
    /// The CPU twins on CPU adapters (lavapipe: measured 5-9x less CPU time per step), the GPU
    /// stages on GPUs.
    #[default]
    Auto,
    /// The GPU compute stages.
    Gpu,
    /// The CPU twins (rayon); the render stays on the adapter.
    Cpu,
}

/// What the renderer draws.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = Pass::parse_error)]
pub enum Pass {
    #[default]
    Normals,
    Surface,
    NormalsSigned,
    Fluid,
    Depth,
    Thickness,
    SmoothedDepth,
    FluidNormals,
}

/// How the fluid renderer smooths its depth image.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = Smoothing::parse_error)]
pub enum Smoothing {
    /// Truong and Yuksel 2018: two 1D passes then a small 2D pass.
    #[default]
    NarrowRange,
    /// Separable, depth-difference weighted.
    Bilateral,
    /// van der Laan et al. 2009, `render.smoothing_iterations` steps of `render.curvature_dt`.
    CurvatureFlow,
}

/// What `output.export` writes per exported frame: a particle cache format (the name is also the
/// file extension) or `mesh`, the fluid's surface mesh (`[mesh]`). Parsing from the command line
/// ignores case.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "lowercase")]
#[strum(serialize_all = "lowercase", ascii_case_insensitive, parse_err_ty = TidalError, parse_err_fn = ExportFormat::parse_error)]
pub enum ExportFormat {
    /// Binary little-endian PLY 1.0, one vertex per particle.
    Ply,
    /// Legacy VTK 4.2, binary (big-endian), unstructured grid of vertices.
    Vtk,
    /// A triangle mesh of the fluid surface in `<dir>/<name>/mesh/`, in `mesh.format`.
    Mesh,
}

/// The file format of surface meshes (`mesh.format`); the name is also the file extension.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "lowercase")]
#[strum(serialize_all = "lowercase", ascii_case_insensitive, parse_err_ty = TidalError, parse_err_fn = MeshFormat::parse_error)]
pub enum MeshFormat {
    /// Wavefront OBJ (text): Blender, Houdini, most tools.
    Obj,
    /// Binary little-endian PLY 1.0 with vertices and triangles.
    #[default]
    Ply,
    /// Legacy VTK 4.2 POLYDATA, binary (big-endian): ParaView.
    Vtk,
}

/// The pressure solver (`simulation.solver`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = Solver::parse_error)]
pub enum Solver {
    /// Divergence-free SPH (Bender and Koschier 2015/2017) with boundary particles.
    #[default]
    Dfsph,
    /// The paper's weakly compressible step with its continuum walls.
    Wcsph,
}

/// The surface-tension model (`material.surface_tension_model`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = SurfaceTensionModel::parse_error)]
pub enum SurfaceTensionModel {
    /// The solver's own default: `paper` for WCSPH, `akinci2013` for DFSPH.
    #[default]
    Auto,
    /// The paper's eq. (5).
    Paper,
    /// Akinci et al. 2013: cohesion kernel plus curvature from h-scaled normals.
    Akinci2013,
    /// No surface tension.
    None,
}

/// The velocity condition of the walls (`domain.slip`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = Slip::parse_error)]
pub enum Slip {
    /// The boundary particles enter the viscosity term at the wall's velocity.
    #[default]
    NoSlip,
    /// The boundary particles are left out of the viscosity term.
    FreeSlip,
}

/// DFSPH's pressure at the domain walls' boundary particles (`simulation.wall_pressure`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = WallPressure::parse_error)]
pub enum WallPressure {
    /// The fluid particle's own pressure, mirrored with SPlisHSPlasH's factor 1.
    #[default]
    Mirrored,
    /// Adami, Hu and Adams 2012: extrapolated from the fluid, with the hydrostatic term.
    Adami,
}
