//! Looking at who might be the target: while the target is lost, a person the LiDAR sees
//! near the robot, outside the camera's view and where the re-acquisition prior holds the
//! target possible, is brought into the camera's view by turning in place, so the camera can
//! tell whether it is the target. Without it the camera only ever judges whoever happens to
//! be ahead of the robot on the predictor's path, and a target that walks by beside or
//! behind the robot, seen by the 360° LiDAR only, is never re-identified.
//!
//! Pure: [`Glances::step`] takes the people, the prior, the pose and the time, and says whom
//! to turn toward (if anyone); the stack turns the robot (a circular footprint cannot hit
//! anything by turning in place) and the camera's frames do the rest.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tagalong_core::{
    wrap_angle, CameraIntrinsics, Pose2, ReacquisitionPrior, Stamp, TrackedPerson,
};

/// When and how long to look (`[look]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LookConfig {
    /// Turn to look at candidates while the target is lost. Default false.
    pub enabled: bool,
    /// Candidates within this distance of the robot, m. Default 4.
    pub max_distance_m: f64,
    /// A candidate must lie within this many sigmas of a hypothesis of the re-acquisition
    /// prior (the target tracker's own gate is 3). Default 3.
    pub gate_sigmas: f64,
    /// A candidate counts as in the camera's view inside the FOV less this margin, deg
    /// (a person half out of the image is often not detected). Default 8.
    pub fov_margin_deg: f64,
    /// Keep a candidate in view this long before it counts as looked at (the camera's
    /// frames and the appearance test need a few), s. Default 0.6.
    pub dwell_s: f64,
    /// Give a candidate up after this long (it walks away as fast as the robot turns), s.
    /// Default 3.
    pub max_s: f64,
    /// A candidate seen by the camera (looked at, or simply in view) is not looked at again
    /// for this long, s. Default 15.
    pub recheck_s: f64,
    /// Turn rate while looking, as a fraction of the robot's `omega_max`. Default 0.6.
    pub turn_fraction: f64,
    /// Look only once the target has been lost this long (before that the prediction is
    /// fresh and the pursuit should not turn away from it), s. Default 0.
    pub min_lost_s: f64,
}

impl Default for LookConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            max_distance_m: 4.0,
            gate_sigmas: 3.0,
            fov_margin_deg: 8.0,
            dwell_s: 0.6,
            max_s: 3.0,
            recheck_s: 15.0,
            turn_fraction: 0.6,
            min_lost_s: 0.0,
        }
    }
}

/// The glance now under way.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Current {
    id: u64,
    since: Stamp,
    in_view_since: Option<Stamp>,
}

/// Whom the robot looks at, and whom it has seen lately.
#[derive(Debug, Clone, Default)]
pub struct Glances {
    /// The first step of this loss.
    lost_since: Option<Stamp>,
    current: Option<Current>,
    /// Person id → the last time the camera had them in view (or a glance gave them up).
    seen: BTreeMap<u64, Stamp>,
}

/// Where to turn: the person's id and their bearing from the camera's axis, rad (positive
/// to the left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Glance {
    pub id: u64,
    pub bearing: f64,
}

impl Glances {
    /// Forget everything (the target is held again, or re-tagged).
    pub fn reset(&mut self) {
        self.lost_since = None;
        self.current = None;
        self.seen.clear();
    }

    /// One tick while the target is lost. Returns whom to turn toward, or `None` (pursue
    /// the prediction as usual).
    pub fn step(
        &mut self,
        cfg: &LookConfig,
        now: Stamp,
        map_from_base: Pose2,
        camera: &CameraIntrinsics,
        people: &[TrackedPerson],
        prior: Option<&ReacquisitionPrior>,
    ) -> Option<Glance> {
        if !cfg.enabled || !now.is_finite() || !map_from_base.is_finite() {
            return None;
        }
        let lost_since = *self.lost_since.get_or_insert(now);
        let camera_from_map = (map_from_base * camera.base_from_camera_planar()).inverse();
        let half_fov = (0.5 * camera.hfov() - cfg.fov_margin_deg.to_radians()).max(0.01);
        let base = map_from_base.translation();
        let bearing_of = |p: &TrackedPerson| (camera_from_map * p.position).angle();
        // Everyone in the camera's view now has been judged by it.
        for p in people.iter().filter(|p| p.position.is_finite()) {
            if bearing_of(p).abs() <= half_fov {
                self.seen.insert(p.id, now);
            }
        }
        self.seen.retain(|_, t| now.since(*t) < cfg.recheck_s);
        let lost_long_enough = now.since(lost_since) >= cfg.min_lost_s;
        let candidate = |p: &TrackedPerson| {
            lost_long_enough
                && p.measured
                && p.position.is_finite()
                && p.position.distance(base) <= cfg.max_distance_m
                && prior
                    .and_then(|pr| pr.nearest_sigmas(p.position))
                    .is_some_and(|s| s <= cfg.gate_sigmas)
        };
        // Go on with the current glance while its person is still a candidate.
        if let Some(mut cur) = self.current {
            let person = people
                .iter()
                .find(|p| p.id == cur.id)
                .filter(|p| candidate(p));
            match person {
                Some(p) if now.since(cur.since) < cfg.max_s => {
                    let bearing = bearing_of(p);
                    if bearing.abs() <= half_fov {
                        let since = *cur.in_view_since.get_or_insert(now);
                        if now.since(since) >= cfg.dwell_s {
                            self.current = None;
                            return self.start_next(now, people, &candidate, &bearing_of);
                        }
                    } else {
                        cur.in_view_since = None;
                    }
                    self.current = Some(cur);
                    return Some(Glance {
                        id: cur.id,
                        bearing,
                    });
                }
                _ => {
                    self.seen.insert(cur.id, now);
                    self.current = None;
                }
            }
        }
        self.start_next(now, people, &candidate, &bearing_of)
    }

    /// The candidate the camera has not seen lately that needs the smallest turn, if any.
    fn start_next(
        &mut self,
        now: Stamp,
        people: &[TrackedPerson],
        candidate: &dyn Fn(&TrackedPerson) -> bool,
        bearing_of: &dyn Fn(&TrackedPerson) -> f64,
    ) -> Option<Glance> {
        let seen = &self.seen;
        let next = people
            .iter()
            .filter(|p| candidate(p) && !seen.contains_key(&p.id))
            .min_by(|a, b| {
                bearing_of(a)
                    .abs()
                    .total_cmp(&bearing_of(b).abs())
                    .then(a.id.cmp(&b.id))
            })?;
        self.current = Some(Current {
            id: next.id,
            since: now,
            in_view_since: None,
        });
        Some(Glance {
            id: next.id,
            bearing: bearing_of(next),
        })
    }
}

/// The turn rate toward `bearing` (rad, positive left): proportional near the axis, at most
/// `turn_fraction · omega_max`.
pub fn turn_rate(bearing: f64, omega_max: f64, cfg: &LookConfig) -> f64 {
    let top = cfg.turn_fraction.clamp(0.0, 1.0) * omega_max;
    (2.0 * wrap_angle(bearing)).clamp(-top, top)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::{Point2, WeightedPoint};

    fn person(id: u64, x: f64, y: f64, measured: bool) -> TrackedPerson {
        TrackedPerson {
            id,
            position: Point2::new(x, y),
            heading: 0.0,
            speed: 0.0,
            position_cov: [0.05, 0.0, 0.05],
            measured,
        }
    }

    /// One hypothesis at `(x, y)` with σ = 0.5 m.
    fn prior_at(x: f64, y: f64) -> ReacquisitionPrior {
        ReacquisitionPrior {
            hypotheses: vec![WeightedPoint {
                position: Point2::new(x, y),
                weight: 1.0,
                sigma: 0.5,
            }],
        }
    }

    fn on() -> LookConfig {
        LookConfig {
            enabled: true,
            ..LookConfig::default()
        }
    }

    /// The robot at the origin facing +x.
    fn step(
        g: &mut Glances,
        cfg: &LookConfig,
        t: f64,
        heading: f64,
        people: &[TrackedPerson],
        prior: &ReacquisitionPrior,
    ) -> Option<Glance> {
        g.step(
            cfg,
            Stamp(t),
            Pose2::new(0.0, 0.0, heading),
            &CameraIntrinsics::default(),
            people,
            Some(prior),
        )
    }

    #[test]
    fn a_person_behind_the_robot_where_the_target_may_be_is_looked_at() {
        let prior = prior_at(-2.0, 1.0);
        let people = [person(4, -2.0, 1.2, true)];
        let mut g = Glances::default();
        let glance = step(&mut g, &on(), 1.0, 0.0, &people, &prior).expect("a glance");
        assert_eq!(glance.id, 4);
        assert!(
            glance.bearing > 2.0,
            "behind and to the left: {}",
            glance.bearing
        );
        let w = turn_rate(glance.bearing, 1.5, &on());
        assert!((w - 0.9).abs() < 1e-12, "a full-rate left turn: {w}");
        // Off, nothing happens.
        let mut off = Glances::default();
        assert_eq!(
            step(&mut off, &LookConfig::default(), 1.0, 0.0, &people, &prior),
            None
        );
    }

    #[test]
    fn only_measured_people_near_the_robot_and_inside_the_prior_are_candidates() {
        let mut g = Glances::default();
        let cfg = on();
        let behind = |id, x, y, m| person(id, x, y, m);
        // Beyond the prior's gate (3 σ = 1.5 m from its hypothesis).
        let prior = prior_at(-2.0, 0.0);
        assert_eq!(
            step(
                &mut g,
                &cfg,
                1.0,
                0.0,
                &[behind(1, -2.0, 2.0, true)],
                &prior
            ),
            None
        );
        // Coasting (not measured by the last scan).
        assert_eq!(
            step(
                &mut g,
                &cfg,
                1.1,
                0.0,
                &[behind(2, -2.0, 0.2, false)],
                &prior
            ),
            None
        );
        // Beyond `max_distance_m` though inside the prior.
        let far = prior_at(-5.0, 0.0);
        assert_eq!(
            step(&mut g, &cfg, 1.2, 0.0, &[behind(3, -5.0, 0.0, true)], &far),
            None
        );
        // Already in the camera's view: the camera judges them without a turn.
        let ahead = prior_at(2.0, 0.0);
        assert_eq!(
            step(&mut g, &cfg, 1.3, 0.0, &[behind(5, 2.0, 0.1, true)], &ahead),
            None
        );
        // Without a prior, nobody.
        assert_eq!(
            g.step(
                &cfg,
                Stamp(1.4),
                Pose2::IDENTITY,
                &CameraIntrinsics::default(),
                &[behind(6, -2.0, 0.0, true)],
                None
            ),
            None
        );
    }

    #[test]
    fn a_candidate_in_view_for_the_dwell_is_done_and_not_looked_at_again_until_the_recheck() {
        let cfg = on();
        let prior = prior_at(0.0, 2.0);
        let people = [person(9, 0.0, 2.0, true)];
        let mut g = Glances::default();
        // To the left at 90°: turn toward it.
        let first = step(&mut g, &cfg, 1.0, 0.0, &people, &prior).expect("a glance");
        assert!((first.bearing - std::f64::consts::FRAC_PI_2).abs() < 0.2);
        // Turned: in view, kept in view until the dwell has passed.
        let facing = std::f64::consts::FRAC_PI_2;
        assert!(step(&mut g, &cfg, 1.1, facing, &people, &prior).is_some());
        assert!(step(&mut g, &cfg, 1.5, facing, &people, &prior).is_some());
        assert_eq!(
            step(&mut g, &cfg, 1.8, facing, &people, &prior),
            None,
            "dwell over"
        );
        // Turned away again: not looked at again within `recheck_s` …
        assert_eq!(step(&mut g, &cfg, 5.0, 0.0, &people, &prior), None);
        // … and again after it.
        assert_eq!(
            step(&mut g, &cfg, 20.0, 0.0, &people, &prior).map(|x| x.id),
            Some(9)
        );
    }

    #[test]
    fn a_glance_that_never_gets_its_person_into_view_is_given_up() {
        let cfg = on();
        let prior = prior_at(-2.0, 0.0);
        let people = [person(3, -2.0, 0.0, true)];
        let mut g = Glances::default();
        // The robot never turns (heading stays 0).
        assert!(step(&mut g, &cfg, 0.0, 0.0, &people, &prior).is_some());
        assert!(step(&mut g, &cfg, 2.9, 0.0, &people, &prior).is_some());
        assert_eq!(
            step(&mut g, &cfg, 3.0, 0.0, &people, &prior),
            None,
            "max_s reached"
        );
        assert_eq!(
            step(&mut g, &cfg, 3.1, 0.0, &people, &prior),
            None,
            "and not retried at once"
        );
    }

    #[test]
    fn nobody_is_looked_at_before_the_loss_is_min_lost_s_old() {
        let cfg = LookConfig {
            min_lost_s: 5.0,
            ..on()
        };
        let prior = prior_at(-2.0, 0.0);
        let people = [person(3, -2.0, 0.0, true)];
        let mut g = Glances::default();
        assert_eq!(
            step(&mut g, &cfg, 10.0, 0.0, &people, &prior),
            None,
            "the loss begins"
        );
        assert_eq!(step(&mut g, &cfg, 14.9, 0.0, &people, &prior), None);
        assert_eq!(
            step(&mut g, &cfg, 15.0, 0.0, &people, &prior).map(|x| x.id),
            Some(3)
        );
        // A new loss starts the clock again.
        g.reset();
        assert_eq!(step(&mut g, &cfg, 20.0, 0.0, &people, &prior), None);
    }
}
