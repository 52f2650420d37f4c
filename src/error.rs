//! The library's error type. Every user-facing failure is one of these variants; `main.rs`
//! maps them to exit codes (2 for usage and scene errors, 1 for everything else).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TidalError {
    /// A scene file (or a `--set` override) is invalid.
    #[error("{origin}: field `{field}`: {msg}")]
    Scene {
        /// The file path, or `builtin:<name>`, or `--set`.
        origin: String,
        /// Dotted field name, e.g. `material.rest_density`.
        field: String,
        /// What is wrong and what is allowed.
        msg: String,
    },
    /// A command-line value is invalid (exit code 2).
    #[error("{0}")]
    Usage(String),
    #[error("no GPU adapter found{0}\n  hint: on a machine without a GPU, install Mesa's Vulkan driver \
             (Debian/Ubuntu: `apt-get install mesa-vulkan-drivers`), which provides lavapipe")]
    NoAdapter(String),
    #[error("no adapter matches WGPU_ADAPTER_NAME={wanted:?}; available adapters:\n{available}")]
    AdapterNotFound { wanted: String, available: String },
    #[error("GPU device error: {0}")]
    Device(String),
    #[error("shader `{name}` failed to compile: {msg}")]
    Shader { name: String, msg: String },
    /// The simulation produced a non-finite value; the buffers were sanitised and the run stops.
    #[error("simulation produced a non-finite value in stage `{stage}` during frame {frame} (steps {first_step}..={last_step}); \
             try a smaller time step (simulation.cfl) or a larger speed_of_sound")]
    NonFinite { stage: String, frame: u32, first_step: u64, last_step: u64 },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("image {path}: {msg}")]
    Image { path: PathBuf, msg: String },
    #[error("ffmpeg: {0}")]
    Ffmpeg(String),
    #[error("{0}")]
    Other(String),
}

impl TidalError {
    pub fn scene(origin: impl Into<String>, field: impl Into<String>, msg: impl Into<String>) -> Self {
        TidalError::Scene { origin: origin.into(), field: field.into(), msg: msg.into() }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        TidalError::Io { path: path.into(), source }
    }
    /// Process exit code for this error: 2 for usage and scene errors, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            TidalError::Scene { .. } | TidalError::Usage(_) => 2,
            _ => 1,
        }
    }
}

pub type Result<T, E = TidalError> = std::result::Result<T, E>;
