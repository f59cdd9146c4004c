//! # tagalong-planning
//!
//! The planner knows nothing of the runtime, the sensors' drivers or the clock: it turns one
//! cycle's plain data (pose, current twist, pursuit goal, scan points, static distance field,
//! tracked people, a [`Stamp`](tagalong_core::Stamp)) into a velocity command.
//!
//! - [`plan`]: the plain data one cycle reads and answers (input, candidates, verdicts),
//!   shared by the planner, its critics and the safety supervisor.
//! - [`dwa`]: the dynamic window approach (Fox, Burgard & Thrun 1997), the local planner of
//!   the paper's system overview (§III): sample (v, ω) in the window reachable within one
//!   control period, roll out constant arcs, score each with critics, take the cheapest.
//! - [`critics`]: Nav2-DWB-style trajectory critics, one file each, with a prepare / score /
//!   debrief lifecycle; rejection is a value ([`Verdict::Rejected`]), never a sentinel score.
//! - [`follow`]: the following behaviour (standoff, hold when the target stops, keep it in the
//!   camera's field of view).
//! - [`safety`]: the supervisor between the planner and the motors (stale data → stop,
//!   limits, re-checked rollout).
//!
//! See `docs/planning.md` for the window, the critics' weights and the safety rules.

pub mod critics;
pub mod dwa;
pub mod follow;
pub mod goal;
pub mod navfn;
pub mod plan;
mod points;
pub mod safety;

pub use critics::{
    Critic, CriticResult, CriticsConfig, CycleInfo, GoalHeadingConfig, GoalProgressConfig,
    ObstacleClearanceConfig, PathAlignmentConfig, PeopleClearanceConfig, Rollout, SpeedConfig,
    StaticMapClearanceConfig,
};
pub use dwa::{Dwa, DwaConfig, NavConfig};
pub use follow::{follow_goal, FollowConfig};
pub use goal::GoalView;
pub use navfn::NavField;
pub use plan::{
    Candidate, CriticScore, DynamicWindow, Plan, PlanOutcome, PlannerInput, RejectReason, Verdict,
};
pub use safety::{
    map_distance_bound, SafetyConfig, SafetyDecision, SafetyInput, SafetyState, SafetySupervisor,
};
