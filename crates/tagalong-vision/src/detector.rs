//! The person detector: letterbox → YOLOv8 ONNX model → decode → class-aware NMS → keep the
//! classes the config calls people (paper §III-A: the camera stage that feeds the fusion).

use std::path::PathBuf;

use image::RgbImage;
use serde::{Deserialize, Serialize};
use tagalong_core::{Detection, PixelBox};

use crate::backend::{self, BackendKind, BackendOptions, InferenceBackend};
use crate::decode::{decode_yolov8, nms_class_aware, yolov8_layout};
use crate::error::{Result, VisionError};
use crate::models::ModelCache;
use crate::preprocess::letterbox;
use crate::tensor::Tensor;

/// Detector parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorConfig {
    /// ONNX model in YOLOv8 export format. Default `None`: the fetched
    /// `yolov8-person-fall.onnx` in the cache. A user's Ultralytics `yolov8n.onnx` works too.
    pub model: Option<PathBuf>,
    /// Default `ort` (ONNX Runtime); `tract` needs nothing installed.
    pub backend: BackendKind,
    /// Intra-op threads. Default 2.
    pub threads: usize,
    /// ONNX Runtime threads spin-wait between operators. Default `false`: the robot's cores
    /// are shared with the LiDAR pipeline, where spinning costs 2× (docs/vision.md).
    pub spin_wait: bool,
    /// Minimum class score kept, in [0, 1]. Default 0.25 (Ultralytics' `conf`).
    pub score_threshold: f32,
    /// IoU above which a lower-scored box of the same class is suppressed. Default 0.45.
    pub iou_threshold: f64,
    /// At most this many boxes per frame after NMS. Default 300 (Ultralytics' `max_det`).
    pub max_detections: usize,
    /// Class names (from the model's `names` metadata) that are people. Default `person`
    /// (COCO) plus `Normal` and `Fall` (the fetched model: a standing and a fallen person).
    pub person_classes: Vec<String>,
    /// Class indices that are people, for models without `names` metadata. Default empty.
    pub person_class_ids: Vec<u32>,
    /// Which fetched build of the default detector runs when `model` is `None`: its input
    /// side, px, one of [`FETCHED_INPUT_SIZES`]. Default 640 (the model as published);
    /// 480 and 416 cost ≈ 0.55× and 0.42× (docs/vision.md).
    pub input_size: u32,
    /// The fetched build's precision. Default `float32`; `int8` is ONNX Runtime's static
    /// quantisation of it, made at fetch time (docs/vision.md).
    pub precision: Precision,
}

/// Input sides the fetch step builds the default detector at, px.
pub const FETCHED_INPUT_SIZES: [u32; 3] = [640, 480, 416];

/// Numeric precision of the fetched detector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    #[default]
    Float32,
    Int8,
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "float32" => Ok(Self::Float32),
            "int8" => Ok(Self::Int8),
            other => Err(format!("unknown precision `{other}` (float32 or int8)")),
        }
    }
}

impl DetectorConfig {
    /// The model file this config runs: `model`, or the fetched build that `input_size` and
    /// `precision` name. Choosing a build for a user's own model is refused.
    pub fn model_path(&self, cache: &ModelCache) -> Result<PathBuf> {
        let fetched_default = self.input_size == 640 && self.precision == Precision::Float32;
        match &self.model {
            Some(p) if fetched_default => Ok(p.clone()),
            Some(p) => Err(VisionError::Config(format!(
                "detector.input_size / detector.precision choose a build of the fetched \
                 detector; they cannot apply to your own model {}",
                p.display()
            ))),
            None if !FETCHED_INPUT_SIZES.contains(&self.input_size) => {
                Err(VisionError::Config(format!(
                    "detector.input_size = {}: the fetch step builds {:?} only",
                    self.input_size, FETCHED_INPUT_SIZES
                )))
            }
            None => Ok(cache.detector_build(self.input_size, self.precision == Precision::Int8)),
        }
    }
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            model: None,
            backend: BackendKind::Ort,
            threads: 2,
            spin_wait: false,
            score_threshold: 0.25,
            iou_threshold: 0.45,
            max_detections: 300,
            person_classes: vec!["person".into(), "Normal".into(), "Fall".into()],
            person_class_ids: Vec::new(),
            input_size: 640,
            precision: Precision::Float32,
        }
    }
}

/// A kept person box in source-image pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonDetection {
    pub bbox: PixelBox,
    /// Class score in [0, 1].
    pub score: f32,
    pub class_id: u32,
    /// The model's own name for the class (`Normal`, `Fall`, `person`, …).
    pub class_name: String,
    /// Always `person` for kept boxes: what the rest of the stack sees.
    pub label: String,
}

impl PersonDetection {
    /// The core type the tracker consumes; `embedding` filled by the embedder, if any.
    pub fn to_core(&self, embedding: Option<Vec<f32>>) -> Detection {
        Detection {
            bbox: self.bbox,
            score: self.score as f64,
            class_id: self.class_id,
            embedding,
        }
    }
}

/// Parses Ultralytics' `names` metadata, a Python dict literal like `{0: 'person', 1: 'bicycle'}`.
pub fn parse_class_names(names: &str) -> Vec<String> {
    let mut out: Vec<(usize, String)> = Vec::new();
    let body = names.trim().trim_start_matches('{').trim_end_matches('}');
    let mut rest = body;
    while let Some(colon) = rest.find(':') {
        let key = rest[..colon].trim().trim_start_matches(',').trim();
        let after = rest[colon + 1..].trim_start();
        let Some(quote) = after.chars().next().filter(|c| *c == '\'' || *c == '"') else {
            break;
        };
        let Some(end) = after[1..].find(quote) else {
            break;
        };
        if let Ok(k) = key.parse::<usize>() {
            out.push((k, after[1..1 + end].to_string()));
        }
        rest = &after[end + 2..];
    }
    out.sort();
    let n = out.last().map_or(0, |(k, _)| k + 1);
    let mut names: Vec<String> = (0..n).map(|i| format!("class{i}")).collect();
    for (k, v) in out {
        names[k] = v;
    }
    names
}

pub struct Detector {
    backend: Box<dyn InferenceBackend>,
    config: DetectorConfig,
    input_width: u32,
    input_height: u32,
    class_names: Vec<String>,
    is_person: Vec<bool>,
}

impl Detector {
    /// Opens the model, reads its input size and class names, and runs it once on a blank
    /// frame to check its output is a YOLOv8 head with as many classes as it names.
    pub fn new(config: DetectorConfig, cache: &ModelCache) -> Result<Self> {
        let path = config.model_path(cache)?;
        let options = BackendOptions {
            kind: config.backend,
            threads: config.threads,
            spin_wait: config.spin_wait,
            // Dynamic-size exports run at Ultralytics' default 640×640.
            fixed_input: Some(vec![1, 3, 640, 640]),
            ort_library: cache.ort_library(),
        };
        let backend = backend::open(&path, &options)?;
        let shape = backend.input_shape().to_vec();
        let input_height = shape[2].unwrap_or(640) as u32;
        let input_width = shape[3].unwrap_or(640) as u32;
        let mut detector = Self {
            backend,
            config,
            input_width,
            input_height,
            class_names: Vec::new(),
            is_person: Vec::new(),
        };
        let out = detector.run_raw(&Tensor::zeros(vec![
            1,
            3,
            input_height as usize,
            input_width as usize,
        ]))?;
        let (nc, _) = yolov8_layout(&out)?;
        let mut names = detector
            .backend
            .metadata("names")
            .map(|s| parse_class_names(&s))
            .unwrap_or_default();
        if names.is_empty() {
            names = (0..nc).map(|i| format!("class{i}")).collect();
        } else if names.len() != nc {
            return Err(VisionError::BadOutputShape {
                expected: format!(
                    "[1, 4 + {} classes named in metadata, anchors]",
                    names.len()
                ),
                got: out.shape,
            });
        }
        detector.is_person = names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                detector.config.person_classes.iter().any(|p| p == n)
                    || detector.config.person_class_ids.contains(&(i as u32))
            })
            .collect();
        detector.class_names = names;
        Ok(detector)
    }

    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    pub fn backend_kind(&self) -> BackendKind {
        self.backend.kind()
    }

    /// Model input `(width, height)`, px.
    pub fn input_size(&self) -> (u32, u32) {
        (self.input_width, self.input_height)
    }

    pub fn class_names(&self) -> &[String] {
        &self.class_names
    }

    /// The model's raw output for a prepared `[1, 3, H, W]` input (for comparisons).
    pub fn run_raw(&mut self, input: &Tensor) -> Result<Tensor> {
        self.backend.run(input)
    }

    /// People in one RGB frame, best score first, boxes in frame pixels clipped to the frame.
    pub fn detect(&mut self, img: &RgbImage) -> Result<Vec<PersonDetection>> {
        if img.width() == 0 || img.height() == 0 {
            return Err(VisionError::BadImage("empty image".into()));
        }
        let (input, lb) = letterbox(img, self.input_width, self.input_height);
        let out = self.run_raw(&input)?;
        let cands = decode_yolov8(&out, self.config.score_threshold)?;
        let kept = nms_class_aware(cands, self.config.iou_threshold, usize::MAX);
        let (w, h) = (img.width() as f64, img.height() as f64);
        Ok(kept
            .into_iter()
            .filter(|c| {
                self.is_person
                    .get(c.class_id as usize)
                    .copied()
                    .unwrap_or(false)
            })
            .take(self.config.max_detections)
            .map(|c| {
                let b = lb.to_source(&c.bbox);
                let bbox = PixelBox::new(
                    b.x_min.clamp(0.0, w),
                    b.y_min.clamp(0.0, h),
                    b.x_max.clamp(0.0, w),
                    b.y_max.clamp(0.0, h),
                );
                PersonDetection {
                    bbox,
                    score: c.score,
                    class_id: c.class_id,
                    class_name: self
                        .class_names
                        .get(c.class_id as usize)
                        .cloned()
                        .unwrap_or_default(),
                    label: "person".into(),
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_names_parse_from_ultralytics_metadata() {
        assert_eq!(
            parse_class_names("{0: 'Normal', 1: 'Fall'}"),
            vec!["Normal", "Fall"]
        );
        let coco = parse_class_names("{0: 'person', 1: 'bicycle', 2: \"traffic light\"}");
        assert_eq!(coco, vec!["person", "bicycle", "traffic light"]);
        assert!(parse_class_names("garbage").is_empty());
        assert_eq!(parse_class_names("{1: 'b'}"), vec!["class0", "b"]);
    }

    #[test]
    fn the_config_names_the_fetched_build_and_refuses_builds_of_a_users_model() {
        let cache = ModelCache {
            root: PathBuf::from("/c"),
        };
        let mut c = DetectorConfig::default();
        assert_eq!(
            c.model_path(&cache).unwrap(),
            PathBuf::from("/c/models/yolov8-person-fall.onnx")
        );
        c.input_size = 416;
        c.precision = Precision::Int8;
        assert_eq!(
            c.model_path(&cache).unwrap(),
            PathBuf::from("/c/models/yolov8-person-fall-416-int8.onnx")
        );
        c.input_size = 500;
        let e = c.model_path(&cache).unwrap_err().to_string();
        assert!(e.contains("detector.input_size = 500"), "{e}");
        c.input_size = 640;
        c.model = Some("mine.onnx".into());
        let e = c.model_path(&cache).unwrap_err().to_string();
        assert!(e.contains("mine.onnx"), "{e}");
        c.precision = Precision::Float32;
        assert_eq!(c.model_path(&cache).unwrap(), PathBuf::from("mine.onnx"));
        assert_eq!("int8".parse::<Precision>(), Ok(Precision::Int8));
        assert!("fp16".parse::<Precision>().is_err());
    }
}
