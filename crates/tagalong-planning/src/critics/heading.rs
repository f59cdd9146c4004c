//! The goal heading critic: facing the goal at the rollout's end, and for `Follow` keeping
//! the target in the camera's field of view.

use super::{Critic, CriticResult, CycleInfo, Rollout};
use crate::follow::bearing;
use crate::goal::GoalView;
use crate::plan::PlannerInput;
use serde::{Deserialize, Serialize};
use tagalong_core::{wrap_angle, Point2, Pose2};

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
    /// Its costs are ≥ 0 (angles and fractions).
    fn cost_floor(&self) -> Option<f64> {
        Some(0.0)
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
            let cos_fov = c.fov_half_angle_rad.cos();
            let out = r
                .poses
                .iter()
                .enumerate()
                .skip(1)
                .filter(|(k, pose)| {
                    c.goal.target_at(r.time(*k)).is_some_and(|q| {
                        let trig = r.headings.get(*k).copied();
                        out_of_view(**pose, q, c.fov_half_angle_rad, cos_fov, trig)
                    })
                })
                .count();
            raw += out as f64 / (r.poses.len().max(2) - 1) as f64;
        }
        CriticResult::Cost(raw)
    }
}

/// `bearing(pose, q).abs() > fov`, exactly, mostly without `atan2`: an approximate bearing
/// (within [`ATAN_ERR`] of the exact one) decides wherever it is more than [`DECIDE_MARGIN`]
/// from `fov`, the exact bearing elsewhere. (`|wrap(·)|` is 1-Lipschitz on the circle, so the
/// approximate and the exact `|bearing|` differ by at most `ATAN_ERR` plus rounding.)
///
/// With the heading's sine and cosine (`trig`, within 1e-12 of the exact ones) and
/// `cos_fov = fov.cos()`, a cone test decides first, without any arctangent:
/// `|bearing| > fov ⟺ d·h < |d| cos fov` for `fov ∈ [0, π]`, trusted only more than
/// 1e-9 |d| from equality (rounding is ~1e-15 |d|, and `|Δcos| ≤ |Δangle|`, so that is
/// more than 1e-9 rad from the edge).
#[inline]
fn out_of_view(pose: Pose2, q: Point2, fov: f64, cos_fov: f64, trig: Option<(f64, f64)>) -> bool {
    let d = q - pose.translation();
    if let Some((s, c)) = trig {
        let n = d.norm();
        if (0.0..=std::f64::consts::PI).contains(&fov) && n > 1e-6 && n < 1e6 {
            let gap = d.x * c + d.y * s - n * cos_fov;
            if gap > 1e-9 * n {
                return false;
            }
            if gap < -1e-9 * n {
                return true;
            }
        }
    }
    if let Some(a) = atan2_approx(d.y, d.x) {
        let b = wrap_angle(a - pose.theta).abs();
        if b > fov + DECIDE_MARGIN {
            return true;
        }
        if b < fov - DECIDE_MARGIN {
            return false;
        }
    }
    bearing(pose, q).abs() > fov
}

/// Bound on `|atan2_approx(y, x) − y.atan2(x)|`, rad: the series' remainder
/// `tan(π/8)²³ / 23 < 1e-10`, plus rounding.
const ATAN_ERR: f64 = 1e-9;
/// How far from the field-of-view edge the approximate bearing decides, rad.
const DECIDE_MARGIN: f64 = 100.0 * ATAN_ERR;

/// `y.atan2(x)` within [`ATAN_ERR`] (up to the sign of a bearing of ±π), `None` for
/// non-finite input or the origin (the exact path handles those): the first-octant argument
/// is reduced to |w| ≤ tan(π/8) by `atan z = π/4 + atan((z − 1)/(z + 1))` and summed as the
/// Taylor series to `w²¹`.
#[inline]
fn atan2_approx(y: f64, x: f64) -> Option<f64> {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let (ax, ay) = (x.abs(), y.abs());
    if !(ax.is_finite() && ay.is_finite()) || (ax == 0.0 && ay == 0.0) {
        return None;
    }
    let (num, den, swapped) = if ay <= ax {
        (ay, ax, false)
    } else {
        (ax, ay, true)
    };
    let z = num / den;
    let (base, w) = if z > 0.414_213_562_373_095_03 {
        (FRAC_PI_4, (z - 1.0) / (z + 1.0))
    } else {
        (0.0, z)
    };
    let w2 = w * w;
    // Σ (−1)ⁿ w²ⁿ⁺¹ / (2n + 1), n = 0..=10, by Horner in w².
    const C: [f64; 11] = [
        1.0,
        -1.0 / 3.0,
        1.0 / 5.0,
        -1.0 / 7.0,
        1.0 / 9.0,
        -1.0 / 11.0,
        1.0 / 13.0,
        -1.0 / 15.0,
        1.0 / 17.0,
        -1.0 / 19.0,
        1.0 / 21.0,
    ];
    let mut sum = C[10];
    for &c in C[..10].iter().rev() {
        sum = c + w2 * sum;
    }
    let mut t = base + w * sum;
    if swapped {
        t = FRAC_PI_2 - t;
    }
    if x < 0.0 {
        t = PI - t;
    }
    Some(if y < 0.0 { -t } else { t })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critics::testing::{cost, cycle, input, score};
    use tagalong_core::{PursuitGoal, Twist};

    #[test]
    fn approximate_atan2_is_within_its_bound() {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let scale = 10f64.powi((i % 9) - 4);
            let (y, x) = (scale * (2.0 * next() - 1.0), scale * (2.0 * next() - 1.0));
            let a = atan2_approx(y, x).unwrap();
            // ±π are the same bearing.
            let e = wrap_angle(a - y.atan2(x)).abs();
            worst = worst.max(e);
        }
        for (y, x) in [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-0.0, -2.0),
        ] {
            let e = wrap_angle(atan2_approx(y, x).unwrap() - f64::atan2(y, x)).abs();
            worst = worst.max(e);
        }
        assert!(worst < 0.1 * ATAN_ERR, "{worst:e}");
        assert_eq!(atan2_approx(0.0, 0.0), None);
        assert_eq!(atan2_approx(f64::NAN, 1.0), None);
        assert_eq!(atan2_approx(1.0, f64::INFINITY), None);
    }

    #[test]
    fn the_view_test_equals_the_exact_bearing_test() {
        let mut s = 0x1234_5678_9abc_def1u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for i in 0..200_000 {
            let pose = Pose2::new(
                8.0 * next() - 4.0,
                8.0 * next() - 4.0,
                wrap_angle(7.0 * next() - 3.5),
            );
            let fov = [0.05, 0.4, 0.6, 1.2, 3.0][i % 5];
            // Targets anywhere, and targets right on the field-of-view edge.
            let q = if i % 2 == 0 {
                Point2::new(8.0 * next() - 4.0, 8.0 * next() - 4.0)
            } else {
                let side = if next() < 0.5 { -1.0 } else { 1.0 };
                let a = pose.theta + side * fov + 1e-12 * (next() - 0.5);
                pose.translation() + Point2::from_angle(a) * (0.1 + 3.0 * next())
            };
            let exact = bearing(pose, q).abs() > fov;
            assert_eq!(
                out_of_view(pose, q, fov, fov.cos(), None),
                exact,
                "{pose:?} {q:?} {fov}"
            );
            // The heading's trig as the rollout gives it: of the unwrapped angle.
            let turns = [0.0, std::f64::consts::TAU, -std::f64::consts::TAU][i % 3];
            let trig = Some((pose.theta + turns).sin_cos());
            assert_eq!(
                out_of_view(pose, q, fov, fov.cos(), trig),
                exact,
                "{pose:?} {q:?} {fov}"
            );
        }
        let p = Pose2::new(1.0, 2.0, 0.3);
        let at = p.translation();
        assert_eq!(
            out_of_view(p, at, 0.2, 0.2f64.cos(), None),
            bearing(p, at).abs() > 0.2
        );
        let trig = Some(p.theta.sin_cos());
        assert_eq!(
            out_of_view(p, at, 0.2, 0.2f64.cos(), trig),
            bearing(p, at).abs() > 0.2
        );
    }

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
