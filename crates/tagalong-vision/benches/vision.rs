//! Detector and embedder latency per frame, for each backend (docs/benchmarks.md, issue 7).
//!
//! - `detector_full_640_<backend>`: letterbox + run + decode + NMS of one 640×640 frame.
//! - `detector_run_640_<backend>`: the network alone on the prepared `[1, 3, 640, 640]` input
//!   (what `scripts/models/ort_python_timing.py` times in Python ONNX Runtime).
//! - `detector_preprocess_640`, `detector_decode_640`: the Rust-only stages around it.
//! - `detector_full_<size>_<precision>_onnxruntime`, `detector_run_<size>_<precision>_onnxruntime_spin`:
//!   the faster builds made at fetch time (640 int8, 480, 416, 416 int8; issue 17), the same
//!   two measurements (the network alone with spinning threads, as the Python script times
//!   them with `--detector`).
//! - `embedder_10_crops_<w>x<h>_<backend>`: ten person crops of one frame (crop, resize,
//!   normalise, run, L2-normalise) at the default 64×128 and at 224×224; ONNX Runtime runs
//!   them as one batch, tract one by one (its plan has a fixed batch of 1).
//!
//! ONNX Runtime runs with 2 intra-op threads (the crate's default, as the Python script), its
//! idle threads sleeping (the crate's default); `detector_run_640_onnxruntime_spin` lets them
//! spin-wait as ONNX Runtime does by default (and the Python script without `--no-spin`).
//! Needs the fetched models (`tagalong models fetch`); without them each group prints a
//! `SKIPPED` line and measures nothing, so `cargo bench` passes on a fresh clone.

use criterion::{criterion_group, criterion_main, Criterion};
use image::RgbImage;
use tagalong_core::PixelBox;
use tagalong_vision::decode::{decode_yolov8, nms_class_aware};
use tagalong_vision::preprocess::letterbox;
use tagalong_vision::{
    BackendKind, Detector, DetectorConfig, Embedder, EmbedderConfig, ModelCache, Precision,
};

fn backends() -> Vec<BackendKind> {
    let mut v = vec![BackendKind::Ort];
    if cfg!(feature = "tract") {
        v.push(BackendKind::Tract);
    } else {
        eprintln!("note: tract not measured (build with `--features tract`)");
    }
    v
}

/// `bus.jpg` squashed to 640×640 (a real photo with four people), or a synthetic gradient
/// when the test assets were not fetched (latency does not depend on the content much).
fn frame_640(cache: &ModelCache) -> RgbImage {
    match image::open(cache.assets().join("bus.jpg")) {
        Ok(img) => image::imageops::resize(
            &img.to_rgb8(),
            640,
            640,
            image::imageops::FilterType::Triangle,
        ),
        Err(_) => RgbImage::from_fn(640, 640, |x, y| {
            image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8])
        }),
    }
}

/// Ten person-sized boxes: the detections of the frame repeated, or a fixed grid of
/// 60×150 px boxes when the frame has none.
fn ten_boxes(found: &[PixelBox]) -> Vec<PixelBox> {
    if found.is_empty() {
        return (0..10)
            .map(|i| {
                let x = 60.0 * i as f64;
                PixelBox::new(x, 100.0, x + 60.0, 250.0)
            })
            .collect();
    }
    found.iter().cycle().take(10).copied().collect()
}

fn bench(c: &mut Criterion) {
    let cache = ModelCache::from_env();
    let img = frame_640(&cache);
    let mut g = c.benchmark_group("vision");
    g.sample_size(10);
    let (input, lb) = letterbox(&img, 640, 640);
    g.bench_function("detector_preprocess_640", |b| {
        b.iter(|| letterbox(&img, 640, 640))
    });
    let kinds = backends();
    let mut boxes = Vec::new();
    for &backend in &kinds {
        let config = DetectorConfig {
            backend,
            ..Default::default()
        };
        let mut det = match Detector::new(config, &cache) {
            Ok(d) => d,
            Err(e) => {
                eprintln!("SKIPPED detector/{}: {e}", backend.name());
                continue;
            }
        };
        if det.input_size() != (640, 640) {
            eprintln!(
                "SKIPPED detector/{}: model input is not 640×640",
                backend.name()
            );
            continue;
        }
        g.bench_function(format!("detector_full_640_{}", backend.name()), |b| {
            b.iter(|| det.detect(&img).unwrap())
        });
        g.bench_function(format!("detector_run_640_{}", backend.name()), |b| {
            b.iter(|| det.run_raw(&input).unwrap())
        });
        if backend == BackendKind::Ort {
            let spin = DetectorConfig {
                spin_wait: true,
                ..Default::default()
            };
            if let Ok(mut det) = Detector::new(spin, &cache) {
                g.bench_function("detector_run_640_onnxruntime_spin", |b| {
                    b.iter(|| det.run_raw(&input).unwrap())
                });
            }
            let raw = det.run_raw(&input).unwrap();
            let score = det.config().score_threshold;
            let iou = det.config().iou_threshold;
            g.bench_function("detector_decode_640", |b| {
                b.iter(|| {
                    let c = decode_yolov8(&raw, score).unwrap();
                    nms_class_aware(c, iou, usize::MAX)
                        .iter()
                        .map(|c| lb.to_source(&c.bbox))
                        .collect::<Vec<_>>()
                })
            });
        }
        if boxes.is_empty() {
            boxes = det.detect(&img).unwrap().iter().map(|d| d.bbox).collect();
        }
    }
    for (size, precision) in [
        (640u32, Precision::Int8),
        (480, Precision::Float32),
        (416, Precision::Float32),
        (416, Precision::Int8),
    ] {
        let name = match precision {
            Precision::Float32 => "float32",
            Precision::Int8 => "int8",
        };
        let build = |spin_wait| DetectorConfig {
            input_size: size,
            precision,
            spin_wait,
            ..Default::default()
        };
        let (mut det, mut spin) = match (
            Detector::new(build(false), &cache),
            Detector::new(build(true), &cache),
        ) {
            (Ok(d), Ok(s)) => (d, s),
            (Err(e), _) | (_, Err(e)) => {
                eprintln!("SKIPPED detector {size} {name}: {e}");
                continue;
            }
        };
        let (input, _) = letterbox(&img, size, size);
        g.bench_function(format!("detector_full_{size}_{name}_onnxruntime"), |b| {
            b.iter(|| det.detect(&img).unwrap())
        });
        g.bench_function(
            format!("detector_run_{size}_{name}_onnxruntime_spin"),
            |b| b.iter(|| spin.run_raw(&input).unwrap()),
        );
    }
    let ten = ten_boxes(&boxes);
    for &backend in &kinds {
        for (w, h) in [(64u32, 128u32), (224, 224)] {
            let config = EmbedderConfig {
                backend,
                input_width: w,
                input_height: h,
                ..Default::default()
            };
            let mut emb = match Embedder::new(config, &cache) {
                Ok(e) => e,
                Err(e) => {
                    eprintln!("SKIPPED embedder/{}: {e}", backend.name());
                    continue;
                }
            };
            g.bench_function(
                format!("embedder_10_crops_{w}x{h}_{}", backend.name()),
                |b| b.iter(|| emb.embed(&img, &ten).unwrap()),
            );
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
