//! The library's one error type.

use std::path::PathBuf;

/// What can go wrong between a model file and a list of boxes. Each names the file or the
/// shape involved, so that a bad model gives a clear message rather than a panic.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error("model file {path} not found; run `tagalong models fetch` (or point the config at your own model)")]
    ModelMissing { path: PathBuf },
    #[error("could not load model {path}: {reason}")]
    ModelLoad { path: PathBuf, reason: String },
    #[error("model {path} has input shape {got:?}; expected [1, 3, H, W] (float32)")]
    BadInputShape { path: PathBuf, got: Vec<i64> },
    #[error("model output shape {got:?} is not {expected}")]
    BadOutputShape { expected: String, got: Vec<usize> },
    #[error("ONNX Runtime library unavailable ({path}): {reason}; run `tagalong models fetch` or set ORT_DYLIB_PATH")]
    RuntimeMissing { path: PathBuf, reason: String },
    #[error("inference failed: {0}")]
    Inference(String),
    #[error("backend `{0}` is not compiled in (enable the cargo feature)")]
    BackendUnavailable(&'static str),
    #[error("bad image: {0}")]
    BadImage(String),
    #[error("could not decode image {path}: {reason}")]
    ImageDecode { path: PathBuf, reason: String },
    #[error("could not write image {path}: {reason}")]
    ImageWrite { path: PathBuf, reason: String },
    #[error("{path} is neither an image file nor a folder")]
    NotAnImageOrFolder { path: PathBuf },
    #[error("reading {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("video {path}: {reason}")]
    Video { path: PathBuf, reason: String },
    #[error("{0}")]
    Config(String),
    #[error("model manifest: {0}")]
    Manifest(String),
}

pub type Result<T> = std::result::Result<T, VisionError>;
