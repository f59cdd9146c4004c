//! Detector and embedder latency per frame, for each backend (docs/benchmarks.md).
//! Needs the fetched models; prints SKIPPED and measures nothing without them.

use criterion::{criterion_group, criterion_main, Criterion};
use tagalong_core::PixelBox;
use tagalong_vision::{
    BackendKind, Detector, DetectorConfig, Embedder, EmbedderConfig, ModelCache,
};

fn backends() -> Vec<BackendKind> {
    let mut v = vec![BackendKind::Ort];
    if cfg!(feature = "tract") {
        v.push(BackendKind::Tract);
    }
    v
}

fn bench(c: &mut Criterion) {
    let cache = ModelCache::from_env();
    let Ok(img) = image::open(cache.assets().join("bus.jpg")).map(|i| i.to_rgb8()) else {
        eprintln!("SKIPPED: run `tagalong models fetch --test-assets`");
        return;
    };
    let mut g = c.benchmark_group("vision");
    g.sample_size(10);
    for backend in backends() {
        let Ok(mut det) = Detector::new(
            DetectorConfig {
                backend,
                ..Default::default()
            },
            &cache,
        ) else {
            eprintln!("SKIPPED {backend:?}: detector did not load");
            continue;
        };
        g.bench_function(format!("detect_bus_{}", backend.name()), |b| {
            b.iter(|| det.detect(&img).unwrap())
        });
        let boxes: Vec<PixelBox> = det.detect(&img).unwrap().iter().map(|d| d.bbox).collect();
        // ten crops per frame: the brief's crowded-corridor case
        let ten: Vec<PixelBox> = boxes.iter().cycle().take(10).copied().collect();
        for (w, h) in [(64u32, 128u32), (224, 224)] {
            let config = EmbedderConfig {
                backend,
                input_width: w,
                input_height: h,
                ..Default::default()
            };
            let Ok(mut emb) = Embedder::new(config, &cache) else {
                continue;
            };
            g.bench_function(format!("embed_10_crops_{w}x{h}_{}", backend.name()), |b| {
                b.iter(|| emb.embed(&img, &ten).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
