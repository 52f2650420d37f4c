//! `[camera]`: a pinhole camera, still or moving, and the checks that keep its view basis well
//! defined at every frame. A move is either `[[camera.key]]` keyframes (time, position, target,
//! field of view) joined by a Catmull-Rom spline, or `[camera.orbit]`, a turntable around the
//! target; `CameraCfg::pose_at` gives the camera of a simulated time.

use serde::{Deserialize, Serialize};
use smart_default::SmartDefault;

use super::check::{fmt3, fmt_approx, fmt_f32, invalid, norm, Checked, Section};
use super::{Domain, Scene};

/// `[camera]`, m and degrees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, SmartDefault)]
#[serde(default, deny_unknown_fields)]
pub struct CameraCfg {
    /// Eye position; derived from the domain when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<[f32; 3]>,
    /// Look-at point; the domain centre when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<[f32; 3]>,
    #[default([0.0, 1.0, 0.0])]
    pub up: [f32; 3],
    /// Vertical field of view, degrees.
    #[default = 40.0]
    pub fov_deg: f32,
    /// Keyframes of a camera move (`[[camera.key]]`), in time order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub key: Vec<CameraKey>,
    /// A turntable around the target (`camera.orbit = { period = 6 }`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orbit: Option<Orbit>,
}

/// One keyframe of a camera move.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKey {
    /// Simulated time, s (frame f is at f / output.fps).
    pub time: f32,
    /// Eye, m.
    pub position: [f32; 3],
    /// Look-at point, m; `camera.target` (or the domain centre) when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<[f32; 3]>,
    /// Vertical field of view, degrees; `camera.fov_deg` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_deg: Option<f32>,
}

/// A turntable: the eye circles the target about the vertical axis through it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Orbit {
    /// Time for one full turn, s (counter-clockwise seen from above).
    pub period: f32,
    /// Horizontal distance from the target, m; that of the derived default eye when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f32>,
    /// Eye height above the target, m; that of the derived default eye when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f32>,
}

/// Where the camera is at one time: eye and target (m) and vertical field of view (degrees).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub eye: [f32; 3],
    pub target: [f32; 3],
    pub fov_deg: f32,
}

/// Direction from the target to a derived eye: front-right-above.
const EYE_DIR: [f32; 3] = [0.9, 0.6, 1.2];

/// Shortest `up` accepted: it is normalised in 32-bit floats.
const MIN_UP: f64 = 1e-6;
/// Smallest sine of the angle between `up` and the viewing direction (about 0.06 degrees).
const MIN_SIN: f64 = 1e-3;
/// Smallest eye-target distance, relative to the domain's bounding-sphere radius.
const MIN_DISTANCE: f64 = 1e-6;
/// Frames whose camera a moving camera's validation checks, at most (evenly spread beyond).
const MAX_CHECKED_FRAMES: u64 = 1_000_000;
/// Field of view range, degrees.
const FOV_RANGE: (f32, f32) = (5.0, 150.0);

/// The simulated time of frame `frame` at `fps` frames per second, s: the time a frame's
/// camera is evaluated at, computed the same way by every run (whole, in pieces, from a cache).
pub fn frame_time(frame: u32, fps: f32) -> f64 {
    f64::from(frame) / f64::from(fps)
}

/// Catmull-Rom interpolation of keyed values at time `t`, in Hermite form on non-uniform times:
/// at an interior key i the tangent is `(p[i+1] - p[i-1]) / (t[i+1] - t[i-1])` (units per
/// second), at the first and last key it is zero, and outside the keys the value is held. So the
/// path passes through every key, its velocity is continuous everywhere (the clamped ends ease in
/// and out and meet the holds with zero velocity), one key is a still camera and two keys are a
/// smoothstep between them. Each segment is written `p[i] + ...`, so equal keys give exactly that
/// value.
pub fn catmull_rom<const D: usize>(keys: &[(f64, [f64; D])], t: f64) -> [f64; D] {
    let n = keys.len();
    if n == 0 {
        return [0.0; D];
    }
    if n == 1 || t <= keys[0].0 {
        return keys[0].1;
    }
    if t >= keys[n - 1].0 {
        return keys[n - 1].1;
    }
    // The segment [t_i, t_i+1) holding t.
    let i = keys.partition_point(|k| k.0 <= t).saturating_sub(1).min(n - 2);
    let tangent = |k: usize| -> [f64; D] {
        if k == 0 || k == n - 1 {
            return [0.0; D];
        }
        let dt = keys[k + 1].0 - keys[k - 1].0;
        std::array::from_fn(|d| (keys[k + 1].1[d] - keys[k - 1].1[d]) / dt)
    };
    let (t0, p0) = keys[i];
    let (t1, p1) = keys[i + 1];
    let h = t1 - t0;
    let s = (t - t0) / h;
    let (s2, s3) = (s * s, s * s * s);
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let (m0, m1) = (tangent(i), tangent(i + 1));
    std::array::from_fn(|d| p0[d] + h01 * (p1[d] - p0[d]) + h * (h10 * m0[d] + h11 * m1[d]))
}

fn f64x3(v: [f32; 3]) -> [f64; 3] {
    v.map(f64::from)
}

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

impl CameraCfg {
    /// (eye, target), m, of the still camera. The target defaults to the domain centre; the eye
    /// defaults to a point on the front-right-above diagonal far enough that the domain's
    /// bounding sphere fits the vertical field of view (with 10% margin).
    pub fn resolved(&self, domain: &Domain) -> ([f32; 3], [f32; 3]) {
        let target = self.target_or_centre(domain);
        let eye = self.position.unwrap_or_else(|| {
            let ext = [0, 1, 2].map(|a| domain.max[a] - domain.min[a]);
            let radius = 0.5 * (ext[0] * ext[0] + ext[1] * ext[1] + ext[2] * ext[2]).sqrt();
            let half = (0.5 * self.fov_deg.clamp(FOV_RANGE.0, FOV_RANGE.1)).to_radians();
            let dist = 1.1 * radius / half.sin();
            let len = (EYE_DIR[0] * EYE_DIR[0] + EYE_DIR[1] * EYE_DIR[1] + EYE_DIR[2] * EYE_DIR[2]).sqrt();
            [0, 1, 2].map(|a| target[a] + EYE_DIR[a] / len * dist)
        });
        (eye, target)
    }

    fn target_or_centre(&self, domain: &Domain) -> [f32; 3] {
        self.target.unwrap_or_else(|| [0, 1, 2].map(|a| 0.5 * (domain.min[a] + domain.max[a])))
    }

    /// Whether the camera moves (keyframes or an orbit).
    pub fn moves(&self) -> bool {
        !self.key.is_empty() || self.orbit.is_some()
    }

    /// The camera at simulated time `t` (s): the still camera, the keyframe spline, or the orbit.
    pub fn pose_at(&self, domain: &Domain, t: f64) -> Pose {
        if let Some(o) = &self.orbit {
            let (eye0, target) = self.resolved(domain);
            let d = [0, 1, 2].map(|a| f64::from(eye0[a]) - f64::from(target[a]));
            let radius = o.radius.map(f64::from).unwrap_or_else(|| d[0].hypot(d[2]));
            let height = o.height.map(f64::from).unwrap_or(d[1]);
            // Start where the derived eye is (angle about +y, measured from +z towards +x).
            let phase = d[0].atan2(d[2]) + std::f64::consts::TAU * (t / f64::from(o.period)).fract();
            let tg = f64x3(target);
            let eye = [tg[0] + radius * phase.sin(), tg[1] + height, tg[2] + radius * phase.cos()];
            return Pose { eye: f32x3(eye), target, fov_deg: self.fov_deg };
        }
        if self.key.is_empty() {
            let (eye, target) = self.resolved(domain);
            return Pose { eye, target, fov_deg: self.fov_deg };
        }
        let target = self.target_or_centre(domain);
        let keys: Vec<(f64, [f64; 7])> = self
            .key
            .iter()
            .map(|k| {
                let (p, g) = (k.position, k.target.unwrap_or(target));
                let fov = k.fov_deg.unwrap_or(self.fov_deg);
                (f64::from(k.time), [p[0], p[1], p[2], g[0], g[1], g[2], fov].map(f64::from))
            })
            .collect();
        let v = catmull_rom(&keys, t);
        Pose { eye: f32x3([v[0], v[1], v[2]]), target: f32x3([v[3], v[4], v[5]]), fov_deg: v[6] as f32 }
    }

    pub(crate) fn validate(&self, scene: &Scene) -> Checked {
        let c = Section { prefix: "camera" };
        if let Some(p) = self.position {
            c.vec3("position", p)?;
        }
        if let Some(t) = self.target {
            c.vec3("target", t)?;
        }
        c.vec3("up", self.up)?;
        c.range("fov_deg", self.fov_deg, FOV_RANGE.0, FOV_RANGE.1, false)?;
        let up = self.up.map(f64::from);
        if norm(up) < MIN_UP {
            return Err(c.err(
                "up",
                format!(
                    "{} is not a usable direction: its length {} is below {MIN_UP:e}; give a vector such as [0, 1, 0]",
                    fmt3(self.up),
                    fmt_approx(norm(up))
                ),
            ));
        }
        if !self.moves() {
            let (eye, target) = self.resolved(&scene.domain);
            // The key to blame for a bad eye-target pair: the one the scene gives.
            let placed = if self.position.is_some() || self.target.is_none() { "camera.position" } else { "camera.target" };
            return self.check_view(scene, Pose { eye, target, fov_deg: self.fov_deg }, placed, "");
        }
        self.validate_move(scene)
    }

    /// The keys and orbit themselves, then the camera of every frame (or of a million frames
    /// spread evenly over a longer clip).
    fn validate_move(&self, scene: &Scene) -> Checked {
        let moving = if self.orbit.is_some() { "camera.orbit" } else { "camera.key" };
        if self.orbit.is_some() && !self.key.is_empty() {
            return Err(invalid(
                "camera.orbit",
                "camera.orbit and [[camera.key]] both describe the camera's motion; give one of them",
            ));
        }
        if self.position.is_some() {
            return Err(invalid(
                "camera.position",
                format!("is not used when {moving} moves the camera; remove it (the move gives the eye at every time)"),
            ));
        }
        if let Some(o) = &self.orbit {
            let s = Section { prefix: "camera.orbit" };
            s.positive("period", o.period)?;
            if let Some(r) = o.radius {
                s.positive("radius", r)?;
            }
            if let Some(h) = o.height {
                s.finite("height", h)?;
            }
        }
        for (i, k) in self.key.iter().enumerate() {
            let prefix = format!("camera.key[{i}]");
            let s = Section { prefix: &prefix };
            s.finite("time", k.time)?;
            s.vec3("position", k.position)?;
            if let Some(t) = k.target {
                s.vec3("target", t)?;
            }
            if let Some(f) = k.fov_deg {
                s.range("fov_deg", f, FOV_RANGE.0, FOV_RANGE.1, false)?;
            }
            if i > 0 && k.time <= self.key[i - 1].time {
                let what = if k.time == self.key[i - 1].time { "is the same time as" } else { "comes before" };
                return Err(s.err(
                    "time",
                    format!(
                        "{} s {what} camera.key[{}].time = {} s; keys must be sorted by time, no two at the same time",
                        fmt_f32(k.time),
                        i - 1,
                        fmt_f32(self.key[i - 1].time)
                    ),
                ));
            }
        }
        let frames = u64::from(scene.output.frames);
        let stride = frames.div_ceil(MAX_CHECKED_FRAMES).max(1);
        let mut f = 0u64;
        while f < frames {
            let frame = f as u32;
            let t = frame_time(frame, scene.output.fps);
            let pose = self.pose_at(&scene.domain, t);
            let at = format!(" at frame {frame} (t = {} s)", fmt_approx(t));
            self.check_view(scene, pose, moving, &at)?;
            if !(FOV_RANGE.0..=FOV_RANGE.1).contains(&pose.fov_deg) {
                return Err(invalid(
                    moving,
                    format!(
                        "the interpolated fov_deg{at} is {}, outside {}..={} (the spline overshoots between keys); \
                         space the keys' fields of view or times more evenly",
                        fmt_approx(f64::from(pose.fov_deg)),
                        FOV_RANGE.0,
                        FOV_RANGE.1
                    ),
                ));
            }
            f += stride;
        }
        Ok(())
    }

    /// A camera pose the renderer can use: eye off the target (finite in 32-bit floats) and
    /// `up` off the viewing direction. `placed` is the key to blame for a bad eye-target pair,
    /// `at` says which frame (empty for a still camera).
    fn check_view(&self, scene: &Scene, pose: Pose, placed: &str, at: &str) -> Checked {
        let (eye, target) = (pose.eye, pose.target);
        let up = self.up.map(f64::from);
        let gap32 = [0, 1, 2].map(|a| target[a] - eye[a]);
        if !gap32.iter().all(|g| g.is_finite()) || !(gap32[0] * gap32[0] + gap32[1] * gap32[1] + gap32[2] * gap32[2]).is_finite() {
            return Err(invalid(
                placed,
                format!("the camera{at} at {} is too far from its target {} for 32-bit floats", fmt3(eye), fmt3(target)),
            ));
        }
        let view = [0, 1, 2].map(|a| f64::from(target[a]) - f64::from(eye[a]));
        let dist = norm(view);
        let radius = scene.domain.radius();
        if dist <= MIN_DISTANCE * radius {
            return Err(invalid(
                placed,
                format!(
                    "the camera{at} at {} sits on its target {} (distance {} m; at least {MIN_DISTANCE:e} of the domain's radius {} m)",
                    fmt3(eye),
                    fmt3(target),
                    fmt_approx(dist),
                    fmt_approx(radius)
                ),
            ));
        }
        let cross = [
            view[1] * up[2] - view[2] * up[1],
            view[2] * up[0] - view[0] * up[2],
            view[0] * up[1] - view[1] * up[0],
        ];
        if norm(cross) < MIN_SIN * dist * norm(up) {
            let msg = format!(
                "{} is parallel to the viewing direction {}{at} (within {:.2} degrees); choose another up vector or {}",
                fmt3(self.up),
                fmt3(gap32),
                MIN_SIN.asin().to_degrees(),
                if at.is_empty() { "camera.position" } else { "another camera path" }
            );
            return Err(if at.is_empty() { invalid("camera.up", msg) } else { invalid(placed, format!("camera.up {msg}")) });
        }
        Ok(())
    }
}
