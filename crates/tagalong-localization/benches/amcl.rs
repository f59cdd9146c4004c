//! Hot paths of the localisation stack: one AMCL filter update (motion, 60-beam likelihood
//! field over 2000 particles, clustering, KLD resampling, and the scan-matching refinement,
//! with and without it), the refinement alone, and one odometry-EKF cycle.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use tagalong_core::{Point2, Pose2};
use tagalong_localization::{
    Amcl, AmclConfig, OdomEkf, OdomEkfConfig, ScanMatchConfig, ScanMatcher,
};

fn amcl_update(c: &mut Criterion) {
    amcl_update_with(c, true, "amcl_update_2000_particles_60_beams");
    amcl_update_with(
        c,
        false,
        "amcl_update_2000_particles_60_beams_no_refinement",
    );
}

fn amcl_update_with(c: &mut Criterion, refine: bool, name: &str) {
    let grid = common::building();
    // KLD floor raised to the ceiling so that every benched update runs at 2000 particles.
    let mut cfg = AmclConfig {
        min_particles: 2000,
        ..AmclConfig::default()
    };
    cfg.refine.enabled = refine;
    assert_eq!((cfg.max_particles, cfg.max_beams), (2000, 60));
    let start = Pose2::new(3.0, 5.0, 0.1);
    let step = Pose2::new(0.3, 0.0, 0.0);
    let mut world = ChaCha8Rng::seed_from_u64(1);
    let lidar = common::Lidar::default();
    // The robot shuttles between two poses 0.3 m apart, so each call is a full update.
    let scans = [
        lidar.scan(&grid, start, &[], 0.0, &mut world),
        lidar.scan(&grid, start * step, &[], 0.0, &mut world),
    ];
    let odoms = [Pose2::IDENTITY, step];
    let mut amcl = Amcl::new(cfg, &grid);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    amcl.init_pose(start, [0.05, 0.05, 0.02], &mut rng);
    amcl.update(odoms[0], &scans[0], &mut rng);
    let mut i = 0usize;
    c.bench_function(name, |b| {
        b.iter(|| {
            i += 1;
            let before = amcl.sensor_updates();
            let e = amcl.update(odoms[i % 2], &scans[i % 2], &mut rng);
            debug_assert_eq!(amcl.sensor_updates(), before + 1);
            black_box(e)
        })
    });
    assert_eq!(amcl.particles().len(), 2000);
}

fn scan_match_refine(c: &mut Criterion) {
    let grid = common::building();
    let cfg = ScanMatchConfig::default();
    let matcher = ScanMatcher::new(cfg, &grid);
    let truth = Pose2::new(3.0, 5.0, 0.1);
    let mut world = ChaCha8Rng::seed_from_u64(3);
    let scan = common::Lidar::default().scan(&grid, truth, &[], 0.0, &mut world);
    let all: Vec<Point2> = scan.points().map(|(_, p)| p).collect();
    let ends: Vec<Point2> = (0..cfg.max_points)
        .map(|j| all[j * (all.len() - 1) / (cfg.max_points - 1)])
        .collect();
    let init = truth * Pose2::new(0.08, -0.05, 0.02);
    c.bench_function("scan_match_refine_240_points", |b| {
        b.iter(|| black_box(matcher.refine(black_box(init), &ends).unwrap()))
    });
}

fn odom_ekf_cycle(c: &mut Criterion) {
    let ekf = OdomEkf::new(OdomEkfConfig::default());
    let b0 = ekf.initial_belief(Pose2::IDENTITY);
    c.bench_function("odom_ekf_predict_wheel_imu", |b| {
        b.iter(|| {
            let p = ekf.predict(black_box(&b0), 0.01);
            let w = ekf.update_wheel(&p, black_box(0.5), 0.1).unwrap();
            black_box(ekf.update_imu(&w, black_box(0.1)).unwrap())
        })
    });
}

criterion_group!(benches, amcl_update, scan_match_refine, odom_ekf_cycle);
criterion_main!(benches);
