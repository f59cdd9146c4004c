//! Odometry EKF contract tests: wheel encoders at 50 Hz and a gyro at 100 Hz, simulated here
//! with their own (true) noise, separate from the filter's assumed noise.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use tagalong_core::{wrap_angle, ImuSample, Pose2, Stamp, WheelOdometry};
use tagalong_localization::{OdomEkf, OdomEkfConfig, OdomError, OdomFusion};

/// True body velocities `(v, ω)` at time `t`.
type Profile = fn(f64) -> (f64, f64);

struct Sensors {
    /// Added to the encoder yaw rate, rad/s.
    wheel_omega_bias: f64,
    /// Encoder noise (1σ) on v (m/s) and ω (rad/s).
    wheel_sigma: (f64, f64),
    /// Gyro noise (1σ), rad/s.
    imu_sigma: f64,
    use_imu: bool,
}

/// Run `seconds` of the profile through a fusion; returns (fused pose, true pose).
fn run(profile: Profile, seconds: f64, s: &Sensors, seed: u64) -> (OdomFusion, Pose2) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut fusion = OdomFusion::new(OdomEkf::new(OdomEkfConfig::default()));
    let mut truth = Pose2::IDENTITY;
    let dt = 0.01;
    let steps = (seconds / dt).round() as usize;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let (v, w) = profile(t);
        if k > 0 {
            let th = truth.theta + 0.5 * w * dt;
            truth = Pose2::new(
                truth.x + v * th.cos() * dt,
                truth.y + v * th.sin() * dt,
                wrap_angle(truth.theta + w * dt),
            );
        }
        let n = |rng: &mut ChaCha8Rng| rng.sample::<f64, _>(StandardNormal);
        if s.use_imu {
            let yaw_rate = w + s.imu_sigma * n(&mut rng);
            fusion
                .push_imu(&ImuSample {
                    stamp: Stamp(t),
                    yaw_rate,
                    accel_x: 0.0,
                })
                .unwrap();
        }
        if k % 2 == 0 {
            let m = WheelOdometry {
                stamp: Stamp(t),
                odom_from_base: Pose2::IDENTITY,
                v: v + s.wheel_sigma.0 * n(&mut rng),
                omega: w + s.wheel_omega_bias + s.wheel_sigma.1 * n(&mut rng),
            };
            fusion.push_wheel(&m).unwrap();
        }
    }
    (fusion, truth)
}

#[test]
fn stationary_robot_with_noisy_imu_stays_put() {
    let still: Profile = |_| (0.0, 0.0);
    let s = Sensors {
        wheel_omega_bias: 0.0,
        wheel_sigma: (0.0, 0.0),
        imu_sigma: 0.02,
        use_imu: true,
    };
    let (f, _) = run(still, 30.0, &s, 1);
    let p = f.odom_from_base();
    assert!(p.translation().norm() < 0.01, "drifted to {p:?}");
    assert!(
        p.theta.abs() < 1.5f64.to_radians(),
        "heading drifted {}°",
        p.theta.to_degrees()
    );
    assert!(f.belief().v().abs() < 0.01 && f.belief().omega().abs() < 0.02);
}

#[test]
fn straight_drive_integrates_to_the_right_distance() {
    // Ramp to 0.5 m/s over 1 s, cruise, 10 s in all: 4.75 m.
    let drive: Profile = |t| (0.5 * t.min(1.0), 0.0);
    let s = Sensors {
        wheel_omega_bias: 0.0,
        wheel_sigma: (0.01, 0.01),
        imu_sigma: 0.005,
        use_imu: true,
    };
    let (f, truth) = run(drive, 10.0, &s, 2);
    assert!((truth.x - 4.75).abs() < 0.01, "truth {}", truth.x);
    let p = f.odom_from_base();
    assert!((p.x - truth.x).abs() < 0.03, "x {} vs {}", p.x, truth.x);
    assert!(p.y.abs() < 0.03 && p.theta.abs() < 0.01, "{p:?}");
    assert!((f.belief().v() - 0.5).abs() < 0.02);
}

#[test]
fn imu_corrects_a_biased_wheel_yaw_rate() {
    // Wheel slip: the encoders report 0.05 rad/s of turning while the robot drives straight.
    let drive: Profile = |_| (0.5, 0.0);
    let fused = Sensors {
        wheel_omega_bias: 0.05,
        wheel_sigma: (0.01, 0.01),
        imu_sigma: 0.01,
        use_imu: true,
    };
    let wheel_only = Sensors {
        use_imu: false,
        ..fused
    };
    let (f, _) = run(drive, 20.0, &fused, 3);
    let (w, _) = run(drive, 20.0, &wheel_only, 3);
    let (err_fused, err_wheel) = (
        f.odom_from_base().theta.abs(),
        w.odom_from_base().theta.abs(),
    );
    assert!(err_wheel > 0.9, "wheel-only heading error {err_wheel} rad");
    assert!(
        err_fused < 0.1 * err_wheel,
        "fused {err_fused} rad vs wheel-only {err_wheel} rad"
    );
}

#[test]
fn out_of_order_backwards_and_nan_messages_are_ignored() {
    let mut f = OdomFusion::new(OdomEkf::new(OdomEkfConfig::default()));
    let wheel = |t: f64, v: f64| WheelOdometry {
        stamp: Stamp(t),
        odom_from_base: Pose2::IDENTITY,
        v,
        omega: 0.0,
    };
    f.push_wheel(&wheel(0.0, 0.5)).unwrap();
    f.push_wheel(&wheel(1.0, 0.5)).unwrap();
    let before = *f.belief();
    assert_eq!(
        f.push_wheel(&wheel(0.5, 3.0)),
        Err(OdomError::StaleStamp {
            stamp: 0.5,
            last: 1.0
        })
    );
    // Older than the newest by more than the reorder window (0.25 s): stale. (Within it a
    // message is fused in its place, see the unit tests of `OdomFusion`.)
    assert_eq!(
        f.push_imu(&ImuSample {
            stamp: Stamp(0.7),
            yaw_rate: 1.0,
            accel_x: 0.0
        }),
        Err(OdomError::StaleStamp {
            stamp: 0.7,
            last: 1.0
        })
    );
    assert_eq!(
        f.push_wheel(&wheel(1.1, f64::NAN)),
        Err(OdomError::NonFinite)
    );
    assert_eq!(
        f.push_wheel(&wheel(f64::NAN, 0.5)),
        Err(OdomError::NonFinite)
    );
    assert_eq!(
        f.push_imu(&ImuSample {
            stamp: Stamp(1.2),
            yaw_rate: f64::NAN,
            accel_x: 0.0
        }),
        Err(OdomError::NonFinite)
    );
    assert_eq!(
        *f.belief(),
        before,
        "rejected messages must leave the belief unchanged"
    );
    assert_eq!(f.stamp(), Some(Stamp(1.0)));
    // A later valid message is fused normally.
    f.push_wheel(&wheel(1.2, 0.5)).unwrap();
    assert!(f.odom_from_base().x > before.odom_from_base().x);
}

#[test]
fn pose_extrapolates_to_a_later_stamp_without_changing_the_filter() {
    let drive: Profile = |_| (0.5, 0.0);
    let s = Sensors {
        wheel_omega_bias: 0.0,
        wheel_sigma: (0.0, 0.0),
        imu_sigma: 0.0,
        use_imu: true,
    };
    let (f, _) = run(drive, 2.0, &s, 4);
    let now = f.odom_from_base();
    let later = f.odom_from_base_at(Stamp(2.1));
    assert!(
        (later.x - now.x - 0.05).abs() < 0.005,
        "{} vs {}",
        later.x,
        now.x
    );
    assert_eq!(
        f.odom_from_base_at(Stamp(1.0)),
        now,
        "past stamps give the last fused pose"
    );
    assert_eq!(f.odom_from_base(), now);
}
