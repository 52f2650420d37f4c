//! Particle caches for external tools (ParaView, splashsurf, Blender): one file per frame as
//! binary little-endian PLY and/or legacy binary VTK (`# vtk DataFile Version 4.2`, big-endian,
//! UNSTRUCTURED_GRID of VTK_VERTEX cells). Each format is an `Output` of its own with its own
//! background writer; the caches of one folder share its indexes: `frames.json` (every frame's
//! `FrameInfo`, particle count and files) and the ParaView collection `particles.pvd` of the VTK
//! frames. Every file is written whole (temporary name, then rename).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use serde::Serialize;

use super::atomic::{prepare_dir, write_atomic};
use super::manifest::Kind;
use super::names::{FrameFile, FrameName};
use super::writer::BackgroundWriter;
use super::{FrameData, FrameInfo, Output, ParticleFrame, Place, RunStart};
use crate::error::{Result, TidalError};
use crate::scene::OutputCfg;

/// File name of the ParaView collection of VTK frames.
pub const PVD_FILE: &str = "particles.pvd";
/// File name of the frame index (JSON).
pub const INDEX_FILE: &str = "frames.json";

/// A particle file format; defined with the scene keys (`output.export`).
pub use crate::scene::ExportFormat;

impl ExportFormat {
    /// `frame_00042.ply` / `frame_00042.vtk`.
    pub fn file_name(self, frame: u32) -> String {
        FrameName::new(frame, self.frame_file()).to_string()
    }

    /// The frame file kind of this format (`mesh` files take `mesh.format`'s).
    pub fn frame_file(self) -> FrameFile {
        match self {
            ExportFormat::Ply | ExportFormat::Mesh => FrameFile::Ply,
            ExportFormat::Vtk => FrameFile::Vtk,
        }
    }

    /// Whether this is a particle cache format (not `mesh`).
    pub fn is_particles(self) -> bool {
        self != ExportFormat::Mesh
    }

    /// Encodes one frame in this particle format.
    pub fn encode(self, frame: &ParticleFrame) -> Result<Vec<u8>> {
        match self {
            ExportFormat::Ply => encode_ply(frame),
            ExportFormat::Vtk => encode_vtk(frame),
            ExportFormat::Mesh => Err(TidalError::Other("`mesh` is not a particle cache format (see output::mesh)".into())),
        }
    }
}

/// Checks that every array of `frame` has `frame.pos.len()` entries.
pub fn check_frame(frame: &ParticleFrame) -> Result<usize> {
    let n = frame.pos.len();
    let lens = [
        ("id", frame.id.len()),
        ("vel", frame.vel.len()),
        ("density", frame.density.len()),
        ("pressure", frame.pressure.len()),
        ("normal", frame.normal.len()),
        ("class", frame.class.len()),
    ];
    for (name, len) in lens {
        if len != n {
            return Err(TidalError::Other(format!(
                "particle frame {}: `{name}` has {len} entries but `pos` has {n}; all arrays must be equal length",
                frame.frame
            )));
        }
    }
    Ok(n)
}

/// Encodes `frame` as binary little-endian PLY. Per vertex (49 bytes): float x y z, vx vy vz,
/// density, pressure, nx ny nz; uchar surface (0 interior, 1 surface, 2 spray); uint id.
pub fn encode_ply(frame: &ParticleFrame) -> Result<Vec<u8>> {
    let n = check_frame(frame)?;
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment tidal particles frame {} time {}\nelement vertex {n}\n\
         property float x\nproperty float y\nproperty float z\n\
         property float vx\nproperty float vy\nproperty float vz\n\
         property float density\nproperty float pressure\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         property uchar surface\nproperty uint id\nend_header\n",
        frame.frame, frame.time
    );
    let mut out = Vec::with_capacity(header.len() + n * 49);
    out.extend_from_slice(header.as_bytes());
    for i in 0..n {
        let floats = [
            frame.pos[i][0],
            frame.pos[i][1],
            frame.pos[i][2],
            frame.vel[i][0],
            frame.vel[i][1],
            frame.vel[i][2],
            frame.density[i],
            frame.pressure[i],
            frame.normal[i][0],
            frame.normal[i][1],
            frame.normal[i][2],
        ];
        for v in floats {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.push(frame.class[i]);
        out.extend_from_slice(&frame.id[i].to_le_bytes());
    }
    Ok(out)
}

fn push_be_f32s(out: &mut Vec<u8>, values: impl Iterator<Item = f32>) {
    for v in values {
        out.extend_from_slice(&v.to_be_bytes());
    }
}

fn push_be_vec3(out: &mut Vec<u8>, values: &[[f32; 3]]) {
    push_be_f32s(out, values.iter().flatten().copied());
}

/// The start of a legacy binary VTK (big-endian) point cloud titled `title`: POINTS, one
/// VTK_VERTEX cell per point, and POINT_DATA's velocity vectors; the caller appends the other
/// point fields. Shared by the fluid's and the diffuse particles' caches.
pub(crate) fn vtk_point_cloud(title: &str, pos: &[[f32; 3]], vel: &[[f32; 3]], bytes_per_point: usize) -> Vec<u8> {
    let n = pos.len();
    let mut out = Vec::with_capacity(512 + n * bytes_per_point);
    out.extend_from_slice(format!("# vtk DataFile Version 4.2\n{title}\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS {n} float\n").as_bytes());
    push_be_vec3(&mut out, pos);
    out.extend_from_slice(format!("\nCELLS {n} {}\n", 2 * n).as_bytes());
    for i in 0..n as u32 {
        out.extend_from_slice(&1i32.to_be_bytes());
        out.extend_from_slice(&i.to_be_bytes());
    }
    out.extend_from_slice(format!("\nCELL_TYPES {n}\n").as_bytes());
    for _ in 0..n {
        out.extend_from_slice(&1i32.to_be_bytes());
    }
    out.extend_from_slice(format!("\nPOINT_DATA {n}\nVECTORS velocity float\n").as_bytes());
    push_be_vec3(&mut out, vel);
    out
}

/// Encodes `frame` as legacy binary VTK (big-endian): POINTS, one VTK_VERTEX cell per particle,
/// POINT_DATA velocity (vectors), density, pressure (scalars), normal (vectors), surface (int
/// class), id (unsigned_int).
pub fn encode_vtk(frame: &ParticleFrame) -> Result<Vec<u8>> {
    check_frame(frame)?;
    let title = format!("tidal particles frame {} time {}", frame.frame, frame.time);
    let mut out = vtk_point_cloud(&title, &frame.pos, &frame.vel, 80);
    out.extend_from_slice(b"\nSCALARS density float 1\nLOOKUP_TABLE default\n");
    push_be_f32s(&mut out, frame.density.iter().copied());
    out.extend_from_slice(b"\nSCALARS pressure float 1\nLOOKUP_TABLE default\n");
    push_be_f32s(&mut out, frame.pressure.iter().copied());
    out.extend_from_slice(b"\nVECTORS normal float\n");
    push_be_vec3(&mut out, &frame.normal);
    out.extend_from_slice(b"\nSCALARS surface int 1\nLOOKUP_TABLE default\n");
    for &c in &frame.class {
        out.extend_from_slice(&i32::from(c).to_be_bytes());
    }
    out.extend_from_slice(b"\nSCALARS id unsigned_int 1\nLOOKUP_TABLE default\n");
    for &id in &frame.id {
        out.extend_from_slice(&id.to_be_bytes());
    }
    out.push(b'\n');
    Ok(out)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('"', "&quot;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The ParaView collection listing `(time s, file)` pairs.
pub fn encode_pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        s.push_str(&format!("    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{}\"/>\n", xml_escape(file)));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// One entry of `frames.json`: the frame's `FrameInfo` fields, its particle count and one key
/// per format written (`"ply": "frame_00003.ply"`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct IndexEntry {
    #[serde(flatten)]
    pub info: FrameInfo,
    /// Particle count.
    pub particles: usize,
    #[serde(flatten)]
    pub files: BTreeMap<String, String>,
}

#[derive(Serialize)]
struct IndexFile<'a> {
    frames: Vec<&'a IndexEntry>,
}

/// The indexes of one particle cache folder, shared by its formats' outputs. Each update
/// rewrites the files whole and lists only files already on disk.
pub struct ParticleIndex {
    dir: PathBuf,
    entries: Mutex<BTreeMap<u32, IndexEntry>>,
}

impl ParticleIndex {
    pub fn new(dir: PathBuf) -> Arc<Self> {
        Arc::new(ParticleIndex { dir, entries: Mutex::new(BTreeMap::new()) })
    }

    /// On a resume: takes the entries of frames before `first` from the `frames.json` an earlier
    /// run of the scene left, so the index lists the whole clip again.
    fn load_before(&self, first: u32) -> Result<()> {
        let path = self.dir.join(INDEX_FILE);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(TidalError::io(&path, e)),
        };
        let bad = |what: &str| TidalError::Other(format!("{}: {what}; remove it or run without --resume", path.display()));
        let v: serde_json::Value = serde_json::from_slice(&bytes).map_err(|e| bad(&format!("not a frame index ({e})")))?;
        let mut entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        for e in v["frames"].as_array().ok_or_else(|| bad("no `frames` list"))? {
            let (Some(frame), Some(time), Some(particles)) = (e["frame"].as_u64(), e["time"].as_f64(), e["particles"].as_u64()) else {
                return Err(bad("an entry lacks frame, time or particles"));
            };
            if frame >= first as u64 {
                continue;
            }
            let files = e.as_object().into_iter().flatten().filter_map(|(k, v)| Some((k.clone(), v.as_str()?.to_string()))).collect();
            entries.entry(frame as u32).or_insert(IndexEntry { info: FrameInfo { frame: frame as u32, time, solver: serde_json::from_value(e["solver"].clone()).ok(), bodies: serde_json::from_value(e["bodies"].clone()).unwrap_or_default() }, particles: particles as usize, files });
        }
        Ok(())
    }

    /// Records that `format`'s file `name` of frame `info.frame` (with `particles` particles) is
    /// on disk, and rewrites `frames.json` (and `particles.pvd` for VTK).
    fn record(&self, format: ExportFormat, info: &FrameInfo, particles: usize, name: String, diffuse: Option<String>) -> Result<()> {
        let mut entries = self.entries.lock().unwrap_or_else(|p| p.into_inner());
        let e = entries.entry(info.frame).or_insert_with(|| IndexEntry { info: info.clone(), particles, files: BTreeMap::new() });
        e.files.insert(format.as_str().to_string(), name);
        if let Some(d) = diffuse {
            e.files.insert(super::diffuse::index_key(format), d);
        }
        if format == ExportFormat::Vtk {
            let key = ExportFormat::Vtk.as_str();
            let sets: Vec<(f64, String)> =
                entries.values().filter_map(|e| e.files.get(key).map(|f| (e.info.time, f.clone()))).collect();
            write_atomic(&self.dir.join(PVD_FILE), encode_pvd(&sets).as_bytes())?;
        }
        let json = serde_json::to_vec_pretty(&IndexFile { frames: entries.values().collect() })
            .map_err(|e| TidalError::Other(format!("cannot serialise {INDEX_FILE}: {e}")))?;
        write_atomic(&self.dir.join(INDEX_FILE), &json)
    }
}

/// Which frames get a particle cache.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExportSchedule {
    /// Every K-th frame (0, K, 2K, ...).
    Every(u32),
    /// `rate` caches per simulated second at `fps` frames per second: the first frame at or
    /// after each tick.
    PerSecond { rate: f32, fps: f32 },
}

impl ExportSchedule {
    /// The schedule `[output]` asks for (`export_fps` wins over `export_every`).
    pub fn from_output(o: &OutputCfg) -> Self {
        match o.export_fps {
            Some(rate) => ExportSchedule::PerSecond { rate, fps: o.fps },
            None => ExportSchedule::Every(o.export_every.max(1)),
        }
    }

    /// Whether frame `f` gets a cache.
    pub fn picks(&self, f: u32) -> bool {
        match *self {
            ExportSchedule::Every(k) => f.is_multiple_of(k.max(1)),
            ExportSchedule::PerSecond { rate, fps } => {
                let tick = |k: u32| (k as f64 / fps as f64 * rate as f64 + 1e-9).floor() as i64;
                f == 0 || tick(f) > tick(f - 1)
            }
        }
    }
}

struct Job {
    info: FrameInfo,
    particles: Arc<ParticleFrame>,
}

/// One format's cache in a particle folder (e.g. `out/<scene>/particles`), written on a
/// background thread.
pub struct ParticleCache {
    dir: PathBuf,
    format: ExportFormat,
    schedule: ExportSchedule,
    index: Arc<ParticleIndex>,
    writer: Option<BackgroundWriter<Job>>,
    first: u32,
}

/// The caches of the particle formats among `formats` (deduplicated, in order) in `dir`, sharing one index.
pub fn particle_caches(dir: &Path, formats: &[ExportFormat], schedule: ExportSchedule) -> Vec<ParticleCache> {
    let index = ParticleIndex::new(dir.to_path_buf());
    let mut seen = Vec::new();
    for &f in formats {
        if f.is_particles() && !seen.contains(&f) {
            seen.push(f);
        }
    }
    seen.into_iter()
        .map(|format| ParticleCache {
            dir: dir.to_path_buf(),
            format,
            schedule,
            index: Arc::clone(&index),
            writer: None,
            first: 0,
        })
        .collect()
}

impl ParticleCache {
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn format(&self) -> ExportFormat {
        self.format
    }

    /// Frames fully written so far.
    pub fn frames_written(&self) -> usize {
        self.writer.as_ref().map(|w| w.written()).unwrap_or(0)
    }

    /// Creates the folder, removes stale temporary files and starts the writer thread.
    pub fn start(&mut self, first: u32) -> Result<()> {
        if self.writer.is_some() {
            return Ok(());
        }
        prepare_dir(&self.dir)?;
        let (dir, format, index) = (self.dir.clone(), self.format, Arc::clone(&self.index));
        self.writer = Some(BackgroundWriter::start(
            &format!("{format}-cache"),
            1,
            2,
            first,
            move |frame, job: Job| {
                let n = check_frame(&job.particles)?;
                let name = format.file_name(frame);
                write_atomic(&dir.join(&name), &format.encode(&job.particles)?)?;
                let extra = match &job.particles.diffuse {
                    Some(d) => {
                        let dn = super::diffuse::file_name(format, frame);
                        write_atomic(&dir.join(&dn), &super::diffuse::encode(format, frame, job.info.time, d)?)?;
                        Some(dn)
                    }
                    None => None,
                };
                index.record(format, &job.info, n, name, extra)
            },
        )?);
        self.first = first;
        Ok(())
    }

    /// Queues `particles` as frame `info.frame` (blocks while two frames are pending), whatever
    /// the schedule says. Returns an earlier write error, if any.
    pub fn write(&mut self, info: &FrameInfo, particles: &ParticleFrame) -> Result<()> {
        check_frame(particles)?;
        self.start(info.frame)?;
        let job = Job { info: info.clone(), particles: Arc::new(particles.clone()) };
        match &self.writer {
            Some(w) => w.send(info.frame, job),
            None => Err(TidalError::Other(format!("particle cache {} is not running", self.dir.display()))),
        }
    }
}

impl Output for ParticleCache {
    fn describe(&self) -> String {
        format!("{} particle cache in {}", self.format.as_str().to_uppercase(), self.dir.display())
    }

    fn place(&self) -> Place<'_> {
        Place::Folder(&self.dir, Kind::Particles)
    }

    fn begin(&mut self, run: &RunStart<'_>) -> Result<()> {
        if run.first_frame > 0 {
            self.index.load_before(run.first_frame)?;
        }
        self.start(run.first_frame)
    }

    fn wants_particles(&self, frame: u32) -> bool {
        self.schedule.picks(frame)
    }

    fn frame(&mut self, frame: &FrameData<'_>) -> Result<()> {
        let f = frame.info.frame;
        if !self.schedule.picks(f) {
            self.start(f)?;
            if let Some(w) = &self.writer {
                w.check()?;
                w.skip(f);
            }
            return Ok(());
        }
        let particles = frame.particles.ok_or_else(|| {
            TidalError::Other(format!("frame {f}: the {} particle cache got no particle data", self.format))
        })?;
        self.write(frame.info, particles)
    }

    fn completed(&self) -> u32 {
        self.writer.as_ref().map(|w| w.completed()).unwrap_or(self.first)
    }

    fn finish(&mut self) -> Result<()> {
        match self.writer.as_mut() {
            Some(w) => w.finish(),
            None => Ok(()),
        }
    }

    fn notes(&self) -> Vec<String> {
        vec![format!("particle caches ({}): {} frames in {}", self.format, self.frames_written(), self.dir.display())]
    }
}
