//! The goal progress critic: how much nearer the goal a rollout ends.

use super::{Critic, CriticResult, CycleInfo, Rollout};
use crate::goal::GoalView;
use crate::plan::{PlannerInput, RejectReason};
use serde::{Deserialize, Serialize};

/// Progress toward the goal. Raw cost, m: the goal error at the rollout's end minus the error
/// now (negative = progress). The error is the distance to the aim point, or for `Follow`
/// the standoff error against the target's predicted position. For `Follow` it also rejects a
/// rollout that closes in below `FollowConfig::min_distance_m` (a rollout that merely stays
/// put while the target approaches is not rejected: standing still is never the fault).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalProgressConfig {
    /// Per metre. Default 3.0.
    pub weight: f64,
}

impl Default for GoalProgressConfig {
    fn default() -> Self {
        Self { weight: 3.0 }
    }
}

#[derive(Debug, Clone, Default)]
pub struct GoalProgress {
    cfg: GoalProgressConfig,
    /// The goal cost where the robot stands now, with that pose: every rollout of the cycle
    /// starts there.
    start_cost: Option<(tagalong_core::Pose2, f64)>,
}

impl GoalProgress {
    pub fn new(cfg: GoalProgressConfig) -> Self {
        Self {
            cfg,
            start_cost: None,
        }
    }
}

impl Critic for GoalProgress {
    fn name(&self) -> &'static str {
        "GoalProgress"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, _input: &PlannerInput<'_>, cycle: &CycleInfo<'_>) {
        let start = cycle.start;
        self.start_cost = Some((start, cycle.goal_cost(start.translation(), 0.0)));
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        let c = r.cycle;
        let (Some(first), Some(last)) = (r.poses.first(), r.poses.last()) else {
            return CriticResult::Cost(0.0);
        };
        if matches!(c.goal, GoalView::Follow { .. }) {
            for (k, pose) in r.poses.iter().enumerate().skip(1) {
                let t = r.time(k);
                let Some(q) = c.goal.target_at(t) else { break };
                let d = pose.translation().distance(q);
                if d < c.follow_min_distance_m && d < first.translation().distance(q) - 1e-6 {
                    return CriticResult::Reject(RejectReason::TooCloseToTarget {
                        time_s: t,
                        distance_m: d,
                    });
                }
            }
        }
        let t_end = r.time(r.poses.len() - 1);
        let start_cost = match self.start_cost {
            Some((pose, cost)) if pose == *first && pose == c.start => cost,
            _ => c.goal_cost(first.translation(), 0.0),
        };
        CriticResult::Cost(c.goal_cost(last.translation(), t_end) - start_cost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critics::testing::{cost, cycle, input, score};
    use tagalong_core::{Point2, Pose2, PursuitGoal, Twist};

    fn scored(goal: GoalView, twist: Twist) -> CriticResult {
        let hold = PursuitGoal::Hold;
        let input = input(Pose2::IDENTITY, &hold, &[], None, &[]);
        let mut critic = GoalProgress::new(GoalProgressConfig::default());
        score(&mut critic, &input, &cycle(Pose2::IDENTITY, goal), twist)
    }

    #[test]
    fn prefers_the_rollout_ending_nearer_the_goal() {
        let goal = GoalView::Aim {
            aim: Point2::new(3.0, 0.0),
            is_final: true,
        };
        let straight = cost(scored(goal, Twist::new(0.4, 0.0)));
        let arc = cost(scored(goal, Twist::new(0.4, 1.0)));
        let stop = cost(scored(goal, Twist::STOP));
        // Straight at the goal gains the whole 0.68 m travelled.
        assert!((straight + 0.68).abs() < 1e-9, "{straight}");
        assert!(straight < arc && arc < stop, "{straight} {arc} {stop}");
        assert_eq!(stop, 0.0);
        // Driving away costs.
        assert!(cost(scored(goal, Twist::new(-0.1, 0.0))) > 0.0);
    }

    #[test]
    fn following_rejects_closing_in_below_the_minimum_distance() {
        let min = crate::follow::FollowConfig::default().min_distance_m;
        let standing = GoalView::Follow {
            position: Point2::new(1.2, 0.0),
            velocity: Point2::ZERO,
            standoff: 1.2,
        };
        assert!(matches!(
            scored(standing, Twist::new(0.4, 0.0)),
            CriticResult::Reject(RejectReason::TooCloseToTarget { distance_m, .. })
                if distance_m < min
        ));
        assert_eq!(cost(scored(standing, Twist::STOP)), 0.0);
        // The target walks up to the robot: standing still is never the robot's fault.
        let approaching = GoalView::Follow {
            position: Point2::new(1.0, 0.0),
            velocity: Point2::new(-0.3, 0.0),
            standoff: 1.2,
        };
        assert!(matches!(
            scored(approaching, Twist::STOP),
            CriticResult::Cost(_)
        ));
    }
}
