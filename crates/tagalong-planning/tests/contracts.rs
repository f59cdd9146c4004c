//! Contract tests of the planner in closed kinematic loops (the base executes each command
//! exactly for one control period).

mod common;

use common::{nearest, person, ring, step, wall};
use tagalong_core::{Point2, Pose2, PursuitGoal, Stamp, TimedPoint, TrackedPerson, Twist};
use tagalong_planning::{follow_goal, Dwa, DwaConfig, PlanOutcome, PlannerInput, Verdict};

const DT: f64 = 0.1;

struct Run {
    poses: Vec<Pose2>,
    commands: Vec<Twist>,
    outcomes: Vec<PlanOutcome>,
}

/// Drive the planner for `steps` cycles toward a fixed goal among fixed obstacles.
fn drive(
    start: Pose2,
    goal: &PursuitGoal,
    obstacles: &[Point2],
    people: &[TrackedPerson],
    steps: usize,
) -> Run {
    let mut dwa = Dwa::new(DwaConfig::default());
    let (mut pose, mut current) = (start, Twist::STOP);
    let mut run = Run {
        poses: vec![pose],
        commands: vec![],
        outcomes: vec![],
    };
    for k in 0..steps {
        let input = PlannerInput {
            stamp: Stamp(k as f64 * DT),
            map_from_base: pose,
            current,
            goal,
            obstacles_in_map: obstacles,
            static_map: None,
            people,
        };
        let plan = dwa.plan(&input);
        current = plan.command;
        pose = step(pose, current, DT);
        run.poses.push(pose);
        run.commands.push(current);
        run.outcomes.push(plan.outcome);
        dwa.recycle(plan);
    }
    run
}

#[test]
fn drives_toward_a_point_goal_in_free_space() {
    let goal_at = Point2::new(3.0, 1.0);
    let run = drive(
        Pose2::IDENTITY,
        &PursuitGoal::Point { position: goal_at },
        &[],
        &[],
        200,
    );
    let first_hold = run.outcomes.iter().position(|o| *o == PlanOutcome::Holding);
    let k = first_hold.expect("never reached the goal");
    assert!(k < 150, "took {k} cycles");
    assert!(run.poses[k].translation().distance(goal_at) <= 0.25);
    // It made progress from the first cycles on and never reversed.
    assert!(run.commands[5].v > 0.0);
    assert!(run.commands.iter().all(|c| c.v >= 0.0));
}

#[test]
fn stops_in_front_of_a_wall() {
    // A dead end: corridor walls at y = ±1.2 and an end wall at x = 2.5; the goal is behind it.
    let mut obstacles = wall(Point2::new(-1.0, 1.2), Point2::new(2.5, 1.2), 0.03);
    obstacles.extend(wall(Point2::new(-1.0, -1.2), Point2::new(2.5, -1.2), 0.03));
    obstacles.extend(wall(Point2::new(2.5, -1.2), Point2::new(2.5, 1.2), 0.03));
    let goal = PursuitGoal::Point {
        position: Point2::new(5.0, 0.0),
    };
    let run = drive(Pose2::IDENTITY, &goal, &obstacles, &[], 250);
    for p in &run.poses {
        assert!(
            nearest(p.translation(), &obstacles) > 0.45,
            "footprint touched at {p:?}"
        );
    }
    let last = run.poses.last().unwrap();
    assert!(
        last.x > 1.4,
        "should have driven up to the wall, stopped at {last:?}"
    );
    assert!(
        run.commands.iter().rev().take(20).all(|c| c.v.abs() < 0.02),
        "still moving"
    );
}

#[test]
fn goes_around_a_static_person() {
    let at = Point2::new(2.0, 0.05);
    let people = [person(7, at, 0.0, 0.0)];
    let obstacles = ring(at, 0.2, 16);
    let goal_at = Point2::new(4.5, 0.0);
    let run = drive(
        Pose2::IDENTITY,
        &PursuitGoal::Point { position: goal_at },
        &obstacles,
        &people,
        400,
    );
    for p in &run.poses {
        assert!(
            p.translation().distance(at) > 0.7,
            "touched the person at {p:?}"
        );
    }
    assert!(
        run.poses
            .iter()
            .any(|p| p.translation().distance(goal_at) <= 0.26),
        "never reached the goal, ended at {:?}",
        run.poses.last()
    );
}

/// Follow a target walking along +x at `speed` that stops after `walk_s`, measuring the
/// standoff along the navigation function (`nav_follow`, the default) or in a straight line;
/// returns the distances robot–target per cycle, the plan outcomes and the commands.
fn follow_loop(
    speed: f64,
    walk_s: f64,
    total_s: f64,
    nav_follow: bool,
) -> (Vec<f64>, Vec<PlanOutcome>, Vec<Twist>) {
    let mut cfg = DwaConfig::default();
    cfg.nav.follow = nav_follow;
    let mut dwa = Dwa::new(cfg);
    let fcfg = dwa.config().follow;
    let (mut pose, mut current) = (Pose2::IDENTITY, Twist::STOP);
    let mut target = Point2::new(2.5, 0.0);
    let (mut dist, mut outcomes, mut cmds) = (vec![], vec![], vec![]);
    let steps = (total_s / DT).round() as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let v = if t < walk_s { speed } else { 0.0 };
        let tracked = person(1, target, 0.0, v);
        let goal = follow_goal(pose, &tracked, &fcfg);
        let people = [tracked];
        let input = PlannerInput {
            stamp: Stamp(t),
            map_from_base: pose,
            current,
            goal: &goal,
            obstacles_in_map: &[],
            static_map: None,
            people: &people,
        };
        let plan = dwa.plan(&input);
        current = plan.command;
        pose = step(pose, current, DT);
        target = target + Point2::new(v * DT, 0.0);
        dist.push(pose.translation().distance(target));
        outcomes.push(plan.outcome);
        cmds.push(current);
        dwa.recycle(plan);
    }
    (dist, outcomes, cmds)
}

#[test]
fn follow_keeps_the_standoff_from_a_walking_target() {
    // Along the navigation function too: it leads to where the target is now, and a rollout's
    // end 1.7 s ahead is judged with the target's progress by then, without which the robot
    // trailed a 0.3 m/s walker by 0.5 m (1.70 m mean, session 17).
    for nav_follow in [true, false] {
        let (dist, _, cmds) = follow_loop(0.3, 1e9, 40.0, nav_follow);
        let settled = &dist[150..];
        let mean = settled.iter().sum::<f64>() / settled.len() as f64;
        assert!(
            (mean - 1.2).abs() < 0.2,
            "nav.follow {nav_follow}: mean distance {mean}"
        );
        assert!(
            dist.iter().all(|d| *d >= 0.8),
            "nav.follow {nav_follow}: closer than min_distance: {:?}",
            dist.iter().cloned().fold(f64::INFINITY, f64::min)
        );
        // It matches the target's pace once settled.
        let v_mean = cmds[150..].iter().map(|c| c.v).sum::<f64>() / (cmds.len() - 150) as f64;
        assert!(
            (v_mean - 0.3).abs() < 0.05,
            "nav.follow {nav_follow}: mean speed {v_mean}"
        );
    }
}

#[test]
fn follow_stops_when_the_target_stops() {
    let (dist, outcomes, cmds) = follow_loop(0.3, 10.0, 25.0, true);
    assert_eq!(*outcomes.last().unwrap(), PlanOutcome::Holding);
    assert!(cmds.iter().rev().take(30).all(|c| *c == Twist::STOP));
    let d = *dist.last().unwrap();
    assert!((0.8..=1.2 + 0.25 + 0.05).contains(&d), "stopped at {d}");
}

#[test]
fn follow_turns_toward_a_still_target_out_of_view() {
    let mut dwa = Dwa::new(DwaConfig::default());
    let fcfg = dwa.config().follow;
    let (mut pose, mut current) = (Pose2::IDENTITY, Twist::STOP);
    let tracked = person(1, Point2::new(0.2, 1.3), 0.0, 0.0);
    let mut last = PlanOutcome::Moving;
    for k in 0..60 {
        let goal = follow_goal(pose, &tracked, &fcfg);
        let people = [tracked.clone()];
        let input = PlannerInput {
            stamp: Stamp(k as f64 * DT),
            map_from_base: pose,
            current,
            goal: &goal,
            obstacles_in_map: &[],
            static_map: None,
            people: &people,
        };
        let plan = dwa.plan(&input);
        current = plan.command;
        last = plan.outcome;
        pose = step(pose, current, DT);
    }
    assert_eq!(last, PlanOutcome::Holding, "ended at {pose:?}");
    let bearing = tagalong_planning::follow::bearing(pose, tracked.position);
    assert!(bearing.abs() <= fcfg.fov_half_angle(), "bearing {bearing}");
    assert!(
        pose.translation().norm() < 0.5,
        "should mostly rotate, moved to {pose:?}"
    );
}

#[test]
fn path_goal_is_pursued_along_its_points() {
    let points: Vec<TimedPoint> = (0..=20)
        .map(|i| TimedPoint {
            stamp: Stamp(i as f64),
            position: if i <= 10 {
                Point2::new(0.3 * i as f64, 0.0)
            } else {
                Point2::new(3.0, 0.3 * (i - 10) as f64)
            },
        })
        .collect();
    let goal = PursuitGoal::Path { points };
    let run = drive(Pose2::IDENTITY, &goal, &[], &[], 300);
    assert_eq!(*run.outcomes.last().unwrap(), PlanOutcome::Holding);
    assert!(
        run.poses
            .last()
            .unwrap()
            .translation()
            .distance(Point2::new(3.0, 3.0))
            <= 0.26
    );
    // It cut no corner wider than a metre: every pose stays near the L-shaped path.
    for p in &run.poses {
        let d = (p.y.abs()).min((p.x - 3.0).abs());
        assert!(d < 1.0, "strayed to {p:?}");
    }
}

#[test]
fn hold_goal_stops_without_candidates() {
    let mut dwa = Dwa::new(DwaConfig::default());
    let plan = dwa.plan(&PlannerInput {
        stamp: Stamp(0.0),
        map_from_base: Pose2::IDENTITY,
        current: Twist::new(0.3, 0.0),
        goal: &PursuitGoal::Hold,
        obstacles_in_map: &[],
        static_map: None,
        people: &[],
    });
    assert_eq!(plan.command, Twist::STOP);
    assert_eq!(plan.outcome, PlanOutcome::Holding);
    assert!(plan.candidates.is_empty());
}

#[test]
fn rejected_candidates_name_their_critic_and_scores_are_recorded() {
    let obstacles = wall(Point2::new(1.0, -2.0), Point2::new(1.0, 2.0), 0.02);
    let mut dwa = Dwa::new(DwaConfig::default());
    let plan = dwa.plan(&PlannerInput {
        stamp: Stamp(0.0),
        map_from_base: Pose2::IDENTITY,
        current: Twist::new(0.3, 0.0),
        goal: &PursuitGoal::Point {
            position: Point2::new(3.0, 0.0),
        },
        obstacles_in_map: &obstacles,
        static_map: None,
        people: &[],
    });
    let rejected = plan
        .candidates
        .iter()
        .filter(|c| {
            matches!(
                c.verdict,
                Verdict::Rejected {
                    critic: "ObstacleClearance",
                    ..
                }
            )
        })
        .count();
    assert!(rejected > 0);
    let chosen = plan
        .chosen_candidate()
        .expect("slow candidates stay admissible");
    let names: Vec<&str> = chosen.scores.iter().map(|s| s.critic).collect();
    assert_eq!(
        names,
        [
            "ObstacleClearance",
            "StaticMapClearance",
            "PeopleClearance",
            "GoalProgress",
            "GoalHeading",
            "PathAlignment",
            "Speed"
        ]
    );
    if let Verdict::Admissible { total } = chosen.verdict {
        let sum: f64 = chosen.scores.iter().map(|s| s.raw * s.weight).sum();
        assert!((sum - total).abs() < 1e-12);
    }
}

#[test]
fn same_input_gives_bit_identical_plans() {
    let obstacles = ring(Point2::new(1.5, 0.3), 0.2, 12);
    let people = [person(3, Point2::new(2.0, -1.0), 1.5, 0.8)];
    let goal = PursuitGoal::Point {
        position: Point2::new(3.0, 0.0),
    };
    let input = PlannerInput {
        stamp: Stamp(3.0),
        map_from_base: Pose2::new(0.1, 0.0, 0.2),
        current: Twist::new(0.2, 0.1),
        goal: &goal,
        obstacles_in_map: &obstacles,
        static_map: None,
        people: &people,
    };
    let a = Dwa::new(DwaConfig::default()).plan(&input);
    let mut dwa = Dwa::new(DwaConfig::default());
    let first = dwa.plan(&input);
    dwa.recycle(first);
    let b = dwa.plan(&input);
    assert_eq!(a, b);
}

#[test]
fn stays_clear_of_static_map_walls() {
    use tagalong_core::{CellIndex, OccupancyGrid, OccupancyState};
    // A 10 m × 3 m corridor at 0.05 m: walls along y = 0 and y = 3 (rows 0 and 59), a pillar
    // sticking out of the lower wall at x = 3.
    let mut g = OccupancyGrid::new(200, 60, 0.05, Pose2::IDENTITY, OccupancyState::Free);
    for ix in 0..200 {
        g.set(CellIndex { ix, iy: 0 }, OccupancyState::Occupied);
        g.set(CellIndex { ix, iy: 59 }, OccupancyState::Occupied);
    }
    for ix in 58..62 {
        for iy in 0..30 {
            g.set(CellIndex { ix, iy }, OccupancyState::Occupied);
        }
    }
    let field = g.distance_field();
    let goal = PursuitGoal::Point {
        position: Point2::new(6.0, 1.0),
    };
    let mut dwa = Dwa::new(DwaConfig::default());
    let (mut pose, mut current) = (Pose2::new(0.8, 1.0, 0.0), Twist::STOP);
    let mut reached = false;
    for k in 0..400 {
        let plan = dwa.plan(&PlannerInput {
            stamp: Stamp(k as f64 * DT),
            map_from_base: pose,
            current,
            goal: &goal,
            obstacles_in_map: &[],
            static_map: Some(&field),
            people: &[],
        });
        reached |= plan.outcome == PlanOutcome::Holding;
        current = plan.command;
        pose = step(pose, current, DT);
        let d = field.distance_at(pose.translation()).unwrap();
        assert!(
            d > 0.45,
            "footprint touched a wall at {pose:?} (distance {d})"
        );
    }
    assert!(reached, "never got around the pillar, ended at {pose:?}");
}

#[test]
fn a_person_walking_at_a_stopped_robot_does_not_freeze_the_planner() {
    // Someone walks straight at us; every forward rollout meets their prediction, but standing
    // still or turning away is no worse than waiting, so the plan stays admissible.
    let people = [person(9, Point2::new(1.6, 0.0), std::f64::consts::PI, 1.0)];
    let mut dwa = Dwa::new(DwaConfig::default());
    let plan = dwa.plan(&PlannerInput {
        stamp: Stamp(0.0),
        map_from_base: Pose2::IDENTITY,
        current: Twist::STOP,
        goal: &PursuitGoal::Point {
            position: Point2::new(5.0, 0.0),
        },
        obstacles_in_map: &[],
        static_map: None,
        people: &people,
    });
    assert_eq!(plan.outcome, PlanOutcome::Moving);
    let rejected_forward = plan.candidates.iter().any(|c| {
        c.twist.v > 0.05
            && matches!(
                c.verdict,
                Verdict::Rejected {
                    critic: "PeopleClearance",
                    ..
                }
            )
    });
    assert!(
        rejected_forward,
        "driving into the predicted person must be rejected"
    );
    let chosen = plan.chosen_candidate().unwrap();
    for (k, p) in chosen.trajectory.iter().enumerate() {
        let at = people[0].predict_position(k as f64 * 0.1);
        let d = p.translation().distance(at);
        assert!(
            d > 0.7 || d >= at.norm() - 1e-9,
            "chosen rollout walks into them at step {k}"
        );
    }
}

#[test]
fn follow_yields_to_a_person_crossing_between_robot_and_target() {
    let mut dwa = Dwa::new(DwaConfig::default());
    let fcfg = dwa.config().follow;
    let (mut pose, mut current) = (Pose2::IDENTITY, Twist::STOP);
    let mut target = Point2::new(1.6, 0.0);
    // Crosses the robot's path from the right at 1.0 m/s, reaching y = 0 at x = 2.3 at t ≈ 3 s.
    let mut crosser = Point2::new(2.3, -3.0);
    let mut min_gap = f64::INFINITY;
    for k in 0..250 {
        let tracked = person(1, target, 0.0, 0.3);
        let other = person(2, crosser, std::f64::consts::FRAC_PI_2, 1.0);
        let goal = follow_goal(pose, &tracked, &fcfg);
        let people = [tracked, other];
        let obstacles = ring(crosser, 0.2, 12);
        let plan = dwa.plan(&PlannerInput {
            stamp: Stamp(k as f64 * DT),
            map_from_base: pose,
            current,
            goal: &goal,
            obstacles_in_map: &obstacles,
            static_map: None,
            people: &people,
        });
        current = plan.command;
        dwa.recycle(plan);
        pose = step(pose, current, DT);
        target = target + Point2::new(0.3 * DT, 0.0);
        crosser = crosser + Point2::new(0.0, 1.0 * DT);
        min_gap = min_gap.min(pose.translation().distance(crosser));
    }
    assert!(
        min_gap > 0.7,
        "came within {min_gap} m of the crossing person"
    );
    let d = pose.translation().distance(target);
    assert!((1.0..1.6).contains(&d), "lost the target afterwards: {d} m");
}

/// Follow a target round an L-shaped corner: a 1.5 m corridor along +x (y ∈ [0, 1.5]) that
/// turns north at x ∈ [4, 5.5]. The target walks the corridor's centre line at 0.35 m/s
/// (scan points on its body, as a LiDAR sees them). Returns the robot–target distances per
/// cycle and the nearest the footprint's centre came to a wall.
fn follow_round_a_corner(nav_follow: bool) -> (Vec<f64>, f64, Pose2) {
    use tagalong_core::{CellIndex, OccupancyGrid, OccupancyState};
    let res = 0.05;
    let mut g = OccupancyGrid::new(120, 200, res, Pose2::IDENTITY, OccupancyState::Occupied);
    let free = |x: f64, y: f64| {
        (0.0..=5.5).contains(&x) && (0.0..=1.5).contains(&y)
            || (4.0..=5.5).contains(&x) && (0.0..=9.5).contains(&y)
    };
    for ix in 0..120 {
        for iy in 0..200 {
            let (x, y) = ((ix as f64 + 0.5) * res, (iy as f64 + 0.5) * res);
            if free(x, y) {
                g.set(CellIndex { ix, iy }, OccupancyState::Free);
            }
        }
    }
    let field = g.distance_field();
    let mut cfg = DwaConfig::default();
    cfg.nav.follow = nav_follow;
    let mut dwa = Dwa::new(cfg);
    let fcfg = dwa.config().follow;
    let (mut pose, mut current) = (Pose2::new(0.6, 0.75, 0.0), Twist::STOP);
    // The centre line: east to (4.75, 0.75), then north.
    let speed = 0.35;
    let target_at = |s: f64| {
        let turn = 4.75 - 2.0;
        if s < turn {
            (Point2::new(2.0 + s, 0.75), 0.0)
        } else {
            (
                Point2::new(4.75, 0.75 + (s - turn)),
                std::f64::consts::FRAC_PI_2,
            )
        }
    };
    let (mut dist, mut closest_wall) = (vec![], f64::INFINITY);
    for k in 0..500 {
        let s = (k as f64 * DT * speed).min(8.0);
        let (target, heading) = target_at(s);
        let walking = if s < 8.0 { speed } else { 0.0 };
        let tracked = person(1, target, heading, walking);
        let goal = follow_goal(pose, &tracked, &fcfg);
        let people = [tracked];
        let body = ring(target, 0.2, 16);
        let plan = dwa.plan(&PlannerInput {
            stamp: Stamp(k as f64 * DT),
            map_from_base: pose,
            current,
            goal: &goal,
            obstacles_in_map: &body,
            static_map: Some(&field),
            people: &people,
        });
        current = plan.command;
        dwa.recycle(plan);
        pose = step(pose, current, DT);
        dist.push(pose.translation().distance(target));
        closest_wall = closest_wall.min(field.distance_at(pose.translation()).unwrap());
    }
    (dist, closest_wall, pose)
}

#[test]
fn follow_along_the_navigation_function_goes_round_a_corner() {
    let footprint = DwaConfig::default().robot.footprint_radius_m;
    let (dist, wall, _) = follow_round_a_corner(true);
    assert!(wall > footprint, "touched a wall: {wall} m");
    // Once the target stands 5 m up the northern corridor, the robot has come round and
    // stands at the standoff behind it.
    let end = *dist.last().unwrap();
    assert!(
        (0.8..=1.2 + 0.25 + 0.1).contains(&end),
        "ended {end} m away"
    );
    // By straight-line distance the same follower turns toward the target too early, stops
    // short of the inner corner (4, 1.5) with the wall ahead and stays there while the
    // target walks away (the reason `nav.follow` exists).
    let (dist, wall, pose) = follow_round_a_corner(false);
    assert!(pose.x < 4.2, "went round the corner: {pose:?}");
    assert!(wall > footprint, "touched a wall: {wall} m");
    let end = *dist.last().unwrap();
    assert!(
        end > 2.5,
        "the straight-line follower got round too: {end} m"
    );
}
