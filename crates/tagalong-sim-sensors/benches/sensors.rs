//! One 720-beam scan and one camera capture in a `paper`-like T junction with 11 people
//! (the simulator needs ≥ 200× real time, so a scan must cost well under 0.5 ms).

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagalong_core::{Point2, Stamp};
use tagalong_sim_sensors::{
    visible_fraction, CameraConfig, CameraSim, ImuConfig, ImuSim, LidarConfig, LidarSim,
    OdometryConfig, WheelOdometer,
};

fn sensors(c: &mut Criterion) {
    let grid = t_junction();
    let people = crowd_of_eleven();
    let robot = robot_at(8.0, 1.75, 0.05);
    let lidar = LidarSim::new(LidarConfig::default(), &grid);
    let camera = CameraSim::new(CameraConfig::default(), &grid);
    let mut rng = ChaCha8Rng::seed_from_u64(1);

    c.bench_function("lidar_scan_720_beams_11_people", |b| {
        b.iter(|| black_box(lidar.scan(Stamp(0.0), &robot, &people, &mut rng)))
    });
    // Baseline: the same walls by a plain Amanatides–Woo raycast per beam (no people).
    c.bench_function("lidar_walls_plain_raycast_720_beams", |b| {
        let from = Point2::new(8.0, 1.75);
        b.iter(|| {
            let mut acc = 0.0;
            for i in 0..720 {
                let a = 0.05 - std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 720.0;
                acc += grid.raycast(from, a, 30.0).unwrap_or(0.0);
            }
            black_box(acc)
        })
    });
    c.bench_function("camera_capture_11_people", |b| {
        b.iter(|| black_box(camera.capture(Stamp(0.0), &robot, &people, &mut rng)))
    });
    c.bench_function("visible_fraction_one_person_in_crowd", |b| {
        let cam = CameraConfig::default().intrinsics;
        b.iter(|| black_box(visible_fraction(&cam, &grid, &robot, &people, 5)))
    });
    let mut odo = WheelOdometer::new(OdometryConfig::default(), &mut rng);
    let mut imu = ImuSim::new(ImuConfig::default(), &mut rng);
    c.bench_function("odometry_and_imu_sample", |b| {
        b.iter(|| {
            let o = odo.measure(Stamp(0.0), &robot, 0.02, &mut rng);
            let i = imu.measure(Stamp(0.0), &robot, 0.01, &mut rng);
            black_box((o, i))
        })
    });
}

criterion_group!(benches, sensors);
criterion_main!(benches);
