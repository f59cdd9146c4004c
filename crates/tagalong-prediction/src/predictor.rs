//! The predictors' interface: what the tracker hands over when it loses the target
//! ([`LostTarget`]), what each update observes ([`Observation`]), and what a predictor
//! answers ([`Prediction`]: hypotheses, a re-acquisition prior, a pursuit mode). Every
//! predictor and its building blocks import these; none of them imports a predictor.

use serde::{Deserialize, Serialize};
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
        position_at(&self.points, t)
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

/// Position along timed points at `t`: interpolated, clamped to the first and last point.
pub fn position_at(points: &[TimedPoint], t: Stamp) -> Option<Point2> {
    let (first, last) = (points.first()?, points.last()?);
    if !t.is_finite() {
        return None;
    }
    let i = points.partition_point(|p| p.stamp.0 <= t.0);
    if i == 0 {
        return Some(first.position);
    }
    if i == points.len() {
        return Some(last.position);
    }
    let (p0, p1) = (points[i - 1], points[i]);
    let dt = p1.stamp.since(p0.stamp);
    if dt <= 0.0 {
        return Some(p1.position);
    }
    Some(
        p0.position
            .lerp(p1.position, (t.since(p0.stamp) / dt).clamp(0.0, 1.0)),
    )
}
