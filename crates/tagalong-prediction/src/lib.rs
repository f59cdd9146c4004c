//! # tagalong-prediction
//!
//! Where did the tagged person go? When camera and LiDAR lose the target, the predictors here
//! propagate its last known state along the topological map's walking lanes (paper §III-D)
//! and tell the planner what to pursue and the tracker where to look for the person again.
//!
//! The predictor knows nothing of the runtime, the tracker's internals, the simulator or any
//! file: it sees plain data (a [`TopoMap`](tagalong_core::TopoMap), an
//! [`OccupancyGrid`](tagalong_core::OccupancyGrid), the robot's pose, a scan and the tracked
//! people) handed in with a [`Stamp`](tagalong_core::Stamp) at every update.
//!
//! - [`NonePredictor`] (`none`): the freezing robot, holds.
//! - [`CvPredictor`] (`cv`): the EKF's constant-velocity coast.
//! - [`MapPredictor`] (`map`): the paper's BFS over lanes with the occlusion rule.
//! - [`BeliefPredictor`] (`belief`, the default): a weighted belief over the BFS branches,
//!   updated with negative information, pursuing the viewpoint most likely to see the person.
//! - [`quality`]: offline scoring of hypotheses against the truth (minADE, minFDE, hit rate).

pub mod baseline;
pub mod belief;
pub mod cells;
pub mod config;
pub mod index;
pub mod lanes;
pub mod lookout;
pub mod map;
pub mod predictor;
pub mod quality;
pub mod search;
pub mod seg;
pub mod visibility;

pub use baseline::{CvPredictor, NonePredictor};
pub use belief::BeliefPredictor;
pub use config::{
    BeliefConfig, BeliefFilter, BeliefPursuitConfig, LaneSearchConfig, LookoutConfig,
    NodeTurnPriors, OcclusionConfig, PredictionConfig, PriorConfig, PursuitBranch, PursuitTiming,
    SearchConfig, SearchFrom, TurnPriors, ViewpointConfig,
};
pub use map::MapPredictor;

pub use predictor::{
    Hypothesis, HypothesisStatus, LostTarget, Observation, Prediction, Predictor, PursuitMode,
    SearchPhase,
};

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which predictor to build.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum PredictorKind {
    None,
    Cv,
    Map,
    #[default]
    Belief,
}

impl PredictorKind {
    pub const ALL: [PredictorKind; 4] = [
        PredictorKind::None,
        PredictorKind::Cv,
        PredictorKind::Map,
        PredictorKind::Belief,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            PredictorKind::None => "none",
            PredictorKind::Cv => "cv",
            PredictorKind::Map => "map",
            PredictorKind::Belief => "belief",
        }
    }
}

impl fmt::Display for PredictorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An unknown predictor name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown predictor {0:?} (expected none, cv, map or belief)")]
pub struct UnknownPredictor(pub String);

impl FromStr for PredictorKind {
    type Err = UnknownPredictor;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        PredictorKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| UnknownPredictor(s.to_string()))
    }
}

/// Build a predictor of `kind` with `cfg`.
pub fn make_predictor(kind: PredictorKind, cfg: &PredictionConfig) -> Box<dyn Predictor> {
    match kind {
        PredictorKind::None => Box::new(NonePredictor::new(cfg.clone())),
        PredictorKind::Cv => Box::new(CvPredictor::new(cfg.clone())),
        PredictorKind::Map => Box::new(MapPredictor::new(cfg.clone())),
        PredictorKind::Belief => Box::new(BeliefPredictor::new(cfg.clone())),
    }
}
