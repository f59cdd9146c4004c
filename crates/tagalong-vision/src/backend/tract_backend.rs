//! Pure-Rust `tract-onnx` backend: nothing to install, slower. tract optimises for one
//! concrete input shape, so dynamic dimensions are fixed when the model is opened.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use tract_onnx::pb;
use tract_onnx::prelude as tp;
use tract_onnx::prelude::{DatumExt, Framework, InferenceModelExt, IntoRunnable};

use super::{BackendKind, BackendOptions, InferenceBackend};
use crate::error::{Result, VisionError};
use crate::tensor::Tensor;

pub struct TractBackend {
    plan: Arc<tp::TypedRunnableModel>,
    input_shape: Vec<Option<usize>>,
    run_shape: Vec<usize>,
    metadata: BTreeMap<String, String>,
}

/// The declared shape of the first graph input that is not an initializer.
fn declared_input_shape(proto: &pb::ModelProto) -> Option<Vec<Option<usize>>> {
    let graph = proto.graph.as_ref()?;
    let initializers: Vec<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let input = graph
        .input
        .iter()
        .find(|i| !initializers.contains(&i.name.as_str()))?;
    let ty = input.r#type.as_ref()?;
    let pb::type_proto::Value::TensorType(tensor) = ty.value.as_ref()?;
    let dims = &tensor.shape.as_ref()?.dim;
    Some(
        dims.iter()
            .map(|d| match d.value {
                Some(pb::tensor_shape_proto::dimension::Value::DimValue(v)) if v > 0 => {
                    Some(v as usize)
                }
                _ => None,
            })
            .collect(),
    )
}

impl TractBackend {
    pub fn open(path: &Path, options: &BackendOptions) -> Result<Self> {
        let err = |e: tp::TractError| VisionError::ModelLoad {
            path: path.to_path_buf(),
            reason: format!("{e:#}"),
        };
        let onnx = tract_onnx::onnx();
        let proto = onnx.proto_model_for_path(path).map_err(err)?;
        let metadata = proto
            .metadata_props
            .iter()
            .map(|p| (p.key.clone(), p.value.clone()))
            .collect();
        let input_shape = declared_input_shape(&proto).ok_or_else(|| VisionError::ModelLoad {
            path: path.to_path_buf(),
            reason: "no tensor input".into(),
        })?;
        // Declared dimensions win; dynamic ones take the requested size (or 1).
        let run_shape: Vec<usize> = input_shape
            .iter()
            .enumerate()
            .map(|(i, d)| {
                d.or_else(|| options.fixed_input.as_ref().and_then(|f| f.get(i).copied()))
                    .unwrap_or(1)
            })
            .collect();
        let plan = onnx
            .model_for_proto_model(&proto)
            .and_then(|m| m.with_input_fact(0, f32::fact(run_shape.clone()).into()))
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(err)?;
        Ok(Self {
            plan,
            input_shape,
            run_shape,
            metadata,
        })
    }
}

impl InferenceBackend for TractBackend {
    fn kind(&self) -> BackendKind {
        BackendKind::Tract
    }

    fn input_shape(&self) -> &[Option<usize>] {
        &self.input_shape
    }

    fn metadata(&self, key: &str) -> Option<String> {
        self.metadata.get(key).cloned()
    }

    fn run(&mut self, input: &Tensor) -> Result<Tensor> {
        if input.shape != self.run_shape {
            return Err(VisionError::Inference(format!(
                "tract plan was built for input {:?}, got {:?}",
                self.run_shape, input.shape
            )));
        }
        let err = |e: tp::TractError| VisionError::Inference(format!("{e:#}"));
        let t = tp::Tensor::from_shape(&input.shape, &input.data).map_err(err)?;
        let inputs: tp::TVec<tp::TValue> = std::iter::once(tp::TValue::from(t)).collect();
        let outputs = self.plan.run(inputs).map_err(err)?;
        let out = outputs
            .first()
            .ok_or_else(|| VisionError::Inference("no output".into()))?;
        let data: Vec<f32> = out
            .to_plain_array_view::<f32>()
            .map_err(err)?
            .iter()
            .copied()
            .collect();
        Tensor::new(out.shape().to_vec(), data)
            .ok_or_else(|| VisionError::Inference("output size does not match its shape".into()))
    }
}
