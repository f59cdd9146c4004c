//! AMCL contract tests on the test building (see `common`).

mod common;

use common::*;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagalong_core::{LaserScan, Point2, Pose2, Stamp};
use tagalong_localization::{Amcl, AmclConfig, LocalizationEstimate};

const DT: f64 = 0.1;

/// One simulated run: the world's RNG (truth noise) is separate from the filter's.
struct Sim {
    grid: tagalong_core::OccupancyGrid,
    amcl: Amcl,
    driver: Driver,
    lidar: Lidar,
    world_rng: ChaCha8Rng,
    filter_rng: ChaCha8Rng,
}

/// `(estimate, truth)` right after one sensor update.
type Sample = (LocalizationEstimate, Pose2);

impl Sim {
    fn new(cfg: AmclConfig, start: Pose2, seed: u64) -> Self {
        let grid = building();
        let amcl = Amcl::new(cfg, &grid);
        Self {
            grid,
            amcl,
            driver: Driver::new(start, building_loop()),
            lidar: Lidar::default(),
            world_rng: ChaCha8Rng::seed_from_u64(seed),
            filter_rng: ChaCha8Rng::seed_from_u64(seed + 1000),
        }
    }

    fn scan(&mut self, people: &[Disc]) -> LaserScan {
        self.lidar.scan(
            &self.grid,
            self.driver.truth,
            people,
            self.driver.t,
            &mut self.world_rng,
        )
    }

    /// Drive `steps` ticks; returns the samples at sensor updates.
    fn drive(&mut self, steps: usize, people: impl Fn(Pose2) -> Vec<Disc>) -> Vec<Sample> {
        let mut out = Vec::new();
        for _ in 0..steps {
            self.driver.step(DT, &mut self.world_rng);
            let scan = self.scan(&people(self.driver.truth));
            let before = self.amcl.sensor_updates();
            let est = self
                .amcl
                .update(self.driver.odom, &scan, &mut self.filter_rng);
            if self.amcl.sensor_updates() > before {
                out.push((est, self.driver.truth));
            }
        }
        out
    }

    fn first_scan(&mut self) -> LocalizationEstimate {
        let scan = self.scan(&[]);
        self.amcl
            .update(self.driver.odom, &scan, &mut self.filter_rng)
    }
}

fn rmse(samples: &[Sample]) -> (f64, f64) {
    let n = samples.len() as f64;
    let (mut d2, mut a2) = (0.0, 0.0);
    for (e, t) in samples {
        let (d, a) = pose_error(e.map_from_base, *t);
        d2 += d * d;
        a2 += a * a;
    }
    ((d2 / n).sqrt(), (a2 / n).sqrt())
}

fn start() -> Pose2 {
    Pose2::new(1.5, 5.0, 0.0)
}

fn tracking_sim(seed: u64) -> Sim {
    let mut sim = Sim::new(AmclConfig::default(), start(), seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 7);
    // A good but imperfect initial pose, as an operator's click would give.
    let init = start() * Pose2::new(0.15, -0.1, 0.05);
    sim.amcl.init_pose(init, [0.05, 0.05, 0.02], &mut rng);
    sim.first_scan();
    sim
}

#[test]
fn tracking_from_a_good_init_stays_within_5cm_and_2deg_rmse() {
    let mut sim = tracking_sim(1);
    let samples = sim.drive(1200, |_| Vec::new()); // 120 s, ≈ 55 m
    assert!(samples.len() > 100, "only {} updates", samples.len());
    // Skip the first five updates: the filter converges from the offset init.
    let (d, a) = rmse(&samples[5..]);
    eprintln!(
        "tracking RMSE {:.3} m {:.2}° over {} updates",
        d,
        a.to_degrees(),
        samples.len()
    );
    assert!(d < 0.05, "position RMSE {d} m");
    assert!(a < 2f64.to_radians(), "heading RMSE {}°", a.to_degrees());
}

#[test]
fn people_in_the_scan_are_absorbed_by_z_rand() {
    let mut sim = tracking_sim(2);
    // Unmapped people in most scans: two walk with the robot (behind and beside it), four
    // stand at the corridor edges and in room B.
    let standing = [(5.0, 4.4), (9.5, 5.6), (6.4, 7.5), (11.5, 8.5)];
    let crowd = move |truth: Pose2| {
        let mut d: Vec<Disc> = [(-1.0, 0.3), (0.4, 0.6)]
            .iter()
            .map(|&(x, y)| Disc {
                center: truth * Point2::new(x, y),
                radius: 0.25,
            })
            .collect();
        d.extend(standing.iter().map(|&(x, y)| Disc {
            center: Point2::new(x, y),
            radius: 0.25,
        }));
        d
    };
    let samples = sim.drive(800, crowd);
    let (d, a) = rmse(&samples[5..]);
    eprintln!("crowd RMSE {:.3} m {:.2}°", d, a.to_degrees());
    assert!(d < 0.08, "position RMSE {d} m with people around");
    assert!(a < 3f64.to_radians(), "heading RMSE {}°", a.to_degrees());
}

#[test]
fn kld_reduces_particles_when_converged() {
    let mut sim = Sim::new(AmclConfig::default(), start(), 3);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    sim.amcl.init_pose(start(), [0.05, 0.05, 0.02], &mut rng);
    assert_eq!(
        sim.amcl.particles().len(),
        AmclConfig::default().max_particles
    );
    let samples = sim.drive(400, |_| Vec::new());
    let counts: Vec<usize> = samples.iter().map(|s| s.0.particles).collect();
    let mean = counts.iter().sum::<usize>() as f64 / counts.len() as f64;
    eprintln!("particles per update: mean {mean:.0}, {counts:?}");
    let cfg = AmclConfig::default();
    // The cloud widens where the building is ambiguous (down a corridor) and KLD follows it,
    // but on average it stays well under the budget, and reaches the floor where the scan is
    // distinctive.
    assert!(
        mean < 0.5 * cfg.max_particles as f64,
        "mean {mean} particles"
    );
    assert!(counts.contains(&cfg.min_particles));
    assert!(counts
        .iter()
        .all(|&n| n >= cfg.min_particles && n <= cfg.max_particles));
}

#[test]
fn weights_sum_to_one_after_every_update() {
    let mut sim = tracking_sim(4);
    for _ in 0..60 {
        sim.drive(5, |_| Vec::new());
        let sum: f64 = sim.amcl.particles().iter().map(|p| p.weight).sum();
        assert!((sum - 1.0).abs() < 1e-9, "weights sum to {sum}");
        assert!(sim
            .amcl
            .particles()
            .iter()
            .all(|p| p.weight >= 0.0 && p.map_from_base.is_finite()));
    }
}

#[test]
fn no_filter_update_until_moved_0_25_m_or_turned_0_2_rad() {
    let grid = building();
    let mut amcl = Amcl::new(AmclConfig::default(), &grid);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut world = ChaCha8Rng::seed_from_u64(6);
    let lidar = Lidar::default();
    let truth0 = start();
    let odom0 = Pose2::new(2.0, 1.0, 0.3);
    amcl.init_pose(truth0, [0.01, 0.01, 0.001], &mut rng);
    let scan = |p: Pose2, w: &mut ChaCha8Rng| lidar.scan(&grid, p, &[], 0.0, w);
    amcl.update(odom0, &scan(truth0, &mut world), &mut rng);
    assert_eq!(
        amcl.sensor_updates(),
        1,
        "the first scan after init is a forced update"
    );
    let particles_before = amcl.particles().to_vec();
    // 0.24 m forward: below update_min_d.
    let fwd = |d: f64| Pose2::new(d, 0.0, 0.0);
    amcl.update(
        odom0 * fwd(0.24),
        &scan(truth0 * fwd(0.24), &mut world),
        &mut rng,
    );
    assert_eq!(amcl.sensor_updates(), 1);
    assert_eq!(
        amcl.particles(),
        &particles_before[..],
        "particles must not move before the gate"
    );
    // The output still follows odometry between updates.
    let est = amcl.estimate();
    assert!(
        (est.map_from_base
            .translation()
            .distance((truth0 * fwd(0.24)).translation()))
            < 0.05
    );
    amcl.update(
        odom0 * fwd(0.26),
        &scan(truth0 * fwd(0.26), &mut world),
        &mut rng,
    );
    assert_eq!(amcl.sensor_updates(), 2);
    // Turning in place: 0.19 rad is below update_min_a, 0.21 is above.
    let here = odom0 * fwd(0.26);
    let turn = |a: f64| Pose2::new(0.0, 0.0, a);
    let truth_here = truth0 * fwd(0.26);
    amcl.update(
        here * turn(0.19),
        &scan(truth_here * turn(0.19), &mut world),
        &mut rng,
    );
    assert_eq!(amcl.sensor_updates(), 2);
    amcl.update(
        here * turn(0.21),
        &scan(truth_here * turn(0.21), &mut world),
        &mut rng,
    );
    assert_eq!(amcl.sensor_updates(), 3);
}

#[test]
fn map_from_base_is_map_from_odom_times_odom_from_base() {
    let mut sim = tracking_sim(8);
    sim.drive(100, |_| Vec::new());
    let e = sim.amcl.estimate();
    let composed = e.map_from_odom * sim.driver.odom;
    assert!(
        composed
            .translation()
            .distance(e.map_from_base.translation())
            < 1e-9
    );
    assert!(tagalong_core::wrap_angle(composed.theta - e.map_from_base.theta).abs() < 1e-9);
    let c = e.covariance;
    for (r, row) in c.iter().enumerate() {
        assert!(row[r] >= 0.0);
        for (k, v) in row.iter().enumerate() {
            assert!((v - c[k][r]).abs() < 1e-12, "covariance not symmetric");
        }
    }
}

#[test]
fn same_seed_gives_the_same_estimate() {
    let run = |seed| {
        let mut sim = tracking_sim(seed);
        sim.drive(150, |_| Vec::new());
        (sim.amcl.estimate(), sim.amcl.particles().to_vec())
    };
    let (a, pa) = run(9);
    let (b, pb) = run(9);
    assert_eq!(a, b, "bit-identical estimates");
    assert_eq!(pa, pb);
    let (c, _) = run(10);
    assert_ne!(a, c);
}

#[test]
fn global_init_converges_in_a_distinctive_map() {
    // 2000 particles over ≈ 100 m² of free space and all headings: sparse, but the building
    // is distinctive and recovery injection keeps searching until the fit is good.
    let cfg = AmclConfig::default();
    let mut sim = Sim::new(cfg, Pose2::new(12.0, 8.0, 2.0), 11);
    sim.driver.waypoints = building_loop()[6..].to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    sim.amcl.init_global(&mut rng);
    assert_eq!(sim.amcl.particles().len(), cfg.max_particles);
    sim.first_scan();
    let samples = sim.drive(600, |_| Vec::new());
    let converged_at = samples.iter().position(|(e, t)| {
        let (d, a) = pose_error(e.map_from_base, *t);
        d < 0.3 && a < 0.1
    });
    eprintln!(
        "global init converged after {:?} of {} updates",
        converged_at,
        samples.len()
    );
    let k = converged_at.expect("global localisation never converged");
    // Seeds 11..16 converged after 10–27 updates with distances to any occupied cell; with
    // distances to the obstacles' surface (end points inside solid regions no longer fit,
    // which is what keeps tracking right in the solid-walled `paper` world) this seed takes 64.
    assert!(k <= 80, "took {k} updates");
    // And stays converged.
    let (d, a) = rmse(&samples[samples.len() - 20..]);
    assert!(
        d < 0.1 && a < 3f64.to_radians(),
        "after convergence RMSE {d} m {a} rad"
    );
}

#[test]
fn kidnapped_robot_recovers_within_a_bounded_number_of_updates() {
    let mut sim = tracking_sim(13);
    let before = sim.drive(300, |_| Vec::new());
    let (d, _) = pose_error(
        before.last().unwrap().0.map_from_base,
        before.last().unwrap().1,
    );
    assert!(d < 0.1, "not tracking before the kidnap: {d} m");
    // Teleport the truth by several metres (odometry does not see it).
    sim.driver.truth = Pose2::new(7.0, 8.0, -1.4);
    sim.driver.waypoints = building_loop();
    sim.driver.next = 3;
    let after = sim.drive(1500, |_| Vec::new());
    let (d0, _) = pose_error(after[0].0.map_from_base, after[0].1);
    assert!(d0 > 2.0, "kidnap too small: {d0} m");
    let recovered_at = after.iter().position(|(e, t)| {
        let (d, a) = pose_error(e.map_from_base, *t);
        d < 0.3 && a < 0.15
    });
    eprintln!(
        "kidnap recovered after {:?} of {} updates",
        recovered_at,
        after.len()
    );
    let k = recovered_at.expect("never recovered from the kidnap");
    // Seeds 13..73 recovered after 31–50 updates (≈ 8–13 m of driving).
    assert!(k <= 80, "took {k} updates to recover");
    let (d, a) = rmse(&after[after.len() - 20..]);
    assert!(
        d < 0.1 && a < 3f64.to_radians(),
        "after recovery RMSE {d} m {a} rad"
    );
}

#[test]
fn plain_corridor_is_ambiguous_along_its_axis() {
    // In a featureless straight corridor the scan fixes y and θ but not x: the particle
    // cloud stays spread along the axis. This is why the tests use a building.
    let grid = plain_corridor();
    let mut amcl = Amcl::new(AmclConfig::default(), &grid);
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let mut world = ChaCha8Rng::seed_from_u64(15);
    let lidar = Lidar::default();
    let mut truth = Pose2::new(30.0, 1.0, 0.0);
    let mut odom = Pose2::IDENTITY;
    amcl.init_pose(truth, [1.0, 0.09, 0.01], &mut rng);
    for _ in 0..10 {
        truth = truth * Pose2::new(0.3, 0.0, 0.0);
        odom = odom * Pose2::new(0.3, 0.0, 0.0);
        amcl.update(
            odom,
            &lidar.scan(&grid, truth, &[], 0.0, &mut world),
            &mut rng,
        );
    }
    let c = amcl.estimate().covariance;
    assert!(
        c[0][0] > 10.0 * c[1][1],
        "cov xx {} vs yy {}",
        c[0][0],
        c[1][1]
    );
}

#[test]
fn empty_and_invalid_scans_mean_no_sensor_update() {
    let grid = building();
    let mut amcl = Amcl::new(AmclConfig::default(), &grid);
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    amcl.init_pose(start(), [0.01, 0.01, 0.001], &mut rng);
    let empty = LaserScan {
        stamp: Stamp(0.0),
        angle_min: 0.0,
        angle_increment: 0.01,
        range_min: 0.1,
        range_max: 10.0,
        ranges: Vec::new(),
    };
    let all_nan = LaserScan {
        ranges: vec![f32::NAN; 100],
        ..empty.clone()
    };
    let broken = LaserScan {
        angle_increment: f64::NAN,
        ranges: vec![1.0; 100],
        ..empty.clone()
    };
    let mut odom = Pose2::IDENTITY;
    for scan in [&empty, &all_nan, &broken, &empty] {
        odom = odom * Pose2::new(0.3, 0.0, 0.0);
        let e = amcl.update(odom, scan, &mut rng);
        assert!(e.map_from_base.is_finite());
    }
    assert_eq!(amcl.sensor_updates(), 0);
    // Motion was still applied: the estimate followed odometry from the first update (the
    // odometry at which the init pose holds) on.
    let e = amcl.estimate();
    assert!(
        (e.map_from_base.x - (start().x + 0.9)).abs() < 0.2,
        "{:?}",
        e.map_from_base
    );
}

#[test]
fn update_before_init_reports_no_particles() {
    let grid = building();
    let mut amcl = Amcl::new(AmclConfig::default(), &grid);
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let scan = Lidar::default().scan(&grid, start(), &[], 0.0, &mut rng);
    let e = amcl.update(Pose2::new(1.0, 0.0, 0.0), &scan, &mut rng);
    assert_eq!(e.particles, 0);
    assert!(e.covariance[0][0].is_infinite());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn hostile_scans_and_odometry_never_panic(
        ranges in proptest::collection::vec(
            prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY), Just(0.0f32), -1.0f32..30.0], 0..400),
        angle_min in prop_oneof![Just(f64::NAN), -4.0..0.0f64],
        inc in prop_oneof![Just(0.0), Just(f64::INFINITY), 0.001..0.05f64],
        odom_x in prop_oneof![Just(f64::NAN), -3.0..3.0f64],
        seed in 0u64..1000,
    ) {
        let grid = building();
        let cfg = AmclConfig { max_particles: 600, min_particles: 100, ..AmclConfig::default() };
        let mut amcl = Amcl::new(cfg, &grid);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        amcl.init_pose(start(), [0.1, 0.1, 0.05], &mut rng);
        let scan = LaserScan { stamp: Stamp(0.0), angle_min, angle_increment: inc, range_min: 0.05, range_max: 20.0, ranges };
        for i in 0..3 {
            let odom = Pose2::new(odom_x + 0.3 * i as f64, 0.0, 0.1 * i as f64);
            let e = amcl.update(odom, &scan, &mut rng);
            prop_assert!(e.map_from_base.is_finite());
            let sum: f64 = amcl.particles().iter().map(|p| p.weight).sum();
            prop_assert!((sum - 1.0).abs() < 1e-9);
        }
    }
}
