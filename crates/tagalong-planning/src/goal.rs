//! The pursuit goal as one planning cycle sees it: what to aim at, and whether to stop.
//!
//! `Point` and `Path` become an aim point (for a path, the point due at `stamp + lookahead`,
//! interpolated in time); `Follow` keeps the target's constant-velocity motion so critics can
//! score a rollout against where the target will be; `Hold` and unusable goals stop the robot.

use crate::follow::{should_hold, FollowConfig};
use tagalong_core::{Point2, Pose2, PursuitGoal, Stamp, TimedPoint};

/// The goal of one cycle, in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GoalView {
    /// Nothing to pursue: stand still.
    Hold,
    /// Drive toward `aim`. `is_final`: reaching it ends the pursuit (a `Point`, or the end of
    /// a `Path`); otherwise the aim moves on as time passes.
    Aim { aim: Point2, is_final: bool },
    /// Keep `standoff` metres from a person now at `position`, moving with `velocity` (m/s).
    Follow {
        position: Point2,
        velocity: Point2,
        standoff: f64,
    },
}

impl GoalView {
    /// Interpret `goal` at `stamp` for a robot at `map_from_base`. Returns the view and
    /// whether the planner should hold (goal reached, `Hold`, or a goal with no finite data).
    pub fn interpret(
        goal: &PursuitGoal,
        stamp: Stamp,
        map_from_base: Pose2,
        goal_tolerance_m: f64,
        path_lookahead_s: f64,
        follow: &FollowConfig,
    ) -> (GoalView, bool) {
        let here = map_from_base.translation();
        match goal {
            PursuitGoal::Hold => (GoalView::Hold, true),
            PursuitGoal::Point { position } => {
                if !position.is_finite() {
                    return (GoalView::Hold, true);
                }
                let reached = here.distance(*position) <= goal_tolerance_m;
                (
                    GoalView::Aim {
                        aim: *position,
                        is_final: true,
                    },
                    reached,
                )
            }
            PursuitGoal::Path { points } => {
                let lookahead = if path_lookahead_s.is_finite() {
                    path_lookahead_s
                } else {
                    0.0
                };
                match point_due(points, stamp.secs() + lookahead) {
                    None => (GoalView::Hold, true),
                    Some((aim, is_final)) => {
                        let reached = is_final && here.distance(aim) <= goal_tolerance_m;
                        (GoalView::Aim { aim, is_final }, reached)
                    }
                }
            }
            PursuitGoal::Follow {
                position,
                velocity,
                standoff,
            } => {
                if !position.is_finite() {
                    return (GoalView::Hold, true);
                }
                let velocity = if velocity.is_finite() {
                    *velocity
                } else {
                    Point2::ZERO
                };
                let standoff = follow.effective_standoff(*standoff);
                let hold = should_hold(map_from_base, *position, velocity, standoff, follow);
                (
                    GoalView::Follow {
                        position: *position,
                        velocity,
                        standoff,
                    },
                    hold,
                )
            }
        }
    }

    /// Where the goal is `t` seconds after the cycle's stamp (the followed target moves on
    /// at constant velocity; an aim point stays). `None` for `Hold`.
    pub fn target_at(&self, t: f64) -> Option<Point2> {
        match *self {
            GoalView::Hold => None,
            GoalView::Aim { aim, .. } => Some(aim),
            GoalView::Follow {
                position, velocity, ..
            } => Some(position + velocity * t),
        }
    }

    /// How far a robot at `p`, `t` seconds into the cycle, is from satisfying the goal, m:
    /// the distance to the aim, or for `Follow` the standoff error |distance − standoff|.
    pub fn error(&self, p: Point2, t: f64) -> f64 {
        match *self {
            GoalView::Hold => 0.0,
            GoalView::Aim { aim, .. } => p.distance(aim),
            GoalView::Follow { standoff, .. } => {
                let q = self.target_at(t).unwrap_or(p);
                (p.distance(q) - standoff).abs()
            }
        }
    }
}

/// The path point due at time `t` (s), linearly interpolated between the timed points that
/// bracket it, and whether it is the path's last point. Non-finite points are skipped;
/// before the first point the first is due, after the last the last.
pub fn point_due(points: &[TimedPoint], t: f64) -> Option<(Point2, bool)> {
    let mut valid = points
        .iter()
        .filter(|p| p.position.is_finite() && p.stamp.is_finite());
    let mut prev = *valid.next()?;
    if t.is_nan() || t <= prev.stamp.secs() {
        let last = points
            .iter()
            .rev()
            .find(|p| p.position.is_finite() && p.stamp.is_finite());
        return Some((prev.position, last.is_some_and(|l| l == &prev)));
    }
    for next in valid {
        let (t0, t1) = (prev.stamp.secs(), next.stamp.secs());
        if t <= t1 {
            let span = t1 - t0;
            let s = if span > 1e-9 {
                ((t - t0) / span).clamp(0.0, 1.0)
            } else {
                1.0
            };
            return Some((prev.position.lerp(next.position, s), false));
        }
        prev = *next;
    }
    Some((prev.position, true))
}

/// The remaining path from the point due at `t` to the end, as a polyline (written into
/// `out`, which is cleared first).
pub fn remaining_path(points: &[TimedPoint], t: f64, out: &mut Vec<Point2>) {
    out.clear();
    let Some((start, _)) = point_due(points, t) else {
        return;
    };
    out.push(start);
    out.extend(
        points
            .iter()
            .filter(|p| p.position.is_finite() && p.stamp.is_finite() && p.stamp.secs() > t)
            .map(|p| p.position),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tp(t: f64, x: f64) -> TimedPoint {
        TimedPoint {
            stamp: Stamp::from_secs(t),
            position: Point2::new(x, 0.0),
        }
    }

    #[test]
    fn point_due_interpolates_in_time_and_flags_the_end() {
        let pts = [tp(1.0, 0.0), tp(2.0, 1.0), tp(3.0, 3.0)];
        assert_eq!(point_due(&pts, 0.0), Some((Point2::new(0.0, 0.0), false)));
        let (p, fin) = point_due(&pts, 2.5).unwrap();
        assert!((p.x - 2.0).abs() < 1e-12 && !fin);
        assert_eq!(point_due(&pts, 9.0), Some((Point2::new(3.0, 0.0), true)));
        assert_eq!(point_due(&[], 1.0), None);
        assert_eq!(point_due(&[tp(f64::NAN, 1.0)], 1.0), None);
    }

    #[test]
    fn reached_point_goal_holds() {
        let f = FollowConfig::default();
        let goal = PursuitGoal::Point {
            position: Point2::new(0.1, 0.0),
        };
        let (_, hold) = GoalView::interpret(&goal, Stamp(0.0), Pose2::IDENTITY, 0.25, 1.0, &f);
        assert!(hold);
        let goal = PursuitGoal::Point {
            position: Point2::new(f64::NAN, 0.0),
        };
        let (v, hold) = GoalView::interpret(&goal, Stamp(0.0), Pose2::IDENTITY, 0.25, 1.0, &f);
        assert!(hold && v == GoalView::Hold);
    }
}
