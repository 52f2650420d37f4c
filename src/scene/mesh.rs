//! `[mesh]`: how `--export mesh` reconstructs the fluid's surface with splashsurf_lib (marching
//! cubes on the SPH colour field of the particles, then its mesh cleanup and the weighted
//! Laplacian smoothing of Löschner, Böttcher, Jeske and Bender 2023). Lengths are in particle
//! radii, as splashsurf gives them; a particle's radius is half the lattice spacing, so each
//! particle stands for the volume (2r)^3 = s^3 it fills.

use serde::{Deserialize, Serialize};
use smart_default::SmartDefault;

use super::check::{Checked, Section};
use super::{MeshFormat, Scene};

/// `[mesh]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, SmartDefault)]
#[serde(default, deny_unknown_fields)]
pub struct MeshCfg {
    /// File format of each frame's mesh.
    pub format: MeshFormat,
    /// SPH smoothing length of the colour field, particle radii (compact support: twice that).
    #[default = 2.0]
    pub smoothing_length: f32,
    /// Marching-cubes cell edge, particle radii.
    #[default = 0.5]
    pub cube_size: f32,
    /// Iso value of the colour field (density relative to the rest density) at the surface.
    #[default = 0.6]
    pub iso_threshold: f32,
    /// Marching-cubes mesh cleanup (vertex snapping that removes sliver triangles).
    #[default = true]
    pub cleanup: bool,
    /// Laplacian smoothing iterations of the mesh (0: none).
    #[default = 25]
    pub smoothing_iterations: u32,
    /// Feature weights for the smoothing from the particles' neighbour counts (Löschner et al.
    /// 2023): flat, well-supported surface smooths fully, thin sheets and droplets keep their shape.
    #[default = true]
    pub smoothing_weights: bool,
}

impl MeshCfg {
    pub(crate) fn validate(&self, _scene: &Scene) -> Checked {
        let c = Section { prefix: "mesh" };
        c.range("smoothing_length", self.smoothing_length, 0.5, 10.0, false)?;
        c.range("cube_size", self.cube_size, 0.05, 4.0, false)?;
        c.range("iso_threshold", self.iso_threshold, 0.0, 1.0, true)?;
        if self.iso_threshold >= 1.0 {
            return Err(c.err("iso_threshold", "1 is out of range; allowed: 0 < value < 1 (a fraction of the rest density)"));
        }
        c.int_range("smoothing_iterations", self.smoothing_iterations, 0, 1000, "")
    }
}
