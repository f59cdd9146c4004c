//! The following behaviour: keep a set distance behind the visible target, slow down as it
//! slows, stop when it stops, and keep it in the camera's field of view.
//!
//! The paper's robot follows a tagged person with DWA (§III, §IV); the standoff, minimum
//! distance and hold rule below are our parameters. [`follow_goal`] turns a tracked person
//! into a [`PursuitGoal`]; the critics handle `PursuitGoal::Follow` (see
//! [`crate::goal::GoalView::Follow`]).

use serde::{Deserialize, Serialize};
use tagalong_core::{wrap_angle, Point2, Pose2, PursuitGoal, TrackedPerson};

/// Parameters of the following behaviour.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FollowConfig {
    /// Distance to keep from the target, m. Default 1.2.
    pub standoff_m: f64,
    /// Never plan closer to the (predicted) target than this, m. Default 0.8.
    pub min_distance_m: f64,
    /// Hold (stop) when the still target is within `standoff_m + hold_tolerance_m`, m.
    /// Default 0.25.
    pub hold_tolerance_m: f64,
    /// Below this speed the target counts as stopped, m/s. Default 0.1.
    pub still_speed_mps: f64,
    /// Horizontal field of view of the camera, rad. Default 70° (the RealSense colour
    /// camera, core `CameraIntrinsics::default().hfov()`).
    pub camera_hfov_rad: f64,
    /// Keep the target this far inside the edge of the field of view, rad. Default 0.15.
    pub fov_margin_rad: f64,
}

impl Default for FollowConfig {
    fn default() -> Self {
        Self {
            standoff_m: 1.2,
            min_distance_m: 0.8,
            hold_tolerance_m: 0.25,
            still_speed_mps: 0.1,
            camera_hfov_rad: 70f64.to_radians(),
            fov_margin_rad: 0.15,
        }
    }
}

impl FollowConfig {
    /// Half-angle within which the target counts as "in view", rad (never below 0.05).
    pub fn fov_half_angle(&self) -> f64 {
        (0.5 * self.camera_hfov_rad - self.fov_margin_rad).max(0.05)
    }

    /// The standoff actually used: the requested one, never below `min_distance_m`.
    pub fn effective_standoff(&self, requested: f64) -> f64 {
        let s = if requested.is_finite() {
            requested
        } else {
            self.standoff_m
        };
        s.max(self.min_distance_m)
    }
}

/// Bearing of `target` seen from `pose`, rad in (-π, π] (0 = straight ahead).
pub fn bearing(pose: Pose2, target: Point2) -> f64 {
    wrap_angle((target - pose.translation()).angle() - pose.theta)
}

/// Whether `target` lies inside the camera's field of view (less the margin) from `pose`.
pub fn in_view(pose: Pose2, target: Point2, cfg: &FollowConfig) -> bool {
    bearing(pose, target).abs() <= cfg.fov_half_angle()
}

/// Whether the follower should stand still: the target is still, within standoff +
/// tolerance, and in view (a still target out of view still gets a rotation toward it).
pub fn should_hold(
    map_from_base: Pose2,
    position: Point2,
    velocity: Point2,
    standoff: f64,
    cfg: &FollowConfig,
) -> bool {
    // A NaN speed counts as still.
    let speed = velocity.norm();
    let still = speed.is_nan() || speed < cfg.still_speed_mps;
    let near = map_from_base.translation().distance(position)
        <= cfg.effective_standoff(standoff) + cfg.hold_tolerance_m;
    still && near && in_view(map_from_base, position, cfg)
}

/// The pursuit goal for a visible target: `Follow` at the configured standoff, or `Hold` when
/// the target stopped near us and in view. A target with a non-finite position gives `Hold`
/// (never follow garbage); a non-finite speed or heading counts as standing still.
pub fn follow_goal(
    map_from_base: Pose2,
    target: &TrackedPerson,
    cfg: &FollowConfig,
) -> PursuitGoal {
    if !target.position.is_finite() || !map_from_base.is_finite() {
        return PursuitGoal::Hold;
    }
    let velocity = Some(target.velocity())
        .filter(|v| v.is_finite())
        .unwrap_or(Point2::ZERO);
    if should_hold(
        map_from_base,
        target.position,
        velocity,
        cfg.standoff_m,
        cfg,
    ) {
        return PursuitGoal::Hold;
    }
    PursuitGoal::Follow {
        position: target.position,
        velocity,
        standoff: cfg.standoff_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn person(x: f64, y: f64, heading: f64, speed: f64) -> TrackedPerson {
        TrackedPerson {
            id: 1,
            position: Point2::new(x, y),
            heading,
            speed,
            position_cov: [0.01, 0.0, 0.01],
            measured: true,
        }
    }

    #[test]
    fn still_target_near_and_in_view_holds() {
        let g = follow_goal(
            Pose2::IDENTITY,
            &person(1.3, 0.0, 0.0, 0.0),
            &FollowConfig::default(),
        );
        assert_eq!(g, PursuitGoal::Hold);
    }

    #[test]
    fn still_target_out_of_view_is_followed_to_turn_toward_it() {
        let g = follow_goal(
            Pose2::IDENTITY,
            &person(0.0, 1.3, 0.0, 0.0),
            &FollowConfig::default(),
        );
        assert!(matches!(g, PursuitGoal::Follow { .. }));
    }

    #[test]
    fn walking_target_is_followed_at_standoff() {
        let cfg = FollowConfig::default();
        match follow_goal(Pose2::IDENTITY, &person(1.3, 0.0, 0.0, 0.8), &cfg) {
            PursuitGoal::Follow {
                standoff, velocity, ..
            } => {
                assert_eq!(standoff, 1.2);
                assert!((velocity.x - 0.8).abs() < 1e-12);
            }
            g => panic!("expected Follow, got {g:?}"),
        }
    }

    #[test]
    fn nan_target_gives_hold_and_nan_speed_counts_as_still() {
        let cfg = FollowConfig::default();
        assert_eq!(
            follow_goal(Pose2::IDENTITY, &person(f64::NAN, 0.0, 0.0, 0.0), &cfg),
            PursuitGoal::Hold
        );
        assert_eq!(
            follow_goal(Pose2::IDENTITY, &person(1.2, 0.0, f64::NAN, f64::NAN), &cfg),
            PursuitGoal::Hold
        );
    }
}
