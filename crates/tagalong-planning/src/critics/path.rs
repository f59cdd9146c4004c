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
    /// The cycle's start, the farthest any of its rollout poses gets from it (m), and the
    /// path's segments that can come within `cap_m` of such a pose, in path order.
    start: Point2,
    reach: f64,
    near: Vec<(Point2, Point2)>,
}

impl PathAlignment {
    pub fn new(cfg: PathAlignmentConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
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

    /// `distance_to_path(p).min(cap)`, bit for bit. For a pose within the cycle's reach of
    /// its start only the near segments are measured: a segment farther than reach + cap
    /// (+ 1 µm for rounding) from the start is farther than `cap` from the pose (distance to
    /// a segment is 1-Lipschitz), so it cannot lower `min(·, cap)`; the minimum of the rest
    /// is the same value in any order.
    fn capped_distance(&self, p: Point2, cap: f64) -> f64 {
        if self.path.len() >= 2 && (p - self.start).norm() <= self.reach {
            self.near
                .iter()
                .map(|&(a, b)| point_segment_distance(p, a, b).0)
                .fold(f64::INFINITY, f64::min)
                .min(cap)
        } else {
            self.distance_to_path(p).min(cap)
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
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>) {
        match input.goal {
            PursuitGoal::Path { points } => {
                remaining_path(points, input.stamp.secs(), &mut self.path)
            }
            _ => self.path.clear(),
        }
        self.start = cycle.start.translation();
        self.reach = if cycle.reach_m.is_finite() && self.start.is_finite() {
            cycle.reach_m.max(0.0) + 1e-9
        } else {
            -1.0
        };
        let within = self.reach + self.cfg.cap_m.max(0.0) + 1e-6;
        let start = self.start;
        self.near.clear();
        self.near.extend(
            self.path
                .windows(2)
                .map(|s| (s[0], s[1]))
                .filter(|&(a, b)| point_segment_distance(start, a, b).0 <= within),
        );
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        if self.path.is_empty() || r.poses.len() < 2 {
            return CriticResult::Cost(0.0);
        }
        let cap = self.cfg.cap_m.max(0.0);
        let sum: f64 = r.poses[1..]
            .iter()
            .map(|p| self.capped_distance(p.translation(), cap))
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
    fn the_near_segments_give_the_full_paths_capped_distance_bit_for_bit() {
        let mut next = tagalong_core::test_rng::xorshift_below(31);
        let mut coord = |scale: f64| (next(2_000_001) as f64 / 1e6 - 1.0) * scale;
        for case in 0..400 {
            let start = Pose2::new(coord(5.0), coord(5.0), coord(3.1));
            let n = 2 + (coord(1.0).abs() * 40.0) as usize;
            let mut at = start.translation() + Point2::new(coord(3.0), coord(3.0));
            let points: Vec<TimedPoint> = (0..n)
                .map(|k| {
                    at = at + Point2::new(coord(0.6), coord(0.6));
                    TimedPoint {
                        stamp: Stamp::from_secs(k as f64 * 0.2),
                        position: at,
                    }
                })
                .collect();
            let goal = PursuitGoal::Path { points };
            let input = input(start, &goal, &[], None, &[]);
            let view = GoalView::Aim {
                aim: at,
                is_final: false,
            };
            let cyc = cycle(start, view);
            let mut critic = PathAlignment::new(PathAlignmentConfig {
                cap_m: [1.0, 0.3, 0.0, 2.5][case % 4],
                ..PathAlignmentConfig::default()
            });
            critic.prepare(&input, &cyc);
            let cap = critic.cfg.cap_m;
            for _ in 0..40 {
                // Within the cycle's reach of the start, and now and then beyond it.
                let r = coord(1.0).abs() * cyc.reach_m * if coord(1.0) > 0.9 { 3.0 } else { 1.0 };
                let p = start.translation() + Point2::from_angle(coord(3.2)) * r;
                let want = critic.distance_to_path(p).min(cap);
                assert_eq!(
                    critic.capped_distance(p, cap).to_bits(),
                    want.to_bits(),
                    "case {case}"
                );
            }
        }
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
