//! Scene files: the TOML format (documented key by key in `scenes/README.md`), `--set`
//! overrides, validation with field-named errors, the built-in scenes, and lattice sampling of
//! the `[[fluid]]` blocks into initial particles (the paper's cube-drop set-up and friends).
//!
//! The serde structs are the schema: one struct per table, in a file per section with its
//! `validate`; their field lists, types and defaults drive parsing, `--set`, error wording
//! (`shape`, `messages`) and the test that `scenes/README.md` documents every key.

mod camera;
mod check;
mod de;
mod diffuse;
mod domain;
pub mod emitter;
mod enums;
mod fluid;
pub mod json;
mod material;
mod mesh;
mod messages;
pub mod obstacle;
mod output;
mod overrides;
mod render;
mod sample;
pub mod shape;
mod simulation;
mod source;

use std::path::Path;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

pub use camera::{catmull_rom, frame_time, CameraCfg, CameraKey, Orbit, Pose};
pub use diffuse::DiffuseCfg;
pub use domain::{Domain, FaceSlip, TankMotion};
pub use emitter::{Drain, Emitter, EmitterShape};
pub use enums::{Backend, ExportFormat, Hashing, MeshFormat, Pass, Slip, Smoothing, Solver, SurfaceTensionModel, WallPressure};
pub use fluid::FluidBlock;
pub use material::Material;
pub use mesh::MeshCfg;
pub use obstacle::{Obstacle, ObstacleShape};
pub use output::OutputCfg;
pub use overrides::Override;
pub use render::RenderCfg;
pub use simulation::{force_limit, h_range, SimulationCfg};
pub use source::MAX_SCENE_BYTES;

use crate::error::{Result, TidalError};
use check::{invalid, Checked};
/// A count with thousands separators: `1,048,576`.
pub use check::fmt_count;

/// Largest particle count a scene may ask for (device buffer limits are checked elsewhere).
pub const MAX_PARTICLES: u64 = 200_000_000;
/// Largest grid cell count (cell ids are 32-bit on the GPU; device limits are checked elsewhere).
pub const MAX_CELLS: u64 = u32::MAX as u64;
/// Largest number of substeps one frame may need.
pub const MAX_SUBSTEPS: u64 = 1_000_000;

/// A complete, validated scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Used in output paths (`<dir>/<name>/<pass>/`); ASCII letters, digits, `-`, `_`, `.`.
    /// Defaults to the file stem or the built-in's name.
    #[serde(default)]
    pub name: String,
    /// The file path, or `builtin:<name>`.
    #[serde(skip)]
    pub origin: String,
    /// (dotted path, origin) of every overridden key, for error messages; later entries win.
    #[serde(skip)]
    pub overridden: Vec<(String, String)>,
    /// What loading noticed but did not reject (a SPlisHSPlasH scene's unused keys); the CLI
    /// prints them, the library does not.
    #[serde(skip)]
    pub warnings: Vec<String>,
    #[serde(default)]
    pub description: String,
    pub domain: Domain,
    pub fluid: Vec<FluidBlock>,
    /// Static obstacles (`[[obstacle]]`, src/scene/obstacle.rs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacle: Vec<Obstacle>,
    /// Fluid sources and sinks (`[[emitter]]`, `[[drain]]`, src/scene/emitter.rs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub emitter: Vec<Emitter>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub drain: Vec<Drain>,
    #[serde(default)]
    pub simulation: SimulationCfg,
    #[serde(default)]
    pub material: Material,
    #[serde(default)]
    pub output: OutputCfg,
    /// Surface meshes of `--export mesh`.
    #[serde(default)]
    pub mesh: MeshCfg,
    #[serde(default)]
    pub render: RenderCfg,
    #[serde(default)]
    pub camera: CameraCfg,
    /// Spray, foam and bubbles (Ihmsen et al. 2012).
    #[serde(default)]
    pub diffuse: DiffuseCfg,
}

/// Initial particle state, in sampling order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sampled {
    /// m.
    pub pos: Vec<[f32; 3]>,
    /// m/s.
    pub vel: Vec<[f32; 3]>,
}

/// The uniform grid over the domain: cells of edge `cell`, `ceil(extent / cell)` (at least 1)
/// per axis, counted without overflow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Cell edge, m.
    pub cell: f32,
    /// Cells per axis (saturating at `u64::MAX`).
    pub dims: [u64; 3],
    /// Their product; `None` if it overflows `u64`.
    pub cells: Option<u64>,
    /// Cells per axis and in all, as floats (the real magnitude, for messages).
    pub approx_dims: [f64; 3],
    pub approx_cells: f64,
}

impl Grid {
    pub fn new(min: [f32; 3], max: [f32; 3], cell: f32) -> Grid {
        let mut approx_dims = [1.0f64; 3];
        for (a, d) in approx_dims.iter_mut().enumerate() {
            let k = ((max[a] - min[a]) / cell).ceil();
            if k >= 1.0 {
                *d = f64::from(k);
            }
        }
        let dims = approx_dims.map(|k| k as u64);
        let cells = dims[0].checked_mul(dims[1]).and_then(|c| c.checked_mul(dims[2]));
        Grid { cell, dims, cells, approx_dims, approx_cells: approx_dims.iter().product() }
    }

    /// `[nx, ny, nz, nx * ny * nz]` as the GPU's 32-bit values (saturating; exact for a
    /// validated scene, whose cell count is at most `MAX_CELLS`).
    pub fn dims_u32(&self) -> [u32; 4] {
        let c = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
        [c(self.dims[0]), c(self.dims[1]), c(self.dims[2]), c(self.cells.unwrap_or(u64::MAX))]
    }
}

const BUILTINS: &[(&str, &str)] = &[
    ("cube_drop", include_str!("../../scenes/cube_drop.toml")),
    ("dam_break", include_str!("../../scenes/dam_break.toml")),
    ("tiny", include_str!("../../scenes/tiny.toml")),
    ("pool", include_str!("../../scenes/pool.toml")),
    ("droplet", include_str!("../../scenes/droplet.toml")),
    ("obstacle_dam", include_str!("../../scenes/obstacle_dam.toml")),
    ("bunny_bath", include_str!("../../scenes/bunny_bath.toml")),
    ("wave_tank", include_str!("../../scenes/wave_tank.toml")),
    ("floating", include_str!("../../scenes/floating.toml")),
    ("fountain", include_str!("../../scenes/fountain.toml")),
];

const BUILTIN_NAMES: &[&str] = &["cube_drop", "dam_break", "tiny", "pool", "droplet", "obstacle_dam", "bunny_bath", "wave_tank", "floating", "fountain"];

/// Rewrites every float (all of them f32 in a scene) as the shortest decimal that reads back as
/// the same f32, so written scenes say `0.35` rather than `0.3499999940395355`.
fn shortest_floats(v: &mut Value) {
    match v {
        Value::Float(f) => {
            let short = (*f as f32).to_string();
            if let Ok(g) = short.parse::<f64>() {
                *f = g;
            }
        }
        Value::Array(a) => a.iter_mut().for_each(shortest_floats),
        Value::Table(t) => t.iter_mut().for_each(|(_, x)| shortest_floats(x)),
        _ => {}
    }
}

/// Writes a document in the schema's key order: a table's plain keys, then its tables
/// (`[a.b]`) and lists of tables (`[[a.b]]`).
fn write_document(doc: &Table, shape: &shape::Shape) -> String {
    fn table(out: &mut String, t: &Table, shape: &shape::Shape, path: &str) {
        let fields = match shape {
            shape::Shape::Table(f) => f.as_slice(),
            _ => &[],
        };
        let key = |name: &str| messages::show_key(name);
        let sub = |name: &str| if path.is_empty() { key(name) } else { format!("{path}.{}", key(name)) };
        let is_tables = |s: &shape::Shape| matches!(s, shape::Shape::List(e) if matches!(**e, shape::Shape::Table(_)));
        for f in fields.iter().filter(|f| !matches!(f.shape, shape::Shape::Table(_)) && !is_tables(&f.shape)) {
            if let Some(v) = t.get(f.name) {
                out.push_str(&format!("{} = {v}\n", key(f.name)));
            }
        }
        for f in fields {
            match (t.get(f.name), &f.shape) {
                (Some(Value::Table(inner)), shape::Shape::Table(_)) => {
                    out.push_str(&format!("\n[{}]\n", sub(f.name)));
                    table(out, inner, &f.shape, &sub(f.name));
                }
                (Some(Value::Array(items)), shape::Shape::List(elem)) if is_tables(&f.shape) => {
                    for inner in items.iter().filter_map(|v| v.as_table()) {
                        out.push_str(&format!("\n[[{}]]\n", sub(f.name)));
                        table(out, inner, elem, &sub(f.name));
                    }
                }
                _ => {}
            }
        }
    }
    let mut out = String::new();
    table(&mut out, doc, shape, "");
    out
}

/// The origin to blame for `field`: the last override of it, of a table holding it, or of a key
/// inside it; else the file.
fn origin_of<'a>(overridden: &'a [(String, String)], file: &'a str, field: &str) -> &'a str {
    let under = |inner: &str, outer: &str| {
        inner == outer || inner.strip_prefix(outer).is_some_and(|r| r.starts_with('.') || r.starts_with('['))
    };
    overridden.iter().rev().find(|(p, _)| under(field, p) || under(p, field)).map(|(_, o)| o.as_str()).unwrap_or(file)
}

fn validate_name(scene: &Scene) -> Checked {
    let n = &scene.name;
    let ok_chars = n.chars().all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '-' | '_' | '.'));
    if n.is_empty() || n.len() > 100 || !ok_chars || n.starts_with('.') {
        return Err(invalid(
            "name",
            format!("{n:?} is not a valid scene name (used in output paths); allowed: 1..=100 ASCII letters, digits, '-', '_', '.', not starting with '.'"),
        ));
    }
    Ok(())
}

impl Scene {
    /// Loads SPEC: a path to a .toml file (if it exists, contains a path separator or ends in
    /// `.toml`) or a built-in name, then applies `--set` overrides (`section.key=value`) and
    /// validates.
    pub fn load(spec: &str, sets: &[String]) -> Result<Scene> {
        let overrides = sets.iter().map(|s| Override::parse_set(s)).collect::<Result<Vec<_>>>()?;
        Scene::load_with(spec, &overrides)
    }

    /// `load` with overrides already parsed (`--set`, and the render flags in the order given).
    pub fn load_with(spec: &str, overrides: &[Override]) -> Result<Scene> {
        let path = Path::new(spec);
        let is_path = path.exists() || spec.contains('/') || spec.contains(std::path::MAIN_SEPARATOR);
        if is_path || spec.ends_with(".toml") || json::is_json(spec) {
            let text = source::read(path, spec)?;
            if json::is_json(spec) {
                // A SPlisHSPlasH scene: mapped to a TOML table, then the same path as a .toml file.
                let mut mapped = json::to_table(&text, spec)?;
                let table = std::mem::take(&mut mapped.table);
                let mut scene = Scene::from_table_with(table, spec, overrides).map_err(|e| mapped.explain(e))?;
                scene.warnings = std::mem::take(&mut mapped.warnings);
                return Ok(scene);
            }
            Scene::from_toml_with(&text, spec, overrides)
        } else if let Some(src) = Scene::builtin_source(spec) {
            Scene::from_toml_with(src, &format!("builtin:{spec}"), overrides)
        } else {
            Err(TidalError::Usage(format!(
                "scene {spec:?} is neither a file nor a built-in scene; built-ins: {}",
                BUILTIN_NAMES.join(", ")
            )))
        }
    }

    /// Parses scene text. `origin` (a path or `builtin:<name>`) is used in errors and gives the
    /// default name; `sets` (`--set` arguments) are applied before type checks, so they are
    /// checked alike.
    pub fn from_toml_str(text: &str, origin: &str, sets: &[String]) -> Result<Scene> {
        let overrides = sets.iter().map(|s| Override::parse_set(s)).collect::<Result<Vec<_>>>()?;
        Scene::from_toml_with(text, origin, &overrides)
    }

    /// `from_toml_str` with parsed overrides.
    pub fn from_toml_with(text: &str, origin: &str, overrides: &[Override]) -> Result<Scene> {
        let doc: Table = text.parse().map_err(|e| {
            let (field, msg) = source::syntax_error(text, &e);
            TidalError::scene(origin, field, msg)
        })?;
        Scene::from_table_with(doc, origin, overrides)
    }

    /// `from_toml_with` on a parsed document (a TOML file's, or a SPlisHSPlasH scene's mapping).
    pub fn from_table_with(mut doc: Table, origin: &str, overrides: &[Override]) -> Result<Scene> {
        let mut overridden: Vec<(String, String)> = Vec::new();
        for o in overrides {
            o.apply(&mut doc)?;
            overridden.retain(|(p, _)| *p != o.path);
            overridden.push((o.path.clone(), o.origin.clone()));
        }
        if !doc.contains_key("name") {
            let name = match origin.strip_prefix("builtin:") {
                Some(n) => n.to_string(),
                None => Path::new(origin).file_stem().and_then(|s| s.to_str()).filter(|s| !s.is_empty()).unwrap_or("scene").to_string(),
            };
            doc.insert("name".into(), Value::String(name));
        }
        let mut scene: Scene = serde_path_to_error::deserialize(de::ValueDe(Value::Table(doc))).map_err(|e| {
            let (field, msg) = messages::explain(e.path(), e.inner());
            TidalError::scene(origin_of(&overridden, origin, &field), field, msg)
        })?;
        scene.origin = origin.to_string();
        scene.overridden = overridden;
        scene.validate()?;
        Ok(scene)
    }

    /// Names of the built-in scenes.
    pub fn builtin_names() -> &'static [&'static str] {
        BUILTIN_NAMES
    }

    /// TOML text of a built-in scene.
    pub fn builtin_source(name: &str) -> Option<&'static str> {
        BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
    }

    /// The scene as TOML (all keys explicit), loadable again with `from_toml_str`.
    pub fn to_toml(&self) -> Result<String> {
        let fail = |e: &dyn std::fmt::Display| TidalError::Other(format!("cannot write scene {} as TOML: {e}", self.origin));
        let mut value = Value::try_from(self).map_err(|e| fail(&e))?;
        shortest_floats(&mut value);
        match value {
            Value::Table(t) => Ok(write_document(&t, shape::scene())),
            other => Err(fail(&format!("unexpected value {}", de::describe(&other)))),
        }
    }

    /// The origin to blame for an error in `field`: the flag or `--set` that gave it, else the file.
    pub fn origin_of(&self, field: &str) -> &str {
        origin_of(&self.overridden, &self.origin, field)
    }

    /// A scene error about `field`, blamed on its origin.
    pub fn error(&self, field: &str, msg: impl Into<String>) -> TidalError {
        TidalError::scene(self.origin_of(field), field, msg)
    }

    /// The key that sets the resolution: `simulation.spacing` or `simulation.particles`.
    pub fn resolution_key(&self) -> &'static str {
        if self.simulation.spacing.is_some() {
            "simulation.spacing"
        } else {
            "simulation.particles"
        }
    }

    /// `--particles N`: asks for N particles (the spacing is derived). Call `validate` afterwards.
    pub fn set_particle_target(&mut self, n: u32) {
        self.simulation.particles = Some(n);
        self.simulation.spacing = None;
    }

    /// Resolved lattice spacing, m: `simulation.spacing`, or the largest spacing (at most the
    /// smallest block extent) whose lattice holds `simulation.particles` points.
    pub fn spacing(&self) -> f32 {
        let fallback = {
            let e = sample::min_extent(&self.fluid);
            if e.is_finite() && e > 0.0 {
                e
            } else {
                1.0
            }
        };
        match (self.simulation.spacing, self.simulation.particles) {
            (Some(s), _) => s,
            (None, Some(n)) => sample::target_spacing(&self.fluid, u64::from(n)).unwrap_or(fallback),
            (None, None) => fallback,
        }
    }

    /// Smoothing radius h = smoothing_ratio * spacing, m.
    pub fn smoothing_radius(&self) -> f32 {
        self.simulation.smoothing_ratio * self.spacing()
    }

    /// Number of particles `sample` returns, computed without allocating.
    pub fn particle_count(&self) -> usize {
        let s = self.spacing();
        if !(s.is_finite() && s > 0.0) {
            return 0;
        }
        let lattice = sample::lattice_count(&self.fluid, s);
        let n = match (self.simulation.spacing, self.simulation.particles) {
            (None, Some(n)) => lattice.min(u64::from(n)),
            _ => lattice,
        };
        usize::try_from(n).unwrap_or(usize::MAX)
    }

    /// The neighbour grid: cells of edge h / cells_per_h over the domain.
    pub fn grid(&self) -> Grid {
        let cells_per_h = self.simulation.cells_per_h.max(1);
        Grid::new(self.domain.min, self.domain.max, self.smoothing_radius() / cells_per_h as f32)
    }

    /// (substep length s, substeps per frame) from `sim::setup::time_step` (WCSPH) or
    /// `sim::setup::dfsph_time_step` (DFSPH).
    pub fn time_step(&self) -> (f32, u32) {
        let sim = &self.simulation;
        if sim.solver == Solver::Dfsph {
            return crate::sim::setup::dfsph_time_step(
                self.smoothing_radius(),
                sim.cfl,
                self.material.viscosity,
                sim.dt_max,
                self.output.fps,
                self.speed_bound(),
            );
        }
        crate::sim::setup::time_step(
            self.smoothing_radius(),
            sim.speed_of_sound,
            sim.cfl,
            self.material.viscosity,
            sim.dt_max,
            self.output.fps,
        )
    }

    /// An upper bound on any particle's speed while the energy does not grow (m/s):
    /// `sqrt(v0^2 + 2 sum_a |g_a| extent_a)`, the fastest initial speed plus the free fall across
    /// the domain along gravity (and a sloshing tank's peak inertial acceleration). DFSPH's
    /// fixed substep is a CFL condition on it.
    pub fn speed_bound(&self) -> f32 {
        let v0 = self.fluid.iter().map(|b| b.velocity.iter().map(|v| f64::from(*v) * f64::from(*v)).sum::<f64>()).fold(0.0f64, f64::max);
        let e = self.domain.extent();
        // A sloshing tank's peak inertial acceleration drives the fluid across the box too.
        let tank = self.domain.motion.map(|m| m.peak_acceleration()).unwrap_or([0.0; 3]);
        let fall: f64 = (0..3).map(|a| (f64::from(self.simulation.gravity[a].abs()) + f64::from(tank[a].abs())) * f64::from(e[a])).sum();
        (v0 + 2.0 * fall).sqrt() as f32
    }

    /// Initial positions (m) and velocities (m/s): lattice points of every block in file order,
    /// x fastest, then z, then y; with a particle target, the first N of them. Deterministic.
    /// Call on a validated scene.
    pub fn sample(&self) -> Sampled {
        let s = self.spacing();
        if !(s.is_finite() && s > 0.0) {
            return Sampled::default();
        }
        let n = self.particle_count();
        let mut out = Sampled { pos: Vec::with_capacity(n), vel: Vec::with_capacity(n) };
        sample::for_each_point(&self.fluid, s, n as u64, |b, p| {
            out.pos.push(p);
            out.vel.push(self.fluid[b].velocity);
        });
        out
    }

    /// Checks every value against its allowed range and the scene against what the solver can
    /// run (32-bit floats, grid size, substeps per frame, force time-step conditions); errors
    /// name the origin (file, `--set` or flag) and the field.
    pub fn validate(&self) -> Result<()> {
        self.check().map_err(|e| self.error(&e.field, e.msg))
    }

    fn check(&self) -> Checked {
        validate_name(self)?;
        self.domain.validate(self)?;
        fluid::validate_blocks(self)?;
        self.simulation.validate(self)?;
        self.material.validate(self)?;
        self.output.validate(self)?;
        self.mesh.validate(self)?;
        self.render.validate(self)?;
        self.camera.validate(self)?;
        self.diffuse.validate(self)?;
        obstacle::validate_obstacles(self)?;
        emitter::validate_flow(self)?;
        // Checks across sections, once each is valid on its own.
        simulation::validate_time_step(self)?;
        self.material.validate_forces(self)
    }
}
