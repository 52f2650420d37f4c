//! The run's outputs, built in one place from the scene's `[output]` settings: the PNG
//! sequence, the video, the particle caches. Building the list checks everything that can be
//! known before simulating (ffmpeg and its encoder, writable folders, even video size), takes
//! the run's locks and checks each folder's manifest; `begin` clears the folders `--overwrite`
//! asked for and writes the new manifests, which `frame` keeps up to date as frames land.

use std::path::{Path, PathBuf};

use super::atomic::{self, remove_matching};
use super::lock::{lock_path_for_file, RunLock, LOCK_FILE};
use super::manifest::{content_hash, differences, scene_content, Kind, Manifest, Status, MANIFEST_FILE};
use super::names::{frames_in, FrameFile, FrameName};
use super::particles::{particle_caches, ExportFormat, ExportSchedule, INDEX_FILE, PVD_FILE};
use super::mesh::MeshCache;
use super::png::PngSequence;
use super::video::{self, VideoWriter, DEFAULT_CRF};
use super::{FrameData, Output, Place, RunStart};
use crate::error::{Result, TidalError};
use crate::progress::StageTiming;
use crate::scene::Scene;

/// Choices about the outputs that are not part of the scene.
#[derive(Clone, Debug, Default)]
pub struct OutputOptions {
    /// Delete the old frames (and indexes, manifest) of every output folder before writing.
    pub overwrite: bool,
}

/// How a run ended, for the manifests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunEnd {
    Finished,
    Stopped,
    Failed,
}

/// One output folder with a manifest, and the outputs writing into it.
struct Folder {
    dir: PathBuf,
    kind: Kind,
    members: Vec<usize>,
    /// The manifest found when the list was built (same scene, or `--overwrite`).
    previous: Option<Manifest>,
    manifest: Option<Manifest>,
}

/// The outputs of one run, their folders and locks.
pub struct Outputs {
    list: Vec<Box<dyn Output>>,
    folders: Vec<Folder>,
    locks: Vec<RunLock>,
    overwrite: bool,
    frames_total: u32,
}

/// `<dir>/<scene>`: the run folder that holds the pass folders, `particles/` and the lock.
pub fn run_dir(scene: &Scene) -> PathBuf {
    scene.output.dir.join(&scene.name)
}

/// `<dir>/<scene>/<pass>`.
pub fn pass_dir(scene: &Scene) -> PathBuf {
    run_dir(scene).join(scene.render.pass.as_str())
}

/// `<dir>/<scene>/particles`.
pub fn particles_dir(scene: &Scene) -> PathBuf {
    run_dir(scene).join("particles")
}

fn png_threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2).clamp(1, 8)
}

/// The files of `kind` a rerun with `--overwrite` deletes: frames, indexes, the manifest.
fn is_run_file(kind: Kind, name: &str) -> bool {
    let frame = FrameName::parse(name).map(|n| n.kind);
    name == MANIFEST_FILE
        || match kind {
            Kind::Frames => frame == Some(FrameFile::Png),
            Kind::Particles => matches!(frame, Some(FrameFile::Ply | FrameFile::Vtk)) || name == INDEX_FILE || name == PVD_FILE,
            Kind::Mesh => matches!(frame, Some(FrameFile::Obj | FrameFile::Ply | FrameFile::Vtk)),
        }
}

fn count_run_files(dir: &Path, kind: Kind) -> usize {
    std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok()).filter(|e| e.file_name().to_str().is_some_and(|n| is_run_file(kind, n) && n != MANIFEST_FILE)).count())
        .unwrap_or(0)
}

/// Checks that a run of `scene` may write into `dir`: refused when the folder holds another
/// scene's files (unless `overwrite`). Returns the manifest found.
fn check_folder(dir: &Path, kind: Kind, scene: &Scene, overwrite: bool) -> Result<Option<Manifest>> {
    let found = match Manifest::read(dir) {
        Ok(m) => m,
        Err(_) if overwrite => None,
        Err(e) => return Err(e),
    };
    if overwrite {
        return Ok(found);
    }
    let files = count_run_files(dir, kind);
    match &found {
        Some(m) => {
            let content = scene_content(scene, kind);
            if m.kind != kind || m.scene.hash != content_hash(&content) {
                let diff = differences(&m.scene.content, &content);
                let shown: Vec<&str> = diff.iter().take(6).map(String::as_str).collect();
                let more = if diff.len() > shown.len() { format!(" and {} more", diff.len() - shown.len()) } else { String::new() };
                return Err(TidalError::Usage(format!(
                    "{} holds {files} file(s) of another scene (`{}` from {}; differs in {}{more}); use --overwrite to \
                     delete them first, or another --out",
                    dir.display(),
                    m.scene.name,
                    m.scene.origin,
                    if shown.is_empty() { "its kind".to_string() } else { shown.join(", ") }
                )));
            }
            Ok(found)
        }
        None if files > 0 => Err(TidalError::Usage(format!(
            "{} holds {files} frame file(s) but no {MANIFEST_FILE} (written by an older tidal or another program), so \
             they may be of another scene; use --overwrite to delete them first, or another --out",
            dir.display()
        ))),
        None => Ok(None),
    }
}

impl Outputs {
    /// The outputs `scene.output` asks for, checked and locked; nothing but lock files is
    /// written yet. Fails before any simulation when an output cannot be written.
    pub fn from_scene(scene: &Scene, opts: &OutputOptions) -> Result<Outputs> {
        let o = &scene.output;
        let (w, h) = (scene.render.width, scene.render.height);
        let mut list: Vec<Box<dyn Output>> = Vec::new();
        if o.png {
            list.push(Box::new(PngSequence::new(pass_dir(scene), png_threads())));
        }
        if let Some(path) = &o.video {
            // Everything that can be known before simulating: ffmpeg, the encoder, the folder, the size.
            video::preflight(path, w, h)?;
            list.push(Box::new(VideoWriter::new(path.clone(), o.fps, o.crf.unwrap_or(DEFAULT_CRF), w, h)?));
        }
        let formats: Vec<ExportFormat> = o.export.clone();
        for cache in particle_caches(&particles_dir(scene), &formats, ExportSchedule::from_output(o)) {
            list.push(Box::new(cache));
        }
        if formats.contains(&ExportFormat::Mesh) {
            list.push(Box::new(MeshCache::from_scene(scene)));
        }
        Self::new(list, scene, opts)
    }

    /// A list of the given outputs for a run of `scene`: takes the locks (the run folder's when
    /// any output writes a folder, and each single file's) and checks the folders' manifests.
    pub fn new(list: Vec<Box<dyn Output>>, scene: &Scene, opts: &OutputOptions) -> Result<Outputs> {
        let mut folders: Vec<Folder> = Vec::new();
        let mut locks = Vec::new();
        let mut files = Vec::new();
        for (i, out) in list.iter().enumerate() {
            match out.place() {
                Place::Folder(dir, kind) => match folders.iter_mut().find(|f| f.dir == dir) {
                    Some(f) => f.members.push(i),
                    None => folders.push(Folder { dir: dir.to_path_buf(), kind, members: vec![i], previous: None, manifest: None }),
                },
                Place::File(p) => files.push(p.to_path_buf()),
            }
        }
        // Single files first: a refused run then leaves no run folder behind.
        for p in files {
            locks.push(RunLock::acquire(&lock_path_for_file(&p), &format!("video {}", p.display()))?);
        }
        if !folders.is_empty() {
            let dir = run_dir(scene);
            locks.push(RunLock::acquire(&dir.join(LOCK_FILE), &format!("output folder {}", dir.display()))?);
        }
        for l in &locks {
            atomic::register_temp(l.path());
        }
        for f in folders.iter_mut() {
            f.previous = check_folder(&f.dir, f.kind, scene, opts.overwrite)?;
        }
        Ok(Outputs { list, folders, locks, overwrite: opts.overwrite, frames_total: scene.output.frames })
    }

    /// True when the list writes nothing.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// What each output writes, for messages.
    pub fn describe(&self) -> Vec<String> {
        self.list.iter().map(|o| o.describe()).collect()
    }

    /// Clears the folders `--overwrite` asked for, writes their manifests and begins every output.
    pub fn begin(&mut self, run: &RunStart<'_>) -> Result<()> {
        self.frames_total = run.frames;
        for f in self.folders.iter_mut() {
            if self.overwrite {
                remove_matching(&f.dir, |n| is_run_file(f.kind, n))?;
                f.previous = None;
            }
            atomic::prepare_dir(&f.dir)?;
            let mut m = Manifest::new(run.scene, f.kind, run.first_frame, run.adapter);
            // A resume continues the earlier run's range when that run reached its first frame.
            if let Some(prev) = &f.previous {
                if run.first_frame > 0 && prev.frames.first <= run.first_frame && prev.frames.next_frame >= run.first_frame {
                    m.frames.first = prev.frames.first;
                    m.checkpoint = prev.checkpoint.clone();
                }
            }
            m.write(&f.dir)?;
            f.manifest = Some(m);
        }
        for o in self.list.iter_mut() {
            o.begin(run)?;
        }
        Ok(())
    }

    /// Whether some output needs frame `frame`'s particle data.
    pub fn wants_particles(&self, frame: u32) -> bool {
        self.list.iter().any(|o| o.wants_particles(frame))
    }

    /// Hands one frame to every output, then records in the manifests what is on disk.
    pub fn frame(&mut self, frame: &FrameData<'_>) -> Result<()> {
        for o in self.list.iter_mut() {
            o.frame(frame)?;
        }
        self.update_manifests(None)
    }

    /// Host timings of the outputs since the last call (`png` encoding).
    pub fn take_timings(&mut self) -> Vec<StageTiming> {
        self.list.iter_mut().filter_map(|o| o.take_timing()).collect()
    }

    /// Whether some output writes a folder with a manifest (checkpoints and resume need one).
    pub fn has_folders(&self) -> bool {
        !self.folders.is_empty()
    }

    /// Frames `0..` this are on disk in every folder: the range the manifests found when the list
    /// was built record (an earlier run of the scene), cut at the first frame file missing from
    /// the folder (deleted since): where a resume may start at the latest.
    pub fn resume_limit(&self) -> u32 {
        let covered = |f: &Folder| {
            let recorded = f.previous.as_ref().filter(|m| m.frames.first == 0).map_or(0, |m| m.frames.next_frame);
            on_disk(&f.dir, f.kind, recorded)
        };
        self.folders.iter().map(covered).min().unwrap_or(0)
    }

    /// Frames before this are on disk whole in every folder, as this run's manifests record.
    pub fn recorded(&self) -> u32 {
        self.folders.iter().map(|f| f.manifest.as_ref().map_or(0, |m| m.frames.next_frame)).min().unwrap_or(0)
    }

    /// Records a checkpoint in every manifest (the frame it starts and its file).
    pub fn record_checkpoint(&mut self, checkpoint: super::manifest::Checkpoint) -> Result<()> {
        for f in self.folders.iter_mut() {
            if let Some(m) = f.manifest.as_mut() {
                m.checkpoint = Some(checkpoint.clone());
                m.write(&f.dir)?;
            }
        }
        Ok(())
    }

    fn update_manifests(&mut self, end: Option<Status>) -> Result<()> {
        for f in self.folders.iter_mut() {
            let Some(m) = f.manifest.as_mut() else { continue };
            let done = f.members.iter().map(|&i| self.list[i].completed()).min().unwrap_or(m.frames.next_frame);
            let advanced = done > m.frames.next_frame;
            if advanced {
                m.frames.next_frame = done;
            }
            if let Some(s) = end {
                m.status = s;
            }
            if advanced || end.is_some() {
                m.write(&f.dir)?;
            }
        }
        Ok(())
    }

    /// Finishes every output (also after an error, so frames already written stay whole),
    /// records how the run ended in the manifests and releases the locks. Returns the first
    /// error and the summary notes.
    pub fn finish(&mut self, end: RunEnd) -> (Result<()>, Vec<String>) {
        let mut first_err = None;
        for o in self.list.iter_mut() {
            if let Err(e) = o.finish() {
                first_err.get_or_insert(e);
            }
        }
        let mut notes: Vec<String> = self.list.iter().flat_map(|o| o.notes()).collect();
        let status = match (end, &first_err) {
            (RunEnd::Failed, _) | (_, Some(_)) => Status::Failed,
            _ => {
                let all = self.folders.iter().all(|f| {
                    f.members.iter().map(|&i| self.list[i].completed()).min().is_some_and(|d| d >= self.frames_total)
                });
                if end == RunEnd::Finished && all { Status::Complete } else { Status::Stopped }
            }
        };
        if let Err(e) = self.update_manifests(Some(status)) {
            first_err.get_or_insert(e);
        }
        for f in &self.folders {
            if let Some(n) = f.manifest.as_ref().and_then(|m| stale_frames_note(&f.dir, f.kind, m)) {
                notes.push(n);
            }
        }
        for l in self.locks.iter_mut() {
            atomic::unregister_temp(l.path());
            l.release();
        }
        (first_err.map_or(Ok(()), Err), notes)
    }
}

/// The frame files each folder kind may hold.
fn frame_files(kind: Kind) -> &'static [FrameFile] {
    match kind {
        Kind::Frames => &[FrameFile::Png],
        Kind::Particles => &[FrameFile::Ply, FrameFile::Vtk],
        Kind::Mesh => &[FrameFile::Obj, FrameFile::Ply, FrameFile::Vtk],
    }
}

/// The first frame below `recorded` whose PNG is missing from a frames folder (`recorded` if
/// none is). Particle and mesh caches follow their own schedule (`export_every`), so gaps there
/// are expected; their manifests' range is taken as it is.
fn on_disk(dir: &Path, kind: Kind, recorded: u32) -> u32 {
    if kind != Kind::Frames {
        return recorded;
    }
    let have: std::collections::BTreeSet<u32> = frames_in(dir, FrameFile::Png).map(|v| v.into_iter().map(|(n, _)| n).collect()).unwrap_or_default();
    (0..recorded).find(|n| !have.contains(n)).unwrap_or(recorded)
}

/// Frame files outside the manifest's range left in `dir` by an earlier, longer run of the same
/// scene: named in the summary so a shorter re-run is not mistaken for a complete clip.
fn stale_frames_note(dir: &Path, kind: Kind, m: &Manifest) -> Option<String> {
    let files = frame_files(kind);
    let next = m.frames.next_frame;
    let mut stale = Vec::new();
    for &file in files {
        stale.extend(frames_in(dir, file).ok()?.into_iter().map(|(n, _)| n).filter(|&n| n >= next));
    }
    stale.sort();
    stale.dedup();
    (!stale.is_empty()).then(|| {
        format!(
            "{} frame file(s) numbered {next:05} and above in {} are from an earlier run; its {MANIFEST_FILE} and \
             `tidal encode` use frames {:05}..{next:05} only (--overwrite deletes old frames first)",
            stale.len(),
            dir.display(),
            m.frames.first
        )
    })
}

impl Drop for Outputs {
    fn drop(&mut self) {
        for l in self.locks.iter_mut() {
            atomic::unregister_temp(l.path());
        }
    }
}
