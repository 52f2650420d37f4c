//! PNG frame sequences: `frame_00000.png`, `frame_00001.png`, ... in one pass folder, encoded
//! on a small pool of worker threads fed by a bounded queue (memory stays bounded when the disk
//! is slow). Every file is written to `.frame_NNNNN.png.tmp` and renamed into place.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

use crossbeam_channel::{bounded, Sender};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};

use super::{FrameSink, Image};
use crate::error::{Result, TidalError};

/// File name of frame `frame`: `frame_00042.png` (at least 5 digits).
pub fn frame_file_name(frame: u32) -> String {
    format!("frame_{frame:05}.png")
}

fn tmp_file_name(frame: u32) -> String {
    format!(".{}.tmp", frame_file_name(frame))
}

fn is_stale_tmp(name: &str) -> bool {
    name.starts_with(".frame_") && name.ends_with(".png.tmp")
}

/// Encodes `image` as an 8-bit RGBA PNG (fast deflate, adaptive filter).
pub fn encode_png(image: &Image) -> Result<Vec<u8>> {
    encode_png_for(image, Path::new("<in-memory PNG>"))
}

fn encode_png_for(image: &Image, path: &Path) -> Result<Vec<u8>> {
    let expected = image.width as usize * image.height as usize * 4;
    if image.width == 0 || image.height == 0 || image.rgba.len() != expected {
        return Err(TidalError::Image {
            path: path.to_path_buf(),
            msg: format!(
                "{}x{} image has {} bytes of RGBA data; expected {} (width*height*4, both > 0)",
                image.width,
                image.height,
                image.rgba.len(),
                expected
            ),
        });
    }
    let mut out = Vec::with_capacity(expected / 2 + 1024);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(&image.rgba, image.width, image.height, ExtendedColorType::Rgba8)
        .map_err(|e| TidalError::Image { path: path.to_path_buf(), msg: format!("PNG encoding failed: {e}") })?;
    Ok(out)
}

/// Writes `bytes` to `dir/tmp_name`, then renames it to `dir/final_name`. On failure the
/// temporary file is removed.
pub(crate) fn write_atomic(dir: &Path, tmp_name: &str, final_name: &str, bytes: &[u8]) -> Result<PathBuf> {
    let tmp = dir.join(tmp_name);
    let dst = dir.join(final_name);
    let res = (|| {
        let mut f = fs::File::create(&tmp).map_err(|e| TidalError::io(&tmp, e))?;
        f.write_all(bytes).map_err(|e| TidalError::io(&tmp, e))?;
        drop(f);
        fs::rename(&tmp, &dst).map_err(|e| TidalError::io(&dst, e))
    })();
    if res.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    res.map(|_| dst)
}

/// A copy of an error, for reporting one stored failure more than once (`TidalError` is not
/// `Clone`). I/O errors keep their kind and path.
pub(crate) fn dup_error(e: &TidalError) -> TidalError {
    match e {
        TidalError::Io { path, source } => {
            TidalError::Io { path: path.clone(), source: std::io::Error::new(source.kind(), source.to_string()) }
        }
        TidalError::Image { path, msg } => TidalError::Image { path: path.clone(), msg: msg.clone() },
        TidalError::Ffmpeg(m) => TidalError::Ffmpeg(m.clone()),
        TidalError::Usage(m) => TidalError::Usage(m.clone()),
        other => TidalError::Other(other.to_string()),
    }
}

/// Creates `dir` and removes temporary files matching `is_tmp` left by an interrupted run.
/// Finished files are never touched.
pub(crate) fn prepare_dir(dir: &Path, is_tmp: fn(&str) -> bool) -> Result<()> {
    fs::create_dir_all(dir).map_err(|e| TidalError::io(dir, e))?;
    let entries = fs::read_dir(dir).map_err(|e| TidalError::io(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| TidalError::io(dir, e))?;
        let name = entry.file_name();
        if name.to_str().is_some_and(is_tmp) {
            let p = entry.path();
            if p.is_file() {
                fs::remove_file(&p).map_err(|e| TidalError::io(&p, e))?;
            }
        }
    }
    Ok(())
}

struct Job {
    frame: u32,
    image: Image,
}

#[derive(Default)]
struct Shared {
    first_error: Mutex<Option<TidalError>>,
    written: Mutex<Vec<(u32, PathBuf)>>,
    encode_ns: AtomicU64,
}

impl Shared {
    fn has_error(&self) -> bool {
        self.first_error.lock().map(|g| g.is_some()).unwrap_or(true)
    }
    fn record_error(&self, e: TidalError) {
        if let Ok(mut g) = self.first_error.lock() {
            if g.is_none() {
                *g = Some(e);
            }
        }
    }
    fn peek_error(&self) -> Option<TidalError> {
        match self.first_error.lock() {
            Ok(g) => g.as_ref().map(dup_error),
            Err(_) => Some(TidalError::Other("PNG writer state poisoned by a panicking worker".into())),
        }
    }
    fn take_error(&self) -> Option<TidalError> {
        match self.first_error.lock() {
            Ok(mut g) => g.take(),
            Err(_) => Some(TidalError::Other("PNG writer state poisoned by a panicking worker".into())),
        }
    }
}

/// A PNG sequence in one pass folder (e.g. `out/cube_drop/normals`), written by worker threads.
pub struct PngSequence {
    dir: PathBuf,
    threads: usize,
    shared: Arc<Shared>,
    tx: Option<Sender<Job>>,
    workers: Vec<JoinHandle<()>>,
    started: bool,
}

impl PngSequence {
    /// `dir`: the folder that receives `frame_NNNNN.png`; `threads`: encoder threads (0 means 1).
    /// Nothing touches the disk before `init`.
    pub fn new(dir: PathBuf, threads: usize) -> Self {
        PngSequence {
            dir,
            threads: threads.max(1),
            shared: Arc::new(Shared::default()),
            tx: None,
            workers: Vec::new(),
            started: false,
        }
    }

    /// The pass folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Files finished so far (renamed into place), in frame order.
    pub fn written(&self) -> Vec<PathBuf> {
        let mut v = self.shared.written.lock().map(|g| g.clone()).unwrap_or_default();
        v.sort();
        v.into_iter().map(|(_, p)| p).collect()
    }

    /// Number of files finished so far.
    pub fn written_count(&self) -> usize {
        self.shared.written.lock().map(|g| g.len()).unwrap_or(0)
    }

    /// PNG encode time summed over all frames encoded since the previous call, milliseconds
    /// (CPU time of the workers, not wall time; excludes the file write).
    pub fn take_encode_ms(&self) -> f64 {
        self.shared.encode_ns.swap(0, Ordering::Relaxed) as f64 / 1.0e6
    }

    fn start(&mut self) -> Result<()> {
        if self.started {
            return Ok(());
        }
        prepare_dir(&self.dir, is_stale_tmp)?;
        let (tx, rx) = bounded::<Job>(2 * self.threads);
        for i in 0..self.threads {
            let rx = rx.clone();
            let shared = Arc::clone(&self.shared);
            let dir = self.dir.clone();
            let handle = std::thread::Builder::new()
                .name(format!("png-{i}"))
                .spawn(move || {
                    for job in rx.iter() {
                        if shared.has_error() {
                            continue;
                        }
                        let final_name = frame_file_name(job.frame);
                        let t0 = Instant::now();
                        let encoded = encode_png_for(&job.image, &dir.join(&final_name));
                        shared.encode_ns.fetch_add(t0.elapsed().as_nanos() as u64, Ordering::Relaxed);
                        let res = encoded
                            .and_then(|bytes| write_atomic(&dir, &tmp_file_name(job.frame), &final_name, &bytes));
                        match res {
                            Ok(path) => {
                                if let Ok(mut w) = shared.written.lock() {
                                    w.push((job.frame, path));
                                }
                            }
                            Err(e) => shared.record_error(e),
                        }
                    }
                })
                .map_err(|e| TidalError::Other(format!("cannot start PNG worker thread: {e}")))?;
            self.workers.push(handle);
        }
        self.tx = Some(tx);
        self.started = true;
        Ok(())
    }

    fn join_workers(&mut self) {
        self.tx = None;
        for w in self.workers.drain(..) {
            if w.join().is_err() {
                self.shared.record_error(TidalError::Other("a PNG worker thread panicked".into()));
            }
        }
    }
}

impl FrameSink for PngSequence {
    /// Creates the pass folder given to `new` (`out_dir` is not used: the folder is explicit),
    /// removes stale `.frame_*.png.tmp` files and starts the workers.
    fn init(&mut self, _out_dir: &Path) -> Result<()> {
        self.start()
    }

    /// Queues the frame (blocks while the queue is full). Returns an earlier worker error, if any.
    fn write_frame(&mut self, frame: u32, image: &Image) -> Result<()> {
        self.start()?;
        if let Some(e) = self.shared.peek_error() {
            return Err(e);
        }
        let tx = self
            .tx
            .as_ref()
            .ok_or_else(|| TidalError::Other(format!("PNG sequence {} already finished", self.dir.display())))?;
        tx.send(Job { frame, image: image.clone() })
            .map_err(|_| TidalError::Other(format!("PNG workers for {} stopped unexpectedly", self.dir.display())))
    }

    /// Waits for all queued frames and returns the first error of any worker.
    fn finish(&mut self) -> Result<()> {
        self.join_workers();
        match self.shared.take_error() {
            Some(e) => {
                self.shared.record_error(dup_error(&e));
                Err(e)
            }
            None => Ok(()),
        }
    }
}

impl Drop for PngSequence {
    fn drop(&mut self) {
        self.join_workers();
    }
}
