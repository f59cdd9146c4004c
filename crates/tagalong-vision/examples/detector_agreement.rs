//! How far the fetched detector's faster builds (smaller inputs, int8) agree with the float32
//! 640 model on real video frames, and what each costs, measured back to back on the same
//! frames (docs/vision.md, "Faster detector builds").
//!
//! For every k-th frame: each build's boxes are matched greedily (best IoU first) to the
//! reference's; a reference box counts as kept when its match has IoU ≥ 0.9. Network time
//! is the median over the frames, each build run right after the reference on the same frame.
//!
//! `cargo run --release -p tagalong-vision --example detector_agreement -- VIDEO [EVERY]`
//! (default every 5th frame; needs `tagalong models fetch` and its detector builds).

use std::time::Instant;

use tagalong_vision::frames::VideoFrames;
use tagalong_vision::{Detector, DetectorConfig, ModelCache, Precision};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let video = args
        .first()
        .ok_or("usage: detector_agreement VIDEO [EVERY]")?;
    let every: usize = args.get(1).map_or(Ok(5), |s| s.parse())?;
    let cache = ModelCache::from_env();
    let build = |size: u32, precision: Precision| -> Result<Detector, Box<dyn std::error::Error>> {
        let config = DetectorConfig {
            input_size: size,
            precision,
            ..DetectorConfig::default()
        };
        Ok(Detector::new(config, &cache)?)
    };
    let mut reference = build(640, Precision::Float32)?;
    let mut candidates = Vec::new();
    for (size, precision) in [
        (640, Precision::Int8),
        (480, Precision::Float32),
        (416, Precision::Float32),
        (416, Precision::Int8),
    ] {
        match build(size, precision) {
            Ok(d) => candidates.push((format!("{size} {precision:?}"), d, Stats::default())),
            Err(e) => eprintln!("skipping {size} {precision:?}: {e}"),
        }
    }
    let mut frames = VideoFrames::open(std::path::Path::new(video))?;
    let (mut k, mut reference_ms) = (0usize, Vec::new());
    while let Some(img) = frames.next_frame()? {
        k += 1;
        if (k - 1) % every != 0 {
            continue;
        }
        let t = Instant::now();
        let want = reference.detect(&img)?;
        reference_ms.push(t.elapsed().as_secs_f64() * 1e3);
        for (_, d, stats) in &mut candidates {
            let t = Instant::now();
            let got = d.detect(&img)?;
            stats.ms.push(t.elapsed().as_secs_f64() * 1e3);
            stats.add(&want, &got);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let r = median(&mut reference_ms);
    println!(
        "{} frames (every {every}th of {k}); reference 640 Float32: {:.0} ms median network+decode",
        reference_ms.len(),
        r
    );
    println!("| build | ms (median) | × reference | reference boxes kept (IoU ≥ 0.9) | IoU ≥ 0.7 | boxes only in the build |");
    println!("|---|---|---|---|---|---|");
    for (name, _, s) in &mut candidates {
        let m = median(&mut s.ms);
        println!(
            "| {name} | {m:.0} | {:.2} | {}/{} = {:.1} % | {:.1} % | {} |",
            m / r,
            s.kept_90,
            s.reference,
            100.0 * s.kept_90 as f64 / s.reference.max(1) as f64,
            100.0 * s.kept_70 as f64 / s.reference.max(1) as f64,
            s.extra
        );
    }
    Ok(())
}

#[derive(Default)]
struct Stats {
    ms: Vec<f64>,
    reference: usize,
    kept_90: usize,
    kept_70: usize,
    extra: usize,
}

impl Stats {
    fn add(
        &mut self,
        want: &[tagalong_vision::PersonDetection],
        got: &[tagalong_vision::PersonDetection],
    ) {
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, w) in want.iter().enumerate() {
            for (j, g) in got.iter().enumerate() {
                let iou = w.bbox.iou(&g.bbox);
                if iou > 0.0 {
                    pairs.push((iou, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
        let (mut used_w, mut used_g) = (vec![false; want.len()], vec![false; got.len()]);
        for (iou, i, j) in pairs {
            if used_w[i] || used_g[j] || iou < 0.5 {
                continue;
            }
            used_w[i] = true;
            used_g[j] = true;
            self.kept_70 += usize::from(iou >= 0.7);
            self.kept_90 += usize::from(iou >= 0.9);
        }
        self.reference += want.len();
        self.extra += used_g.iter().filter(|u| !**u).count();
    }
}
