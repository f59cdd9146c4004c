//! Which embedder input size keeps same-vs-different separation at what cost?
//! Pairs detections on vtest.avi frames `k` and `k + 2` by IoU (same person) and reports, per
//! input size, the mean cosine of same-person and different-person pairs, the fraction of
//! same pairs above every different pair of the same box, and the latency of 10 crops.
//! Usage: cargo run -p tagalong-vision --example embedder_sizes [--release]

use std::time::Instant;

use tagalong_vision::frames::VideoFrames;
use tagalong_vision::{cosine, Detector, DetectorConfig, Embedder, EmbedderConfig, ModelCache};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cache = ModelCache::from_env();
    let mut video = VideoFrames::open(&cache.assets().join("vtest.avi"))?;
    let mut frames = Vec::new();
    for i in 0..=702 {
        let f = video.next_frame()?.expect("vtest has 795 frames");
        if i % 100 == 0 || i % 100 == 2 {
            frames.push(f);
        }
    }
    let mut det = Detector::new(DetectorConfig::default(), &cache)?;
    let dets: Vec<Vec<_>> = frames
        .iter()
        .map(|f| {
            det.detect(f)
                .map(|d| d.into_iter().map(|p| p.bbox).collect())
        })
        .collect::<Result<_, _>>()?;
    println!("size      same_cos  diff_cos  gap    rank1   ms/10crops");
    for (w, h) in [
        (224u32, 224u32),
        (128, 256),
        (96, 192),
        (64, 128),
        (48, 96),
        (32, 64),
    ] {
        let mut emb = Embedder::new(
            EmbedderConfig {
                input_width: w,
                input_height: h,
                ..Default::default()
            },
            &cache,
        )?;
        let (mut same, mut diff, mut rank1, mut queries) = (vec![], vec![], 0, 0);
        for pair in 0..frames.len() / 2 {
            let (a, b) = (2 * pair, 2 * pair + 1);
            let ea = emb.embed(&frames[a], &dets[a])?;
            let eb = emb.embed(&frames[b], &dets[b])?;
            for (i, ba) in dets[a].iter().enumerate() {
                let Some(x) = &ea[i] else { continue };
                let mut best_same = None;
                let mut best_diff = f32::NEG_INFINITY;
                for (j, bb) in dets[b].iter().enumerate() {
                    let Some(y) = &eb[j] else { continue };
                    let c = cosine(x, y);
                    if ba.iou(bb) > 0.5 {
                        same.push(c);
                        best_same = Some(c);
                    } else if ba.iou(bb) == 0.0 {
                        diff.push(c);
                        best_diff = best_diff.max(c);
                    }
                }
                if let Some(s) = best_same {
                    queries += 1;
                    rank1 += usize::from(s > best_diff);
                }
            }
        }
        let boxes: Vec<_> = dets[0].iter().cycle().take(10).copied().collect();
        emb.embed(&frames[0], &boxes)?;
        let t0 = Instant::now();
        for _ in 0..3 {
            emb.embed(&frames[0], &boxes)?;
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / 3.0;
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len().max(1) as f32;
        println!(
            "{w:>3}x{h:<4}  {:.3}     {:.3}     {:.3}  {:>3}/{:<3} {ms:.1}",
            mean(&same),
            mean(&diff),
            mean(&same) - mean(&diff),
            rank1,
            queries
        );
    }
    Ok(())
}
