//! The safety supervisor between the planner and the motors.
//!
//! Rules, in order: the operator's stop (a dashboard's stop button, held until resumed),
//! an unusable clock, a stale (or missing, or future-stamped) scan and stale
//! odometry each give [`Twist::STOP`]; so does a non-finite command, and a moving command
//! that is not backed by an admissible rollout that re-checks clear against the scan points
//! (and the static map). Whatever passes is clamped to the velocity limits; last, a forward
//! command near something that is not in the static map (a person: within
//! [`SafetyConfig::stop_margin_m`] of the footprint) is slowed along its arc until the
//! footprint approaches it no faster than gap / [`SafetyConfig::min_time_to_contact_s`];
//! below a creep it becomes a turn on the spot (a circular footprint cannot hit anything by
//! rotating). The re-check lets a rollout that starts in contact (a person stepped
//! into the footprint) back off or turn away, but never get closer. The rollout re-check only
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

/// Below this forward speed a slowed command becomes a turn on the spot, m/s.
const MIN_CREEP_MPS: f64 = 0.02;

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
    /// within this gap of the footprint limits the speed towards it
    /// (`min_time_to_contact_s`), m. 0 disables
    /// the rule. Default 0.3 (a person walking at 1.3 m/s towards the robot closes it in
    /// about the base's braking time from 0.4 m/s).
    pub stop_margin_m: f64,
    /// Within `stop_margin_m`, the footprint approaches a point off the static map no faster
    /// than its gap over this time (so it is still this far from contact at the current
    /// approach, longer than the base's 0.5 s braking from 0.4 m/s), s. Default 1.0.
    pub min_time_to_contact_s: f64,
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
            min_time_to_contact_s: 1.0,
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
    /// Something off the static map (a person) is within the stop margin and the command
    /// moved towards it too fast: the command was slowed along its arc (or, below a creep,
    /// the forward speed cut to zero and the turn rate kept). `gap_m`: its distance from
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
        if let Some(clearance_m) =
            self.contact(&chosen.trajectory, input.obstacles_in_map, input.static_map)
        {
            return SafetyDecision::stop(SafetyState::Collision { clearance_m });
        }
        let command = self.cfg.robot.limits.clamp(plan.command);
        debug_assert!(self.cfg.robot.limits.admits(command));
        if let Some((factor, gap_m)) = chosen
            .trajectory
            .first()
            .and_then(|pose| self.approach_limit(*pose, command.v, input))
        {
            // Slower along the same arc (v and ω scaled together: the re-checked path), or,
            // below a creep, turning on the spot (a circular footprint cannot hit anything
            // by rotating).
            let slowed = Twist::new(command.v * factor, command.omega * factor);
            let command = if slowed.v < MIN_CREEP_MPS {
                Twist::new(0.0, command.omega)
            } else {
                slowed
            };
            return SafetyDecision {
                command,
                state: SafetyState::ObstacleAhead { gap_m },
            };
        }
        SafetyDecision {
            command,
            state: SafetyState::Ok,
        }
    }

    /// The speed factor (≤ 1) that keeps the footprint's approach to every scan point off
    /// the static map within `stop_margin_m` of it below `gap / min_time_to_contact_s`, and
    /// the nearest such gap; `None` when no point limits the command. The approach speed is
    /// the forward speed's component towards the point, so this holds straight ahead,
    /// ahead-and-aside while turning and beside the robot while it drives past.
    fn approach_limit(
        &self,
        pose: tagalong_core::Pose2,
        v: f64,
        input: &SafetyInput<'_>,
    ) -> Option<(f64, f64)> {
        let margin = self.cfg.stop_margin_m;
        let ttc = self.cfg.min_time_to_contact_s;
        if !(margin > 0.0 && ttc > 0.0 && v > 0.0 && pose.is_finite()) {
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
        let mut limit: Option<(f64, f64)> = None;
        for q in input.obstacles_in_map.iter().filter(|q| q.is_finite()) {
            let d = p.distance(*q);
            let gap = d - r;
            if gap >= margin || d < 1e-9 || !off_map(q) {
                continue;
            }
            let towards = (c * (q.x - p.x) + s * (q.y - p.y)) / d;
            if towards <= 0.0 {
                continue;
            }
            let factor = (gap.max(0.0) / ttc / (v * towards)).min(1.0);
            if factor < 1.0 {
                limit = Some(match limit {
                    Some((f, g)) => (f.min(factor), g.min(gap)),
                    None => (factor, gap),
                });
            }
        }
        limit
    }

    /// The worst clearance of a trajectory if it touches anything it does not already touch
    /// now, brute force: a pose in contact with a scan point (or the static map) counts only
    /// where it is nearer to that point (the map) than the start, so backing off or turning
    /// away from something already inside the footprint stays allowed. The static map's
    /// clearance is a lower bound ([`map_distance_bound`]).
    fn contact(
        &self,
        trajectory: &[tagalong_core::Pose2],
        obstacles_in_map: &[Point2],
        static_map: Option<&DistanceField>,
    ) -> Option<f64> {
        let r = self.cfg.robot.footprint_radius_m;
        let mut worst: Option<f64> = None;
        let mut note = |c: f64, now: f64| {
            if c <= 0.0 && c < now {
                worst = Some(worst.map_or(c, |w: f64| w.min(c)));
            }
        };
        if trajectory.iter().any(|p| !p.is_finite()) {
            return Some(f64::NEG_INFINITY);
        }
        let start = trajectory.first()?.translation();
        let map_now = static_map
            .and_then(|f| map_distance_bound(f, start))
            .map_or(f64::INFINITY, |d| d - r);
        // Each scan point against every pose: `worst` is a minimum, which does not depend on
        // the order the contacts are noted in, so the point's clearance from the start is
        // taken once per point rather than once per pose, and a pose whose squared distance
        // from it exceeds (r + 1 nm)² (clearance certainly > 0, never noted) skips the root.
        let far2 = (r + 1e-9) * (r + 1e-9);
        for q in obstacles_in_map.iter().filter(|q| q.is_finite()) {
            let now = start.distance(*q) - r;
            for pose in trajectory {
                let d2 = (pose.translation() - *q).norm_squared();
                if d2 > far2 {
                    continue;
                }
                note(d2.sqrt() - r, now);
            }
        }
        for pose in trajectory {
            if let Some(d) = static_map.and_then(|f| map_distance_bound(f, pose.translation())) {
                note(d - r, map_now);
            }
        }
        worst
    }
}

/// A lower bound on the distance from `p` to the nearest occupied cell of `field`'s grid (the
/// cell's square), m: the field holds centre-to-centre distances, so half a cell diagonal and
/// `p`'s offset from its own cell's centre are taken off. `None` outside the field.
pub fn map_distance_bound(field: &DistanceField, p: Point2) -> Option<f64> {
    let d = field.distance_at(p)?;
    let res = field.resolution;
    let q = field.origin.inverse() * p;
    let (gx, gy) = (q.x / res, q.y / res);
    let centre_offset = res * (gx - gx.floor() - 0.5).hypot(gy - gy.floor() - 0.5);
    Some(d - centre_offset - std::f64::consts::FRAC_1_SQRT_2 * res)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::{OccupancyGrid, OccupancyState, Pose2};

    /// The contact check as first written (every point against every pose, the start's
    /// clearance per pose): the reference.
    fn contact_reference(
        r: f64,
        trajectory: &[Pose2],
        obstacles: &[Point2],
        static_map: Option<&DistanceField>,
    ) -> Option<f64> {
        let mut worst: Option<f64> = None;
        let mut note = |c: f64, now: f64| {
            if c <= 0.0 && c < now {
                worst = Some(worst.map_or(c, |w: f64| w.min(c)));
            }
        };
        if trajectory.iter().any(|p| !p.is_finite()) {
            return Some(f64::NEG_INFINITY);
        }
        let start = trajectory.first()?.translation();
        let map_now = static_map
            .and_then(|f| map_distance_bound(f, start))
            .map_or(f64::INFINITY, |d| d - r);
        for pose in trajectory {
            let p = pose.translation();
            for q in obstacles.iter().filter(|q| q.is_finite()) {
                note(p.distance(*q) - r, start.distance(*q) - r);
            }
            if let Some(d) = static_map.and_then(|f| map_distance_bound(f, p)) {
                note(d - r, map_now);
            }
        }
        worst
    }

    /// Points taken once each and far poses skipping the root change no verdict, bit for
    /// bit: rollouts grazing, touching and crossing points (some exactly at the footprint's
    /// radius), hostile points, with and without a static map.
    #[test]
    fn the_contact_check_is_the_first_versions_bit_for_bit() {
        let mut next = tagalong_core::test_rng::xorshift_below(33);
        let mut uniform =
            |lo: f64, hi: f64| lo + (hi - lo) * (next(1 << 30) as f64 / (1u64 << 30) as f64);
        let mut g = OccupancyGrid::new(
            80,
            80,
            0.05,
            Pose2::new(-2.0, -2.0, 0.0),
            OccupancyState::Free,
        );
        for i in 0..80 {
            g.set(
                tagalong_core::CellIndex { ix: i, iy: 50 },
                OccupancyState::Occupied,
            );
        }
        let field = g.distance_field();
        let sup = SafetySupervisor::default();
        let r = sup.cfg.robot.footprint_radius_m;
        let mut contacts = 0;
        for case in 0..400 {
            let start = Pose2::new(uniform(-0.5, 0.5), uniform(-0.5, 0.5), uniform(-3.0, 3.0));
            let (v, w) = (uniform(-0.4, 0.4), uniform(-1.5, 1.5));
            let trajectory: Vec<Pose2> = (0..20)
                .map(|k| {
                    let t = 0.1 * k as f64;
                    start * Pose2::new(v * t, 0.0, w * t)
                })
                .collect();
            let mut obstacles: Vec<Point2> = (0..uniform(0.0, 300.0) as usize)
                .map(|_| Point2::new(uniform(-2.0, 2.0), uniform(-2.0, 2.0)))
                .collect();
            // Points at exactly the footprint's radius from a pose, and hostile ones.
            for k in [0usize, 7, 19] {
                let p = trajectory[k].translation();
                let a = uniform(-3.0, 3.0);
                obstacles.push(p + Point2::new(a.cos(), a.sin()) * r);
            }
            obstacles.extend([Point2::new(f64::NAN, 0.0), Point2::new(f64::INFINITY, 1.0)]);
            let map = (case % 2 == 0).then_some(&field);
            let got = sup.contact(&trajectory, &obstacles, map);
            let want = contact_reference(r, &trajectory, &obstacles, map);
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "case {case}");
            contacts += got.is_some() as usize;
        }
        assert!(
            contacts > 50,
            "only {contacts} contacts: the cases test little"
        );
    }
}
