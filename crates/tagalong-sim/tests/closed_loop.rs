//! Contract tests of the simulated world (brief: determinism, walls, walking side, limits,
//! collisions, target pace, occlusions, sensor scheduling).

use tagalong_core::{Point2, Twist};
use tagalong_sim::{
    corridor_world, CrowdSpec, RobotStart, Scenario, SensorPayload, Simulator, TruthFollower,
    TruthFrame, WorldRef,
};

fn sim(name: &str, seed: u64) -> Simulator {
    let s = Scenario::builtin(name).unwrap();
    let w = s.resolve_world().unwrap();
    Simulator::new(&s, w, seed).unwrap()
}

/// Run with the oracle follower for `secs`, calling `each` on every truth frame.
fn follow(sim: &mut Simulator, secs: f64, each: impl FnMut(&TruthFrame)) {
    follow_at(sim, secs, 1.8, each)
}

fn follow_at(sim: &mut Simulator, secs: f64, gap_m: f64, mut each: impl FnMut(&TruthFrame)) {
    let mut driver =
        TruthFollower::new(&sim.world().grid, tagalong_core::VelocityLimits::default());
    driver.gap_m = gap_m;
    let steps = (secs / sim.dt()).round() as usize;
    for _ in 0..steps {
        let cmd = driver.command(sim.truth());
        sim.step(cmd);
        each(sim.truth());
    }
}

#[test]
fn same_seed_gives_identical_truth_and_different_seeds_differ() {
    let run = |seed| {
        let mut s = sim("paper-6", seed);
        let mut frames = Vec::new();
        let mut msgs = Vec::new();
        let mut driver =
            TruthFollower::new(&s.world().grid, tagalong_core::VelocityLimits::default());
        for _ in 0..1500 {
            let cmd = driver.command(s.truth());
            msgs.extend(s.step(cmd));
            frames.push(s.truth().clone());
        }
        (frames, msgs)
    };
    let (a, ma) = run(11);
    let (b, mb) = run(11);
    assert!(a == b, "same seed must give bit-identical truth");
    // NaN (dropped beams) is not equal to itself: compare the printed messages.
    assert!(
        format!("{ma:?}") == format!("{mb:?}"),
        "same seed must give identical sensor messages"
    );
    let (c, _) = run(12);
    assert!(a != c, "different seeds must differ");
}

#[test]
fn people_stay_out_of_walls_over_a_long_run() {
    let mut s = sim("paper-11", 3);
    let grid = s.world().grid.clone();
    let mut worst = f64::INFINITY;
    follow(&mut s, 180.0, |t| {
        for p in &t.people {
            assert!(p.position.is_finite());
            assert!(
                grid.is_free(p.position),
                "person {} at {:?} is not on a free cell",
                p.id,
                p.position
            );
            // Exact distance from the centre to any non-free cell.
            let mut d = f64::INFINITY;
            for k in 0..64 {
                let a = k as f64 * std::f64::consts::TAU / 64.0;
                if let Some(r) = grid.raycast(p.position, a, 1.0) {
                    d = d.min(r);
                }
            }
            worst = worst.min(d - p.radius);
        }
    });
    assert!(worst > -0.08, "a body overlapped a wall by {:.3} m", -worst);
}

#[test]
fn people_keep_the_walking_side_on_straight_lanes() {
    let mut s = sim("paper-11", 5);
    let topo = s.world().topo.clone();
    let (mut sum, mut n) = (0.0, 0usize);
    follow(&mut s, 120.0, |t| {
        for p in t.people.iter().filter(|p| !p.is_target) {
            let Some(heading) = p.velocity.normalized() else {
                continue;
            };
            if p.velocity.norm() < 0.3 {
                continue;
            }
            let Some((lane, dist, tt)) = topo.nearest_lane(p.position, heading.angle(), 0.3) else {
                continue;
            };
            let len = topo.lane_length(lane);
            // Straight parts only: 2.5 m away from both nodes.
            if tt * len < 2.5 || (1.0 - tt) * len < 2.5 || dist > 1.0 {
                continue;
            }
            let (a, _) = topo.lane_centerline(lane);
            let lateral = (p.position - a).dot(topo.lane_direction(lane).perp_left());
            sum += lateral;
            n += 1;
        }
    });
    assert!(n > 1000, "too few samples: {n}");
    let mean = sum / n as f64;
    let expected = topo.walking_side.sign();
    assert!(
        mean * expected > 0.15,
        "mean lateral offset {mean:.3} m has the wrong sign/size"
    );
}

#[test]
fn robot_never_exceeds_its_limits() {
    let mut s = sim("paper-4", 1);
    let limits = Scenario::builtin("paper-4").unwrap().robot.limits;
    let mut prev = Twist::STOP;
    let wild = [
        Twist::new(5.0, 9.0),
        Twist::new(f64::NAN, -3.0),
        Twist::new(-2.0, f64::INFINITY),
        Twist::new(0.3, -0.2),
        Twist::new(f64::NEG_INFINITY, f64::NAN),
    ];
    for k in 0..3000 {
        s.step(wild[(k / 37) % wild.len()]);
        let tw = s.truth().robot.twist;
        assert!(limits.admits(tw), "twist {tw:?} outside limits");
        assert!((tw.omega - prev.omega).abs() <= limits.accel_omega * s.dt() + 1e-9);
        // v may drop to 0 at once when a wall stops the base; it never jumps up.
        assert!(tw.v - prev.v <= limits.accel_v * s.dt() + 1e-9);
        prev = tw;
    }
}

#[test]
fn driving_into_a_wall_stops_the_robot_and_counts_one_collision() {
    let s = Scenario {
        name: "wall".into(),
        world: WorldRef::Corridor {
            length_m: 10.0,
            width_m: 2.4,
        },
        robot: tagalong_sim::RobotSpec {
            start: RobotStart::Pose {
                x: 5.0,
                y: 0.0,
                theta: std::f64::consts::FRAC_PI_2,
            },
            ..Default::default()
        },
        ..Scenario::default()
    };
    let world = corridor_world(10.0, 2.4).unwrap();
    let mut sim = Simulator::new(&s, world, 0).unwrap();
    for _ in 0..1000 {
        sim.step(Twist::new(0.4, 0.0));
    }
    let t = sim.truth();
    assert_eq!(t.collisions.walls, 1, "one contact episode");
    let y = t.robot.map_from_base.y;
    assert!(
        y <= 1.2 - 0.45 + 1e-9 && y > 0.6,
        "robot stopped at the wall, y = {y}"
    );
    assert_eq!(t.robot.twist.v, 0.0);
    assert!(t.min_clearance_m < 0.02);
    // Back off, then hit it again: a second episode.
    for _ in 0..300 {
        sim.step(Twist::new(0.0, 1.5));
    }
    for _ in 0..600 {
        sim.step(Twist::new(0.4, 0.0));
    }
    for _ in 0..300 {
        sim.step(Twist::new(0.0, 1.5));
    }
    for _ in 0..600 {
        sim.step(Twist::new(0.4, 0.0));
    }
    assert_eq!(sim.truth().collisions.walls, 2);
}

#[test]
fn target_pace_averages_between_0_2_and_0_4() {
    let mut s = sim("paper-1", 9);
    let mut path = 0.0;
    let mut last: Option<Point2> = None;
    let secs = 240.0;
    follow(&mut s, secs, |t| {
        let p = t.target().unwrap().position;
        if let Some(q) = last {
            path += p.distance(q);
        }
        last = Some(p);
    });
    let pace = path / secs;
    println!("target pace {pace:.3} m/s");
    assert!((0.2..=0.4).contains(&pace), "target pace {pace:.3} m/s");
}

/// Occlusion episodes (observable false for ≥ 1 s) and their lengths, s.
fn occlusions(name: &str, seed: u64, secs: f64, gap_m: f64) -> (Vec<f64>, TruthFrame) {
    let mut s = sim(name, seed);
    let mut episodes = Vec::new();
    let mut since: Option<f64> = None;
    follow_at(&mut s, secs, gap_m, |t| {
        let now = t.stamp.secs();
        match (t.target_view.observable, since) {
            (false, None) => since = Some(now),
            (true, Some(t0)) => {
                if now - t0 >= 1.0 {
                    episodes.push(now - t0);
                }
                since = None;
            }
            _ => {}
        }
    });
    (episodes, s.truth().clone())
}

#[test]
fn occlusions_happen_in_paper_11() {
    // The oracle keeps 2.5 m of trail behind the target, a typical following distance. The
    // crowd is chaotic, so count over three seeds: about one 1–7 s occlusion a minute.
    let mut total = 0;
    for seed in 0..3 {
        let (episodes, last) = occlusions("paper-11", seed, 240.0, 2.5);
        println!(
            "seed {seed}: {} occlusions ≥ 1 s {episodes:?}; {:?}",
            episodes.len(),
            last.collisions
        );
        assert!(
            !episodes.is_empty(),
            "seed {seed}: no occlusion of ≥ 1 s in 240 s"
        );
        assert!(
            episodes.iter().all(|&d| d < 30.0),
            "an occlusion lasted too long: {episodes:?}"
        );
        total += episodes.len();
    }
    // 18 at the time of writing (11 before walkers held up by the robot stepped round it,
    // session 17); the paper saw 7 in ~16 min of crowded trials.
    assert!(total >= 6, "only {total} occlusions of ≥ 1 s in 3 × 240 s");
}

#[test]
fn follow_visible_target_is_never_occluded() {
    let (episodes, last) = occlusions("follow-visible", 2, 90.0, 1.8);
    assert!(
        episodes.is_empty(),
        "occlusions in follow-visible: {episodes:?}"
    );
    assert!(last.target_view.observable);
    assert_eq!(last.collisions.walls, 0);
}

#[test]
fn sensors_arrive_at_their_rates_and_in_delivery_order() {
    let mut s = sim("paper-4", 8);
    let (mut scans, mut frames, mut odom, mut imu) = (0, 0, 0, 0);
    let mut last = f64::NEG_INFINITY;
    let latency = Scenario::builtin("paper-4")
        .unwrap()
        .sensors
        .camera
        .latency_s;
    for _ in 0..1000 {
        let msgs = s.step(Twist::STOP);
        let now = s.now().secs();
        for m in msgs {
            let at = m.deliver_at.secs();
            assert!(
                at >= last - 1e-12 && at <= now + 1e-9,
                "out of order or from the future"
            );
            last = at;
            match m.payload {
                SensorPayload::Scan(sc) => {
                    scans += 1;
                    assert_eq!(sc.stamp, m.deliver_at);
                }
                SensorPayload::Detections(f, truth) => {
                    frames += 1;
                    assert!((at - f.stamp.secs() - latency).abs() < 1e-9);
                    assert_eq!(truth.detection_person.len(), f.detections.len());
                }
                SensorPayload::Odometry(_) => odom += 1,
                SensorPayload::Imu(_) => imu += 1,
            }
        }
    }
    // 10 s of simulated time.
    assert!((99..=101).contains(&scans), "scans {scans}");
    assert!((160..=163).contains(&frames), "frames {frames}");
    assert!((499..=501).contains(&odom), "odometry {odom}");
    assert!((999..=1001).contains(&imu), "imu {imu}");
}

#[test]
fn crowd_count_and_lookalikes_are_honoured() {
    let s = sim("paper-11", 1);
    let t = s.truth();
    assert_eq!(t.people.len(), 11);
    assert_eq!(t.people.iter().filter(|p| p.is_target).count(), 1);
    assert!(t.people.iter().enumerate().all(|(i, p)| p.id as usize == i));
    let target = t.target().unwrap();
    let d = target
        .position
        .distance(t.robot.map_from_base.translation());
    assert!(
        (d - 1.5).abs() < 0.6,
        "target starts {d:.2} m from the robot"
    );
    let _ = CrowdSpec::default();
}

#[test]
fn sensor_settings_do_not_change_the_crowd() {
    let base = Scenario::builtin("paper-7").unwrap();
    let mut noisy = base.clone();
    noisy.sensors.lidar.range_noise_std = 0.05;
    noisy.sensors.lidar.rate_hz = 20.0;
    noisy.sensors.camera.box_jitter_px = 10.0;
    let run = |s: &Scenario| {
        let mut sim = Simulator::new(s, s.resolve_world().unwrap(), 21).unwrap();
        (0..800)
            .map(|_| {
                sim.step(Twist::new(0.2, 0.1));
                sim.truth().people.clone()
            })
            .collect::<Vec<_>>()
    };
    assert!(
        run(&base) == run(&noisy),
        "sensor settings changed the people's motion"
    );
}

#[test]
fn the_erratic_target_stops_and_leaves_its_walking_line() {
    let mut s = sim("paper-1", 6);
    let topo = s.world().topo.clone();
    let (mut stops, mut slow_since) = (0, None::<f64>);
    let mut max_off_line: f64 = 0.0;
    follow(&mut s, 240.0, |t| {
        let p = t.target().unwrap();
        let now = t.stamp.secs();
        if p.velocity.norm() < 0.08 {
            if slow_since.is_none() {
                slow_since = Some(now);
            }
        } else if let Some(t0) = slow_since.take() {
            if now - t0 >= 1.0 {
                stops += 1;
            }
        }
        if let Some(h) = p.velocity.normalized() {
            if let Some((_, d, tt)) = topo.nearest_lane(p.position, h.angle(), 0.3) {
                if tt > 0.2 && tt < 0.8 {
                    max_off_line = max_off_line.max(d);
                }
            }
        }
    });
    assert!(stops >= 2, "only {stops} sudden stops in 240 s");
    assert!(
        max_off_line > 0.2,
        "the target never weaved off its walking line ({max_off_line:.2} m)"
    );
}

/// Longest time any walker (not the target) stood within `near_m` of a robot that never
/// moves, in front of or beside it, s — with stops and turn-backs switched off, so every
/// standstill is the robot's doing.
fn longest_stand_before_a_standing_robot(
    scenario: &str,
    seed: u64,
    at: Point2,
    near_m: f64,
) -> f64 {
    let mut s = Scenario::builtin(scenario).unwrap();
    s.crowd.count = 10;
    s.crowd.stop_rate_per_min = 0.0;
    s.crowd.turn_back_rate_per_min = 0.0;
    s.crowd.cut_in_prob = 0.0;
    s.robot.start = RobotStart::Pose {
        x: at.x,
        y: at.y,
        theta: 0.0,
    };
    let w = s.resolve_world().unwrap();
    let mut sim = Simulator::new(&s, w, seed).unwrap();
    let steps = (180.0 / sim.dt()).round() as usize;
    let mut since: std::collections::HashMap<u32, f64> = Default::default();
    let mut longest: f64 = 0.0;
    for _ in 0..steps {
        sim.step(Twist::default());
        let t = sim.truth();
        let now = t.stamp.secs();
        let robot = t.robot.map_from_base.translation();
        for p in t.people.iter().filter(|p| p.id != t.target_id) {
            if p.position.distance(robot) < near_m && p.velocity.norm() < 0.1 {
                let t0 = *since.entry(p.id).or_insert(now);
                longest = longest.max(now - t0);
            } else {
                since.remove(&p.id);
            }
        }
    }
    longest
}

#[test]
fn walkers_get_round_a_robot_that_stands_in_the_corridor() {
    // The robot stands in the middle of the paper world's 2.4 m corridors, where a walker
    // who has sidestepped to the narrow side of it has no room to pass there: they must
    // step back round the other side, not stand against it (the face-off that froze
    // walkers for tens of seconds in front of a robot that waited for them).
    let mut worst: f64 = 0.0;
    for (seed, at) in [
        (1, Point2::new(16.3, 5.5)),
        (2, Point2::new(16.3, 5.5)),
        (3, Point2::new(10.0, 5.35)),
        (4, Point2::new(10.0, 5.35)),
    ] {
        let stood = longest_stand_before_a_standing_robot("paper-7", seed, at, 1.3);
        eprintln!("seed {seed} at {at:?}: longest stand {stood:.1} s");
        worst = worst.max(stood);
    }
    assert!(worst < 5.0, "a walker stood {worst:.1} s at the robot");
}
