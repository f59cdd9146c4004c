//! Where fetched models live, and checking them against the manifest in the repository.
//! Models are fetched (`tagalong models fetch`), never committed.

use std::io::Read;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::error::VisionError;

/// The checked-in manifest: expected sha256 of each fetched or converted artefact.
pub const MANIFEST_JSON: &str = include_str!("../../../scripts/models/manifest.json");
/// The fetch and conversion scripts, embedded so that `models fetch` works from any folder.
pub const FETCH_SCRIPT: &str = include_str!("../../../scripts/models/fetch_models.py");
pub const CONVERT_SCRIPT: &str = include_str!("../../../scripts/models/convert_embedder.py");
pub const TEST_ASSETS_SCRIPT: &str = include_str!("../../../scripts/models/fetch_test_assets.sh");
pub const REFERENCE_SCRIPT: &str = include_str!("../../../scripts/models/reference_outputs.py");
pub const VARIANTS_SCRIPT: &str = include_str!("../../../scripts/models/detector_variants.py");

/// File name of the default detector in the cache (YOLOv8, classes `Normal` and `Fall`).
pub const DEFAULT_DETECTOR: &str = "yolov8-person-fall.onnx";
/// File name of the converted MobileNetV2 appearance embedder in the cache.
pub const DEFAULT_EMBEDDER: &str = "mobilenetv2_embedder.onnx";

/// The cache folder layout: `models/`, `lib/`, `assets/`, `reference/`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelCache {
    pub root: PathBuf,
}

impl ModelCache {
    /// `$TAGALONG_CACHE`, else `~/.cache/tagalong`.
    pub fn from_env() -> Self {
        let root = std::env::var_os("TAGALONG_CACHE")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                let home = std::env::var_os("HOME")
                    .map(PathBuf::from)
                    .unwrap_or_else(|| ".".into());
                home.join(".cache").join("tagalong")
            });
        Self { root }
    }

    pub fn models(&self) -> PathBuf {
        self.root.join("models")
    }
    pub fn detector(&self) -> PathBuf {
        self.models().join(DEFAULT_DETECTOR)
    }
    /// A build of the default detector made at fetch time: `input` px square, int8 or not
    /// (640 and float32: the default detector itself).
    pub fn detector_build(&self, input: u32, int8: bool) -> PathBuf {
        let stem = DEFAULT_DETECTOR.trim_end_matches(".onnx");
        let size = if input == 640 {
            String::new()
        } else {
            format!("-{input}")
        };
        let precision = if int8 { "-int8" } else { "" };
        self.models().join(format!("{stem}{size}{precision}.onnx"))
    }
    pub fn embedder(&self) -> PathBuf {
        self.models().join(DEFAULT_EMBEDDER)
    }
    pub fn assets(&self) -> PathBuf {
        self.root.join("assets")
    }
    pub fn reference(&self) -> PathBuf {
        self.root.join("reference")
    }
    /// `$ORT_DYLIB_PATH` when set, else the library `models fetch` linked into the cache.
    pub fn ort_library(&self) -> PathBuf {
        std::env::var_os("ORT_DYLIB_PATH")
            .map(PathBuf::from)
            .unwrap_or_else(|| self.root.join("lib").join("libonnxruntime.so"))
    }
}

/// sha256 of a file, hex.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// One artefact of the manifest and what the cache holds for it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArtefactCheck {
    pub file: String,
    pub expected: String,
    /// `None` when the file is missing.
    pub actual: Option<String>,
}

impl ArtefactCheck {
    pub fn ok(&self) -> bool {
        self.actual.as_deref() == Some(self.expected.as_str())
    }
}

/// Checks every artefact of the manifest in `cache`.
pub fn verify(cache: &ModelCache) -> crate::error::Result<Vec<ArtefactCheck>> {
    let manifest: serde_json::Value =
        serde_json::from_str(MANIFEST_JSON).map_err(|e| VisionError::Manifest(e.to_string()))?;
    let artefacts = manifest["artefacts"]
        .as_array()
        .ok_or_else(|| VisionError::Manifest("no artefacts".into()))?;
    let mut out = Vec::new();
    for a in artefacts {
        let file = a["file"].as_str().unwrap_or_default().to_string();
        let expected = a["sha256"].as_str().unwrap_or_default().to_string();
        let actual = sha256_file(&cache.models().join(&file)).ok();
        out.push(ArtefactCheck {
            file,
            expected,
            actual,
        });
    }
    Ok(out)
}
