//! # tagalong-vision
//!
//! This crate knows nothing of the robot, the maps, the LiDAR or the runtime's tick: it turns
//! real camera pixels into person boxes and appearance embeddings (the core's `Detection`), and
//! wraps them in the `detect`, `track` and `models fetch` commands.
//!
//! - [`detector`]: any YOLOv8-format ONNX model (`[1, 4 + nc, N]` output): letterbox, run,
//!   decode, class-aware NMS, keep the classes the config names as people (paper §III-A).
//! - [`embedder`]: crop, resize, normalise, batched ONNX embedder, L2-normalise (DeepSORT's
//!   appearance descriptor, paper §III-A-2).
//! - [`backend`]: ONNX Runtime (`ort`, library loaded at run time) and pure-Rust `tract`
//!   behind one trait.
//! - [`models`]: the cache of fetched models and the checked-in checksum manifest.
//! - [`cli`]: the commands (an adapter: files, progress bars, `anyhow`).
//!
//! Models are fetched by `tagalong models fetch`, never committed; Python runs only there.

pub mod backend;
pub mod cli;
pub mod decode;
pub mod detector;
pub mod draw;
pub mod embedder;
pub mod error;
pub mod frames;
pub mod models;
pub mod mot;
pub mod preprocess;
pub mod tensor;

pub use backend::{BackendKind, BackendOptions, InferenceBackend};
pub use cli::{
    run_detect, run_models_fetch, run_track_images, DetectArgs, ModelsFetchArgs, TrackImagesArgs,
    VisionConfig,
};
pub use detector::{Detector, DetectorConfig, PersonDetection};
pub use embedder::{cosine, Embedder, EmbedderConfig};
pub use error::VisionError;
pub use models::ModelCache;
pub use tensor::Tensor;
