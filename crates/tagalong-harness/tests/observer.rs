//! The closed loop's observer seam (`run_scenario_observed`, what `tagalong sim --serve`
//! drives): it sees every tick in order, a watching observer leaves the run unchanged,
//! `Finish` ends the run early, operator inputs it hands in act on the stack, and without the
//! simulated operator nobody tags the target.

use tagalong_harness::{run_scenario, run_scenario_observed, LoopControl, RunOptions};
use tagalong_prediction::PredictorKind;
use tagalong_runtime::Input;
use tagalong_sim::Scenario;
use tagalong_tracking::target::TargetState;

fn opts(secs: f64) -> RunOptions {
    let mut o = RunOptions::new(5, PredictorKind::Belief);
    o.duration_s = Some(secs);
    o
}

#[test]
fn an_observer_sees_every_tick_and_watching_changes_nothing() {
    let scenario = Scenario::builtin("paper-6").expect("built-in");
    let plain = run_scenario(&scenario, &opts(8.0), &mut |_| {}).expect("runs");
    let mut stamps = Vec::new();
    let watched = run_scenario_observed(&scenario, &opts(8.0), &mut |_| {}, &mut |v| {
        stamps.push(v.tick.stamp.secs());
        assert!(v.truth.stamp.secs() >= v.tick.stamp.secs() - 1e-9);
        LoopControl::Continue
    })
    .expect("runs");
    assert!(stamps.len() >= 79, "{} ticks", stamps.len());
    // In order, at the control period on average (a tick runs at the first simulator step
    // at or after its time).
    assert!(stamps.windows(2).all(|w| w[1] > w[0]));
    let mean = (stamps[stamps.len() - 1] - stamps[0]) / (stamps.len() - 1) as f64;
    assert!((mean - 0.1).abs() < 0.005, "mean period {mean}");
    assert_eq!(
        serde_json::to_string(&plain.trace).unwrap(),
        serde_json::to_string(&watched.trace).unwrap(),
        "watching leaves the run bit for bit the same"
    );
}

#[test]
fn finish_ends_the_run_and_inputs_act_on_the_stack() {
    let scenario = Scenario::builtin("paper-6").expect("built-in");
    let mut o = opts(30.0);
    o.simulated_operator = false;
    let mut ticks = 0;
    let mut states = Vec::new();
    let out = run_scenario_observed(&scenario, &o, &mut |_| {}, &mut |v| {
        ticks += 1;
        states.push((v.tick.target.state, v.tick.safety));
        if ticks == 20 {
            let _ = v.stack.on_input(Input::OperatorStop);
        }
        if ticks == 30 {
            LoopControl::Finish
        } else {
            LoopControl::Continue
        }
    })
    .expect("runs");
    assert_eq!(ticks, 30);
    assert!(
        out.metrics.sim_seconds < 3.5,
        "{} s",
        out.metrics.sim_seconds
    );
    assert!(
        states.iter().all(|(s, _)| *s == TargetState::Untagged),
        "without the simulated operator nobody tags"
    );
    assert!(states[20..]
        .iter()
        .all(|(_, s)| *s == tagalong_planning::SafetyState::OperatorStop));
}

#[test]
fn the_first_tag_waits_for_first_tag_s() {
    let scenario = Scenario::builtin("paper-6").expect("built-in");
    let mut o = opts(6.0);
    o.first_tag_s = 3.0;
    let mut states = Vec::new();
    run_scenario_observed(&scenario, &o, &mut |_| {}, &mut |v| {
        states.push((v.tick.stamp.secs(), v.tick.target.state));
        LoopControl::Continue
    })
    .expect("runs");
    let first = states
        .iter()
        .find(|(_, s)| *s != TargetState::Untagged)
        .map(|(t, _)| *t)
        .expect("tagged within the run");
    // Tagged at the first tick at or after 3 s (the click acts on the next tick).
    assert!((3.0..3.35).contains(&first), "first held at {first} s");
}

/// The wheel driver 30 ms behind the gyro's (`[sensors.odometry] latency_s`): its messages
/// reach the stack after gyro samples stamped later. The odometry filter fuses them in their
/// place (`odometry.reorder_window_s`): none is rejected and the localisation holds; without
/// the window nearly every one is thrown away (998 of 1 000; AMCL's scan matching then carries
/// the pose alone).
#[test]
fn a_lagging_wheel_driver_loses_no_odometry() {
    let mut scenario = Scenario::builtin("paper-6").expect("built-in");
    scenario.sensors.odometry.latency_s = 0.03;
    let run = |window: f64| {
        let mut o = opts(20.0);
        o.stack.odometry.reorder_window_s = window;
        let mut rejected = 0u64;
        let out = run_scenario_observed(&scenario, &o, &mut |_| {}, &mut |v| {
            rejected += u64::from(v.tick.rejected_inputs.odometry);
            LoopControl::Continue
        })
        .expect("runs");
        (rejected, out.metrics.localization.ate_rmse_m)
    };
    let (rejected, ate) = run(0.25);
    assert_eq!(rejected, 0);
    // 2.5 mm; 12.6 mm when a scan between the newest wheel pose and the newest gyro sample
    // took the wheel pose (30 ms stale) instead of the filter's motion since.
    assert!(ate < 0.006, "ATE {ate} m");
    let (lost, _) = run(0.0);
    assert!(lost > 900, "without the window {lost} of 1 000 rejected");
}
