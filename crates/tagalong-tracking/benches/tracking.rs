//! Hot paths of tracking: one full perception step (11 people, 720-beam scan) and the
//! DeepSORT association of 100 tracks × 100 detections.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use tagalong_core::{Detection, Pose2, Stamp};
use tagalong_tracking::assignment::{
    assign_gated, assign_gated_kuhn_munkres, assign_gated_lapjv, CostMatrix,
};
use tagalong_tracking::deepsort::synthetic::{appearances, observe, SplitMix};
use tagalong_tracking::deepsort::{DeepSort, DeepSortConfig};
use tagalong_tracking::perception::synthetic::World;
use tagalong_tracking::perception::{Perception, PerceptionConfig};

fn robot_at(t: f64) -> Pose2 {
    Pose2::new(0.3 * t, 0.0, 0.0)
}

fn perception_step(c: &mut Criterion) {
    let mut w = World::corridor(11, 42);
    let mut p = Perception::new(PerceptionConfig::default());
    // Warm up 2 s so every track is confirmed and every EKF is running.
    for k in 0..160 {
        let t = k as f64 / 80.0;
        if k % 5 == 0 {
            let (f, _) = w.frame(t, robot_at(t), &[]);
            p.on_detections(&f, robot_at(t));
        }
        if k % 8 == 0 {
            let s = w.scan(t, robot_at(t), &[]);
            p.on_scan(&s, robot_at(t), &w.grid);
        }
    }
    let _ = p.tag_track(
        p.image_tracks()
            .iter()
            .find(|v| v.confirmed)
            .map(|v| v.id)
            .unwrap_or(1),
    );
    let t = 2.0;
    let (frame, _) = w.frame(t, robot_at(t), &[]);
    let scan = w.scan(t, robot_at(t), &[]);
    println!(
        "{} detections, {} image tracks, {} people",
        frame.detections.len(),
        p.image_tracks().len(),
        p.people().len()
    );
    c.bench_function("perception_step_11_people_720_beams", |b| {
        b.iter_batched(
            || p.clone(),
            |mut q| {
                q.on_detections(&frame, robot_at(t));
                q.on_scan(&scan, robot_at(t), &w.grid);
                q.predict_to(Stamp(t + 0.01));
                q
            },
            BatchSize::SmallInput,
        )
    });
}

fn dets_100(rng: &mut SplitMix, apps: &[Vec<f64>], k: usize) -> Vec<Detection> {
    (0..100)
        .map(|i| {
            let (col, row) = ((i % 20) as f64, (i / 20) as f64);
            let x = 10.0 + 62.0 * col + 2.0 * k as f64;
            let y = 20.0 + 130.0 * row;
            Detection {
                bbox: tagalong_core::PixelBox::from_tlwh(x, y, 40.0, 110.0),
                score: 0.9,
                class_id: 0,
                embedding: Some(observe(rng, &apps[i])),
            }
        })
        .collect()
}

fn association(c: &mut Criterion) {
    let mut rng = SplitMix(9);
    let apps = appearances(&mut rng, 100);
    let mut ds = DeepSort::new(DeepSortConfig::default());
    for k in 0..5 {
        ds.step(Stamp(k as f64 / 16.2), &dets_100(&mut rng, &apps, k));
    }
    assert_eq!(ds.tracks().iter().filter(|t| t.is_confirmed()).count(), 100);
    let dets = dets_100(&mut rng, &apps, 5);
    c.bench_function("deepsort_step_100_tracks_x_100_detections", |b| {
        b.iter_batched(
            || ds.clone(),
            |mut d| {
                d.step(Stamp(5.0 / 16.2), &dets);
                d
            },
            BatchSize::SmallInput,
        )
    });
    let mut s = SplitMix(1);
    let m = CostMatrix::from_fn(100, 100, |_, _| s.uniform());
    c.bench_function("assign_gated_100x100", |b| b.iter(|| assign_gated(&m, 0.5)));
    c.bench_function("assign_gated_lapjv_100x100", |b| {
        b.iter(|| assign_gated_lapjv(&m, 0.5))
    });
    c.bench_function("assign_gated_kuhn_munkres_100x100", |b| {
        b.iter(|| assign_gated_kuhn_munkres(&m, 0.5))
    });
}

criterion_group!(benches, perception_step, association);
criterion_main!(benches);
