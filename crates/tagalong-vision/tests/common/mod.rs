//! Shared set-up for the tests that need fetched models and assets.
#![allow(dead_code)]

use std::path::PathBuf;

use tagalong_vision::ModelCache;

/// The cache when the models, the ONNX Runtime library and the test assets are all there.
/// Otherwise prints SKIPPED and returns `None` — or panics when `TAGALONG_REQUIRE_MODELS` is
/// set (the README's test command sets it after fetching).
pub fn fetched(what: &str) -> Option<ModelCache> {
    let cache = ModelCache::from_env();
    let needed: Vec<PathBuf> = vec![
        cache.detector(),
        cache.embedder(),
        cache.ort_library(),
        cache.assets().join("astronaut.png"),
        cache.assets().join("bus.jpg"),
        cache.assets().join("zidane.jpg"),
        cache.assets().join("vtest.avi"),
        cache.reference().join("detector_astronaut.f32"),
        cache.reference().join("embedder_astronaut_crop.f32"),
        cache.detector_build(416, false),
        cache.detector_build(480, false),
        cache.detector_build(640, true),
        cache.detector_build(416, true),
    ];
    let missing: Vec<_> = needed.iter().filter(|p| !p.exists()).collect();
    if missing.is_empty() {
        return Some(cache);
    }
    let msg = format!(
        "{what}: missing {missing:?}; run `tagalong models fetch --test-assets` \
         (or scripts/models/fetch_models.py && scripts/models/fetch_test_assets.sh)"
    );
    if std::env::var_os("TAGALONG_REQUIRE_MODELS").is_some() {
        panic!("{msg}");
    }
    eprintln!("SKIPPED: {msg}");
    None
}

pub fn read_f32(path: PathBuf) -> Vec<f32> {
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Largest |a − b| / max(1, |b|) over the two arrays.
pub fn max_rel_err(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| ((*x as f64) - (*y as f64)).abs() / (*y as f64).abs().max(1.0))
        .fold(0.0, f64::max)
}

pub fn backends() -> Vec<tagalong_vision::BackendKind> {
    let mut v = vec![tagalong_vision::BackendKind::Ort];
    if cfg!(feature = "tract") {
        v.push(tagalong_vision::BackendKind::Tract);
    }
    v
}

pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tagalong-vision-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}
