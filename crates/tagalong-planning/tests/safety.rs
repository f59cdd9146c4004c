//! Contract tests of the safety supervisor.

mod common;

use common::wall;
use tagalong_core::{Point2, Pose2, PursuitGoal, Stamp, Twist};
use tagalong_planning::{
    Dwa, DwaConfig, Plan, PlanOutcome, PlannerInput, SafetyConfig, SafetyInput, SafetyState,
    SafetySupervisor,
};

fn moving_plan(obstacles: &[Point2]) -> Plan {
    let mut dwa = Dwa::new(DwaConfig::default());
    let plan = dwa.plan(&PlannerInput {
        stamp: Stamp(10.0),
        map_from_base: Pose2::IDENTITY,
        current: Twist::new(0.2, 0.0),
        goal: &PursuitGoal::Point {
            position: Point2::new(4.0, 0.0),
        },
        obstacles_in_map: obstacles,
        static_map: None,
        people: &[],
    });
    assert_eq!(plan.outcome, PlanOutcome::Moving);
    plan
}

fn input<'a>(plan: &'a Plan, obstacles: &'a [Point2], scan: f64, odom: f64) -> SafetyInput<'a> {
    SafetyInput {
        now: Stamp(10.0),
        last_scan: Some(Stamp(scan)),
        last_odom: Some(Stamp(odom)),
        plan,
        obstacles_in_map: obstacles,
        static_map: None,
        operator_stop: false,
    }
}

#[test]
fn fresh_inputs_pass_the_planners_command() {
    let plan = moving_plan(&[]);
    let d = SafetySupervisor::default().supervise(&input(&plan, &[], 9.9, 9.95));
    assert_eq!(d.state, SafetyState::Ok);
    assert_eq!(d.command, plan.command);
}

#[test]
fn stale_scan_stops_the_robot() {
    let plan = moving_plan(&[]);
    let d = SafetySupervisor::default().supervise(&input(&plan, &[], 9.4, 9.95));
    assert!(matches!(d.state, SafetyState::StaleScan { age_s: Some(a) } if (a - 0.6).abs() < 1e-9));
    assert_eq!(d.command, Twist::STOP);
    let mut i = input(&plan, &[], 9.9, 9.95);
    i.last_scan = None;
    assert_eq!(
        SafetySupervisor::default().supervise(&i).state,
        SafetyState::StaleScan { age_s: None }
    );
}

#[test]
fn stale_or_future_odometry_stops_the_robot() {
    let plan = moving_plan(&[]);
    let s = SafetySupervisor::default();
    let d = s.supervise(&input(&plan, &[], 9.9, 9.6));
    assert!(matches!(d.state, SafetyState::StaleOdometry { .. }));
    assert_eq!(d.command, Twist::STOP);
    // Time going backwards: an odometry stamp from the future is not trusted either.
    let d = s.supervise(&input(&plan, &[], 9.9, 10.5));
    assert!(matches!(d.state, SafetyState::StaleOdometry { .. }));
    let mut i = input(&plan, &[], 9.9, 9.95);
    i.now = Stamp(f64::NAN);
    assert_eq!(s.supervise(&i).state, SafetyState::InvalidClock);
}

#[test]
fn non_finite_command_stops_the_robot() {
    let mut plan = moving_plan(&[]);
    plan.command = Twist::new(f64::NAN, 0.1);
    let d = SafetySupervisor::default().supervise(&input(&plan, &[], 9.9, 9.95));
    assert_eq!(d.state, SafetyState::NonFiniteCommand);
    assert_eq!(d.command, Twist::STOP);
}

#[test]
fn a_command_whose_rollout_collides_on_recheck_is_never_sent() {
    let plan = moving_plan(&[]);
    // An obstacle appears on the chosen rollout after planning.
    let end = plan
        .chosen_candidate()
        .unwrap()
        .trajectory
        .last()
        .unwrap()
        .translation();
    let obstacles = [end + Point2::new(0.1, 0.0)];
    let d = SafetySupervisor::default().supervise(&input(&plan, &obstacles, 9.9, 9.95));
    assert!(matches!(d.state, SafetyState::Collision { clearance_m } if clearance_m <= 0.0));
    assert_eq!(d.command, Twist::STOP);
}

#[test]
fn a_moving_command_without_a_chosen_rollout_is_never_sent() {
    let mut plan = moving_plan(&[]);
    plan.chosen = None;
    let d = SafetySupervisor::default().supervise(&input(&plan, &[], 9.9, 9.95));
    assert_eq!(d.state, SafetyState::UnverifiedCommand);
    let mut plan = moving_plan(&[]);
    plan.command = Twist::new(0.35, 1.0);
    let d = SafetySupervisor::default().supervise(&input(&plan, &[], 9.9, 9.95));
    assert_eq!(d.state, SafetyState::UnverifiedCommand);
}

#[test]
fn commands_are_clamped_to_the_limits() {
    let mut plan = moving_plan(&[]);
    // A supervisor with tighter limits than the planner's clamps the verified command.
    let cfg = SafetyConfig {
        robot: tagalong_core::RobotDescription {
            limits: tagalong_core::VelocityLimits {
                v_max: 0.05,
                ..Default::default()
            },
            ..Default::default()
        },
        ..Default::default()
    };
    plan.outcome = PlanOutcome::Moving;
    let d = SafetySupervisor::new(cfg).supervise(&input(&plan, &[], 9.9, 9.95));
    assert_eq!(d.state, SafetyState::Ok);
    assert!(d.command.v <= 0.05 + 1e-12);
}

#[test]
fn stopping_is_always_allowed_even_next_to_an_obstacle() {
    let obstacles = wall(Point2::new(0.3, -1.0), Point2::new(0.3, 1.0), 0.02);
    let mut dwa = Dwa::new(DwaConfig::default());
    let plan = dwa.plan(&PlannerInput {
        stamp: Stamp(10.0),
        map_from_base: Pose2::IDENTITY,
        current: Twist::STOP,
        goal: &PursuitGoal::Point {
            position: Point2::new(4.0, 0.0),
        },
        obstacles_in_map: &obstacles,
        static_map: None,
        people: &[],
    });
    // The wall is inside the footprint: nothing may close in on it, turning on the spot may.
    assert!(plan.command.v == 0.0, "{:?}", plan.command);
    let d = SafetySupervisor::default().supervise(&input(&plan, &obstacles, 9.9, 9.95));
    assert_eq!(d.state, SafetyState::Ok);
    assert_eq!(d.command.v, 0.0);
}

#[test]
fn configs_default_from_empty_and_reject_unknown_keys() {
    let cfg: DwaConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(cfg, DwaConfig::default());
    let cfg: DwaConfig =
        serde_json::from_str(r#"{"horizon_s": 2.0, "critics": {"speed": {"weight": 0.1}}}"#)
            .unwrap();
    assert_eq!((cfg.horizon_s, cfg.critics.speed.weight), (2.0, 0.1));
    assert_eq!(cfg.critics.speed.slowdown_m, 1.0);
    assert!(serde_json::from_str::<DwaConfig>(r#"{"horizon": 2.0}"#).is_err());
    let s: SafetyConfig = serde_json::from_str(r#"{"scan_timeout_s": 0.2}"#).unwrap();
    assert_eq!((s.scan_timeout_s, s.odom_timeout_s), (0.2, 0.3));
}

#[test]
fn near_someone_off_the_map_the_robot_approaches_no_faster_than_gap_over_time_to_contact() {
    // A plan turning left towards a goal on the left; then a person appears just ahead and
    // to the right, clear of the curving rollout but inside the stop margin.
    let mut dwa = Dwa::new(DwaConfig::default());
    let plan = dwa.plan(&PlannerInput {
        stamp: Stamp(10.0),
        map_from_base: Pose2::IDENTITY,
        current: Twist::new(0.3, 0.5),
        goal: &PursuitGoal::Point {
            position: Point2::new(1.0, 3.0),
        },
        obstacles_in_map: &[],
        static_map: None,
        people: &[],
    });
    assert_eq!(plan.outcome, PlanOutcome::Moving);
    assert!(plan.command.v > 0.0);
    let sup = SafetySupervisor::default();
    let ttc = sup.config().min_time_to_contact_s;
    // Ahead and to the right, and 3 cm beside the robot (the geometry of the session-3
    // contact: the person at 80° while the robot drove on), each within the 0.3 m margin.
    for q in [Point2::new(0.6, -0.3), Point2::new(0.08, -0.475)] {
        let d = sup.supervise(&input(&plan, &[q], 9.9, 9.95));
        let SafetyState::ObstacleAhead { gap_m } = d.state else {
            panic!("{q:?}: {:?}", d.state);
        };
        assert!(gap_m > 0.0 && gap_m < 0.3, "{gap_m}");
        let towards = d.command.v * q.x / q.norm();
        assert!(
            towards <= gap_m / ttc + 1e-9,
            "{q:?}: {towards} m/s at {gap_m} m"
        );
        assert!(d.command.v < plan.command.v);
        // Slower along the same arc.
        let ratio = |t: Twist| t.omega / t.v;
        assert!((ratio(d.command) - ratio(plan.command)).abs() < 1e-9);
    }
    let person = [Point2::new(0.6, -0.3)];
    // Farther than the margin, or behind the robot: the command passes.
    for far in [
        Point2::new(1.3, -0.3),
        Point2::new(-0.2, -0.8),
        Point2::new(-0.6, 0.1),
    ] {
        let d = sup.supervise(&input(&plan, &[far], 9.9, 9.95));
        assert_eq!(d.state, SafetyState::Ok, "{far:?}");
    }
    // A wall of the static map there is the planner's business, not this rule's.
    use tagalong_core::{CellIndex, OccupancyGrid, OccupancyState};
    let mut g = OccupancyGrid::new(
        80,
        80,
        0.05,
        Pose2::new(-2.0, -2.0, 0.0),
        OccupancyState::Free,
    );
    g.set(CellIndex { ix: 52, iy: 34 }, OccupancyState::Occupied);
    let field = g.distance_field();
    let mut i = input(&plan, &person, 9.9, 9.95);
    i.static_map = Some(&field);
    assert!(!matches!(
        sup.supervise(&i).state,
        SafetyState::ObstacleAhead { .. }
    ));
}

#[test]
fn the_operators_stop_zeros_a_command_that_would_pass_and_comes_first() {
    let plan = moving_plan(&[]);
    let mut fresh = input(&plan, &[], 9.9, 9.95);
    fresh.operator_stop = true;
    let d = SafetySupervisor::default().supervise(&fresh);
    assert_eq!(d.state, SafetyState::OperatorStop);
    assert_eq!(d.command, Twist::STOP);
    // Before the stale-input rules too: the operator's reason is the one reported.
    let mut stale = input(&plan, &[], 1.0, 1.0);
    stale.operator_stop = true;
    let d = SafetySupervisor::default().supervise(&stale);
    assert_eq!(d.state, SafetyState::OperatorStop);
}
