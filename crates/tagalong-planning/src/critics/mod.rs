//! Trajectory critics, after Nav2 DWB's: each critic is prepared once per cycle
//! ([`Critic::prepare`]), scores every rollout ([`Critic::score`]) and may look at the result
//! ([`Critic::debrief`]). A critic either returns a raw cost (lower is better; its meaning is
//! documented per critic and recorded for the dashboard) or rejects the rollout with a reason.
//! The planner multiplies each raw cost by the critic's weight and sums.
//!
//! Clearance critics reject on contact with the 0.45 m circular footprint (paper §IV-A), and
//! keep a small padding beyond it (`score_clearance`).
//!
//! One file per critic, each with its config and its contract tests: [`obstacle`] (scan
//! points), [`static_map`] (distance field), [`people`] (predicted people), [`progress`],
//! [`heading`], [`path`], [`speed`]. The critics read the plan types of [`crate::plan`] and
//! know nothing of the planner that calls them.

pub mod heading;
pub mod obstacle;
pub mod path;
pub mod people;
pub mod progress;
pub mod speed;
pub mod static_map;

pub use heading::{GoalHeading, GoalHeadingConfig};
pub use obstacle::{ObstacleClearance, ObstacleClearanceConfig};
pub use path::{PathAlignment, PathAlignmentConfig};
pub use people::{PeopleClearance, PeopleClearanceConfig};
pub use progress::{GoalProgress, GoalProgressConfig};
pub use speed::{Speed, SpeedConfig};
pub use static_map::{StaticMapClearance, StaticMapClearanceConfig};

use crate::goal::GoalView;
use crate::navfn::NavField;
use crate::plan::{Plan, PlannerInput, RejectReason};
use serde::{Deserialize, Serialize};
use tagalong_core::{Point2, Pose2, Twist, VelocityLimits};

/// One candidate's rollout: constant `twist` from the current pose; `poses[k]` is the base in
/// the map frame `k * dt` seconds after the cycle's stamp (`poses[0]` is the current pose).
#[derive(Debug, Clone, Copy)]
pub struct Rollout<'a> {
    pub twist: Twist,
    pub poses: &'a [Pose2],
    /// `(sin, cos)` of each pose's heading (`headings[k]` for `poses[k]`), each within 1e-12
    /// of `poses[k].theta.sin_cos()`, or empty when not known. Critics use them only to
    /// decide what the exact computation would decide with a wide margin.
    pub headings: &'a [(f64, f64)],
    /// s
    pub dt: f64,
    /// The cycle this rollout belongs to.
    pub cycle: &'a CycleInfo<'a>,
}

impl Rollout<'_> {
    /// Time of pose `k` after the cycle's stamp, s.
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.dt
    }
}

/// A critic's verdict on one rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CriticResult {
    /// Raw cost, lower is better (units per critic).
    Cost(f64),
    Reject(RejectReason),
}

/// What the planner worked out once per cycle and shares with every critic.
#[derive(Debug, Clone, Copy)]
pub struct CycleInfo<'a> {
    pub goal: GoalView,
    /// The local navigation function toward an aim point, or toward a followed target with
    /// `NavConfig::follow` (else `None` when following; `None` when disabled): progress,
    /// heading and the speed wanted are measured along it.
    pub nav: Option<&'a NavField>,
    /// The robot now, map frame.
    pub start: Pose2,
    /// Rollout step, s.
    pub dt: f64,
    /// Rollout length, s.
    pub horizon_s: f64,
    /// Farthest any rollout of this cycle's window travels, m (prefilter radius).
    pub reach_m: f64,
    /// Radius of the circular footprint, m.
    pub footprint_radius_m: f64,
    pub limits: VelocityLimits,
    /// Within this distance an aim point counts as reached, m.
    pub goal_tolerance_m: f64,
    /// Never close in on a followed target below this, m.
    pub follow_min_distance_m: f64,
    /// Half-angle of the camera's usable field of view, rad.
    pub fov_half_angle_rad: f64,
}

impl CycleInfo<'_> {
    /// The followed target's speed away from the robot now (its velocity along the line
    /// from the robot to it), m/s; 0 for other goals or a target where the robot stands.
    pub fn target_speed_away(&self) -> f64 {
        match self.goal {
            GoalView::Follow {
                position, velocity, ..
            } => (position - self.start.translation())
                .normalized()
                .map_or(0.0, |u| velocity.dot(u)),
            _ => 0.0,
        }
    }

    /// Path cost to the goal from `p` at time `t`: along the navigation function when there is
    /// one, else the goal's own error (straight-line distance or standoff error). For `Follow`
    /// along the function, the standoff error at `t`: |path cost to where the target is now +
    /// how far it walks away from the robot by `t` − standoff|. The function leads to where
    /// the target is now (its prediction `t` ahead is often in a wall), so without the
    /// target's own progress a robot `t` ahead would be judged against a target that stood
    /// still, and trail a walking one by its speed × `t` (0.5 m at 0.3 m/s over 1.7 s).
    pub fn goal_cost(&self, p: Point2, t: f64) -> f64 {
        let along = self.nav.and_then(|nav| nav.cost_at(p));
        match (self.goal, along) {
            (GoalView::Follow { standoff, .. }, Some(c)) => {
                (c + self.target_speed_away() * t - standoff).abs()
            }
            (_, Some(c)) => c,
            (_, None) => self.goal.error(p, t),
        }
    }

    /// How far the followed target, where it is now, is from `p`: along the navigation
    /// function when there is one, else in a straight line. `None` unless the goal is
    /// `Follow`.
    pub fn follow_distance(&self, p: Point2) -> Option<f64> {
        let GoalView::Follow { position, .. } = self.goal else {
            return None;
        };
        Some(
            self.nav
                .and_then(|nav| nav.cost_at(p))
                .unwrap_or_else(|| p.distance(position)),
        )
    }

    /// The direction in which the goal lies from `p` at time `t`: the navigation function's
    /// descent, else straight at the goal.
    pub fn goal_direction(&self, p: Point2, t: f64) -> Option<Point2> {
        self.nav
            .and_then(|nav| nav.descent(p))
            .or_else(|| self.goal.target_at(t).and_then(|q| (q - p).normalized()))
    }
}

/// A trajectory critic (Nav2 DWB's `TrajectoryCritic`, without ROS or exceptions).
pub trait Critic {
    /// Stable name shown on the dashboard and in `Verdict::Rejected`.
    fn name(&self) -> &'static str;
    /// Weight multiplying the raw cost.
    fn weight(&self) -> f64;
    /// Called once per cycle before any `score`: prefilter inputs, cache per-cycle values.
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>);
    /// Score one rollout. Pure: the planner may call it in any order of rollouts, and (when
    /// it short-circuits) for rollouts an earlier critic would have rejected.
    fn score(&self, rollout: &Rollout<'_>) -> CriticResult;
    /// The least raw cost `score` gives any rollout of this cycle, if the critic knows one
    /// and is worth skipping: the planner's short-circuit evaluation
    /// (`DwaConfig::short_circuit`) skips a critic with a floor on candidates that cannot
    /// win even at it, and scores critics without one on every candidate, first. Default
    /// `None` (a cheap critic keeps it, to be always scored and tighten the bound).
    fn cost_floor(&self) -> Option<f64> {
        None
    }
    /// Called once per cycle after the choice (statistics, adaptation). Default: nothing.
    fn debrief(&mut self, _plan: &Plan) {}
}

/// Weights and parameters of all critics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct CriticsConfig {
    pub obstacle: ObstacleClearanceConfig,
    pub static_map: StaticMapClearanceConfig,
    pub people: PeopleClearanceConfig,
    pub progress: GoalProgressConfig,
    pub heading: GoalHeadingConfig,
    pub path: PathAlignmentConfig,
    pub speed: SpeedConfig,
}

/// Score a rollout by its smallest clearance (`clearance_of` each pose, `None` = not
/// known there), keeping `padding` m of clearance beyond contact.
///
/// A pose is inadmissible when its clearance is below `min(padding, clearance now)`, or when
/// it is in contact and closer than now. So a robot that stands clear of the padding never
/// enters it, and one that stands inside it (a person stepped in, the estimate moved) may turn
/// in place or back off but never get closer: rejection never traps the robot where it stands.
/// The padding absorbs what the rollout does not model (localisation error, the wheels' ramp
/// towards the command, scan noise); contact itself is `clearance ≤ 0`.
fn score_clearance(
    r: &Rollout<'_>,
    margin: f64,
    padding: f64,
    clearance_of: impl Fn(&Pose2) -> Option<f64>,
) -> CriticResult {
    let rule = ContactRule::new(r.poses.first().and_then(&clearance_of), padding);
    let mut min_clear = f64::INFINITY;
    for (k, pose) in r.poses.iter().enumerate() {
        let Some(clear) = clearance_of(pose) else {
            continue;
        };
        if let Some(reject) = rule.reject(clear, r.time(k)) {
            return reject;
        }
        min_clear = min_clear.min(clear);
    }
    CriticResult::Cost(clearance_cost(min_clear, margin))
}

/// `score_clearance`'s admission rule for one rollout, from the clearance now (its first
/// pose's; `None` or NaN counts as clear) and the padding.
#[derive(Debug, Clone, Copy)]
struct ContactRule {
    /// The clearance now, m.
    now: f64,
    /// A pose below this clearance is inadmissible, m: `min(padding, now)`.
    floor: f64,
}

impl ContactRule {
    fn new(now: Option<f64>, padding: f64) -> Self {
        let now = now.filter(|c| !c.is_nan()).unwrap_or(f64::INFINITY);
        Self {
            now,
            floor: padding.max(0.0).min(now),
        }
    }

    /// The rejection of a pose `time_s` into the rollout with clearance `clear`, if it is
    /// inadmissible: below the floor, in contact and closer than now, or NaN.
    fn reject(&self, clear: f64, time_s: f64) -> Option<CriticResult> {
        let inadmissible =
            clear < self.floor || (clear <= 0.0 && clear < self.now) || clear.is_nan();
        inadmissible.then_some(CriticResult::Reject(RejectReason::Contact {
            time_s,
            clearance_m: clear,
        }))
    }
}

/// Linear cost of a clearance: 1 at contact, 0 beyond `margin`.
fn clearance_cost(clearance: f64, margin: f64) -> f64 {
    if margin > 0.0 {
        ((margin - clearance) / margin).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// A clearance critic's [`Critic::cost_floor`]: the cost of the clearance where the robot
/// stands (every rollout starts there and costs its least clearance); 0 when that clearance
/// is NaN (such a rollout is rejected, and no cost is below 0).
fn cost_floor_at(clearance_now: f64, margin: f64) -> f64 {
    let cost = clearance_cost(clearance_now, margin);
    if cost >= 0.0 {
        cost
    } else {
        0.0
    }
}

/// Small fixtures for the critics' contract tests: a cycle with the planner's default
/// numbers, and straight or arced rollouts scored the way the planner scores them.
#[cfg(test)]
pub(crate) mod testing {
    use super::{Critic, CriticResult, CycleInfo, Rollout};
    use crate::follow::FollowConfig;
    use crate::goal::GoalView;
    use crate::plan::PlannerInput;
    use tagalong_core::{
        DistanceField, Point2, Pose2, PursuitGoal, Stamp, TrackedPerson, Twist, VelocityLimits,
    };

    /// Rollout step, s (the planner's default).
    pub const DT: f64 = 0.1;
    /// Rollout steps (1.7 s, the planner's default horizon).
    pub const STEPS: usize = 17;

    /// The cycle of a robot at `start` pursuing `goal`, default limits and footprint.
    pub fn cycle(start: Pose2, goal: GoalView) -> CycleInfo<'static> {
        let follow = FollowConfig::default();
        let limits = VelocityLimits::default();
        CycleInfo {
            goal,
            nav: None,
            start,
            dt: DT,
            horizon_s: STEPS as f64 * DT,
            reach_m: limits.v_max * STEPS as f64 * DT,
            footprint_radius_m: 0.45,
            limits,
            goal_tolerance_m: 0.25,
            follow_min_distance_m: follow.min_distance_m,
            fov_half_angle_rad: follow.fov_half_angle(),
        }
    }

    /// A planner input at `t = 0` with only the given obstacles, field and people.
    pub fn input<'a>(
        start: Pose2,
        goal: &'a PursuitGoal,
        obstacles_in_map: &'a [Point2],
        static_map: Option<&'a DistanceField>,
        people: &'a [TrackedPerson],
    ) -> PlannerInput<'a> {
        PlannerInput {
            stamp: Stamp(0.0),
            map_from_base: start,
            current: Twist::STOP,
            goal,
            obstacles_in_map,
            static_map,
            people,
        }
    }

    /// Poses along the constant arc `twist` from `start` (unicycle, exact arcs).
    pub fn arc(start: Pose2, twist: Twist) -> Vec<Pose2> {
        (0..=STEPS)
            .map(|k| {
                let t = k as f64 * DT;
                let th = start.theta + twist.omega * t;
                let (dx, dy) = if twist.omega.abs() < 1e-9 {
                    (
                        twist.v * t * start.theta.cos(),
                        twist.v * t * start.theta.sin(),
                    )
                } else {
                    let r = twist.v / twist.omega;
                    (
                        r * (th.sin() - start.theta.sin()),
                        -r * (th.cos() - start.theta.cos()),
                    )
                };
                Pose2::new(start.x + dx, start.y + dy, tagalong_core::wrap_angle(th))
            })
            .collect()
    }

    /// Prepare `critic` for the cycle and score the rollout of `twist`.
    pub fn score(
        critic: &mut dyn Critic,
        input: &PlannerInput<'_>,
        cycle: &CycleInfo<'_>,
        twist: Twist,
    ) -> CriticResult {
        critic.prepare(input, cycle);
        let poses = arc(cycle.start, twist);
        let headings: Vec<(f64, f64)> = poses.iter().map(|p| p.theta.sin_cos()).collect();
        critic.score(&Rollout {
            twist,
            poses: &poses,
            headings: &headings,
            dt: DT,
            cycle,
        })
    }

    /// The raw cost, panicking on a rejection.
    pub fn cost(result: CriticResult) -> f64 {
        match result {
            CriticResult::Cost(c) => c,
            CriticResult::Reject(r) => panic!("rejected: {r:?}"),
        }
    }

    /// A person standing (or walking at `velocity`) at `position`.
    pub fn person(id: u64, position: Point2, velocity: Point2) -> TrackedPerson {
        TrackedPerson {
            id,
            position,
            heading: velocity.angle(),
            speed: velocity.norm(),
            position_cov: [0.01, 0.0, 0.01],
            measured: true,
        }
    }
}
