//! The safety supervisor between the planner and the motors.
//!
//! Rules, in order: the operator's stop (a dashboard's stop button, held until resumed),
//! an unusable clock, a stale (or missing, or future-stamped) scan and stale
//! odometry each give [`Twist::STOP`]; so does a non-finite command, and a moving command
//! that is not backed by an admissible rollout that re-checks clear against the scan points
//! (and the static map). Whatever passes is clamped to the velocity limits; last, a forward
//! speed with something that is not in the static map (a person) inside the footprint plus
//! [`SafetyConfig::stop_margin_m`] straight ahead is cut to zero (turning on the spot stays
//! allowed: a circular footprint cannot hit anything by rotating). The rollout re-check only
//! sees people where the scan saw them; people move, so the robot never drives on into one
//! that stepped in front of it.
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
    /// A scan point off the static map (farther than `static_map_tolerance_m` from it)
    /// within this gap straight ahead of the footprint stops forward motion, m. 0 disables
    /// the rule. Default 0.3 (a person walking at 1.3 m/s towards the robot closes it in
    /// about the base's braking time from 0.4 m/s).
    pub stop_margin_m: f64,
    /// How near the static map a scan point counts as the map (a wall), not a person, m.
    /// Default 0.2.
    pub static_map_tolerance_m: f64,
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
            stop_margin_m: 0.3,
            static_map_tolerance_m: 0.2,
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
    /// The operator holds the robot stopped (a dashboard's stop button): the first rule,
    /// before any other, gives [`Twist::STOP`].
    pub operator_stop: bool,
}

/// Why the supervisor let the command through or stopped the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SafetyState {
    /// The planner's command (clamped) is sent.
    Ok,
    /// The operator stopped the robot and has not resumed it.
    OperatorStop,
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
    /// Something off the static map (a person) is within the stop margin straight ahead:
    /// the forward speed was cut to zero, the turn rate kept. `gap_m`: its distance from
    /// the footprint.
    ObstacleAhead { gap_m: f64 },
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
        if input.operator_stop {
            return SafetyDecision::stop(SafetyState::OperatorStop);
        }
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
        if command.v > 0.0 {
            if let Some(gap_m) = chosen
                .trajectory
                .first()
                .and_then(|pose| self.obstacle_ahead(*pose, input))
            {
                return SafetyDecision {
                    command: Twist::new(0.0, command.omega),
                    state: SafetyState::ObstacleAhead { gap_m },
                };
            }
        }
        SafetyDecision {
            command,
            state: SafetyState::Ok,
        }
    }

    /// The nearest gap to a scan point off the static map inside the corridor straight
    /// ahead of the footprint at `pose` (as wide as the footprint, `stop_margin_m` long),
    /// if any.
    fn obstacle_ahead(&self, pose: tagalong_core::Pose2, input: &SafetyInput<'_>) -> Option<f64> {
        let margin = self.cfg.stop_margin_m;
        if !(margin > 0.0) || !pose.is_finite() {
            return None;
        }
        let r = self.cfg.robot.footprint_radius_m;
        let p = pose.translation();
        let (c, s) = (pose.theta.cos(), pose.theta.sin());
        let off_map = |q: &Point2| {
            input
                .static_map
                .and_then(|f| f.distance_at(*q))
                .is_none_or(|d| d > self.cfg.static_map_tolerance_m)
        };
        input
            .obstacles_in_map
            .iter()
            .filter(|q| q.is_finite())
            .filter_map(|q| {
                let (dx, dy) = (q.x - p.x, q.y - p.y);
                let ahead = c * dx + s * dy;
                let lateral = (-s * dx + c * dy).abs();
                let gap = p.distance(*q) - r;
                (ahead > 0.0 && lateral < r && gap < margin && off_map(q)).then_some(gap)
            })
            .reduce(f64::min)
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
