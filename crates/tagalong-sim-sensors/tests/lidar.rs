mod common;

use common::*;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{FRAC_PI_2, PI};
use tagalong_core::{OccupancyGrid, OccupancyState, Point2, Pose2, Stamp, Twist};
use tagalong_sim_sensors::{LidarConfig, LidarSim, PersonTruth, RobotTruth};

fn noiseless() -> LidarConfig {
    LidarConfig {
        range_noise_std: 0.0,
        dropout_prob: 0.0,
        ..LidarConfig::default()
    }
}

/// Index of the beam pointing at `angle` (laser frame) in the default layout.
fn beam_at(cfg: &LidarConfig, angle: f64) -> usize {
    let inc = std::f64::consts::TAU / cfg.beams as f64;
    (((angle - cfg.angle_min) / inc).round() as usize) % cfg.beams
}

#[test]
fn beam_down_a_straight_corridor_hits_the_end_wall() {
    let cfg = LidarConfig {
        dropout_prob: 0.0,
        ..LidarConfig::default()
    };
    let sim = LidarSim::new(cfg.clone(), &straight_corridor());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (scan, _) = sim.scan(Stamp(0.0), &robot_at(2.0, 1.5, 0.0), &[], &mut rng);
    let r = scan.ranges[beam_at(&cfg, 0.0)] as f64;
    // End wall's near face at x = 19.95; 5σ of range noise.
    assert!((r - 17.95).abs() < 0.05, "range {r}");
}

#[test]
fn side_beam_hits_the_side_wall() {
    let cfg = LidarConfig {
        dropout_prob: 0.0,
        ..LidarConfig::default()
    };
    let sim = LidarSim::new(cfg.clone(), &straight_corridor());
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (scan, _) = sim.scan(Stamp(0.0), &robot_at(2.0, 1.5, 0.0), &[], &mut rng);
    let left = scan.ranges[beam_at(&cfg, FRAC_PI_2)] as f64;
    let right = scan.ranges[beam_at(&cfg, -FRAC_PI_2)] as f64;
    assert!((left - 1.45).abs() < 0.05, "left {left}");
    assert!((right - 1.45).abs() < 0.05, "right {right}");
}

#[test]
fn ranges_are_in_the_robot_frame_when_the_robot_turns() {
    let cfg = noiseless();
    let sim = LidarSim::new(cfg.clone(), &straight_corridor());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // Facing the near (x = 0.05) wall: the beam behind the robot now hits the far wall.
    let (scan, _) = sim.scan(Stamp(0.0), &robot_at(2.0, 1.5, PI), &[], &mut rng);
    assert!((scan.ranges[beam_at(&cfg, 0.0)] as f64 - 1.95).abs() < 1e-4);
    assert!((scan.ranges[beam_at(&cfg, -PI)] as f64 - 17.95).abs() < 1e-4);
}

#[test]
fn person_in_front_blocks_the_beam_at_distance_minus_radius() {
    let cfg = noiseless();
    let sim = LidarSim::new(cfg.clone(), &straight_corridor());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let p = person(7, 6.0, 1.5);
    let (scan, truth) = sim.scan(
        Stamp(0.0),
        &robot_at(2.0, 1.5, 0.0),
        std::slice::from_ref(&p),
        &mut rng,
    );
    let r = scan.ranges[beam_at(&cfg, 0.0)] as f64;
    assert!((r - (4.0 - p.radius)).abs() < 1e-4, "range {r}");
    // 0.44 m wide at 4 m: ≈ 6.3° ≈ 12 beams at 0.5°.
    let (id, n) = truth.hits_per_person[0];
    assert_eq!(id, 7);
    assert!((11..=14).contains(&n), "beams on the person {n}");
    // The wall beside the person still reads where it is.
    assert!((scan.ranges[beam_at(&cfg, FRAC_PI_2)] as f64 - 1.45).abs() < 1e-4);
}

#[test]
fn a_nearer_person_shadows_a_farther_one() {
    let cfg = noiseless();
    let sim = LidarSim::new(cfg, &straight_corridor());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let people = [person(0, 8.0, 1.5), person(1, 5.0, 1.5)];
    let (_, truth) = sim.scan(Stamp(0.0), &robot_at(2.0, 1.5, 0.0), &people, &mut rng);
    assert_eq!(truth.hits_per_person[0], (0, 0));
    assert!(truth.hits_per_person[1].1 > 10);
}

#[test]
fn no_return_reads_infinity_and_dropouts_read_nan() {
    let open = OccupancyGrid::new(100, 100, 0.05, Pose2::IDENTITY, OccupancyState::Free);
    let sim = LidarSim::new(noiseless(), &open);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let (scan, _) = sim.scan(Stamp(0.0), &robot_at(2.5, 2.5, 0.3), &[], &mut rng);
    assert!(scan.ranges.iter().all(|r| *r == f32::INFINITY));
    assert!(scan.header_is_sane());

    let dropping = LidarSim::new(
        LidarConfig {
            dropout_prob: 1.0,
            ..noiseless()
        },
        &open,
    );
    let (scan, _) = dropping.scan(Stamp(0.0), &robot_at(2.5, 2.5, 0.3), &[], &mut rng);
    assert!(scan.ranges.iter().all(|r| r.is_nan()));
}

#[test]
fn dropout_rate_matches_the_config() {
    let sim = LidarSim::new(
        LidarConfig {
            dropout_prob: 0.05,
            ..LidarConfig::default()
        },
        &t_junction(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut nan = 0usize;
    for k in 0..20 {
        let (scan, _) = sim.scan(Stamp(k as f64), &robot_at(8.0, 1.75, 0.0), &[], &mut rng);
        nan += scan.ranges.iter().filter(|r| r.is_nan()).count();
    }
    let rate = nan as f64 / (20.0 * 720.0);
    assert!((rate - 0.05).abs() < 0.01, "dropout rate {rate}");
}

#[test]
fn range_noise_has_the_configured_spread() {
    let cfg = LidarConfig {
        dropout_prob: 0.0,
        range_noise_std: 0.02,
        ..LidarConfig::default()
    };
    let sim = LidarSim::new(cfg.clone(), &straight_corridor());
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let i = beam_at(&cfg, FRAC_PI_2);
    let errs: Vec<f64> = (0..2000)
        .map(|k| {
            let (s, _) = sim.scan(Stamp(k as f64), &robot_at(2.0, 1.5, 0.0), &[], &mut rng);
            s.ranges[i] as f64 - 1.45
        })
        .collect();
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let std = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errs.len() as f64).sqrt();
    assert!(mean.abs() < 0.002, "mean {mean}");
    assert!((std - 0.02).abs() < 0.002, "std {std}");
}

#[test]
fn same_seed_gives_the_same_scan() {
    let sim = LidarSim::new(LidarConfig::default(), &t_junction());
    let people = crowd_of_eleven();
    let robot = robot_at(8.0, 1.75, 0.1);
    let a = sim.scan(
        Stamp(1.0),
        &robot,
        &people,
        &mut ChaCha8Rng::seed_from_u64(9),
    );
    let b = sim.scan(
        Stamp(1.0),
        &robot,
        &people,
        &mut ChaCha8Rng::seed_from_u64(9),
    );
    // Bitwise, NaNs included.
    let bits =
        |s: &tagalong_core::LaserScan| s.ranges.iter().map(|r| r.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.0), bits(&b.0));
    assert_eq!(a.1, b.1);
}

#[test]
fn mount_offset_moves_the_laser() {
    let cfg = LidarConfig {
        mount_x: 0.5,
        ..noiseless()
    };
    let sim = LidarSim::new(cfg.clone(), &straight_corridor());
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let (scan, _) = sim.scan(Stamp(0.0), &robot_at(2.0, 1.5, 0.0), &[], &mut rng);
    assert!((scan.ranges[beam_at(&cfg, 0.0)] as f64 - 17.45).abs() < 1e-4);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    /// The sphere-traced walls equal a plain Amanatides–Woo raycast of every beam.
    #[test]
    fn sphere_tracing_matches_plain_raycast(x in 1.0..41.0f64, y in 0.5..18.0f64, th in -PI..PI) {
        let grid = t_junction();
        let cfg = noiseless();
        let sim = LidarSim::new(cfg.clone(), &grid);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (scan, _) = sim.scan(Stamp(0.0), &robot_at(x, y, th), &[], &mut rng);
        for i in (0..cfg.beams).step_by(7) {
            let a = th + scan.beam_angle(i);
            let expect = grid.raycast(Point2::new(x, y), a, cfg.range_max);
            let got = scan.ranges[i];
            match expect {
                Some(r) => prop_assert!((got as f64 - r).abs() < 1e-3, "beam {} got {} want {}", i, got, r),
                None => prop_assert!(got == f32::INFINITY, "beam {} got {}", i, got),
            }
        }
    }

    /// Hostile truth never panics and keeps the message shape.
    #[test]
    fn hostile_truth_never_panics(
        rx in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), -100.0..100.0f64],
        th in prop_oneof![Just(f64::NAN), -10.0..10.0f64],
        px in prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), -100.0..100.0f64],
        radius in prop_oneof![Just(f64::NAN), Just(0.0), Just(-1.0), Just(f64::INFINITY), 0.0..3.0f64],
    ) {
        let sim = LidarSim::new(LidarConfig::default(), &t_junction());
        let robot = RobotTruth { map_from_base: Pose2::new(rx, 1.75, th), twist: Twist::new(f64::NAN, 0.0) };
        let people = vec![PersonTruth { position: Point2::new(px, 1.5), radius, ..person(0, 0.0, 0.0) }, person(1, 10.0, 1.5)];
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let (scan, truth) = sim.scan(Stamp(f64::NAN), &robot, &people, &mut rng);
        prop_assert_eq!(scan.ranges.len(), 720);
        prop_assert_eq!(truth.hits_per_person.len(), 2);
    }
}
