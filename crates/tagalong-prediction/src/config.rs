//! Parameters of every predictor, one typed struct per concern, nested in [`PredictionConfig`].
//! Defaults live here; a config file only overrides them.

use serde::{Deserialize, Serialize};

/// All prediction parameters (paper §III-D and docs/prediction.md).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PredictionConfig {
    pub lanes: LaneSearchConfig,
    pub occlusion: OcclusionConfig,
    pub belief: BeliefConfig,
    pub viewpoint: ViewpointConfig,
    /// Pursuit by where the person is likeliest seen soonest (belief with the cell filter).
    pub lookout: LookoutConfig,
    /// Which branch the belief pursues and how its path is timed (path pursuit).
    pub belief_pursuit: BeliefPursuitConfig,
    pub search: SearchConfig,
    /// Spread of the re-acquisition prior.
    pub prior: PriorConfig,
}

/// Locating the person on a lane and the breadth-first search over lanes (§III-D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaneSearchConfig {
    /// A lane "agrees" with the heading when their directions differ by at most this, deg.
    /// Default 60.
    pub max_heading_diff_deg: f64,
    /// A person farther than this from every walking line is off the map: the predictors fall
    /// back to a constant-velocity hypothesis, m. Default 3.0.
    pub max_lane_distance_m: f64,
    /// An agreeing lane is preferred to the nearest lane of any direction when it is at most
    /// this much farther away, m. Default 1.0.
    pub agreeing_slack_m: f64,
    /// Hard cap on the length of a branch, m (the paper's "maximum path length"). Default 30.
    pub max_path_length_m: f64,
    /// How far ahead in time a branch reaches: its length is also capped at
    /// `max(speed, min_speed) · horizon_s`, s. Default 10.
    pub horizon_s: f64,
    /// Slowest walking speed assumed for timing a branch, m/s. Default 0.2: the offline
    /// evaluation (`tagalong predict-eval`) showed a 0.5 floor timing every branch ahead of a
    /// 0.3 m/s target (belief hit rate at 7 s: 28 % with 0.5, 88 % with 0.2).
    pub min_speed_mps: f64,
    /// Fastest walking speed assumed, m/s. Default 2.0.
    pub max_speed_mps: f64,
    /// Speed used when the tracker's speed is not a finite number, m/s. Default 1.2.
    pub default_speed_mps: f64,
    /// Spacing of the timed points along a branch, m. Default 0.25.
    pub point_spacing_m: f64,
    /// Most branches kept; a node whose children would exceed it ends its branch there.
    /// Default 32.
    pub max_hypotheses: usize,
    /// A choice at a node is "straight" when it turns by less than this, deg. Default 30.
    pub straight_max_deg: f64,
    /// A choice turning by more than this is a U-turn, deg. Default 150.
    pub u_turn_min_deg: f64,
}

impl Default for LaneSearchConfig {
    fn default() -> Self {
        Self {
            max_heading_diff_deg: 60.0,
            max_lane_distance_m: 3.0,
            agreeing_slack_m: 1.0,
            max_path_length_m: 30.0,
            horizon_s: 10.0,
            min_speed_mps: 0.2,
            max_speed_mps: 2.0,
            default_speed_mps: 1.2,
            point_spacing_m: 0.25,
            max_hypotheses: 32,
            straight_max_deg: 30.0,
            u_turn_min_deg: 150.0,
        }
    }
}

/// The occlusion rule (§III-D): a straight branch whose continuation lies in the robot's clear
/// line of sight is unlikely, since the robot would see the person there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OcclusionConfig {
    /// How much of the lane after a straight choice is checked, from the node, m. Default 6.
    pub check_length_m: f64,
    /// The continuation counts as in sight when at least this fraction of its points are
    /// within camera range and in grid line of sight of the camera. Default 0.9.
    pub visible_fraction: f64,
    /// Belief predictor: prior factor for a branch the rule flags (the map predictor drops it
    /// instead). Default 0.3.
    pub belief_factor: f64,
}

impl Default for OcclusionConfig {
    fn default() -> Self {
        Self {
            check_length_m: 6.0,
            visible_fraction: 0.9,
            belief_factor: 0.3,
        }
    }
}

/// Relative likelihood of each kind of choice at a node; normalised over the choices the node
/// actually offers. Straight 0.5 and turns 0.25 give an X junction 0.5/0.25/0.25 and a T
/// entered from its stem 50/50.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TurnPriors {
    /// Default 0.5.
    pub straight: f64,
    /// Default 0.25.
    pub left: f64,
    /// Default 0.25.
    pub right: f64,
    /// Default 0.02.
    pub u_turn: f64,
}

impl Default for TurnPriors {
    fn default() -> Self {
        Self {
            straight: 0.5,
            left: 0.25,
            right: 0.25,
            u_turn: 0.02,
        }
    }
}

/// Turn priors per node kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NodeTurnPriors {
    /// Default straight 0.5, left 0.25, right 0.25, U-turn 0.02.
    pub intersection: TurnPriors,
    /// Default as `intersection`.
    pub corner: TurnPriors,
    /// A waypoint is a split of one corridor (a door on the side): people mostly keep going.
    /// Default straight 0.8, left 0.1, right 0.1, U-turn 0.02.
    pub waypoint: TurnPriors,
    /// Default as `intersection`.
    pub end: TurnPriors,
}

impl Default for NodeTurnPriors {
    fn default() -> Self {
        Self {
            intersection: TurnPriors::default(),
            corner: TurnPriors::default(),
            waypoint: TurnPriors {
                straight: 0.8,
                left: 0.1,
                right: 0.1,
                u_turn: 0.02,
            },
            end: TurnPriors::default(),
        }
    }
}

/// The belief predictor: priors and negative information.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeliefConfig {
    /// Concentration of the heading prior `exp(κ (cos Δθ − 1))` at `typical_speed_mps`; it
    /// scales with speed, since a slow person's heading says little. Default 2.0.
    pub heading_kappa: f64,
    /// Speed at which the heading prior has its full concentration, m/s. Default 1.0.
    pub typical_speed_mps: f64,
    /// Prior of the "stopped where last seen" hypothesis (0 disables it). Default 0.05.
    pub stop_prior: f64,
    /// Prior mass of "somewhere the map does not explain"; it is never seen empty, so it
    /// grows as the hypotheses are seen empty and tells when the belief is spent. Default 0.02.
    pub outside_prior: f64,
    pub turn_priors: NodeTurnPriors,
    /// Likelihood ratio of a hypothesis whose position was seen clearly and empty, per
    /// observation. Default 0.2.
    pub miss_factor: f64,
    /// A tracked person this close to a predicted position may be the target: no negative
    /// information there, m. Default 1.0.
    pub person_gate_m: f64,
    /// Points closer than this to the camera are not judged (below the FOV), m. Default 0.3.
    pub min_view_distance_m: f64,
    /// Half-width of the timing window checked for emptiness: a hypothesis counts as seen
    /// empty only if its positions at `t ± (timing_sigma_s + timing_growth · elapsed)` are
    /// all seen empty, s. Default 0.5.
    pub timing_sigma_s: f64,
    /// Growth of that window per second since the loss, s/s. Default 0.1.
    pub timing_growth: f64,
    /// Angular margin inside the camera's FOV edges, deg. Default 3.
    pub fov_margin_deg: f64,
    /// Points within this distance of the LiDAR are also judged outside the camera's FOV:
    /// the 360° scan alone tells that *nobody* is there (its beams reach past the point and
    /// no tracked person is near it), which is all an empty cell needs; the camera is only
    /// needed to tell the target from others. m; 0 (the default) judges the camera's view
    /// only.
    pub lidar_range_m: f64,
    /// A hypothesis below this weight (normalised over hypotheses) after being seen empty is
    /// reported `SeenEmpty`. Default 0.02.
    pub hypothesis_floor: f64,
    /// The belief is spent when the hypotheses hold less than this share of the mass (the
    /// rest being `outside`). Default 0.1.
    pub spent_floor: f64,
    /// How the belief is filtered (`cells`, the default, or `branches`, the previous
    /// whole-branch rule; kept so the ablation row can be measured).
    pub filter: BeliefFilter,
    /// Speeds per branch in the cell filter (a quadrature over `v̂ ± 2σ_v`). Default 9.
    pub speed_cells: usize,
    /// Speed spread relative to the lost speed: `σ_v² = (rel · v̂)² + speed_sigma_mps²`.
    /// Default 0.25.
    pub speed_sigma_rel: f64,
    /// Absolute speed spread, m/s. Default 0.2 (the tracker's speed at a loss is noisy).
    pub speed_sigma_mps: f64,
    /// Branches are searched this long ahead in the cell filter (faster cells need longer
    /// branches than the nominal `lanes.horizon_s`), s. Default 15.
    pub cell_horizon_s: f64,
    /// Cells within this distance of a group's first cell form one hypothesis of the
    /// re-acquisition prior, m. Default 1.0.
    pub cluster_radius_m: f64,
    /// A prior group holding less than this share of the cells' mass is left out of the
    /// re-acquisition prior. Default 0.03.
    pub prior_min_mass: f64,
    /// Most hypotheses in the re-acquisition prior. Default 24.
    pub prior_max_points: usize,
    /// Position uncertainty across the corridor (the person walks anywhere in its width)
    /// added to each prior group's spread, m. Default 0.4.
    pub lateral_sigma_m: f64,
}

/// How the belief predictor filters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeliefFilter {
    /// A grid filter over (branch, walking speed) cells ([`crate::cells`]).
    #[default]
    Cells,
    /// Whole branches, seen empty when all of a timing window around their nominal
    /// position is.
    Branches,
}

impl Default for BeliefConfig {
    fn default() -> Self {
        Self {
            heading_kappa: 2.0,
            typical_speed_mps: 1.0,
            stop_prior: 0.05,
            outside_prior: 0.02,
            turn_priors: NodeTurnPriors::default(),
            miss_factor: 0.2,
            person_gate_m: 1.0,
            min_view_distance_m: 0.3,
            timing_sigma_s: 0.5,
            timing_growth: 0.1,
            fov_margin_deg: 3.0,
            lidar_range_m: 0.0,
            hypothesis_floor: 0.02,
            spent_floor: 0.1,
            filter: BeliefFilter::Cells,
            speed_cells: 9,
            speed_sigma_rel: 0.25,
            speed_sigma_mps: 0.2,
            cell_horizon_s: 15.0,
            cluster_radius_m: 1.0,
            prior_min_mass: 0.03,
            prior_max_points: 24,
            lateral_sigma_m: 0.4,
        }
    }
}

/// Pursuit by where the person is likeliest seen soonest ([`crate::lookout`]; the belief
/// predictor with `belief.filter = "cells"`): every live branch is a plan — the robot drives
/// along it at `robot_speed_mps`, never past its mass's leading edge less `standoff_m`,
/// facing along it — scored by the belief mass (of every branch's cells) that would come
/// into the camera's view within `horizon_s`, each cell counted once at its first sight,
/// discounted by `exp(−t / discount_s)`. The best plan is pursued; its path is timed by the
/// `lead_quantile` speed of its live cells (the leading part of the mass, so the robot does
/// not fall behind). Overrides `viewpoint.enabled`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LookoutConfig {
    /// Pursue by the lookout score; off, the belief pursues its heaviest branch. Default false.
    pub enabled: bool,
    /// How far ahead plans are scored, s. Default 8.
    pub horizon_s: f64,
    /// Time between the scored instants, s. Default 1.
    pub time_step_s: f64,
    /// How fast seeing later loses value, s. Default 4.
    pub discount_s: f64,
    /// The robot's pursuit speed along a plan, m/s. Default 0.4 (`robot.limits.v_max`).
    pub robot_speed_mps: f64,
    /// A plan stops this far behind its mass's leading edge (the following standoff), m.
    /// Default 1.2.
    pub standoff_m: f64,
    /// The heading along a plan looks at the path this far ahead, m. Default 2.
    pub look_ahead_m: f64,
    /// Only the heaviest this many branches are scored as plans. Default 12.
    pub max_plans: usize,
    /// Cells lighter than this share of the mass are not scored. Default 0.001.
    pub min_cell_share: f64,
    /// The pursued plan is kept until another scores this many times more. Default 1.25.
    pub switch_ratio: f64,
    /// Below this score (no plan sees anything soon) the heaviest branch is pursued.
    /// Default 0.02.
    pub min_score: f64,
    /// Plans are re-scored at most this often, s. Default 0.5.
    pub replan_s: f64,
    /// The pursued path is timed by this quantile of its live cells' speeds (0.5 ≈ their
    /// median; higher aims at the mass's leading edge). Default 0.75.
    pub lead_quantile: f64,
}

impl Default for LookoutConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            horizon_s: 8.0,
            time_step_s: 1.0,
            discount_s: 4.0,
            robot_speed_mps: 0.4,
            standoff_m: 1.2,
            look_ahead_m: 2.0,
            max_plans: 12,
            min_cell_share: 1e-3,
            switch_ratio: 1.25,
            min_score: 0.02,
            replan_s: 0.5,
            lead_quantile: 0.75,
        }
    }
}

/// Which branch the belief predictor's path pursuit follows (`belief_pursuit.branch`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PursuitBranch {
    /// The heaviest branch, kept until another outweighs it by `viewpoint.switch_ratio`
    /// (sessions 4–5).
    #[default]
    Heaviest,
    /// The `map` predictor's rule at the loss (a branch not flagged by the occlusion rule,
    /// walked in the lost heading's direction, then the smallest total turn, then the lowest
    /// id), kept until negative information leaves it less than `abandon_weight` of the
    /// belief; then the heaviest live branch, kept the same way.
    Committed,
}

/// How the pursued path is timed (`belief_pursuit.timing`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PursuitTiming {
    /// The branch's cells' mass-weighted mean speed (sessions 4–5).
    #[default]
    CellMean,
    /// The lost speed (clamped to the lane search's speed range), as `map` times its branches.
    Nominal,
    /// The faster of the two: never aim behind where the lost speed puts the person.
    Lead,
}

/// Path pursuit of the belief predictor: which branch, and when the aim is due. Affects only
/// the goal handed to the planner, not the belief nor its re-acquisition prior.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeliefPursuitConfig {
    /// Default `heaviest`.
    pub branch: PursuitBranch,
    /// Default `cell_mean`.
    pub timing: PursuitTiming,
    /// With `branch = "committed"`, the pursued branch is given up once its weight (share of
    /// the hypotheses' mass) falls below this. Default 0.05.
    pub abandon_weight: f64,
    /// Where the search begins once the belief is spent. Default `last_seen`.
    pub search_from: SearchFrom,
}

/// The first leg of the belief's search once its hypotheses are spent
/// (`belief_pursuit.search_from`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchFrom {
    /// Back to where the person was lost (as `map` does after its branch).
    #[default]
    LastSeen,
    /// On to the end of the branch last pursued: where the person would be by now had they
    /// kept to it, so the robot does not give ground back.
    BranchEnd,
}

impl Default for BeliefPursuitConfig {
    fn default() -> Self {
        Self {
            branch: PursuitBranch::Heaviest,
            timing: PursuitTiming::CellMean,
            abandon_weight: 0.05,
            search_from: SearchFrom::LastSeen,
        }
    }
}

/// Choosing where to look (belief predictor): each candidate viewpoint scores the belief it
/// would bring into view within `window_s`, each hypothesis counted once at its best moment
/// as `weight · (1 − d/range) · exp(−wait/discount_s)` (a near view, soon), minus travel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewpointConfig {
    /// Pursue viewpoints at all; off, the belief pursues its likeliest branch as a path.
    /// Default false: in the closed-loop bench (`tagalong bench --suite paper`) viewpoint
    /// pursuit re-acquired fewer events than path pursuit (docs/benchmarks.md).
    pub enabled: bool,
    /// The pursued branch is kept until another one weighs this many times more. Default 2.
    pub switch_ratio: f64,
    /// Spacing of candidates along each hypothesis' path, m. Default 1.0.
    pub candidate_spacing_m: f64,
    /// Most candidates scored per update. Default 24.
    pub max_candidates: usize,
    /// Only the heaviest this many hypotheses are scored (and give candidates). Default 12.
    pub max_scored_hypotheses: usize,
    /// Look-ahead window, s. Default 8.
    pub window_s: f64,
    /// Samples of the hypotheses' positions within the window per candidate. Default 4.
    pub time_samples: usize,
    /// How fast seeing later loses value, s. Default 4.
    pub discount_s: f64,
    /// The robot's cruise speed for travel time (paper §IV-A: 0.4 m/s), m/s. Default 0.4.
    pub robot_speed_mps: f64,
    /// Straight-line distance times this estimates the driven distance. Default 1.2.
    pub detour_factor: f64,
    /// Score lost per window of travel time. Default 0.05.
    pub travel_weight: f64,
    /// Below this score no viewpoint helps: pursue the likeliest path. Default 0.02.
    pub min_gain: f64,
    /// Bonus for the previous viewpoint, against dithering. Default 0.02.
    pub stickiness: f64,
}

impl Default for ViewpointConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            switch_ratio: 2.0,
            candidate_spacing_m: 1.0,
            max_candidates: 24,
            max_scored_hypotheses: 12,
            window_s: 8.0,
            time_samples: 4,
            discount_s: 4.0,
            robot_speed_mps: 0.4,
            detour_factor: 1.2,
            travel_weight: 0.05,
            min_gain: 0.02,
            stickiness: 0.02,
        }
    }
}

/// The explicit search behaviour once the prediction is spent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SearchConfig {
    /// Longest time a prediction is pursued before searching, s (the robot at 0.4 m/s is
    /// far slower than the person, so this exceeds `horizon_s`). Default 25.
    pub pursue_timeout_s: f64,
    /// A goal counts as reached within this distance, m. Default 0.75.
    pub arrive_radius_m: f64,
    /// Longest time spent driving to one goal (last-seen point, a junction), s. Default 10.
    pub leg_timeout_s: f64,
    /// Time spent rotating in place, s (2π at 1.5 rad/s takes ≈4.2 s). Default 5.
    pub scan_duration_s: f64,
    /// Junctions visited at most. Default 4.
    pub max_junctions: usize,
    /// After this long searching, the predictor reports `Spent`, s. Default 30.
    pub search_timeout_s: f64,
}

impl Default for SearchConfig {
    fn default() -> Self {
        Self {
            pursue_timeout_s: 25.0,
            arrive_radius_m: 0.75,
            leg_timeout_s: 10.0,
            scan_duration_s: 5.0,
            max_junctions: 4,
            search_timeout_s: 30.0,
        }
    }
}

/// Spread of the re-acquisition prior: `σ(t) = max(σ_min, √(σ₀² + (rate · t)²))`, with σ₀ from
/// the lost track's position covariance and `t` the time since the loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PriorConfig {
    /// m. Default 0.3.
    pub sigma_min_m: f64,
    /// Growth of σ along a map hypothesis, m/s. Default 0.2.
    pub sigma_rate_mps: f64,
    /// Growth of σ of the constant-velocity coast (no map to constrain it), m/s. Default 0.5.
    pub cv_sigma_rate_mps: f64,
    /// Hypotheses lighter than this share of the heaviest one are left out of the prior. The
    /// re-acquisition gate asks only "within 3σ of *some* hypothesis", so every light branch
    /// widens the area where a look-alike is accepted. Default 0.3 (the `map` predictor's
    /// active branches weigh the same, so it keeps them all).
    pub min_relative_weight: f64,
}

impl Default for PriorConfig {
    fn default() -> Self {
        Self {
            sigma_min_m: 0.3,
            sigma_rate_mps: 0.2,
            cv_sigma_rate_mps: 0.5,
            min_relative_weight: 0.3,
        }
    }
}
