//! The planner's plain data, shared by the planner ([`crate::dwa`]), its critics
//! ([`crate::critics`]) and the safety supervisor: what one cycle reads ([`PlannerInput`]) and
//! what it answers ([`Plan`]: every candidate with its critics' raw scores and its verdict).
//! Nothing here plans; both the planner and the critics import it, never each other's types.

use serde::{Deserialize, Serialize};
use tagalong_core::{
    DistanceField, Point2, Pose2, PursuitGoal, Stamp, TrackedPerson, Twist, VelocityLimits,
};

/// Everything one planning cycle reads. All positions are in the map frame.
#[derive(Debug, Clone, Copy)]
pub struct PlannerInput<'a> {
    pub stamp: Stamp,
    pub map_from_base: Pose2,
    /// The base's current (measured or last commanded) velocity.
    pub current: Twist,
    pub goal: &'a PursuitGoal,
    /// Scan points in the map frame.
    pub obstacles_in_map: &'a [Point2],
    /// The static map's distance field; the critic inflates it by the footprint radius.
    pub static_map: Option<&'a DistanceField>,
    pub people: &'a [TrackedPerson],
}

/// The (v, ω) box reachable within one control period, within the velocity limits.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DynamicWindow {
    /// m/s
    pub v_min: f64,
    pub v_max: f64,
    /// rad/s
    pub omega_min: f64,
    pub omega_max: f64,
}

impl DynamicWindow {
    /// The window around `current` (clamped into the limits first).
    pub fn around(current: Twist, limits: &VelocityLimits, period_s: f64) -> Self {
        let c = limits.clamp(current);
        let period = if period_s.is_finite() {
            period_s.max(0.0)
        } else {
            0.0
        };
        let (dv, dw) = (
            limits.accel_v.max(0.0) * period,
            limits.accel_omega.max(0.0) * period,
        );
        Self {
            v_min: (c.v - dv).max(-limits.v_reverse_max),
            v_max: (c.v + dv).min(limits.v_max),
            omega_min: (c.omega - dw).max(-limits.omega_max),
            omega_max: (c.omega + dw).min(limits.omega_max),
        }
    }

    /// Whether `t` lies in the window (1e-9 tolerance).
    pub fn contains(&self, t: Twist) -> bool {
        const EPS: f64 = 1e-9;
        t.is_finite()
            && t.v >= self.v_min - EPS
            && t.v <= self.v_max + EPS
            && t.omega >= self.omega_min - EPS
            && t.omega <= self.omega_max + EPS
    }

    /// The point of the window nearest `t`.
    pub fn clamp(&self, t: Twist) -> Twist {
        Twist::new(
            t.v.clamp(self.v_min, self.v_max),
            t.omega.clamp(self.omega_min, self.omega_max),
        )
    }
}

/// One critic's contribution to a candidate, recorded for the dashboard.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CriticScore {
    pub critic: &'static str,
    /// The critic's raw cost (units per critic, see `docs/planning.md`).
    pub raw: f64,
    pub weight: f64,
}

/// Whether a candidate may be chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Verdict {
    /// Every critic accepted; `total` = Σ weight × raw.
    Admissible { total: f64 },
    Rejected {
        critic: &'static str,
        reason: RejectReason,
    },
    /// Not judged to the end: its total is at least `bound`, above the chosen candidate's
    /// (the planner's short-circuit evaluation, `DwaConfig::short_circuit`). The critics with
    /// a cost floor did not run on it, so it may also have been inadmissible.
    Outscored { bound: f64 },
}

/// One sampled (v, ω), its rollout and its scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    pub twist: Twist,
    /// Map-frame poses every `rollout_dt_s` from now; `trajectory[0]` is the current pose.
    pub trajectory: Vec<Pose2>,
    /// Scores of the critics that ran, in order (a rejecting critic ends the list; an
    /// outscored candidate lists those that run on every candidate).
    pub scores: Vec<CriticScore>,
    pub verdict: Verdict,
}

/// What the cycle decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlanOutcome {
    /// Driving the chosen candidate.
    Moving,
    /// Goal reached or `Hold` (or an unusable goal): stopped.
    Holding,
    /// Every candidate was rejected (or the pose is unusable): stopped.
    NoAdmissibleCommand,
}

/// The planner's answer: the command and, for the dashboard, every candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    pub command: Twist,
    /// Index of the chosen candidate in `candidates`.
    pub chosen: Option<usize>,
    pub candidates: Vec<Candidate>,
    pub outcome: PlanOutcome,
    /// The dynamic window of this cycle.
    pub window: DynamicWindow,
}

impl Default for Plan {
    fn default() -> Self {
        Self {
            command: Twist::STOP,
            chosen: None,
            candidates: Vec::new(),
            outcome: PlanOutcome::Holding,
            window: DynamicWindow::default(),
        }
    }
}

impl Plan {
    /// The chosen candidate, if any.
    pub fn chosen_candidate(&self) -> Option<&Candidate> {
        self.chosen.and_then(|i| self.candidates.get(i))
    }

    /// Stop with `outcome` and no candidates.
    pub(crate) fn stop(&mut self, outcome: PlanOutcome) {
        self.command = Twist::STOP;
        self.chosen = None;
        self.candidates.clear();
        self.outcome = outcome;
    }
}

/// Why a critic rejected a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RejectReason {
    /// The footprint touches an obstacle (scan point or static map) at `time_s` into the
    /// rollout; `clearance_m` ≤ 0 is the overlap.
    Contact { time_s: f64, clearance_m: f64 },
    /// The footprint touches the constant-velocity prediction of person `person_id`.
    PersonContact {
        person_id: u64,
        time_s: f64,
        clearance_m: f64,
    },
    /// The rollout closes in on the followed target below `FollowConfig::min_distance_m`.
    TooCloseToTarget { time_s: f64, distance_m: f64 },
    /// The critic produced a non-finite cost (hostile input got through); never chosen.
    NonFiniteScore,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_respects_acceleration_and_limits() {
        let l = VelocityLimits::default();
        let w = DynamicWindow::around(Twist::new(0.38, -1.45), &l, 0.1);
        assert!((w.v_min - 0.30).abs() < 1e-12 && (w.v_max - 0.4).abs() < 1e-12);
        assert!((w.omega_min + 1.5).abs() < 1e-12 && (w.omega_max + 1.15).abs() < 1e-12);
    }
}
