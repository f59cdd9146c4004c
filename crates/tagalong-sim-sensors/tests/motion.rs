//! Wheel odometry and IMU.

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagalong_core::{Pose2, Stamp, Twist};
use tagalong_sim_sensors::{ImuConfig, ImuSim, OdometryConfig, RobotTruth, WheelOdometer};

fn moving(v: f64, omega: f64) -> RobotTruth {
    RobotTruth {
        map_from_base: Pose2::IDENTITY,
        twist: Twist::new(v, omega),
    }
}

/// Drives straight at 0.4 m/s for `distance` m at 50 Hz; returns the odometry's position error.
fn straight_run_error(distance: f64, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut odo = WheelOdometer::new(OdometryConfig::default(), &mut rng);
    let dt = 0.02;
    let steps = (distance / (0.4 * dt)).round() as usize;
    let mut last = None;
    for k in 0..steps {
        last = Some(odo.measure(Stamp(k as f64 * dt), &moving(0.4, 0.0), dt, &mut rng));
    }
    let p = last.unwrap().odom_from_base;
    (p.x - distance).hypot(p.y)
}

#[test]
fn odometry_drift_grows_with_distance() {
    let rms = |d: f64| {
        let e2: f64 = (0..40)
            .map(|s| straight_run_error(d, s).powi(2))
            .sum::<f64>()
            / 40.0;
        e2.sqrt()
    };
    let (e5, e20) = (rms(5.0), rms(20.0));
    println!("rms position error: 5 m → {e5:.4} m, 20 m → {e20:.4} m");
    // Scale error ∝ distance, heading error ∝ distance ⇒ lateral ∝ distance².
    assert!(e20 > 3.0 * e5, "5 m {e5}, 20 m {e20}");
    // About 1 % of the distance travelled at 5 m.
    assert!(e5 > 0.02 && e5 < 0.15, "{e5}");
}

#[test]
fn still_robot_odometry_stays_at_the_origin() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut odo = WheelOdometer::new(OdometryConfig::default(), &mut rng);
    for k in 0..500 {
        let m = odo.measure(Stamp(k as f64 * 0.02), &moving(0.0, 0.0), 0.02, &mut rng);
        assert_eq!(m.odom_from_base, Pose2::IDENTITY);
        assert_eq!((m.v, m.omega), (0.0, 0.0));
    }
}

#[test]
fn perfect_wheels_integrate_a_circle_exactly() {
    let cfg = OdometryConfig {
        scale_error_std: 0.0,
        track_width_error_std: 0.0,
        slip_noise_std: 0.0,
        wheel_mismatch_std: 0.0,
        ..OdometryConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut odo = WheelOdometer::new(cfg, &mut rng);
    let omega = 0.5;
    let steps = 1000;
    let dt = std::f64::consts::TAU / omega / steps as f64;
    let mut m = None;
    for k in 0..steps {
        m = Some(odo.measure(Stamp(k as f64 * dt), &moving(0.3, omega), dt, &mut rng));
    }
    let m = m.unwrap();
    assert!(
        m.odom_from_base.x.abs() < 1e-9 && m.odom_from_base.y.abs() < 1e-9,
        "{:?}",
        m
    );
    assert!((m.v - 0.3).abs() < 1e-12 && (m.omega - omega).abs() < 1e-12);
}

#[test]
fn imu_bias_is_visible_in_a_still_robots_mean_yaw_rate() {
    let cfg = ImuConfig {
        bias_std: 0.01,
        ..ImuConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut imu = ImuSim::new(cfg.clone(), &mut rng);
    let bias0 = imu.gyro_bias();
    let n = 2000;
    let mean = (0..n)
        .map(|k| {
            imu.measure(Stamp(k as f64 * 0.01), &moving(0.0, 0.0), 0.01, &mut rng)
                .yaw_rate
        })
        .sum::<f64>()
        / n as f64;
    // White noise averages to 0.003/√2000 ≈ 7e-5; the walk moves the bias ≈ 1e-4·√20 ≈ 4.5e-4.
    println!("bias {bias0:.5} mean yaw rate {mean:.5}");
    assert!((mean - bias0).abs() < 1e-3, "mean {mean} bias {bias0}");
    assert!(bias0.abs() > 1e-3, "this seed's bias is visible");
    assert!((imu.gyro_bias() - bias0).abs() > 0.0, "the bias walks");
}

#[test]
fn imu_reads_the_true_yaw_rate_and_acceleration_plus_noise() {
    let cfg = ImuConfig {
        bias_std: 0.0,
        bias_walk: 0.0,
        ..ImuConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut imu = ImuSim::new(cfg, &mut rng);
    let dt = 0.01;
    let (mut sw, mut sa) = (0.0, 0.0);
    let n = 1000;
    for k in 0..n {
        // Accelerating at 0.5 m/s² while turning at 0.8 rad/s.
        let s = imu.measure(
            Stamp(k as f64 * dt),
            &moving(0.5 * k as f64 * dt, 0.8),
            dt,
            &mut rng,
        );
        sw += s.yaw_rate;
        if k > 0 {
            sa += s.accel_x;
        }
    }
    assert!((sw / n as f64 - 0.8).abs() < 5e-4);
    assert!((sa / (n - 1) as f64 - 0.5).abs() < 0.01);
}

#[test]
fn same_seed_gives_the_same_odometry_and_imu() {
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut odo = WheelOdometer::new(OdometryConfig::default(), &mut rng);
        let mut imu = ImuSim::new(ImuConfig::default(), &mut rng);
        (0..100)
            .map(|k| {
                let r = moving(0.4, 0.3);
                (
                    odo.measure(Stamp(k as f64), &r, 0.02, &mut rng),
                    imu.measure(Stamp(k as f64), &r, 0.01, &mut rng),
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(7), run(7));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn hostile_inputs_never_panic_and_stay_finite(
        v in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), -2.0..2.0f64],
        w in prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), -3.0..3.0f64],
        dt in prop_oneof![Just(f64::NAN), Just(-0.5), Just(0.0), Just(f64::INFINITY), 0.0..1.0f64],
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut odo = WheelOdometer::new(OdometryConfig::default(), &mut rng);
        let mut imu = ImuSim::new(ImuConfig::default(), &mut rng);
        for k in 0..5 {
            let r = moving(v, w);
            let o = odo.measure(Stamp(k as f64), &r, dt, &mut rng);
            let s = imu.measure(Stamp(k as f64), &r, dt, &mut rng);
            prop_assert!(o.odom_from_base.is_finite() && o.v.is_finite() && o.omega.is_finite());
            prop_assert!(s.yaw_rate.is_finite() && s.accel_x.is_finite());
        }
    }
}
