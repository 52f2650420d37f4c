//! `[render]`: image size and what is drawn.

use serde::{Deserialize, Serialize};
use smart_default::SmartDefault;

use super::check::{Checked, Section};
use super::{Pass, Scene, Smoothing};

/// `[render]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, SmartDefault)]
#[serde(default, deny_unknown_fields)]
pub struct RenderCfg {
    /// Pixels.
    #[default = 256]
    pub width: u32,
    /// Pixels.
    #[default = 256]
    pub height: u32,
    #[default(Pass::Fluid)]
    pub pass: Pass,
    /// |n| above which a particle is surface (dimensionless).
    #[default = 0.35]
    pub surface_threshold: f32,
    /// Sphere radius = particle_scale * spacing / 2.
    #[default = 1.0]
    pub particle_scale: f32,
    /// Linear RGB, 0..=1.
    #[default([0.08, 0.09, 0.11])]
    pub background: [f32; 3],
    /// Depth smoothing of the fluid passes.
    pub smoothing: Smoothing,
    /// Curvature-flow iterations.
    #[default = 40]
    pub smoothing_iterations: u32,
    /// Curvature-flow step, dimensionless (stable up to 0.5).
    #[default = 0.25]
    pub curvature_dt: f32,
    /// Fluid passes: draw particles as anisotropic ellipsoids (Yu and Turk 2013).
    #[default = true]
    pub anisotropic: bool,
}

impl RenderCfg {
    pub(crate) fn validate(&self, _scene: &Scene) -> Checked {
        let c = Section { prefix: "render" };
        c.int_range("width", self.width, 16, 8192, "pixels")?;
        c.int_range("height", self.height, 16, 8192, "pixels")?;
        c.range("surface_threshold", self.surface_threshold, 0.0, 100.0, true)?;
        c.range("particle_scale", self.particle_scale, 0.0, 10.0, true)?;
        c.vec3_range("background", self.background, 0.0, 1.0, "linear RGB")?;
        c.int_range("smoothing_iterations", self.smoothing_iterations, 1, 500, "")?;
        c.range("curvature_dt", self.curvature_dt, 0.0, 0.5, true)
    }
}
