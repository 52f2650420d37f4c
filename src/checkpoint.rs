//! Checkpoints of a `tidal render` run, so `--resume` can continue after any stop (a signal, a
//! crash, SIGKILL, a reboot) with frames bit-identical to an uninterrupted run.
//!
//! A checkpoint holds the simulation state at the *start* of a frame (every buffer in
//! `sim::buffers::CHECKPOINT`, or the CPU twin's vectors, plus the step count), in
//! `<dir>/<scene>/checkpoint/frame_NNNNN.ckpt`: the magic `TIDALCKP`, a little-endian u32 header
//! length, a JSON `Header` (format version, scene hash and content, particle count, device,
//! engine, frame, steps, time, the sections and a SHA-256 of their bytes), then the sections'
//! raw bytes. Each file is written to a temporary name, fsynced and renamed; the newest few are
//! kept (see `prune`), so the one a resume needs is never deleted before its frames are on disk.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};

use crate::error::{Result, TidalError};
use crate::output::atomic;
use crate::output::list::run_dir;
use crate::output::manifest::{content_hash, differences, now, scene_content, Kind};
use crate::scene::Scene;

/// Version of the checkpoint layout; a resume refuses other versions.
pub const FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"TIDALCKP";
/// Name of the checkpoint folder inside the run folder.
pub const DIR_NAME: &str = "checkpoint";
/// Checkpoints at most this far apart in wall time, whatever `every` says.
pub const MAX_INTERVAL: Duration = Duration::from_secs(600);
/// Default of `--checkpoint-every`, frames.
pub const DEFAULT_EVERY: u32 = 50;

/// When a run writes checkpoints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Policy {
    /// Every this many frames (0: never), and at least every `max_interval` of wall time.
    pub every: u32,
    pub max_interval: Duration,
    /// Keep every checkpoint (`--keep-checkpoints`: later `--frame-range` runs start from the
    /// nearest one) instead of only the newest a resume needs.
    pub keep: bool,
}

impl Default for Policy {
    fn default() -> Self {
        Policy { every: DEFAULT_EVERY, max_interval: MAX_INTERVAL, keep: false }
    }
}

impl Policy {
    pub const OFF: Policy = Policy { every: 0, max_interval: MAX_INTERVAL, keep: false };

    /// `--checkpoint-every`: a frame count, or `0` / `never` / `off`.
    pub fn parse(s: &str) -> std::result::Result<Policy, String> {
        let t = s.trim();
        if matches!(t.to_ascii_lowercase().as_str(), "never" | "off" | "0") {
            return Ok(Policy::OFF);
        }
        match t.parse::<u32>() {
            Ok(k) => Ok(Policy { every: k, ..Policy::default() }),
            Err(_) => Err(format!("`{s}` is not a frame count; expected a whole number of frames (e.g. 50), or 0 / never to turn checkpoints off")),
        }
    }

    pub fn enabled(&self) -> bool {
        self.every > 0
    }

    /// Whether the state at the start of `frame` is due, `since` frames and `elapsed` after the
    /// last checkpoint (or the run's start).
    pub fn due(&self, since: u32, elapsed: Duration) -> bool {
        self.enabled() && since > 0 && (since >= self.every || elapsed >= self.max_interval)
    }
}

/// One section of a checkpoint's body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SectionInfo {
    pub name: String,
    pub bytes: u64,
}

/// The JSON header of a checkpoint file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub format: u32,
    pub tidal: String,
    pub scene: String,
    /// `sha256:` of the simulation keys (`scene_content(.., Kind::Particles)`, as the particle
    /// manifest): render and camera keys may change between a run and its resume.
    pub scene_hash: String,
    pub content: Value,
    pub particles: u32,
    /// The GPU adapter, and whether the GPU stages or the CPU twins ran (`gpu` / `cpu`).
    pub device: String,
    pub engine: String,
    /// The frame whose start state this is, the substeps taken before it and the simulated time, s.
    pub frame: u32,
    pub steps: u64,
    pub time: f64,
    pub written: String,
    pub sections: Vec<SectionInfo>,
    /// `sha256:` of the body (all sections in order).
    pub body_sha256: String,
}

/// A checkpoint read back: its header and sections.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub path: PathBuf,
    pub header: Header,
    pub sections: Vec<(String, Vec<u8>)>,
}

/// `<dir>/<scene>/checkpoint`.
pub fn dir_for(scene: &Scene) -> PathBuf {
    run_dir(scene).join(DIR_NAME)
}

/// The file of the checkpoint at frame `frame`.
pub fn file_name(frame: u32) -> String {
    format!("frame_{frame:05}.ckpt")
}

fn parse_name(name: &str) -> Option<u32> {
    name.strip_prefix("frame_")?.strip_suffix(".ckpt")?.parse().ok()
}

/// The simulation-state hash of `scene` (what a checkpoint must match).
pub fn scene_hash(scene: &Scene) -> (String, Value) {
    let content = scene_content(scene, Kind::Particles);
    (content_hash(&content), content)
}

fn sha(bytes: impl IntoIterator<Item = impl AsRef<[u8]>>) -> String {
    let mut h = Sha256::new();
    for b in bytes {
        h.update(b.as_ref());
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

/// What a run knows when it writes a checkpoint.
pub struct Meta<'a> {
    pub scene: &'a Scene,
    pub particles: u32,
    pub device: &'a str,
    pub engine: &'a str,
    pub frame: u32,
    pub steps: u64,
    pub time: f64,
}

/// Writes the checkpoint of `meta.frame` into `dir` whole (temporary file, fsync, rename,
/// fsync of the folder); returns its path.
pub fn write(dir: &Path, meta: &Meta<'_>, sections: &[(String, Vec<u8>)]) -> Result<PathBuf> {
    let (scene_hash, content) = scene_hash(meta.scene);
    let header = Header {
        format: FORMAT_VERSION,
        tidal: env!("CARGO_PKG_VERSION").to_string(),
        scene: meta.scene.name.clone(),
        scene_hash,
        content,
        particles: meta.particles,
        device: meta.device.to_string(),
        engine: meta.engine.to_string(),
        frame: meta.frame,
        steps: meta.steps,
        time: meta.time,
        written: now(),
        sections: sections.iter().map(|(n, b)| SectionInfo { name: n.clone(), bytes: b.len() as u64 }).collect(),
        body_sha256: sha(sections.iter().map(|(_, b)| b)),
    };
    let json = serde_json::to_vec(&header).map_err(|e| TidalError::Other(format!("cannot serialise a checkpoint header: {e}")))?;
    fs::create_dir_all(dir).map_err(|e| TidalError::io(dir, e))?;
    let path = dir.join(file_name(meta.frame));
    let tmp = atomic::temp_path(&path, "tmp");
    let file = atomic::create_registered(&tmp)?;
    let res = (|| {
        let mut w = std::io::BufWriter::new(file);
        let io = |e| TidalError::io(&tmp, e);
        w.write_all(MAGIC).map_err(io)?;
        w.write_all(&(json.len() as u32).to_le_bytes()).map_err(io)?;
        w.write_all(&json).map_err(io)?;
        for (_, b) in sections {
            w.write_all(b).map_err(io)?;
        }
        let file = w.into_inner().map_err(|e| TidalError::io(&tmp, e.into_error()))?;
        file.sync_all().map_err(io)?;
        drop(file);
        fs::rename(&tmp, &path).map_err(|e| TidalError::io(&path, e))?;
        // The rename itself reaches the disk with the folder's metadata.
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if res.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    atomic::unregister_temp(&tmp);
    res.map(|()| path)
}

/// Reads and verifies one checkpoint file (magic, version, lengths, body hash).
pub fn read(path: &Path) -> Result<Checkpoint> {
    let bytes = fs::read(path).map_err(|e| TidalError::io(path, e))?;
    let bad = |what: &str| TidalError::Other(format!("{}: not a usable tidal checkpoint ({what})", path.display()));
    if bytes.len() < 12 || &bytes[..8] != MAGIC {
        return Err(bad("no TIDALCKP header"));
    }
    let hlen = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
    let body_at = 12usize.checked_add(hlen).filter(|&e| e <= bytes.len()).ok_or_else(|| bad("truncated header"))?;
    let header: Header = serde_json::from_slice(&bytes[12..body_at]).map_err(|e| bad(&format!("header: {e}")))?;
    if header.format != FORMAT_VERSION {
        return Err(bad(&format!("format version {}, this tidal reads {FORMAT_VERSION}", header.format)));
    }
    let mut at = body_at;
    let mut sections = Vec::new();
    for s in &header.sections {
        let end = at.checked_add(s.bytes as usize).filter(|&e| e <= bytes.len()).ok_or_else(|| bad("truncated body"))?;
        sections.push((s.name.clone(), bytes[at..end].to_vec()));
        at = end;
    }
    if at != bytes.len() {
        return Err(bad("trailing bytes"));
    }
    if sha(sections.iter().map(|(_, b)| b)) != header.body_sha256 {
        return Err(bad("body checksum mismatch"));
    }
    Ok(Checkpoint { path: path.to_path_buf(), header, sections })
}

/// The checkpoint frames in `dir`, ascending.
pub fn list(dir: &Path) -> Vec<u32> {
    let mut v: Vec<u32> = fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok()).filter_map(|e| e.file_name().to_str().and_then(parse_name)).collect())
        .unwrap_or_default();
    v.sort_unstable();
    v
}

/// Removes every checkpoint of `dir` (a fresh run of the scene starts over).
pub fn clear(dir: &Path) -> Result<()> {
    atomic::remove_matching(dir, |n| parse_name(n).is_some() || atomic::is_temp(n))
}

/// Deletes old checkpoints: keeps every one newer than `covered` (the frames before them are
/// not all on disk yet) and the newest at or before it, the one a resume would use now.
pub fn prune(dir: &Path, covered: u32) -> Result<()> {
    let frames = list(dir);
    let keep_from = frames.iter().rev().find(|&&f| f <= covered).copied().unwrap_or(0);
    for f in frames.into_iter().filter(|&f| f < keep_from) {
        let p = dir.join(file_name(f));
        fs::remove_file(&p).map_err(|e| TidalError::io(&p, e))?;
    }
    Ok(())
}

/// Finds the checkpoint a resume of `scene` on `device` / `engine` starts from: the newest
/// valid one at or before `covered` (every output folder has the frames before it). A
/// checkpoint of another scene, device or engine is a usage error (exit 2) naming the
/// difference.
pub fn find_for_resume(scene: &Scene, device: &str, engine: &str, particles: u32, covered: u32) -> Result<Checkpoint> {
    let dir = dir_for(scene);
    let frames = list(&dir);
    if frames.is_empty() {
        return Err(TidalError::Usage(format!(
            "--resume: no checkpoint in {} (the run stopped before its first one, or ran with --checkpoint-every 0); \
             run again without --resume to start over",
            dir.display()
        )));
    }
    let mut skipped = Vec::new();
    for &f in frames.iter().rev() {
        if f > covered {
            skipped.push(format!("frame {f} (frames up to it are not all on disk)"));
            continue;
        }
        let ck = match read(&dir.join(file_name(f))) {
            Ok(c) => c,
            Err(e) => {
                skipped.push(e.to_string());
                continue;
            }
        };
        check(&ck, scene, device, engine, particles)?;
        return Ok(ck);
    }
    Err(TidalError::Usage(format!(
        "--resume: no usable checkpoint in {} (the output folders hold frames 0..{covered}; skipped: {}); run again \
         without --resume to start over",
        dir.display(),
        skipped.join("; ")
    )))
}

/// The checkpoint a `--frame-range A..B` run starts from: the newest one at or before `start`
/// that this scene, device and engine wrote (bit-identical frames follow from it), or None,
/// with why each one in the folder was passed over.
pub fn find_before(scene: &Scene, device: &str, engine: &str, particles: u32, start: u32) -> (Option<Checkpoint>, Vec<String>) {
    let dir = dir_for(scene);
    let mut skipped = Vec::new();
    for f in list(&dir).into_iter().rev() {
        if f > start {
            continue;
        }
        match read(&dir.join(file_name(f))).and_then(|ck| check(&ck, scene, device, engine, particles).map(|_| ck)) {
            Ok(ck) => return (Some(ck), skipped),
            Err(e) => skipped.push(format!("frame {f}: {e}")),
        }
    }
    (None, skipped)
}

/// A usage error when `ck` was not written by this scene, device and engine.
pub fn check(ck: &Checkpoint, scene: &Scene, device: &str, engine: &str, particles: u32) -> Result<()> {
    let h = &ck.header;
    let (hash, content) = scene_hash(scene);
    let at = ck.path.display();
    if h.scene_hash != hash {
        let diff = differences(&h.content, &content);
        let shown: Vec<&str> = diff.iter().take(6).map(String::as_str).collect();
        return Err(TidalError::Usage(format!(
            "--resume: {at} is of another scene (`{}`; differs in {}); resume with the scene and --set values of the \
             interrupted run, or run again without --resume",
            h.scene,
            if shown.is_empty() { "its hash".into() } else { shown.join(", ") }
        )));
    }
    if h.device != device || h.engine != engine {
        return Err(TidalError::Usage(format!(
            "--resume: {at} was written on `{}` ({} stages), this run uses `{device}` ({engine} stages); frames would \
             not match bit for bit. Resume on the same device and backend, or run again without --resume",
            h.device, h.engine
        )));
    }
    if h.particles != particles {
        return Err(TidalError::Usage(format!("--resume: {at} holds {} particles, the scene has {particles}", h.particles)));
    }
    Ok(())
}

/// The run loop's checkpoint bookkeeping: when the next one is due.
pub struct Schedule {
    pub policy: Policy,
    last_frame: u32,
    last_time: Instant,
}

impl Schedule {
    pub fn new(policy: Policy, first_frame: u32) -> Schedule {
        Schedule { policy, last_frame: first_frame, last_time: Instant::now() }
    }

    /// Whether the state at the start of `frame` should be saved.
    pub fn due(&self, frame: u32) -> bool {
        self.policy.due(frame.saturating_sub(self.last_frame), self.last_time.elapsed())
    }

    pub fn written(&mut self, frame: u32) {
        self.last_frame = frame;
        self.last_time = Instant::now();
    }
}
