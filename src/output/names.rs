//! The one place that knows how a frame's files are named: `frame_00042.png`, `frame_00042.ply`,
//! `frame_00042.vtk` (at least five digits, more when the frame number needs them).

use std::fmt;
use std::path::{Path, PathBuf};

/// The file kinds written per frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FrameFile {
    Png,
    Ply,
    Vtk,
    /// Surface meshes (`--export mesh` with `mesh.format = "obj"`).
    Obj,
}

impl FrameFile {
    /// The file extension, without the dot.
    pub fn ext(self) -> &'static str {
        match self {
            FrameFile::Png => "png",
            FrameFile::Ply => "ply",
            FrameFile::Vtk => "vtk",
            FrameFile::Obj => "obj",
        }
    }
}

/// A frame file's name: frame number and kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameName {
    pub frame: u32,
    pub kind: FrameFile,
}

impl FrameName {
    pub fn new(frame: u32, kind: FrameFile) -> Self {
        FrameName { frame, kind }
    }

    pub fn png(frame: u32) -> Self {
        FrameName::new(frame, FrameFile::Png)
    }

    /// Parses `frame_<digits>.<ext>` (exact, lower-case extension); `None` for any other name.
    pub fn parse(name: &str) -> Option<FrameName> {
        let (stem, ext) = name.strip_prefix("frame_")?.rsplit_once('.')?;
        let kind = [FrameFile::Png, FrameFile::Ply, FrameFile::Vtk, FrameFile::Obj].into_iter().find(|k| k.ext() == ext)?;
        if stem.is_empty() || !stem.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        Some(FrameName { frame: stem.parse().ok()?, kind })
    }

    /// Parses a path's file name.
    pub fn of_path(path: &Path) -> Option<FrameName> {
        FrameName::parse(path.file_name()?.to_str()?)
    }

    /// `dir/frame_NNNNN.ext`.
    pub fn path_in(&self, dir: &Path) -> PathBuf {
        dir.join(self.to_string())
    }
}

impl fmt::Display for FrameName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "frame_{:05}.{}", self.frame, self.kind.ext())
    }
}

/// The frame files of `kind` in `dir`, sorted by frame number (missing folder: empty).
pub fn frames_in(dir: &Path, kind: FrameFile) -> std::io::Result<Vec<(u32, PathBuf)>> {
    let mut v = Vec::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(v),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let entry = entry?;
        if let Some(n) = entry.file_name().to_str().and_then(FrameName::parse).filter(|n| n.kind == kind) {
            v.push((n.frame, entry.path()));
        }
    }
    v.sort();
    Ok(v)
}
