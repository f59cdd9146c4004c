//! The goal heading critic: facing the goal at the rollout's end, and for `Follow` keeping
//! the target in the camera's field of view.

use super::{Critic, CriticResult, CycleInfo, Rollout};
use crate::follow::bearing;
use crate::goal::GoalView;
use crate::plan::PlannerInput;
use serde::{Deserialize, Serialize};
use tagalong_core::wrap_angle;

/// Heading toward the goal. Raw cost ∈ [0, 2]: |bearing of the goal from the rollout's end
/// pose| / π, plus for `Follow` the fraction of rollout poses from which the predicted target
/// lies outside the camera's field of view (keeps the target in view, paper §III-A).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalHeadingConfig {
    /// Default 1.0.
    pub weight: f64,
}

impl Default for GoalHeadingConfig {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

#[derive(Debug, Clone, Default)]
pub struct GoalHeading {
    cfg: GoalHeadingConfig,
}

impl GoalHeading {
    pub fn new(cfg: GoalHeadingConfig) -> Self {
        Self { cfg }
    }
}

impl Critic for GoalHeading {
    fn name(&self) -> &'static str {
        "GoalHeading"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, _input: &PlannerInput<'_>, _cycle: &CycleInfo<'_>) {}
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        let c = r.cycle;
        let Some(&last) = r.poses.last() else {
            return CriticResult::Cost(0.0);
        };
        let t_end = r.time(r.poses.len() - 1);
        let Some(q) = c.goal.target_at(t_end) else {
            return CriticResult::Cost(0.0);
        };
        let mut raw = 0.0;
        // Facing an aim point we are standing on means nothing.
        if last.translation().distance(q) > c.goal_tolerance_m {
            if let Some(dir) = c.goal_direction(last.translation(), t_end) {
                raw += wrap_angle(dir.angle() - last.theta).abs() / std::f64::consts::PI;
            }
        }
        if matches!(c.goal, GoalView::Follow { .. }) {
            let out = r
                .poses
                .iter()
                .enumerate()
                .skip(1)
                .filter(|(k, pose)| {
                    c.goal
                        .target_at(r.time(*k))
                        .is_some_and(|q| bearing(**pose, q).abs() > c.fov_half_angle_rad)
                })
                .count();
            raw += out as f64 / (r.poses.len().max(2) - 1) as f64;
        }
        CriticResult::Cost(raw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critics::testing::{cost, cycle, input, score};
    use tagalong_core::{Point2, Pose2, PursuitGoal, Twist};

    fn scored(start: Pose2, goal: GoalView, twist: Twist) -> f64 {
        let hold = PursuitGoal::Hold;
        let input = input(start, &hold, &[], None, &[]);
        let mut critic = GoalHeading::new(GoalHeadingConfig::default());
        cost(score(&mut critic, &input, &cycle(start, goal), twist))
    }

    #[test]
    fn prefers_the_rollout_that_ends_facing_the_goal() {
        let left = GoalView::Aim {
            aim: Point2::new(0.0, 3.0),
            is_final: true,
        };
        let straight = scored(Pose2::IDENTITY, left, Twist::new(0.4, 0.0));
        let turning = scored(Pose2::IDENTITY, left, Twist::new(0.2, 0.9));
        assert!(turning < 0.1 && straight > 0.5, "{turning} {straight}");
        assert!(straight <= 1.0, "an aim point alone costs at most 1");
    }

    #[test]
    fn facing_an_aim_point_the_robot_stands_on_costs_nothing() {
        let here = GoalView::Aim {
            aim: Point2::new(0.1, 0.0),
            is_final: true,
        };
        let facing_away = Pose2::new(0.0, 0.0, std::f64::consts::PI);
        assert_eq!(scored(facing_away, here, Twist::STOP), 0.0);
    }

    #[test]
    fn following_costs_losing_the_target_from_view() {
        let ahead = GoalView::Follow {
            position: Point2::new(2.0, 0.0),
            velocity: Point2::ZERO,
            standoff: 1.2,
        };
        let straight = scored(Pose2::IDENTITY, ahead, Twist::new(0.4, 0.0));
        let spin = scored(Pose2::IDENTITY, ahead, Twist::new(0.0, 1.5));
        assert!(straight.abs() < 1e-12, "{straight}");
        // Out of view from 0.4 s on (14 of 17 poses) and facing 2.55 rad away at the end.
        let expected = 14.0 / 17.0 + 2.55 / std::f64::consts::PI;
        assert!((spin - expected).abs() < 1e-9, "{spin} vs {expected}");
    }
}
