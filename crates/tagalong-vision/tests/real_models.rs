//! Contract tests on real photos, a real video and the fetched models (skipped with a message
//! when the models are not fetched; failing when `TAGALONG_REQUIRE_MODELS` is set).

mod common;

use common::{backends, fetched, max_rel_err, read_f32, temp_dir};
use image::RgbImage;
use tagalong_core::PixelBox;
use tagalong_vision::frames::VideoFrames;
use tagalong_vision::preprocess::{IMAGENET_MEAN, IMAGENET_STD};
use tagalong_vision::{
    cosine, Backpressure, CameraJob, CameraWorker, Detector, DetectorConfig, Embedder,
    EmbedderConfig, Networks, Precision, Tensor, VisionError,
};

/// Stated tolerance of raw outputs against Python ONNX Runtime, relative to max(1, |ref|).
/// (Box rows are in px up to 640, score rows in [0, 1].)
const RAW_TOLERANCE_ORT: f64 = 1e-4;
const RAW_TOLERANCE_TRACT: f64 = 1e-3;

fn astronaut(cache: &tagalong_vision::ModelCache) -> RgbImage {
    image::open(cache.assets().join("astronaut.png"))
        .unwrap()
        .to_rgb8()
}

/// The input `reference_outputs.py` builds: astronaut unscaled at (64, 64) in grey 640×640.
fn astronaut_detector_input(img: &RgbImage) -> Tensor {
    let mut t = Tensor::zeros(vec![1, 3, 640, 640]);
    t.data.fill(114.0 / 255.0);
    for (x, y, p) in img.enumerate_pixels() {
        for c in 0..3 {
            t.data[c * 640 * 640 + (y as usize + 64) * 640 + x as usize + 64] =
                p.0[c] as f32 / 255.0;
        }
    }
    t
}

/// The fetched default detector on `backend`.
fn default_detector(
    backend: tagalong_vision::BackendKind,
    cache: &tagalong_vision::ModelCache,
) -> Detector {
    Detector::new(
        DetectorConfig {
            backend,
            ..Default::default()
        },
        cache,
    )
    .unwrap()
}

#[test]
fn detector_raw_output_matches_python_onnxruntime() {
    let Some(cache) = fetched("detector_raw_output_matches_python_onnxruntime") else {
        return;
    };
    let reference = read_f32(cache.reference().join("detector_astronaut.f32"));
    let input = astronaut_detector_input(&astronaut(&cache));
    for backend in backends() {
        let mut det = default_detector(backend, &cache);
        let out = det.run_raw(&input).unwrap();
        assert_eq!(out.shape, vec![1, 6, 8400]);
        let err = max_rel_err(&out.data, &reference);
        let tol = if backend == tagalong_vision::BackendKind::Ort {
            RAW_TOLERANCE_ORT
        } else {
            RAW_TOLERANCE_TRACT
        };
        eprintln!("{backend:?}: max relative error against Python ONNX Runtime {err:.2e} (tolerance {tol:.0e})");
        assert!(err <= tol, "{backend:?}: {err}");
    }
}

/// `spin_wait` only changes how idle ONNX Runtime threads wait (a latency knob for shared
/// cores, docs/vision.md), never the numbers.
#[test]
fn spin_waiting_does_not_change_the_output() {
    let Some(cache) = fetched("spin_waiting_does_not_change_the_output") else {
        return;
    };
    let input = astronaut_detector_input(&astronaut(&cache));
    let outputs: Vec<Tensor> = [false, true]
        .into_iter()
        .map(|spin_wait| {
            let config = DetectorConfig {
                spin_wait,
                ..Default::default()
            };
            Detector::new(config, &cache)
                .unwrap()
                .run_raw(&input)
                .unwrap()
        })
        .collect();
    assert_eq!(outputs[0].shape, outputs[1].shape);
    let err = max_rel_err(&outputs[0].data, &outputs[1].data);
    assert!(err <= RAW_TOLERANCE_ORT, "spin on vs off: {err}");
}

#[test]
fn detector_finds_the_people_in_real_photos() {
    let Some(cache) = fetched("detector_finds_the_people_in_real_photos") else {
        return;
    };
    // astronaut: Eileen Collins; bus.jpg: 4 people standing by a bus (one cut by the frame
    // edge); zidane.jpg: two men.
    let expected = [("astronaut.png", 1usize), ("bus.jpg", 3), ("zidane.jpg", 2)];
    for backend in backends() {
        let mut det = default_detector(backend, &cache);
        for (name, at_least) in expected {
            let img = image::open(cache.assets().join(name)).unwrap().to_rgb8();
            let people = det.detect(&img).unwrap();
            eprintln!(
                "{backend:?} {name}: {:?}",
                people
                    .iter()
                    .map(|p| (p.class_name.as_str(), p.score))
                    .collect::<Vec<_>>()
            );
            assert!(
                people.len() >= at_least,
                "{backend:?} {name}: {} people",
                people.len()
            );
            assert!(
                people.len() <= at_least + 3,
                "{backend:?} {name}: {} people",
                people.len()
            );
            for p in &people {
                assert_eq!(p.label, "person");
                assert!(p.bbox.x_min >= 0.0 && p.bbox.x_max <= img.width() as f64);
                assert!(p.bbox.y_min >= 0.0 && p.bbox.y_max <= img.height() as f64);
            }
            // the confident boxes are people-sized, not specks
            let confident: Vec<_> = people.iter().filter(|p| p.score >= 0.4).collect();
            assert!(
                confident.len() >= at_least.min(2),
                "{backend:?} {name}: {} confident",
                confident.len()
            );
            for p in confident {
                assert!(
                    p.bbox.area() > 0.01 * (img.width() * img.height()) as f64,
                    "{name}: {:?}",
                    p.bbox
                );
            }
        }
    }
}

/// The faster builds made at fetch time (smaller inputs, int8) are the same detector: on the
/// real photos each finds the people the float32 640 model finds, with boxes that overlap.
/// (How closely, frame by frame on the video, is measured in docs/vision.md.)
#[test]
fn the_detectors_faster_builds_find_the_same_people() {
    let Some(cache) = fetched("the_detectors_faster_builds_find_the_same_people") else {
        return;
    };
    let mut reference = Detector::new(DetectorConfig::default(), &cache).unwrap();
    for (size, precision) in [
        (480, Precision::Float32),
        (416, Precision::Float32),
        (640, Precision::Int8),
        (416, Precision::Int8),
    ] {
        let config = DetectorConfig {
            input_size: size,
            precision,
            ..Default::default()
        };
        let mut det = Detector::new(config, &cache).unwrap();
        assert_eq!(det.input_size(), (size, size));
        for name in ["bus.jpg", "zidane.jpg", "astronaut.png"] {
            let img = image::open(cache.assets().join(name)).unwrap().to_rgb8();
            let want: Vec<_> = reference
                .detect(&img)
                .unwrap()
                .into_iter()
                .filter(|p| p.score >= 0.5)
                .collect();
            let got = det.detect(&img).unwrap();
            for w in &want {
                let best = got.iter().map(|g| g.bbox.iou(&w.bbox)).fold(0.0, f64::max);
                eprintln!("{size} {precision:?} {name}: best IoU {best:.3}");
                assert!(
                    best >= 0.6,
                    "{size} {precision:?} {name}: a confident person ({:?}) is missing (best IoU {best:.3})",
                    w.bbox
                );
            }
        }
    }
}

/// The camera thread gives the same boxes and embeddings as calling the networks directly.
#[test]
fn the_camera_thread_gives_what_the_networks_give() {
    let Some(cache) = fetched("the_camera_thread_gives_what_the_networks_give") else {
        return;
    };
    let imgs: Vec<RgbImage> = ["bus.jpg", "zidane.jpg"]
        .iter()
        .map(|n| image::open(cache.assets().join(n)).unwrap().to_rgb8())
        .collect();
    let mut det = Detector::new(DetectorConfig::default(), &cache).unwrap();
    let mut emb = Embedder::new(EmbedderConfig::default(), &cache).unwrap();
    let direct: Vec<_> = imgs
        .iter()
        .map(|img| {
            let people = det.detect(img).unwrap();
            let boxes: Vec<_> = people.iter().map(|p| p.bbox).collect();
            (people, emb.embed(img, &boxes).unwrap())
        })
        .collect();
    let worker = CameraWorker::spawn(
        Networks {
            detector: det,
            embedder: Some(emb),
        },
        1,
        Backpressure::Block,
    );
    for (k, img) in imgs.iter().enumerate() {
        worker.submit(CameraJob {
            seq: k as u64,
            stamp: tagalong_core::Stamp(k as f64),
            image: img.clone(),
        });
    }
    worker.close();
    let outs: Vec<_> = std::iter::from_fn(|| worker.next())
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(outs.len(), 2);
    for (out, (people, embeddings)) in outs.iter().zip(&direct) {
        assert_eq!(&out.people, people);
        assert_eq!(&out.embeddings, embeddings);
    }
}

#[test]
fn embedder_matches_python_onnxruntime() {
    let Some(cache) = fetched("embedder_matches_python_onnxruntime") else {
        return;
    };
    let reference = read_f32(cache.reference().join("embedder_astronaut_crop.f32"));
    let img = astronaut(&cache);
    // rows 40..168, cols 200..264, as reference_outputs.py crops it
    let mut t = Tensor::zeros(vec![1, 3, 128, 64]);
    for y in 0..128u32 {
        for x in 0..64u32 {
            let p = img.get_pixel(200 + x, 40 + y).0;
            for c in 0..3 {
                t.data[c * 128 * 64 + (y * 64 + x) as usize] =
                    (p[c] as f32 / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
            }
        }
    }
    for backend in backends() {
        let config = EmbedderConfig {
            backend,
            input_width: 64,
            input_height: 128,
            ..Default::default()
        };
        let mut emb = Embedder::new(config, &cache).unwrap();
        let out = emb.run_raw(&t).unwrap();
        assert_eq!(out.shape, vec![1, 1280]);
        let err = max_rel_err(&out.data, &reference);
        eprintln!("{backend:?}: embedder max relative error {err:.2e}");
        assert!(err <= 1e-4, "{backend:?}: {err}");
    }
}

/// Frames `k` and `k + 2` of vtest.avi for a few `k`, with their detections.
fn vtest_frame_pairs(
    cache: &tagalong_vision::ModelCache,
    ks: &[usize],
) -> Vec<[(RgbImage, Vec<PixelBox>); 2]> {
    let mut video = VideoFrames::open(&cache.assets().join("vtest.avi")).unwrap();
    let mut det = Detector::new(DetectorConfig::default(), cache).unwrap();
    let last = ks.iter().max().unwrap() + 2;
    let mut out = Vec::new();
    let mut first = None;
    for i in 0..=last {
        let f = video.next_frame().unwrap().unwrap();
        if ks.contains(&i) || (i >= 2 && ks.contains(&(i - 2))) {
            let boxes: Vec<_> = det
                .detect(&f)
                .unwrap()
                .into_iter()
                .map(|d| d.bbox)
                .collect();
            match first.take() {
                None => first = Some((f, boxes)),
                Some(a) => out.push([a, (f, boxes)]),
            }
        }
    }
    out
}

#[test]
fn embedder_scores_same_person_higher_than_different_people() {
    let Some(cache) = fetched("embedder_scores_same_person_higher_than_different_people") else {
        return;
    };
    let pairs = vtest_frame_pairs(&cache, &[100, 300, 500]);
    let mut emb = Embedder::new(EmbedderConfig::default(), &cache).unwrap();
    let (mut same, mut diff) = (Vec::new(), Vec::new());
    for [(fa, da), (fb, db)] in &pairs {
        let ea = emb.embed(fa, da).unwrap();
        let eb = emb.embed(fb, db).unwrap();
        for (i, a) in da.iter().enumerate() {
            for (j, b) in db.iter().enumerate() {
                let (Some(x), Some(y)) = (&ea[i], &eb[j]) else {
                    continue;
                };
                let iou = a.iou(b);
                if iou > 0.5 {
                    same.push(cosine(x, y));
                } else if iou == 0.0 {
                    diff.push(cosine(x, y));
                }
            }
        }
    }
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    eprintln!(
        "same person: {} pairs, mean cos {:.3}; different: {} pairs, mean cos {:.3}",
        same.len(),
        mean(&same),
        diff.len(),
        mean(&diff)
    );
    assert!(same.len() >= 3 && diff.len() >= 3);
    assert!(mean(&same) > mean(&diff) + 0.05);
    let min_same = same.iter().copied().fold(f32::INFINITY, f32::min);
    let mut d = diff.clone();
    d.sort_by(f32::total_cmp);
    assert!(
        min_same > d[d.len() / 2],
        "every same-person pair beats the median different pair"
    );
}

#[test]
fn bad_model_files_give_clear_errors() {
    let Some(cache) = fetched("bad_model_files_give_clear_errors") else {
        return;
    };
    let dir = temp_dir("bad-models");
    let truncated = dir.join("truncated.onnx");
    let bytes = std::fs::read(cache.detector()).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    let garbage = dir.join("garbage.onnx");
    std::fs::write(&garbage, b"this is not a protobuf").unwrap();
    for backend in backends() {
        let open = |p: std::path::PathBuf| {
            Detector::new(
                DetectorConfig {
                    backend,
                    model: Some(p),
                    ..Default::default()
                },
                &cache,
            )
        };
        let e = open(dir.join("missing.onnx")).err().unwrap();
        assert!(matches!(e, VisionError::ModelMissing { .. }), "{e}");
        assert!(e.to_string().contains("models fetch"));
        for p in [&truncated, &garbage] {
            let e = open(p.clone()).err().unwrap();
            assert!(
                matches!(e, VisionError::ModelLoad { .. }),
                "{backend:?} {}: {e}",
                p.display()
            );
        }
        // The embedder is a valid model with the wrong output for a detector.
        let e = open(cache.embedder()).err().unwrap();
        assert!(
            matches!(e, VisionError::BadOutputShape { .. }),
            "{backend:?}: {e}"
        );
        eprintln!("{backend:?}: {e}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn missing_default_model_is_a_typed_error() {
    // No fetched models needed: a cache pointing nowhere.
    let cache = tagalong_vision::ModelCache {
        root: temp_dir("no-cache"),
    };
    let e = Detector::new(DetectorConfig::default(), &cache)
        .err()
        .unwrap();
    assert!(matches!(e, VisionError::ModelMissing { .. }), "{e}");
}
