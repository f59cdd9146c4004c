//! Offline scoring of a predictor's hypotheses against the truth track after a loss: per
//! horizon (1, 3, 5, 7 s by default, the paper's occlusions lasted 1–7 s, §IV-C) the error of
//! the best hypothesis (minADE, minFDE), the error of the heaviest one, and whether any
//! hypothesis was within `hit_radius_m` of the truth at that time; then the mean over losses.
//! Pure math: the caller (the simulator's evaluation) supplies hypotheses and truth.

use crate::predictor::{position_at, Hypothesis};
use serde::{Deserialize, Serialize};
use tagalong_core::{Stamp, TimedPoint};

/// Scoring parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QualityConfig {
    /// Horizons after the loss, s. Default [1, 3, 5, 7].
    pub horizons_s: Vec<f64>,
    /// Truth within this distance of a hypothesis counts as a hit, m. Default 1.0.
    pub hit_radius_m: f64,
    /// Sampling step of the displacement errors, s. Default 0.25.
    pub sample_dt_s: f64,
    /// The re-acquisition gate the prior is scored with, in σ of the nearest hypothesis.
    /// Default 3 (the tracker's `prior_gate_sigmas`).
    pub prior_gate_sigmas: f64,
}

impl Default for QualityConfig {
    fn default() -> Self {
        Self {
            horizons_s: vec![1.0, 3.0, 5.0, 7.0],
            hit_radius_m: 1.0,
            sample_dt_s: 0.25,
            prior_gate_sigmas: 3.0,
        }
    }
}

/// Scores of one loss at one horizon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HorizonScore {
    /// s
    pub horizon_s: f64,
    /// Smallest mean displacement over (0, horizon] of any hypothesis, m.
    pub min_ade_m: f64,
    /// Smallest displacement at the horizon of any hypothesis, m.
    pub min_fde_m: f64,
    /// Displacement at the horizon of the heaviest hypothesis, m.
    pub top_fde_m: f64,
    /// Some hypothesis within `hit_radius_m` of the truth at the horizon.
    pub hit: bool,
    /// Weight of the hypotheses within `hit_radius_m` of the truth at the horizon, in [0, 1]
    /// (what pursuit and the prior act on: a hit by a branch of weight 0.01 helps little).
    #[serde(default)]
    pub mass_near: f64,
    /// The re-acquisition prior at the horizon had the truth within `prior_gate_sigmas` of a
    /// hypothesis (`None` when no prior was scored, see [`score_prior`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_covered: Option<bool>,
    /// Area of the prior's gate discs (π (gate σ)² summed over its hypotheses): where a
    /// look-alike passes the position test, m² (an upper bound on their union).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_area_m2: Option<f64>,
}

/// Score a re-acquisition prior against the truth position at a horizon: (covered, gate
/// area in m²). No prior covers nothing with zero area.
pub fn score_prior(
    prior: Option<&tagalong_core::ReacquisitionPrior>,
    truth: tagalong_core::Point2,
    cfg: &QualityConfig,
) -> (bool, f64) {
    let g = cfg.prior_gate_sigmas.max(0.0);
    match prior {
        Some(p) => (
            p.nearest_sigmas(truth).is_some_and(|s| s <= g),
            p.hypotheses
                .iter()
                .filter(|h| h.weight > 0.0)
                .map(|h| std::f64::consts::PI * (g * h.sigma).powi(2))
                .sum(),
        ),
        None => (false, 0.0),
    }
}

/// Scores of one loss: one entry per configured horizon, `None` where the truth track ends
/// before the horizon or there is no usable hypothesis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LossScore {
    pub per_horizon: Vec<Option<HorizonScore>>,
}

/// Score the hypotheses a predictor produced for a loss at `lost_stamp` against the truth
/// track (its stamps non-decreasing) after the loss.
pub fn score_loss(
    hypotheses: &[Hypothesis],
    lost_stamp: Stamp,
    truth: &[TimedPoint],
    cfg: &QualityConfig,
) -> LossScore {
    let usable: Vec<&Hypothesis> = hypotheses.iter().filter(|h| !h.points.is_empty()).collect();
    let top = usable
        .iter()
        .enumerate()
        .max_by(|(ia, a), (ib, b)| {
            a.weight.total_cmp(&b.weight).then(ib.cmp(ia)) // ties: the earlier one
        })
        .map(|(i, _)| i);
    let truth_end = truth.last().map(|p| p.stamp);
    let dt = if cfg.sample_dt_s.is_finite() && cfg.sample_dt_s > 1e-3 {
        cfg.sample_dt_s
    } else {
        0.25
    };
    let per_horizon = cfg
        .horizons_s
        .iter()
        .map(|&horizon| {
            let end = lost_stamp.offset(horizon);
            let covered = truth_end.is_some_and(|e| e.0 >= end.0 - 1e-9);
            if !covered || !horizon.is_finite() || horizon <= 0.0 || usable.is_empty() {
                return None;
            }
            let top = top?;
            let n = ((horizon / dt).round() as usize).clamp(1, 100_000);
            let times: Vec<Stamp> = (1..=n)
                .map(|k| lost_stamp.offset(horizon * k as f64 / n as f64))
                .collect();
            let truth_at: Vec<_> = times.iter().map(|&t| position_at(truth, t)).collect();
            let truth_end = *truth_at.last()?;
            let truth_end = truth_end?;
            let mut min_ade = f64::INFINITY;
            let mut min_fde = f64::INFINITY;
            let mut top_fde = f64::INFINITY;
            let mut hit = false;
            let mut mass_near = 0.0;
            for (j, h) in usable.iter().enumerate() {
                let mut sum = 0.0;
                for (&t, g) in times.iter().zip(&truth_at) {
                    let (Some(p), Some(g)) = (h.position_at(t), g) else {
                        continue;
                    };
                    sum += p.distance(*g);
                }
                let fde = h
                    .position_at(end)
                    .map_or(f64::INFINITY, |p| p.distance(truth_end));
                min_ade = min_ade.min(sum / n as f64);
                min_fde = min_fde.min(fde);
                hit |= fde <= cfg.hit_radius_m;
                if fde <= cfg.hit_radius_m && h.weight.is_finite() {
                    mass_near += h.weight.max(0.0);
                }
                if j == top {
                    top_fde = fde;
                }
            }
            Some(HorizonScore {
                horizon_s: horizon,
                min_ade_m: min_ade,
                min_fde_m: min_fde,
                top_fde_m: top_fde,
                hit,
                mass_near: mass_near.min(1.0),
                prior_covered: None,
                prior_area_m2: None,
            })
        })
        .collect();
    LossScore { per_horizon }
}

/// Scores at one horizon averaged over many losses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HorizonSummary {
    /// s
    pub horizon_s: f64,
    /// Losses scored at this horizon.
    pub losses: usize,
    /// m
    pub mean_min_ade_m: f64,
    /// m
    pub mean_min_fde_m: f64,
    /// m
    pub mean_top_fde_m: f64,
    /// Share of the losses with a hit, in [0, 1].
    pub hit_rate: f64,
    /// Mean weight near the truth, in [0, 1].
    #[serde(default)]
    pub mean_mass_near: f64,
    /// Share of the losses whose prior covered the truth, over those with a scored prior
    /// (NaN when none).
    #[serde(default)]
    pub prior_cover_rate: f64,
    /// Mean gate area of the prior, m² (NaN when none scored).
    #[serde(default)]
    pub mean_prior_area_m2: f64,
}

fn mean_some(at: &[&HorizonScore], f: fn(&HorizonScore) -> Option<f64>) -> f64 {
    let v: Vec<f64> = at.iter().filter_map(|s| f(s)).collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Average per horizon over the losses that could be scored there (NaN means when none).
pub fn aggregate(scores: &[LossScore], cfg: &QualityConfig) -> Vec<HorizonSummary> {
    cfg.horizons_s
        .iter()
        .enumerate()
        .map(|(k, &horizon_s)| {
            let at: Vec<&HorizonScore> = scores
                .iter()
                .filter_map(|s| s.per_horizon.get(k).and_then(|x| x.as_ref()))
                .collect();
            let n = at.len();
            let mean = |f: fn(&HorizonScore) -> f64| {
                if n == 0 {
                    f64::NAN
                } else {
                    at.iter().map(|s| f(s)).sum::<f64>() / n as f64
                }
            };
            HorizonSummary {
                horizon_s,
                losses: n,
                mean_min_ade_m: mean(|s| s.min_ade_m),
                mean_min_fde_m: mean(|s| s.min_fde_m),
                mean_top_fde_m: mean(|s| s.top_fde_m),
                hit_rate: mean(|s| if s.hit { 1.0 } else { 0.0 }),
                mean_mass_near: mean(|s| s.mass_near),
                prior_cover_rate: mean_some(&at, |s| {
                    s.prior_covered.map(|c| if c { 1.0 } else { 0.0 })
                }),
                mean_prior_area_m2: mean_some(&at, |s| s.prior_area_m2),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predictor::HypothesisStatus;
    use tagalong_core::Point2;

    fn line(t0: f64, from: Point2, v: Point2, secs: f64) -> Vec<TimedPoint> {
        (0..=(secs * 4.0) as usize)
            .map(|k| {
                let t = k as f64 * 0.25;
                TimedPoint {
                    stamp: Stamp(t0 + t),
                    position: from + v * t,
                }
            })
            .collect()
    }

    fn hyp(id: usize, points: Vec<TimedPoint>, weight: f64) -> Hypothesis {
        Hypothesis {
            id,
            lanes: vec![],
            points,
            weight,
            status: HypothesisStatus::Active,
        }
    }

    #[test]
    fn best_hypothesis_scores_zero_error_and_hits() {
        let truth = line(10.0, Point2::ZERO, Point2::new(1.0, 0.0), 8.0);
        let good = hyp(0, truth.clone(), 0.3);
        let bad = hyp(1, line(10.0, Point2::ZERO, Point2::new(0.0, 1.0), 8.0), 0.7);
        let s = score_loss(&[good, bad], Stamp(10.0), &truth, &QualityConfig::default());
        let h7 = s.per_horizon[3].unwrap();
        assert!(h7.min_ade_m < 1e-9 && h7.min_fde_m < 1e-9 && h7.hit);
        // The heaviest hypothesis went north: 7 m east vs 7 m north at 7 s.
        assert!((h7.top_fde_m - 7.0 * 2f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn horizons_past_the_truth_are_not_scored() {
        let truth = line(0.0, Point2::ZERO, Point2::new(1.0, 0.0), 4.0);
        let s = score_loss(
            &[hyp(0, truth.clone(), 1.0)],
            Stamp(0.0),
            &truth,
            &QualityConfig::default(),
        );
        assert!(s.per_horizon[0].is_some() && s.per_horizon[1].is_some());
        assert!(s.per_horizon[2].is_none() && s.per_horizon[3].is_none());
    }

    #[test]
    fn aggregate_averages_hit_rate_over_losses() {
        let cfg = QualityConfig {
            horizons_s: vec![2.0],
            ..Default::default()
        };
        let truth = line(0.0, Point2::ZERO, Point2::new(1.0, 0.0), 3.0);
        let hit = score_loss(&[hyp(0, truth.clone(), 1.0)], Stamp(0.0), &truth, &cfg);
        let miss_pts = line(0.0, Point2::new(0.0, 5.0), Point2::new(1.0, 0.0), 3.0);
        let miss = score_loss(&[hyp(0, miss_pts, 1.0)], Stamp(0.0), &truth, &cfg);
        let agg = aggregate(&[hit, miss], &cfg);
        assert_eq!(agg[0].losses, 2);
        assert!((agg[0].hit_rate - 0.5).abs() < 1e-12);
        assert!((agg[0].mean_min_fde_m - 2.5).abs() < 1e-9);
        assert!((agg[0].mean_mass_near - 0.5).abs() < 1e-12);
        assert!(agg[0].prior_cover_rate.is_nan(), "no prior scored");
    }

    #[test]
    fn mass_near_counts_only_the_weight_close_to_the_truth() {
        let truth = line(10.0, Point2::ZERO, Point2::new(1.0, 0.0), 8.0);
        let good = hyp(0, truth.clone(), 0.3);
        let bad = hyp(1, line(10.0, Point2::ZERO, Point2::new(0.0, 1.0), 8.0), 0.7);
        let s = score_loss(&[good, bad], Stamp(10.0), &truth, &QualityConfig::default());
        assert!((s.per_horizon[3].unwrap().mass_near - 0.3).abs() < 1e-12);
        // At 1 s the northbound one is already √2 m from the truth: only the good one counts.
        assert!((s.per_horizon[0].unwrap().mass_near - 0.3).abs() < 1e-12);
    }

    #[test]
    fn prior_covers_within_the_gate_and_reports_its_area() {
        use tagalong_core::{ReacquisitionPrior, WeightedPoint};
        let prior = ReacquisitionPrior {
            hypotheses: vec![WeightedPoint {
                position: Point2::new(1.0, 0.0),
                weight: 1.0,
                sigma: 0.5,
            }],
        };
        let cfg = QualityConfig::default();
        let (c, area) = score_prior(Some(&prior), Point2::new(2.4, 0.0), &cfg);
        assert!(c);
        assert!((area - std::f64::consts::PI * 1.5 * 1.5).abs() < 1e-9);
        assert!(!score_prior(Some(&prior), Point2::new(2.6, 0.0), &cfg).0);
        assert_eq!(score_prior(None, Point2::ZERO, &cfg), (false, 0.0));
    }
}
