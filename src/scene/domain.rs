//! `[domain]`: the simulation box. Its six faces are the walls.

use serde::{Deserialize, Serialize};

use super::check::{fmt_f32, Checked, Section, AXES};
use super::{Scene, Slip};

/// The simulation box, m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner, m.
    pub min: [f32; 3],
    /// Upper corner, m.
    pub max: [f32; 3],
    /// Velocity condition of all six walls for the DFSPH viscosity (boundary particles).
    #[serde(default)]
    pub slip: Slip,
    /// Per-wall exceptions to `slip` (`domain.face_slip = { y_max = "free-slip" }`).
    #[serde(default, skip_serializing_if = "FaceSlip::is_empty")]
    pub face_slip: FaceSlip,
    /// A sloshing tank: the whole box oscillates (`[domain.motion]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<TankMotion>,
}

/// Largest peak acceleration of a tank's motion, m/s^2 (a thousand g).
pub const MAX_TANK_ACCELERATION: f64 = 9.81e3;

/// The domain box's own motion: a translation `amplitude sin(2 pi t / period + phase)` along
/// `axis`. The fluid is simulated in the box's frame, where the walls rest and the motion is
/// the inertial acceleration `-x''(t)` added to gravity (exact for a translating box); the
/// renderer draws the box and the water displaced by `x(t)`. A moving obstacle's
/// `[obstacle.motion]` is the same oscillation (`scene::ObstacleMotion`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TankMotion {
    /// Direction of the motion (normalised).
    pub axis: [f32; 3],
    /// Peak displacement, m.
    pub amplitude: f32,
    /// Period, s.
    pub period: f32,
    /// Phase at t = 0, degrees (0: the box starts at its centre moving at its peak speed).
    #[serde(default)]
    pub phase_deg: f32,
}

impl TankMotion {
    /// The unit axis (f64).
    pub fn unit_axis(&self) -> [f64; 3] {
        let a = self.axis.map(f64::from);
        let n = super::check::norm(a);
        a.map(|c| c / n)
    }

    /// Angular frequency, rad/s.
    pub fn omega(&self) -> f64 {
        std::f64::consts::TAU / f64::from(self.period)
    }

    /// The phase at time `t` (s), in [0, 2 pi).
    pub fn phase(&self, t: f64) -> f64 {
        (f64::from(self.phase_deg).to_radians() + self.omega() * t).rem_euclid(std::f64::consts::TAU)
    }

    /// The box's displacement at time `t`, m.
    pub fn displacement(&self, t: f64) -> [f32; 3] {
        let x = f64::from(self.amplitude) * self.phase(t).sin();
        self.unit_axis().map(|a| (a * x) as f32)
    }

    /// `A omega^2` along the axis, m/s^2: the inertial acceleration in the box's frame is this
    /// times `sin(phase)`.
    pub fn peak_acceleration(&self) -> [f32; 3] {
        let a = f64::from(self.amplitude) * self.omega() * self.omega();
        self.unit_axis().map(|c| (c * a) as f32)
    }

    fn validate(&self) -> Checked {
        let c = Section { prefix: "domain.motion" };
        c.direction("axis", self.axis, "[1, 0, 0]")?;
        c.positive("amplitude", self.amplitude)?;
        c.positive("period", self.period)?;
        c.range("phase_deg", self.phase_deg, -360.0, 360.0, false)?;
        let peak = f64::from(self.amplitude) * self.omega() * self.omega();
        if !(peak <= MAX_TANK_ACCELERATION) {
            return Err(c.err(
                "period",
                format!(
                    "amplitude {} m over period {} s accelerates the tank at up to {} m/s^2; allowed: at most {} m/s^2 (amplitude (2 pi / period)^2)",
                    fmt_f32(self.amplitude),
                    fmt_f32(self.period),
                    super::check::fmt_approx(peak),
                    super::check::fmt_approx(MAX_TANK_ACCELERATION)
                ),
            ));
        }
        Ok(())
    }
}

/// The velocity condition of single walls; a wall left out has `domain.slip`'s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaceSlip {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_min: Option<Slip>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_max: Option<Slip>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_min: Option<Slip>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_max: Option<Slip>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_min: Option<Slip>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_max: Option<Slip>,
}

impl FaceSlip {
    fn is_empty(&self) -> bool {
        *self == FaceSlip::default()
    }

    /// The six walls in `sim::boundary::FACE_BITS` order.
    fn faces(&self) -> [Option<Slip>; 6] {
        [self.x_min, self.x_max, self.y_min, self.y_max, self.z_min, self.z_max]
    }
}

impl Domain {
    /// Edge lengths, m.
    pub fn extent(&self) -> [f32; 3] {
        [0, 1, 2].map(|a| self.max[a] - self.min[a])
    }

    /// The walls whose boundary particles enter the viscosity term: the OR of
    /// `sim::boundary::FACE_BITS` of every wall whose condition is no-slip.
    pub fn no_slip_faces(&self) -> u32 {
        let faces = self.face_slip.faces();
        (0..6).filter(|&f| faces[f].unwrap_or(self.slip) == Slip::NoSlip).map(|f| 1u32 << f).sum()
    }

    /// Radius of the bounding sphere, m (f64: no overflow for any f32 box).
    pub fn radius(&self) -> f64 {
        let e = [0, 1, 2].map(|a| f64::from(self.max[a]) - f64::from(self.min[a]));
        0.5 * super::check::norm(e)
    }

    pub(crate) fn validate(&self, _scene: &Scene) -> Checked {
        let c = Section { prefix: "domain" };
        c.vec3("min", self.min)?;
        c.vec3("max", self.max)?;
        let smallest = super::simulation::smallest_extent();
        for (a, axis) in AXES.iter().enumerate() {
            if self.max[a] <= self.min[a] {
                return Err(c.err(
                    "max",
                    format!(
                        "must be greater than domain.min on every axis; {axis}: min {} >= max {}",
                        fmt_f32(self.min[a]),
                        fmt_f32(self.max[a])
                    ),
                ));
            }
            let e = self.max[a] - self.min[a];
            if !e.is_finite() || f64::from(e) < smallest {
                return Err(c.err(
                    "max",
                    format!(
                        "the domain is {} m along {axis}; allowed: at least {} m per axis (the smoothing radius h, at most \
                         4 lattice spacings, must be at least {} m for the kernel to fit 32-bit floats) and a finite extent",
                        fmt_f32(e),
                        super::check::fmt_approx(smallest),
                        super::check::fmt_approx(super::simulation::h_range().0),
                    ),
                ));
            }
        }
        if let Some(m) = &self.motion {
            m.validate()?;
        }
        Ok(())
    }
}
