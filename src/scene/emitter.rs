//! `[[emitter]]` and `[[drain]]`: fluid that enters the domain through a rectangle or a disc at a
//! speed along its normal between a start and a stop time, and leaves it through a box. The
//! emitter's rate is implied: one layer of the fluid's lattice (spacing s) every s / speed
//! seconds, so `rate = points per layer * speed / s`, about `area * speed / s^3` particles per
//! second (the flow of fluid at rest density through the opening). `sim::flow` runs them.

use serde::{Deserialize, Serialize};
use strum::{Display, EnumString, IntoStaticStr};

use super::check::{fmt3, fmt_f32, invalid, Checked, Section};
use super::{Scene, Solver};
use crate::error::TidalError;

/// The opening of an emitter (`emitter[i].shape`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[derive(Display, EnumString, IntoStaticStr)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case", parse_err_ty = TidalError, parse_err_fn = EmitterShape::parse_error)]
pub enum EmitterShape {
    /// A rectangle of edge lengths `size`, centred on `center`, in the plane normal to `normal`.
    #[default]
    Rectangle,
    /// A disc of `radius`, centred on `center`, in the plane normal to `normal`.
    Disc,
}

impl EmitterShape {
    fn parse_error(s: &str) -> TidalError {
        TidalError::Usage(format!("unknown emitter shape {s:?}; allowed: rectangle, disc"))
    }

    pub fn as_str(self) -> &'static str {
        self.into()
    }
}

/// One `[[emitter]]`. Lengths in m, times in s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Emitter {
    /// `rectangle` or `disc`.
    #[serde(default)]
    pub shape: EmitterShape,
    /// Centre of the opening, m.
    pub center: [f32; 3],
    /// Direction of emission (normalised).
    pub normal: [f32; 3],
    /// Rectangle: edge lengths [along `tangent`, along normal x tangent], m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[f32; 2]>,
    /// Disc: radius, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f32>,
    /// Rectangle: the direction of `size[0]` (projected into the opening's plane); default: the
    /// normal x y (or normal x x when the normal is along y).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tangent: Option<[f32; 3]>,
    /// Speed of the emitted fluid along `normal`, m/s.
    pub speed: f32,
    /// Time of the first layer, s.
    #[serde(default)]
    pub start: f32,
    /// No layer is emitted at or after this time, s; default: never stops.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<f32>,
}

/// One `[[drain]]`: a box whose particles are removed (min <= x <= max on every axis), m.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drain {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

/// Largest emitter length (size, radius), m, and speed, m/s.
const MAX_LENGTH: f32 = 1e4;
const MAX_SPEED: f32 = 1e3;

/// The opening's orthonormal frame (tangent u, bitangent v = n x u, normal n).
pub fn frame(normal: [f32; 3], tangent: Option<[f32; 3]>) -> ([f32; 3], [f32; 3], [f32; 3]) {
    let n = glam::Vec3::from(normal).normalize_or_zero();
    let project = |t: glam::Vec3| (t - n * t.dot(n)).normalize_or_zero();
    let mut u = tangent.map(|t| project(glam::Vec3::from(t))).unwrap_or(glam::Vec3::ZERO);
    if u == glam::Vec3::ZERO {
        let r = if n.y.abs() > 0.9 { glam::Vec3::X } else { glam::Vec3::Y };
        u = n.cross(r).normalize_or_zero();
    }
    let v = n.cross(u);
    (u.into(), v.into(), n.into())
}

impl Emitter {
    /// The lattice points of one layer, as offsets from `center` in world coordinates, m: a
    /// square lattice of spacing `s` in the opening's plane, cell-centred on the centre, whose
    /// points lie inside the rectangle or disc. Row-major (v outer, u inner): the slot order.
    pub fn points(&self, s: f32) -> Vec<[f32; 3]> {
        let (u, v, _) = frame(self.normal, self.tangent);
        let (u, v) = (glam::Vec3::from(u), glam::Vec3::from(v));
        let (nu, nv, r2) = match self.shape {
            EmitterShape::Rectangle => {
                let sz = self.size.unwrap_or([0.0; 2]);
                (((sz[0] / s).round() as i64).max(1), ((sz[1] / s).round() as i64).max(1), None)
            }
            EmitterShape::Disc => {
                let r = self.radius.unwrap_or(0.0);
                let m = ((2.0 * r / s).round() as i64).max(1);
                (m, m, Some(r * r))
            }
        };
        let mut out = Vec::new();
        if nu * nv > 1 << 24 {
            return out;
        }
        for j in 0..nv {
            for i in 0..nu {
                let a = (i as f32 + 0.5 - nu as f32 * 0.5) * s;
                let b = (j as f32 + 0.5 - nv as f32 * 0.5) * s;
                if let Some(r2) = r2 {
                    if a * a + b * b > r2 {
                        continue;
                    }
                }
                out.push((u * a + v * b).into());
            }
        }
        out
    }

    /// The interval between layers, s: one spacing at `speed`.
    pub fn period(&self, s: f32) -> f64 {
        f64::from(s) / f64::from(self.speed)
    }

    /// Layers emitted by time `t` (s): layer k is due at `start + k s / speed`, and only those
    /// due before `stop`.
    pub fn layers_by(&self, t: f64, s: f32) -> u64 {
        let start = f64::from(self.start);
        if t < start {
            return 0;
        }
        let due = ((t - start) / self.period(s)).floor() as u64 + 1;
        match self.stop {
            Some(stop) => due.min(self.layers_total(f64::from(stop), s)),
            None => due,
        }
    }

    /// Layers due strictly before `stop` (s).
    fn layers_total(&self, stop: f64, s: f32) -> u64 {
        let start = f64::from(self.start);
        if stop <= start {
            return 0;
        }
        ((stop - start) / self.period(s)).ceil() as u64
    }

    /// Particles per second this emitter adds while it runs.
    pub fn rate(&self, s: f32) -> f64 {
        self.points(s).len() as f64 / self.period(s)
    }

    fn validate(&self, i: usize, scene: &Scene) -> Checked {
        let prefix = format!("emitter[{i}]");
        let c = Section { prefix: &prefix };
        let shape = self.shape.as_str();
        match self.shape {
            EmitterShape::Rectangle => {
                let Some(sz) = self.size else { return Err(c.err("size", "shape = \"rectangle\" requires `size` (2 edge lengths, m)")) };
                if self.radius.is_some() {
                    return Err(c.err("radius", "shape = \"rectangle\" does not take `radius`; its shape key is `size`"));
                }
                if sz.iter().any(|x| !(*x > 0.0 && *x <= MAX_LENGTH)) {
                    return Err(c.err("size", format!("[{}, {}] is out of range; each edge must be > 0 and at most {MAX_LENGTH} m", fmt_f32(sz[0]), fmt_f32(sz[1]))));
                }
            }
            EmitterShape::Disc => {
                let Some(r) = self.radius else { return Err(c.err("radius", "shape = \"disc\" requires `radius` (m)")) };
                if self.size.is_some() || self.tangent.is_some() {
                    let k = if self.size.is_some() { "size" } else { "tangent" };
                    return Err(c.err(k, format!("shape = \"disc\" does not take `{k}`; its shape key is `radius`")));
                }
                c.range("radius", r, 0.0, MAX_LENGTH, true)?;
            }
        }
        c.vec3("center", self.center)?;
        c.vec3("normal", self.normal)?;
        let len = super::check::norm(self.normal.map(f64::from));
        if len.is_nan() || len < 1e-6 {
            return Err(c.err("normal", format!("{} has length {}; allowed: at least 1e-6 (it is normalised)", fmt3(self.normal), fmt_f32(len as f32))));
        }
        if let Some(t) = self.tangent {
            c.vec3("tangent", t)?;
            let (n, tv) = (glam::Vec3::from(self.normal).normalize(), glam::Vec3::from(t));
            if (tv - n * tv.dot(n)).length() < 1e-6 {
                return Err(c.err("tangent", format!("{} is parallel to the normal {}; it must have a component in the opening's plane", fmt3(t), fmt3(self.normal))));
            }
        }
        c.range("speed", self.speed, 0.0, MAX_SPEED, true)?;
        c.range("start", self.start, 0.0, 1e6, false)?;
        if let Some(stop) = self.stop {
            c.finite("stop", stop)?;
            if stop <= self.start {
                return Err(c.err("stop", format!("{} is not after start = {}; allowed: stop > start (s)", fmt_f32(stop), fmt_f32(self.start))));
            }
        }
        let s = scene.spacing();
        let pts = self.points(s);
        if pts.is_empty() {
            return Err(invalid(prefix, format!("the {shape} holds no point of the lattice at spacing {} m; make it larger (or refine {})", fmt_f32(s), scene.resolution_key())));
        }
        let d = &scene.domain;
        let inside = |p: glam::Vec3| (0..3).all(|a| p[a] > d.min[a] && p[a] < d.max[a]);
        let ctr = glam::Vec3::from(self.center);
        if let Some(p) = pts.iter().map(|p| ctr + glam::Vec3::from(*p)).find(|p| !inside(*p)) {
            return Err(invalid(
                prefix,
                format!("the {shape}'s lattice point {} lies outside the domain {} .. {}; the opening must lie inside the domain", fmt3(p.into()), fmt3(d.min), fmt3(d.max)),
            ));
        }
        Ok(())
    }
}

impl Drain {
    /// Whether `p` (m) is inside the box (bounds included). The WGSL twin: shaders/sim/drain.wgsl.
    pub fn contains(&self, p: [f32; 3]) -> bool {
        (0..3).all(|a| p[a] >= self.min[a] && p[a] <= self.max[a])
    }

    fn validate(&self, i: usize) -> Checked {
        let prefix = format!("drain[{i}]");
        let c = Section { prefix: &prefix };
        c.vec3("min", self.min)?;
        c.vec3("max", self.max)?;
        if (0..3).any(|a| self.max[a] <= self.min[a]) {
            return Err(c.err("max", format!("{} must exceed min = {} on every axis", fmt3(self.max), fmt3(self.min))));
        }
        Ok(())
    }
}

/// Most drains and emitters a scene may have (they are looped over per particle).
pub const MAX_DRAINS: usize = 16;
pub const MAX_EMITTERS: usize = 64;

/// Every emitter and drain, and what they need of the rest of the scene.
pub(crate) fn validate_flow(scene: &Scene) -> Checked {
    if let Some(m) = scene.simulation.max_particles {
        let n = scene.particle_count() as u64;
        if u64::from(m) < n || u64::from(m) > super::MAX_PARTICLES {
            return Err(invalid(
                "simulation.max_particles",
                format!("{m} is out of range; allowed: the initial particle count ({n}) ..= {}", super::MAX_PARTICLES),
            ));
        }
    }
    if scene.emitter.is_empty() && scene.drain.is_empty() {
        return Ok(());
    }
    if scene.emitter.len() > MAX_EMITTERS {
        return Err(invalid("emitter", format!("{} emitters; at most {MAX_EMITTERS} are allowed", scene.emitter.len())));
    }
    if scene.drain.len() > MAX_DRAINS {
        return Err(invalid("drain", format!("{} drains; at most {MAX_DRAINS} are allowed", scene.drain.len())));
    }
    let what = if scene.emitter.is_empty() { "drains" } else { "emitters" };
    if scene.simulation.solver == Solver::Wcsph {
        return Err(invalid("simulation.solver", format!("\"wcsph\" cannot run {what} (a changing particle count); use simulation.solver = \"dfsph\"")));
    }
    if scene.diffuse.enabled {
        return Err(invalid("diffuse.enabled", format!("spray, foam and bubbles do not run with {what} yet (a changing particle count); set diffuse.enabled = false")));
    }
    if scene.simulation.hashing != super::Hashing::Gpu {
        return Err(invalid("simulation.hashing", format!("the CPU hashing does not run with {what} (a changing particle count); use simulation.hashing = \"gpu\"")));
    }
    for (i, e) in scene.emitter.iter().enumerate() {
        e.validate(i, scene)?;
    }
    for (i, d) in scene.drain.iter().enumerate() {
        d.validate(i)?;
    }
    Ok(())
}

impl Scene {
    /// Particles the emitters add before they stop, or before the run's last frame ends
    /// (`output.frames / fps`), whichever is first.
    pub fn emitted_count(&self) -> u64 {
        let s = self.spacing();
        let end = f64::from(self.output.frames) / f64::from(self.output.fps);
        self.emitter.iter().map(|e| e.points(s).len() as u64 * e.layers_by(end, s)).sum()
    }

    /// The particle buffers' capacity: `simulation.max_particles`, or the initial count plus
    /// `emitted_count` (capped at `MAX_PARTICLES`). Without emitters, the initial count.
    pub fn max_particles(&self) -> u64 {
        let n = self.particle_count() as u64;
        if self.emitter.is_empty() {
            return n;
        }
        match self.simulation.max_particles {
            Some(m) => u64::from(m),
            None => (n + self.emitted_count()).min(super::MAX_PARTICLES),
        }
    }
}
