//! Everything a run writes: PNG frame sequences, video, particle caches. Each output implements
//! `FrameSink` (init, write a frame, finish) and owns its own subfolder or file.

pub mod particles;
pub mod png;
pub mod video;

use std::path::Path;

use crate::error::Result;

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
}

/// An output of a run. `write_frame` may hand work to other threads; `finish` waits for it.
pub trait FrameSink: Send {
    /// Called once before the first frame.
    fn init(&mut self, out_dir: &Path) -> Result<()>;
    /// Called for each rendered frame, in order.
    fn write_frame(&mut self, frame: u32, image: &Image) -> Result<()>;
    /// Called once at the end (also after a stop or a failure): flush, close, rename.
    fn finish(&mut self) -> Result<()>;
}
