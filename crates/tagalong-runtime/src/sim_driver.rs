//! Runs the stack in closed loop against the built-in simulator: messages are delivered when
//! the simulator says they arrive, `tick` runs at the control rate, the command goes back to
//! the simulated base. Beside the loop sits the evaluator's view: ground truth sampled at every
//! tick, next to what the stack reported (the stack never sees it).
//!
//! This is an adapter at the edge of the system, so it is also where the wall clock is read —
//! only to measure the stack's per-tick latency, which never feeds back into the run.

use crate::config::StackConfig;
use crate::stack::{Stack, TickOutput};
use serde::{Deserialize, Serialize};
use std::time::Instant;
use tagalong_core::{Point2, Pose2, Twist};
use tagalong_eval::{score_timeline, EvalConfig, TimelineSample, TimelineScore};
use tagalong_prediction::PredictorKind;
use tagalong_sim::{
    lidar_beams_on, Scenario, ScenarioError, SensorPayload, Simulator, TruthFollower, TruthFrame,
};
use tagalong_sim_sensors::CameraTruth;
use tagalong_tracking::target::TargetState;

/// Who drives the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Driver {
    /// The stack's own command (the real thing).
    #[default]
    Stack,
    /// A placeholder that follows the *true* target (the stack still runs and is evaluated,
    /// but its command is ignored): for evaluating perception and localisation alone.
    Truth,
}

/// How to run one scenario.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub seed: u64,
    pub driver: Driver,
    /// Overrides the scenario's duration, s.
    pub duration_s: Option<f64>,
    pub stack: StackConfig,
    pub eval: EvalConfig,
    /// Period of the recorded trace (for pictures), s. Default 0.2.
    pub trace_period_s: f64,
    /// The simulated operator re-tags the target once an occlusion event has failed (as the
    /// paper's operator did: its "re-tag failures"). Default true; see [`Operator`].
    pub operator_retags: bool,
}

/// The simulated operator (the evaluator's side; the stack never sees the truth it uses).
/// The operator tags the target at the start, and re-tags it when the stack has failed an
/// occlusion event: the target became observable again after ≥ `min_event_s` unobservable,
/// and `reacquire_window_s` later the stack still does not hold it — or the stack has not held
/// it for `retag_timeout_s`. The re-tag is a click on the target's box in the next camera frame
/// that shows it. Without it one loss would go on failing every later occlusion of the run.
#[derive(Debug, Clone, Default)]
struct Operator {
    unobservable_since: Option<f64>,
    reappeared_at: Option<f64>,
    last_held: Option<f64>,
    due: bool,
    retags: usize,
}

impl Operator {
    /// Update with one tick's truth; returns whether a re-tag is due.
    fn observe(&mut self, t: f64, observable: bool, held: bool, cfg: &EvalConfig) -> bool {
        if held {
            self.last_held = Some(t);
            self.reappeared_at = None;
        }
        if !observable {
            self.unobservable_since.get_or_insert(t);
        } else if let Some(since) = self.unobservable_since.take() {
            if t - since >= cfg.min_event_s - 1e-9 && !held {
                self.reappeared_at = Some(t);
            }
        }
        let failed_event = self
            .reappeared_at
            .is_some_and(|r| t - r > cfg.reacquire_window_s);
        let long_unheld = self.last_held.is_some_and(|h| t - h > cfg.retag_timeout_s);
        if failed_event || long_unheld {
            self.due = true;
        }
        self.due
    }

    fn retagged(&mut self, t: f64) {
        self.due = false;
        self.reappeared_at = None;
        self.last_held = Some(t);
        self.retags += 1;
    }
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
        }
    }
}

/// One recorded instant of a run, for pictures and offline analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceSample {
    pub t: f64,
    pub robot: Pose2,
    pub robot_estimate: Pose2,
    pub target: Point2,
    pub target_estimate: Option<Point2>,
    pub target_state: TargetState,
    pub observable: bool,
    pub people: Vec<Point2>,
    /// The predictor's hypotheses (polylines) while the target is lost.
    pub hypotheses: Vec<Vec<Point2>>,
    pub command: Twist,
    pub safety: tagalong_planning::SafetyState,
    pub plan_outcome: tagalong_planning::PlanOutcome,
    /// Rejected candidates by critic, this cycle.
    pub rejections: Vec<(String, usize)>,
}

/// Everything a run produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunOutput {
    pub metrics: RunMetrics,
    pub trace: Vec<TraceSample>,
    pub timeline_score: TimelineScore,
}

/// `metrics.json` (field names are part of the CLI's contract; see docs/evaluation.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    pub scenario: String,
    pub seed: u64,
    pub predictor: PredictorKind,
    pub driver: Driver,
    pub sim_seconds: f64,
    pub occlusions: OcclusionMetrics,
    pub reacquisition: ReacquisitionMetrics,
    pub id_switches: usize,
    pub retag_failures: usize,
    /// Times the simulated operator re-tagged the target after a failed event.
    #[serde(default)]
    pub operator_retags: usize,
    pub collisions: CollisionMetrics,
    pub min_clearance_m: f64,
    pub personal_space_s: f64,
    pub following: FollowingMetrics,
    pub localization: LocalizationMetrics,
    pub tracking: TrackingMetrics,
    /// Wall-clock time of `Stack::tick`, µs — the one non-deterministic block.
    pub tick_latency_us: LatencyMetrics,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OcclusionMetrics {
    pub events: usize,
    pub durations_s: Vec<f64>,
    pub censored: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReacquisitionMetrics {
    pub successes: usize,
    pub failures: usize,
    pub late: usize,
    pub rate: Option<f64>,
    pub times_s: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollisionMetrics {
    pub people: u32,
    pub walls: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowingMetrics {
    pub mean_distance_m: Option<f64>,
    pub time_in_range: Option<f64>,
    pub tracked_fraction: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalizationMetrics {
    /// RMSE of the estimated `map_from_base` position against truth, m.
    pub ate_rmse_m: f64,
    /// RMSE of its heading, degrees.
    pub ate_rmse_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingMetrics {
    /// RMSE of the target estimate while the target is observable and tracked, m.
    pub target_rmse_visible_m: Option<f64>,
    /// Ticks at which the target was observable and tracked.
    pub target_visible_samples: usize,
    /// CLEAR-MOT / IDF1 over every person within LiDAR sight, 0.5 m threshold.
    pub mota: Option<f64>,
    pub motp_m: Option<f64>,
    pub idf1: Option<f64>,
    pub mot_id_switches: usize,
    /// Ghost person tracks (measured > 1 m from every true person for ≥ 1 s,
    /// `tagalong_eval::ghosts`), per minute and in all.
    #[serde(default)]
    pub ghosts_per_min: f64,
    #[serde(default)]
    pub ghost_tracks: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatencyMetrics {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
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
    out: &TickOutput,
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

/// Smallest gap between the footprint and any person's body, m.
fn people_clearance(truth: &TruthFrame, footprint: f64) -> f64 {
    let r = truth.robot.map_from_base.translation();
    truth
        .people
        .iter()
        .map(|p| p.position.distance(r) - p.radius - footprint)
        .fold(f64::INFINITY, f64::min)
}

/// Hand one simulated sensor message to the stack; a camera frame comes back with its truth
/// (for the operator and the evaluation).
pub fn deliver(
    stack: &mut Stack,
    payload: SensorPayload,
) -> Option<(tagalong_core::DetectionFrame, CameraTruth)> {
    match payload {
        SensorPayload::Scan(scan) => stack.on_scan(scan),
        SensorPayload::Odometry(o) => stack.on_odometry(&o),
        SensorPayload::Imu(i) => stack.on_imu(&i),
        SensorPayload::Detections(frame, truth) => {
            stack.on_detections(frame.clone());
            return Some((frame, truth));
        }
    }
    None
}

/// Where the operator clicks to tag `target_id`: the centre of its box in `frame`, if shown.
pub fn target_click(
    frame: &tagalong_core::DetectionFrame,
    truth: &CameraTruth,
    target_id: u32,
) -> Option<(f64, f64)> {
    let i = truth
        .detection_person
        .iter()
        .position(|&p| p == Some(target_id))?;
    frame.detections.get(i).map(|d| d.bbox.center())
}

/// Run one scenario to the end. `progress` is called with the fraction done now and then.
pub fn run_scenario(
    scenario: &Scenario,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutput, ScenarioError> {
    let mut scenario = scenario.clone();
    if let Some(d) = opts.duration_s {
        scenario.duration_s = d;
    }
    let world = scenario.resolve_world()?;
    let mut sim = Simulator::new(&scenario, world.clone(), opts.seed)?;
    let footprint = scenario.robot.footprint_radius_m;
    let lidar_cfg = sim.sensors_config().lidar.clone();
    // The operator gives the initial pose (RViz's "2D Pose Estimate"): the true start pose.
    let start = sim.truth().robot.map_from_base;
    let mut stack = Stack::new(
        opts.stack.clone(),
        world.grid.clone(),
        world.topo.clone(),
        start,
    );
    let mut follower = TruthFollower::new(&world.grid, scenario.robot.limits);

    let period = 1.0 / opts.stack.control_rate_hz.max(1.0);
    let mut next_tick = 0.0;
    let mut next_trace = 0.0;
    let mut next_progress = 0.0;
    let mut cmd = Twist::STOP;
    let mut tagged = false;
    let mut operator = Operator::default();
    let mut last_frame: Option<(tagalong_core::DetectionFrame, CameraTruth)> = None;
    let mut timeline = Vec::new();
    let mut trace = Vec::new();
    let mut latencies = Vec::new();
    let (mut loc_sq, mut loc_th_sq, mut loc_n) = (0.0, 0.0, 0usize);
    let (mut tgt_sq, mut tgt_n) = (0.0, 0usize);
    let mut mot_frames: Vec<tagalong_eval::mot::MotFrame<Point2>> = Vec::new();
    let mut next_mot = 0.0;
    let mut ghost_frames: Vec<tagalong_eval::ghosts::GhostFrame> = Vec::new();

    while !sim.is_done() {
        for msg in sim.step(cmd) {
            if let Some(frame) = deliver(&mut stack, msg.payload) {
                last_frame = Some(frame);
            }
        }
        let now = sim.now();
        if now.secs() + 1e-9 < next_tick {
            continue;
        }
        next_tick += period;

        let t0 = Instant::now();
        let out = stack.tick(now);
        latencies.push(t0.elapsed().as_secs_f64() * 1e6);

        let truth = sim.truth();
        // The operator tags the scenario's target by clicking inside its box (once).
        let retag_due = tagged
            && opts.operator_retags
            && operator.due
            && last_frame
                .as_ref()
                .is_some_and(|(_, ct)| ct.detection_person.contains(&Some(truth.target_id)));
        if !tagged || retag_due {
            if let Some((frame, ct)) = &last_frame {
                if let Some((u, v)) = target_click(frame, ct, truth.target_id) {
                    let ok = stack.tag_at_pixel(u, v);
                    if ok && tagged {
                        operator.retagged(now.secs());
                    }
                    tagged |= ok;
                }
            }
        }
        cmd = match opts.driver {
            Driver::Stack => out.command,
            Driver::Truth => follower.command(truth),
        };

        let target_truth = truth.target().map_or(Point2::ZERO, |p| p.position);
        let robot_truth = truth.robot.map_from_base;
        let d = out
            .map_from_base
            .translation()
            .distance(robot_truth.translation());
        loc_sq += d * d;
        loc_th_sq += tagalong_core::wrap_angle(out.map_from_base.theta - robot_truth.theta).powi(2);
        loc_n += 1;
        let tracked = is_tracked(out.target.state);
        let person = estimate_person(
            &out,
            truth,
            last_frame.as_ref().map(|(_, ct)| ct),
            opts.eval.reacquire_radius_m,
        );
        if tracked && truth.target_view.observable {
            if let Some(e) = &out.target.estimate {
                tgt_sq += e.position.distance(target_truth).powi(2);
                tgt_n += 1;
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
                .map(|i| (truth.people[i].id as u64, truth.people[i].position))
                .collect();
            let hyp: Vec<(u64, Point2)> = out.people.iter().map(|p| (p.id, p.position)).collect();
            mot_frames.push(tagalong_eval::mot::MotFrame { gt, hyp });
            ghost_frames.push(tagalong_eval::ghosts::GhostFrame {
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
                robot_estimate: out.map_from_base,
                target: target_truth,
                target_estimate: out.target.estimate.as_ref().map(|e| e.position),
                target_state: out.target.state,
                observable: truth.target_view.observable,
                people: truth
                    .people
                    .iter()
                    .filter(|p| p.id != truth.target_id)
                    .map(|p| p.position)
                    .collect(),
                hypotheses: out
                    .prediction
                    .as_ref()
                    .map(|p| {
                        p.hypotheses
                            .iter()
                            .map(|h| h.points.iter().map(|tp| tp.position).collect())
                            .collect()
                    })
                    .unwrap_or_default(),
                command: out.command,
                safety: out.safety,
                plan_outcome: out.plan_outcome,
                rejections: out
                    .rejections
                    .iter()
                    .map(|(n, k)| (n.to_string(), *k))
                    .collect(),
            });
        }
        if now.secs() >= next_progress {
            next_progress += 5.0;
            progress(now.secs() / scenario.duration_s.max(1e-9));
        }
    }
    progress(1.0);

    let truth = sim.truth();
    let score = score_timeline(&timeline, &opts.eval);
    let scored = score.scored();
    let successes = score.successes();
    let times: Vec<f64> = score
        .events
        .iter()
        .filter_map(|e| match e.outcome {
            tagalong_eval::EventOutcome::Reacquired { time_s } => Some(time_s),
            _ => None,
        })
        .collect();
    let late = score
        .events
        .iter()
        .filter(|e| matches!(e.outcome, tagalong_eval::EventOutcome::Late { .. }))
        .count();
    let mot = tagalong_eval::mot::evaluate(&mot_frames, tagalong_eval::mot::euclidean, 0.5);
    let ghosts = tagalong_eval::ghosts::ghost_tracks(&ghost_frames, &Default::default());
    let metrics = RunMetrics {
        scenario: scenario.name.clone(),
        seed: opts.seed,
        predictor: opts.stack.predictor,
        driver: opts.driver,
        sim_seconds: truth.stamp.secs(),
        occlusions: OcclusionMetrics {
            events: scored,
            durations_s: score
                .events
                .iter()
                .filter(|e| e.is_scored())
                .map(|e| e.duration)
                .collect(),
            censored: score.events.len() - scored,
        },
        reacquisition: ReacquisitionMetrics {
            successes,
            failures: scored - successes,
            late,
            rate: (scored > 0).then(|| successes as f64 / scored as f64),
            times_s: times,
        },
        id_switches: score.id_switches,
        retag_failures: score.retag_failures(),
        operator_retags: operator.retags,
        collisions: CollisionMetrics {
            people: truth.collisions.people,
            walls: truth.collisions.walls,
        },
        min_clearance_m: sim.min_clearance_so_far(),
        personal_space_s: score.personal_space_violation_s,
        following: FollowingMetrics {
            mean_distance_m: score.following_mean_distance_m,
            time_in_range: score.following_time_in_range,
            tracked_fraction: score.tracked_fraction,
        },
        localization: LocalizationMetrics {
            ate_rmse_m: (loc_sq / loc_n.max(1) as f64).sqrt(),
            ate_rmse_deg: (loc_th_sq / loc_n.max(1) as f64).sqrt().to_degrees(),
        },
        tracking: TrackingMetrics {
            target_rmse_visible_m: (tgt_n > 0).then(|| (tgt_sq / tgt_n as f64).sqrt()),
            target_visible_samples: tgt_n,
            mota: mot.mota.is_finite().then_some(mot.mota),
            motp_m: mot.motp.is_finite().then_some(mot.motp),
            idf1: mot.idf1.is_finite().then_some(mot.idf1),
            mot_id_switches: mot.id_switches,
            ghosts_per_min: ghosts.per_minute,
            ghost_tracks: ghosts.ghost_tracks,
        },
        tick_latency_us: LatencyMetrics {
            p50: tagalong_eval::stats::quantile(&latencies, 0.5).unwrap_or(0.0),
            p99: tagalong_eval::stats::quantile(&latencies, 0.99).unwrap_or(0.0),
            max: latencies.iter().copied().fold(0.0, f64::max),
        },
    };
    Ok(RunOutput {
        metrics,
        trace,
        timeline_score: score,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feed the operator a 10 Hz timeline from a closure (observable, held).
    fn operator_due_at(f: impl Fn(f64) -> (bool, bool)) -> Option<f64> {
        let cfg = EvalConfig::default();
        let mut op = Operator::default();
        (0..1000).map(|k| k as f64 * 0.1).find(|&t| {
            let (observable, held) = f(t);
            op.observe(t, observable, held, &cfg)
        })
    }

    #[test]
    fn the_operator_retags_only_after_a_failed_event() {
        // Hidden 10–13 s, re-acquired at 15 s: no re-tag.
        assert_eq!(
            operator_due_at(|t| (!(10.0..13.0).contains(&t), !(10.0..15.0).contains(&t))),
            None
        );
        // Hidden 10–13 s, never re-acquired: due once the 10 s window after 13 s has passed.
        let due = operator_due_at(|t| (!(10.0..13.0).contains(&t), t < 10.0)).unwrap();
        assert!((due - 23.1).abs() < 0.11, "due at {due}");
        // Never unobservable but never held again (following someone else): due after 30 s.
        let due = operator_due_at(|t| (true, t < 10.0)).unwrap();
        assert!((due - 40.0).abs() < 0.11, "due at {due}");
    }
}
