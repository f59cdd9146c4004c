//! The speed critic: the forward speed the goal asks for.

use super::{Critic, CriticResult, CycleInfo, Rollout};
use crate::follow::bearing;
use crate::goal::GoalView;
use crate::plan::PlannerInput;
use serde::{Deserialize, Serialize};

/// Speed preference. Raw cost ∈ [0, 1]: |v − v_desired| / v_max. Far from an aim point the
/// desired speed is v_max, falling linearly inside `slowdown_m`; when following it is the
/// target's speed away from us plus `gap_gain_per_s` × (distance − standoff). Both are scaled
/// by max(0, cos bearing) so that a goal behind us asks for a turn, not a dash.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedConfig {
    /// Default 0.5.
    pub weight: f64,
    /// Distance to an aim point inside which the desired speed falls, m. Default 1.0.
    pub slowdown_m: f64,
    /// Follow: desired closing speed per metre of standoff error, 1/s. Default 0.6.
    pub gap_gain_per_s: f64,
}

impl Default for SpeedConfig {
    fn default() -> Self {
        Self {
            weight: 0.5,
            slowdown_m: 1.0,
            gap_gain_per_s: 0.6,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Speed {
    cfg: SpeedConfig,
    v_desired: f64,
    v_scale: f64,
}

impl Speed {
    pub fn new(cfg: SpeedConfig) -> Self {
        Self {
            cfg,
            v_desired: 0.0,
            v_scale: 1.0,
        }
    }

    /// The desired forward speed of the current cycle, m/s.
    pub fn desired(&self) -> f64 {
        self.v_desired
    }
}

impl Critic for Speed {
    fn name(&self) -> &'static str {
        "Speed"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, _input: &PlannerInput<'_>, c: &CycleInfo<'_>) {
        let v_max = c.limits.v_max.max(1e-3);
        self.v_scale = v_max;
        let here = c.start.translation();
        let desired = match c.goal {
            GoalView::Hold => 0.0,
            GoalView::Aim { .. } => {
                let d = c.goal_cost(here, 0.0);
                let ramp = if self.cfg.slowdown_m > 0.0 {
                    d / self.cfg.slowdown_m
                } else {
                    1.0
                };
                let dir = c.goal_direction(here, 0.0).unwrap_or(c.start.heading());
                let cos = (dir.angle() - c.start.theta).cos();
                v_max * ramp.min(1.0) * cos.max(0.0)
            }
            GoalView::Follow {
                position, standoff, ..
            } => {
                let away = c.target_speed_away();
                // The gap along the navigation function when there is one, and the speed
                // wanted in the path's direction; else straight at the target.
                let d = c
                    .follow_distance(here)
                    .unwrap_or_else(|| here.distance(position));
                let v = away + self.cfg.gap_gain_per_s * (d - standoff);
                let cos = match c.nav {
                    Some(_) => {
                        let dir = c.goal_direction(here, 0.0).unwrap_or(c.start.heading());
                        (dir.angle() - c.start.theta).cos()
                    }
                    None => bearing(c.start, position).cos(),
                };
                v.clamp(0.0, v_max) * cos.max(0.0)
            }
        };
        self.v_desired = if desired.is_finite() { desired } else { 0.0 };
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        CriticResult::Cost((r.twist.v - self.v_desired).abs() / self.v_scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critics::testing::{cost, cycle, input, score};
    use tagalong_core::{Point2, Pose2, PursuitGoal, Twist};

    /// The critic prepared for `goal`, and the cost of each of `speeds` (driving straight).
    fn scored(goal: GoalView, speeds: &[f64]) -> (f64, Vec<f64>) {
        let hold = PursuitGoal::Hold;
        let input = input(Pose2::IDENTITY, &hold, &[], None, &[]);
        let c = cycle(Pose2::IDENTITY, goal);
        let mut critic = Speed::new(SpeedConfig::default());
        critic.prepare(&input, &c);
        let costs = speeds
            .iter()
            .map(|&v| cost(score(&mut critic, &input, &c, Twist::new(v, 0.0))))
            .collect();
        (critic.desired(), costs)
    }

    fn aim(x: f64, y: f64) -> GoalView {
        GoalView::Aim {
            aim: Point2::new(x, y),
            is_final: true,
        }
    }

    #[test]
    fn far_from_an_aim_ahead_full_speed_is_cheapest() {
        let (desired, c) = scored(aim(5.0, 0.0), &[0.4, 0.2, 0.0]);
        assert_eq!(desired, 0.4);
        assert!(c[0].abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12 && (c[2] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn slows_inside_the_slowdown_distance_and_turns_for_a_goal_behind() {
        let (near, _) = scored(aim(0.5, 0.0), &[]);
        assert!((near - 0.2).abs() < 1e-12, "{near}");
        let (behind, c) = scored(aim(-3.0, 0.0), &[0.0, 0.4]);
        assert_eq!(behind, 0.0, "a goal behind asks for a turn, not a dash");
        assert!(c[0] < c[1]);
    }

    #[test]
    fn following_asks_for_the_targets_speed_plus_the_gap() {
        let follow = |x: f64, vx: f64| GoalView::Follow {
            position: Point2::new(x, 0.0),
            velocity: Point2::new(vx, 0.0),
            standoff: 1.2,
        };
        assert_eq!(
            scored(follow(1.2, 0.0), &[]).0,
            0.0,
            "at the standoff, still"
        );
        let walking_away = scored(follow(1.2, 0.3), &[]).0;
        assert!((walking_away - 0.3).abs() < 1e-12, "{walking_away}");
        // 1 m behind the standoff: 0.6 m/s asked, capped at v_max.
        assert_eq!(scored(follow(2.2, 0.0), &[]).0, 0.4);
    }
}
