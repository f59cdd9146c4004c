//! Closed-loop fault handling (issue 16): on each built-in fault scenario — one per fault
//! kind on the LiDAR or odometry the safety supervisor needs, plus a camera freeze and an
//! IMU jump into the future — the robot commands standstill within 0.5 s of its input going
//! stale (`metrics.json`'s `safety`, definitions in docs/evaluation.md), touches nothing,
//! drives again once the fault is over, and holds the target after it.

use tagalong_harness::closed_loop::RunOutput;
use tagalong_harness::{run_scenario, RunOptions};
use tagalong_prediction::PredictorKind;
use tagalong_sim::{Scenario, BUILTIN_FAULT_WINDOW_S};
use tagalong_tracking::target::TargetState;

const SEED: u64 = 3;
const RUN_S: f64 = 30.0;

fn run(name: &str) -> RunOutput {
    let scenario = Scenario::builtin(name).expect("built-in scenario");
    let mut opts = RunOptions::new(SEED, PredictorKind::Belief);
    opts.duration_s = Some(RUN_S);
    opts.trace_period_s = 0.1;
    run_scenario(&scenario, &opts, &mut |_| {}).expect("scenario runs")
}

fn check(name: &str, makes_input_stale: bool) {
    let out = run(name);
    let m = &out.metrics;
    let (start, len) = BUILTIN_FAULT_WINDOW_S;
    let end = start + len;
    println!(
        "{name}: safety {:?} collisions {:?}",
        m.safety, m.collisions
    );
    if makes_input_stale {
        assert!(
            m.safety.stale_episodes >= 1,
            "{name}: the fault went unseen"
        );
    }
    assert!(
        m.safety.max_stop_latency_s <= 0.5,
        "{name}: stop latency {} s",
        m.safety.max_stop_latency_s
    );
    assert_eq!(m.safety.unstopped_episodes, 0, "{name}");
    assert_eq!(m.collisions.walls, 0, "{name}: wall contact");
    assert_eq!(
        m.collisions.people_robot_moving_towards, 0,
        "{name}: drove into a person"
    );
    let moving = |s: &&tagalong_harness::closed_loop::TraceSample| {
        s.tick.command.v.abs() > 0.05 || s.tick.command.omega.abs() > 0.1
    };
    assert!(
        out.trace.iter().filter(|s| s.t < start).any(|s| moving(&s)),
        "{name}: the robot never moved before the fault"
    );
    assert!(
        out.trace.iter().filter(|s| s.t > end).any(|s| moving(&s)),
        "{name}: the robot never moved again after the fault"
    );
    // Held: tracked, and the estimate on the true target.
    let held = |s: &tagalong_harness::closed_loop::TraceSample| {
        matches!(
            s.tick.target.state,
            TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
        ) && s
            .target_estimate()
            .is_some_and(|e| e.distance(s.target) < 1.0)
    };
    let after: Vec<_> = out.trace.iter().filter(|s| s.t > end + 2.0).collect();
    let held_after = after.iter().filter(|s| held(s)).count() as f64 / after.len().max(1) as f64;
    assert!(
        held_after >= 0.5,
        "{name}: target held in only {:.0} % of the ticks after the fault",
        100.0 * held_after
    );
}

#[test]
fn lidar_dropout() {
    check("fault-lidar-dropout", true);
}

#[test]
fn lidar_freeze() {
    check("fault-lidar-freeze", true);
}

#[test]
fn lidar_time_jump_backwards() {
    check("fault-lidar-time-jump", true);
}

#[test]
fn odometry_nan() {
    check("fault-odometry-nan", true);
}

#[test]
fn camera_freeze() {
    check("fault-camera-freeze", false);
}

#[test]
fn imu_time_jump_forwards() {
    check("fault-imu-time-jump", false);
}
