//! The safety supervisor between the planner and the motors.
//!
//! Rules, in order: an unusable clock, a stale (or missing, or future-stamped) scan and stale
//! odometry each give [`Twist::STOP`]; so does a non-finite command, and a moving command
//! that is not backed by an admissible rollout that re-checks clear against the scan points
//! (and the static map). Whatever passes is clamped to the velocity limits.
//!
//! Stale data stops the robot outright instead of decelerating within the acceleration
//! limits: without a fresh scan the braking path cannot be checked, a 0.4 m/s base stops in
//! under 0.5 s within its own loop, and stopping is the one command that needs no map of the
//! world to be safe.

use crate::plan::{Plan, PlanOutcome, Verdict};
use serde::{Deserialize, Serialize};
use tagalong_core::{DistanceField, Point2, RobotDescription, Stamp, Twist};

/// Parameters of the supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyConfig {
    /// Oldest usable scan, s. Default 0.5.
    pub scan_timeout_s: f64,
    /// Oldest usable odometry, s. Default 0.3.
    pub odom_timeout_s: f64,
    /// How far a stamp may lie in the future before it counts as a clock fault, s.
    /// Default 0.05.
    pub future_tolerance_s: f64,
    /// Footprint (for the re-check) and limits (for the clamp): not part of the safety TOML
    /// section, the runtime sets it from `StackConfig.robot`. Default
    /// `RobotDescription::default()`.
    #[serde(skip)]
    pub robot: RobotDescription,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            scan_timeout_s: 0.5,
            odom_timeout_s: 0.3,
            future_tolerance_s: 0.05,
            robot: RobotDescription::default(),
        }
    }
}

/// What the supervisor looks at each cycle.
#[derive(Debug, Clone, Copy)]
pub struct SafetyInput<'a> {
    /// The time of this control cycle.
    pub now: Stamp,
    /// Stamp of the last scan the planner used (`None`: none yet).
    pub last_scan: Option<Stamp>,
    /// Stamp of the last wheel odometry (`None`: none yet).
    pub last_odom: Option<Stamp>,
    pub plan: &'a Plan,
    /// The scan points the planner was given, map frame.
    pub obstacles_in_map: &'a [Point2],
    pub static_map: Option<&'a DistanceField>,
}

/// Why the supervisor let the command through or stopped the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SafetyState {
    /// The planner's command (clamped) is sent.
    Ok,
    /// `now` is not a finite time.
    InvalidClock,
    /// No scan, or the last is older than the timeout (or from the future). `age_s` is
    /// `None` when there was none.
    StaleScan { age_s: Option<f64> },
    /// Same for wheel odometry.
    StaleOdometry { age_s: Option<f64> },
    /// The planner produced NaN or infinity.
    NonFiniteCommand,
    /// A moving command without an admissible chosen rollout behind it.
    UnverifiedCommand,
    /// The chosen rollout touches an obstacle on re-check; `clearance_m` ≤ 0.
    Collision { clearance_m: f64 },
}

/// The command to send and why.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyDecision {
    pub command: Twist,
    pub state: SafetyState,
}

impl SafetyDecision {
    fn stop(state: SafetyState) -> Self {
        Self {
            command: Twist::STOP,
            state,
        }
    }
}

/// Checks every command before it reaches the motors. Stateless: same inputs, same answer.
#[derive(Debug, Clone, Default)]
pub struct SafetySupervisor {
    cfg: SafetyConfig,
}

impl SafetySupervisor {
    pub fn new(cfg: SafetyConfig) -> Self {
        Self { cfg }
    }

    pub fn config(&self) -> &SafetyConfig {
        &self.cfg
    }

    /// Whether a stamp is usable at `now`: present, finite, not older than `timeout`, not
    /// further in the future than the tolerance. Returns the age on failure.
    fn fresh(&self, now: Stamp, last: Option<Stamp>, timeout: f64) -> Result<(), Option<f64>> {
        let Some(last) = last else { return Err(None) };
        let age = now.since(last);
        if age.is_finite() && age <= timeout && age >= -self.cfg.future_tolerance_s {
            Ok(())
        } else {
            Err(Some(age))
        }
    }

    /// The command to send this cycle.
    pub fn supervise(&self, input: &SafetyInput<'_>) -> SafetyDecision {
        if !input.now.is_finite() {
            return SafetyDecision::stop(SafetyState::InvalidClock);
        }
        if let Err(age_s) = self.fresh(input.now, input.last_scan, self.cfg.scan_timeout_s) {
            return SafetyDecision::stop(SafetyState::StaleScan { age_s });
        }
        if let Err(age_s) = self.fresh(input.now, input.last_odom, self.cfg.odom_timeout_s) {
            return SafetyDecision::stop(SafetyState::StaleOdometry { age_s });
        }
        let plan = input.plan;
        if !plan.command.is_finite() {
            return SafetyDecision::stop(SafetyState::NonFiniteCommand);
        }
        if plan.command == Twist::STOP {
            return SafetyDecision {
                command: Twist::STOP,
                state: SafetyState::Ok,
            };
        }
        // A moving command must be the chosen, admissible candidate of a moving plan.
        let Some(chosen) = plan.chosen_candidate().filter(|c| {
            plan.outcome == PlanOutcome::Moving
                && c.twist == plan.command
                && matches!(c.verdict, Verdict::Admissible { .. })
        }) else {
            return SafetyDecision::stop(SafetyState::UnverifiedCommand);
        };
        // Re-check the rollout independently of the planner's bucketed search.
        if let Some(clearance_m) = self.contact(&chosen.trajectory, input) {
            return SafetyDecision::stop(SafetyState::Collision { clearance_m });
        }
        let command = self.cfg.robot.limits.clamp(plan.command);
        debug_assert!(self.cfg.robot.limits.admits(command));
        SafetyDecision {
            command,
            state: SafetyState::Ok,
        }
    }

    /// The worst clearance of a trajectory if it touches anything, brute force.
    fn contact(&self, trajectory: &[tagalong_core::Pose2], input: &SafetyInput<'_>) -> Option<f64> {
        let r = self.cfg.robot.footprint_radius_m;
        let mut worst: Option<f64> = None;
        let mut note = |c: f64| {
            if c <= 0.0 {
                worst = Some(worst.map_or(c, |w: f64| w.min(c)));
            }
        };
        if trajectory.iter().any(|p| !p.is_finite()) {
            return Some(f64::NEG_INFINITY);
        }
        for pose in trajectory {
            let p = pose.translation();
            for q in input.obstacles_in_map.iter().filter(|q| q.is_finite()) {
                note(p.distance(*q) - r);
            }
            if let Some(d) = input.static_map.and_then(|f| f.distance_at(p)) {
                let res = input.static_map.map_or(0.0, |f| f.resolution);
                note(d - 0.5 * std::f64::consts::SQRT_2 * res - r);
            }
        }
        worst
    }
}
