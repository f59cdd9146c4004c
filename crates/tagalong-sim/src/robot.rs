//! The differential-drive base (paper §IV-A): a unicycle under velocity and acceleration
//! limits, with solid walls and counted contacts.

use crate::walls::{wall_clearance, WallField};
use tagalong_core::{OccupancyGrid, Point2, Pose2, Twist, VelocityLimits};

/// Extra clearance the footprint must regain before a new wall contact counts, m.
const CONTACT_HYSTERESIS_M: f64 = 0.02;

/// Below this rough clearance the exact footprint clearance is computed, m.
const EXACT_BELOW_M: f64 = 0.15;

#[derive(Debug, Clone)]
pub(crate) struct Robot {
    pub(crate) pose: Pose2,
    /// Actual body velocity (zero forward speed while blocked by a wall).
    pub(crate) twist: Twist,
    /// The velocity the wheels were commanded (after limits and ramps).
    pub(crate) wheel_twist: Twist,
    pub(crate) limits: VelocityLimits,
    pub(crate) radius: f64,
    in_wall_contact: bool,
    pub(crate) wall_collisions: u32,
    /// Current wall clearance of the footprint, m.
    pub(crate) wall_clearance_m: f64,
}

impl Robot {
    pub(crate) fn new(
        pose: Pose2,
        limits: VelocityLimits,
        radius: f64,
        grid: &OccupancyGrid,
    ) -> Self {
        let clearance = wall_clearance(grid, pose.translation(), radius + 1.0) - radius;
        Self {
            pose,
            twist: Twist::STOP,
            wheel_twist: Twist::STOP,
            limits,
            radius,
            in_wall_contact: false,
            wall_collisions: 0,
            wall_clearance_m: clearance,
        }
    }

    pub(crate) fn position(&self) -> Point2 {
        self.pose.translation()
    }

    /// The true velocity, map frame, m/s.
    pub(crate) fn velocity_in_map(&self) -> Point2 {
        let v = self.twist.v;
        Point2::new(v * self.pose.theta.cos(), v * self.pose.theta.sin())
    }

    /// Apply `cmd` for `dt` s: clamp and ramp it, integrate the unicycle (midpoint heading),
    /// and refuse any translation that would put the footprint into a wall (the robot stops
    /// there; one collision per contact episode).
    pub(crate) fn step(&mut self, cmd: Twist, dt: f64, grid: &OccupancyGrid, field: &WallField) {
        let twist = self.limits.ramp(self.wheel_twist, cmd, dt);
        debug_assert!(
            self.limits.admits(twist),
            "command {twist:?} outside limits"
        );
        self.wheel_twist = twist;
        let mid = self.pose.theta + 0.5 * twist.omega * dt;
        let next = Pose2::new(
            self.pose.x + twist.v * dt * mid.cos(),
            self.pose.y + twist.v * dt * mid.sin(),
            tagalong_core::wrap_angle(self.pose.theta + twist.omega * dt),
        );
        // The smooth field is within a cell of the truth: only near walls is the exact
        // (costlier) cell-square distance needed.
        let rough = field.distance(next.translation()) - self.radius;
        let clearance = if rough > EXACT_BELOW_M {
            rough
        } else {
            wall_clearance(grid, next.translation(), self.radius + 2.0 * EXACT_BELOW_M)
                - self.radius
        };
        if clearance < 0.0 {
            if !self.in_wall_contact {
                self.wall_collisions += 1;
            }
            self.in_wall_contact = true;
            self.pose.theta = next.theta;
            self.twist = Twist::new(0.0, twist.omega);
            // The stalled wheels stop: the base restarts from rest under the ramp.
            self.wheel_twist = self.twist;
            self.wall_clearance_m = 0.0;
        } else {
            self.pose = next;
            self.twist = twist;
            self.wall_clearance_m = clearance;
            if clearance > CONTACT_HYSTERESIS_M {
                self.in_wall_contact = false;
            }
        }
    }
}
