//! The scan-point clearance critic: the footprint against the latest scan's points.

use super::{cost_floor_at, score_clearance, Critic, CriticResult, CycleInfo, Rollout};
use crate::plan::PlannerInput;
use crate::points::{PointBuckets, FIELD_ERR};
use serde::{Deserialize, Serialize};
use tagalong_core::Point2;

/// Scan-point clearance. Raw cost ∈ [0, 1]: 1 at contact falling linearly to 0 at
/// `margin_m` of clearance (minimum over the rollout).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObstacleClearanceConfig {
    /// Default 1.0.
    pub weight: f64,
    /// Clearance beyond which obstacles cost nothing, m. Default 0.3.
    pub margin_m: f64,
    /// Clearance kept beyond contact: no rollout enters it, and one that starts inside it
    /// may not get closer (localisation error, the wheels' ramp, scan noise), m. Default
    /// 0.02.
    pub padding_m: f64,
}

impl Default for ObstacleClearanceConfig {
    fn default() -> Self {
        Self {
            weight: 1.0,
            margin_m: 0.3,
            padding_m: 0.02,
        }
    }
}

/// Scan points vs the footprint. Rejects on contact.
#[derive(Debug, Clone, Default)]
pub struct ObstacleClearance {
    cfg: ObstacleClearanceConfig,
    footprint: f64,
    buckets: PointBuckets,
    /// The cost of the clearance where the robot stands: every rollout of the cycle starts
    /// there, so none costs less ([`Critic::cost_floor`]).
    floor: f64,
}

impl ObstacleClearance {
    pub fn new(cfg: ObstacleClearanceConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }

    /// Number of scan points kept by the last prefilter.
    pub fn kept_points(&self) -> usize {
        self.buckets.len()
    }
}

impl Critic for ObstacleClearance {
    fn name(&self) -> &'static str {
        "ObstacleClearance"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    /// A rollout's cost is that of its least clearance, at most the clearance of its first
    /// pose, the robot now: no rollout costs less than standing there.
    fn cost_floor(&self) -> Option<f64> {
        Some(self.floor)
    }
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>) {
        self.footprint = cycle.footprint_radius_m;
        let margin = self.cfg.margin_m.max(0.0);
        // Prefilter: only points some rollout can reach within the horizon matter.
        let radius = cycle.reach_m + self.footprint + margin;
        self.buckets.rebuild(
            input.obstacles_in_map,
            cycle.start.translation(),
            radius,
            0.15,
        );
        self.floor = cost_floor_at(self.clearance(cycle.start.translation()), margin);
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        let margin = self.cfg.margin_m.max(0.0);
        score_clearance(r, margin, self.cfg.padding_m, |pose| {
            Some(self.clearance(pose.translation()))
        })
    }
}

impl ObstacleClearance {
    /// The footprint's clearance at `p` from the kept scan points, capped just beyond the
    /// margin, m.
    #[inline]
    fn clearance(&self, p: Point2) -> f64 {
        let cap = self.footprint + self.cfg.margin_m.max(0.0) + 1e-6;
        // The O(1) estimate decides far from contact; near contact the exact search does.
        match self.buckets.estimate(p) {
            Some(est) if est - FIELD_ERR > self.footprint => est.min(cap) - self.footprint,
            // The nearest point is within FIELD_ERR of the estimate (+ 1 µm for rounding), so
            // a search out to there finds it: the full search's value.
            Some(est) => {
                let search = est + FIELD_ERR + 1e-6;
                self.buckets.nearest_distance_searching(p, cap, search) - self.footprint
            }
            None => self.buckets.nearest_distance(p, cap) - self.footprint,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critics::testing::{cost, cycle, input, score};
    use crate::goal::GoalView;
    use crate::plan::RejectReason;
    use tagalong_core::{Point2, Pose2, PursuitGoal, Twist};

    const AHEAD: GoalView = GoalView::Aim {
        aim: Point2::new(5.0, 0.0),
        is_final: true,
    };

    /// The critic with a 0.02 m padding whatever the default (these tests place points by
    /// it).
    const PADDED: ObstacleClearanceConfig = ObstacleClearanceConfig {
        weight: 1.0,
        margin_m: 0.3,
        padding_m: 0.02,
    };

    fn scored(points: &[Point2], twist: Twist) -> CriticResult {
        let goal = PursuitGoal::Hold;
        let input = input(Pose2::IDENTITY, &goal, points, None, &[]);
        let mut critic = ObstacleClearance::new(PADDED);
        score(&mut critic, &input, &cycle(Pose2::IDENTITY, AHEAD), twist)
    }

    #[test]
    fn rejects_a_rollout_that_enters_the_footprint() {
        let wall = [Point2::new(0.8, 0.0), Point2::new(0.8, 0.1)];
        match scored(&wall, Twist::new(0.4, 0.0)) {
            CriticResult::Reject(RejectReason::Contact {
                time_s,
                clearance_m,
            }) => {
                assert!(time_s > 0.0 && clearance_m <= 0.0, "{time_s} {clearance_m}");
                // The footprint (0.45 m) reaches the point when the base is 0.35 m on.
                assert!(
                    (time_s - 0.9).abs() < 1e-9,
                    "first contact at 0.9 s: {time_s}"
                );
            }
            other => panic!("driving into the point must be rejected: {other:?}"),
        }
        // Standing still next to the same point is fine.
        assert!(matches!(
            scored(&wall, Twist::STOP),
            CriticResult::Cost(c) if c == 0.0
        ));
    }

    #[test]
    fn cost_rises_as_the_rollout_passes_closer() {
        let straight = Twist::new(0.4, 0.0);
        // Clearance 0.55 m > margin 0.3: free. Closer, the cost is (0.3 − clearance) / 0.3,
        // within FIELD_ERR / 0.3 (the bucketed estimate decides away from contact).
        let tolerance = FIELD_ERR / 0.3 + 1e-9;
        let far = cost(scored(&[Point2::new(0.4, 1.0)], straight));
        let near = cost(scored(&[Point2::new(0.4, 0.7)], straight));
        let nearer = cost(scored(&[Point2::new(0.4, 0.49)], straight));
        assert_eq!(far, 0.0);
        assert!((near - 0.05 / 0.3).abs() <= tolerance, "{near}");
        assert!((nearer - 0.26 / 0.3).abs() <= tolerance, "{nearer}");
        assert!(nearer > near, "{nearer} vs {near}");
    }

    #[test]
    fn the_padding_is_never_entered_and_inside_it_the_robot_may_only_back_off_or_turn() {
        let straight = Twist::new(0.4, 0.0);
        // Passing 0.46 m beside a point: 0.01 m of clearance, inside the 0.02 m padding.
        assert!(matches!(
            scored(&[Point2::new(0.5, 0.46)], straight),
            CriticResult::Reject(RejectReason::Contact { clearance_m, .. })
                if clearance_m > 0.0 && clearance_m < 0.02
        ));
        // Starting 0.01 m from a point ahead (inside the padding, e.g. a person stepped in):
        // turning on the spot keeps the clearance, driving on loses it.
        let touching = [Point2::new(0.46, 0.0)];
        assert!(matches!(
            scored(&touching, Twist::new(0.0, 1.0)),
            CriticResult::Cost(_)
        ));
        assert!(matches!(
            scored(&touching, Twist::new(0.1, 0.0)),
            CriticResult::Reject(RejectReason::Contact { .. })
        ));
        // Already overlapping it (the estimate says so): moving away is admissible.
        let inside = [Point2::new(0.3, 0.0)];
        assert!(matches!(
            scored(&inside, Twist::new(0.0, 1.0)),
            CriticResult::Cost(_)
        ));
        let start = Pose2::new(0.0, 0.0, std::f64::consts::PI);
        let goal = PursuitGoal::Hold;
        let input = input(start, &goal, &inside, None, &[]);
        let mut critic = ObstacleClearance::new(ObstacleClearanceConfig::default());
        let away = score(
            &mut critic,
            &input,
            &cycle(start, AHEAD),
            Twist::new(0.2, 0.0),
        );
        assert!(matches!(away, CriticResult::Cost(_)), "{away:?}");
    }

    #[test]
    fn prefilter_keeps_only_reachable_finite_points() {
        let goal = PursuitGoal::Hold;
        let points = [
            Point2::new(1.0, 0.0),
            Point2::new(50.0, 0.0),
            Point2::new(f64::NAN, 0.0),
            Point2::new(0.0, f64::INFINITY),
        ];
        let input = input(Pose2::IDENTITY, &goal, &points, None, &[]);
        let mut critic = ObstacleClearance::new(ObstacleClearanceConfig::default());
        critic.prepare(&input, &cycle(Pose2::IDENTITY, AHEAD));
        assert_eq!(critic.kept_points(), 1);
    }
}
