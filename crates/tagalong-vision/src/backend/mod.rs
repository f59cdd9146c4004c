//! Inference backends behind one trait: ONNX Runtime (through `ort`, loading
//! `libonnxruntime.so` at run time) and pure-Rust `tract` (the fallback that needs nothing
//! installed). The detector and embedder see only [`Tensor`]s.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Result, VisionError};
use crate::tensor::Tensor;

pub mod ort_backend;
#[cfg(feature = "tract")]
pub mod tract_backend;

/// Which inference engine runs a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// ONNX Runtime through `ort` (fast; needs the shared library from `models fetch`).
    #[default]
    Ort,
    /// Pure-Rust `tract-onnx` (slower; nothing to install).
    Tract,
}

impl BackendKind {
    pub const ALL: [BackendKind; 2] = [BackendKind::Ort, BackendKind::Tract];

    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Ort => "onnxruntime",
            BackendKind::Tract => "tract",
        }
    }

    /// The lowercase name used in configs and on the command line (`ort`, `tract`).
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Ort => "ort",
            BackendKind::Tract => "tract",
        }
    }
}

/// An unknown backend name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown backend {0:?} (expected ort or tract)")]
pub struct UnknownBackend(pub String);

impl std::str::FromStr for BackendKind {
    type Err = UnknownBackend;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        BackendKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| UnknownBackend(s.to_string()))
    }
}

/// How to open a model.
#[derive(Debug, Clone, PartialEq)]
pub struct BackendOptions {
    pub kind: BackendKind,
    /// Intra-op threads (ONNX Runtime). Default 2: the machine this was measured on.
    pub threads: usize,
    /// Let ONNX Runtime's idle intra-op threads spin-wait between operators (its own default)
    /// instead of sleeping. On cores shared with other work spinning made the detector up to
    /// 2× slower (docs/vision.md); tract ignores it.
    pub spin_wait: bool,
    /// Input shape to fix when the model declares dynamic dimensions (tract must know it to
    /// optimise; ONNX Runtime ignores it).
    pub fixed_input: Option<Vec<usize>>,
    /// `libonnxruntime.so` to load the first time an ONNX Runtime model is opened.
    pub ort_library: PathBuf,
}

/// One loaded model with one float input and (at least) one float output.
pub trait InferenceBackend: Send {
    fn kind(&self) -> BackendKind;
    /// The model's declared input shape; `None` for dynamic dimensions.
    fn input_shape(&self) -> &[Option<usize>];
    /// A custom metadata entry of the model (`names`, `imgsz`, … for Ultralytics exports).
    fn metadata(&self, key: &str) -> Option<String>;
    /// Runs the model on one input and returns its first output.
    fn run(&mut self, input: &Tensor) -> Result<Tensor>;
}

/// Opens `path` with the chosen backend. Missing or unreadable files, truncated protobufs and
/// models whose input is not `[N, 3, H, W]` give a typed error, never a panic.
pub fn open(path: &Path, options: &BackendOptions) -> Result<Box<dyn InferenceBackend>> {
    let meta = std::fs::metadata(path).map_err(|_| VisionError::ModelMissing {
        path: path.to_path_buf(),
    })?;
    if !meta.is_file() || meta.len() == 0 {
        return Err(VisionError::ModelLoad {
            path: path.to_path_buf(),
            reason: "empty or not a regular file".into(),
        });
    }
    let backend: Box<dyn InferenceBackend> = match options.kind {
        BackendKind::Ort => Box::new(ort_backend::OrtBackend::open(path, options)?),
        #[cfg(feature = "tract")]
        BackendKind::Tract => Box::new(tract_backend::TractBackend::open(path, options)?),
        #[cfg(not(feature = "tract"))]
        BackendKind::Tract => return Err(VisionError::BackendUnavailable("tract")),
    };
    let shape = backend.input_shape();
    if shape.len() != 4 || shape[1].is_some_and(|c| c != 3) {
        return Err(VisionError::BadInputShape {
            path: path.to_path_buf(),
            got: shape.iter().map(|d| d.map_or(-1, |v| v as i64)).collect(),
        });
    }
    Ok(backend)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backend_names_parse_as_the_config_spells_them() {
        for kind in BackendKind::ALL {
            assert_eq!(kind.as_str().parse::<BackendKind>(), Ok(kind));
            let toml_name = serde_json::to_string(&kind).unwrap();
            assert_eq!(toml_name, format!("\"{}\"", kind.as_str()));
        }
        assert_eq!(" ORT ".parse::<BackendKind>(), Ok(BackendKind::Ort));
        assert!("cuda".parse::<BackendKind>().is_err());
    }
}
