//! `[[obstacle]]`: static solids in the domain (box, sphere, cylinder, or a closed triangle mesh
//! from an OBJ file), each placed by translation, rotation (Euler degrees about x, then y, then
//! z; or axis-angle) and per-axis scale. The water sees them through the same boundary particles
//! as the domain walls (`sim::obstacle`, docs/physics.md "Obstacles").
//!
//! The schema is shared with the `sphjson` converter (/work/tools/CONTRACTS2.md): keys may be
//! added, never renamed.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use strum::{Display, EnumCount, EnumString, IntoStaticStr, VariantArray};

use super::check::{fmt3, fmt_f32, invalid, Checked, Section};
use super::{Scene, Slip, Solver};
use crate::error::TidalError;

/// The shape of an obstacle (`obstacle[i].shape`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr, VariantArray, EnumCount)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = ObstacleShape::parse_error)]
pub enum ObstacleShape {
    /// An axis-aligned (before rotation) box of edge lengths `size`, centred on its origin.
    #[default]
    Box,
    /// A ball of `radius`.
    Sphere,
    /// A solid cylinder of `radius` and `height` along the local y axis, centred.
    Cylinder,
    /// A closed triangle mesh read from `mesh` (OBJ, STL or PLY), in its file's coordinates.
    Mesh,
}

impl ObstacleShape {
    /// Every value, in declaration order.
    pub const ALL: [ObstacleShape; 4] = [ObstacleShape::Box, ObstacleShape::Sphere, ObstacleShape::Cylinder, ObstacleShape::Mesh];

    pub fn as_str(self) -> &'static str {
        self.into()
    }

    fn parse_error(s: &str) -> TidalError {
        let allowed: Vec<&str> = Self::ALL.iter().map(|v| v.as_str()).collect();
        TidalError::Usage(format!("unknown obstacle shape {s:?}; allowed: {}", allowed.join(", ")))
    }

    /// The shape-specific keys this shape requires.
    fn keys(self) -> &'static [&'static str] {
        match self {
            ObstacleShape::Box => &["size"],
            ObstacleShape::Sphere => &["radius"],
            ObstacleShape::Cylinder => &["radius", "height"],
            ObstacleShape::Mesh => &["mesh"],
        }
    }
}

/// One `[[obstacle]]`: a static solid. Lengths in m, angles in degrees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// `box`, `sphere`, `cylinder` or `mesh`.
    pub shape: ObstacleShape,
    /// Box: full edge lengths before `scale`, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[f32; 3]>,
    /// Sphere and cylinder: radius before `scale`, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f32>,
    /// Cylinder: length along the local y axis before `scale`, m (centred on the origin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f32>,
    /// Mesh: an OBJ, STL or PLY file, relative to the scene file's folder (built-in scenes: `scenes/`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<String>,
    /// Where the shape's local origin goes, m.
    #[serde(default)]
    pub translation: [f32; 3],
    /// Euler angles, degrees, applied about x, then y, then z (world axes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[f32; 3]>,
    /// Axis of an axis-angle rotation (normalised; with `angle`, instead of `rotation`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f32; 3]>,
    /// Angle of the axis-angle rotation, degrees (counter-clockwise looking down the axis).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<f32>,
    /// Per-axis scale of the local shape (before rotation), dimensionless.
    #[serde(default = "unit_scale")]
    pub scale: [f32; 3],
    /// Whether the obstacle's boundary particles enter the DFSPH viscosity term (at their velocity).
    #[serde(default)]
    pub slip: Slip,
    /// Kinematic motion: a sine oscillation of the translation (`[obstacle.motion]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<ObstacleMotion>,
    /// Kinematic motion: a sine rotation about a hinge axis (`[obstacle.hinge]`, a flap).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hinge: Option<ObstacleHinge>,
    /// Kinematic motion: keyframed translation and rotation (`[[obstacle.keyframe]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keyframe: Vec<ObstacleKey>,
    /// A rigid body moved by the fluid's forces and gravity (two-way coupling, sim::rigid).
    #[serde(default)]
    pub dynamic: bool,
    /// A dynamic body's density, kg/m^3 (its mass is density times the shape's volume).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f32>,
}

/// `[obstacle.motion]`: the translation oscillates as `amplitude sin(2 pi t / period + phase)`
/// along `axis` about `translation` (a piston wave maker); the same keys and formula as the
/// tank's `[domain.motion]` (phase 0: at `translation`, moving at its peak speed along `axis`).
pub type ObstacleMotion = super::domain::TankMotion;

/// `[obstacle.hinge]`: the obstacle rotates about the line through `pivot` along `axis` by the
/// angle `amplitude_deg sin(2 pi t / period + phase)` from its rest pose (a flap wave maker;
/// phase 0: at rest pose, turning at its peak rate, right-handed about `axis`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleHinge {
    /// Direction of the hinge line (normalised).
    pub axis: [f32; 3],
    /// A point of the hinge line, m (default: the obstacle's `translation`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pivot: Option<[f32; 3]>,
    /// Peak angle, degrees.
    pub amplitude_deg: f32,
    /// Period, s.
    pub period: f32,
    /// Phase at t = 0, degrees.
    #[serde(default)]
    pub phase_deg: f32,
}

impl ObstacleHinge {
    /// Angular frequency, rad/s.
    pub fn omega(&self) -> f64 {
        std::f64::consts::TAU / f64::from(self.period)
    }
}

/// `[[obstacle.keyframe]]`: the pose at `time`; between keys the translation is interpolated
/// linearly and the rotation by slerp; held before the first and after the last.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleKey {
    /// Simulated time, s.
    pub time: f32,
    /// Where the local origin is, m (default: the obstacle's `translation`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translation: Option<[f32; 3]>,
    /// Euler angles, degrees, about x, then y, then z (default: the obstacle's rotation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[f32; 3]>,
    /// Axis-angle rotation instead of `rotation`: axis and degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<f32>,
}

/// Most moving or dynamic obstacles a scene may have, and the highest obstacle index one may
/// have (the renderer reads their poses from a uniform array of this length).
pub const MAX_MOVING: usize = 64;

/// Largest density of a dynamic obstacle, kg/m^3.
pub const MAX_BODY_DENSITY: f32 = 1e5;

fn rotation_of(rotation: Option<[f32; 3]>, axis: Option<[f32; 3]>, angle: Option<f32>) -> glam::Mat3 {
    if let (Some(axis), Some(angle)) = (axis, angle) {
        let a = glam::Vec3::from(axis);
        if a.length() > 0.0 {
            return glam::Mat3::from_axis_angle(a.normalize(), angle.to_radians());
        }
    }
    let r = rotation.unwrap_or([0.0; 3]);
    glam::Mat3::from_rotation_z(r[2].to_radians()) * glam::Mat3::from_rotation_y(r[1].to_radians()) * glam::Mat3::from_rotation_x(r[0].to_radians())
}

/// Checks a rotation given as Euler angles or axis-angle (`prefix` names the table).
fn check_rotation(c: &Section, rotation: Option<[f32; 3]>, axis: Option<[f32; 3]>, angle: Option<f32>) -> Checked {
    if let Some(r) = rotation {
        c.vec3("rotation", r)?;
        if axis.is_some() || angle.is_some() {
            let other = if axis.is_some() { "axis" } else { "angle" };
            return Err(c.err("rotation", format!("give either `rotation` (Euler angles) or `axis` and `angle`, not both (`{other}` is given too)")));
        }
    }
    match (axis, angle) {
        (Some(a), Some(g)) => {
            c.vec3("axis", a)?;
            c.finite("angle", g)?;
            let len = super::check::norm(a.map(f64::from));
            if len.is_nan() || len < 1e-6 || !len.is_finite() {
                return Err(c.err("axis", format!("{} has length {}; allowed: at least 1e-6 (it is normalised)", fmt3(a), fmt_f32(len as f32))));
            }
            Ok(())
        }
        (Some(_), None) => Err(c.err("angle", "`axis` is given without `angle` (degrees)")),
        (None, Some(_)) => Err(c.err("axis", "`angle` is given without `axis`")),
        (None, None) => Ok(()),
    }
}

fn unit_scale() -> [f32; 3] {
    [1.0; 3]
}

/// Largest `|scale|` component and size/radius/height, m (keeps every derived length finite).
const MAX_LENGTH: f32 = 1e6;

impl Obstacle {
    /// The rotation from the shape's local frame to the world: Euler x, then y, then z
    /// (`R = Rz Ry Rx`), or the axis-angle; identity if neither is given.
    pub fn rotation_matrix(&self) -> glam::Mat3 {
        rotation_of(self.rotation, self.axis, self.angle)
    }

    /// Whether it moves (kinematic motion or a dynamic body).
    pub fn moves(&self) -> bool {
        self.motion.is_some() || self.hinge.is_some() || !self.keyframe.is_empty() || self.dynamic
    }

    /// Keyframe `k`'s translation (m) and rotation, the obstacle's own where the key omits them.
    pub fn key_pose(&self, k: &ObstacleKey) -> (glam::Vec3, glam::Mat3) {
        let t = glam::Vec3::from(k.translation.unwrap_or(self.translation));
        let r = if k.rotation.is_some() || k.axis.is_some() { rotation_of(k.rotation, k.axis, k.angle) } else { self.rotation_matrix() };
        (t, r)
    }

    /// Checks the motion keys of obstacle `i` (`prefix` = `obstacle[i]`).
    fn validate_motion(&self, i: usize, prefix: &str) -> Checked {
        let c = Section { prefix };
        if !self.moves() {
            if self.density.is_some() {
                return Err(c.err("density", "is only used by a dynamic obstacle (`dynamic = true`)"));
            }
            return Ok(());
        }
        let what = if self.dynamic { "a dynamic obstacle" } else { "a moving obstacle" };
        if self.shape == ObstacleShape::Mesh && self.dynamic {
            return Err(c.err(
                "shape",
                "\"mesh\" cannot be a dynamic obstacle (tidal computes mass and inertia for boxes, spheres and cylinders); \
                 use one of those, or move the mesh kinematically (`[obstacle.motion]`, `[obstacle.hinge]` or `[[obstacle.keyframe]]`)",
            ));
        }
        if i >= MAX_MOVING {
            return Err(c.err("shape", format!("{what} must be among the first {MAX_MOVING} obstacles (this is obstacle {i})")));
        }
        let kinematic: Vec<&str> = [("motion", self.motion.is_some()), ("hinge", self.hinge.is_some()), ("keyframe", !self.keyframe.is_empty())]
            .into_iter()
            .filter_map(|(k, on)| on.then_some(k))
            .collect();
        if kinematic.len() > 1 {
            return Err(c.err(
                kinematic[0],
                format!(
                    "`{}` and `{}` are given, not both: give one kinematic motion (`[obstacle.motion]`, `[obstacle.hinge]` or `[[obstacle.keyframe]]`)",
                    kinematic[0], kinematic[1]
                ),
            ));
        }
        if self.dynamic {
            if let Some(k) = kinematic.first() {
                return Err(c.err(k, "a dynamic obstacle is moved by the fluid; it takes no kinematic motion (`motion`, `hinge` or `keyframe`)"));
            }
            let Some(d) = self.density else { return Err(c.err("density", "a dynamic obstacle requires `density` (kg/m^3)")) };
            c.positive("density", d)?;
            if d > MAX_BODY_DENSITY {
                return Err(c.err("density", format!("{} is out of range; allowed: 0 < density <= {MAX_BODY_DENSITY} kg/m^3", fmt_f32(d))));
            }
        } else if self.density.is_some() {
            return Err(c.err("density", "is only used by a dynamic obstacle (`dynamic = true`)"));
        }
        if let Some(m) = &self.motion {
            let mp = format!("{prefix}.motion");
            let c = Section { prefix: &mp };
            c.direction("axis", m.axis, "[1, 0, 0]")?;
            c.positive("amplitude", m.amplitude)?;
            if m.amplitude > MAX_LENGTH {
                return Err(c.err("amplitude", format!("{} is out of range; allowed: 0 < amplitude <= {MAX_LENGTH} m", fmt_f32(m.amplitude))));
            }
            c.positive("period", m.period)?;
            c.range("phase_deg", m.phase_deg, -360.0, 360.0, false)?;
        }
        if let Some(hg) = &self.hinge {
            let hp = format!("{prefix}.hinge");
            let c = Section { prefix: &hp };
            c.direction("axis", hg.axis, "[0, 0, 1]")?;
            if let Some(p) = hg.pivot {
                c.vec3("pivot", p)?;
            }
            c.range("amplitude_deg", hg.amplitude_deg, 0.0, 90.0, true)?;
            c.positive("period", hg.period)?;
            c.range("phase_deg", hg.phase_deg, -360.0, 360.0, false)?;
        }
        let mut last: Option<f32> = None;
        for (k, key) in self.keyframe.iter().enumerate() {
            let kp = format!("{prefix}.keyframe[{k}]");
            let c = Section { prefix: &kp };
            c.finite("time", key.time)?;
            if let Some(t) = last {
                if key.time <= t {
                    return Err(c.err("time", format!("{} is not after the previous key's {}; keyframe times must be strictly increasing", fmt_f32(key.time), fmt_f32(t))));
                }
            }
            last = Some(key.time);
            if let Some(t) = key.translation {
                c.vec3("translation", t)?;
            }
            check_rotation(&c, key.rotation, key.axis, key.angle)?;
        }
        Ok(())
    }

    /// The path of `mesh` for a scene from `origin` (a file path, or `builtin:<name>`): relative
    /// to the scene file's folder, or to `scenes/` for a built-in (whose meshes are embedded).
    pub fn mesh_path(&self, origin: &str) -> Option<PathBuf> {
        let m = self.mesh.as_deref()?;
        let p = Path::new(m);
        if p.is_absolute() || origin.starts_with("builtin:") {
            return Some(p.to_path_buf());
        }
        Some(Path::new(origin).parent().unwrap_or(Path::new("")).join(p))
    }

    /// Checks obstacle `i` on its own, then (for meshes) that its file is a closed mesh, then
    /// that it overlaps the domain.
    pub(crate) fn validate(&self, i: usize, scene: &Scene) -> Checked {
        let prefix = format!("obstacle[{i}]");
        let c = Section { prefix: &prefix };
        let shape = self.shape.as_str();
        let given = [("size", self.size.is_some()), ("radius", self.radius.is_some()), ("height", self.height.is_some()), ("mesh", self.mesh.is_some())];
        for (key, present) in given {
            if self.shape.keys().contains(&key) && !present {
                return Err(c.err(key, format!("shape = \"{shape}\" requires `{key}` ({})", describe_key(key))));
            }
        }
        for (key, present) in given {
            if !self.shape.keys().contains(&key) && present {
                return Err(c.err(
                    key,
                    format!("shape = \"{shape}\" does not take `{key}`; its shape keys are: {}", self.shape.keys().join(", ")),
                ));
            }
        }
        if let Some(s) = self.size {
            c.vec3("size", s)?;
            if s.iter().any(|x| !(*x > 0.0 && *x <= MAX_LENGTH)) {
                return Err(c.err("size", format!("{} is out of range; each edge must be > 0 and at most {MAX_LENGTH} m", fmt3(s))));
            }
        }
        for (key, v) in [("radius", self.radius), ("height", self.height)] {
            if let Some(v) = v {
                c.positive(key, v)?;
                if v > MAX_LENGTH {
                    return Err(c.err(key, format!("{} is out of range; allowed: 0 < value <= {MAX_LENGTH} m", fmt_f32(v))));
                }
            }
        }
        if let Some(m) = &self.mesh {
            if m.trim().is_empty() {
                return Err(c.err("mesh", "must name a mesh file: .obj, .stl or .ply (relative to the scene file's folder)"));
            }
        }
        c.vec3("translation", self.translation)?;
        c.vec3("scale", self.scale)?;
        if self.scale.iter().any(|x| !(*x > 0.0 && *x <= MAX_LENGTH)) {
            return Err(c.err("scale", format!("{} is out of range; each component must be > 0 and at most {MAX_LENGTH}", fmt3(self.scale))));
        }
        let [sx, sy, sz] = self.scale;
        match self.shape {
            ObstacleShape::Sphere if !(sx == sy && sy == sz) => {
                return Err(c.err(
                    "scale",
                    format!("{}: a sphere takes a uniform scale (an ellipsoid is not supported; use shape = \"mesh\")", fmt3(self.scale)),
                ));
            }
            ObstacleShape::Cylinder if sx != sz => {
                return Err(c.err(
                    "scale",
                    format!("{}: a cylinder takes the same x and z scale (an elliptic cylinder is not supported; use shape = \"mesh\")", fmt3(self.scale)),
                ));
            }
            _ => {}
        }
        check_rotation(&c, self.rotation, self.axis, self.angle)?;
        self.validate_motion(i, &prefix)?;
        if scene.simulation.solver == Solver::Wcsph {
            return Err(invalid(
                "simulation.solver",
                format!(
                    "\"wcsph\" cannot simulate obstacles ({prefix} is one): its walls are a continuum force on the domain box only; \
                     use simulation.solver = \"dfsph\" (boundary particles)"
                ),
            ));
        }
        let solid = crate::sim::obstacle::Solid::new(self, i, &scene.origin).map_err(|e| c.err(e.field, e.msg))?;
        let (lo, hi) = solid.aabb();
        let d = &scene.domain;
        if (0..3).any(|a| hi[a] <= d.min[a] || lo[a] >= d.max[a]) {
            return Err(invalid(
                prefix,
                format!(
                    "lies outside the domain: its bounds {} .. {} do not overlap the domain {} .. {}; an obstacle must overlap the domain",
                    fmt3(lo.into()),
                    fmt3(hi.into()),
                    fmt3(d.min),
                    fmt3(d.max)
                ),
            ));
        }
        Ok(())
    }
}

fn describe_key(key: &str) -> &'static str {
    match key {
        "size" => "3 edge lengths, m",
        "radius" => "m",
        "height" => "m, along the local y axis",
        _ => "an .obj, .stl or .ply file, relative to the scene file's folder",
    }
}

/// Every obstacle.
pub(crate) fn validate_obstacles(scene: &Scene) -> Checked {
    scene.obstacle.iter().enumerate().try_for_each(|(i, o)| o.validate(i, scene))
}
