//! A suite's runs aggregated per predictor (`tagalong bench`'s summary): events, successes
//! and their Wilson interval, the 1–7 s band, times to re-acquire, safety and following
//! figures, and why failed events failed.

use crate::events::{FailureCause, TimelineScore};
use crate::run_metrics::RunMetrics;
use crate::stats::{mean, quantile, wilson_interval};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tagalong_prediction::PredictorKind;

/// One predictor over a suite: every count behind every rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictorSummary {
    pub predictor: PredictorKind,
    pub runs: usize,
    pub events: usize,
    pub events_1_to_7_s: usize,
    pub censored: usize,
    pub successes: usize,
    pub rate: Option<f64>,
    pub rate_ci95: (f64, f64),
    pub successes_1_to_7_s: usize,
    pub rate_1_to_7_s: Option<f64>,
    pub median_time_to_reacquire_s: Option<f64>,
    pub p90_time_to_reacquire_s: Option<f64>,
    pub id_switches: usize,
    pub retag_failures: usize,
    pub collisions_people: u32,
    pub collisions_walls: u32,
    pub min_clearance_m: f64,
    pub mean_following_distance_m: Option<f64>,
    pub mean_time_in_range: Option<f64>,
    pub sim_minutes: f64,
    pub id_switches_per_20_min: f64,
    pub tick_latency_p50_us: Option<f64>,
    pub tick_latency_p99_us: Option<f64>,
    /// Events that began while the stack held the true target, and how many of them succeeded.
    pub events_held_at_start: usize,
    pub successes_held_at_start: usize,
    pub rate_held_at_start: Option<f64>,
    /// Re-tags by the simulated operator after failed events.
    pub operator_retags: usize,
    /// Failed (late or re-tag) events by what the stack did after the target reappeared.
    pub failures_by_cause: BTreeMap<FailureCause, usize>,
    /// Median robot–target distance when the target reappeared: successes, failures, m.
    pub median_distance_at_reappearance_m: (Option<f64>, Option<f64>),
    /// Person contacts with the robot driving towards the person / people walking into it.
    #[serde(default)]
    pub collisions_people_robot_moving_towards: u32,
    #[serde(default)]
    pub collisions_people_walked_into_robot: u32,
    /// Stale-input episodes over all runs, the worst stop latency (s), episodes the robot
    /// never stopped in, distance driven on stale input (m).
    #[serde(default)]
    pub stale_episodes: u32,
    #[serde(default)]
    pub max_stop_latency_s: f64,
    #[serde(default)]
    pub unstopped_episodes: u32,
    #[serde(default)]
    pub distance_while_stale_m: f64,
    /// Stands behind the held target (≥ 5 s) over all runs, and their total time, s
    /// (`FollowingMetrics::stalls`).
    #[serde(default)]
    pub stalls: usize,
    #[serde(default)]
    pub stall_s: f64,
}

/// Aggregate the runs of one predictor (each its metrics and its scored timeline).
pub fn summarize(pred: PredictorKind, runs: &[(&RunMetrics, &TimelineScore)]) -> PredictorSummary {
    let ms: Vec<&RunMetrics> = runs.iter().map(|r| r.0).collect();
    let events: usize = ms.iter().map(|m| m.occlusions.events).sum();
    let successes: usize = ms.iter().map(|m| m.reacquisition.successes).sum();
    let mut in_band = 0;
    let mut in_band_ok = 0;
    let mut failures_by_cause: BTreeMap<FailureCause, usize> = BTreeMap::new();
    let (mut d_ok, mut d_fail) = (Vec::new(), Vec::new());
    let (mut held, mut held_ok) = (0, 0);
    for r in runs {
        for e in r.1.events.iter().filter(|e| e.is_scored()) {
            if e.held_at_start {
                held += 1;
                held_ok += usize::from(e.is_success());
            }
            if let Some(c) = e.failure {
                *failures_by_cause.entry(c).or_default() += 1;
            }
            if let Some(d) = e.robot_distance_at_end_m {
                if e.is_success() {
                    d_ok.push(d);
                } else {
                    d_fail.push(d);
                }
            }
            if (1.0..=7.0).contains(&e.duration) {
                in_band += 1;
                in_band_ok += usize::from(e.is_success());
            }
        }
    }
    let times: Vec<f64> = ms
        .iter()
        .flat_map(|m| m.reacquisition.times_s.iter().copied())
        .collect();
    let sim_minutes = ms.iter().map(|m| m.sim_seconds).sum::<f64>() / 60.0;
    let id_switches = ms.iter().map(|m| m.id_switches).sum();
    let dists: Vec<f64> = ms
        .iter()
        .filter_map(|m| m.following.mean_distance_m)
        .collect();
    let in_range: Vec<f64> = ms
        .iter()
        .filter_map(|m| m.following.time_in_range)
        .collect();
    let p50: Vec<f64> = ms.iter().map(|m| m.tick_latency_us.p50).collect();
    let p99: Vec<f64> = ms.iter().map(|m| m.tick_latency_us.p99).collect();
    PredictorSummary {
        predictor: pred,
        runs: ms.len(),
        events,
        events_1_to_7_s: in_band,
        censored: ms.iter().map(|m| m.occlusions.censored).sum(),
        successes,
        rate: (events > 0).then(|| successes as f64 / events as f64),
        rate_ci95: wilson_interval(successes, events),
        successes_1_to_7_s: in_band_ok,
        rate_1_to_7_s: (in_band > 0).then(|| in_band_ok as f64 / in_band as f64),
        median_time_to_reacquire_s: quantile(&times, 0.5),
        p90_time_to_reacquire_s: quantile(&times, 0.9),
        id_switches,
        retag_failures: ms.iter().map(|m| m.retag_failures).sum(),
        collisions_people: ms.iter().map(|m| m.collisions.people).sum(),
        collisions_walls: ms.iter().map(|m| m.collisions.walls).sum(),
        min_clearance_m: ms
            .iter()
            .map(|m| m.min_clearance_m)
            .fold(f64::INFINITY, f64::min),
        mean_following_distance_m: mean(&dists),
        mean_time_in_range: mean(&in_range),
        sim_minutes,
        id_switches_per_20_min: if sim_minutes > 0.0 {
            id_switches as f64 * 20.0 / sim_minutes
        } else {
            0.0
        },
        tick_latency_p50_us: quantile(&p50, 0.5),
        tick_latency_p99_us: quantile(&p99, 0.5),
        events_held_at_start: held,
        successes_held_at_start: held_ok,
        rate_held_at_start: (held > 0).then(|| held_ok as f64 / held as f64),
        operator_retags: ms.iter().map(|m| m.operator_retags).sum(),
        failures_by_cause,
        median_distance_at_reappearance_m: (quantile(&d_ok, 0.5), quantile(&d_fail, 0.5)),
        collisions_people_robot_moving_towards: ms
            .iter()
            .map(|m| m.collisions.people_robot_moving_towards)
            .sum(),
        collisions_people_walked_into_robot: ms
            .iter()
            .map(|m| m.collisions.people_walked_into_robot)
            .sum(),
        stale_episodes: ms.iter().map(|m| m.safety.stale_episodes).sum(),
        max_stop_latency_s: ms
            .iter()
            .map(|m| m.safety.max_stop_latency_s)
            .fold(0.0, f64::max),
        unstopped_episodes: ms.iter().map(|m| m.safety.unstopped_episodes).sum(),
        distance_while_stale_m: ms.iter().map(|m| m.safety.distance_while_stale_m).sum(),
        stalls: ms.iter().map(|m| m.following.stalls).sum(),
        stall_s: ms.iter().map(|m| m.following.stall_s).sum(),
    }
}
