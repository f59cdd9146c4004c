//! The appearance embedder for DeepSORT (paper §III-B): crop each person box, resize,
//! ImageNet-normalise, run the ONNX network on the frame's crops as one batch, L2-normalise.

use std::path::PathBuf;

use image::RgbImage;
use serde::{Deserialize, Serialize};
use tagalong_core::PixelBox;

use crate::backend::{self, BackendKind, BackendOptions, InferenceBackend};
use crate::error::{Result, VisionError};
use crate::models::ModelCache;
use crate::preprocess::crop_normalised;
use crate::tensor::Tensor;

/// Embedder parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EmbedderConfig {
    /// ONNX model `[N, 3, H, W] → [N, D]`. Default `None`: the converted
    /// `mobilenetv2_embedder.onnx` in the cache.
    pub model: Option<PathBuf>,
    /// Default `ort`.
    pub backend: BackendKind,
    /// Intra-op threads. Default 2.
    pub threads: usize,
    /// ONNX Runtime threads spin-wait between operators. Default `false` (see
    /// `DetectorConfig::spin_wait`).
    pub spin_wait: bool,
    /// Crop size fed to the network, px. Default 64 × 128 (w × h): person-shaped, ~6× cheaper
    /// than the 224 × 224 the weights were trained at, and it keeps the same-vs-different
    /// separation (docs/vision.md). The network pools globally, so any multiple of 32 works.
    pub input_width: u32,
    pub input_height: u32,
    /// Crops per inference call. Default 16.
    pub max_batch: usize,
}

impl Default for EmbedderConfig {
    fn default() -> Self {
        Self {
            model: None,
            backend: BackendKind::Ort,
            threads: 2,
            spin_wait: false,
            input_width: 64,
            input_height: 128,
            max_batch: 16,
        }
    }
}

/// Scales `v` to unit length; `None` when it is zero or holds non-finite values.
pub fn l2_normalised(mut v: Vec<f32>) -> Option<Vec<f32>> {
    let norm = v
        .iter()
        .map(|x| (*x as f64) * (*x as f64))
        .sum::<f64>()
        .sqrt();
    if !norm.is_finite() || norm <= 1e-12 {
        return None;
    }
    v.iter_mut().for_each(|x| *x = (*x as f64 / norm) as f32);
    Some(v)
}

/// Cosine similarity of two unit vectors (their dot product).
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub struct Embedder {
    backend: Box<dyn InferenceBackend>,
    config: EmbedderConfig,
    /// Largest batch the backend accepts (tract: 1, its plan has a fixed shape).
    batch: usize,
}

impl Embedder {
    pub fn new(config: EmbedderConfig, cache: &ModelCache) -> Result<Self> {
        let path = config.model.clone().unwrap_or_else(|| cache.embedder());
        if config.input_width == 0 || config.input_height == 0 {
            return Err(VisionError::ModelLoad {
                path,
                reason: "input size must be positive".into(),
            });
        }
        let options = BackendOptions {
            kind: config.backend,
            threads: config.threads,
            spin_wait: config.spin_wait,
            fixed_input: Some(vec![
                1,
                3,
                config.input_height as usize,
                config.input_width as usize,
            ]),
            ort_library: cache.ort_library(),
        };
        let backend = backend::open(&path, &options)?;
        let batch = match (config.backend, backend.input_shape()[0]) {
            (BackendKind::Tract, _) => 1,
            (_, Some(n)) => n,
            (_, None) => config.max_batch.max(1),
        };
        let mut e = Self {
            backend,
            config,
            batch,
        };
        let probe = Tensor::zeros(vec![
            1,
            3,
            e.config.input_height as usize,
            e.config.input_width as usize,
        ]);
        let out = e.backend.run(&probe)?;
        if out.shape.len() != 2 || out.shape[0] != 1 || out.shape[1] == 0 {
            return Err(VisionError::BadOutputShape {
                expected: "[N, D] embeddings".into(),
                got: out.shape,
            });
        }
        Ok(e)
    }

    pub fn config(&self) -> &EmbedderConfig {
        &self.config
    }

    /// Runs the network on a prepared `[N, 3, H, W]` tensor; raw (not normalised) `[N, D]`.
    pub fn run_raw(&mut self, input: &Tensor) -> Result<Tensor> {
        self.backend.run(input)
    }

    /// One unit-length embedding per box; `None` for boxes that are empty, non-finite or off
    /// the image (hostile input is skipped, not fatal).
    pub fn embed(&mut self, img: &RgbImage, boxes: &[PixelBox]) -> Result<Vec<Option<Vec<f32>>>> {
        let (w, h) = (self.config.input_width, self.config.input_height);
        let per = (3 * w * h) as usize;
        let mut out: Vec<Option<Vec<f32>>> = vec![None; boxes.len()];
        let valid: Vec<usize> = (0..boxes.len()).collect();
        for chunk in valid.chunks(self.batch.max(1)) {
            let mut data = vec![0.0f32; per * chunk.len()];
            let mut used = Vec::with_capacity(chunk.len());
            for &i in chunk {
                let slot = used.len();
                if crop_normalised(
                    img,
                    &boxes[i],
                    w,
                    h,
                    &mut data[slot * per..(slot + 1) * per],
                ) {
                    used.push(i);
                }
            }
            if used.is_empty() {
                continue;
            }
            data.truncate(per * used.len());
            let input = Tensor {
                shape: vec![used.len(), 3, h as usize, w as usize],
                data,
            };
            let feats = self.backend.run(&input)?;
            if feats.shape.len() != 2 || feats.shape[0] != used.len() {
                return Err(VisionError::BadOutputShape {
                    expected: format!("[{}, D]", used.len()),
                    got: feats.shape,
                });
            }
            let d = feats.shape[1];
            for (slot, &i) in used.iter().enumerate() {
                out[i] = l2_normalised(feats.data[slot * d..(slot + 1) * d].to_vec());
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn l2_normalised_is_unit_or_none() {
        let v = l2_normalised(vec![3.0, 4.0]).unwrap();
        assert!((cosine(&v, &v) - 1.0).abs() < 1e-6);
        assert!(l2_normalised(vec![0.0; 4]).is_none());
        assert!(l2_normalised(vec![f32::NAN, 1.0]).is_none());
    }
}
