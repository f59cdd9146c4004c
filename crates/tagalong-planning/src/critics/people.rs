//! The people clearance critic: the footprint against each tracked person's
//! constant-velocity predicted motion.

use super::{clearance_cost, cost_floor_at, Critic, CriticResult, CycleInfo, Rollout};
use crate::plan::{PlannerInput, RejectReason};
use serde::{Deserialize, Serialize};
use tagalong_core::Point2;

/// Clearance from people's constant-velocity predicted motion. Raw cost ∈ [0, 1]: 1 at
/// contact, 0 beyond `personal_space_m` of clearance (worst person, worst time).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PeopleClearanceConfig {
    /// Default 1.5.
    pub weight: f64,
    /// A person's body radius, m. Default 0.25.
    pub person_radius_m: f64,
    /// Personal-space margin beyond contact that costs, m. Default 0.5.
    pub personal_space_m: f64,
    /// Clearance kept from a person's predicted position beyond contact: a rollout that
    /// comes nearer than this (and nearer than standing still would) is rejected, m. It
    /// covers the track's position error and the person's change of pace within the
    /// horizon. Default 0.1.
    pub padding_m: f64,
}

impl Default for PeopleClearanceConfig {
    fn default() -> Self {
        Self {
            weight: 1.5,
            person_radius_m: 0.25,
            personal_space_m: 0.5,
            padding_m: 0.1,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct MovingPerson {
    id: u64,
    position: Point2,
    velocity: Point2,
}

/// People vs the footprint: rejects on contact (within `padding_m`) with the *predicted*
/// person, unless the
/// rollout is no closer to them at that time than standing still would be (stopping, turning
/// in place and backing off stay admissible when someone walks at us; the robot never freezes
/// into `NoAdmissibleCommand` because of another's motion).
#[derive(Debug, Clone, Default)]
pub struct PeopleClearance {
    cfg: PeopleClearanceConfig,
    contact: f64,
    people: Vec<MovingPerson>,
    /// Per rollout step `k` and kept person `i` (at `k * people.len() + i`): the person's
    /// predicted position at `k * dt` and the standing robot's clearance from it, the same
    /// for every rollout of the cycle (the same expressions `score` would evaluate).
    table: Vec<(Point2, f64)>,
    /// The cycle the table was built for: its start and rollout step.
    table_for: (tagalong_core::Pose2, f64),
    /// The cost of the clearance where the robot stands now ([`Critic::cost_floor`]).
    floor: f64,
}

impl PeopleClearance {
    pub fn new(cfg: PeopleClearanceConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }
}

impl Critic for PeopleClearance {
    fn name(&self) -> &'static str {
        "PeopleClearance"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    /// A rollout's cost is that of its least clearance over poses and people, at most the
    /// clearance of its first pose (the robot now, at `t = 0`): no rollout costs less.
    fn cost_floor(&self) -> Option<f64> {
        Some(self.floor)
    }
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>) {
        self.contact = cycle.footprint_radius_m + self.cfg.person_radius_m.max(0.0);
        let space = self.cfg.personal_space_m.max(0.0);
        let here = cycle.start.translation();
        self.people.clear();
        for p in input.people {
            if !p.position.is_finite() {
                continue;
            }
            // A person whose motion is unknown is taken as standing.
            let velocity = Some(p.velocity())
                .filter(|v| v.is_finite())
                .unwrap_or(Point2::ZERO);
            let travel = velocity.norm() * cycle.horizon_s;
            if here.distance(p.position) > cycle.reach_m + travel + self.contact + space {
                continue;
            }
            self.people.push(MovingPerson {
                id: p.id,
                position: p.position,
                velocity,
            });
        }
        self.table.clear();
        self.table_for = (cycle.start, cycle.dt);
        let steps = if cycle.dt > 0.0 && (cycle.horizon_s / cycle.dt).is_finite() {
            ((cycle.horizon_s / cycle.dt).round().max(0.0) as usize).min(10_000)
        } else {
            0
        };
        for k in 0..=steps {
            let t = k as f64 * cycle.dt;
            for p in &self.people {
                let at = p.position + p.velocity * t;
                let standing = here.distance(at) - self.contact;
                self.table.push((at, standing));
            }
        }
        // The standing clearances at t = 0 are the table's first row.
        let now = self.table[..self.people.len()]
            .iter()
            .fold(f64::INFINITY, |m, &(_, standing)| m.min(standing));
        self.floor = cost_floor_at(now, space);
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        let space = self.cfg.personal_space_m.max(0.0);
        let padding = self.cfg.padding_m.max(0.0);
        let mut min_clear = f64::INFINITY;
        let n = self.people.len();
        let tabled = self.table_for.0 == r.cycle.start
            && self.table_for.1.to_bits() == r.dt.to_bits()
            && r.poses.len() * n <= self.table.len();
        for (k, pose) in r.poses.iter().enumerate() {
            let t = r.time(k);
            for (i, p) in self.people.iter().enumerate() {
                let (at, standing) = if tabled {
                    self.table[k * n + i]
                } else {
                    let at = p.position + p.velocity * t;
                    (at, r.cycle.start.translation().distance(at) - self.contact)
                };
                let clear = pose.translation().distance(at) - self.contact;
                // A person walking into a robot that stays put is not the rollout's fault:
                // only contact that is worse than standing still rejects.
                if clear <= padding && clear < standing - 1e-9 {
                    return CriticResult::Reject(RejectReason::PersonContact {
                        person_id: p.id,
                        time_s: t,
                        clearance_m: clear,
                    });
                }
                min_clear = min_clear.min(clear);
            }
        }
        CriticResult::Cost(clearance_cost(min_clear, space))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critics::testing::{cost, cycle, input, person, score};
    use crate::goal::GoalView;
    use tagalong_core::{Pose2, PursuitGoal, TrackedPerson, Twist};

    const AHEAD: GoalView = GoalView::Aim {
        aim: Point2::new(5.0, 0.0),
        is_final: true,
    };

    fn scored(people: &[TrackedPerson], twist: Twist) -> CriticResult {
        let goal = PursuitGoal::Hold;
        let input = input(Pose2::IDENTITY, &goal, &[], None, people);
        let mut critic = PeopleClearance::new(PeopleClearanceConfig::default());
        score(&mut critic, &input, &cycle(Pose2::IDENTITY, AHEAD), twist)
    }

    #[test]
    fn rejects_driving_into_a_standing_person() {
        let people = [person(7, Point2::new(1.2, 0.0), Point2::ZERO)];
        match scored(&people, Twist::new(0.4, 0.0)) {
            CriticResult::Reject(RejectReason::PersonContact {
                person_id,
                time_s,
                clearance_m,
            }) => {
                assert_eq!(person_id, 7);
                assert!(time_s > 0.0 && clearance_m <= 0.1, "{time_s} {clearance_m}");
            }
            other => panic!("driving into a person must be rejected: {other:?}"),
        }
        assert_eq!(cost(scored(&people, Twist::STOP)), 0.0);
    }

    #[test]
    fn a_person_walking_at_the_robot_never_makes_stopping_inadmissible() {
        // Walking at 1 m/s straight at the robot: contact in 0.8 s whatever the robot does.
        let people = [person(3, Point2::new(1.5, 0.0), Point2::new(-1.0, 0.0))];
        assert_eq!(cost(scored(&people, Twist::STOP)), 1.0);
        assert_eq!(cost(scored(&people, Twist::new(0.0, 1.0))), 1.0);
        assert!(matches!(
            scored(&people, Twist::new(0.4, 0.0)),
            CriticResult::Reject(RejectReason::PersonContact { person_id: 3, .. })
        ));
    }

    #[test]
    fn cost_grows_inside_personal_space_and_ignores_hostile_tracks() {
        let straight = Twist::new(0.4, 0.0);
        // Passing 1.3 m beside a person: clearance 0.6 m > personal space 0.5 m.
        let beside = [person(1, Point2::new(0.4, 1.3), Point2::ZERO)];
        assert_eq!(cost(scored(&beside, straight)), 0.0);
        // 1.0 m beside: clearance 0.3 m, 0.2 m into the personal space.
        let close = [person(1, Point2::new(0.4, 1.0), Point2::ZERO)];
        assert!((cost(scored(&close, straight)) - 0.4).abs() < 1e-9);
        // A track with a non-finite position is skipped, one with NaN motion stands.
        let hostile = [
            person(2, Point2::new(f64::NAN, 0.0), Point2::ZERO),
            TrackedPerson {
                speed: f64::NAN,
                ..person(4, Point2::new(0.4, 1.0), Point2::ZERO)
            },
        ];
        assert!((cost(scored(&hostile, straight)) - 0.4).abs() < 1e-9);
    }
}
