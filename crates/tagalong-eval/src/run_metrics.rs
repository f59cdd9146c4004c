//! What one closed-loop run scored (`metrics.json`): the run's figures from ground truth,
//! accumulated tick by tick by [`RunAccumulator`] and finished with the event scoring.
//! Field names are part of the CLI's contract (docs/evaluation.md).

use crate::events::{EventOutcome, TimelineScore};
use crate::mot::{self, MotFrame};
use crate::paired::CaseCounts;
use crate::safety::{safety_summary, SafetyConfig, SafetySample, SafetySummary};
use crate::stats::quantile;
use serde::{Deserialize, Serialize};
use tagalong_core::{wrap_angle, Point2, Pose2};
use tagalong_prediction::PredictorKind;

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
    /// Stale-input episodes and how the robot reacted (docs/evaluation.md, "Safety").
    #[serde(default)]
    pub safety: SafetySummary,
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
    /// The scored events that began with the target held, and how many of them were
    /// re-acquired (docs/evaluation.md). `None` in metrics written before it was counted.
    #[serde(default)]
    pub held_at_start: Option<CaseCounts>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CollisionMetrics {
    /// Every contact with a person (the sum of the two below).
    pub people: u32,
    pub walls: u32,
    /// Contacts at which the robot was driving towards the person (docs/evaluation.md).
    #[serde(default)]
    pub people_robot_moving_towards: u32,
    /// Contacts at which it was not: a person walked into a standing, turning or
    /// retreating robot.
    #[serde(default)]
    pub people_walked_into_robot: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowingMetrics {
    pub mean_distance_m: Option<f64>,
    pub time_in_range: Option<f64>,
    pub tracked_fraction: f64,
    /// Stands behind the held target of ≥ 5 s and their total time, s
    /// ([`TimelineScore::stalls`]; 0 in files from before they were counted).
    #[serde(default)]
    pub stalls: usize,
    #[serde(default)]
    pub stall_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalizationMetrics {
    /// RMSE of the estimated `map_from_base` position against truth, m.
    pub ate_rmse_m: f64,
    /// RMSE of its heading, degrees.
    pub ate_rmse_deg: f64,
    /// The error split along and across the true heading (mean signed, mean absolute, RMSE).
    pub track: crate::localization::TrackErrorStats,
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
    /// MOTA's parts: ground-truth instances (everyone within LiDAR sight, sampled at 5 Hz),
    /// misses and false positives (MOTA = 1 − (FN + FP + IDSW) / GT).
    #[serde(default)]
    pub mot_ground_truth: usize,
    #[serde(default)]
    pub mot_false_negatives: usize,
    #[serde(default)]
    pub mot_false_positives: usize,
    /// Ghost person tracks (measured > 1 m from every true person for ≥ 1 s,
    /// [`crate::ghosts`]), per minute and in all.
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

/// What identifies a run and what the simulator counted, for [`RunAccumulator::finish`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunFacts {
    pub scenario: String,
    pub seed: u64,
    pub predictor: PredictorKind,
    pub driver: Driver,
    pub sim_seconds: f64,
    pub operator_retags: usize,
    pub collisions: CollisionMetrics,
    pub min_clearance_m: f64,
}

/// Sums of the per-tick figures of one run: localisation error, target error while visible,
/// CLEAR-MOT frames, tick latencies.
#[derive(Debug, Clone, Default)]
pub struct RunAccumulator {
    loc_sq: f64,
    loc_th_sq: f64,
    loc_n: usize,
    loc_track: crate::localization::TrackErrorAccumulator,
    tgt_sq: f64,
    tgt_n: usize,
    mot_frames: Vec<MotFrame<Point2>>,
    ghost_frames: Vec<crate::ghosts::GhostFrame>,
    latencies_us: Vec<f64>,
    safety: Vec<SafetySample>,
}

impl RunAccumulator {
    /// One tick's localisation: the stack's `map_from_base` against the true pose.
    pub fn localization(&mut self, estimate: Pose2, truth: Pose2) {
        let d = estimate.translation().distance(truth.translation());
        self.loc_sq += d * d;
        self.loc_th_sq += wrap_angle(estimate.theta - truth.theta).powi(2);
        self.loc_n += 1;
        self.loc_track.push(estimate, truth);
    }

    /// One tick's target estimate while the target is observable and tracked.
    pub fn visible_target(&mut self, estimate: Point2, truth: Point2) {
        self.tgt_sq += estimate.distance(truth).powi(2);
        self.tgt_n += 1;
    }

    /// One CLEAR-MOT frame (truth within sensor sight, the stack's tracks).
    /// What every person track claimed at an instant, against every true person (ghosts).
    pub fn ghost_frame(&mut self, frame: crate::ghosts::GhostFrame) {
        self.ghost_frames.push(frame);
    }

    pub fn mot_frame(&mut self, frame: MotFrame<Point2>) {
        self.mot_frames.push(frame);
    }

    /// One tick's staleness sample (for the `safety` block).
    pub fn safety_sample(&mut self, sample: SafetySample) {
        self.safety.push(sample);
    }

    /// One tick's wall-clock latency, µs.
    pub fn latency_us(&mut self, us: f64) {
        self.latencies_us.push(us);
    }

    /// The run's metrics, from these sums and the scored timeline.
    pub fn finish(&self, facts: RunFacts, score: &TimelineScore) -> RunMetrics {
        let scored = score.scored();
        let successes = score.successes();
        let times: Vec<f64> = score
            .events
            .iter()
            .filter_map(|e| match e.outcome {
                EventOutcome::Reacquired { time_s } => Some(time_s),
                _ => None,
            })
            .collect();
        let late = score
            .events
            .iter()
            .filter(|e| matches!(e.outcome, EventOutcome::Late { .. }))
            .count();
        let mot = mot::evaluate(&self.mot_frames, mot::euclidean, 0.5);
        let ghosts = crate::ghosts::ghost_tracks(&self.ghost_frames, &Default::default());
        let lat = &self.latencies_us;
        RunMetrics {
            scenario: facts.scenario,
            seed: facts.seed,
            predictor: facts.predictor,
            driver: facts.driver,
            sim_seconds: facts.sim_seconds,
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
                held_at_start: Some(score.held_at_start()),
            },
            id_switches: score.id_switches,
            retag_failures: score.retag_failures(),
            operator_retags: facts.operator_retags,
            collisions: facts.collisions,
            min_clearance_m: facts.min_clearance_m,
            personal_space_s: score.personal_space_violation_s,
            safety: safety_summary(&self.safety, &SafetyConfig::default()),
            following: FollowingMetrics {
                mean_distance_m: score.following_mean_distance_m,
                time_in_range: score.following_time_in_range,
                tracked_fraction: score.tracked_fraction,
                stalls: score.stalls,
                stall_s: score.stall_s,
            },
            localization: LocalizationMetrics {
                ate_rmse_m: (self.loc_sq / self.loc_n.max(1) as f64).sqrt(),
                ate_rmse_deg: (self.loc_th_sq / self.loc_n.max(1) as f64)
                    .sqrt()
                    .to_degrees(),
                track: self.loc_track.stats(),
            },
            tracking: TrackingMetrics {
                target_rmse_visible_m: (self.tgt_n > 0)
                    .then(|| (self.tgt_sq / self.tgt_n as f64).sqrt()),
                target_visible_samples: self.tgt_n,
                mota: mot.mota.is_finite().then_some(mot.mota),
                motp_m: mot.motp.is_finite().then_some(mot.motp),
                idf1: mot.idf1.is_finite().then_some(mot.idf1),
                mot_id_switches: mot.id_switches,
                mot_ground_truth: mot.num_gt,
                mot_false_negatives: mot.false_negatives,
                mot_false_positives: mot.false_positives,
                ghosts_per_min: ghosts.per_minute,
                ghost_tracks: ghosts.ghost_tracks,
            },
            tick_latency_us: LatencyMetrics {
                p50: quantile(lat, 0.5).unwrap_or(0.0),
                p99: quantile(lat, 0.99).unwrap_or(0.0),
                max: lat.iter().copied().fold(0.0, f64::max),
            },
        }
    }
}
