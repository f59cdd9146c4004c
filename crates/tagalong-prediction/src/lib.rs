//! # tagalong-prediction
//!
//! Where did the tagged person go? When camera and LiDAR lose the target, the predictors here
//! propagate its last known state along the topological map's walking lanes (paper §III-D)
//! and tell the planner what to pursue and the tracker where to look for the person again.
//!
//! The predictor knows nothing of the runtime, the tracker's internals, the simulator or any
//! file: it sees plain data (a [`TopoMap`], an [`OccupancyGrid`], the robot's pose, a scan and
//! the tracked people) handed in with a [`Stamp`] at every update.
//!
//! - [`NonePredictor`] (`none`): the freezing robot, holds.
//! - [`CvPredictor`] (`cv`): the EKF's constant-velocity coast.
//! - [`MapPredictor`] (`map`): the paper's BFS over lanes with the occlusion rule.
//! - [`BeliefPredictor`] (`belief`, the default): a weighted belief over the BFS branches,
//!   updated with negative information, pursuing the viewpoint most likely to see the person.
//! - [`quality`]: offline scoring of hypotheses against the truth (minADE, minFDE, hit rate).

pub mod baseline;
pub mod belief;
pub mod config;
pub mod index;
pub mod lanes;
pub mod map;
pub mod quality;
pub mod search;
pub mod visibility;

pub use baseline::{CvPredictor, NonePredictor};
pub use belief::BeliefPredictor;
pub use config::{
    BeliefConfig, LaneSearchConfig, NodeTurnPriors, OcclusionConfig, PredictionConfig, PriorConfig,
    SearchConfig, TurnPriors, ViewpointConfig,
};
pub use map::MapPredictor;

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use tagalong_core::{
    CameraIntrinsics, LaneId, LaserScan, OccupancyGrid, Point2, Pose2, PursuitGoal,
    ReacquisitionPrior, Stamp, TimedPoint, TopoMap, TrackedPerson,
};

/// The tracker's last estimate of the target when its track was lost (map frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LostTarget {
    /// When the track was last updated.
    pub stamp: Stamp,
    /// m
    pub position: Point2,
    /// Heading of motion, rad.
    pub heading: f64,
    /// m/s
    pub speed: f64,
    /// Position covariance [xx, xy, yy], m².
    pub position_cov: [f64; 3],
}

impl LostTarget {
    /// The lost state of a tracked person.
    pub fn from_track(stamp: Stamp, p: &TrackedPerson) -> Self {
        Self {
            stamp,
            position: p.position,
            heading: p.heading,
            speed: p.speed,
            position_cov: p.position_cov,
        }
    }
}

/// What the robot senses at one update.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    pub stamp: Stamp,
    /// The robot's pose in the map.
    pub map_from_base: Pose2,
    /// The latest scan, in the base frame; `None` when none arrived (no negative information
    /// is drawn without it).
    pub scan: Option<&'a LaserScan>,
    /// For the camera's field of view and mounting.
    pub camera: &'a CameraIntrinsics,
    /// Farthest distance at which the detector finds a person, m.
    pub camera_range_m: f64,
    /// Everyone the tracker currently tracks (map frame).
    pub people: &'a [TrackedPerson],
}

/// How a hypothesis stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HypothesisStatus {
    /// Worth pursuing.
    Active,
    /// Flagged by the occlusion rule: it continues straight into the robot's clear view.
    Deprioritised,
    /// The robot looked where it predicts the person and saw nobody.
    SeenEmpty,
}

/// One branch of the prediction: a path over lanes with the time the person is due at each
/// point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hypothesis {
    /// Stable within one loss (index in the order the search produced the branches).
    pub id: usize,
    /// The lanes the branch follows, in order. The first may be travelled against its
    /// direction when the person walked against a one-way lane. Empty for a hypothesis off
    /// the map (constant velocity, or stopped).
    pub lanes: Vec<LaneId>,
    /// Timed points every `point_spacing_m` along the walking lines, stamps non-decreasing.
    pub points: Vec<TimedPoint>,
    /// Weight; the hypotheses' weights sum to 1.
    pub weight: f64,
    pub status: HypothesisStatus,
}

impl Hypothesis {
    /// Where the hypothesis puts the person at `t`: interpolated between its points, the
    /// first point before it starts, the last one after it ends (the person stays there).
    pub fn position_at(&self, t: Stamp) -> Option<Point2> {
        lanes::position_at(&self.points, t)
    }
}

/// The explicit search behaviour once the prediction is spent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchPhase {
    /// Drive to where the person was last seen.
    GoToLastSeen,
    /// Rotate in place (goal `Hold`; the runtime turns the robot).
    Scan,
    /// Visit the junctions of the hypotheses in order of their weight.
    VisitJunctions,
}

/// What the predictor is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PursuitMode {
    /// Following a prediction.
    Pursuing,
    /// The prediction is spent; searching.
    Searching(SearchPhase),
    /// Gave up: the runtime counts a re-tag failure.
    Spent,
    /// Doing nothing (no loss yet, or the freezing baseline).
    Waiting,
}

/// One update's output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// For the planner.
    pub goal: PursuitGoal,
    /// For the dashboard and offline scoring.
    pub hypotheses: Vec<Hypothesis>,
    /// For the tracker's re-acquisition check.
    pub prior: Option<ReacquisitionPrior>,
    pub mode: PursuitMode,
}

impl Prediction {
    /// Hold still, no hypotheses.
    pub fn waiting() -> Self {
        Self {
            goal: PursuitGoal::Hold,
            hypotheses: Vec::new(),
            prior: None,
            mode: PursuitMode::Waiting,
        }
    }
}

/// A lost-target predictor: told once about the loss, then updated every tick until the
/// runtime re-acquires the person (or the predictor reports `Spent`). A new `on_lost` starts
/// over.
pub trait Predictor: Send {
    fn name(&self) -> &'static str;
    fn on_lost(
        &mut self,
        lost: &LostTarget,
        map: &TopoMap,
        grid: &OccupancyGrid,
        obs: &Observation,
    );
    fn update(&mut self, map: &TopoMap, grid: &OccupancyGrid, obs: &Observation) -> Prediction;
}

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
