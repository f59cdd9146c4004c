//! # tagalong-vision
//!
//! This crate knows nothing of the robot, the maps, the LiDAR or the runtime's tick: it turns
//! real camera pixels into person boxes and appearance embeddings (the core's `Detection`). The
//! `detect`, `track` and `models fetch` commands that drive it live in the `tagalong` binary
//! (tagalong-cli); errors are one typed [`VisionError`].
//!
//! - [`detector`]: any YOLOv8-format ONNX model (`[1, 4 + nc, N]` output): letterbox, run,
//!   decode, class-aware NMS, keep the classes the config names as people (paper §III-A).
//! - [`embedder`]: crop, resize, normalise, batched ONNX embedder, L2-normalise (DeepSORT's
//!   appearance descriptor, paper §III-A-2).
//! - [`backend`]: ONNX Runtime (`ort`, library loaded at run time) and pure-Rust `tract`
//!   behind one trait.
//! - [`models`]: the cache of fetched models and the checked-in checksum manifest.
//! - [`frames`]: image files, folders and videos (through `ffmpeg`) in, annotated frames out.
//! - [`worker`]: the detector and embedder on their own thread, blocking (offline) or
//!   dropping the oldest frame (live), so the LiDAR tick never waits on them.
//!
//! Models are fetched by `tagalong models fetch`, never committed; Python runs only there.

pub mod backend;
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
pub mod worker;

pub use backend::{BackendKind, BackendOptions, InferenceBackend, UnknownBackend};
pub use detector::{Detector, DetectorConfig, PersonDetection, Precision};
pub use embedder::{cosine, Embedder, EmbedderConfig};
pub use error::VisionError;
pub use models::ModelCache;
pub use tensor::Tensor;
pub use worker::{Backpressure, CameraJob, CameraOutput, CameraWorker, Networks};
