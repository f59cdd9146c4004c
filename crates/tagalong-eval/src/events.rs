//! Occlusion events, re-acquisition, ID switches and following figures from a ground-truth
//! timeline (definitions in `docs/evaluation.md`).
//!
//! Everything is computed from truth: an *occlusion event* is a maximal interval of at least
//! `min_event_s` in which the target is not observable (the camera would not detect it and too
//! few LiDAR beams hit it), so every predictor is scored on the occlusions it actually met.

use serde::{Deserialize, Serialize};
use tagalong_core::Point2;

/// Thresholds of the evaluation, with the values of the definitions as defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Shortest unobservable interval that counts as an occlusion event, s. Default 1.0.
    pub min_event_s: f64,
    /// Estimate-to-truth distance for a correct re-acquisition, m. Default 0.5.
    pub reacquire_radius_m: f64,
    /// Re-acquisition must happen within this long after the target is observable again, s.
    /// Default 10.0.
    pub reacquire_window_s: f64,
    /// Without re-acquisition this long after the event's start (or by the end of the run),
    /// the event is a re-tag failure, s. Default 30.0.
    pub retag_timeout_s: f64,
    /// The estimate must follow another person at least this long to count as an ID switch, s.
    /// Default 1.0.
    pub id_switch_min_s: f64,
    /// Following distance band counted as "in range", m. Default 0.8–3.0.
    pub following_min_m: f64,
    pub following_max_m: f64,
    /// Personal-space margin around the footprint, m. Default 0.45.
    pub personal_space_m: f64,
    /// A robot slower than this is standing, m/s (its true speed between samples). Default
    /// 0.05.
    pub stall_speed_mps: f64,
    /// A stand behind the held target (see [`TimelineScore::stalls`]) counts as an episode
    /// from this long, s. Default 5.0.
    pub stall_min_s: f64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            min_event_s: 1.0,
            reacquire_radius_m: 0.5,
            reacquire_window_s: 10.0,
            retag_timeout_s: 30.0,
            id_switch_min_s: 1.0,
            following_min_m: 0.8,
            following_max_m: 3.0,
            personal_space_m: 0.45,
            stall_speed_mps: 0.05,
            stall_min_s: 5.0,
        }
    }
}

/// One evaluation tick: ground truth beside what the stack reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimelineSample {
    /// Simulation time, s.
    pub t: f64,
    /// Truth: the target is observable (camera would detect it, or enough LiDAR beams hit it).
    pub observable: bool,
    /// Truth: the target's position, map frame.
    pub target_position: Point2,
    /// Truth: the robot's position, map frame.
    pub robot_position: Point2,
    /// Stack: the target is reported as tracked (with measurements, not coasting or lost).
    pub tracked: bool,
    /// Stack: the target estimate, map frame, if any.
    pub estimate: Option<Point2>,
    /// Truth: the person whose measurements the stack's target estimate follows (the person
    /// behind the matched detection, else the nearest person within the re-acquisition radius).
    pub estimate_person: Option<u32>,
    /// Truth: the target's person id.
    pub target_id: u32,
    /// Truth: smallest gap between the robot's footprint and any person's body, m.
    pub people_clearance_m: f64,
}

impl TimelineSample {
    /// Whether the stack holds the *true* target here: tracked, its measurements from the
    /// target, its estimate within the re-acquisition radius.
    pub fn holds_true_target(&self, cfg: &EvalConfig) -> bool {
        self.tracked
            && self.estimate_person == Some(self.target_id)
            && self
                .estimate
                .is_some_and(|e| e.distance(self.target_position) <= cfg.reacquire_radius_m)
    }
}

/// How one occlusion event ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventOutcome {
    /// Re-acquired correctly within the window; `time_s` runs from the event's start.
    Reacquired { time_s: f64 },
    /// Re-acquired, but later than the window allows.
    Late { time_s: f64 },
    /// Never re-acquired within the re-tag timeout (or by the end of the run).
    RetagFailure,
    /// The run ended before the outcome could be known (event or window cut by the end).
    Censored,
}

/// Why an event that was not re-acquired in time failed: what the stack did most of the time
/// in the window after the target became observable again (for diagnosis, not scoring).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureCause {
    /// The estimate followed another person (an ID switch or a wrong re-acquisition).
    WrongPerson,
    /// The stack reported the target tracked, but its estimate was on nobody (a ghost track on
    /// clutter, or the EKF drifted away).
    Ghost,
    /// The estimate was on the true target but farther than the re-acquisition radius.
    Imprecise,
    /// The stack did not report the target tracked (coasting, lost or searching).
    NotReacquired,
}

impl FailureCause {
    /// Every cause, in declaration (and priority-tie) order.
    pub const ALL: [FailureCause; 4] = [
        FailureCause::WrongPerson,
        FailureCause::Ghost,
        FailureCause::Imprecise,
        FailureCause::NotReacquired,
    ];
}

/// One occlusion event and its outcome.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OcclusionEvent {
    /// s
    pub start: f64,
    /// First time the target was observable again, s (`None` if the run ended first).
    pub end: Option<f64>,
    /// s (to the end of the run for a censored event)
    pub duration: f64,
    pub outcome: EventOutcome,
    /// For a scored event that was not re-acquired in time: the dominant failure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<FailureCause>,
    /// Whether the stack held the true target at the last tick before the event (an event
    /// that starts while the target is already lost is a consequence, not a new loss).
    #[serde(default)]
    pub held_at_start: bool,
    /// Truth: robot–target distance when the target became observable again, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_distance_at_end_m: Option<f64>,
}

impl OcclusionEvent {
    pub fn is_success(&self) -> bool {
        matches!(self.outcome, EventOutcome::Reacquired { .. })
    }

    /// Whether the event counts in the re-acquisition rate (its outcome is known).
    pub fn is_scored(&self) -> bool {
        !matches!(self.outcome, EventOutcome::Censored)
    }
}

/// Everything computed from one run's timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimelineScore {
    pub events: Vec<OcclusionEvent>,
    /// Episodes (≥ `id_switch_min_s`) in which the estimate followed another person.
    pub id_switches: usize,
    /// Mean robot–target distance while tracked, m (`None` if never tracked).
    pub following_mean_distance_m: Option<f64>,
    /// Fraction of tracked time with the distance inside the following band.
    pub following_time_in_range: Option<f64>,
    /// Time some person spent within `personal_space_m` of the footprint, s.
    pub personal_space_violation_s: f64,
    /// Fraction of the run (after the first tag) in which the target was reported tracked.
    pub tracked_fraction: f64,
    /// Stands behind the target: maximal stretches in which the stack holds the true target,
    /// the robot is farther from it than the following band (`following_max_m`) and the
    /// robot's true speed is below `stall_speed_mps`, lasting at least `stall_min_s`. The
    /// planner's wedges (a cut corner every allowed arc touches) and people standing in its
    /// way show up here.
    #[serde(default)]
    pub stalls: usize,
    /// Their total time, s.
    #[serde(default)]
    pub stall_s: f64,
}

impl TimelineScore {
    pub fn successes(&self) -> usize {
        self.events.iter().filter(|e| e.is_success()).count()
    }

    pub fn scored(&self) -> usize {
        self.events.iter().filter(|e| e.is_scored()).count()
    }

    /// The scored events that began with the target held, and how many were re-acquired.
    pub fn held_at_start(&self) -> crate::paired::CaseCounts {
        let held = || {
            self.events
                .iter()
                .filter(|e| e.is_scored() && e.held_at_start)
        };
        crate::paired::CaseCounts {
            successes: held().filter(|e| e.is_success()).count(),
            events: held().count(),
        }
    }

    pub fn retag_failures(&self) -> usize {
        self.events
            .iter()
            .filter(|e| e.outcome == EventOutcome::RetagFailure)
            .count()
    }
}

/// The dominant failure in `window` (samples from the end of an event up to `until`).
fn failure_cause(window: &[TimelineSample], until: f64, cfg: &EvalConfig) -> Option<FailureCause> {
    let mut counts = [0usize; 4];
    for s in window.iter().take_while(|s| s.t <= until + 1e-9) {
        let cause = match (s.tracked, s.estimate_person) {
            (false, _) => FailureCause::NotReacquired,
            (true, Some(p)) if p != s.target_id => FailureCause::WrongPerson,
            (true, Some(_)) => FailureCause::Imprecise,
            (true, None) => match s.estimate {
                Some(e) if e.distance(s.target_position) <= cfg.reacquire_radius_m => {
                    FailureCause::Imprecise
                }
                _ => FailureCause::Ghost,
            },
        };
        counts[cause as usize] += 1;
    }
    // Any stretch on another person is the failure that matters most (it is an ID switch).
    if counts[FailureCause::WrongPerson as usize] >= 10 {
        return Some(FailureCause::WrongPerson);
    }
    let best = (0..4).max_by_key(|&k| (counts[k], std::cmp::Reverse(k)))?;
    (counts[best] > 0).then_some(FailureCause::ALL[best])
}

/// Score a timeline (samples in increasing time, uniformly or not).
pub fn score_timeline(samples: &[TimelineSample], cfg: &EvalConfig) -> TimelineScore {
    let run_end = samples.last().map_or(0.0, |s| s.t);
    // Evaluation starts once the stack first holds the true target (the operator's tag).
    let first = samples
        .iter()
        .position(|s| s.holds_true_target(cfg))
        .unwrap_or(samples.len());
    let samples = &samples[first..];

    let mut events = Vec::new();
    let mut i = 0;
    while i < samples.len() {
        if samples[i].observable {
            i += 1;
            continue;
        }
        let start = samples[i].t;
        let mut j = i;
        while j < samples.len() && !samples[j].observable {
            j += 1;
        }
        let end = samples.get(j).map(|s| s.t);
        let duration = end.unwrap_or(run_end) - start;
        if duration >= cfg.min_event_s - 1e-9 {
            let outcome = match end {
                None => EventOutcome::Censored,
                Some(end_t) => {
                    let reacq = samples[j..]
                        .iter()
                        .take_while(|s| s.t <= start + cfg.retag_timeout_s + 1e-9)
                        .find(|s| s.holds_true_target(cfg))
                        .map(|s| s.t);
                    match reacq {
                        Some(t) if t <= end_t + cfg.reacquire_window_s + 1e-9 => {
                            EventOutcome::Reacquired { time_s: t - start }
                        }
                        Some(t) => EventOutcome::Late { time_s: t - start },
                        None if run_end < end_t + cfg.reacquire_window_s => EventOutcome::Censored,
                        None => EventOutcome::RetagFailure,
                    }
                }
            };
            let failure = match (outcome, end) {
                (EventOutcome::Late { .. } | EventOutcome::RetagFailure, Some(end_t)) => {
                    failure_cause(&samples[j..], end_t + cfg.reacquire_window_s, cfg)
                }
                _ => None,
            };
            events.push(OcclusionEvent {
                start,
                end,
                duration,
                outcome,
                failure,
                held_at_start: i > 0 && samples[i - 1].holds_true_target(cfg),
                robot_distance_at_end_m: samples
                    .get(j)
                    .map(|s| s.robot_position.distance(s.target_position)),
            });
        }
        i = j;
    }

    // ID switches: maximal episodes in which the estimate follows someone else.
    let mut id_switches = 0;
    let mut k = 0;
    while k < samples.len() {
        let wrong = |s: &TimelineSample| s.estimate_person.is_some_and(|p| p != s.target_id);
        if !wrong(&samples[k]) {
            k += 1;
            continue;
        }
        let t0 = samples[k].t;
        let mut m = k;
        while m < samples.len() && wrong(&samples[m]) {
            m += 1;
        }
        let t1 = samples.get(m).map_or(run_end, |s| s.t);
        if t1 - t0 >= cfg.id_switch_min_s - 1e-9 {
            id_switches += 1;
        }
        k = m;
    }

    // Time-weighted following and safety figures.
    let mut tracked_time = 0.0;
    let mut in_range_time = 0.0;
    let mut distance_integral = 0.0;
    let mut personal_space = 0.0;
    let mut total = 0.0;
    let (mut stalls, mut stall_s, mut stand) = (0usize, 0.0, 0.0);
    let mut end_stand = |stand: &mut f64| {
        if *stand >= cfg.stall_min_s - 1e-9 {
            stalls += 1;
            stall_s += *stand;
        }
        *stand = 0.0;
    };
    for w in samples.windows(2) {
        let (s, dt) = (&w[0], (w[1].t - w[0].t).max(0.0));
        total += dt;
        let slow =
            dt > 0.0 && w[1].robot_position.distance(s.robot_position) < cfg.stall_speed_mps * dt;
        let behind = s.robot_position.distance(s.target_position) > cfg.following_max_m;
        if slow && behind && s.holds_true_target(cfg) {
            stand += dt;
        } else {
            end_stand(&mut stand);
        }
        if s.people_clearance_m < cfg.personal_space_m {
            personal_space += dt;
        }
        if s.tracked {
            let d = s.robot_position.distance(s.target_position);
            tracked_time += dt;
            distance_integral += d * dt;
            if (cfg.following_min_m..=cfg.following_max_m).contains(&d) {
                in_range_time += dt;
            }
        }
    }
    end_stand(&mut stand);
    TimelineScore {
        events,
        id_switches,
        stalls,
        stall_s,
        following_mean_distance_m: (tracked_time > 0.0).then(|| distance_integral / tracked_time),
        following_time_in_range: (tracked_time > 0.0).then(|| in_range_time / tracked_time),
        personal_space_violation_s: personal_space,
        tracked_fraction: if total > 0.0 {
            tracked_time / total
        } else {
            0.0
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.1;

    /// A timeline at 10 Hz from a closure giving (observable, tracked, estimate_person).
    fn timeline(n: usize, f: impl Fn(f64) -> (bool, bool, Option<u32>)) -> Vec<TimelineSample> {
        (0..n)
            .map(|k| {
                let t = k as f64 * DT;
                let (observable, tracked, estimate_person) = f(t);
                TimelineSample {
                    t,
                    observable,
                    target_position: Point2::new(t * 0.3, 0.0),
                    robot_position: Point2::new(t * 0.3 - 1.2, 0.0),
                    tracked,
                    estimate: Some(Point2::new(t * 0.3 + 0.1, 0.0)),
                    estimate_person,
                    target_id: 0,
                    people_clearance_m: 2.0,
                }
            })
            .collect()
    }

    fn between(t: f64, a: f64, b: f64) -> bool {
        t >= a - 1e-9 && t < b - 1e-9
    }

    #[test]
    fn an_interval_of_0_9_s_is_not_an_event() {
        let s = timeline(300, |t| {
            (!between(t, 5.0, 5.9), !between(t, 5.0, 5.9), Some(0))
        });
        assert!(score_timeline(&s, &EvalConfig::default()).events.is_empty());
        let s = timeline(300, |t| {
            (!between(t, 5.0, 6.0), !between(t, 5.0, 6.5), Some(0))
        });
        let sc = score_timeline(&s, &EvalConfig::default());
        assert_eq!(sc.events.len(), 1);
        assert!((sc.events[0].duration - 1.0).abs() < 1e-9);
        match sc.events[0].outcome {
            EventOutcome::Reacquired { time_s } => assert!((time_s - 1.5).abs() < 1e-9),
            o => panic!("{o:?}"),
        }
    }

    #[test]
    fn reacquiring_the_wrong_person_is_an_id_switch_not_a_success() {
        // Occluded 10–13 s; from 13 s the stack "re-acquires" person 7 for the rest of the run.
        let s = timeline(600, |t| {
            let occluded = between(t, 10.0, 13.0);
            let person = if t >= 13.0 {
                Some(7)
            } else if occluded {
                None
            } else {
                Some(0)
            };
            (!occluded, !occluded, person)
        });
        let sc = score_timeline(&s, &EvalConfig::default());
        assert_eq!(sc.id_switches, 1);
        assert_eq!(sc.successes(), 0);
        assert_eq!(sc.events[0].outcome, EventOutcome::RetagFailure);
        assert_eq!(sc.events[0].failure, Some(FailureCause::WrongPerson));
    }

    #[test]
    fn a_score_counts_the_events_that_began_held() {
        // Occluded 10–13 s (held before, re-acquired after) and 20–23 s (not held since
        // 16 s, never tracked again): one scored event began held, and it was re-acquired.
        let s = timeline(600, |t| {
            let occluded = between(t, 10.0, 13.0) || between(t, 20.0, 23.0);
            (!occluded, !between(t, 10.0, 13.0) && t < 16.0, Some(0))
        });
        let sc = score_timeline(&s, &EvalConfig::default());
        assert_eq!(sc.scored(), 2);
        assert_eq!(sc.successes(), 1);
        let held = sc.held_at_start();
        assert_eq!(
            held,
            crate::paired::CaseCounts {
                successes: 1,
                events: 1
            }
        );
    }

    #[test]
    fn a_failure_names_what_the_stack_did_after_the_event() {
        // Occluded 10–13 s, then never tracked again: not re-acquired.
        let s = timeline(600, |t| (!between(t, 10.0, 13.0), t < 10.0, Some(0)));
        let sc = score_timeline(&s, &EvalConfig::default());
        assert_eq!(sc.events[0].failure, Some(FailureCause::NotReacquired));
        assert!((sc.events[0].robot_distance_at_end_m.unwrap() - 1.2).abs() < 1e-9);
        assert!(sc.events[0].held_at_start);
        // Tracked again, but on nobody: a ghost.
        let s = timeline(600, |t| {
            let occluded = between(t, 10.0, 13.0);
            (!occluded, !occluded, (t < 10.0).then_some(0))
        });
        let mut s = s;
        for x in s.iter_mut().filter(|x| x.t >= 13.0) {
            x.estimate = Some(Point2::new(-50.0, 0.0));
        }
        let sc = score_timeline(&s, &EvalConfig::default());
        assert_eq!(sc.events[0].failure, Some(FailureCause::Ghost));
        // A success has no failure.
        let s = timeline(600, |t| (!between(t, 10.0, 13.0), true, Some(0)));
        assert_eq!(
            score_timeline(&s, &EvalConfig::default()).events[0].failure,
            None
        );
    }

    #[test]
    fn a_brief_wrong_association_is_not_an_id_switch() {
        let s = timeline(300, |t| {
            (
                true,
                true,
                if between(t, 5.0, 5.8) {
                    Some(3)
                } else {
                    Some(0)
                },
            )
        });
        assert_eq!(score_timeline(&s, &EvalConfig::default()).id_switches, 0);
    }

    #[test]
    fn late_and_censored_outcomes() {
        // Occluded 10–12 s, re-acquired at 25 s: 13 s after it became visible → late.
        let s = timeline(400, |t| {
            (!between(t, 10.0, 12.0), !between(t, 10.0, 25.0), Some(0))
        });
        let sc = score_timeline(&s, &EvalConfig::default());
        assert!(matches!(sc.events[0].outcome, EventOutcome::Late { .. }));
        // Occluded from 38 s to the end of a 40 s run → censored, not scored.
        let s = timeline(400, |t| (t < 38.0, t < 38.0, Some(0)));
        let sc = score_timeline(&s, &EvalConfig::default());
        assert_eq!(sc.events.len(), 1);
        assert_eq!(sc.scored(), 0);
    }

    #[test]
    fn events_before_the_first_tag_are_ignored() {
        let s = timeline(300, |t| (!between(t, 0.0, 3.0), t >= 4.0, Some(0)));
        assert!(score_timeline(&s, &EvalConfig::default()).events.is_empty());
    }

    #[test]
    fn following_figures_are_time_weighted() {
        let s = timeline(101, |_| (true, true, Some(0)));
        let sc = score_timeline(&s, &EvalConfig::default());
        assert!((sc.following_mean_distance_m.unwrap() - 1.2).abs() < 1e-9);
        assert!((sc.following_time_in_range.unwrap() - 1.0).abs() < 1e-9);
        assert!((sc.tracked_fraction - 1.0).abs() < 1e-9);
        // Following at 1.2 m is no stand.
        assert_eq!((sc.stalls, sc.stall_s), (0, 0.0));
    }

    #[test]
    fn a_robot_standing_far_behind_the_held_target_is_a_stall_and_waiting_near_it_is_not() {
        // The target walks on at 0.3 m/s; the robot stops at t = 2 s and starts again at
        // t = 15 s. It is beyond the 3 m band from t = 8 s (1.2 m + 0.3 m/s · 6 s): 7 s.
        let mut s = timeline(301, |_| (true, true, Some(0)));
        for x in &mut s {
            let stop_x = 2.0 * 0.3 - 1.2;
            x.robot_position.x = if x.t < 2.0 {
                x.robot_position.x
            } else if x.t < 15.0 {
                stop_x
            } else {
                stop_x + (x.t - 15.0) * 0.5
            };
        }
        let cfg = EvalConfig::default();
        let sc = score_timeline(&s, &cfg);
        assert_eq!(sc.stalls, 1);
        assert!((sc.stall_s - 7.0).abs() < 0.15, "{}", sc.stall_s);
        // Shorter than the minimum: not counted.
        let strict = EvalConfig {
            stall_min_s: 7.5,
            ..cfg
        };
        assert_eq!(score_timeline(&s, &strict).stalls, 0);
        // Standing while the stack follows someone else is an ID switch, not a stall.
        let mut other = s.clone();
        other.iter_mut().for_each(|x| x.estimate_person = Some(1));
        assert_eq!(score_timeline(&other, &cfg).stalls, 0);
        // A run ending 3 s into the stand: too short to count.
        let cut: Vec<_> = s.iter().filter(|x| x.t < 11.0).cloned().collect();
        let sc = score_timeline(&cut, &cfg);
        assert_eq!(sc.stalls, 0, "3 s beyond the band by t = 11");
        // A stand that lasts to the end of the run is counted.
        let longer: Vec<_> = s
            .iter()
            .map(|x| TimelineSample {
                robot_position: Point2::new(-0.6, 0.0),
                ..x.clone()
            })
            .filter(|x| x.t < 20.0)
            .collect();
        let sc = score_timeline(&longer, &cfg);
        assert_eq!(sc.stalls, 1);
        assert!(sc.stall_s > 11.0, "{}", sc.stall_s);
    }
}
