//! Its own test binary (own process): ONNX Runtime's library is loaded once per process, so
//! a failed load must not share a process with the tests that load it.

mod common;

use tagalong_vision::{Detector, DetectorConfig, ModelCache, VisionError};

#[test]
fn missing_runtime_library_is_a_typed_error() {
    if std::env::var_os("ORT_DYLIB_PATH").is_some() {
        eprintln!("SKIPPED: ORT_DYLIB_PATH is set");
        return;
    }
    let root = common::temp_dir("no-runtime");
    std::fs::create_dir_all(root.join("models")).unwrap();
    std::fs::write(
        root.join("models")
            .join(tagalong_vision::models::DEFAULT_DETECTOR),
        b"x",
    )
    .unwrap();
    let e = Detector::new(
        DetectorConfig::default(),
        &ModelCache { root: root.clone() },
    )
    .err()
    .unwrap();
    assert!(matches!(e, VisionError::RuntimeMissing { .. }), "{e}");
    assert!(e.to_string().contains("models fetch"), "{e}");
    let _ = std::fs::remove_dir_all(root);
}
