//! One 720-beam scan and one camera capture in a `paper`-like T junction with 11 people
//! (the simulator needs ≥ 200× real time, so a scan must cost well under 0.5 ms).

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{black_box, criterion_group, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagalong_core::{Point2, Stamp};
use tagalong_sim_sensors::{
    visible_fraction, CameraConfig, CameraSim, ImuConfig, ImuSim, LidarConfig, LidarSim,
    OdometryConfig, WheelOdometer,
};

/// Time this thread spent on a CPU, ns: the build machine is shared, so wall-clock time
/// overstates the cost by the load factor. `SENSORS_BENCH_WALL=1` measures wall time instead.
struct ThreadCpuTime;

fn thread_cpu_ns() -> u64 {
    cpu_time::ThreadTime::now().as_duration().as_nanos() as u64
}

impl Measurement for ThreadCpuTime {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, i: u64) -> u64 {
        thread_cpu_ns().saturating_sub(i)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuNsFormatter
    }
}

struct CpuNsFormatter;

impl ValueFormatter for CpuNsFormatter {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (div, unit) = if typical >= 1e6 {
            (1e6, "ms(cpu)")
        } else if typical >= 1e3 {
            (1e3, "µs(cpu)")
        } else {
            (1.0, "ns(cpu)")
        };
        values.iter_mut().for_each(|v| *v /= div);
        unit
    }
    fn scale_throughputs(&self, _t: f64, _th: &Throughput, values: &mut [f64]) -> &'static str {
        values.iter_mut().for_each(|v| *v = 0.0);
        "-"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns(cpu)"
    }
}

fn sensors<M: Measurement + 'static>(c: &mut Criterion<M>) {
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
    c.bench_function("visible_fraction_free_fn_one_person_in_crowd", |b| {
        let cam = CameraConfig::default().intrinsics;
        b.iter(|| black_box(visible_fraction(&cam, &grid, &robot, &people, 5)))
    });
    c.bench_function("visible_fraction_camera_sim_one_person_in_crowd", |b| {
        b.iter(|| black_box(camera.visible_fraction(&robot, &people, 5)))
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

fn cpu_time() -> Criterion<ThreadCpuTime> {
    Criterion::default().with_measurement(ThreadCpuTime)
}

criterion_group! {
    name = cpu;
    config = cpu_time();
    targets = sensors
}
criterion_group!(wall, sensors);

fn main() {
    if std::env::var_os("SENSORS_BENCH_WALL").is_some() {
        wall();
    } else {
        cpu();
    }
    Criterion::default().configure_from_args().final_summary();
}
