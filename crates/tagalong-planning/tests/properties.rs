//! Property tests: hostile and random inputs against the planner's and the supervisor's
//! invariants.

mod common;

use common::nearest;
use proptest::prelude::*;
use tagalong_core::{
    CellIndex, DistanceField, OccupancyGrid, OccupancyState, Point2, Pose2, PursuitGoal, Stamp,
    TimedPoint, TrackedPerson, Twist,
};
use tagalong_planning::{
    Dwa, DwaConfig, Plan, PlanOutcome, PlannerInput, SafetyInput, SafetySupervisor, Verdict,
};

fn point() -> impl Strategy<Value = Point2> {
    (-4.0..4.0f64, -4.0..4.0f64).prop_map(|(x, y)| Point2::new(x, y))
}

fn people() -> impl Strategy<Value = Vec<TrackedPerson>> {
    prop::collection::vec(
        (point(), -3.2..3.2f64, 0.0..1.5f64).prop_map(|(position, heading, speed)| TrackedPerson {
            id: 0,
            position,
            heading,
            speed,
            position_cov: [0.05, 0.0, 0.05],
            measured: true,
        }),
        0..8,
    )
}

fn goal() -> impl Strategy<Value = PursuitGoal> {
    prop_oneof![
        Just(PursuitGoal::Hold),
        point().prop_map(|position| PursuitGoal::Point { position }),
        (point(), point(), 0.5..2.0f64).prop_map(|(position, v, standoff)| PursuitGoal::Follow {
            position,
            velocity: v * 0.3,
            standoff
        }),
        prop::collection::vec(point(), 1..6).prop_map(|pts| PursuitGoal::Path {
            points: pts
                .into_iter()
                .enumerate()
                .map(|(i, position)| TimedPoint {
                    stamp: Stamp(i as f64),
                    position
                })
                .collect()
        }),
    ]
}

fn current() -> impl Strategy<Value = Twist> {
    (0.0..0.4f64, -1.5..1.5f64).prop_map(|(v, w)| Twist::new(v, w))
}

/// A float that is sometimes NaN or infinite.
fn hostile_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -5.0..5.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
    ]
}

fn hostile_point() -> impl Strategy<Value = Point2> {
    (hostile_f64(), hostile_f64()).prop_map(|(x, y)| Point2::new(x, y))
}

fn plan_once(
    pose: Pose2,
    current: Twist,
    goal: &PursuitGoal,
    obstacles: &[Point2],
    people: &[TrackedPerson],
) -> Plan {
    let mut dwa = Dwa::new(DwaConfig::default());
    dwa.plan(&PlannerInput {
        stamp: Stamp(0.5),
        map_from_base: pose,
        current,
        goal,
        obstacles_in_map: obstacles,
        static_map: None,
        people,
    })
}

/// An 8 m × 8 m map around the origin with `walls` (corner cell, width, height in 5 cm
/// cells) occupied.
fn static_map(walls: &[(usize, usize, usize, usize)]) -> DistanceField {
    let mut grid = OccupancyGrid::new(
        160,
        160,
        0.05,
        Pose2::new(-4.0, -4.0, 0.0),
        OccupancyState::Free,
    );
    for &(x0, y0, w, h) in walls {
        for iy in y0..(y0 + h).min(160) {
            for ix in x0..(x0 + w).min(160) {
                grid.set(CellIndex { ix, iy }, OccupancyState::Occupied);
            }
        }
    }
    DistanceField::from_grid(&grid)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// The short circuit (`DwaConfig::short_circuit`) changes no decision: the same outcome,
    /// command and chosen candidate with the same scores, bit for bit; every other candidate
    /// judged the same, or outscored with a bound above the chosen total that its full
    /// judgement does not beat.
    #[test]
    fn short_circuit_changes_no_choice(
        obstacles in prop::collection::vec(point(), 0..40),
        walls in prop::collection::vec((0..160usize, 0..160usize, 1..40usize, 1..40usize), 0..6),
        people in people(),
        goal in goal(),
        current in current(),
        pose in (-1.0..1.0f64, -1.0..1.0f64, -3.2..3.2f64),
    ) {
        let field = static_map(&walls);
        let input = PlannerInput {
            stamp: Stamp(0.5),
            map_from_base: Pose2::new(pose.0, pose.1, pose.2),
            current,
            goal: &goal,
            obstacles_in_map: &obstacles,
            static_map: Some(&field),
            people: &people,
        };
        let full = Dwa::new(DwaConfig { short_circuit: false, ..DwaConfig::default() }).plan(&input);
        let short = Dwa::new(DwaConfig::default()).plan(&input);
        prop_assert_eq!(short.outcome, full.outcome);
        prop_assert_eq!(short.command.v.to_bits(), full.command.v.to_bits());
        prop_assert_eq!(short.command.omega.to_bits(), full.command.omega.to_bits());
        prop_assert_eq!(short.chosen, full.chosen);
        prop_assert_eq!(short.candidates.len(), full.candidates.len());
        let chosen_total = full.chosen_candidate().map(|c| match c.verdict {
            Verdict::Admissible { total } => total,
            _ => f64::NAN,
        });
        for (s, f) in short.candidates.iter().zip(&full.candidates) {
            prop_assert_eq!(&s.trajectory, &f.trajectory);
            match s.verdict {
                Verdict::Outscored { bound } => {
                    let best = chosen_total.expect("an outscored candidate implies a choice");
                    prop_assert!(bound > best);
                    if let Verdict::Admissible { total } = f.verdict {
                        prop_assert!(total > best && total >= bound - 1e-9 * bound.abs().max(1.0));
                    }
                }
                _ => {
                    prop_assert_eq!(s.verdict, f.verdict);
                    prop_assert_eq!(&s.scores, &f.scores);
                }
            }
        }
    }

    #[test]
    fn chosen_rollout_never_collides_nor_closes_in_on_what_it_touches(
        obstacles in prop::collection::vec(point(), 0..60),
        people in people(),
        goal in goal(),
        current in current(),
        theta in -3.2..3.2f64,
    ) {
        let pose = Pose2::new(0.0, 0.0, theta);
        let cfg = DwaConfig::default();
        let plan = plan_once(pose, current, &goal, &obstacles, &people);
        if let Some(c) = plan.chosen_candidate() {
            prop_assert_eq!(c.twist, plan.command);
            for (k, p) in c.trajectory.iter().enumerate() {
                // Clear of every point, or (something already inside the footprint) the
                // nearest point no nearer than the nearest is now.
                let (d, d0) = (
                    nearest(p.translation(), &obstacles),
                    nearest(pose.translation(), &obstacles),
                );
                prop_assert!(d > cfg.robot.footprint_radius_m || d >= d0 - 1e-9);
                let t = k as f64 * cfg.rollout_dt_s;
                for person in &people {
                    let at = person.predict_position(t);
                    let d = p.translation().distance(at);
                    let contact = cfg.robot.footprint_radius_m + cfg.critics.people.person_radius_m;
                    // Clear of the predicted person, or no closer than standing still.
                    prop_assert!(d > contact || d >= pose.translation().distance(at) - 1e-9);
                }
            }
        } else {
            prop_assert_eq!(plan.command, Twist::STOP);
        }
    }

    #[test]
    fn commands_stay_within_limits_and_the_window(
        obstacles in prop::collection::vec(point(), 0..30),
        people in people(),
        goal in goal(),
        current in current(),
    ) {
        let cfg = DwaConfig::default();
        let plan = plan_once(Pose2::IDENTITY, current, &goal, &obstacles, &people);
        prop_assert!(cfg.robot.limits.admits(plan.command));
        if plan.outcome == PlanOutcome::Moving {
            prop_assert!(plan.window.contains(plan.command));
            let dv = cfg.robot.limits.accel_v * cfg.robot.control_period_s + 1e-9;
            let dw = cfg.robot.limits.accel_omega * cfg.robot.control_period_s + 1e-9;
            prop_assert!((plan.command.v - current.v).abs() <= dv);
            prop_assert!((plan.command.omega - current.omega).abs() <= dw);
        } else {
            prop_assert_eq!(plan.command, Twist::STOP);
        }
        for c in &plan.candidates {
            prop_assert!(plan.window.contains(c.twist));
        }
    }

    #[test]
    fn hostile_inputs_never_panic_nor_yield_non_finite_commands(
        obstacles in prop::collection::vec(hostile_point(), 0..30),
        people in prop::collection::vec((hostile_point(), hostile_f64(), hostile_f64()), 0..5),
        goal_pt in hostile_point(),
        goal_kind in 0..4usize,
        pose in (hostile_f64(), hostile_f64(), hostile_f64()),
        current in (hostile_f64(), hostile_f64()),
    ) {
        let people: Vec<TrackedPerson> = people
            .into_iter()
            .map(|(position, heading, speed)| TrackedPerson {
                id: 1, position, heading, speed, position_cov: [f64::NAN; 3], measured: false,
            })
            .collect();
        let goal = match goal_kind {
            0 => PursuitGoal::Point { position: goal_pt },
            1 => PursuitGoal::Follow { position: goal_pt, velocity: goal_pt, standoff: goal_pt.x },
            2 => PursuitGoal::Path {
                points: vec![
                    TimedPoint { stamp: Stamp(goal_pt.y), position: goal_pt },
                    TimedPoint { stamp: Stamp(1.0), position: Point2::new(1.0, goal_pt.x) },
                ],
            },
            _ => PursuitGoal::Hold,
        };
        let pose = Pose2::new(pose.0, pose.1, pose.2);
        let plan = plan_once(pose, Twist::new(current.0, current.1), &goal, &obstacles, &people);
        prop_assert!(plan.command.is_finite());
        prop_assert!(DwaConfig::default().robot.limits.admits(plan.command));
        let d = SafetySupervisor::default().supervise(&SafetyInput {
            now: Stamp(0.5),
            last_scan: Some(Stamp(0.45)),
            last_odom: Some(Stamp(0.45)),
            plan: &plan,
            obstacles_in_map: &obstacles,
            static_map: None,
            operator_stop: false,
        });
        prop_assert!(d.command.is_finite());
    }

    #[test]
    fn stale_inputs_stop_the_robot(
        scan_age in prop_oneof![0.0..0.5f64, 0.5001..100.0f64, Just(f64::NAN), -10.0..-0.06f64],
        odom_age in prop_oneof![0.0..0.3f64, 0.3001..100.0f64, Just(f64::INFINITY)],
        current in current(),
    ) {
        let goal = PursuitGoal::Point { position: Point2::new(3.0, 0.5) };
        let plan = plan_once(Pose2::IDENTITY, current, &goal, &[], &[]);
        let now = 50.0;
        let d = SafetySupervisor::default().supervise(&SafetyInput {
            now: Stamp(now),
            last_scan: Some(Stamp(now - scan_age)),
            last_odom: Some(Stamp(now - odom_age)),
            plan: &plan,
            obstacles_in_map: &[],
            static_map: None,
            operator_stop: false,
        });
        let fresh = (0.0..=0.5).contains(&scan_age) && (0.0..=0.3).contains(&odom_age);
        if fresh {
            prop_assert_eq!(d.command, plan.command);
        } else {
            prop_assert_eq!(d.command, Twist::STOP);
        }
    }
}
