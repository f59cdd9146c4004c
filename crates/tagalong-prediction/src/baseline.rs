//! The two baselines the paper argues against (§I, §III-D): the freezing robot that holds
//! still, and the EKF's constant-velocity coast that ignores the map. Both report `Spent` after
//! `horizon_s + search_timeout_s`, so the runtime scores every predictor on the same clock.

use crate::config::PredictionConfig;
use crate::lanes::{cv_points, cv_velocity};
use crate::predictor::{
    Hypothesis, HypothesisStatus, LostTarget, Observation, Prediction, Predictor, PursuitMode,
};
use tagalong_core::{
    OccupancyGrid, Point2, PursuitGoal, ReacquisitionPrior, Stamp, TopoMap, WeightedPoint,
};

/// σ of the lost track's position, m: √((σxx² + σyy²)/2), or 0 when the covariance is broken.
pub(crate) fn sigma0(cov: &[f64; 3]) -> f64 {
    let s = (0.5 * (cov[0] + cov[2])).sqrt();
    if s.is_finite() {
        s
    } else {
        0.0
    }
}

/// `max(σ_min, √(σ₀² + (rate · dt)²))`, m.
pub(crate) fn grown_sigma(sigma0: f64, rate: f64, dt: f64, sigma_min: f64) -> f64 {
    let g = rate * dt.max(0.0);
    let s = (sigma0 * sigma0 + g * g).sqrt();
    if s.is_finite() {
        s.max(sigma_min)
    } else {
        sigma_min
    }
}

/// The predictor's clock after an observation stamped `obs`: time never goes backwards and
/// non-finite stamps are ignored.
pub(crate) fn advance(now: Stamp, obs: Stamp) -> Stamp {
    if obs.is_finite() && (!now.is_finite() || obs >= now) {
        obs
    } else {
        now
    }
}

/// Seconds since the loss at `now`, never negative, 0 for non-finite stamps.
pub(crate) fn elapsed(lost: &LostTarget, now: Stamp) -> f64 {
    let e = now.since(lost.stamp);
    if e.is_finite() {
        e.max(0.0)
    } else {
        0.0
    }
}

/// The re-acquisition prior of weighted hypotheses at `now`: each one's position then, σ
/// grown with the time since the loss; weights renormalised over the positive ones. `None`
/// when no hypothesis has weight.
pub(crate) fn mixture_prior(
    hypotheses: &[Hypothesis],
    lost: &LostTarget,
    now: Stamp,
    cfg: &crate::config::PriorConfig,
) -> Option<ReacquisitionPrior> {
    let sigma = grown_sigma(
        sigma0(&lost.position_cov),
        cfg.sigma_rate_mps,
        elapsed(lost, now),
        cfg.sigma_min_m,
    );
    let heaviest = hypotheses
        .iter()
        .map(|h| h.weight)
        .filter(|w| w.is_finite())
        .fold(0.0, f64::max);
    let floor = heaviest * cfg.min_relative_weight.clamp(0.0, 1.0);
    let mut points: Vec<WeightedPoint> = hypotheses
        .iter()
        .filter(|h| h.weight > 0.0 && h.weight.is_finite() && h.weight >= floor)
        .filter_map(|h| {
            let position = h.position_at(now)?;
            position.is_finite().then_some(WeightedPoint {
                position,
                weight: h.weight,
                sigma,
            })
        })
        .collect();
    let total: f64 = points.iter().map(|p| p.weight).sum();
    if points.is_empty() || total <= 0.0 {
        return None;
    }
    for p in &mut points {
        p.weight /= total;
    }
    Some(ReacquisitionPrior { hypotheses: points })
}

fn single_prior(position: Point2, sigma: f64) -> Option<ReacquisitionPrior> {
    position.is_finite().then(|| ReacquisitionPrior {
        hypotheses: vec![WeightedPoint {
            position,
            weight: 1.0,
            sigma,
        }],
    })
}

fn give_up_time(cfg: &PredictionConfig) -> f64 {
    cfg.lanes.horizon_s + cfg.search.search_timeout_s
}

/// `none`: the freezing robot. Holds forever; reports one "stayed put" hypothesis so offline
/// scoring has something to measure.
#[derive(Debug, Clone)]
pub struct NonePredictor {
    cfg: PredictionConfig,
    lost: Option<LostTarget>,
}

impl NonePredictor {
    pub fn new(cfg: PredictionConfig) -> Self {
        Self { cfg, lost: None }
    }
}

impl Predictor for NonePredictor {
    fn name(&self) -> &'static str {
        "none"
    }

    fn on_lost(&mut self, lost: &LostTarget, _: &TopoMap, _: &OccupancyGrid, _: &Observation) {
        self.lost = Some(*lost);
    }

    fn update(&mut self, _: &TopoMap, _: &OccupancyGrid, obs: &Observation) -> Prediction {
        let Some(lost) = self.lost else {
            return Prediction::waiting();
        };
        let dt = elapsed(&lost, obs.stamp);
        let finite = lost.position.is_finite() && lost.stamp.is_finite();
        let hypotheses = if finite {
            vec![Hypothesis {
                id: 0,
                lanes: Vec::new(),
                points: vec![tagalong_core::TimedPoint {
                    stamp: lost.stamp,
                    position: lost.position,
                }],
                weight: 1.0,
                status: HypothesisStatus::Active,
            }]
        } else {
            Vec::new()
        };
        let p = &self.cfg.prior;
        let sigma = grown_sigma(
            sigma0(&lost.position_cov),
            p.cv_sigma_rate_mps,
            dt,
            p.sigma_min_m,
        );
        Prediction {
            goal: PursuitGoal::Hold,
            hypotheses,
            prior: single_prior(lost.position, sigma),
            mode: if dt >= give_up_time(&self.cfg) {
                PursuitMode::Spent
            } else {
                PursuitMode::Waiting
            },
        }
    }
}

/// `cv`: the constant-velocity coast. Goal = last position + v·(t − t_lost), with t − t_lost
/// clamped to `[0, horizon_s]`; prior = one Gaussian there, σ growing with time.
#[derive(Debug, Clone)]
pub struct CvPredictor {
    cfg: PredictionConfig,
    lost: Option<LostTarget>,
    points: Vec<tagalong_core::TimedPoint>,
}

impl CvPredictor {
    pub fn new(cfg: PredictionConfig) -> Self {
        Self {
            cfg,
            lost: None,
            points: Vec::new(),
        }
    }
}

impl Predictor for CvPredictor {
    fn name(&self) -> &'static str {
        "cv"
    }

    fn on_lost(&mut self, lost: &LostTarget, _: &TopoMap, _: &OccupancyGrid, _: &Observation) {
        self.lost = Some(*lost);
        self.points = cv_points(lost, &self.cfg.lanes);
    }

    fn update(&mut self, _: &TopoMap, _: &OccupancyGrid, obs: &Observation) -> Prediction {
        let Some(lost) = self.lost else {
            return Prediction::waiting();
        };
        let dt = elapsed(&lost, obs.stamp);
        if self.points.is_empty() {
            let mode = if dt >= give_up_time(&self.cfg) {
                PursuitMode::Spent
            } else {
                PursuitMode::Waiting
            };
            return Prediction {
                mode,
                ..Prediction::waiting()
            };
        }
        let horizon = self.cfg.lanes.horizon_s.max(0.0);
        let position = lost.position + cv_velocity(&lost, &self.cfg.lanes) * dt.min(horizon);
        let p = &self.cfg.prior;
        let sigma = grown_sigma(
            sigma0(&lost.position_cov),
            p.cv_sigma_rate_mps,
            dt,
            p.sigma_min_m,
        );
        let spent = dt >= give_up_time(&self.cfg);
        Prediction {
            goal: if spent {
                PursuitGoal::Hold
            } else {
                PursuitGoal::Point { position }
            },
            hypotheses: vec![Hypothesis {
                id: 0,
                lanes: Vec::new(),
                points: self.points.clone(),
                weight: 1.0,
                status: HypothesisStatus::Active,
            }],
            prior: single_prior(position, sigma),
            mode: if spent {
                PursuitMode::Spent
            } else {
                PursuitMode::Pursuing
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PriorConfig;
    use tagalong_core::TimedPoint;

    fn hypothesis(id: usize, x: f64, weight: f64) -> Hypothesis {
        Hypothesis {
            id,
            lanes: Vec::new(),
            points: vec![TimedPoint {
                stamp: Stamp(0.0),
                position: Point2::new(x, 0.0),
            }],
            weight,
            status: HypothesisStatus::Active,
        }
    }

    #[test]
    fn light_hypotheses_do_not_widen_the_reacquisition_prior() {
        let lost = LostTarget {
            stamp: Stamp(0.0),
            position: Point2::ZERO,
            heading: 0.0,
            speed: 0.3,
            position_cov: [0.01, 0.0, 0.01],
        };
        let hs = [
            hypothesis(0, 1.0, 0.6),
            hypothesis(1, 5.0, 0.3),
            hypothesis(2, 9.0, 0.1),
        ];
        let prior =
            mixture_prior(&hs, &lost, Stamp(1.0), &PriorConfig::default()).expect("a prior");
        // 0.1 < 0.3 · 0.6: the light branch is left out, the others renormalised.
        assert_eq!(prior.hypotheses.len(), 2);
        assert!((prior.hypotheses[0].weight - 2.0 / 3.0).abs() < 1e-12);
        let all = PriorConfig {
            min_relative_weight: 0.0,
            ..PriorConfig::default()
        };
        assert_eq!(
            mixture_prior(&hs, &lost, Stamp(1.0), &all)
                .unwrap()
                .hypotheses
                .len(),
            3
        );
    }
}
