//! The robot's body and base in one description, read by the planner, the safety supervisor
//! and (through the scenario) the simulator, so footprint, limits and control period are
//! stated once.

use crate::command::VelocityLimits;
use serde::{Deserialize, Serialize};

/// Footprint, limits and control period of the robot (paper §IV-A).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotDescription {
    /// Radius of the circular footprint, m. Default 0.45.
    pub footprint_radius_m: f64,
    /// Velocity and acceleration limits of the base (0.4 m/s, 1.5 rad/s, 0.8 m/s², 3 rad/s²).
    pub limits: VelocityLimits,
    /// Control period, s: the stack ticks at 1 / this, and the planner's dynamic window is
    /// what the accelerations reach in it. Default 0.1 (10 Hz).
    pub control_period_s: f64,
}

impl Default for RobotDescription {
    fn default() -> Self {
        Self {
            footprint_radius_m: 0.45,
            limits: VelocityLimits::default(),
            control_period_s: 0.1,
        }
    }
}
