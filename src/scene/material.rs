//! `[material]`: the fluid, and the surface-tension bound from the time step.

use serde::{Deserialize, Serialize};
use smart_default::SmartDefault;

use super::check::{fmt_approx, fmt_f32, invalid, Checked, Section};
use super::{Scene, SurfaceTensionModel};

/// `[material]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, SmartDefault)]
#[serde(default, deny_unknown_fields)]
pub struct Material {
    /// rho0, kg/m^3.
    #[default = 1000.0]
    pub rest_density: f32,
    /// Kinematic viscosity nu, m^2/s (water: 1e-6).
    #[default = 1e-6]
    pub viscosity: f32,
    /// The surface-tension coefficient of `surface_tension_model`: K of the paper's eq. (5), m/s^2,
    /// or gamma of Akinci et al. 2013 (m/s^2 in the curvature term; the cohesion term is
    /// gamma m_j C(r), C in 1/m^3).
    #[default = 0.5]
    pub surface_tension: f32,
    /// `auto` (the solver's own: `paper` for WCSPH, `akinci2013` for DFSPH), `paper`, `akinci2013` or `none`.
    pub surface_tension_model: SurfaceTensionModel,
    /// Beer-Lambert absorption per colour channel (linear RGB), 1/m (fluid pass).
    #[default([8.0, 3.0, 1.2])]
    pub absorption: [f32; 3],
    /// Multiplier on `absorption`, dimensionless.
    #[default = 1.0]
    pub absorption_strength: f32,
}

impl Material {
    pub(crate) fn validate(&self, _scene: &Scene) -> Checked {
        let c = Section { prefix: "material" };
        // rho^2 and c^2 rho enter the pressure force in 32-bit floats.
        c.range("rest_density", self.rest_density, 1e-3, 1e6, false)?;
        c.non_negative("viscosity", self.viscosity)?;
        c.non_negative("surface_tension", self.surface_tension)?;
        c.vec3_range("absorption", self.absorption, 0.0, 1000.0, "1/m")?;
        c.range("absorption_strength", self.absorption_strength, 0.0, 100.0, false)
    }

    /// Surface tension against the force time-step condition: eq. (5)'s acceleration is at most
    /// about K (|n| <= 1 and sum_j V_j W_ij ~ 1), so K dt^2 <= h / 16.
    pub(crate) fn validate_forces(&self, scene: &Scene) -> Checked {
        let (dt, _) = scene.time_step();
        let h = scene.smoothing_radius();
        let limit = super::simulation::force_limit(h, dt);
        if f64::from(self.surface_tension) > limit {
            return Err(invalid(
                "material.surface_tension",
                format!(
                    "{} m/s^2 is too strong for the time step: with dt = {} s and h = {} m the force condition \
                     dt <= 0.25 sqrt(h / K) allows at most {} m/s^2 (stronger cohesion moves particles more than h/16 \
                     per substep and piles them up); lower it or shorten the step (simulation.dt_max, simulation.cfl)",
                    fmt_f32(self.surface_tension),
                    fmt_approx(f64::from(dt)),
                    fmt_approx(f64::from(h)),
                    fmt_approx(limit)
                ),
            ));
        }
        Ok(())
    }
}
