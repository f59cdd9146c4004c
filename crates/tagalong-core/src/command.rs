//! Velocity commands and the robot's kinematic limits.

use serde::{Deserialize, Serialize};

/// A differential-drive velocity command in the base frame (ROS `geometry_msgs/Twist`'s
/// `linear.x` and `angular.z`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Forward speed, m/s.
    pub v: f64,
    /// Yaw rate, rad/s, counter-clockwise positive.
    pub omega: f64,
}

impl Twist {
    pub const STOP: Twist = Twist { v: 0.0, omega: 0.0 };

    pub const fn new(v: f64, omega: f64) -> Self {
        Self { v, omega }
    }

    pub fn is_finite(self) -> bool {
        self.v.is_finite() && self.omega.is_finite()
    }
}

/// Velocity and acceleration limits of the base (paper §IV-A: v ≤ 0.4 m/s, ω ≤ 1.5 rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VelocityLimits {
    /// Maximum forward speed, m/s. Default 0.4.
    pub v_max: f64,
    /// Maximum reverse speed (a positive number), m/s. Default 0.0: the follower never reverses.
    pub v_reverse_max: f64,
    /// Maximum |yaw rate|, rad/s. Default 1.5.
    pub omega_max: f64,
    /// Maximum |linear acceleration|, m/s². Default 0.8.
    pub accel_v: f64,
    /// Maximum |angular acceleration|, rad/s². Default 3.0.
    pub accel_omega: f64,
}

impl Default for VelocityLimits {
    fn default() -> Self {
        Self {
            v_max: 0.4,
            v_reverse_max: 0.0,
            omega_max: 1.5,
            accel_v: 0.8,
            accel_omega: 3.0,
        }
    }
}

impl VelocityLimits {
    /// The command clamped to the velocity limits; non-finite components become 0.
    pub fn clamp(&self, cmd: Twist) -> Twist {
        let v = if cmd.v.is_finite() {
            cmd.v.clamp(-self.v_reverse_max, self.v_max)
        } else {
            0.0
        };
        let omega = if cmd.omega.is_finite() {
            cmd.omega.clamp(-self.omega_max, self.omega_max)
        } else {
            0.0
        };
        Twist { v, omega }
    }

    /// Whether `cmd` lies within the velocity limits (with a tiny tolerance).
    pub fn admits(&self, cmd: Twist) -> bool {
        const EPS: f64 = 1e-9;
        cmd.is_finite()
            && cmd.v <= self.v_max + EPS
            && cmd.v >= -self.v_reverse_max - EPS
            && cmd.omega.abs() <= self.omega_max + EPS
    }

    /// The command reachable from `current` within `dt` seconds under the acceleration limits,
    /// closest to `desired`, then clamped to the velocity limits.
    pub fn ramp(&self, current: Twist, desired: Twist, dt: f64) -> Twist {
        let dv = self.accel_v * dt.max(0.0);
        let dw = self.accel_omega * dt.max(0.0);
        let desired = self.clamp(desired);
        self.clamp(Twist {
            v: desired.v.clamp(current.v - dv, current.v + dv),
            omega: desired.omega.clamp(current.omega - dw, current.omega + dw),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_removes_nan_and_respects_limits() {
        let l = VelocityLimits::default();
        let c = l.clamp(Twist::new(f64::NAN, 9.0));
        assert_eq!(c, Twist::new(0.0, 1.5));
        assert!(l.admits(c));
    }

    #[test]
    fn ramp_respects_acceleration() {
        let l = VelocityLimits::default();
        let c = l.ramp(Twist::STOP, Twist::new(0.4, 1.5), 0.1);
        assert!((c.v - 0.08).abs() < 1e-12 && (c.omega - 0.3).abs() < 1e-12);
    }
}
