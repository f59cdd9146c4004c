//! Contract: the fused estimate does not trail the robot. On a straight drive down a
//! corridor whose walls have door recesses (along-track position is observed only now and
//! then), with unbiased odometry noise, the mean signed error along the heading stays within
//! a few centimetres (issue 12: before, AMCL sat 0.10–0.28 m behind).

mod common;

use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use tagalong_core::{OccupancyGrid, OccupancyState, Pose2};
use tagalong_localization::{Amcl, AmclConfig};

/// A 40 m × 2 m corridor along x; 0.8 m wide, 0.4 m deep recesses in the upper wall every
/// 5 m.
fn corridor_with_doors() -> OccupancyGrid {
    let mut g = OccupancyGrid::new(
        840,
        80,
        RES,
        Pose2::new(-1.0, -1.0, 0.0),
        OccupancyState::Unknown,
    );
    fill(&mut g, -0.1, -0.1, 40.1, 2.5, OccupancyState::Occupied);
    fill(&mut g, 0.0, 0.0, 40.0, 2.0, OccupancyState::Free);
    let mut x = 2.5;
    while x < 39.0 {
        fill(&mut g, x, 2.0, x + 0.8, 2.4, OccupancyState::Free);
        x += 5.0;
    }
    g
}

/// Mean signed along-track and cross-track errors (m) over the sensor updates of one drive.
fn drive(cfg: AmclConfig, seed: u64) -> (f64, f64) {
    let grid = corridor_with_doors();
    let mut amcl = Amcl::new(cfg, &grid);
    let mut filter_rng = ChaCha8Rng::seed_from_u64(seed);
    let mut world = ChaCha8Rng::seed_from_u64(seed + 100);
    let lidar = Lidar::default();
    let mut truth = Pose2::new(1.5, 1.0, 0.0);
    let mut odom = Pose2::new(0.2, -0.3, 0.1);
    amcl.init_pose(truth, [0.0025, 0.0025, 0.0003], &mut filter_rng);
    let (dt, v) = (0.1, 0.5);
    let (mut along, mut cross, mut n) = (0.0, 0.0, 0usize);
    for k in 0..660 {
        // The corridor's centre line with a gentle weave.
        let w = 0.02 * (k as f64 * 0.05).cos();
        truth = integrate(truth, v, w, dt);
        // Wheel odometry with white noise only (no calibration error).
        let v_meas = v + 0.02 * world.sample::<f64, _>(StandardNormal);
        let w_meas = w + 0.01 * world.sample::<f64, _>(StandardNormal);
        odom = integrate(odom, v_meas, w_meas, dt);
        let scan = lidar.scan(&grid, truth, &[], k as f64 * dt, &mut world);
        let before = amcl.sensor_updates();
        let est = amcl.update(odom, &scan, &mut filter_rng).map_from_base;
        if amcl.sensor_updates() > before && k > 20 {
            let (s, c) = truth.theta.sin_cos();
            let (dx, dy) = (est.x - truth.x, est.y - truth.y);
            along += dx * c + dy * s;
            cross += -dx * s + dy * c;
            n += 1;
        }
    }
    assert!(n > 50, "only {n} updates");
    (along / n as f64, cross / n as f64)
}

#[test]
fn a_straight_drive_has_no_along_track_bias() {
    for seed in [1, 2, 3] {
        let (along, cross) = drive(AmclConfig::default(), seed);
        eprintln!("seed {seed}: along {along:+.4} m, cross {cross:+.4} m");
        assert!(
            along.abs() < 0.02,
            "seed {seed}: mean along-track error {along} m"
        );
        assert!(
            cross.abs() < 0.02,
            "seed {seed}: mean cross-track error {cross} m"
        );
    }
}

/// Why the particle filter alone trails (and why the refinement is on by default): each
/// update's rotation noise leaves the cloud's headings spread by ≈ 0.1 rad with Nav2's
/// default alphas (the `1 + Σ pz³` likelihood prunes them weakly), and a particle moving
/// `d` along a heading off by `ε` advances only `d·cos ε` along the corridor. With motion
/// noise matched to a gyro-fused odometry (alphas 0.02) the shortfall all but vanishes.
#[test]
fn without_the_refinement_the_trailing_comes_from_the_motion_noise() {
    let mut nav2 = AmclConfig::default();
    nav2.refine.enabled = false;
    let mut matched = nav2;
    (
        matched.alpha1,
        matched.alpha2,
        matched.alpha3,
        matched.alpha4,
    ) = (0.02, 0.02, 0.02, 0.02);
    for seed in [1, 2] {
        let (along_nav2, _) = drive(nav2, seed);
        let (along_matched, _) = drive(matched, seed);
        eprintln!(
            "seed {seed}: along {along_nav2:+.4} m (Nav2 alphas), {along_matched:+.4} m (0.02)"
        );
        assert!(along_nav2 < -0.05, "seed {seed}: {along_nav2} m");
        assert!(along_matched.abs() < 0.04, "seed {seed}: {along_matched} m");
    }
}
