//! ONNX Runtime backend. The shared library is loaded once per process (`ort`'s
//! `load-dynamic`), from the onnxruntime PyPI wheel that `tagalong models fetch` unpacks.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::TensorRef;

use super::{BackendKind, BackendOptions, InferenceBackend};
use crate::error::{Result, VisionError};
use crate::tensor::Tensor;

/// ONNX Runtime allows one environment per process; it lives here.
static ENVIRONMENT: OnceLock<std::result::Result<ort::environment::Environment, String>> =
    OnceLock::new();

fn environment(library: &Path) -> Result<&'static ort::environment::Environment> {
    let env = ENVIRONMENT.get_or_init(|| {
        if !library.exists() {
            return Err(format!("{} does not exist", library.display()));
        }
        let builder = ort::init_from(library).map_err(|e| e.to_string())?;
        builder
            .with_name("tagalong")
            .build()
            .map_err(|e| e.to_string())
    });
    env.as_ref().map_err(|reason| VisionError::RuntimeMissing {
        path: library.to_path_buf(),
        reason: reason.clone(),
    })
}

pub struct OrtBackend {
    session: Session,
    input_name: String,
    input_shape: Vec<Option<usize>>,
    path: PathBuf,
}

fn load_err(path: &Path, e: impl std::fmt::Display) -> VisionError {
    VisionError::ModelLoad {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

impl OrtBackend {
    pub fn open(path: &Path, options: &BackendOptions) -> Result<Self> {
        let env = environment(&options.ort_library)?;
        let session = Session::builder(env)
            .map_err(|e| load_err(path, e))?
            .with_optimization_level(GraphOptimizationLevel::All)
            .map_err(|e| load_err(path, e))?
            .with_intra_threads(options.threads.max(1))
            .map_err(|e| load_err(path, e))?
            .with_intra_op_spinning(options.spin_wait)
            .map_err(|e| load_err(path, e))?
            .commit_from_file(path)
            .map_err(|e| load_err(path, e))?;
        let input = session
            .inputs()
            .first()
            .ok_or_else(|| load_err(path, "model has no input"))?;
        let input_name = input.name().to_string();
        let shape = input
            .dtype()
            .tensor_shape()
            .ok_or_else(|| load_err(path, "input is not a tensor"))?;
        let input_shape = shape
            .iter()
            .map(|&d| (d > 0).then_some(d as usize))
            .collect();
        if session.outputs().is_empty() {
            return Err(load_err(path, "model has no output"));
        }
        Ok(Self {
            session,
            input_name,
            input_shape,
            path: path.to_path_buf(),
        })
    }
}

impl InferenceBackend for OrtBackend {
    fn kind(&self) -> BackendKind {
        BackendKind::Ort
    }

    fn input_shape(&self) -> &[Option<usize>] {
        &self.input_shape
    }

    fn metadata(&self, key: &str) -> Option<String> {
        self.session.metadata().ok()?.custom(key)
    }

    fn run(&mut self, input: &Tensor) -> Result<Tensor> {
        let infer = |e: ort::Error| VisionError::Inference(format!("{}: {e}", self.path.display()));
        let shape: Vec<i64> = input.shape.iter().map(|&d| d as i64).collect();
        let value = TensorRef::from_array_view((shape, input.data.as_slice())).map_err(infer)?;
        let outputs = self
            .session
            .run(ort::inputs![self.input_name.as_str() => value])
            .map_err(|e| VisionError::Inference(e.to_string()))?;
        let (shape, data) = outputs[0]
            .try_extract_tensor::<f32>()
            .map_err(|e| VisionError::Inference(e.to_string()))?;
        let shape = shape.iter().map(|&d| d.max(0) as usize).collect();
        Tensor::new(shape, data.to_vec())
            .ok_or_else(|| VisionError::Inference("output size does not match its shape".into()))
    }
}
