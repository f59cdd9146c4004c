//! What one tick saw and decided, as owned, serialisable data: the one shape in which data
//! leaves the stack. The closed loop's trace, a dashboard and a recorder all consume a
//! [`TickRecord`]; a replay reads it back (`Deserialize`).
//!
//! Critic names are `Cow<'static, str>`: borrowed from the planner's static names while the
//! stack runs (no allocation per candidate), owned when a record is read back.

use crate::input::InputError;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use tagalong_core::{Pose2, PursuitGoal, ReacquisitionPrior, Stamp, TrackedPerson, Twist};
use tagalong_planning::{
    Candidate, DynamicWindow, Plan, PlanOutcome, RejectReason, SafetyState, Verdict,
};
use tagalong_prediction::{Hypothesis, Prediction, PursuitMode};
use tagalong_tracking::target::TargetReport;

/// One control cycle: the command, why, and everything the stack believed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TickRecord {
    pub stamp: Stamp,
    /// The command sent to the base.
    pub command: Twist,
    /// The safety supervisor's verdict on this cycle.
    pub safety: SafetyState,
    /// The stack's belief of where the robot is.
    pub map_from_base: Pose2,
    /// The target, its state and its estimate.
    pub target: TargetReport,
    /// What the planner was asked to pursue.
    pub goal: PursuitGoal,
    /// Everyone tracked (map frame).
    pub people: Vec<TrackedPerson>,
    /// Ids of the `people` the LiDAR sees now (`fusion.seen_max_coast_s`); the rest coast on
    /// their EKF prediction (a memory the planner keeps, not a detection).
    #[serde(default)]
    pub seen_people: Vec<u64>,
    /// The predictor's hypotheses (with weights) while the target is lost.
    pub prediction: Option<PredictionRecord>,
    /// The planner's decision, its chosen and sampled trajectories with critic scores.
    pub plan: PlanRecord,
    /// Inputs rejected since the previous tick, by kind.
    pub rejected_inputs: InputCounts,
    /// The person the robot turned to look at this tick (`[look]`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub glance: Option<u64>,
}

impl TickRecord {
    /// `TickRecord { plan: self.plan.clone().without_samples(), ..self.clone() }`, without
    /// cloning the sampled candidates first.
    pub fn clone_without_samples(&self) -> Self {
        Self {
            stamp: self.stamp,
            command: self.command,
            safety: self.safety,
            map_from_base: self.map_from_base,
            target: self.target.clone(),
            goal: self.goal.clone(),
            people: self.people.clone(),
            seen_people: self.seen_people.clone(),
            prediction: self.prediction.clone(),
            plan: self.plan.clone_without_samples(),
            rejected_inputs: self.rejected_inputs,
            glance: self.glance,
        }
    }
}

/// The predictor's output while the target is lost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictionRecord {
    pub mode: PursuitMode,
    /// Weighted hypotheses (weights sum to 1), each a timed polyline.
    pub hypotheses: Vec<Hypothesis>,
    /// The re-acquisition prior handed to the tracker this tick (for the event analysis:
    /// did it cover the person when they reappeared?).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior: Option<ReacquisitionPrior>,
}

impl PredictionRecord {
    pub fn from_prediction(p: &Prediction) -> Self {
        Self {
            mode: p.mode,
            hypotheses: p.hypotheses.clone(),
            prior: p.prior.clone(),
        }
    }
}

/// What the planner decided this cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    pub outcome: PlanOutcome,
    /// The dynamic window of this cycle.
    pub window: DynamicWindow,
    /// The candidate driven (None when holding or nothing was admissible).
    pub chosen: Option<CandidateRecord>,
    /// Rejected candidates by critic, in order of first rejection.
    pub rejections: Vec<(Cow<'static, str>, usize)>,
    /// Candidates not judged to the end because they could not beat the chosen one
    /// (`Verdict::Outscored`; their rejections, if any, are not in `rejections`). Not
    /// written when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub outscored: usize,
    /// Every sampled candidate, the chosen one included (in `sampled_chosen`'s place). A
    /// writer may drop them to keep a file small ([`PlanRecord::without_samples`]).
    pub sampled: Vec<CandidateRecord>,
    /// Index of the chosen candidate in `sampled` (None when dropped or none chosen).
    pub sampled_chosen: Option<usize>,
}

impl PlanRecord {
    pub fn from_plan(plan: &Plan) -> Self {
        let rejections = rejections_of(plan);
        let sampled: Vec<CandidateRecord> = plan
            .candidates
            .iter()
            .map(CandidateRecord::from_candidate)
            .collect();
        Self {
            outcome: plan.outcome,
            window: plan.window,
            chosen: plan.chosen.and_then(|i| sampled.get(i).cloned()),
            rejections,
            outscored: outscored_of(plan),
            sampled,
            sampled_chosen: plan.chosen,
        }
    }

    /// `PlanRecord::from_plan(plan).without_samples()`, without building (and dropping) a
    /// record of every sampled candidate: only the chosen one is copied.
    pub fn from_plan_without_samples(plan: &Plan) -> Self {
        Self {
            outcome: plan.outcome,
            window: plan.window,
            chosen: plan
                .chosen
                .and_then(|i| plan.candidates.get(i))
                .map(CandidateRecord::from_candidate),
            rejections: rejections_of(plan),
            outscored: outscored_of(plan),
            sampled: Vec::new(),
            sampled_chosen: None,
        }
    }

    /// `self.clone().without_samples()`, without cloning the samples first.
    pub fn clone_without_samples(&self) -> Self {
        Self {
            outcome: self.outcome,
            window: self.window,
            chosen: self.chosen.clone(),
            rejections: self.rejections.clone(),
            outscored: self.outscored,
            sampled: Vec::new(),
            sampled_chosen: None,
        }
    }

    /// The record without the sampled candidates (the chosen one stays).
    pub fn without_samples(mut self) -> Self {
        self.sampled = Vec::new();
        self.sampled_chosen = None;
        self
    }
}

/// Rejected candidates by critic, in order of first rejection.
fn rejections_of(plan: &Plan) -> Vec<(Cow<'static, str>, usize)> {
    let mut rejections: Vec<(Cow<'static, str>, usize)> = Vec::new();
    for c in &plan.candidates {
        if let Verdict::Rejected { critic, .. } = c.verdict {
            match rejections.iter_mut().find(|(n, _)| *n == critic) {
                Some(r) => r.1 += 1,
                None => rejections.push((Cow::Borrowed(critic), 1)),
            }
        }
    }
    rejections
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// How many candidates were outscored (not judged to the end).
fn outscored_of(plan: &Plan) -> usize {
    plan.candidates
        .iter()
        .filter(|c| matches!(c.verdict, Verdict::Outscored { .. }))
        .count()
}

/// One sampled (v, ω), its rollout and its critics' scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateRecord {
    pub twist: Twist,
    /// Map-frame poses every `rollout_dt_s` from now.
    pub trajectory: Vec<Pose2>,
    /// The critics that ran, in order (a rejecting critic ends the list).
    pub scores: Vec<CriticScoreRecord>,
    pub verdict: VerdictRecord,
}

impl CandidateRecord {
    pub fn from_candidate(c: &Candidate) -> Self {
        Self {
            twist: c.twist,
            trajectory: c.trajectory.clone(),
            scores: c
                .scores
                .iter()
                .map(|s| CriticScoreRecord {
                    critic: Cow::Borrowed(s.critic),
                    raw: s.raw,
                    weight: s.weight,
                })
                .collect(),
            verdict: match c.verdict {
                Verdict::Admissible { total } => VerdictRecord::Admissible { total },
                Verdict::Rejected { critic, reason } => VerdictRecord::Rejected {
                    critic: Cow::Borrowed(critic),
                    reason,
                },
                Verdict::Outscored { bound } => VerdictRecord::Outscored { bound },
            },
        }
    }
}

/// One critic's raw cost and weight for a candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriticScoreRecord {
    pub critic: Cow<'static, str>,
    pub raw: f64,
    pub weight: f64,
}

/// Whether a candidate could be chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum VerdictRecord {
    /// Every critic accepted; `total` = Σ weight × raw.
    Admissible { total: f64 },
    Rejected {
        critic: Cow<'static, str>,
        reason: RejectReason,
    },
    /// Not judged to the end: its total is at least `bound`, above the chosen one's.
    Outscored { bound: f64 },
}

/// Inputs rejected, by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct InputCounts {
    pub scans: u32,
    pub odometry: u32,
    pub imu: u32,
    pub detections: u32,
    pub tags: u32,
    pub initial_poses: u32,
}

impl InputCounts {
    pub(crate) fn count(&mut self, e: &InputError) {
        let n = match e {
            InputError::Scan | InputError::PointCloud => &mut self.scans,
            InputError::Odometry(_) => &mut self.odometry,
            InputError::Imu(_) => &mut self.imu,
            InputError::Detections => &mut self.detections,
            InputError::Tag(_) => &mut self.tags,
            InputError::InitialPose => &mut self.initial_poses,
        };
        *n = n.saturating_add(1);
    }

    /// Total rejected.
    pub fn total(&self) -> u32 {
        self.scans
            .saturating_add(self.odometry)
            .saturating_add(self.imu)
            .saturating_add(self.detections)
            .saturating_add(self.tags)
            .saturating_add(self.initial_poses)
    }
}
