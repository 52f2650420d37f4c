//! Everything a run writes: PNG frame sequences, video, particle caches (PLY, VTK), surface meshes. Each is an
//! `Output` (begin, one call per frame with the image and, when it asked for them, the
//! particles, finish), and a run holds them in one `Outputs` list built from the scene's
//! `[output]` settings (`list.rs`). The list also owns what makes a folder trustworthy: one run
//! per folder (`lock.rs`), a manifest naming the scene and the frames written (`manifest.rs`),
//! whole files only (`atomic.rs`), and one background writer (`writer.rs`).

pub mod atomic;
pub mod cache;
pub mod diffuse;
pub mod list;
pub mod lock;
pub mod manifest;
pub mod mesh;
pub mod names;
pub mod particles;
pub mod png;
pub mod video;
pub mod writer;

use std::path::Path;

use serde::Serialize;

pub use list::{OutputOptions, Outputs};
pub use names::{FrameFile, FrameName};

use crate::error::Result;
use crate::progress::StageTiming;
use crate::scene::Scene;

/// One rendered image, tightly packed RGBA8 rows (no padding), top row first.
#[derive(Clone, Debug)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

/// Particle data of one frame as read back from the GPU, all arrays of equal length.
#[derive(Clone, Debug, Default)]
pub struct ParticleFrame {
    /// Frame index and simulated time, s.
    pub frame: u32,
    pub time: f64,
    /// Stable particle ids (the order of the initial sampling).
    pub id: Vec<u32>,
    /// Positions, m.
    pub pos: Vec<[f32; 3]>,
    /// Velocities, m/s.
    pub vel: Vec<[f32; 3]>,
    /// Density, kg/m^3.
    pub density: Vec<f32>,
    /// Pressure, Pa.
    pub pressure: Vec<f32>,
    /// Surface normal n of eq. (4) (dimensionless, not normalised).
    pub normal: Vec<[f32; 3]>,
    /// 0 interior, 1 surface, 2 spray.
    pub class: Vec<u8>,
    /// Spray, foam and bubbles (`[diffuse]`), written to their own files; None when off.
    pub diffuse: Option<diffuse::DiffuseFrame>,
}

/// Per-frame facts recorded by the indexes (`frames.json`): add a field here (and fill it in
/// the run loop) and every index entry carries it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FrameInfo {
    pub frame: u32,
    /// Simulated time, s.
    pub time: f64,
    /// DFSPH's iterations and errors over the substeps that led to this frame (absent for WCSPH).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solver: Option<crate::progress::SolverStats>,
    /// The moving obstacles' poses at the frame's end (absent without), so that a render from
    /// the particle cache draws them where they were.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bodies: Vec<BodyPose>,
}

/// Where a moving obstacle is at a frame: its index in the scene's `[[obstacle]]` list, the
/// position of its local origin (m) and its rotation R (local to world), as three rows (the
/// matrix the renderer used, so a render from the cache draws it bit for bit the same).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct BodyPose {
    pub obstacle: u32,
    pub position: [f32; 3],
    pub rotation: [[f32; 3]; 3],
}

/// What every output is told once, before the first frame.
#[derive(Clone, Copy, Debug)]
pub struct RunStart<'a> {
    pub scene: &'a Scene,
    /// The first frame this run writes (0 unless resuming) and the clip's frame count.
    pub first_frame: u32,
    pub frames: u32,
    /// The GPU adapter's name.
    pub adapter: &'a str,
}

/// One frame handed to the outputs.
#[derive(Clone, Copy, Debug)]
pub struct FrameData<'a> {
    pub info: &'a FrameInfo,
    pub image: &'a Image,
    /// Present when some output's `wants_particles` asked for this frame.
    pub particles: Option<&'a ParticleFrame>,
}

/// Where an output's files go, for the list's lock and manifest.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place<'a> {
    /// A folder of numbered frame files with a manifest: the pass folder or the particle cache.
    Folder(&'a Path, manifest::Kind),
    /// One file anywhere (the video), locked on its own.
    File(&'a Path),
}

/// An output of a run. `frame` may hand work to other threads; `finish` waits for it.
pub trait Output: Send {
    /// What and where, for messages: `PNG frames in out/tiny/normals`.
    fn describe(&self) -> String;
    /// Where its files go.
    fn place(&self) -> Place<'_>;
    /// Called once before the first frame (folders are locked and checked by then).
    fn begin(&mut self, run: &RunStart<'_>) -> Result<()>;
    /// Whether `frame()` of this frame needs the particle data (read back from the GPU).
    fn wants_particles(&self, _frame: u32) -> bool {
        false
    }
    /// Called for each frame, in order. Returns an earlier background error, if any.
    fn frame(&mut self, frame: &FrameData<'_>) -> Result<()>;
    /// The first frame not yet on disk whole (every earlier frame of this run is).
    fn completed(&self) -> u32;
    /// Called once at the end, also after a stop or a failure: flush, close, rename.
    fn finish(&mut self) -> Result<()>;
    /// Host time spent since the last call, for the stage table (e.g. `png` encoding).
    fn take_timing(&mut self) -> Option<StageTiming> {
        None
    }
    /// Lines for the run's summary.
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
}
