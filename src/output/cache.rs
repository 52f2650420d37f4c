//! Reading back a particle cache that a run exported (`--export ply`): its manifest (which
//! scene and which frames), its `frames.json` index and its binary PLY frames, for
//! `tidal render --from DIR`, which re-renders the cached particles without simulating.
//!
//! A cache of every K-th frame (or of `export_fps` caches per second) is a clip of its own:
//! its frames are numbered by their place in the export schedule (frame f of an every-K cache is
//! clip frame f / K) and play at fps / K (or `export_fps`). A cache of every frame keeps the
//! simulation's frame numbers, so its frames and a simulated run's are the same clip.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::manifest::{differences, scene_content, Kind, Manifest, MANIFEST_FILE};
use super::particles::{ExportSchedule, INDEX_FILE};
use super::ParticleFrame;
use crate::error::{Result, TidalError};
use crate::scene::Scene;

/// One entry of `frames.json` (other keys, such as newer `FrameInfo` fields, are ignored).
#[derive(Clone, Debug, Deserialize)]
struct IndexEntry {
    frame: u32,
    time: f64,
    particles: usize,
    #[serde(default)]
    ply: Option<String>,
    #[serde(default)]
    vtk: Option<String>,
    /// Its diffuse particles' PLY (`[diffuse]` runs).
    #[serde(default)]
    diffuse_ply: Option<String>,
    /// The moving obstacles' poses (scenes with moving obstacles).
    #[serde(default)]
    bodies: Vec<super::BodyPose>,
}

#[derive(Deserialize)]
struct IndexFile {
    frames: Vec<IndexEntry>,
}

/// One cached frame.
#[derive(Clone, Debug, PartialEq)]
pub struct CachedFrame {
    /// The simulated frame it holds, and its number in the cache's clip.
    pub sim_frame: u32,
    pub clip_frame: u32,
    /// Simulated time, s.
    pub time: f64,
    pub particles: usize,
    /// Its PLY file.
    pub ply: PathBuf,
    /// Its diffuse particles' PLY file, when the run had them.
    pub diffuse_ply: Option<PathBuf>,
    /// The moving obstacles' poses at the frame's end.
    pub bodies: Vec<super::BodyPose>,
}

/// An exported particle cache folder (`<out>/<scene>/particles`), opened for reading.
#[derive(Clone, Debug)]
pub struct ParticleCacheDir {
    pub dir: PathBuf,
    pub manifest: Manifest,
    pub schedule: ExportSchedule,
    /// Frames per simulated second of the simulation that wrote it.
    pub sim_fps: f32,
    /// The frames on disk whole (those the manifest lists), in order.
    pub frames: Vec<CachedFrame>,
}

fn bad(dir: &Path, msg: impl std::fmt::Display) -> TidalError {
    TidalError::Usage(format!("--from {}: {msg}", dir.display()))
}

impl ExportSchedule {
    /// Parses a manifest's `every:K` / `fps:R` (with the run's `fps`).
    pub fn parse(s: &str, fps: f32) -> Option<ExportSchedule> {
        let (kind, v) = s.split_once(':')?;
        match kind {
            "every" => v.parse::<u32>().ok().filter(|k| *k >= 1).map(ExportSchedule::Every),
            "fps" => v.parse::<f32>().ok().filter(|r| r.is_finite() && *r > 0.0).map(|rate| ExportSchedule::PerSecond { rate, fps }),
            _ => None,
        }
    }

    /// The place of a picked frame `f` in the schedule: f / K, or the export tick it lands on.
    pub fn index_of(&self, f: u32) -> u32 {
        match *self {
            ExportSchedule::Every(k) => f / k.max(1),
            ExportSchedule::PerSecond { rate, fps } => (f as f64 / fps as f64 * rate as f64 + 1e-9).floor() as u32,
        }
    }

    /// How many frames of a clip of `total` frames it picks.
    pub fn count_in(&self, total: u32) -> u32 {
        match total {
            0 => 0,
            _ => self.index_of(total - 1) + 1,
        }
    }

    /// Clip frames per simulated second at `fps` simulated frames per second.
    pub fn clip_fps(&self, fps: f32) -> f32 {
        match *self {
            ExportSchedule::Every(k) => fps / k.max(1) as f32,
            ExportSchedule::PerSecond { rate, .. } => rate,
        }
    }
}

impl ParticleCacheDir {
    /// Opens `dir`: a particle cache folder with `manifest.json` and `frames.json`. The frames
    /// are those the manifest lists as written whole, with a PLY file each.
    pub fn open(dir: &Path) -> Result<ParticleCacheDir> {
        if !dir.is_dir() {
            return Err(bad(dir, "not a folder; give the particle cache folder a run exported, e.g. out/<scene>/particles"));
        }
        let manifest = Manifest::read(dir)?.ok_or_else(|| {
            bad(dir, format!("no {MANIFEST_FILE}: not a particle cache written by `tidal render --export ply`"))
        })?;
        if manifest.kind != Kind::Particles {
            return Err(bad(dir, format!("its {MANIFEST_FILE} is of a frame folder, not a particle cache (out/<scene>/particles)")));
        }
        let sim_fps = manifest.frames.fps;
        let sched_text = manifest.frames.schedule.clone().unwrap_or_else(|| "every:1".into());
        let schedule = ExportSchedule::parse(&sched_text, sim_fps)
            .ok_or_else(|| bad(dir, format!("its {MANIFEST_FILE} has an unknown export schedule {sched_text:?}")))?;
        let index_path = dir.join(INDEX_FILE);
        let text = std::fs::read(&index_path).map_err(|e| TidalError::io(&index_path, e))?;
        let index: IndexFile = serde_json::from_slice(&text)
            .map_err(|e| bad(dir, format!("{INDEX_FILE} is not a tidal frame index: {e}")))?;
        let (first, end) = (manifest.frames.first, manifest.frames.next_frame);
        let mut frames = Vec::new();
        for e in index.frames.into_iter().filter(|e| (first..end).contains(&e.frame)) {
            let Some(ply) = e.ply else {
                let has = if e.vtk.is_some() { "only a VTK file" } else { "no file" };
                return Err(bad(dir, format!("frame {} has {has}; --from reads PLY caches (render with --export ply)", e.frame)));
            };
            frames.push(CachedFrame {
                sim_frame: e.frame,
                clip_frame: schedule.index_of(e.frame),
                time: e.time,
                particles: e.particles,
                ply: dir.join(ply),
                diffuse_ply: e.diffuse_ply.map(|d| dir.join(d)),
                bodies: e.bodies,
            });
        }
        frames.sort_by_key(|f| f.sim_frame);
        if frames.is_empty() {
            return Err(bad(dir, format!("holds no finished frame (its {MANIFEST_FILE} lists frames {first}..{end})")));
        }
        Ok(ParticleCacheDir { dir: dir.to_path_buf(), manifest, schedule, sim_fps, frames })
    }

    /// Frames of the cache's clip (the planned total of the run that wrote it).
    pub fn clip_total(&self) -> u32 {
        self.schedule.count_in(self.manifest.frames.total)
    }

    /// Clip frames per simulated second.
    pub fn clip_fps(&self) -> f32 {
        self.schedule.clip_fps(self.sim_fps)
    }

    /// The cached frames whose clip numbers lie in `range`; every one of them must be on disk.
    pub fn frames_in(&self, range: std::ops::Range<u32>) -> Result<Vec<CachedFrame>> {
        let got: Vec<CachedFrame> = self.frames.iter().filter(|f| range.contains(&f.clip_frame)).cloned().collect();
        let have = |fs: &[CachedFrame]| match (fs.first(), fs.last()) {
            (Some(a), Some(b)) => format!("clip frames {}..={} are cached", a.clip_frame, b.clip_frame),
            _ => "no frame is cached".to_string(),
        };
        for (i, want) in range.clone().enumerate() {
            if got.get(i).map(|f| f.clip_frame) != Some(want) {
                return Err(bad(
                    &self.dir,
                    format!("clip frame {want} is not in the cache ({}); choose a --frame-range inside it", have(&self.frames)),
                ));
            }
        }
        Ok(got)
    }

    /// The scene the cache was simulated from, for `tidal render --from DIR` without a scene: its
    /// origin (a built-in name or a path) and overrides that put back the manifest's domain, fluid,
    /// simulation, material, frame rate and name (so `--set`s of the simulating run are kept).
    pub fn scene_spec(&self) -> Result<(String, Vec<crate::scene::Override>)> {
        let m = &self.manifest.scene;
        let spec = m.origin.strip_prefix("builtin:").unwrap_or(&m.origin).to_string();
        let origin = format!("--from {} (its {MANIFEST_FILE})", self.dir.display());
        let mut out = Vec::new();
        let mut put = |path: &str, v: &serde_json::Value| -> Result<()> {
            let value = toml::Value::try_from(v).map_err(|e| bad(&self.dir, format!("its {MANIFEST_FILE} holds `{path}` as {v}, not a scene value: {e}")))?;
            let mut o = crate::scene::Override::flag("--from", path, value);
            o.origin = origin.clone();
            out.push(o);
            Ok(())
        };
        for key in ["domain", "fluid", "simulation", "material", "diffuse"] {
            if let Some(v) = m.content.get(key) {
                put(key, v)?;
            }
        }
        if let Some(v) = m.content.get("output").and_then(|o| o.get("fps")) {
            put("output.fps", v)?;
        }
        put("name", &serde_json::Value::String(m.name.clone()))?;
        Ok((spec, out))
    }

    /// Fails unless `scene` is the scene the cache was simulated from: the same domain, fluid,
    /// simulation, material and frame rate (the render, the camera and the material's absorption
    /// may differ: they only change how the particles look).
    pub fn check_scene(&self, scene: &Scene) -> Result<()> {
        let strip = |mut v: serde_json::Value| {
            if let Some(m) = v.get_mut("material").and_then(|m| m.as_object_mut()) {
                m.remove("absorption");
                m.remove("absorption_strength");
            }
            // The cached diffuse particles are drawn when the scene has [diffuse] on, and left
            // out when it has not: how the frame looks, not what was simulated.
            if let Some(o) = v.as_object_mut() {
                o.remove("diffuse");
            }
            v
        };
        let cached = strip(self.manifest.scene.content.clone());
        let ours = strip(scene_content(scene, Kind::Particles));
        let diff = differences(&cached, &ours);
        if diff.is_empty() {
            return Ok(());
        }
        let shown: Vec<&str> = diff.iter().take(6).map(String::as_str).collect();
        let more = if diff.len() > shown.len() { format!(" and {} more", diff.len() - shown.len()) } else { String::new() };
        Err(bad(
            &self.dir,
            format!(
                "the cache was simulated from another scene (`{}` from {}; differs in {}{more}); --from renders the particles \
                 of that simulation, so give its scene (only [render], [camera], [diffuse] and material.absorption may change), or leave \
                 the scene out to use the cache's",
                self.manifest.scene.name,
                self.manifest.scene.origin,
                shown.join(", ")
            ),
        ))
    }
}

/// Reads one PLY frame that `encode_ply` wrote (binary little-endian; properties found by
/// name, so extra properties are skipped): positions, velocities, density, pressure, normals,
/// class and ids.
pub fn read_ply(path: &Path, frame: u32, time: f64) -> Result<ParticleFrame> {
    let bytes = std::fs::read(path).map_err(|e| TidalError::io(path, e))?;
    let err = |msg: String| TidalError::Other(format!("{}: {msg}", path.display()));
    let end = bytes.windows(11).position(|w| w == b"end_header\n").ok_or_else(|| err("not a PLY file (no end_header)".into()))?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| err("the PLY header is not text".into()))?;
    let mut lines = header.lines();
    if lines.next() != Some("ply") {
        return Err(err("not a PLY file (it must start with `ply`)".into()));
    }
    let mut n = None;
    let mut props: Vec<(String, usize)> = Vec::new();
    let mut in_vertex = false;
    for line in lines {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", "binary_little_endian", _] => {}
            ["format", other, ..] => return Err(err(format!("PLY format {other} is not supported (tidal writes binary_little_endian)"))),
            ["element", "vertex", count] => {
                n = Some(count.parse::<usize>().map_err(|_| err(format!("bad vertex count {count:?}")))?);
                in_vertex = true;
            }
            ["element", ..] => in_vertex = false,
            ["property", ty, name] if in_vertex => {
                let size = match *ty {
                    "char" | "uchar" | "int8" | "uint8" => 1,
                    "short" | "ushort" | "int16" | "uint16" => 2,
                    "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
                    "double" | "float64" => 8,
                    other => return Err(err(format!("PLY property type {other} is not supported"))),
                };
                props.push((format!("{ty} {name}"), size));
            }
            _ => {}
        }
    }
    let n = n.ok_or_else(|| err("no `element vertex` in the PLY header".into()))?;
    let stride: usize = props.iter().map(|p| p.1).sum();
    let body = &bytes[end + 11..];
    if body.len() < n * stride {
        return Err(err(format!("truncated: {n} vertices of {stride} bytes need {} bytes, the file has {}", n * stride, body.len())));
    }
    let offset = |want: &str| -> Result<usize> {
        let mut at = 0;
        for (p, size) in &props {
            if p == want {
                return Ok(at);
            }
            at += size;
        }
        Err(err(format!("no `property {want}` in the PLY header (not a tidal particle cache)")))
    };
    let f32_at = |i: usize, off: usize| {
        let b = &body[i * stride + off..i * stride + off + 4];
        f32::from_le_bytes([b[0], b[1], b[2], b[3]])
    };
    let names = ["x", "y", "z", "vx", "vy", "vz", "density", "pressure", "nx", "ny", "nz"];
    let mut off = [0usize; 11];
    for (o, name) in off.iter_mut().zip(names) {
        *o = offset(&format!("float {name}"))?;
    }
    let (surface, id) = (offset("uchar surface")?, offset("uint id")?);
    let mut out = ParticleFrame { frame, time, ..Default::default() };
    for i in 0..n {
        let f = |k: usize| f32_at(i, off[k]);
        out.pos.push([f(0), f(1), f(2)]);
        out.vel.push([f(3), f(4), f(5)]);
        out.density.push(f(6));
        out.pressure.push(f(7));
        out.normal.push([f(8), f(9), f(10)]);
        out.class.push(body[i * stride + surface]);
        let b = &body[i * stride + id..i * stride + id + 4];
        out.id.push(u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    }
    Ok(out)
}
