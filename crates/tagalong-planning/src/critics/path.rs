//! The path alignment critic: staying on a `Path` goal's remaining path.

use super::{Critic, CriticResult, CycleInfo, Rollout};
use crate::goal::remaining_path;
use crate::plan::PlannerInput;
use serde::{Deserialize, Serialize};
use tagalong_core::{point_segment_distance, Point2, PursuitGoal};

/// Alignment with a `Path` goal. Raw cost, m: the mean distance of the rollout's poses to the
/// remaining path, each capped at `cap_m`. Zero for other goals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PathAlignmentConfig {
    /// Per metre. Default 1.0.
    pub weight: f64,
    /// Largest distance counted per pose, m. Default 1.0.
    pub cap_m: f64,
}

impl Default for PathAlignmentConfig {
    fn default() -> Self {
        Self {
            weight: 1.0,
            cap_m: 1.0,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct PathAlignment {
    cfg: PathAlignmentConfig,
    path: Vec<Point2>,
}

impl PathAlignment {
    pub fn new(cfg: PathAlignmentConfig) -> Self {
        Self {
            cfg,
            path: Vec::new(),
        }
    }

    fn distance_to_path(&self, p: Point2) -> f64 {
        match self.path.as_slice() {
            [] => 0.0,
            [only] => p.distance(*only),
            path => path
                .windows(2)
                .map(|s| point_segment_distance(p, s[0], s[1]).0)
                .fold(f64::INFINITY, f64::min),
        }
    }
}

impl Critic for PathAlignment {
    fn name(&self) -> &'static str {
        "PathAlignment"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, input: &PlannerInput<'_>, _cycle: &CycleInfo<'_>) {
        match input.goal {
            PursuitGoal::Path { points } => {
                remaining_path(points, input.stamp.secs(), &mut self.path)
            }
            _ => self.path.clear(),
        }
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        if self.path.is_empty() || r.poses.len() < 2 {
            return CriticResult::Cost(0.0);
        }
        let cap = self.cfg.cap_m.max(0.0);
        let sum: f64 = r.poses[1..]
            .iter()
            .map(|p| self.distance_to_path(p.translation()).min(cap))
            .sum();
        CriticResult::Cost(sum / (r.poses.len() - 1) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critics::testing::{cost, cycle, input, score};
    use crate::goal::GoalView;
    use tagalong_core::{Pose2, Stamp, TimedPoint, Twist};

    /// A path along y = `y`, 0.4 m/s in x from t = 0.
    fn path(y: f64) -> PursuitGoal {
        PursuitGoal::Path {
            points: (0..=10)
                .map(|k| TimedPoint {
                    stamp: Stamp::from_secs(k as f64),
                    position: Point2::new(0.4 * k as f64, y),
                })
                .collect(),
        }
    }

    fn scored(goal: &PursuitGoal, twist: Twist) -> f64 {
        let input = input(Pose2::IDENTITY, goal, &[], None, &[]);
        let view = GoalView::Aim {
            aim: Point2::new(0.4, 0.0),
            is_final: false,
        };
        let mut critic = PathAlignment::new(PathAlignmentConfig::default());
        cost(score(
            &mut critic,
            &input,
            &cycle(Pose2::IDENTITY, view),
            twist,
        ))
    }

    #[test]
    fn prefers_the_rollout_that_stays_on_the_path() {
        let on_path = path(0.0);
        let along = scored(&on_path, Twist::new(0.4, 0.0));
        let leaving = scored(&on_path, Twist::new(0.4, 1.2));
        assert!(along.abs() < 1e-12, "{along}");
        assert!(leaving > 0.1, "{leaving}");
    }

    #[test]
    fn each_pose_counts_at_most_the_cap_and_other_goals_cost_nothing() {
        // The path is 5 m away: every pose is capped at 1 m.
        assert!((scored(&path(5.0), Twist::new(0.4, 0.0)) - 1.0).abs() < 1e-12);
        let point = PursuitGoal::Point {
            position: Point2::new(0.0, 5.0),
        };
        assert_eq!(scored(&point, Twist::new(0.4, 0.0)), 0.0);
    }
}
