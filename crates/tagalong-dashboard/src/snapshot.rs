//! What the page draws, as plain JSON-shaped data: the [`Scene`] (the map, sent once) and a
//! [`Snapshot`] per tick, built from the runtime's `TickRecord` (plus, where the adapter has
//! them, the camera's boxes and the simulator's clock). These are the API's own shapes —
//! flat, named fields for scripts (`target.track_id`, `people[].id`, `robot.x`) — not the
//! domain types' serde forms, so the API does not change when an internal type does.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use tagalong_core::{DetectionFrame, OccupancyGrid, OccupancyState, Point2, Pose2, TopoMap};
use tagalong_planning::{PlanOutcome, SafetyState};
use tagalong_prediction::{PursuitMode, SearchPhase};
use tagalong_runtime::record::VerdictRecord;
use tagalong_runtime::TickRecord;
use tagalong_tracking::tagging::ImageTrackView;
use tagalong_tracking::target::TargetState;

/// A map-frame pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseView {
    /// m
    pub x: f64,
    /// m
    pub y: f64,
    /// rad
    pub theta: f64,
}

impl From<Pose2> for PoseView {
    fn from(p: Pose2) -> Self {
        Self {
            x: p.x,
            y: p.y,
            theta: p.theta,
        }
    }
}

fn xy(p: Point2) -> [f64; 2] {
    [p.x, p.y]
}

/// The map, sent once (`GET /api/map`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub name: String,
    /// m per cell.
    pub resolution: f64,
    /// Map-frame pose of the outer corner of cell (0, 0).
    pub origin: PoseView,
    pub width: usize,
    pub height: usize,
    /// One character per cell, row-major from the bottom row: `#` occupied, `.` free,
    /// `?` unknown.
    pub cells: String,
    /// The lane map's centre lines, map frame, m: `[[x0, y0], [x1, y1]]` per lane.
    pub lanes: Vec<[[f64; 2]; 2]>,
}

impl Scene {
    pub fn new(name: &str, grid: &OccupancyGrid, topo: &TopoMap) -> Self {
        let cells = grid
            .cells
            .iter()
            .map(|c| match c {
                OccupancyState::Occupied => '#',
                OccupancyState::Free => '.',
                OccupancyState::Unknown => '?',
            })
            .collect();
        let lanes = (0..topo.lanes.len())
            .map(|i| {
                let (a, b) = topo.lane_centerline(i);
                [xy(a), xy(b)]
            })
            .collect();
        Self {
            name: name.to_string(),
            resolution: grid.resolution,
            origin: grid.origin.into(),
            width: grid.width,
            height: grid.height,
            cells,
            lanes,
        }
    }
}

/// The target as the page and scripts see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetView {
    /// The tracked person carrying the target (`people[].id`), None when untagged or lost.
    pub track_id: Option<u64>,
    /// The camera image track carrying the target.
    pub image_track_id: Option<u64>,
    /// `untagged`, `tracking`, `lidar_only`, `coasting`, `lost`, `searching`, `reacquired`.
    pub state: String,
    /// The target's estimate, map frame, m.
    pub x: Option<f64>,
    pub y: Option<f64>,
}

/// One tracked person.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonView {
    pub id: u64,
    /// Map frame, m.
    pub x: f64,
    pub y: f64,
    /// rad
    pub heading: f64,
    /// m/s
    pub speed: f64,
    /// A LiDAR cluster updated it in the latest scan.
    pub measured: bool,
    pub is_target: bool,
}

/// The safety supervisor's verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetyView {
    /// `ok`, `operator_stop`, `invalid_clock`, `stale_scan`, `stale_odometry`,
    /// `non_finite_command`, `unverified_command`, `collision`, `obstacle_ahead`.
    pub state: String,
    /// A number behind the state, in words (age, clearance, gap), when there is one.
    pub detail: Option<String>,
}

/// One predicted branch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HypothesisView {
    pub id: usize,
    /// The weights of a prediction sum to 1.
    pub weight: f64,
    /// Map frame, m.
    pub points: Vec<[f64; 2]>,
}

/// The predictor's output while the target is lost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictionView {
    /// `pursuing`, `searching (…)`, `spent`, `waiting`.
    pub mode: String,
    pub hypotheses: Vec<HypothesisView>,
}

/// One sampled planner trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleView {
    pub points: Vec<[f64; 2]>,
    pub admissible: bool,
}

/// The planner's decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanView {
    /// `moving`, `holding`, `no_admissible_command`.
    pub outcome: String,
    /// The chosen rollout, map frame, m.
    pub chosen: Option<Vec<[f64; 2]>>,
    /// A spread of the sampled rollouts (at most [`SnapshotOptions::max_sampled`]).
    pub sampled: Vec<SampleView>,
    /// How many candidates were sampled in all.
    pub sampled_total: usize,
    /// Rejections by critic.
    pub rejections: Vec<(String, usize)>,
}

/// One box on the camera image, px: `[x_min, y_min, x_max, y_max]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxView {
    pub bbox: [f64; 4],
    pub score: f64,
}

/// One image track's box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackBoxView {
    pub id: u64,
    pub bbox: [f64; 4],
    pub confirmed: bool,
    /// Frames since its last detection.
    pub time_since_update: u32,
    pub is_target: bool,
}

/// The camera: the latest frame's detections and the image tracks with their ids. A real
/// camera's adapter may add the image itself (`image_url`, served by the adapter); in the
/// simulator only the boxes exist.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraView {
    pub width: u32,
    pub height: u32,
    /// Capture time of the frame, s.
    pub stamp: f64,
    pub detections: Vec<BoxView>,
    pub tracks: Vec<TrackBoxView>,
    pub image_url: Option<String>,
}

impl CameraView {
    /// From the latest frame and the image tracks (`Perception::image_tracks`).
    pub fn new(frame: &DetectionFrame, tracks: &[ImageTrackView]) -> Self {
        let b = |p: &tagalong_core::PixelBox| [p.x_min, p.y_min, p.x_max, p.y_max];
        Self {
            width: frame.image_width,
            height: frame.image_height,
            stamp: frame.stamp.secs(),
            detections: frame
                .detections
                .iter()
                .filter(|d| d.bbox.is_finite())
                .map(|d| BoxView {
                    bbox: b(&d.bbox),
                    score: d.score,
                })
                .collect(),
            tracks: tracks
                .iter()
                .filter(|t| t.bbox.is_finite())
                .map(|t| TrackBoxView {
                    id: t.id,
                    bbox: b(&t.bbox),
                    confirmed: t.confirmed,
                    time_since_update: t.time_since_update,
                    is_target: t.is_target,
                })
                .collect(),
            image_url: None,
        }
    }
}

/// The simulator's clock, when the stack runs in simulation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimView {
    pub paused: bool,
    /// Simulated seconds per wall second.
    pub rate: f64,
    pub duration_s: f64,
    /// The run is over (the page keeps showing its last tick).
    pub finished: bool,
}

/// What kind of thing happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    Tagged,
    Retagged,
    TagFailed,
    Coasting,
    Lost,
    Searching,
    Reacquired,
    Stopped,
    Resumed,
    Operator,
}

/// One entry of the event timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Stack time, s.
    pub t: f64,
    pub kind: EventKind,
    pub text: String,
}

/// Everything the page draws for one tick (`GET /api/state`, and each WebSocket message).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Stack time, s.
    pub t: f64,
    /// The stack's belief of the robot's pose.
    pub robot: PoseView,
    /// The command sent to the base: `[v m/s, ω rad/s]`.
    pub command: [f64; 2],
    pub safety: SafetyView,
    pub target: TargetView,
    pub people: Vec<PersonView>,
    pub prediction: Option<PredictionView>,
    pub plan: PlanView,
    pub camera: Option<CameraView>,
    /// The newest events, oldest first.
    pub events: Vec<Event>,
    pub sim: Option<SimView>,
}

/// How much of a tick goes into a snapshot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnapshotOptions {
    /// Sampled planner rollouts sent per snapshot (evenly spread over the ~400 the planner
    /// samples; each is ~20 points). Default 48.
    pub max_sampled: usize,
}

impl Default for SnapshotOptions {
    fn default() -> Self {
        Self { max_sampled: 48 }
    }
}

/// The state's name in the API (snake case).
pub fn target_state_name(s: TargetState) -> &'static str {
    match s {
        TargetState::Untagged => "untagged",
        TargetState::Tracking => "tracking",
        TargetState::LidarOnly => "lidar_only",
        TargetState::Coasting => "coasting",
        TargetState::Lost => "lost",
        TargetState::Searching => "searching",
        TargetState::Reacquired => "reacquired",
    }
}

fn safety_view(s: SafetyState) -> SafetyView {
    let age = |a: Option<f64>| a.map_or("none yet".to_string(), |a| format!("{a:.2} s old"));
    let (state, detail) = match s {
        SafetyState::Ok => ("ok", None),
        SafetyState::OperatorStop => ("operator_stop", None),
        SafetyState::InvalidClock => ("invalid_clock", None),
        SafetyState::StaleScan { age_s } => ("stale_scan", Some(age(age_s))),
        SafetyState::StaleOdometry { age_s } => ("stale_odometry", Some(age(age_s))),
        SafetyState::NonFiniteCommand => ("non_finite_command", None),
        SafetyState::UnverifiedCommand => ("unverified_command", None),
        SafetyState::Collision { clearance_m } => {
            ("collision", Some(format!("clearance {clearance_m:.2} m")))
        }
        SafetyState::ObstacleAhead { gap_m } => {
            ("obstacle_ahead", Some(format!("gap {gap_m:.2} m")))
        }
    };
    SafetyView {
        state: state.into(),
        detail,
    }
}

fn mode_name(m: PursuitMode) -> String {
    match m {
        PursuitMode::Pursuing => "pursuing".into(),
        PursuitMode::Searching(p) => format!(
            "searching ({})",
            match p {
                SearchPhase::GoToLastSeen => "go to last seen",
                SearchPhase::Scan => "scan",
                SearchPhase::VisitJunctions => "visit junctions",
            }
        ),
        PursuitMode::Spent => "spent".into(),
        PursuitMode::Waiting => "waiting".into(),
    }
}

fn outcome_name(o: PlanOutcome) -> &'static str {
    match o {
        PlanOutcome::Moving => "moving",
        PlanOutcome::Holding => "holding",
        PlanOutcome::NoAdmissibleCommand => "no_admissible_command",
    }
}

impl Snapshot {
    /// A snapshot of one tick; `camera`, `events` and `sim` are the adapter's to fill in.
    pub fn from_tick(tick: &TickRecord, opts: &SnapshotOptions) -> Self {
        let target_person = tick.target.estimate.as_ref().map(|e| e.id);
        let traj = |c: &tagalong_runtime::record::CandidateRecord| -> Vec<[f64; 2]> {
            c.trajectory.iter().map(|p| [p.x, p.y]).collect()
        };
        let n = tick.plan.sampled.len();
        let stride = n.div_ceil(opts.max_sampled.max(1)).max(1);
        let sampled = if opts.max_sampled == 0 {
            Vec::new()
        } else {
            tick.plan
                .sampled
                .iter()
                .step_by(stride)
                .map(|c| SampleView {
                    points: traj(c),
                    admissible: matches!(c.verdict, VerdictRecord::Admissible { .. }),
                })
                .collect()
        };
        Self {
            t: tick.stamp.secs(),
            robot: tick.map_from_base.into(),
            command: [tick.command.v, tick.command.omega],
            safety: safety_view(tick.safety),
            target: TargetView {
                track_id: target_person,
                image_track_id: tick.target.image_track_id,
                state: target_state_name(tick.target.state).into(),
                x: tick.target.estimate.as_ref().map(|e| e.position.x),
                y: tick.target.estimate.as_ref().map(|e| e.position.y),
            },
            people: tick
                .people
                .iter()
                .filter(|p| p.position.x.is_finite() && p.position.y.is_finite())
                .map(|p| PersonView {
                    id: p.id,
                    x: p.position.x,
                    y: p.position.y,
                    heading: p.heading,
                    speed: p.speed,
                    measured: p.measured,
                    is_target: Some(p.id) == target_person,
                })
                .collect(),
            prediction: tick.prediction.as_ref().map(|p| PredictionView {
                mode: mode_name(p.mode),
                hypotheses: p
                    .hypotheses
                    .iter()
                    .map(|h| HypothesisView {
                        id: h.id,
                        weight: h.weight,
                        points: h.points.iter().map(|tp| xy(tp.position)).collect(),
                    })
                    .collect(),
            }),
            plan: PlanView {
                outcome: outcome_name(tick.plan.outcome).into(),
                chosen: tick.plan.chosen.as_ref().map(traj),
                sampled,
                sampled_total: n,
                rejections: tick
                    .plan
                    .rejections
                    .iter()
                    .map(|(c, k)| (c.to_string(), *k))
                    .collect(),
            },
            camera: None,
            events: Vec::new(),
            sim: None,
        }
    }
}

fn held(s: TargetState) -> bool {
    matches!(
        s,
        TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
    )
}

/// The event timeline: target state changes and operator stops read from successive ticks,
/// and the operator's own actions noted by the adapter. Keeps the newest `capacity`.
#[derive(Debug, Clone)]
pub struct Timeline {
    events: VecDeque<Event>,
    capacity: usize,
    last_state: Option<TargetState>,
    last_stop: bool,
}

impl Default for Timeline {
    fn default() -> Self {
        Self::new(200)
    }
}

impl Timeline {
    pub fn new(capacity: usize) -> Self {
        Self {
            events: VecDeque::new(),
            capacity: capacity.max(1),
            last_state: None,
            last_stop: false,
        }
    }

    /// Note an event (an operator action and its result).
    pub fn note(&mut self, t: f64, kind: EventKind, text: impl Into<String>) {
        if self.events.len() == self.capacity {
            self.events.pop_front();
        }
        self.events.push_back(Event {
            t,
            kind,
            text: text.into(),
        });
    }

    /// Read one tick: a loss (coasting, lost, searching), a re-acquisition, the first
    /// track after a tag, and the operator's stop being held or released.
    pub fn observe(&mut self, tick: &TickRecord) {
        let t = tick.stamp.secs();
        let s = tick.target.state;
        let prev = self.last_state.replace(s);
        let person = tick
            .target
            .estimate
            .as_ref()
            .map_or(String::new(), |e| format!(" (person {})", e.id));
        if let Some(prev) = prev.filter(|&p| p != s) {
            let event = match s {
                TargetState::Coasting => Some((
                    EventKind::Coasting,
                    "target coasting: not measured".to_string(),
                )),
                TargetState::Lost => Some((EventKind::Lost, "target lost".to_string())),
                TargetState::Searching => {
                    Some((EventKind::Searching, "searching for the target".to_string()))
                }
                _ if held(s) && !held(prev) && prev != TargetState::Untagged => {
                    Some((EventKind::Reacquired, format!("target re-acquired{person}")))
                }
                _ if held(s) && prev == TargetState::Untagged => {
                    Some((EventKind::Tagged, format!("target tracked{person}")))
                }
                _ => None,
            };
            if let Some((kind, text)) = event {
                self.note(t, kind, text);
            }
        }
        let stop = tick.safety == SafetyState::OperatorStop;
        if stop != self.last_stop {
            self.last_stop = stop;
            if stop {
                self.note(t, EventKind::Stopped, "stopped by the operator");
            } else {
                self.note(t, EventKind::Resumed, "operator stop released");
            }
        }
    }

    /// The newest events, oldest first.
    pub fn recent(&self, n: usize) -> Vec<Event> {
        let skip = self.events.len().saturating_sub(n);
        self.events.iter().skip(skip).cloned().collect()
    }
}
