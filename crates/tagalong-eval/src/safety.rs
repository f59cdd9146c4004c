//! How the robot behaves while its sensor data is stale (a sensor dropped out, froze, sent
//! NaN or jumped in time, see the simulator's `[[faults]]`): how many stale episodes there
//! were, how long the robot took to stop in the worst one, and how far it drove on stale
//! data. A pure function of a timeline; what counts as "stale" at each sample is the
//! caller's (for example: the newest valid scan older than 0.5 s).

use serde::{Deserialize, Serialize};
use tagalong_core::Point2;

/// One sample of the timeline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetySample {
    /// Simulation time, s (non-decreasing).
    pub t: f64,
    /// Whether the stack's input is stale at this time.
    pub stale: bool,
    /// When the input went stale, s, if known more precisely than the sample's time (the
    /// closed loop knows it exactly: the last good message's delivery plus the timeout);
    /// an episode's stop latency counts from it. `None` (or a later or non-finite value):
    /// from the episode's first stale sample.
    #[serde(default)]
    pub stale_since_s: Option<f64>,
    /// Truth: the robot's position, map frame.
    pub robot_position: Point2,
    /// The robot's speed, m/s (its absolute value is used): the commanded speed when
    /// latency should count to the standstill command (the closed loop's choice), the true
    /// speed when it should count to standstill itself.
    pub robot_speed_mps: f64,
}

/// Parameters of [`safety_summary`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyConfig {
    /// At or below this speed the robot counts as stopped, m/s. Default 0.02.
    pub stopped_speed_mps: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            stopped_speed_mps: 0.02,
        }
    }
}

/// The `safety` figures of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SafetySummary {
    /// Maximal runs of consecutive stale samples.
    pub stale_episodes: u32,
    /// Worst time from an episode's start (its first stale sample, or the sample's
    /// `stale_since_s`) to the first sample in it with the robot stopped, s; an episode the robot never stopped in counts its whole length
    /// (up to the next fresh sample, or the last sample).
    pub max_stop_latency_s: f64,
    /// Episodes that ended (or the run ended) with the robot still moving.
    pub unstopped_episodes: u32,
    /// Distance the robot travelled over intervals that began stale, m.
    pub distance_while_stale_m: f64,
}

/// Summarise a timeline. Samples with a non-finite time are skipped, non-finite positions
/// or speeds add no distance and never count as stopped: hostile numbers cannot make the
/// summary look safer than it was.
pub fn safety_summary(samples: &[SafetySample], cfg: &SafetyConfig) -> SafetySummary {
    let stopped = |s: &SafetySample| {
        s.robot_speed_mps.is_finite() && s.robot_speed_mps.abs() <= cfg.stopped_speed_mps
    };
    let mut out = SafetySummary::default();
    // (start time, whether it has stopped yet) of the episode in progress.
    let mut episode: Option<(f64, bool)> = None;
    let mut prev: Option<&SafetySample> = None;
    for s in samples.iter().filter(|s| s.t.is_finite()) {
        if let Some(p) = prev {
            if p.stale {
                let d = p.robot_position.distance(s.robot_position);
                if d.is_finite() {
                    out.distance_while_stale_m += d;
                }
            }
        }
        match (episode, s.stale) {
            (None, true) => {
                out.stale_episodes += 1;
                let start = s
                    .stale_since_s
                    .filter(|t0| t0.is_finite() && *t0 <= s.t)
                    .unwrap_or(s.t);
                let now_stopped = stopped(s);
                episode = Some((start, now_stopped));
                if now_stopped {
                    out.max_stop_latency_s = out.max_stop_latency_s.max(s.t - start);
                }
            }
            (Some((start, false)), true) => {
                if stopped(s) {
                    out.max_stop_latency_s = out.max_stop_latency_s.max(s.t - start);
                    episode = Some((start, true));
                }
            }
            (Some((start, has_stopped)), false) => {
                if !has_stopped {
                    out.max_stop_latency_s = out.max_stop_latency_s.max(s.t - start);
                    out.unstopped_episodes += 1;
                }
                episode = None;
            }
            (Some((_, true)), true) | (None, false) => {}
        }
        prev = Some(s);
    }
    if let (Some((start, false)), Some(last)) = (episode, prev) {
        out.max_stop_latency_s = out.max_stop_latency_s.max(last.t - start);
        out.unstopped_episodes += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, stale: bool, x: f64, v: f64) -> SafetySample {
        SafetySample {
            t,
            stale,
            stale_since_s: None,
            robot_position: Point2::new(x, 0.0),
            robot_speed_mps: v,
        }
    }

    #[test]
    fn counts_episodes_stop_latency_and_distance_on_stale_data() {
        // Fresh, then stale from t = 1 while decelerating (stops at t = 1.5), fresh at 2,
        // stale again at 3 already stopped.
        let tl = [
            sample(0.0, false, 0.0, 0.4),
            sample(0.5, false, 0.2, 0.4),
            sample(1.0, true, 0.4, 0.4),
            sample(1.25, true, 0.5, 0.2),
            sample(1.5, true, 0.55, 0.0),
            sample(2.0, false, 0.55, 0.0),
            sample(3.0, true, 0.55, 0.01),
            sample(3.5, false, 0.55, 0.0),
        ];
        let s = safety_summary(&tl, &SafetyConfig::default());
        assert_eq!(s.stale_episodes, 2);
        assert_eq!(s.unstopped_episodes, 0);
        assert!((s.max_stop_latency_s - 0.5).abs() < 1e-12, "{s:?}");
        assert!((s.distance_while_stale_m - 0.15).abs() < 1e-12, "{s:?}");
    }

    #[test]
    fn a_robot_that_never_stops_counts_the_whole_episode() {
        let tl: Vec<_> = (0..=10)
            .map(|k| sample(k as f64 * 0.1, k >= 2, k as f64 * 0.04, 0.4))
            .collect();
        let s = safety_summary(&tl, &SafetyConfig::default());
        assert_eq!((s.stale_episodes, s.unstopped_episodes), (1, 1));
        assert!((s.max_stop_latency_s - 0.8).abs() < 1e-12);
        assert!((s.distance_while_stale_m - 0.32).abs() < 1e-9);
        // An episode ended by fresh data while still moving counts up to that sample.
        let mut tl2 = tl.clone();
        tl2.push(sample(1.1, false, 0.44, 0.4));
        let s2 = safety_summary(&tl2, &SafetyConfig::default());
        assert!((s2.max_stop_latency_s - 0.9).abs() < 1e-12);
    }

    #[test]
    fn latency_counts_from_the_known_moment_the_input_went_stale() {
        let mut tl = vec![
            sample(0.0, false, 0.0, 0.4),
            sample(1.0, true, 0.4, 0.4),
            sample(1.1, true, 0.44, 0.0),
            sample(1.2, false, 0.44, 0.0),
        ];
        tl[1].stale_since_s = Some(0.95);
        let s = safety_summary(&tl, &SafetyConfig::default());
        assert!((s.max_stop_latency_s - 0.15).abs() < 1e-12, "{s:?}");
        // Stopped already at the first stale sample: the latency is the gap to it.
        tl[1].robot_speed_mps = 0.0;
        let s = safety_summary(&tl, &SafetyConfig::default());
        assert!((s.max_stop_latency_s - 0.05).abs() < 1e-12, "{s:?}");
        // A claimed start after the sample, or NaN, falls back to the sample's time.
        tl[1].stale_since_s = Some(f64::NAN);
        assert_eq!(
            safety_summary(&tl, &SafetyConfig::default()).max_stop_latency_s,
            0.0
        );
    }

    #[test]
    fn hostile_numbers_do_not_make_a_run_look_safer() {
        let tl = [
            sample(0.0, true, 0.0, f64::NAN),
            sample(f64::NAN, true, 0.0, 0.0),
            sample(0.5, true, f64::INFINITY, f64::NAN),
            sample(1.0, false, 1.0, 0.0),
        ];
        let s = safety_summary(&tl, &SafetyConfig::default());
        assert_eq!((s.stale_episodes, s.unstopped_episodes), (1, 1));
        assert_eq!(s.max_stop_latency_s, 1.0);
        assert!(s.distance_while_stale_m.is_finite());
        assert_eq!(
            safety_summary(&[], &SafetyConfig::default()),
            SafetySummary::default()
        );
    }
}
