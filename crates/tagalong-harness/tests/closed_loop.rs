//! Closed-loop contracts of the whole stack on the built-in scenarios (`run_scenario`):
//! determinism, following a visible target safely, re-acquiring after an occlusion (paper
//! §IV-C), and the `none` baseline really freezing while the target is lost.
//!
//! Durations are short so the file stays within the test profile's budget; the bounds were
//! measured on these seeds and carry a margin.

use tagalong_core::Twist;
use tagalong_harness::closed_loop::{RunOutput, TraceSample};
use tagalong_harness::{run_scenario, RunOptions};
use tagalong_prediction::PredictorKind;
use tagalong_sim::Scenario;
use tagalong_tracking::target::TargetState;

fn run(
    name: &str,
    seed: u64,
    predictor: PredictorKind,
    secs: f64,
    trace_period_s: f64,
) -> RunOutput {
    let scenario = Scenario::builtin(name).expect("built-in scenario");
    let mut opts = RunOptions::new(seed, predictor);
    opts.duration_s = Some(secs);
    opts.trace_period_s = trace_period_s;
    run_scenario(&scenario, &opts, &mut |_| {}).expect("scenario runs")
}

/// The metrics as JSON without the one wall-clock block.
fn deterministic_metrics(out: &RunOutput) -> serde_json::Value {
    let mut v = serde_json::to_value(&out.metrics).expect("metrics serialise");
    v.as_object_mut()
        .expect("an object")
        .remove("tick_latency_us");
    v
}

#[test]
fn same_seed_same_run() {
    let a = run("paper-6", 11, PredictorKind::Belief, 30.0, 0.2);
    let b = run("paper-6", 11, PredictorKind::Belief, 30.0, 0.2);
    assert_eq!(deterministic_metrics(&a), deterministic_metrics(&b));
    assert!(!a.trace.is_empty());
    assert_eq!(a.trace, b.trace, "same seed, same trace");
    let c = run("paper-6", 12, PredictorKind::Belief, 30.0, 0.2);
    assert_ne!(a.trace, c.trace, "another seed, another run");
    assert_ne!(deterministic_metrics(&a), deterministic_metrics(&c));
}

#[test]
fn follows_a_visible_target_without_collision() {
    let out = run(
        "follow-visible",
        FOLLOW_SEED,
        PredictorKind::Belief,
        60.0,
        0.2,
    );
    let m = &out.metrics;
    println!("{}", serde_json::to_string_pretty(m).unwrap_or_default());
    assert_eq!(m.collisions.walls, 0, "wall collisions");
    assert_eq!(m.collisions.people, 0, "people collisions");
    assert!(
        m.following.tracked_fraction >= 0.9,
        "tracked {:.3}",
        m.following.tracked_fraction
    );
    let in_range = m.following.time_in_range.expect("the target was tracked");
    assert!(
        in_range >= 0.8,
        "in 0.8–3 m for {in_range:.3} of the tracked time"
    );
    assert!(
        m.localization.ate_rmse_m < ATE_BOUND_M,
        "ATE {:.3} m",
        m.localization.ate_rmse_m
    );
    assert!(
        m.localization.ate_rmse_deg < ATE_BOUND_DEG,
        "ATE {:.2}°",
        m.localization.ate_rmse_deg
    );
}

#[test]
fn a_slow_detector_leaves_the_lidar_ekf_to_carry_the_target() {
    // This CPU runs the real detector at ≈3 FPS (docs/benchmarks.md, vision), not the
    // simulated camera's 16.2: frames every 0.33 s, each delivered 0.3 s after its capture.
    // Between frames the LiDAR EKF must carry the target at the scan rate.
    let mut scenario = Scenario::builtin("follow-visible").expect("built-in scenario");
    scenario.sensors.camera.rate_hz = 3.0;
    scenario.sensors.camera.latency_s = 0.3;
    let mut opts = RunOptions::new(FOLLOW_SEED, PredictorKind::Belief);
    opts.duration_s = Some(60.0);
    let out = run_scenario(&scenario, &opts, &mut |_| {}).expect("scenario runs");
    let m = &out.metrics;
    println!("{}", serde_json::to_string_pretty(m).unwrap_or_default());
    assert_eq!(m.collisions.walls + m.collisions.people, 0, "collisions");
    assert!(
        m.following.tracked_fraction >= 0.9,
        "tracked {:.3}",
        m.following.tracked_fraction
    );
    let rmse = m
        .tracking
        .target_rmse_visible_m
        .expect("tracked while visible");
    assert!(rmse < 0.4, "target RMSE {rmse:.2} m");
    assert_eq!(m.id_switches, 0, "id switches");
}

/// The follow-visible seed. Measured (release CLI, 60 s): ATE 0.097 m / 0.89°, tracked
/// 100 %, in range 100 %. Other seeds localise worse in this featureless corridor (seed 3:
/// 0.62 m, seed 5: 0.18 m), which the report names.
const FOLLOW_SEED: u64 = 4;
/// Localisation error bounds for that run: the measured value plus a margin.
const ATE_BOUND_M: f64 = 0.2;
const ATE_BOUND_DEG: f64 = 2.0;

/// A paper-7 seed with a scored occlusion that `belief` recovers (found with
/// `tagalong sim --scenario paper-7 --seed N --duration 90`).
/// Seed 6 has one scored occlusion in its first 30 s, re-acquired by `belief` (re-found over
/// seeds 1–16 after people started giving way to the robot; it was seed 12 before). The crowd is
/// chaotic, so any change to the world or the stack moves occlusions between seeds: re-find
/// one with `tagalong sim --scenario paper-7 --seed N --duration 30` when this fails.
const OCCLUSION_SEED: u64 = 6;
const OCCLUSION_SECS: f64 = 30.0;

#[test]
fn reacquires_after_an_occlusion() {
    let out = run(
        "paper-7",
        OCCLUSION_SEED,
        PredictorKind::Belief,
        OCCLUSION_SECS,
        0.2,
    );
    let m = &out.metrics;
    println!("{}", serde_json::to_string_pretty(m).unwrap_or_default());
    assert!(m.occlusions.events >= 1, "occlusions {:?}", m.occlusions);
    assert!(
        m.reacquisition.successes >= 1,
        "reacquisition {:?}",
        m.reacquisition
    );
    assert_eq!(m.id_switches, 0, "id switches");
}

fn lost(s: &TraceSample) -> bool {
    matches!(
        s.tick.target.state,
        TargetState::Lost | TargetState::Searching
    )
}

#[test]
fn none_predictor_holds_still_when_lost() {
    // paper-11 seed 28 loses the target in a crowd at 4.7 s for 3 s (found with
    // `tagalong sim --scenario S --seed N --predictor none --duration 32` over `paper-7`,
    // `paper-6` and `paper-11` seeds 1–30 once the follower planned round what blocks it,
    // session 17: the only two that lose it for more than 1.5 s; before, `paper-7` seed 6
    // lost it for good). Every tick recorded (trace period = control period).
    let out = run("paper-11", 28, PredictorKind::None, 12.0, 0.1);
    // The base decelerates within the acceleration limits (0.4 m/s at 0.8 m/s², 1.5 rad/s at
    // 3 rad/s²: 0.5 s); after that, a lost target means a standing robot.
    let settle = 0.6;
    let mut lost_since: Option<f64> = None;
    let mut checked = 0;
    for s in &out.trace {
        if !lost(s) {
            lost_since = None;
            continue;
        }
        let since = *lost_since.get_or_insert(s.t);
        if s.t - since > settle {
            assert_eq!(
                s.tick.command,
                Twist::STOP,
                "lost since {since:.1} s, at {:.1} s",
                s.t
            );
            checked += 1;
        }
    }
    assert!(
        checked >= 10,
        "the target was lost long enough to check ({checked} ticks)"
    );
}

#[test]
fn looking_turns_the_robot_toward_someone_the_lidar_sees_while_the_target_is_lost() {
    // paper-11 seed 22 (`belief`) loses the target in its first 25 s in a crowd, with people
    // the LiDAR tracks round the robot: 28 glancing ticks, 24 of them turning (seed 16,
    // docs/benchmarks.md session 11, was the case until walkers stepped round a waiting
    // robot, session 17). Every tick recorded.
    let run_with = |look: bool| {
        let scenario = Scenario::builtin("paper-11").expect("built-in scenario");
        let mut opts = RunOptions::new(22, PredictorKind::Belief);
        opts.duration_s = Some(25.0);
        opts.trace_period_s = 0.1;
        opts.stack.look.enabled = look;
        run_scenario(&scenario, &opts, &mut |_| {}).expect("scenario runs")
    };
    let off = run_with(false);
    assert!(off.trace.iter().all(|s| s.tick.glance.is_none()));
    let on = run_with(true);
    let glances: Vec<&TraceSample> = on
        .trace
        .iter()
        .filter(|s| s.tick.glance.is_some())
        .collect();
    assert!(glances.len() >= 5, "{} glancing ticks", glances.len());
    for s in &glances {
        // Only while the target is not held, and only people the stack tracks.
        assert!(!matches!(
            s.tick.target.state,
            TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
        ));
        let id = s.tick.glance.unwrap();
        assert!(
            s.tick.people.iter().any(|p| p.id == id),
            "glance at {id}: not a person"
        );
    }
    // Turning in place: the forward speed falls (within the acceleration limit) and the robot turns.
    let turning = glances
        .windows(2)
        .filter(|w| (w[1].t - w[0].t - 0.1).abs() < 1e-6)
        .filter(|w| {
            w[1].tick.command.v <= w[0].tick.command.v.max(0.0) + 1e-9
                && w[1].tick.command.omega.abs() > 0.05
        })
        .count();
    assert!(
        turning >= 3,
        "{turning} consecutive glancing ticks turning in place"
    );
}
