//! Hostile inputs (issue 16): absurd finite velocities, 10⁶ s time jumps and the huge poses
//! they integrate to must neither panic nor poison the odometry covariance or AMCL.

mod common;

use common::*;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagalong_core::{ImuSample, Pose2, Stamp, WheelOdometry};
use tagalong_localization::{Amcl, AmclConfig, OdomEkf, OdomEkfConfig, OdomFusion};

fn velocity() -> impl Strategy<Value = f64> {
    prop_oneof![
        -3.0..3.0f64,
        Just(1e300),
        Just(-1e300),
        Just(f64::MAX),
        Just(1e6),
        Just(f64::NAN),
    ]
}

fn time_step() -> impl Strategy<Value = f64> {
    prop_oneof![0.0..0.1f64, Just(1e6), Just(-5.0), Just(1e9)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn absurd_velocities_and_time_jumps_keep_odometry_and_amcl_sane(
        msgs in proptest::collection::vec((any::<bool>(), time_step(), velocity(), velocity()), 1..40),
        huge in prop_oneof![Just(0.0), Just(1e12), Just(-1e15), Just(1e300)],
    ) {
        let grid = plain_corridor();
        let cfg = AmclConfig {
            max_particles: 300,
            min_particles: 100,
            ..AmclConfig::default()
        };
        let mut amcl = Amcl::new(cfg, &grid);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut world = ChaCha8Rng::seed_from_u64(2);
        amcl.init_pose(Pose2::new(30.0, 1.0, 0.0), [0.01, 0.01, 0.001], &mut rng);
        let scan = Lidar::default().scan(&grid, Pose2::new(30.0, 1.0, 0.0), &[], 0.0, &mut world);
        let mut f = OdomFusion::new(OdomEkf::new(OdomEkfConfig::default()));
        let mut t = 0.0;
        for (wheel, dt, a, b) in msgs {
            t += dt;
            let stamp = Stamp(t);
            let _ = if wheel {
                f.push_wheel(&WheelOdometry { stamp, odom_from_base: Pose2::IDENTITY, v: a, omega: b })
            } else {
                f.push_imu(&ImuSample { stamp, yaw_rate: a, accel_x: b })
            };
            let p = f.belief().cov;
            prop_assert!(p.iter().all(|v| v.is_finite()), "covariance {p}");
            prop_assert!((0..5).all(|i| p[(i, i)] >= 0.0));
            prop_assert!(f.odom_from_base().is_finite());
            // AMCL sees the (possibly enormous) odometry, and a pose shifted by `huge`.
            let odom = f.odom_from_base() * Pose2::new(huge, -huge, 0.0);
            let est = amcl.update(odom, &scan, &mut rng);
            prop_assert!(est.particles > 0);
            let w: f64 = amcl.particles().iter().map(|p| p.weight).sum();
            prop_assert!((w - 1.0).abs() < 1e-6, "weights sum to {w}");
        }
    }
}

/// A clock jump far beyond any real gap (found by the `stack_inputs` fuzz target: 0 s, then
/// 1e300 s): the prediction spans at most `MAX_PREDICT_GAP_S`, so the covariance stays finite.
#[test]
fn an_absurd_clock_jump_keeps_the_odometry_covariance_finite() {
    let mut f = OdomFusion::new(OdomEkf::new(OdomEkfConfig::default()));
    for (t, v) in [(0.0, 0.3), (1e300, 0.3), (f64::MAX, -0.2)] {
        f.push_wheel(&WheelOdometry {
            stamp: Stamp(t),
            odom_from_base: Pose2::IDENTITY,
            v,
            omega: 0.1,
        })
        .expect("a finite, newer stamp is fused");
        f.push_imu(&ImuSample {
            stamp: Stamp(t),
            yaw_rate: 0.1,
            accel_x: 0.0,
        })
        .expect("imu at the same stamp");
        assert!(f.belief().cov.iter().all(|x| x.is_finite()), "t = {t}");
        assert!(f.odom_from_base().is_finite(), "t = {t}");
    }
}
