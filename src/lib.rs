//! tidal: SPH water on the GPU (wgpu compute), rendered offscreen to PNG frames and video.
//!
//! Stage order per step (the paper's Figure 1): cells, sort, ranges, density, normals, forces,
//! integrate. `sim` runs them on the GPU, `cpu` is the plain-Rust twin the tests compare against,
//! `render` draws the simulation's buffers, `output` writes frames, video and particle caches.

pub mod bench;
pub mod chart;
pub mod checkpoint;
pub mod collapse;
pub mod compare;
pub mod cpu;
pub mod driver;
pub mod error;
pub mod frame_source;
pub mod gpu;
pub mod output;
pub mod progress;
pub mod render;
pub mod run;
pub mod scene;
pub mod sim;
pub mod tui;
pub mod validate;
