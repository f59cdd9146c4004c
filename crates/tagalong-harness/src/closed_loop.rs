//! Runs the stack in closed loop against the built-in simulator: messages are delivered when
//! the simulator says they arrive, `tick` runs at the control rate, the command goes back to
//! the simulated base. Beside the loop sits the evaluator's view: ground truth sampled at every
//! tick, next to what the stack reported (the stack never sees it).
//!
//! This is an adapter at the edge of the system, so it is also where the wall clock is read —
//! only to measure the stack's per-tick latency, which never feeds back into the run.

use crate::operator::Operator;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;
use tagalong_core::{DetectionFrame, DistanceField, Point2, Pose2, Stamp, Twist};
use tagalong_eval::run_metrics::{CollisionMetrics, RunAccumulator, RunFacts};
pub use tagalong_eval::run_metrics::{Driver, RunMetrics};
use tagalong_eval::{score_timeline, EvalConfig, SafetySample, TimelineSample, TimelineScore};
use tagalong_maps::World;
use tagalong_prediction::PredictorKind;
use tagalong_runtime::{Input, InputError, Stack, StackConfig, TickRecord};
use tagalong_sim::{
    lidar_beams_on, Scenario, ScenarioError, SensorMessage, SensorPayload, Simulator,
    TruthFollower, TruthFrame,
};
use tagalong_sim_sensors::CameraTruth;
use tagalong_tracking::target::TargetState;

/// How to run one scenario.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub seed: u64,
    pub driver: Driver,
    /// Overrides the scenario's duration, s.
    pub duration_s: Option<f64>,
    /// The stack's configuration; its `robot` footprint and limits are replaced by the
    /// scenario's robot (the simulated base is the robot the stack drives), its control
    /// period is kept.
    pub stack: StackConfig,
    pub eval: EvalConfig,
    /// Period of the recorded trace (for pictures), s. Default 0.2.
    pub trace_period_s: f64,
    /// The simulated operator re-tags the target once an occlusion event has failed (as the
    /// paper's operator did: its "re-tag failures"). Default true; see [`Operator`].
    pub operator_retags: bool,
    /// Keep every sampled planner candidate in the trace (large: ~400 rollouts a sample);
    /// by default the trace keeps only the chosen one. Default false.
    pub trace_candidates: bool,
    /// The simulated operator tags the target at the start (and re-tags it when
    /// `operator_retags`). False leaves tagging to someone else: a person at a dashboard,
    /// through [`run_scenario_observed`]'s observer. Default true.
    pub simulated_operator: bool,
    /// The simulated operator's first tag comes no earlier than this, sim s (as an operator
    /// on the wire who clicks a few seconds in: the robot stands until then). Default 0.
    pub first_tag_s: f64,
}

impl RunOptions {
    pub fn new(seed: u64, predictor: PredictorKind) -> Self {
        let stack = StackConfig {
            predictor,
            ..StackConfig::default()
        };
        Self {
            seed,
            driver: Driver::Stack,
            duration_s: None,
            stack,
            eval: EvalConfig::default(),
            trace_period_s: 0.2,
            operator_retags: true,
            trace_candidates: false,
            simulated_operator: true,
            first_tag_s: 0.0,
        }
    }
}

/// One recorded instant of a run, for pictures and offline analysis: the truth beside the
/// stack's own record of the tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceSample {
    pub t: f64,
    /// True robot pose.
    pub robot: Pose2,
    /// True target position.
    pub target: Point2,
    /// Whether the simulator judged the target observable.
    pub observable: bool,
    /// True positions of everyone but the target.
    pub people: Vec<Point2>,
    /// What the stack saw and decided (sampled candidates dropped unless
    /// [`RunOptions::trace_candidates`]).
    pub tick: TickRecord,
}

impl TraceSample {
    /// The stack's estimate of the target's position, if it has one.
    pub fn target_estimate(&self) -> Option<Point2> {
        self.tick.target.estimate.as_ref().map(|e| e.position)
    }

    /// The predictor's hypotheses as polylines (empty unless the target is lost).
    pub fn hypothesis_paths(&self) -> Vec<Vec<Point2>> {
        self.tick.prediction.as_ref().map_or_else(Vec::new, |p| {
            p.hypotheses
                .iter()
                .map(|h| h.points.iter().map(|tp| tp.position).collect())
                .collect()
        })
    }
}

/// Everything a run produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunOutput {
    pub metrics: RunMetrics,
    pub trace: Vec<TraceSample>,
    pub timeline_score: TimelineScore,
}

fn is_tracked(state: TargetState) -> bool {
    matches!(
        state,
        TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
    )
}

/// Which true person the stack's target estimate follows: the person behind the detection
/// that fed it, else the nearest true person within `radius` of the estimate.
fn estimate_person(
    out: &TickRecord,
    truth: &TruthFrame,
    camera_truth: Option<&CameraTruth>,
    radius: f64,
) -> Option<u32> {
    if !is_tracked(out.target.state) {
        return None;
    }
    if let (Some(i), Some(ct)) = (out.target.matched_detection, camera_truth) {
        if let Some(Some(p)) = ct.detection_person.get(i) {
            return Some(*p);
        }
    }
    let est = out.target.estimate.as_ref()?.position;
    truth
        .people
        .iter()
        .map(|p| (p.id, p.position.distance(est)))
        .filter(|&(_, d)| d <= radius)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(id, _)| id)
}

/// When the stack's required inputs went stale, from the truth of the sensor delivery: a
/// stream (LiDAR scans, wheel odometry: the two the safety supervisor needs to let the robot
/// move) is stale from the delivery of its last *good* message — one no `[[faults]]` entry
/// touched — plus the supervisor's timeout for it. Before a stream's first good message it
/// counts from the start of the run. Camera and IMU faults never make the input stale: the
/// robot may keep moving on scans and odometry (docs/evaluation.md, "Safety").
#[derive(Debug, Clone)]
struct Staleness {
    scan_timeout_s: f64,
    odom_timeout_s: f64,
    last_good_scan_s: f64,
    last_good_odom_s: f64,
}

impl Staleness {
    fn new(scan_timeout_s: f64, odom_timeout_s: f64) -> Self {
        Self {
            scan_timeout_s,
            odom_timeout_s,
            last_good_scan_s: 0.0,
            last_good_odom_s: 0.0,
        }
    }

    fn delivered(&mut self, msg: &SensorMessage) {
        if msg.faulty {
            return;
        }
        let at = msg.deliver_at.secs();
        match msg.payload {
            SensorPayload::Scan(_) => self.last_good_scan_s = self.last_good_scan_s.max(at),
            SensorPayload::Odometry(_) => self.last_good_odom_s = self.last_good_odom_s.max(at),
            SensorPayload::Imu(_) | SensorPayload::Detections(..) => {}
        }
    }

    /// The moment the input went stale, if it is stale at `now` s (the earliest deadline
    /// passed).
    fn stale_since(&self, now: f64) -> Option<f64> {
        [
            self.last_good_scan_s + self.scan_timeout_s,
            self.last_good_odom_s + self.odom_timeout_s,
        ]
        .into_iter()
        .filter(|&deadline| now > deadline + 1e-9)
        .reduce(f64::min)
    }
}

/// Smallest gap between the footprint and any person's body, m.
fn people_clearance(truth: &TruthFrame, footprint: f64) -> f64 {
    let r = truth.robot.map_from_base.translation();
    truth
        .people
        .iter()
        .map(|p| p.position.distance(r) - p.radius - footprint)
        .fold(f64::INFINITY, f64::min)
}

/// The robot's side of the closed loop: it takes the sensor messages and the operator's
/// clicks and answers each control tick. The stack in process is one; a bridge that puts the
/// messages on a wire to a stack elsewhere (`tagalong-ros-sim`) is another.
pub trait Brain {
    /// One sensor message or operator command.
    fn on_input(&mut self, input: Input) -> Result<(), InputError>;
    /// Called once per control tick before [`Brain::tick`] with the simulator's truth (the
    /// in-process stack ignores it; a bridge paces the run to real time here and shows a test
    /// operator on the wire where the target is).
    fn before_tick(&mut self, _now: Stamp, _truth: &TruthFrame) {}
    /// One control cycle at `now`.
    fn tick(&mut self, now: Stamp) -> TickRecord;
    /// Whether [`Brain::tick`]'s record need keep every sampled candidate; a brain may ignore
    /// `false` (the default does) and record them anyway.
    fn record_samples(&mut self, _on: bool) {}
}

impl<B: Brain + ?Sized> Brain for &mut B {
    fn on_input(&mut self, input: Input) -> Result<(), InputError> {
        (**self).on_input(input)
    }
    fn before_tick(&mut self, now: Stamp, truth: &TruthFrame) {
        (**self).before_tick(now, truth)
    }
    fn tick(&mut self, now: Stamp) -> TickRecord {
        (**self).tick(now)
    }
    fn record_samples(&mut self, on: bool) {
        (**self).record_samples(on)
    }
}

impl Brain for Stack {
    fn on_input(&mut self, input: Input) -> Result<(), InputError> {
        Stack::on_input(self, input)
    }
    fn tick(&mut self, now: Stamp) -> TickRecord {
        Stack::tick(self, now)
    }
    fn record_samples(&mut self, on: bool) {
        self.set_record_samples(on)
    }
}

/// The stack's input for one simulated sensor message; a camera frame also comes back with
/// its truth (for the operator and the evaluation).
pub fn to_input(payload: SensorPayload) -> (Input, Option<(DetectionFrame, CameraTruth)>) {
    match payload {
        SensorPayload::Scan(scan) => (Input::Scan(scan), None),
        SensorPayload::Odometry(o) => (Input::Odometry(o), None),
        SensorPayload::Imu(i) => (Input::Imu(i), None),
        SensorPayload::Detections(frame, truth) => {
            (Input::Detections(frame.clone()), Some((frame, truth)))
        }
    }
}

/// Hand one simulated sensor message to the stack; a camera frame comes back with its truth.
/// A message the stack rejects is counted in its next tick's record (the simulator's hostile
/// data, NaN ranges and all, is part of the test).
pub fn deliver<B: Brain + ?Sized>(
    stack: &mut B,
    payload: SensorPayload,
) -> Option<(DetectionFrame, CameraTruth)> {
    let (input, frame) = to_input(payload);
    let _ = stack.on_input(input);
    frame
}

/// A person's ground-truth trajectory for the tracking metrics: one per entry into the scene
/// (a crowd member who strayed and came back out of sight is a new person to any tracker; the
/// same `id` over both would charge IDF1 for not linking them).
pub fn mot_id(p: &tagalong_sim_sensors::PersonTruth) -> u64 {
    (u64::from(p.entries) << 32) | u64::from(p.id)
}

/// Where the operator clicks to tag `target_id`: the centre of its box in `frame`, if shown.
pub fn target_click(
    frame: &DetectionFrame,
    truth: &CameraTruth,
    target_id: u32,
) -> Option<(f64, f64)> {
    let i = truth
        .detection_person
        .iter()
        .position(|&p| p == Some(target_id))?;
    frame.detections.get(i).map(|d| d.bbox.center())
}

/// What an observer of the closed loop sees after each tick (a live dashboard): the stack
/// itself, to hand it operator inputs (they act on the next tick), this tick's record, the
/// truth, and the latest camera frame with its truth.
pub struct LoopView<'a, B = Stack> {
    pub stack: &'a mut B,
    pub tick: &'a TickRecord,
    pub truth: &'a TruthFrame,
    pub frame: Option<&'a (DetectionFrame, CameraTruth)>,
}

/// Whether the closed loop goes on after an observer saw a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopControl {
    Continue,
    /// End the run now (its output covers the time simulated so far).
    Finish,
}

/// The in-process stack over the world's map and lanes, sharing the run's distance field.
fn in_process_stack(
    cfg: StackConfig,
    world: &World,
    start: Pose2,
    field: &Arc<DistanceField>,
) -> Stack {
    Stack::with_static_field(
        cfg,
        world.grid.clone(),
        world.topo.clone(),
        start,
        field.clone(),
    )
}

/// Run one scenario to the end. `progress` is called with the fraction done now and then.
pub fn run_scenario(
    scenario: &Scenario,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutput, ScenarioError> {
    // Nobody watches the ticks: only the trace reads the records, and it keeps the sampled
    // candidates only with `trace_candidates`.
    run_loop(
        scenario,
        opts,
        in_process_stack,
        progress,
        &mut |_| LoopControl::Continue,
        opts.trace_candidates,
    )
}

/// [`run_scenario`] with an observer called after every tick; it may block (to pace the run
/// at real time, or pause it) and hand the stack operator inputs. The observer never changes
/// a run it only watches: the same seed gives the same run.
pub fn run_scenario_observed(
    scenario: &Scenario,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64),
    observer: &mut dyn FnMut(LoopView<'_>) -> LoopControl,
) -> Result<RunOutput, ScenarioError> {
    run_scenario_with(scenario, opts, in_process_stack, progress, observer)
}

/// [`run_scenario_observed`] with the robot's side of the loop made by `make_brain` from the
/// stack's configuration (the scenario's robot filled in), the world, the true start pose and
/// the world grid's distance field (built once per run; the simulator reads the same one, so
/// an in-process stack need not build its own): the in-process [`Stack`], or a bridge to a
/// stack elsewhere (`tagalong-ros-sim`).
pub fn run_scenario_with<B: Brain>(
    scenario: &Scenario,
    opts: &RunOptions,
    make_brain: impl FnOnce(StackConfig, &World, Pose2, &Arc<DistanceField>) -> B,
    progress: &mut dyn FnMut(f64),
    observer: &mut dyn FnMut(LoopView<'_, B>) -> LoopControl,
) -> Result<RunOutput, ScenarioError> {
    run_loop(scenario, opts, make_brain, progress, observer, true)
}

/// [`run_scenario_with`]; `samples` false tells the brain that no one reads the sampled
/// candidates of its records (it changes no decision, only what the records carry).
fn run_loop<B: Brain>(
    scenario: &Scenario,
    opts: &RunOptions,
    make_brain: impl FnOnce(StackConfig, &World, Pose2, &Arc<DistanceField>) -> B,
    progress: &mut dyn FnMut(f64),
    observer: &mut dyn FnMut(LoopView<'_, B>) -> LoopControl,
    samples: bool,
) -> Result<RunOutput, ScenarioError> {
    let mut scenario = scenario.clone();
    if let Some(d) = opts.duration_s {
        scenario.duration_s = d;
    }
    let world = scenario.resolve_world()?;
    // One distance transform of the map for the whole run: the simulator's walls and sensors,
    // the truth follower and the stack's static map and scan matcher all read it.
    let field = Arc::new(world.grid.distance_field());
    let mut sim =
        Simulator::with_distance_field(&scenario, world.clone(), opts.seed, field.clone())?;
    let footprint = scenario.robot.footprint_radius_m;
    let lidar_cfg = sim.sensors_config().lidar.clone();
    // The operator gives the initial pose (RViz's "2D Pose Estimate"): the true start pose.
    let start = sim.truth().robot.map_from_base;
    // The simulated base is the robot the stack drives: one description of its body.
    let stack_cfg = StackConfig {
        robot: scenario
            .robot
            .description(opts.stack.robot.control_period_s),
        ..opts.stack.clone()
    };
    let period = stack_cfg.robot.control_period_s;
    let mut staleness = Staleness::new(
        stack_cfg.safety.scan_timeout_s,
        stack_cfg.safety.odom_timeout_s,
    );
    let mut stack = make_brain(stack_cfg, &world, start, &field);
    stack.record_samples(samples);
    let mut follower =
        TruthFollower::with_distance_field(&world.grid, scenario.robot.limits, field.clone());

    let mut next_tick = 0.0;
    let mut next_trace = 0.0;
    let mut next_progress = 0.0;
    let mut cmd = Twist::STOP;
    let mut tagged = false;
    let mut operator = Operator::default();
    let mut last_frame: Option<(DetectionFrame, CameraTruth)> = None;
    let mut timeline = Vec::new();
    let mut trace = Vec::new();
    let mut acc = RunAccumulator::default();
    let mut next_mot = 0.0;

    while !sim.is_done() {
        for msg in sim.step(cmd) {
            staleness.delivered(&msg);
            if let Some(frame) = deliver(&mut stack, msg.payload) {
                last_frame = Some(frame);
            }
        }
        let now = sim.now();
        if now.secs() + 1e-9 < next_tick {
            continue;
        }
        next_tick += period;

        stack.before_tick(now, sim.truth());
        let t0 = Instant::now();
        let out = stack.tick(now);
        acc.latency_us(t0.elapsed().as_secs_f64() * 1e6);

        let truth = sim.truth();
        // The operator tags the scenario's target by clicking inside its box (once).
        let retag_due = tagged
            && opts.operator_retags
            && operator.due
            && last_frame
                .as_ref()
                .is_some_and(|(_, ct)| ct.detection_person.contains(&Some(truth.target_id)));
        let first_tag_due = !tagged && now.secs() >= opts.first_tag_s;
        if opts.simulated_operator && (first_tag_due || retag_due) {
            if let Some((frame, ct)) = &last_frame {
                if let Some((u, v)) = target_click(frame, ct, truth.target_id) {
                    let ok = stack.on_input(Input::TagAtPixel { u, v }).is_ok();
                    if ok && tagged {
                        operator.retagged(now.secs());
                    }
                    tagged |= ok;
                }
            }
        }
        let control = observer(LoopView {
            stack: &mut stack,
            tick: &out,
            truth,
            frame: last_frame.as_ref(),
        });
        cmd = match opts.driver {
            Driver::Stack => out.command,
            Driver::Truth => follower.command(truth),
        };

        let target_truth = truth.target().map_or(Point2::ZERO, |p| p.position);
        let robot_truth = truth.robot.map_from_base;
        let stale_since_s = staleness.stale_since(now.secs());
        acc.safety_sample(SafetySample {
            t: now.secs(),
            stale: stale_since_s.is_some(),
            stale_since_s,
            robot_position: robot_truth.translation(),
            robot_speed_mps: cmd.v.abs() + cmd.omega.abs() * footprint,
        });
        acc.localization(out.map_from_base, robot_truth);
        let tracked = is_tracked(out.target.state);
        let person = estimate_person(
            &out,
            truth,
            last_frame.as_ref().map(|(_, ct)| ct),
            opts.eval.reacquire_radius_m,
        );
        if tracked && truth.target_view.observable {
            if let Some(e) = &out.target.estimate {
                acc.visible_target(e.position, target_truth);
            }
        }
        let sample = TimelineSample {
            t: now.secs(),
            observable: truth.target_view.observable,
            target_position: target_truth,
            robot_position: robot_truth.translation(),
            tracked,
            estimate: out.target.estimate.as_ref().map(|e| e.position),
            estimate_person: person,
            target_id: truth.target_id,
            people_clearance_m: people_clearance(truth, footprint),
        };
        if tagged {
            let held = sample.holds_true_target(&opts.eval);
            operator.observe(sample.t, sample.observable, held, &opts.eval);
        }
        timeline.push(sample);
        if now.secs() >= next_mot {
            next_mot += 0.2;
            let robot = truth.robot;
            let gt: Vec<(u64, Point2)> = (0..truth.people.len())
                .filter(|&i| lidar_beams_on(&lidar_cfg, &world.grid, &robot, &truth.people, i) >= 3)
                .map(|i| (mot_id(&truth.people[i]), truth.people[i].position))
                .collect();
            // The tracker's claims of who stands where now: the people it sees, not the
            // coasting memories of people it no longer sees (the ground truth is the people
            // within LiDAR sight; `fusion.seen_max_coast_s`).
            let hyp: Vec<(u64, Point2)> = out
                .people
                .iter()
                .filter(|p| out.seen_people.contains(&p.id))
                .map(|p| (p.id, p.position))
                .collect();
            acc.mot_frame(tagalong_eval::mot::MotFrame { gt, hyp });
            acc.ghost_frame(tagalong_eval::ghosts::GhostFrame {
                t: now.secs(),
                truth: truth.people.iter().map(|p| p.position).collect(),
                hyp: out
                    .people
                    .iter()
                    .map(|p| (p.id, p.position, p.measured))
                    .collect(),
            });
        }
        if now.secs() >= next_trace {
            next_trace += opts.trace_period_s;
            trace.push(TraceSample {
                t: now.secs(),
                robot: robot_truth,
                target: target_truth,
                observable: truth.target_view.observable,
                people: truth
                    .people
                    .iter()
                    .filter(|p| p.id != truth.target_id)
                    .map(|p| p.position)
                    .collect(),
                tick: if opts.trace_candidates {
                    out.clone()
                } else {
                    out.clone_without_samples()
                },
            });
        }
        if now.secs() >= next_progress {
            next_progress += 5.0;
            progress(now.secs() / scenario.duration_s.max(1e-9));
        }
        if control == LoopControl::Finish {
            break;
        }
    }
    progress(1.0);

    let truth = sim.truth();
    let score = score_timeline(&timeline, &opts.eval);
    let metrics = acc.finish(
        RunFacts {
            scenario: scenario.name.clone(),
            seed: opts.seed,
            predictor: opts.stack.predictor,
            driver: opts.driver,
            sim_seconds: truth.stamp.secs(),
            operator_retags: operator.retags,
            collisions: CollisionMetrics {
                people: truth.collisions.people,
                walls: truth.collisions.walls,
                people_robot_moving_towards: truth.collisions.people_robot_moving_towards,
                people_walked_into_robot: truth.collisions.people_walked_into_robot,
            },
            min_clearance_m: sim.min_clearance_so_far(),
        },
        &score,
    );
    Ok(RunOutput {
        metrics,
        trace,
        timeline_score: score,
    })
}

#[cfg(test)]
mod tests {
    use super::mot_id;
    use tagalong_sim_sensors::PersonTruth;

    #[test]
    fn each_entry_is_its_own_ground_truth_trajectory() {
        let first = PersonTruth {
            id: 7,
            position: tagalong_core::Point2::ZERO,
            velocity: tagalong_core::Point2::ZERO,
            radius: 0.2,
            height: 1.7,
            appearance: Vec::new(),
            is_target: false,
            entries: 0,
        };
        let again = PersonTruth {
            entries: 1,
            ..first.clone()
        };
        let other = PersonTruth {
            id: 8,
            ..first.clone()
        };
        // A person who never came back keeps their simulator id.
        assert_eq!(mot_id(&first), 7);
        let ids = [mot_id(&first), mot_id(&again), mot_id(&other)];
        assert!(
            ids[0] != ids[1] && ids[0] != ids[2] && ids[1] != ids[2],
            "{ids:?}"
        );
        assert_eq!(mot_id(&again) & 0xffff_ffff, 7);
    }
}
