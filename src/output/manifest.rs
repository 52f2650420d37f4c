//! The manifest of an output folder (`manifest.json` beside the frames): which scene the
//! frames are of (a hash of every key that changes them), which frames this run has written
//! whole so far, and how the run ended. It is rewritten (whole) as frames land, so after any
//! stop, even SIGKILL, it never claims a frame that is not on disk. `tidal encode` uses only
//! the frames it lists; a rerun of another scene into the folder is refused unless
//! `--overwrite`; a resume continues from `next_frame` (and `checkpoint`, when one is recorded).

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

use super::atomic::write_atomic;
use crate::error::{Result, TidalError};
use crate::scene::Scene;

/// File name of the manifest in an output folder.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Version of the manifest's layout.
pub const MANIFEST_VERSION: u32 = 1;

/// What an output folder holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Rendered PNG frames of one pass.
    Frames,
    /// Particle caches (PLY / VTK) and their indexes.
    Particles,
    /// Surface meshes (`--export mesh`).
    Mesh,
}

/// How the run that wrote the folder ended (`Running` while it runs, and after a crash).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    Running,
    /// Every frame of the clip was written.
    Complete,
    /// Stopped early (a key, a signal): the frames listed are whole.
    Stopped,
    /// Ended by an error: the frames listed are whole.
    Failed,
}

/// The scene the frames are of.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneRecord {
    pub name: String,
    /// The file path or `builtin:<name>` it was read from (not part of the hash).
    pub origin: String,
    /// `sha256:<hex>` of `content`.
    pub hash: String,
    /// Every scene key that changes this folder's files (see `scene_content`).
    pub content: Value,
}

/// The frames of this run that are on disk whole.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameRange {
    /// The first frame written from this scene (0, or where an earlier run of it started).
    pub first: u32,
    /// One past the last frame written whole: frames `first..next_frame` are on disk, and a
    /// resume continues at `next_frame`.
    pub next_frame: u32,
    /// The clip's planned frame count.
    pub total: u32,
    /// Frames per simulated second.
    pub fps: f32,
    /// For particle caches: the frames that get a cache, as `every:K` or `fps:R`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub schedule: Option<String>,
}

/// A simulation checkpoint a resume can start from (written by the run's checkpoint code).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The frame whose start state it holds.
    pub frame: u32,
    /// Its file, relative to the manifest's folder or absolute.
    pub path: PathBuf,
}

/// The manifest of one output folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub version: u32,
    pub kind: Kind,
    /// The tidal version that wrote it.
    pub tidal: String,
    pub scene: SceneRecord,
    /// Render pass and image size (frame folders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pass: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[u32; 2]>,
    pub frames: FrameRange,
    pub status: Status,
    /// The writing process and GPU.
    pub pid: u32,
    pub adapter: String,
    /// RFC 3339, UTC.
    pub started: String,
    pub updated: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<Checkpoint>,
}

/// The scene keys that change a folder's files, as canonical JSON (sorted keys): everything but
/// where and how much is written (`output.*` except `fps`), the name (it is the folder) and the
/// description; particle caches and meshes also leave out `render` and `camera`, meshes add `mesh`.
pub fn scene_content(scene: &Scene, kind: Kind) -> Value {
    let mut v = json!({
        "domain": scene.domain,
        "fluid": scene.fluid,
        "simulation": scene.simulation,
        "material": scene.material,
        "output": { "fps": scene.output.fps },
    });
    if kind == Kind::Frames {
        v["render"] = json!(scene.render);
        v["camera"] = json!(scene.camera);
    }
    if kind == Kind::Mesh {
        v["mesh"] = json!(scene.mesh);
    }
    // Spray, foam and bubbles change the frames and the particle caches; only when on, so the
    // hashes of the scenes without them stay as they were.
    if scene.diffuse.enabled && kind != Kind::Mesh {
        v["diffuse"] = json!(scene.diffuse);
    }
    // Obstacles (only when there are any, as above), with the content of each mesh file: an
    // edited mesh changes the simulation as much as an edited key.
    if !scene.obstacle.is_empty() {
        v["obstacle"] = json!(scene.obstacle);
        let meshes: Vec<Option<String>> = scene.obstacle.iter().map(|o| crate::sim::obstacle::mesh_digest(o, &scene.origin)).collect();
        if meshes.iter().any(Option::is_some) {
            v["obstacle_mesh_sha256"] = json!(meshes);
        }
    }
    // Emitters and drains (only when there are any).
    if !scene.emitter.is_empty() {
        v["emitter"] = json!(scene.emitter);
    }
    if !scene.drain.is_empty() {
        v["drain"] = json!(scene.drain);
    }
    tidy_floats(&mut v);
    v
}

/// Writes every number that is an `f32` (all scene floats are) in its shortest `f32` form:
/// `0.002`, not `0.0020000000949949026`.
fn tidy_floats(v: &mut Value) {
    match v {
        Value::Number(n) if n.is_f64() => {
            if let Some(x) = n.as_f64() {
                let short: Option<f64> = format!("{}", x as f32).parse().ok();
                if let Some(num) = short.filter(|_| (x as f32) as f64 == x).and_then(serde_json::Number::from_f64) {
                    *n = num;
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(tidy_floats),
        Value::Object(o) => o.values_mut().for_each(tidy_floats),
        _ => {}
    }
}

/// `sha256:<hex>` of the canonical JSON of `content`.
pub fn content_hash(content: &Value) -> String {
    let bytes = serde_json::to_vec(content).unwrap_or_default();
    let digest = Sha256::digest(&bytes);
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

/// Dotted paths where `a` and `b` differ, with both values: `render.width (128 -> 96)`.
pub fn differences(a: &Value, b: &Value) -> Vec<String> {
    let mut out = Vec::new();
    diff_into(a, b, String::new(), &mut out);
    out
}

fn diff_into(a: &Value, b: &Value, at: String, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let path = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
                diff_into(x.get(k).unwrap_or(&Value::Null), y.get(k).unwrap_or(&Value::Null), path, out);
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (x, y)) in x.iter().zip(y).enumerate() {
                diff_into(x, y, format!("{at}[{i}]"), out);
            }
        }
        // Numbers read back from JSON may differ from the written ones in the last bit.
        (Value::Number(x), Value::Number(y))
            if x.as_f64().zip(y.as_f64()).is_some_and(|(x, y)| (x - y).abs() <= 1e-12 * x.abs().max(y.abs())) => {}
        _ if a != b => {
            let show = |v: &Value| {
                let s = v.to_string();
                if s.chars().count() > 40 { format!("{}...", s.chars().take(37).collect::<String>()) } else { s }
            };
            out.push(format!("{at} ({} -> {})", show(a), show(b)));
        }
        _ => {}
    }
}

/// Now, RFC 3339 UTC to the second.
pub fn now() -> String {
    humantime::format_rfc3339_seconds(SystemTime::now()).to_string()
}

impl Manifest {
    /// A new manifest for a run of `scene` into a folder of `kind`, frames from `first`.
    pub fn new(scene: &Scene, kind: Kind, first: u32, adapter: &str) -> Manifest {
        let content = scene_content(scene, kind);
        let started = now();
        Manifest {
            version: MANIFEST_VERSION,
            kind,
            tidal: env!("CARGO_PKG_VERSION").to_string(),
            scene: SceneRecord {
                name: scene.name.clone(),
                origin: scene.origin.clone(),
                hash: content_hash(&content),
                content,
            },
            pass: (kind == Kind::Frames).then(|| scene.render.pass.as_str().to_string()),
            size: (kind == Kind::Frames).then_some([scene.render.width, scene.render.height]),
            frames: FrameRange {
                first,
                next_frame: first,
                total: scene.output.frames,
                fps: scene.output.fps,
                schedule: matches!(kind, Kind::Particles | Kind::Mesh).then(|| match scene.output.export_fps {
                    Some(r) => format!("fps:{r}"),
                    None => format!("every:{}", scene.output.export_every),
                }),
            },
            status: Status::Running,
            pid: std::process::id(),
            adapter: adapter.to_string(),
            started: started.clone(),
            updated: started,
            checkpoint: None,
        }
    }

    /// The last frame on disk whole, if any.
    pub fn last_completed(&self) -> Option<u32> {
        (self.frames.next_frame > self.frames.first).then(|| self.frames.next_frame - 1)
    }

    /// Reads `dir/manifest.json`; `Ok(None)` when there is none.
    pub fn read(dir: &Path) -> Result<Option<Manifest>> {
        let path = dir.join(MANIFEST_FILE);
        let bytes = match fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(TidalError::io(&path, e)),
        };
        serde_json::from_slice(&bytes).map(Some).map_err(|e| {
            TidalError::Other(format!("{}: not a tidal manifest ({e}); remove it or use --overwrite", path.display()))
        })
    }

    /// Writes `dir/manifest.json` whole, stamping `updated`.
    pub fn write(&mut self, dir: &Path) -> Result<()> {
        self.updated = now();
        let json = serde_json::to_vec_pretty(self).map_err(|e| TidalError::Other(format!("cannot serialise the manifest: {e}")))?;
        write_atomic(&dir.join(MANIFEST_FILE), &json)
    }
}
