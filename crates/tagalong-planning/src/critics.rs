//! Trajectory critics, after Nav2 DWB's: each critic is prepared once per cycle
//! ([`Critic::prepare`]), scores every rollout ([`Critic::score`]) and may look at the result
//! ([`Critic::debrief`]). A critic either returns a raw cost (lower is better; its meaning is
//! documented per critic and recorded for the dashboard) or rejects the rollout with a reason.
//! The planner multiplies each raw cost by the critic's weight and sums.
//!
//! Clearance critics reject on contact with the 0.45 m circular footprint (paper §IV-A).

use crate::dwa::{Plan, PlannerInput};
use crate::follow::bearing;
use crate::goal::{remaining_path, GoalView};
use crate::navfn::NavField;
use crate::points::{PointBuckets, FIELD_ERR};
use serde::{Deserialize, Serialize};
use tagalong_core::{
    point_segment_distance, wrap_angle, Point2, Pose2, PursuitGoal, Twist, VelocityLimits,
};

/// One candidate's rollout: constant `twist` from the current pose; `poses[k]` is the base in
/// the map frame `k * dt` seconds after the cycle's stamp (`poses[0]` is the current pose).
#[derive(Debug, Clone, Copy)]
pub struct Rollout<'a> {
    pub twist: Twist,
    pub poses: &'a [Pose2],
    /// s
    pub dt: f64,
    /// The cycle this rollout belongs to.
    pub cycle: &'a CycleInfo<'a>,
}

impl Rollout<'_> {
    /// Time of pose `k` after the cycle's stamp, s.
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.dt
    }
}

/// Why a critic rejected a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RejectReason {
    /// The footprint touches an obstacle (scan point or static map) at `time_s` into the
    /// rollout; `clearance_m` ≤ 0 is the overlap.
    Contact { time_s: f64, clearance_m: f64 },
    /// The footprint touches the constant-velocity prediction of person `person_id`.
    PersonContact {
        person_id: u64,
        time_s: f64,
        clearance_m: f64,
    },
    /// The rollout closes in on the followed target below `FollowConfig::min_distance_m`.
    TooCloseToTarget { time_s: f64, distance_m: f64 },
    /// The critic produced a non-finite cost (hostile input got through); never chosen.
    NonFiniteScore,
}

/// A critic's verdict on one rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CriticResult {
    /// Raw cost, lower is better (units per critic).
    Cost(f64),
    Reject(RejectReason),
}

/// What the planner worked out once per cycle and shares with every critic.
#[derive(Debug, Clone, Copy)]
pub struct CycleInfo<'a> {
    pub goal: GoalView,
    /// The local navigation function toward an aim point (`None` when following or when
    /// disabled): progress and heading are measured along it.
    pub nav: Option<&'a NavField>,
    /// The robot now, map frame.
    pub start: Pose2,
    /// Rollout step, s.
    pub dt: f64,
    /// Rollout length, s.
    pub horizon_s: f64,
    /// Farthest any rollout of this cycle's window travels, m (prefilter radius).
    pub reach_m: f64,
    /// Radius of the circular footprint, m.
    pub footprint_radius_m: f64,
    pub limits: VelocityLimits,
    /// Within this distance an aim point counts as reached, m.
    pub goal_tolerance_m: f64,
    /// Never close in on a followed target below this, m.
    pub follow_min_distance_m: f64,
    /// Half-angle of the camera's usable field of view, rad.
    pub fov_half_angle_rad: f64,
}

/// A trajectory critic (Nav2 DWB's `TrajectoryCritic`, without ROS or exceptions).
pub trait Critic {
    /// Stable name shown on the dashboard and in `Verdict::Rejected`.
    fn name(&self) -> &'static str;
    /// Weight multiplying the raw cost.
    fn weight(&self) -> f64;
    /// Called once per cycle before any `score`: prefilter inputs, cache per-cycle values.
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>);
    /// Score one rollout.
    fn score(&self, rollout: &Rollout<'_>) -> CriticResult;
    /// Called once per cycle after the choice (statistics, adaptation). Default: nothing.
    fn debrief(&mut self, _plan: &Plan) {}
}

/// Weights and parameters of all critics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct CriticsConfig {
    pub obstacle: ObstacleClearanceConfig,
    pub static_map: StaticMapClearanceConfig,
    pub people: PeopleClearanceConfig,
    pub progress: GoalProgressConfig,
    pub heading: GoalHeadingConfig,
    pub path: PathAlignmentConfig,
    pub speed: SpeedConfig,
}

/// Linear cost of a clearance: 1 at contact, 0 beyond `margin`.
/// Score a rollout by its smallest clearance (`clearance_of` each pose, `None` = not
/// known there): rejected at the first pose in contact, else the clearance cost.
fn score_clearance(
    r: &Rollout<'_>,
    margin: f64,
    clearance_of: impl Fn(&Pose2) -> Option<f64>,
) -> CriticResult {
    let mut min_clear = f64::INFINITY;
    for (k, pose) in r.poses.iter().enumerate() {
        let Some(clear) = clearance_of(pose) else {
            continue;
        };
        if clear <= 0.0 {
            return CriticResult::Reject(RejectReason::Contact {
                time_s: r.time(k),
                clearance_m: clear,
            });
        }
        min_clear = min_clear.min(clear);
    }
    CriticResult::Cost(clearance_cost(min_clear, margin))
}

fn clearance_cost(clearance: f64, margin: f64) -> f64 {
    if margin > 0.0 {
        ((margin - clearance) / margin).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

// ---------------------------------------------------------------------------------------------

/// Scan-point clearance. Raw cost ∈ [0, 1]: 1 at contact falling linearly to 0 at
/// `margin_m` of clearance (minimum over the rollout).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObstacleClearanceConfig {
    /// Default 1.0.
    pub weight: f64,
    /// Clearance beyond which obstacles cost nothing, m. Default 0.3.
    pub margin_m: f64,
}

impl Default for ObstacleClearanceConfig {
    fn default() -> Self {
        Self {
            weight: 1.0,
            margin_m: 0.3,
        }
    }
}

/// Scan points vs the footprint. Rejects on contact.
#[derive(Debug, Clone, Default)]
pub struct ObstacleClearance {
    cfg: ObstacleClearanceConfig,
    footprint: f64,
    buckets: PointBuckets,
}

impl ObstacleClearance {
    pub fn new(cfg: ObstacleClearanceConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }

    /// Number of scan points kept by the last prefilter.
    pub fn kept_points(&self) -> usize {
        self.buckets.len()
    }
}

impl Critic for ObstacleClearance {
    fn name(&self) -> &'static str {
        "ObstacleClearance"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>) {
        self.footprint = cycle.footprint_radius_m;
        let margin = self.cfg.margin_m.max(0.0);
        // Prefilter: only points some rollout can reach within the horizon matter.
        let radius = cycle.reach_m + self.footprint + margin;
        self.buckets.rebuild(
            input.obstacles_in_map,
            cycle.start.translation(),
            radius,
            0.15,
        );
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        let margin = self.cfg.margin_m.max(0.0);
        let cap = self.footprint + margin + 1e-6;
        score_clearance(r, margin, |pose| {
            let p = pose.translation();
            // The O(1) estimate decides far from contact; near contact the exact search does.
            Some(match self.buckets.estimate(p) {
                Some(est) if est - FIELD_ERR > self.footprint => est.min(cap) - self.footprint,
                _ => self.buckets.nearest_distance(p, cap) - self.footprint,
            })
        })
    }
}

// ---------------------------------------------------------------------------------------------

/// Static-map clearance from the distance field. Raw cost ∈ [0, 1] as for scan points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StaticMapClearanceConfig {
    /// Default 1.0.
    pub weight: f64,
    /// Clearance beyond which walls cost nothing, m. Default 0.3.
    pub margin_m: f64,
}

impl Default for StaticMapClearanceConfig {
    fn default() -> Self {
        Self {
            weight: 1.0,
            margin_m: 0.3,
        }
    }
}

/// The static map's distance field vs the footprint (inflation by the footprint radius).
/// The field measures to occupied cell centres, so half a cell diagonal is taken off to stay
/// conservative. Poses outside the map carry no information (the scan still guards them).
/// `prepare` copies the window of the field the rollouts can reach, so the critic holds no
/// borrow across cycles.
#[derive(Debug, Clone, Default)]
pub struct StaticMapClearance {
    cfg: StaticMapClearanceConfig,
    footprint: f64,
    local: LocalField,
}

#[derive(Debug, Clone, Default)]
struct LocalField {
    valid: bool,
    resolution: f64,
    origin: Pose2,
    /// first cell of the copied window
    ix0: usize,
    iy0: usize,
    w: usize,
    h: usize,
    distances: Vec<f32>,
}

impl LocalField {
    fn copy_window(&mut self, field: &tagalong_core::DistanceField, center: Point2, radius: f64) {
        self.valid = false;
        self.distances.clear();
        let res = field.resolution;
        if !(res.is_finite() && res > 0.0 && field.origin.is_finite() && center.is_finite()) {
            return;
        }
        if field.distances.len() != field.width * field.height {
            return;
        }
        let q = field.origin.inverse() * center;
        let r = radius / res + 2.0;
        let clampi = |v: f64, n: usize| v.floor().clamp(0.0, n as f64) as usize;
        let (ix0, ix1) = (
            clampi(q.x / res - r, field.width),
            clampi(q.x / res + r, field.width),
        );
        let (iy0, iy1) = (
            clampi(q.y / res - r, field.height),
            clampi(q.y / res + r, field.height),
        );
        self.resolution = res;
        self.origin = field.origin;
        self.ix0 = ix0;
        self.iy0 = iy0;
        self.w = ix1 - ix0;
        self.h = iy1 - iy0;
        for iy in iy0..iy1 {
            let row = iy * field.width;
            self.distances
                .extend_from_slice(&field.distances[row + ix0..row + ix1]);
        }
        self.valid = true;
    }

    /// Distance to the nearest occupied cell centre from the cell holding `p`, m.
    fn distance_at(&self, p: Point2) -> Option<f64> {
        if !self.valid {
            return None;
        }
        let q = self.origin.inverse() * p;
        let fx = (q.x / self.resolution).floor() - self.ix0 as f64;
        let fy = (q.y / self.resolution).floor() - self.iy0 as f64;
        if !(fx.is_finite() && fy.is_finite()) || fx < 0.0 || fy < 0.0 {
            return None;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        (ix < self.w && iy < self.h).then(|| self.distances[iy * self.w + ix] as f64)
    }
}

impl StaticMapClearance {
    pub fn new(cfg: StaticMapClearanceConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }
}

impl Critic for StaticMapClearance {
    fn name(&self) -> &'static str {
        "StaticMapClearance"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>) {
        self.footprint = cycle.footprint_radius_m;
        self.local.valid = false;
        if let Some(field) = input.static_map {
            let radius = cycle.reach_m + self.footprint + self.cfg.margin_m.max(0.0);
            self.local
                .copy_window(field, cycle.start.translation(), radius);
        }
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        if !self.local.valid {
            return CriticResult::Cost(0.0);
        }
        let margin = self.cfg.margin_m.max(0.0);
        let slack = 0.5 * std::f64::consts::SQRT_2 * self.local.resolution;
        score_clearance(r, margin, |pose| {
            let d = self.local.distance_at(pose.translation())?;
            Some(d - slack - self.footprint)
        })
    }
}

// ---------------------------------------------------------------------------------------------

/// Clearance from people's constant-velocity predicted motion. Raw cost ∈ [0, 1]: 1 at
/// contact, 0 beyond `personal_space_m` of clearance (worst person, worst time).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PeopleClearanceConfig {
    /// Default 1.5.
    pub weight: f64,
    /// A person's body radius, m. Default 0.25.
    pub person_radius_m: f64,
    /// Personal-space margin beyond contact that costs, m. Default 0.5.
    pub personal_space_m: f64,
}

impl Default for PeopleClearanceConfig {
    fn default() -> Self {
        Self {
            weight: 1.5,
            person_radius_m: 0.25,
            personal_space_m: 0.5,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct MovingPerson {
    id: u64,
    position: Point2,
    velocity: Point2,
}

/// People vs the footprint: rejects on contact with the *predicted* person, unless the
/// rollout is no closer to them at that time than standing still would be (stopping, turning
/// in place and backing off stay admissible when someone walks at us; the robot never freezes
/// into `NoAdmissibleCommand` because of another's motion).
#[derive(Debug, Clone, Default)]
pub struct PeopleClearance {
    cfg: PeopleClearanceConfig,
    contact: f64,
    people: Vec<MovingPerson>,
}

impl PeopleClearance {
    pub fn new(cfg: PeopleClearanceConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }
}

impl Critic for PeopleClearance {
    fn name(&self) -> &'static str {
        "PeopleClearance"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>) {
        self.contact = cycle.footprint_radius_m + self.cfg.person_radius_m.max(0.0);
        let space = self.cfg.personal_space_m.max(0.0);
        let here = cycle.start.translation();
        self.people.clear();
        for p in input.people {
            if !p.position.is_finite() {
                continue;
            }
            // A person whose motion is unknown is taken as standing.
            let velocity = Some(p.velocity())
                .filter(|v| v.is_finite())
                .unwrap_or(Point2::ZERO);
            let travel = velocity.norm() * cycle.horizon_s;
            if here.distance(p.position) > cycle.reach_m + travel + self.contact + space {
                continue;
            }
            self.people.push(MovingPerson {
                id: p.id,
                position: p.position,
                velocity,
            });
        }
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        let space = self.cfg.personal_space_m.max(0.0);
        let mut min_clear = f64::INFINITY;
        for (k, pose) in r.poses.iter().enumerate() {
            let t = r.time(k);
            for p in &self.people {
                let at = p.position + p.velocity * t;
                let clear = pose.translation().distance(at) - self.contact;
                // A person walking into a robot that stays put is not the rollout's fault:
                // only contact that is worse than standing still rejects.
                let standing = r.cycle.start.translation().distance(at) - self.contact;
                if clear <= 0.0 && clear < standing - 1e-9 {
                    return CriticResult::Reject(RejectReason::PersonContact {
                        person_id: p.id,
                        time_s: t,
                        clearance_m: clear,
                    });
                }
                min_clear = min_clear.min(clear);
            }
        }
        CriticResult::Cost(clearance_cost(min_clear, space))
    }
}

// ---------------------------------------------------------------------------------------------

/// Progress toward the goal. Raw cost, m: the goal error at the rollout's end minus the error
/// now (negative = progress). The error is the distance to the aim point, or for `Follow`
/// the standoff error against the target's predicted position. For `Follow` it also rejects a
/// rollout that closes in below `FollowConfig::min_distance_m` (a rollout that merely stays
/// put while the target approaches is not rejected: standing still is never the fault).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalProgressConfig {
    /// Per metre. Default 3.0.
    pub weight: f64,
}

impl Default for GoalProgressConfig {
    fn default() -> Self {
        Self { weight: 3.0 }
    }
}

#[derive(Debug, Clone, Default)]
pub struct GoalProgress {
    cfg: GoalProgressConfig,
}

impl GoalProgress {
    pub fn new(cfg: GoalProgressConfig) -> Self {
        Self { cfg }
    }
}

/// Path cost to the goal from `p` at time `t`: along the navigation function when there is
/// one, else the goal's own error (straight-line distance or standoff error).
fn goal_cost(c: &CycleInfo<'_>, p: Point2, t: f64) -> f64 {
    c.nav
        .and_then(|nav| nav.cost_at(p))
        .unwrap_or_else(|| c.goal.error(p, t))
}

/// The direction in which the goal lies from `p` at time `t`: the navigation function's
/// descent, else straight at the goal.
fn goal_direction(c: &CycleInfo<'_>, p: Point2, t: f64) -> Option<Point2> {
    c.nav
        .and_then(|nav| nav.descent(p))
        .or_else(|| c.goal.target_at(t).and_then(|q| (q - p).normalized()))
}

impl Critic for GoalProgress {
    fn name(&self) -> &'static str {
        "GoalProgress"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, _input: &PlannerInput<'_>, _cycle: &CycleInfo<'_>) {}
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        let c = r.cycle;
        let (Some(first), Some(last)) = (r.poses.first(), r.poses.last()) else {
            return CriticResult::Cost(0.0);
        };
        if matches!(c.goal, GoalView::Follow { .. }) {
            for (k, pose) in r.poses.iter().enumerate().skip(1) {
                let t = r.time(k);
                let Some(q) = c.goal.target_at(t) else { break };
                let d = pose.translation().distance(q);
                if d < c.follow_min_distance_m && d < first.translation().distance(q) - 1e-6 {
                    return CriticResult::Reject(RejectReason::TooCloseToTarget {
                        time_s: t,
                        distance_m: d,
                    });
                }
            }
        }
        let t_end = r.time(r.poses.len() - 1);
        CriticResult::Cost(
            goal_cost(c, last.translation(), t_end) - goal_cost(c, first.translation(), 0.0),
        )
    }
}

// ---------------------------------------------------------------------------------------------

/// Heading toward the goal. Raw cost ∈ [0, 2]: |bearing of the goal from the rollout's end
/// pose| / π, plus for `Follow` the fraction of rollout poses from which the predicted target
/// lies outside the camera's field of view (keeps the target in view, paper §III-A).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalHeadingConfig {
    /// Default 1.0.
    pub weight: f64,
}

impl Default for GoalHeadingConfig {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

#[derive(Debug, Clone, Default)]
pub struct GoalHeading {
    cfg: GoalHeadingConfig,
}

impl GoalHeading {
    pub fn new(cfg: GoalHeadingConfig) -> Self {
        Self { cfg }
    }
}

impl Critic for GoalHeading {
    fn name(&self) -> &'static str {
        "GoalHeading"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, _input: &PlannerInput<'_>, _cycle: &CycleInfo<'_>) {}
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        let c = r.cycle;
        let Some(&last) = r.poses.last() else {
            return CriticResult::Cost(0.0);
        };
        let t_end = r.time(r.poses.len() - 1);
        let Some(q) = c.goal.target_at(t_end) else {
            return CriticResult::Cost(0.0);
        };
        let mut raw = 0.0;
        // Facing an aim point we are standing on means nothing.
        if last.translation().distance(q) > c.goal_tolerance_m {
            if let Some(dir) = goal_direction(c, last.translation(), t_end) {
                raw += wrap_angle(dir.angle() - last.theta).abs() / std::f64::consts::PI;
            }
        }
        if matches!(c.goal, GoalView::Follow { .. }) {
            let out = r
                .poses
                .iter()
                .enumerate()
                .skip(1)
                .filter(|(k, pose)| {
                    c.goal
                        .target_at(r.time(*k))
                        .is_some_and(|q| bearing(**pose, q).abs() > c.fov_half_angle_rad)
                })
                .count();
            raw += out as f64 / (r.poses.len().max(2) - 1) as f64;
        }
        CriticResult::Cost(raw)
    }
}

// ---------------------------------------------------------------------------------------------

/// Alignment with a `Path` goal. Raw cost, m: the mean distance of the rollout's poses to the
/// remaining path, each capped at `cap_m`. Zero for other goals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PathAlignmentConfig {
    /// Per metre. Default 1.0.
    pub weight: f64,
    /// Largest distance counted per pose, m. Default 1.0.
    pub cap_m: f64,
}

impl Default for PathAlignmentConfig {
    fn default() -> Self {
        Self {
            weight: 1.0,
            cap_m: 1.0,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct PathAlignment {
    cfg: PathAlignmentConfig,
    path: Vec<Point2>,
}

impl PathAlignment {
    pub fn new(cfg: PathAlignmentConfig) -> Self {
        Self {
            cfg,
            path: Vec::new(),
        }
    }

    fn distance_to_path(&self, p: Point2) -> f64 {
        match self.path.as_slice() {
            [] => 0.0,
            [only] => p.distance(*only),
            path => path
                .windows(2)
                .map(|s| point_segment_distance(p, s[0], s[1]).0)
                .fold(f64::INFINITY, f64::min),
        }
    }
}

impl Critic for PathAlignment {
    fn name(&self) -> &'static str {
        "PathAlignment"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, input: &PlannerInput<'_>, _cycle: &CycleInfo<'_>) {
        match input.goal {
            PursuitGoal::Path { points } => {
                remaining_path(points, input.stamp.secs(), &mut self.path)
            }
            _ => self.path.clear(),
        }
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        if self.path.is_empty() || r.poses.len() < 2 {
            return CriticResult::Cost(0.0);
        }
        let cap = self.cfg.cap_m.max(0.0);
        let sum: f64 = r.poses[1..]
            .iter()
            .map(|p| self.distance_to_path(p.translation()).min(cap))
            .sum();
        CriticResult::Cost(sum / (r.poses.len() - 1) as f64)
    }
}

// ---------------------------------------------------------------------------------------------

/// Speed preference. Raw cost ∈ [0, 1]: |v − v_desired| / v_max. Far from an aim point the
/// desired speed is v_max, falling linearly inside `slowdown_m`; when following it is the
/// target's speed away from us plus `gap_gain_per_s` × (distance − standoff). Both are scaled
/// by max(0, cos bearing) so that a goal behind us asks for a turn, not a dash.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedConfig {
    /// Default 0.5.
    pub weight: f64,
    /// Distance to an aim point inside which the desired speed falls, m. Default 1.0.
    pub slowdown_m: f64,
    /// Follow: desired closing speed per metre of standoff error, 1/s. Default 0.6.
    pub gap_gain_per_s: f64,
}

impl Default for SpeedConfig {
    fn default() -> Self {
        Self {
            weight: 0.5,
            slowdown_m: 1.0,
            gap_gain_per_s: 0.6,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Speed {
    cfg: SpeedConfig,
    v_desired: f64,
    v_scale: f64,
}

impl Speed {
    pub fn new(cfg: SpeedConfig) -> Self {
        Self {
            cfg,
            v_desired: 0.0,
            v_scale: 1.0,
        }
    }

    /// The desired forward speed of the current cycle, m/s.
    pub fn desired(&self) -> f64 {
        self.v_desired
    }
}

impl Critic for Speed {
    fn name(&self) -> &'static str {
        "Speed"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    fn prepare(&mut self, _input: &PlannerInput<'_>, c: &CycleInfo<'_>) {
        let v_max = c.limits.v_max.max(1e-3);
        self.v_scale = v_max;
        let here = c.start.translation();
        let desired = match c.goal {
            GoalView::Hold => 0.0,
            GoalView::Aim { .. } => {
                let d = goal_cost(c, here, 0.0);
                let ramp = if self.cfg.slowdown_m > 0.0 {
                    d / self.cfg.slowdown_m
                } else {
                    1.0
                };
                let dir = goal_direction(c, here, 0.0).unwrap_or(c.start.heading());
                let cos = (dir.angle() - c.start.theta).cos();
                v_max * ramp.min(1.0) * cos.max(0.0)
            }
            GoalView::Follow {
                position,
                velocity,
                standoff,
            } => {
                let away = (position - here)
                    .normalized()
                    .map_or(0.0, |u| velocity.dot(u));
                let d = here.distance(position);
                let v = away + self.cfg.gap_gain_per_s * (d - standoff);
                v.clamp(0.0, v_max) * bearing(c.start, position).cos().max(0.0)
            }
        };
        self.v_desired = if desired.is_finite() { desired } else { 0.0 };
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        CriticResult::Cost((r.twist.v - self.v_desired).abs() / self.v_scale)
    }
}
