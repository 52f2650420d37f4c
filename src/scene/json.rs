//! SPlisHSPlasH's JSON scene format (its doc/file_format.md; the flat keys of older files and the
//! per-method blocks of newer ones) mapped onto tidal's TOML schema: `to_table` gives the
//! `toml::Table` a .toml file would parse to, which then goes through the normal path (`--set`,
//! type checks, validation), and `convert` writes it out as a TOML scene.
//!
//! What maps (scenes/README.md and README.md, "SPlisHSPlasH scenes"): the inverted box wall is the
//! domain, other static rigid bodies are `[[obstacle]]`s, fluid blocks are `[[fluid]]` boxes whose
//! lattice lands on SPlisHSPlasH's particle positions, the DFSPH/WCSPH settings, density,
//! standard (kinematic) viscosity, Akinci et al. 2013 surface tension and XSPH. Keys tidal does
//! not use are returned as warnings, each once; a feature that cannot be mapped (emitters, dynamic
//! bodies, other pressure solvers, 2D, particle files...) is an error naming the JSON path.

use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use serde_json::{Map, Value as Json};
use toml::{Table, Value};

use crate::error::{Result, TidalError};

/// Whether SPEC names a SPlisHSPlasH JSON scene (by its `.json` extension, any case).
pub fn is_json(spec: &str) -> bool {
    Path::new(spec).extension().is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

/// A SPlisHSPlasH scene in tidal's schema.
#[derive(Clone, Debug)]
pub struct Mapped {
    /// The scene as a TOML document (mesh paths relative to the JSON file's folder).
    pub table: Table,
    /// Keys tidal does not use and values it maps only in part, each once, prefixed by the file.
    pub warnings: Vec<String>,
    /// (tidal field, JSON path it came from), for errors found by the scene's validation.
    provenance: Vec<(String, String)>,
    origin: String,
}

impl Mapped {
    /// A validation error about a tidal field, with the JSON path it was converted from.
    pub fn explain(&self, e: TidalError) -> TidalError {
        match e {
            TidalError::Scene { origin, field, msg } if origin == self.origin => {
                let under = |f: &str, p: &str| f == p || f.strip_prefix(p).is_some_and(|r| r.starts_with('.') || r.starts_with('['));
                let from = self.provenance.iter().filter(|(p, _)| under(&field, p)).max_by_key(|(p, _)| p.len());
                let msg = match from {
                    Some((_, json)) => format!("{msg} (converted from `{json}`)"),
                    None => msg,
                };
                TidalError::Scene { origin, field, msg }
            }
            other => other,
        }
    }
}

/// SPlisHSPlasH's defaults (Simulation.cpp, TimeStepDFSPH.cpp, TimeStepWCSPH.cpp, FluidModel.cpp).
mod default {
    pub const PARTICLE_RADIUS: f64 = 0.025;
    pub const TIME_STEP: f64 = 0.001;
    pub const CFL_FACTOR: f64 = 0.5;
    pub const CFL_MIN: f64 = 1e-4;
    pub const CFL_MAX: f64 = 0.005;
    pub const DENSITY0: f64 = 1000.0;
    pub const MAX_ERROR: f64 = 0.01;
    pub const MAX_ERROR_V: f64 = 0.1;
    pub const ITERATIONS: i64 = 100;
    pub const MIN_ITERATIONS: i64 = 2;
    pub const STIFFNESS: f64 = 50.0;
    pub const EXPONENT: f64 = 7.0;
    pub const VISCOSITY: f64 = 0.01;
    pub const SURFACE_TENSION: f64 = 0.05;
    pub const ID: &str = "Fluid";
}

/// Keys of the Configuration block that only steer SPlisHSPlasH's GUI, export or bookkeeping,
/// with why tidal has no use for them.
const CONFIG_UNUSED: &[(&str, &str)] = &[
    ("numberOfStepsPerRenderUpdate", "tidal renders output.fps frames per simulated second"),
    ("pause", "tidal has no GUI"),
    ("pauseAt", "tidal has no GUI"),
    ("renderWalls", "tidal draws the domain's box edges in the fluid pass"),
    ("renderMaxVelocity", "tidal has no velocity colour map"),
    ("renderMinVelocity", "tidal has no velocity colour map"),
    ("particleAttributes", "tidal's particle caches have a fixed set of attributes"),
    ("enableZSort", "tidal sorts particles by grid cell every step"),
    ("stepsPerZSort", "tidal sorts particles by grid cell every step"),
    ("enableRigidBodyExport", "tidal exports fluid particles only"),
    ("enableRigidBodyVTKExport", "tidal exports fluid particles only"),
    ("enableStateExport", "tidal writes its own checkpoints (--checkpoint-every)"),
    ("stateExportFPS", "tidal writes its own checkpoints (--checkpoint-every)"),
    ("enableAsyncExport", "tidal writes frames on its own writer threads"),
];

/// Mapping state: the file, the warnings so far, and the provenance of tidal fields.
struct Cx<'a> {
    origin: &'a str,
    dir: PathBuf,
    /// (pattern with `[*]` for the entry index, entries, reason) of unused keys, in order.
    unused: Vec<(String, Vec<usize>, String)>,
    notes: Vec<String>,
    provenance: Vec<(String, String)>,
}

impl Cx<'_> {
    fn err(&self, path: &str, msg: impl Into<String>) -> TidalError {
        TidalError::scene(self.origin, if path.is_empty() { "(root)" } else { path }, msg)
    }

    /// A value mapped only in part, or with a caveat.
    fn note(&mut self, path: &str, msg: impl AsRef<str>) {
        self.notes.push(format!("{}: {path}: {}", self.origin, msg.as_ref()));
    }

    fn from(&mut self, field: &str, json: &str) {
        self.provenance.push((field.to_string(), json.to_string()));
    }

    /// Records `path` as unused (entries of one list are collapsed: `RigidBodies[*].color`).
    fn unused(&mut self, path: &str, reason: &str) {
        let (pattern, index) = match (path.find('['), path.find(']')) {
            (Some(a), Some(b)) if b > a && path[a + 1..b].bytes().all(|c| c.is_ascii_digit()) && b > a + 1 => {
                (format!("{}[*]{}", &path[..a], &path[b + 1..]), path[a + 1..b].parse::<usize>().ok())
            }
            _ => (path.to_string(), None),
        };
        match self.unused.iter_mut().find(|(p, _, _)| *p == pattern) {
            Some((_, entries, _)) => entries.extend(index),
            None => self.unused.push((pattern, index.into_iter().collect(), reason.to_string())),
        }
    }

    fn warnings(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .unused
            .iter()
            .map(|(pattern, entries, reason)| {
                let name = match entries.as_slice() {
                    [one] => pattern.replacen("[*]", &format!("[{one}]"), 1),
                    _ => pattern.clone(),
                };
                let which = if entries.len() > 1 {
                    format!(" (entries {})", entries.iter().map(|e| e.to_string()).collect::<Vec<_>>().join(", "))
                } else {
                    String::new()
                };
                let why = if reason.is_empty() { String::new() } else { format!(": {reason}") };
                format!("{}: {name} is not used{which}{why}", self.origin)
            })
            .collect();
        out.extend(self.notes.iter().cloned());
        out
    }
}

/// A JSON value as the user wrote it, shortened for messages.
fn show(v: &Json) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

/// `a.b`, or `a["with space"]` for keys that are not identifiers.
fn join(path: &str, key: &str) -> String {
    let plain = !key.is_empty() && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    match (path.is_empty(), plain) {
        (true, true) => key.to_string(),
        (false, true) => format!("{path}.{key}"),
        (_, false) => format!("{path}[{key:?}]"),
    }
}

/// A JSON object whose keys are taken as they are mapped; what is left is unused.
struct Obj {
    path: String,
    map: Map<String, Json>,
}

impl Obj {
    fn new(path: impl Into<String>, v: Json, cx: &Cx) -> Result<Obj> {
        let path = path.into();
        match v {
            Json::Object(map) => Ok(Obj { path, map }),
            other => Err(cx.err(&path, format!("must be a JSON object ({{...}}), got {}", show(&other)))),
        }
    }

    fn empty(path: &str) -> Obj {
        Obj { path: path.to_string(), map: Map::new() }
    }

    fn key(&self, key: &str) -> String {
        join(&self.path, key)
    }

    fn take(&mut self, key: &str) -> Option<Json> {
        self.map.remove(key)
    }

    fn has(&self, key: &str) -> bool {
        self.map.contains_key(key)
    }

    fn num(&mut self, key: &str, cx: &Cx) -> Result<Option<f64>> {
        match self.take(key) {
            None => Ok(None),
            Some(Json::Number(n)) => match n.as_f64() {
                Some(f) if f.is_finite() => Ok(Some(f)),
                _ => Err(cx.err(&self.key(key), format!("{n} is not a finite number"))),
            },
            Some(other) => Err(cx.err(&self.key(key), format!("must be a number, got {}", show(&other)))),
        }
    }

    fn num_or(&mut self, key: &str, default: f64, cx: &Cx) -> Result<f64> {
        Ok(self.num(key, cx)?.unwrap_or(default))
    }

    fn int(&mut self, key: &str, cx: &Cx) -> Result<Option<i64>> {
        let path = self.key(key);
        match self.num(key, cx)? {
            None => Ok(None),
            Some(f) if f.fract() == 0.0 && f.abs() < 1e15 => Ok(Some(f as i64)),
            Some(f) => Err(cx.err(&path, format!("must be a whole number, got {f}"))),
        }
    }

    fn boolean(&mut self, key: &str, cx: &Cx) -> Result<Option<bool>> {
        match self.take(key) {
            None => Ok(None),
            Some(Json::Bool(b)) => Ok(Some(b)),
            // SPlisHSPlasH's own scenes also write 0 and 1.
            Some(Json::Number(n)) if n.as_f64() == Some(0.0) || n.as_f64() == Some(1.0) => Ok(Some(n.as_f64() == Some(1.0))),
            Some(other) => Err(cx.err(&self.key(key), format!("must be true or false (or 0 or 1), got {}", show(&other)))),
        }
    }

    fn string(&mut self, key: &str, cx: &Cx) -> Result<Option<String>> {
        match self.take(key) {
            None => Ok(None),
            Some(Json::String(s)) => Ok(Some(s)),
            Some(other) => Err(cx.err(&self.key(key), format!("must be a string, got {}", show(&other)))),
        }
    }

    fn vec3(&mut self, key: &str, cx: &Cx) -> Result<Option<DVec3>> {
        let path = self.key(key);
        match self.take(key) {
            None => Ok(None),
            Some(v) => vec3_of(&v).map(Some).ok_or_else(|| cx.err(&path, format!("must be 3 finite numbers [x, y, z], got {}", show(&v)))),
        }
    }

    /// A scale: 3 numbers, or one number for all axes.
    fn scale(&mut self, key: &str, cx: &Cx) -> Result<DVec3> {
        let path = self.key(key);
        match self.take(key) {
            None => Ok(DVec3::ONE),
            Some(Json::Number(n)) => match n.as_f64() {
                Some(f) if f.is_finite() => Ok(DVec3::splat(f)),
                _ => Err(cx.err(&path, format!("{n} is not a finite number"))),
            },
            Some(v) => vec3_of(&v).ok_or_else(|| cx.err(&path, format!("must be a number or 3 finite numbers [x, y, z], got {}", show(&v)))),
        }
    }

    fn obj(&mut self, key: &str, cx: &Cx) -> Result<Option<Obj>> {
        let path = self.key(key);
        self.take(key).map(|v| Obj::new(path, v, cx)).transpose()
    }

    /// A list of objects (`RigidBodies`), each with its indexed path.
    fn list(&mut self, key: &str, cx: &Cx) -> Result<Vec<Obj>> {
        let path = self.key(key);
        match self.take(key) {
            None => Ok(Vec::new()),
            Some(Json::Array(items)) => items.into_iter().enumerate().map(|(i, v)| Obj::new(format!("{path}[{i}]"), v, cx)).collect(),
            Some(other) => Err(cx.err(&path, format!("must be a list ([...]) of objects, got {}", show(&other)))),
        }
    }

    /// Every key not taken is unused; `reason` is looked up by key.
    fn finish(self, cx: &mut Cx, reason: impl Fn(&str) -> &'static str) {
        for k in self.map.keys() {
            cx.unused(&join(&self.path, k), reason(k));
        }
    }
}

fn vec3_of(v: &Json) -> Option<DVec3> {
    let a = v.as_array()?;
    if a.len() != 3 {
        return None;
    }
    let x: Vec<f64> = a.iter().filter_map(|e| e.as_f64()).filter(|f| f.is_finite()).collect();
    (x.len() == 3).then(|| DVec3::new(x[0], x[1], x[2]))
}

fn float(v: f64) -> Value {
    Value::Float(v)
}

fn floats(v: DVec3) -> Value {
    Value::Array(v.to_array().iter().map(|x| Value::Float(*x)).collect())
}

fn int(v: i64) -> Value {
    Value::Integer(v)
}

/// Rewrites every float as the shortest decimal of its 32-bit value (a scene holds f32), so the
/// mapped table and the TOML `convert` writes are the same scene and read as written.
fn shortest_floats(v: &mut Value) {
    match v {
        Value::Float(f) => {
            if let Ok(g) = (*f as f32).to_string().parse::<f64>() {
                *f = g;
            }
        }
        Value::Array(a) => a.iter_mut().for_each(shortest_floats),
        Value::Table(t) => t.iter_mut().for_each(|(_, x)| shortest_floats(x)),
        _ => {}
    }
}

/// Parses JSON text; a syntax error names its line and column.
fn parse(text: &str, origin: &str) -> Result<Json> {
    serde_json::from_str(text).map_err(|e| {
        let (line, col) = (e.line(), e.column());
        let mut msg = e.to_string();
        if let Some(cut) = msg.rfind(" at line ") {
            msg.truncate(cut);
        }
        let src: String = text.lines().nth(line.saturating_sub(1)).unwrap_or("").trim().chars().map(|c| if c.is_control() { ' ' } else { c }).collect();
        let src = if src.chars().count() > 60 { format!("{}...", src.chars().take(60).collect::<String>()) } else { src };
        TidalError::SceneFile {
            origin: origin.to_string(),
            msg: format!("JSON syntax error at line {line}, column {col}: {msg} (line {line}: `{src}`)"),
        }
    })
}

/// A mesh read for its shape: an axis-aligned box (8 distinct vertices at the corners of their
/// bounding box, any triangulation) or anything else.
enum Geometry {
    /// Lower and upper corner in the file's coordinates.
    Box(DVec3, DVec3),
    /// Not a box: (distinct vertex count, why).
    Other(usize, String),
}

/// Reads the geometry file of `path` (JSON path `at`): OBJ through tobj. A missing file named
/// like SPlisHSPlasH's `UnitBox.obj` is taken as that unit box (edge 1, centred), with a note.
fn geometry(file: &str, at: &str, cx: &mut Cx) -> Result<(Geometry, PathBuf)> {
    let resolved = if Path::new(file).is_absolute() { PathBuf::from(file) } else { cx.dir.join(file) };
    let name = Path::new(file).file_name().and_then(|n| n.to_str()).unwrap_or("");
    if !resolved.is_file() {
        if name.eq_ignore_ascii_case("UnitBox.obj") {
            cx.note(at, format!("{file:?} ({}) does not exist; taken as SPlisHSPlasH's data/models/UnitBox.obj, a unit box centred on the origin", resolved.display()));
            return Ok((Geometry::Box(DVec3::splat(-0.5), DVec3::splat(0.5)), resolved));
        }
        return Err(cx.err(at, format!("geometry file {file:?} not found (looked for {}); paths are relative to the scene file's folder", resolved.display())));
    }
    let ext = resolved.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "obj" {
        return Ok((Geometry::Other(0, format!("a .{ext} file (boxes are recognised in OBJ files only)")), resolved));
    }
    let opts = tobj::LoadOptions { single_index: false, triangulate: false, ignore_points: true, ignore_lines: true };
    let (models, _materials) =
        tobj::load_obj(&resolved, &opts).map_err(|e| cx.err(at, format!("cannot read the OBJ file {}: {e}", resolved.display())))?;
    let mut pts: Vec<DVec3> = Vec::new();
    for m in &models {
        for p in m.mesh.positions.chunks_exact(3) {
            pts.push(DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])));
        }
    }
    if pts.is_empty() {
        return Err(cx.err(at, format!("the OBJ file {} has no vertices", resolved.display())));
    }
    let (lo, hi) = pts.iter().fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
    let tol = 1e-5 * (hi - lo).max_element().max(1e-30);
    let mut distinct: Vec<DVec3> = Vec::new();
    for p in &pts {
        if !distinct.iter().any(|q| (*q - *p).abs().max_element() <= tol) {
            distinct.push(*p);
        }
    }
    let near = |a: f64, b: f64| (a - b).abs() <= tol;
    let on_corner = |p: &DVec3| (0..3).all(|k| near(p[k], lo[k]) || near(p[k], hi[k]));
    let flat = (0..3).any(|k| hi[k] - lo[k] <= tol);
    if distinct.len() == 8 && !flat && distinct.iter().all(on_corner) {
        Ok((Geometry::Box(lo, hi), resolved))
    } else {
        let why = if flat { "it is flat".to_string() } else { "its vertices are not the 8 corners of an axis-aligned box".to_string() };
        Ok((Geometry::Other(distinct.len(), why), resolved))
    }
}

/// The rotation of `rotationAxis` / `rotationAngle` (radians), and the axis normalised.
fn rotation(o: &mut Obj, cx: &Cx) -> Result<(DQuat, DVec3, f64)> {
    let axis_path = o.key("rotationAxis");
    let axis = o.vec3("rotationAxis", cx)?.unwrap_or(DVec3::X);
    let angle = o.num_or("rotationAngle", 0.0, cx)?;
    if angle == 0.0 {
        return Ok((DQuat::IDENTITY, axis.try_normalize().unwrap_or(DVec3::X), 0.0));
    }
    let unit = axis.try_normalize().ok_or_else(|| cx.err(&axis_path, format!("{axis:?} has no direction; a rotation needs a non-zero axis")))?;
    Ok((DQuat::from_axis_angle(unit, angle), unit, angle))
}

/// The world box of a box mesh placed as SPlisHSPlasH places a body, `x' = R (s x) + t`, if it
/// is still axis-aligned.
fn placed_box(lo: DVec3, hi: DVec3, q: DQuat, s: DVec3, t: DVec3) -> Option<(DVec3, DVec3)> {
    let corners: Vec<DVec3> =
        (0..8).map(|c| DVec3::new([lo.x, hi.x][c & 1], [lo.y, hi.y][(c >> 1) & 1], [lo.z, hi.z][(c >> 2) & 1])).map(|p| q * (s * p) + t).collect();
    let (a, b) = corners.iter().fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
    let tol = 1e-6 * (b - a).max_element().max(1e-30);
    let aligned = corners.iter().all(|p| (0..3).all(|k| (p[k] - a[k]).abs() <= tol || (p[k] - b[k]).abs() <= tol));
    aligned.then_some((a, b))
}

/// WCSPH's stiffness and exponent, and the stiffness's JSON path.
type WcsphKeys = (f64, f64, String);

/// The parts of Configuration that need the material (WCSPH's speed of sound) or are written late.
struct Config {
    sim: Table,
    solver_wcsph: bool,
    wcsph: Option<WcsphKeys>,
    /// The flat `density0` of older files.
    density0: Option<f64>,
}

fn configuration(root: &mut Obj, t: &mut Table, cx: &mut Cx) -> Result<(Config, f64)> {
    let mut c = root.obj("Configuration", cx)?.unwrap_or_else(|| Obj::empty("Configuration"));
    let mut sim = Table::new();
    let r_path = c.key("particleRadius");
    let r = c.num_or("particleRadius", default::PARTICLE_RADIUS, cx)?;
    if r <= 0.0 {
        return Err(cx.err(&r_path, format!("{r} must be > 0 (the particle radius, m)")));
    }
    sim.insert("spacing".into(), float(2.0 * r));
    cx.from("simulation.spacing", &r_path);
    if c.boolean("sim2D", cx)? == Some(true) {
        return Err(cx.err(&c.key("sim2D"), "true: 2D simulations are not supported (tidal is 3D); set it to false"));
    }
    if let Some(g) = c.vec3("gravitation", cx)? {
        sim.insert("gravity".into(), floats(g));
        cx.from("simulation.gravity", &c.key("gravitation"));
    }

    time_step(&mut c, &mut sim, cx)?;
    camera(&mut c, t, cx)?;
    output(&mut c, t, cx)?;
    let (solver_wcsph, wcsph) = pressure_solver(&mut c, &mut sim, cx)?;
    boundary_and_kernels(&mut c, solver_wcsph, cx)?;
    let density0 = c.num("density0", cx)?;
    c.finish(cx, |k| {
        if let Some((_, why)) = CONFIG_UNUSED.iter().find(|(n, _)| *n == k) {
            why
        } else if SOLVER_NAMES.contains(&k) {
            "the block of a pressure solver this scene does not select (simulationMethod)"
        } else {
            match k {
                "stiffness" | "exponent" if !solver_wcsph => "a WCSPH setting; this scene runs DFSPH (simulationMethod 4)",
                "velocityUpdateMethod" => "a PBF setting; tidal runs DFSPH or WCSPH",
                "lambda" | "pressureClamping" => "an ICSPH setting; tidal runs DFSPH or WCSPH",
                "minIterations" | "maxIterations" | "maxError" | "maxIterationsV" | "maxErrorV" | "enableDivergenceSolver" if solver_wcsph => {
                    "a setting of the iterative solvers; WCSPH (simulationMethod 0) does not iterate"
                }
                _ => "",
            }
        }
    });
    Ok((Config { sim, solver_wcsph, wcsph, density0 }, r))
}

/// `Configuration`'s time step: fixed (`cflMethod` 0) or adaptive (1, 2) into `[simulation]`.
fn time_step(c: &mut Obj, sim: &mut Table, cx: &mut Cx) -> Result<()> {
    // SPlisHSPlasH's CFL step is cflFactor * 0.4 * diameter / v_max, tidal's is
    // cfl * spacing / v_max with spacing = diameter.
    let method_path = c.key("cflMethod");
    let method = c.int("cflMethod", cx)?.unwrap_or(1);
    let dt_path = c.key("timeStepSize");
    let dt = c.num_or("timeStepSize", default::TIME_STEP, cx)?;
    let factor_path = c.key("cflFactor");
    let factor = c.num_or("cflFactor", default::CFL_FACTOR, cx)?;
    sim.insert("cfl".into(), float(0.4 * factor));
    cx.from("simulation.cfl", &factor_path);
    let (max_path, min_path) = (c.key("cflMaxTimeStepSize"), c.key("cflMinTimeStepSize"));
    let dt_max = c.num("cflMaxTimeStepSize", cx)?;
    let dt_min = c.num("cflMinTimeStepSize", cx)?;
    match method {
        0 => {
            sim.insert("adaptive".into(), Value::Boolean(false));
            sim.insert("dt_max".into(), float(dt));
            cx.from("simulation.dt_max", &dt_path);
            for (v, p) in [(dt_max, &max_path), (dt_min, &min_path)] {
                if v.is_some() {
                    cx.unused(p, "cflMethod is 0 (fixed step of timeStepSize)");
                }
            }
        }
        1 | 2 => {
            sim.insert("adaptive".into(), Value::Boolean(true));
            sim.insert("dt_max".into(), float(dt_max.unwrap_or(default::CFL_MAX)));
            sim.insert("dt_min".into(), float(dt_min.unwrap_or(default::CFL_MIN)));
            cx.from("simulation.dt_max", &max_path);
            cx.from("simulation.dt_min", &min_path);
            cx.unused(&dt_path, "the adaptive step (cflMethod 1 or 2) starts from the CFL condition");
            if method == 2 {
                cx.note(&method_path, "2 (CFL and pressure-solver iterations): tidal's adaptive step uses the CFL condition alone");
            }
        }
        m => return Err(cx.err(&method_path, format!("{m} is not a CFL method; allowed: 0 (fixed step), 1 (CFL), 2 (CFL and iterations)"))),
    }

    Ok(())
}

/// `Configuration`'s camera keys into `[camera]`.
fn camera(c: &mut Obj, t: &mut Table, cx: &mut Cx) -> Result<()> {
    if let Some(p) = c.vec3("cameraPosition", cx)? {
        let mut cam = t.get("camera").and_then(|v| v.as_table()).cloned().unwrap_or_default();
        cam.insert("position".into(), floats(p));
        t.insert("camera".into(), Value::Table(cam));
        cx.from("camera.position", &c.key("cameraPosition"));
    }
    if let Some(p) = c.vec3("cameraLookat", cx)? {
        let mut cam = t.get("camera").and_then(|v| v.as_table()).cloned().unwrap_or_default();
        cam.insert("target".into(), floats(p));
        t.insert("camera".into(), Value::Table(cam));
        cx.from("camera.target", &c.key("cameraLookat"));
    }

    Ok(())
}

/// `Configuration`'s output keys into `[output]`: frames at dataExportFPS until stopAt, the particle caches.
fn output(c: &mut Obj, t: &mut Table, cx: &mut Cx) -> Result<()> {
    let mut out = Table::new();
    let fps_path = c.key("dataExportFPS");
    let fps = c.num("dataExportFPS", cx)?;
    if let Some(f) = fps {
        out.insert("fps".into(), float(f));
        cx.from("output.fps", &fps_path);
    }
    let stop_path = c.key("stopAt");
    if let Some(stop) = c.num("stopAt", cx)? {
        if stop > 0.0 {
            let frames = (stop * fps.unwrap_or(30.0)).round().max(1.0);
            if frames > f64::from(u32::MAX) {
                return Err(cx.err(&stop_path, format!("{stop} s at {} frames per second is more frames than tidal can count", fps.unwrap_or(30.0))));
            }
            out.insert("frames".into(), int(frames as i64));
            cx.from("output.frames", &stop_path);
        }
    }
    let mut export = Vec::new();
    if c.boolean("enableVTKExport", cx)? == Some(true) {
        export.push(Value::String("vtk".into()));
    }
    if c.boolean("enablePartioExport", cx)? == Some(true) {
        export.push(Value::String("ply".into()));
        cx.note(&c.key("enablePartioExport"), "true: tidal writes no partio (.bgeo) files; mapped to its PLY particle cache (output.export = \"ply\")");
    }
    if !export.is_empty() {
        out.insert("export".into(), Value::Array(export));
    }
    if !out.is_empty() {
        t.insert("output".into(), Value::Table(out));
    }

    Ok(())
}

/// SPlisHSPlasH's `simulationMethod` (as `simulationMethod` numbers them).
const SOLVER_NAMES: [&str; 7] = ["WCSPH", "PCISPH", "PBF", "IISPH", "DFSPH", "Projective Fluids", "ICSPH"];

/// `Configuration`'s pressure solver into `[simulation]`: a block named after the method (newer
/// files) or flat keys (older ones). Returns whether it is WCSPH, and WCSPH's (stiffness, exponent,
/// the stiffness's path).
fn pressure_solver(c: &mut Obj, sim: &mut Table, cx: &mut Cx) -> Result<(bool, Option<WcsphKeys>)> {
    let sm_path = c.key("simulationMethod");
    let method = c.int("simulationMethod", cx)?.unwrap_or(4);
    let solver_wcsph = match method {
        0 => true,
        4 => false,
        m => {
            let name = usize::try_from(m).ok().and_then(|i| SOLVER_NAMES.get(i)).map(|n| format!(" ({n})")).unwrap_or_default();
            return Err(cx.err(&sm_path, format!("{m}{name} is not supported; allowed: 0 (WCSPH), 4 (DFSPH)")));
        }
    };
    sim.insert("solver".into(), Value::String(if solver_wcsph { "wcsph" } else { "dfsph" }.into()));
    cx.from("simulation.solver", &sm_path);
    let own = if solver_wcsph { "WCSPH" } else { "DFSPH" };
    let mut block = c.obj(own, cx)?;
    let mut wcsph = None;
    {
        // Take a solver key from its block, else from the flat Configuration.
        let mut pick = |key: &str, c: &mut Obj, cx: &Cx| -> Result<(Option<f64>, String)> {
            if let Some(b) = block.as_mut() {
                if b.has(key) {
                    return Ok((b.num(key, cx)?, b.key(key)));
                }
            }
            Ok((c.num(key, cx)?, c.key(key)))
        };
        if solver_wcsph {
            let (k, kp) = pick("stiffness", c, cx)?;
            let (n, _) = pick("exponent", c, cx)?;
            wcsph = Some((k.unwrap_or(default::STIFFNESS), n.unwrap_or(default::EXPONENT), kp));
        } else {
            let (e, ep) = pick("maxError", c, cx)?;
            sim.insert("max_density_error".into(), float(e.unwrap_or(default::MAX_ERROR) / 100.0));
            cx.from("simulation.max_density_error", &ep);
            let (ev, evp) = pick("maxErrorV", c, cx)?;
            sim.insert("max_divergence_error".into(), float(ev.unwrap_or(default::MAX_ERROR_V) / 100.0));
            cx.from("simulation.max_divergence_error", &evp);
            fn whole(v: Option<f64>, p: &str, d: i64, cx: &Cx) -> Result<i64> {
                match v {
                    None => Ok(d),
                    Some(f) if f.fract() == 0.0 && (0.0..=1e9).contains(&f) => Ok(f as i64),
                    Some(f) => Err(cx.err(p, format!("must be a whole number >= 0, got {f}"))),
                }
            }
            let (lo, lop) = pick("minIterations", c, cx)?;
            sim.insert("min_iterations".into(), int(whole(lo, &lop, default::MIN_ITERATIONS, cx)?));
            cx.from("simulation.min_iterations", &lop);
            let (hi, hip) = pick("maxIterations", c, cx)?;
            let hi = whole(hi, &hip, default::ITERATIONS, cx)?;
            sim.insert("max_iterations".into(), int(hi));
            cx.from("simulation.max_iterations", &hip);
            let (hv, hvp) = pick("maxIterationsV", c, cx)?;
            let hv = whole(hv, &hvp, default::ITERATIONS, cx)?;
            if hv != hi {
                cx.note(&hvp, format!("{hv} is not used: tidal's simulation.max_iterations ({hi}, from maxIterations) bounds both solves"));
            }
            let on = match block.as_mut().filter(|b| b.has("enableDivergenceSolver")) {
                Some(b) => (b.boolean("enableDivergenceSolver", cx)?, b.key("enableDivergenceSolver")),
                None => (c.boolean("enableDivergenceSolver", cx)?, c.key("enableDivergenceSolver")),
            };
            if on.0 == Some(false) {
                cx.note(&on.1, "false is not available: tidal's DFSPH always runs the divergence-free solve");
            }
        }
    }
    if let Some(b) = block {
        b.finish(cx, |_| "");
    }
    Ok((solver_wcsph, wcsph))
}

/// `Configuration`'s boundary handling and kernels: noted where tidal uses its own.
fn boundary_and_kernels(c: &mut Obj, solver_wcsph: bool, cx: &mut Cx) -> Result<()> {
    let bh_path = c.key("boundaryHandlingMethod");
    let bh = c.int("boundaryHandlingMethod", cx)?.unwrap_or(2);
    let bh_name = match bh {
        0 => "particles, Akinci et al. 2012",
        1 => "density maps, Koschier et al. 2017",
        2 => "volume maps, Bender et al. 2019",
        m => return Err(cx.err(&bh_path, format!("{m} is not a boundary handling method; allowed: 0, 1, 2"))),
    };
    if solver_wcsph {
        cx.note(&bh_path, format!("{bh} ({bh_name}) is not used: tidal's WCSPH has its continuum walls"));
    } else if bh != 0 {
        cx.note(&bh_path, format!("{bh} ({bh_name}) is not used: tidal's DFSPH walls and obstacles are boundary particles (Akinci et al. 2012)"));
    }
    for key in ["kernel", "gradKernel"] {
        let p = c.key(key);
        match c.int(key, cx)? {
            // The cubic spline, tidal's DFSPH kernel (4 is SPlisHSPlasH's precomputed table of it).
            Some(0 | 4) if !solver_wcsph => {}
            Some(k) => cx.note(&p, format!("{k} is not used: tidal's DFSPH uses the cubic spline, its WCSPH the paper's kernels")),
            None => {}
        }
    }
    Ok(())
}

/// A fluid block's world box, `scale * start + translation` .. `scale * end + translation`.
fn fluid_blocks(root: &mut Obj, r: f64, ids: &mut Vec<(String, String)>, fluid: &mut Vec<Value>, cx: &mut Cx) -> Result<()> {
    for mut b in root.list("FluidBlocks", cx)? {
        let start = b.vec3("start", cx)?.unwrap_or(DVec3::ZERO);
        let end = b.vec3("end", cx)?.unwrap_or(DVec3::ONE);
        let t = b.vec3("translation", cx)?.unwrap_or(DVec3::ZERO);
        let s = b.scale("scale", cx)?;
        let (lo, hi) = (s * start + t, s * end + t);
        // SPlisHSPlasH's regular sampling (SimulatorBase::createFluidBlocks): round(extent / d) - 1
        // particles per axis at lo + d (i + 1), d = 2 r. tidal's lattice puts n = extent / s
        // points at min + (i + 1/2) s: the block from lo + d/2 with n d per axis lands on them.
        let d = 2.0 * r;
        let mut min = [0.0; 3];
        let mut max = [0.0; 3];
        for k in 0..3 {
            let n = ((hi[k] - lo[k]) / d).round() - 1.0;
            if n <= 1.0 {
                return Err(cx.err(
                    &b.path,
                    format!(
                        "the block {:?} .. {:?} is {} m along {}: SPlisHSPlasH samples it with no particles at particleRadius {r} \
                         (it needs at least 2 per axis, an extent of at least 3 particle diameters); make it larger",
                        lo.to_array(),
                        hi.to_array(),
                        hi[k] - lo[k],
                        ["x", "y", "z"][k]
                    ),
                ));
            }
            min[k] = lo[k] + 0.5 * d;
            max[k] = min[k] + n * d;
        }
        let mut e = Table::new();
        e.insert("min".into(), floats(DVec3::from(min)));
        e.insert("max".into(), floats(DVec3::from(max)));
        if let Some(v) = b.vec3("initialVelocity", cx)? {
            e.insert("velocity".into(), floats(v));
        }
        let mode_path = b.key("denseMode");
        match b.int("denseMode", cx)? {
            None | Some(0) => {}
            Some(m) => cx.note(&mode_path, format!("{m} (a denser packing) is not used: tidal samples the block on its cubic lattice of spacing 2 particleRadius")),
        }
        angular_velocity(&mut b, cx)?;
        let id = b.string("id", cx)?.unwrap_or_else(|| default::ID.to_string());
        ids.push((id, b.key("id")));
        cx.from(&format!("fluid[{}]", fluid.len()), &b.path);
        fluid.push(Value::Table(e));
        b.finish(cx, |k| if k == "visMesh" { "tidal has no mesh skinning" } else { "" });
    }
    Ok(())
}

fn angular_velocity(b: &mut Obj, cx: &Cx) -> Result<()> {
    let p = b.key("initialAngularVelocity");
    match b.vec3("initialAngularVelocity", cx)? {
        Some(w) if w != DVec3::ZERO => Err(cx.err(&p, format!("{:?}: an initial angular velocity is not supported (tidal gives a block one velocity); remove it", w.to_array()))),
        _ => Ok(()),
    }
}

/// Fluid models: a box OBJ becomes a `[[fluid]]` block; particle files cannot be read.
fn fluid_models(root: &mut Obj, ids: &mut Vec<(String, String)>, fluid: &mut Vec<Value>, cx: &mut Cx) -> Result<()> {
    for mut m in root.list("FluidModels", cx)? {
        let fp = m.key("particleFile");
        let file = m.string("particleFile", cx)?.ok_or_else(|| cx.err(&fp, "is required: the OBJ box or particle file of the fluid model"))?;
        let ext = Path::new(&file).extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        if ext != "obj" {
            return Err(cx.err(
                &fp,
                format!("{file:?}: particle files (.{ext}) cannot be read; tidal's fluid is boxes: use a FluidBlocks entry or an OBJ box here"),
            ));
        }
        let (geo, resolved) = geometry(&file, &fp, cx)?;
        let (q, _, _) = rotation(&mut m, cx)?;
        let s = m.scale("scale", cx)?;
        let t = m.vec3("translation", cx)?.unwrap_or(DVec3::ZERO);
        let (lo, hi) = match geo {
            Geometry::Box(lo, hi) => placed_box(lo, hi, q, s, t).ok_or_else(|| {
                cx.err(&m.path, "the box is rotated off the axes; tidal's fluid blocks are axis-aligned boxes (rotate by multiples of 90 degrees)")
            })?,
            Geometry::Other(n, why) => {
                return Err(cx.err(
                    &fp,
                    format!("{} ({n} distinct vertices): {why}; only box meshes map to tidal's [[fluid]] blocks", resolved.display()),
                ))
            }
        };
        if m.boolean("invert", cx)? == Some(true) {
            return Err(cx.err(&m.key("invert"), "true (fluid outside the mesh) is not supported; tidal's fluid is inside boxes"));
        }
        let mut e = Table::new();
        e.insert("min".into(), floats(lo));
        e.insert("max".into(), floats(hi));
        if let Some(v) = m.vec3("initialVelocity", cx)? {
            e.insert("velocity".into(), floats(v));
        }
        let mode_path = m.key("denseMode");
        if let Some(k) = m.int("denseMode", cx)?.filter(|k| *k != 0) {
            cx.note(&mode_path, format!("{k} (a denser packing) is not used: tidal samples the box on its cubic lattice of spacing 2 particleRadius"));
        }
        angular_velocity(&mut m, cx)?;
        let id = m.string("id", cx)?.unwrap_or_else(|| default::ID.to_string());
        ids.push((id, m.key("id")));
        cx.from(&format!("fluid[{}]", fluid.len()), &m.path);
        fluid.push(Value::Table(e));
        m.finish(cx, |k| match k {
            "resolutionSDF" => "tidal samples the box on its lattice, without a signed distance field",
            "visMesh" => "tidal has no mesh skinning",
            _ => "",
        });
    }
    Ok(())
}

/// Rigid bodies: the inverted box is the domain, every other static body an `[[obstacle]]`.
/// `Emitters` as `[[emitter]]`s. SPlisHSPlasH emits along the rotated x axis a `width` x `height`
/// lattice of particle diameters `d = 2 r` (type 0, spanned by the rotated z and y axes), or the
/// points of a `width` x `width` lattice within `width d / 2` of the centre (type 1), one layer
/// each time the last has moved `d` at `velocity`, from `emitStartTime` to `emitEndTime`: tidal's
/// rectangle of `size = [width d, height d]` with `tangent` the rotated z, or disc of that
/// radius, whose lattices are the same points.
fn emitters(root: &mut Obj, r: f64, ids: &mut Vec<(String, String)>, cx: &mut Cx) -> Result<Vec<Value>> {
    let mut out = Vec::new();
    let d = 2.0 * r;
    for mut e in root.list("Emitters", cx)? {
        let count = |e: &mut Obj, key: &str, cx: &Cx| -> Result<f64> {
            let p = e.key(key);
            match e.int(key, cx)? {
                None => Ok(5.0),
                Some(k) if (1..=100_000).contains(&k) => Ok(k as f64),
                Some(k) => Err(cx.err(&p, format!("{k} is out of range; allowed: 1..=100000 particles"))),
            }
        };
        let width = count(&mut e, "width", cx)?;
        let height = count(&mut e, "height", cx)?;
        let tp = e.key("type");
        let kind = e.int("type", cx)?.unwrap_or(0);
        let (q, _, _) = rotation(&mut e, cx)?;
        let tr = e.vec3("translation", cx)?.unwrap_or(DVec3::ZERO);
        let mut o = Table::new();
        match kind {
            0 => {
                o.insert("shape".into(), Value::String("rectangle".into()));
                o.insert("size".into(), Value::Array(vec![float(width * d), float(height * d)]));
                o.insert("tangent".into(), floats(q * DVec3::Z));
            }
            1 => {
                o.insert("shape".into(), Value::String("disc".into()));
                o.insert("radius".into(), float(0.5 * width * d));
                if height != 5.0 && height != width {
                    cx.note(&e.key("height"), "is not used by a circle emitter (type 1): its diameter is `width` particles");
                }
            }
            k => return Err(cx.err(&tp, format!("{k} is not an emitter type; allowed: 0 (box), 1 (circle)"))),
        }
        o.insert("center".into(), floats(tr));
        o.insert("normal".into(), floats(q * DVec3::X));
        o.insert("speed".into(), float(e.num_or("velocity", 1.0, cx)?));
        let start = e.num_or("emitStartTime", 0.0, cx)?;
        if start != 0.0 {
            o.insert("start".into(), float(start));
        }
        if let Some(stop) = e.num("emitEndTime", cx)? {
            o.insert("stop".into(), float(stop));
        }
        let id = e.string("id", cx)?.unwrap_or_else(|| default::ID.to_string());
        ids.push((id, e.key("id")));
        cx.from(&format!("emitter[{}]", out.len()), &e.path);
        out.push(Value::Table(o));
        e.finish(cx, |_| "");
    }
    Ok(out)
}

fn rigid_bodies(root: &mut Obj, t: &mut Table, cx: &mut Cx) -> Result<Vec<Value>> {
    let mut obstacles = Vec::new();
    let mut domain: Option<String> = None;
    for mut b in root.list("RigidBodies", cx)? {
        let dynamic_path = b.key("isDynamic");
        let dynamic = b.boolean("isDynamic", cx)? == Some(true);
        // SPlisHSPlasH's default rigid-body density.
        let density = if dynamic { Some(b.num_or("density", 1000.0, cx)?) } else { None };
        if b.boolean("isAnimated", cx)? == Some(true) {
            return Err(cx.err(&b.key("isAnimated"), "true: animated rigid bodies are not supported yet; set it to false for a static obstacle"));
        }
        let gp = b.key("geometryFile");
        let file = match b.string("geometryFile", cx)? {
            Some(f) => f,
            None if b.has("particleFile") => {
                return Err(cx.err(&b.key("particleFile"), "boundary particle files cannot be read; give the body's geometryFile (an OBJ mesh)"))
            }
            None => return Err(cx.err(&gp, "is required: the OBJ (or PLY) mesh of the rigid body")),
        };
        let (geo, resolved) = geometry(&file, &gp, cx)?;
        let (q, axis, angle) = rotation(&mut b, cx)?;
        let s = b.scale("scale", cx)?;
        let tr = b.vec3("translation", cx)?.unwrap_or(DVec3::ZERO);
        let is_wall = b.boolean("isWall", cx)?.unwrap_or(false);
        let invert_path = b.key("mapInvert");
        if b.boolean("mapInvert", cx)? == Some(true) {
            // The fluid is inside: the domain.
            if let Some(first) = &domain {
                return Err(cx.err(&invert_path, format!("true: a second inverted body; tidal has one domain box, already given by {first}")));
            }
            let (lo, hi) = match geo {
                Geometry::Box(lo, hi) => placed_box(lo, hi, q, s, tr).ok_or_else(|| {
                    cx.err(&b.path, "the inverted wall box (the domain) is rotated off the axes; tidal's domain is an axis-aligned box (rotate by multiples of 90 degrees)")
                })?,
                Geometry::Other(n, why) => {
                    return Err(cx.err(
                        &gp,
                        format!(
                            "{} ({n} distinct vertices): {why}; an inverted body (mapInvert) is tidal's domain, which must be an axis-aligned box mesh",
                            resolved.display()
                        ),
                    ))
                }
            };
            let mut d = Table::new();
            d.insert("min".into(), floats(lo));
            d.insert("max".into(), floats(hi));
            d.insert("slip".into(), Value::String("free-slip".into()));
            t.insert("domain".into(), Value::Table(d));
            cx.from("domain", &b.path);
            domain = Some(b.path.clone());
            b.finish(cx, |k| rigid_reason(k, true));
            continue;
        }
        if is_wall {
            cx.note(&b.key("isWall"), "true is not used: tidal draws every obstacle (SPlisHSPlasH does not render walls)");
        }
        let o = obstacle_table(&geo, &file, (q, s, tr), (axis, angle), density, &dynamic_path, cx)?;
        cx.from(&format!("obstacle[{}]", obstacles.len()), &b.path);
        obstacles.push(Value::Table(o));
        b.finish(cx, |k| rigid_reason(k, false));
    }
    if domain.is_none() {
        return Err(cx.err(
            "RigidBodies",
            "the domain cannot be derived: tidal's domain is the box the fluid is inside, given in SPlisHSPlasH as a RigidBodies \
             entry with \"mapInvert\": true (and usually \"isWall\": true) whose geometryFile is an axis-aligned box mesh (e.g. a unit-box \
             OBJ scaled to the tank); add one",
        ));
    }
    Ok(obstacles)
}

/// A (not inverted) rigid body as an `[[obstacle]]` table: a box mesh as a box (its centre
/// placed by the pose `(q, s, tr)`), any other mesh by file; the rotation as axis and angle, the
/// scale, and `density` for a dynamic body, which must be a box.
fn obstacle_table(geo: &Geometry, file: &str, (q, s, tr): (DQuat, DVec3, DVec3), (axis, angle): (DVec3, f64), density: Option<f64>, dynamic_path: &str, cx: &Cx) -> Result<Table> {
    let mut o = Table::new();
    match *geo {
        Geometry::Box(lo, hi) => {
            // The box's centre in the file is its local origin in tidal's schema.
            let c = 0.5 * (lo + hi);
            o.insert("shape".into(), Value::String("box".into()));
            o.insert("size".into(), floats(hi - lo));
            o.insert("translation".into(), floats(q * (s * c) + tr));
        }
        Geometry::Other(..) => {
            o.insert("shape".into(), Value::String("mesh".into()));
            o.insert("mesh".into(), Value::String(file.to_string()));
            o.insert("translation".into(), floats(tr));
        }
    }
    if angle != 0.0 {
        o.insert("axis".into(), floats(axis));
        o.insert("angle".into(), float(angle.to_degrees()));
    }
    if s != DVec3::ONE {
        o.insert("scale".into(), floats(s));
    }
    if let Some(d) = density {
        if o.get("shape").and_then(Value::as_str) != Some("box") {
            return Err(cx.err(dynamic_path, format!("true with the mesh {file}: tidal's dynamic bodies are boxes, spheres and cylinders; give a box mesh or set it to false")));
        }
        o.insert("dynamic".into(), Value::Boolean(true));
        o.insert("density".into(), float(d));
    }
    Ok(o)
}

fn rigid_reason(k: &str, domain: bool) -> &'static str {
    match k {
        "color" => "tidal draws obstacles in its own colour",
        "mapThickness" | "mapResolution" | "mapFile" => "tidal's boundary is particles, not a volume or density map",
        "samplingMode" | "particleFile" => "tidal samples boundary particles on its own lattice",
        "isWall" if domain => "tidal draws the domain as its box edges",
        "density" => "the body is static",
        _ => "",
    }
}

/// The material of the fluid blocks' id (tidal has one fluid).
fn materials(root: &mut Obj, ids: &[(String, String)], cfg: &Config, t: &mut Table, sim: &mut Table, cx: &mut Cx) -> Result<f64> {
    let mut m = fluid_material(root, ids, cx)?;
    let mut mat = Table::new();
    let rho_path = if m.has("density0") { m.key("density0") } else { "Configuration.density0".to_string() };
    let rho = m.num("density0", cx)?.or(cfg.density0).unwrap_or(default::DENSITY0);
    mat.insert("rest_density".into(), float(rho));
    cx.from("material.rest_density", &rho_path);
    viscosity(&mut m, &mut mat, t, cx)?;
    surface_tension(&mut m, &mut mat, cfg, cx)?;
    // XSPH: SPlisHSPlasH's default is 0 (off).
    let [(xsph, xp), (xb, xbp)] = coefficients(&mut m, "XSPH", ["xsph", "xsphBoundary"], cx)?;
    if xb.is_some_and(|x| x != 0.0) {
        cx.note(&xbp, "is not used: tidal's XSPH smooths among fluid particles only");
    }
    if cfg.solver_wcsph {
        if xsph.is_some_and(|x| x != 0.0) {
            cx.note(&xp, "is not used: tidal's XSPH smoothing belongs to its DFSPH");
        }
    } else {
        sim.insert("xsph".into(), float(xsph.unwrap_or(0.0)));
        cx.from("simulation.xsph", &xp);
    }

    for (key, names) in [
        ("vorticityMethod", &["None", "Bender et al. 2017", "Vorticity confinement", "Liu et al. 2021"][..]),
        ("dragMethod", &["None", "Macklin et al. 2014", "Gissler et al. 2017"][..]),
    ] {
        let p = m.key(key);
        if let Some(k) = m.int(key, cx)?.filter(|k| *k != 0) {
            let name = usize::try_from(k).ok().and_then(|i| names.get(i)).copied().unwrap_or("unknown");
            cx.note(&p, format!("{k} ({name}) is not used: tidal has no such model, so the effect is left out"));
            if let Some(mut b) = m.obj(name, cx)? {
                b.map.clear();
            }
        }
    }
    let ep = m.key("elasticityMethod");
    if let Some(k) = m.int("elasticityMethod", cx)?.filter(|k| *k != 0) {
        return Err(cx.err(&ep, format!("{k}: elastic solids are not supported; tidal simulates fluid only (set it to 0)")));
    }
    m.finish(cx, |k| match k {
        "colorField" | "colorMapType" | "renderMinValue" | "renderMaxValue" => "tidal's passes have their own colouring",
        "maxEmitterParticles" => "tidal sizes its buffers from the emitters' rate and duration (simulation.max_particles)",
        "emitterReuseParticles" | "emitterBoxMin" | "emitterBoxMax" => "tidal does not reuse particles that leave a box (use a [[drain]])",
        _ => "",
    });
    t.insert("material".into(), Value::Table(mat));
    Ok(rho)
}

/// The material of the scene's one fluid phase (the blocks' common id); a second phase is an
/// error, the other materials are noted as unused.
fn fluid_material(root: &mut Obj, ids: &[(String, String)], cx: &mut Cx) -> Result<Obj> {
    let id = ids.first().map(|(i, _)| i.clone()).unwrap_or_else(|| default::ID.to_string());
    if let Some((other, at)) = ids.iter().find(|(i, _)| *i != id) {
        return Err(cx.err(at, format!("{other:?} is a second fluid phase (the first block's id is {id:?}); tidal simulates one fluid: give every block the same id")));
    }
    let mut chosen: Option<Obj> = None;
    for mut m in root.list("Materials", cx)? {
        let mid = m.string("id", cx)?.unwrap_or_else(|| default::ID.to_string());
        if mid == id && chosen.is_none() {
            chosen = Some(m);
        } else {
            cx.note(&m.path, format!("the material {mid:?} is not used: no fluid block has its id"));
            // Its keys are not reported one by one.
            m.map.clear();
        }
    }
    Ok(chosen.unwrap_or_else(|| Obj::empty("Materials")))
}

/// A method's coefficients: in the block named after it (newer files), else flat (older ones).
fn coefficients<const N: usize>(m: &mut Obj, block: &str, keys: [&str; N], cx: &mut Cx) -> Result<[(Option<f64>, String); N]> {
    let mut b = m.obj(block, cx)?;
    let mut out: [(Option<f64>, String); N] = std::array::from_fn(|_| (None, String::new()));
    for (o, key) in out.iter_mut().zip(keys) {
        *o = match b.as_mut().filter(|b| b.has(key)) {
            Some(b) => (b.num(key, cx)?, b.key(key)),
            None => (m.num(key, cx)?, m.key(key)),
        };
    }
    if let Some(b) = b {
        b.finish(cx, |_| "");
    }
    Ok(out)
}

/// `viscosityMethod` and its coefficients: the methods whose coefficient is the kinematic
/// viscosity map to `material.viscosity`, a boundary viscosity to no-slip walls.
fn viscosity(m: &mut Obj, mat: &mut Table, t: &mut Table, cx: &mut Cx) -> Result<()> {
    let vm_path = m.key("viscosityMethod");
    let vm = m.int("viscosityMethod", cx)?.unwrap_or(0);
    let visc_names = ["None", "Standard viscosity", "Bender and Koschier 2017", "Peer et al. 2015", "Peer et al. 2016", "Takahashi et al. 2015 (improved)", "Weiler et al. 2018"];
    match vm {
        0 => {
            mat.insert("viscosity".into(), float(0.0));
            cx.from("material.viscosity", &vm_path);
        }
        1 | 5 | 6 => {
            let name = visc_names[vm as usize];
            let [(nu, p), (nb, pb)] = coefficients(m, name, ["viscosity", "viscosityBoundary"], cx)?;
            mat.insert("viscosity".into(), float(nu.unwrap_or(default::VISCOSITY)));
            cx.from("material.viscosity", &p);
            if vm != 1 {
                cx.note(&vm_path, format!("{vm} ({name}, an implicit solve): tidal integrates the same kinematic viscosity explicitly (SPlisHSPlasH's standard form)"));
            }
            if let Some(nb) = nb.filter(|v| *v > 0.0) {
                let mut d = t.get("domain").and_then(|v| v.as_table()).cloned().unwrap_or_default();
                d.insert("slip".into(), Value::String("no-slip".into()));
                t.insert("domain".into(), Value::Table(d));
                cx.from("domain.slip", &pb);
                cx.note(&pb, format!("{nb}: the walls are no-slip in tidal, at the fluid's viscosity (not a separate boundary coefficient)"));
            }
        }
        2..=4 => {
            return Err(cx.err(
                &vm_path,
                format!(
                    "{vm} ({}) is not supported: its coefficient is not a kinematic viscosity; allowed: 0 (none), 1 (standard), 5 (Takahashi et al. 2015), 6 (Weiler et al. 2018)",
                    visc_names[vm as usize]
                ),
            ))
        }
        v => return Err(cx.err(&vm_path, format!("{v} is not a viscosity method; allowed: 0..=6"))),
    }

    Ok(())
}

/// `surfaceTensionMethod`: Akinci et al. 2013 is tidal's DFSPH model.
fn surface_tension(m: &mut Obj, mat: &mut Table, cfg: &Config, cx: &mut Cx) -> Result<()> {
    let st_path = m.key("surfaceTensionMethod");
    let st = m.int("surfaceTensionMethod", cx)?.unwrap_or(0);
    let st_names = ["None", "Becker & Teschner 2007", "Akinci et al. 2013", "He et al. 2014", "Jeske et al. 2023", "Zorilla, Ritter, et al. 2020"];
    match st {
        0 => {
            mat.insert("surface_tension_model".into(), Value::String("none".into()));
            cx.from("material.surface_tension_model", &st_path);
            if m.has("surfaceTension") {
                cx.unused(&m.key("surfaceTension"), "surfaceTensionMethod is 0 (none)");
                m.take("surfaceTension");
            }
        }
        2 => {
            if cfg.solver_wcsph {
                return Err(cx.err(&st_path, "2 (Akinci et al. 2013) needs DFSPH in tidal (simulationMethod 4); its WCSPH has the paper's surface tension only"));
            }
            let [(k, p)] = coefficients(m, st_names[2], ["surfaceTension"], cx)?;
            mat.insert("surface_tension_model".into(), Value::String("akinci2013".into()));
            mat.insert("surface_tension".into(), float(k.unwrap_or(default::SURFACE_TENSION)));
            cx.from("material.surface_tension_model", &st_path);
            cx.from("material.surface_tension", &p);
        }
        1 | 3..=5 => {
            return Err(cx.err(&st_path, format!("{st} ({}) is not supported; allowed: 0 (none), 2 (Akinci et al. 2013)", st_names[st as usize])))
        }
        v => return Err(cx.err(&st_path, format!("{v} is not a surface tension method; allowed: 0..=5"))),
    }

    Ok(())
}

/// The scene text SPlisHSPlasH reads, as tidal's schema. `origin` is the file (for messages and
/// to resolve geometry files).
pub fn to_table(text: &str, origin: &str) -> Result<Mapped> {
    let root = parse(text, origin)?;
    let dir = Path::new(origin).parent().map(Path::to_path_buf).filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| PathBuf::from("."));
    let mut cx = Cx { origin, dir, unused: Vec::new(), notes: Vec::new(), provenance: Vec::new() };
    let mut root = Obj::new("", root, &cx).map_err(|_| {
        cx.err("", "a SPlisHSPlasH scene is a JSON object ({\"Configuration\": ..., \"RigidBodies\": [...], \"FluidBlocks\": [...]})")
    })?;
    let (key, what) = ("AnimationFields", "animation fields");
    let list = root.list(key, &cx)?;
    if let Some(first) = list.first() {
        let n = list.len();
        let entries = if n == 1 { "1 entry".to_string() } else { format!("{n} entries") };
        return Err(cx.err(&first.path, format!("{what} are not supported yet; remove the {key} block ({entries})")));
    }
    let mut t = Table::new();
    t.insert("description".into(), Value::String(format!("SPlisHSPlasH scene {}", Path::new(origin).file_name().and_then(|n| n.to_str()).unwrap_or(origin))));
    let (mut cfg, r) = configuration(&mut root, &mut t, &mut cx)?;
    let obstacles = rigid_bodies(&mut root, &mut t, &mut cx)?;
    let mut ids = Vec::new();
    let mut fluid = Vec::new();
    fluid_blocks(&mut root, r, &mut ids, &mut fluid, &mut cx)?;
    fluid_models(&mut root, &mut ids, &mut fluid, &mut cx)?;
    let emitter = emitters(&mut root, r, &mut ids, &mut cx)?;
    if fluid.is_empty() {
        return Err(cx.err("FluidBlocks", "no fluid: add a FluidBlocks entry (or a FluidModels entry with an OBJ box)"));
    }
    let mut sim = std::mem::take(&mut cfg.sim);
    let rho = materials(&mut root, &ids, &cfg, &mut t, &mut sim, &mut cx)?;
    if let Some((k, n, kp)) = &cfg.wcsph {
        // p = k ((rho / rho0)^n - 1) has the speed of sound sqrt(n k / rho0) at rest density,
        // that of tidal's linear p = c^2 (rho - rho0).
        let c2 = n * k / rho;
        if c2 <= 0.0 {
            return Err(cx.err(kp, format!("stiffness {k} and exponent {n} give no speed of sound; both must be > 0")));
        }
        sim.insert("speed_of_sound".into(), float(c2.sqrt()));
        cx.from("simulation.speed_of_sound", kp);
        if *n != 1.0 {
            cx.note(kp, format!("tidal's equation of state is linear: speed_of_sound = sqrt(exponent stiffness / density0) = {:.4} m/s, SPlisHSPlasH's at rest density", c2.sqrt()));
        }
    }
    t.insert("simulation".into(), Value::Table(sim));
    t.insert("fluid".into(), Value::Array(fluid));
    if !emitter.is_empty() {
        t.insert("emitter".into(), Value::Array(emitter));
    }
    if !obstacles.is_empty() {
        t.insert("obstacle".into(), Value::Array(obstacles));
    }
    root.finish(&mut cx, |_| "");
    let mut v = Value::Table(t);
    shortest_floats(&mut v);
    let Value::Table(table) = v else { unreachable!("a table stays a table") };
    Ok(Mapped { table, warnings: cx.warnings(), provenance: cx.provenance, origin: origin.to_string() })
}

/// `path` relative to the folder `base` (both made absolute first, and canonical where they
/// exist); `path` itself if they share no root.
fn relative_to(path: &Path, base: &Path) -> PathBuf {
    let abs = |p: &Path| std::fs::canonicalize(p).or_else(|_| std::path::absolute(p)).unwrap_or_else(|_| p.to_path_buf());
    let (p, b) = (abs(path), abs(base));
    let (pc, bc): (Vec<_>, Vec<_>) = (p.components().collect(), b.components().collect());
    let common = pc.iter().zip(&bc).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return p;
    }
    let mut out = PathBuf::new();
    for _ in common..bc.len() {
        out.push("..");
    }
    for c in &pc[common..] {
        out.push(c);
    }
    out
}

/// The order sections are written in.
const SECTIONS: &[&str] = &["domain", "fluid", "obstacle", "simulation", "material", "output", "render", "camera"];

/// `tidal convert SRC.json DST.toml`: the equivalent tidal scene, validated, written whole
/// (temporary file, then rename), with a header naming the source and its warnings. Refuses to
/// replace DST unless `force`. Returns the warnings.
pub fn convert(src: &str, dst: &Path, force: bool) -> Result<Vec<String>> {
    if !is_json(src) {
        return Err(TidalError::Usage(format!("tidal convert {src:?}: the source must be a SPlisHSPlasH scene (.json)")));
    }
    if !dst.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml")) {
        return Err(TidalError::Usage(format!("tidal convert: the output {} must be a .toml file", dst.display())));
    }
    if dst.exists() && !force {
        return Err(TidalError::Usage(format!("tidal convert: {} exists; pass --force to overwrite it", dst.display())));
    }
    let text = super::source::read(Path::new(src), src)?;
    let mut mapped = to_table(&text, src)?;
    // The scene is checked as it will be run (mesh paths still relative to the JSON's folder).
    super::Scene::from_table_with(mapped.table.clone(), src, &[]).map_err(|e| mapped.explain(e))?;
    let json_dir = Path::new(src).parent().map(Path::to_path_buf).filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| PathBuf::from("."));
    let toml_dir = dst.parent().map(Path::to_path_buf).filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| PathBuf::from("."));
    if let Some(Value::Array(obstacles)) = mapped.table.get_mut("obstacle") {
        for o in obstacles.iter_mut().filter_map(|o| o.as_table_mut()) {
            if let Some(Value::String(mesh)) = o.get_mut("mesh") {
                if Path::new(mesh.as_str()).is_relative() {
                    let rel = relative_to(&json_dir.join(mesh.as_str()), &toml_dir);
                    *mesh = rel.to_str().map(str::to_string).ok_or_else(|| TidalError::Usage(format!("{}: the mesh path is not valid UTF-8", rel.display())))?;
                }
            }
        }
    }
    if !mapped.table.contains_key("name") {
        // The JSON scene's own name (its stem), so both write to the same out/<name>/ folder.
        let stem = Path::new(src).file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let ok = !stem.is_empty() && stem.len() <= 100 && !stem.starts_with('.') && stem.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
        if ok {
            mapped.table.insert("name".into(), Value::String(stem.to_string()));
        }
    }
    let fail = |e: toml::ser::Error| TidalError::Other(format!("cannot write {} as TOML: {e}", dst.display()));
    let mut out = format!("# Converted by `tidal convert` from the SPlisHSPlasH scene {src}.\n");
    if !mapped.warnings.is_empty() {
        out.push_str("# Not carried over, or carried over in part:\n");
        for w in &mapped.warnings {
            let w = w.strip_prefix(&format!("{src}: ")).unwrap_or(w);
            out.push_str(&format!("#   {w}\n"));
        }
    }
    out.push('\n');
    let mut top = Table::new();
    for (k, v) in &mapped.table {
        if !SECTIONS.contains(&k.as_str()) {
            top.insert(k.clone(), v.clone());
        }
    }
    out.push_str(&toml::to_string(&top).map_err(fail)?);
    for s in SECTIONS {
        if let Some(v) = mapped.table.get(*s) {
            let mut one = Table::new();
            one.insert((*s).to_string(), v.clone());
            out.push('\n');
            out.push_str(&toml::to_string(&one).map_err(fail)?);
        }
    }
    crate::output::atomic::write_with(dst, |w| w.write_all(out.as_bytes()).map_err(|e| TidalError::io(dst, e)))?;
    Ok(mapped.warnings)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_climb_out_of_the_base_folder() {
        assert_eq!(relative_to(Path::new("/a/b/meshes/x.obj"), Path::new("/a/b")), PathBuf::from("meshes/x.obj"));
        assert_eq!(relative_to(Path::new("/a/b/meshes/x.obj"), Path::new("/a/c/d")), PathBuf::from("../../b/meshes/x.obj"));
        assert_eq!(relative_to(Path::new("/a/x.obj"), Path::new("/a")), PathBuf::from("x.obj"));
    }

    #[test]
    fn booleans_may_be_written_as_0_and_1() {
        let cx = Cx { origin: "t.json", dir: PathBuf::from("."), unused: Vec::new(), notes: Vec::new(), provenance: Vec::new() };
        let mut o = Obj::new("RigidBodies[0]", serde_json::json!({"a": 1, "b": 0, "c": true, "d": 2}), &cx).unwrap();
        assert_eq!(o.boolean("a", &cx).unwrap(), Some(true));
        assert_eq!(o.boolean("b", &cx).unwrap(), Some(false));
        assert_eq!(o.boolean("c", &cx).unwrap(), Some(true));
        let e = o.boolean("d", &cx).unwrap_err().to_string();
        assert!(e.contains("field `RigidBodies[0].d`: must be true or false (or 0 or 1), got 2"), "{e}");
    }
}
